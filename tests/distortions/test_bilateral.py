"""bilateral (Jones, Durand, Desbrun 2003): feature preservation, the formula, units and repeat readings."""

from __future__ import annotations

import numpy as np
import pytest

import meshstudy.distortions.bilateral as bilateral_module
from meshstudy.distortions import get
from meshstudy.distortions._mesh_ops import mean_edge_length
from meshstudy.distortions.bilateral import bilateral_pass
from meshstudy.distortions.registry import DistortionParameterError
from meshstudy.geometry.normals import face_normals
from meshstudy.geometry.topology import edge_topology
from tests.distortions.meshes import blob, box

BILATERAL = get("bilateral")


def crease_change(v: np.ndarray, out: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Mean change (degrees) of the dihedral angle on the crease edges and on the flat edges."""
    topo = edge_topology(f)
    a, b = topo.interior_faces.T

    def angle(x: np.ndarray) -> np.ndarray:
        n, _ = face_normals(x, f)
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[a], n[b]), -1, 1)))

    before, after = angle(v), angle(out)
    crease = before > 45
    change = np.abs(after - before)
    return float(change[crease].mean()), float(change[~crease].mean())


@pytest.mark.parametrize("noisy", [False, True])
def test_keeps_a_sharp_crease_better_than_laplacian(noisy: bool) -> None:
    v, f = box(8)
    if noisy:
        v = get("noise").apply(v, f, {"amplitude": 0.05, "relative_to": "mean_edge"}, seed=1)
    lap, _ = crease_change(v, get("laplacian").apply(v, f, {"lambda": 0.6, "iterations": 1}), f)
    bil, _ = crease_change(v, BILATERAL.apply(v, f, {}), f)
    # measured: Laplacian turns the 90 degree creases by ~27 degrees, the bilateral filter by ~13
    assert bil < 0.6 * lap


def test_a_plane_stays_in_its_plane() -> None:
    x, y = np.meshgrid(np.linspace(0, 1, 12), np.linspace(0, 1, 12), indexing="ij")
    rng = np.random.default_rng(0)
    v = np.column_stack([x.ravel() + rng.normal(0, 0.01, x.size), y.ravel(), np.zeros(x.size)])
    f = np.array(
        [[i * 12 + j, (i + 1) * 12 + j, (i + 1) * 12 + j + 1] for i in range(11) for j in range(11)]
        + [[i * 12 + j, (i + 1) * 12 + j + 1, i * 12 + j + 1] for i in range(11) for j in range(11)]
    )
    out = BILATERAL.apply(v, f, {"sigma_f": 2.0})
    assert np.abs(out[:, 2]).max() < 1e-12  # every projection lands in the plane z = 0
    assert np.abs(out - v).max() > 0  # but vertices did move (towards their projections' weighted mean)


def test_formula_on_a_single_vertex() -> None:
    """Recompute p' of one vertex by hand from the formula, mollification off (raw face normals)."""
    v, f = blob(2)
    sf, sg = 0.3, 0.05
    out = bilateral_pass(v, f, sf, sg, np.ones(len(v), dtype=bool), mollify=False)
    i = 5
    p = v[i]
    tri = v[f]
    c = tri.mean(axis=1)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    n = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    num, k = np.zeros(3), 0.0
    for q in range(len(f)):
        dist = np.linalg.norm(c[q] - p)
        if dist > 2 * sf:
            continue
        proj = p - np.dot(p - c[q], n[q]) * n[q]
        w = area[q] * np.exp(-(dist**2) / (2 * sf**2)) * np.exp(-(np.linalg.norm(proj - p) ** 2) / (2 * sg**2))
        num += w * proj
        k += w
    assert out[i] == pytest.approx(num / k, abs=1e-13)


def test_units_model_equals_mean_edge_scaled() -> None:
    v, f = blob(3)
    e = mean_edge_length(v, f)
    a = BILATERAL.apply(v, f, {"sigma_f": 1.0, "sigma_g": 0.4})
    b = BILATERAL.apply(v, f, {"sigma_f": 1.0 * e, "sigma_g": 0.4 * e, "units": "model"})
    assert np.allclose(a, b, atol=1e-13)


def test_repeat_readings() -> None:
    v, f = blob(3)
    once = BILATERAL.apply(v, f, {})
    again = BILATERAL.apply(once, f, {})
    # 'reapply' filters its own output, with the sigmas measured on the input
    e = mean_edge_length(v, f)
    twice = BILATERAL.apply(v, f, {"iterations": 2})
    assert np.allclose(twice, bilateral_pass(once, f, 0.7 * e, 0.3 * e, np.ones(len(v), dtype=bool)), atol=1e-14)
    assert np.abs(again - twice).max() < 0.05 * e  # the same up to the re-measured edge length
    # 'widen' is one pass with sigma_f * sqrt(k)
    wide = BILATERAL.apply(v, f, {"iterations": 4, "repeat": "widen"})
    assert np.allclose(wide, BILATERAL.apply(v, f, {"sigma_f": 1.4}), atol=1e-14)


def test_absurd_sigma_is_refused_not_run(monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = blob(3)
    monkeypatch.setattr(bilateral_module, "MAX_PAIRS", 100_000)  # the real limit is 2e9 pairs
    BILATERAL.apply(v, f, {})  # ~20 triangles a vertex: fine
    with pytest.raises(DistortionParameterError, match="sigma_f is too large"):
        BILATERAL.apply(v, f, {"sigma_f": 10.0, "units": "model"})


def test_chunked_work_gives_the_same_result(monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = blob(3)
    whole = BILATERAL.apply(v, f, {"sigma_f": 1.5})
    monkeypatch.setattr(bilateral_module, "CHUNK_PAIRS", 500)  # dozens of chunks
    assert np.array_equal(BILATERAL.apply(v, f, {"sigma_f": 1.5}), whole)
