"""noise: direction, distribution, amplitude units, region sharing."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.distortions import get
from meshstudy.distortions._mesh_ops import bbox_diagonal, mean_edge_length
from meshstudy.distortions.regions import region_mask
from meshstudy.geometry.normals import vertex_normals
from tests.distortions.meshes import blob

NOISE = get("noise")


@pytest.fixture(scope="module")
def mesh() -> tuple[np.ndarray, np.ndarray]:
    return blob(4)


def test_gaussian_along_the_normal(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = NOISE.apply(v, f, {"amplitude": 0.002}, seed=1)
    d = out - v
    n = vertex_normals(v, f)
    along = np.einsum("ij,ij->i", d, n)
    assert np.allclose(d, along[:, None] * n, atol=1e-15)  # purely normal
    sigma = 0.002 * bbox_diagonal(v, f)
    assert np.std(along) == pytest.approx(sigma, rel=0.06)
    assert np.abs(along).max() > 2.5 * sigma  # gaussian tails, not a bounded distribution


def test_uniform_is_bounded_and_relative_to_mean_edge(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = NOISE.apply(v, f, {"amplitude": 0.1, "relative_to": "mean_edge", "distribution": "uniform"}, seed=2)
    a = 0.1 * mean_edge_length(v, f)
    length = np.linalg.norm(out - v, axis=1)
    assert length.max() <= a * (1 + 1e-12)
    assert length.max() > 0.95 * a
    # uniform on [-a, a]: mean |s| = a / 2
    assert length.mean() == pytest.approx(a / 2, rel=0.06)


def test_random_direction_is_not_the_normal(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    d = NOISE.apply(v, f, {"amplitude": 0.002, "direction": "random"}, seed=3) - v
    n = vertex_normals(v, f)
    cos = np.abs(np.einsum("ij,ij->i", d, n)) / np.linalg.norm(d, axis=1)
    # isotropic directions: |cos| is uniform on [0, 1]
    assert cos.mean() == pytest.approx(0.5, abs=0.03)


def test_amplitude_scales_with_the_model(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    small = NOISE.apply(v, f, {"amplitude": 0.003}, seed=4) - v
    big = NOISE.apply(10 * v, f, {"amplitude": 0.003}, seed=4) - 10 * v
    assert np.allclose(big, 10 * small, rtol=1e-9, atol=1e-12)


def test_zero_amplitude_changes_nothing(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    assert np.array_equal(NOISE.apply(v, f, {"amplitude": 0.0}, seed=4), v)


def test_regions_share_the_draws(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    whole = NOISE.apply(v, f, {"amplitude": 0.002}, seed=9)
    rough = region_mask(v, f, "rough")
    part = NOISE.apply(v, f, {"amplitude": 0.002}, seed=9, mask=rough)
    assert np.array_equal(part[rough], whole[rough])
    assert np.array_equal(part[~rough], v[~rough])
