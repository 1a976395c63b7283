"""laplacian and taubin: the update rule, shrinkage, volume kept, fixed vertices outside the region."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshstudy.distortions import get
from tests.distortions.meshes import blob, sphere

LAPLACIAN = get("laplacian")
TAUBIN = get("taubin")
# Taubin's promise, as measured here: 10 lambda|mu pairs change a noisy sphere's volume by less than 2 %
# (where 10 Laplacian steps lose about 19 %).
TAUBIN_VOLUME_TOLERANCE = 0.02


def volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(trimesh.Trimesh(v, f, process=False).volume)


def test_one_step_is_the_umbrella_update() -> None:
    # a fan: centre 0 with four neighbours on a square, lifted centre
    v = np.array([[0, 0, 1.0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]])
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    out = LAPLACIAN.apply(v, f, {"lambda": 0.5, "iterations": 1})
    assert out[0] == pytest.approx([0, 0, 0.5])  # 1 + 0.5 * (0 - 1)
    # vertex 1: neighbours 0, 2, 4 -> mean (0, 0, 1/3); x + 0.5 * (mean - x)
    assert out[1] == pytest.approx([1 + 0.5 * (0 - 1), 0, 0.5 / 3])


def test_iterations_are_synchronous_repeats() -> None:
    v, f = blob(3)
    once = LAPLACIAN.apply(v, f, {"iterations": 1})
    twice = LAPLACIAN.apply(once, f, {"iterations": 1})
    assert np.allclose(LAPLACIAN.apply(v, f, {"iterations": 2}), twice, atol=1e-15)


def test_laplacian_shrinks_more_with_iterations() -> None:
    v, f = sphere(3)
    v0 = volume(v, f)
    vols = [volume(LAPLACIAN.apply(v, f, {"lambda": 0.6, "iterations": k}), f) / v0 for k in (1, 3, 10)]
    assert vols[0] < 1 and vols[1] < vols[0] and vols[2] < vols[1]
    assert vols[2] < 0.9


def test_taubin_keeps_the_volume() -> None:
    v, f = sphere(3)
    noisy = get("noise").apply(v, f, {"amplitude": 0.1, "relative_to": "mean_edge"}, seed=1)
    v0 = volume(v, f)
    lap = volume(LAPLACIAN.apply(noisy, f, {"iterations": 10}), f) / v0 - 1
    tau = volume(TAUBIN.apply(noisy, f, {"iterations": 10}), f) / v0 - 1
    assert abs(tau) < TAUBIN_VOLUME_TOLERANCE
    assert lap < -0.1
    # and it does smooth: the noise goes down
    rough_before = np.linalg.norm(noisy, axis=1).std()
    rough_after = np.linalg.norm(TAUBIN.apply(noisy, f, {"iterations": 10}), axis=1).std()
    assert rough_after < 0.5 * rough_before


def test_fixed_vertices_hold_the_others() -> None:
    v, f = blob(3)
    mask = v[:, 0] > 0
    out = LAPLACIAN.apply(v, f, {"iterations": 5}, mask=mask)
    assert np.array_equal(out[~mask], v[~mask])
    # the same as iterating with the fixed vertices reset after each step
    x = v.copy()
    for _ in range(5):
        x = np.where(mask[:, None], LAPLACIAN.apply(x, f, {"iterations": 1}), v)
    assert np.allclose(out, x, atol=1e-14)


def test_lambda_is_accepted_by_its_public_name() -> None:
    assert LAPLACIAN.params_record({"lambda": 0.3}) == {"lambda": 0.3, "iterations": 1}
    assert TAUBIN.params_record({})["mu"] == -0.6732
