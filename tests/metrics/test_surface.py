"""Sampled surface distances: exact point-to-surface distances, seeding, meshes that do not conform."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshstudy.metrics import MetricInputError, surface_compute
from meshstudy.metrics.surface import point_surface_distance, sample_surface
from tests.metrics.meshes import flat_grid, sphere


def test_point_distance_is_exact_against_brute_force():
    v, f = sphere(1)
    rng = np.random.default_rng(0)
    points = rng.normal(size=(300, 3)) * rng.uniform(0.2, 3.0, size=(300, 1))
    got = point_surface_distance(points, v, f)
    tri = v[f]
    brute = np.array(
        [np.linalg.norm(trimesh.triangles.closest_point(tri, np.repeat(p[None], len(f), 0)) - p, axis=1).min()
         for p in points]
    )
    np.testing.assert_allclose(got, brute, rtol=1e-12, atol=1e-14)


def test_point_distance_exact_with_one_huge_triangle():
    # A mesh mixing tiny and huge triangles defeats a nearest-centroid shortcut; the bound check must widen.
    v, f = flat_grid(6, size=0.1)
    big = np.array([[-10.0, -10.0, 1.0], [10.0, -10.0, 1.0], [0.0, 10.0, 1.0]])
    v2 = np.vstack([v, big])
    n = len(v)
    f2 = np.vstack([f, [[n, n + 1, n + 2]]])
    points = np.array([[0.05, 0.05, 0.9], [5.0, 0.0, 0.2]])
    got = point_surface_distance(points, v2, f2)
    np.testing.assert_allclose(got, [0.1, 0.8], rtol=1e-12)


def test_samples_lie_on_the_surface_uniformly():
    v, f = flat_grid(2)
    pts = sample_surface(v, f, 20000, np.random.default_rng(1))
    assert pts.shape == (20000, 3)
    assert np.all(pts[:, 2] == 0) and pts[:, :2].min() >= 0 and pts[:, :2].max() <= 1
    counts, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=2, range=[[0, 1], [0, 1]])
    np.testing.assert_allclose(counts / 20000, 0.25, atol=0.02)


def test_same_seed_same_value_other_seed_close():
    v, f = sphere(2)
    w = v + 0.01 * np.random.default_rng(2).normal(size=v.shape)
    a = surface_compute(v, f, w, f, samples=3000, seed=5)
    b = surface_compute(v, f, w, f, samples=3000, seed=5)
    c = surface_compute(v, f, w, f, samples=3000, seed=6)
    assert a == b
    assert c["surface_rms"] == pytest.approx(a["surface_rms"], rel=0.1)
    assert c != a


def test_meshes_that_do_not_conform():
    # A sphere against a finer sphere of the same radius: close, but not zero (chords vs arcs).
    v1, f1 = sphere(1)
    v2, f2 = sphere(3)
    values = surface_compute(v1, f1, v2, f2, samples=4000, seed=0)
    assert 0 < values["surface_rms"] < values["hausdorff"] < 0.05
    # Against the fine sphere scaled by 1.1: the coarse sphere's vertices (radius 1) are 0.1 away, its face
    # centres farther, so the Hausdorff distance is at least 0.1 and at most 0.1 + the coarse sag.
    far = surface_compute(v1, f1, 1.1 * v2, f2, samples=4000, seed=0)
    diag = np.linalg.norm(v1.max(0) - v1.min(0))
    sag = 1 - np.linalg.norm(v1[f1].mean(axis=1), axis=1).min()
    assert 0.1 / diag <= far["hausdorff"] <= (0.1 + sag) / diag + 1e-12


def test_hausdorff_is_symmetric_in_its_definition():
    v1, f1 = sphere(1)
    v2, f2 = flat_grid(3)
    a = surface_compute(v1, f1, v2, f2, samples=2000, seed=0)
    b = surface_compute(v2, f2, v1, f1, samples=2000, seed=0)
    # The same two one-sided maxima up to sampling; only the normalising diagonal differs.
    d1 = np.linalg.norm(v1.max(0) - v1.min(0))
    d2 = np.linalg.norm(v2.max(0) - v2.min(0))
    assert a["hausdorff"] * d1 == pytest.approx(b["hausdorff"] * d2, rel=0.1)


@pytest.mark.parametrize(("samples", "seed"), [(0, 0), (-5, 0), (10, -1), (2.5, 0), (True, 0)])
def test_bad_sampling_parameters_are_refused(samples, seed):
    v, f = sphere(0)
    with pytest.raises(MetricInputError, match=r"samples|seed"):
        surface_compute(v, f, v, f, samples=samples, seed=seed)


def test_per_vertex_map_of_the_surface_distances():
    from meshstudy.metrics import Reference

    v, f = flat_grid(4)
    w = v.copy()
    w[12, 2] = 0.2  # the middle vertex rises: its distance to the flat reference is 0.2
    w[0] += [0.1, 0.0, 0.0]  # a corner slides within the plane: distance 0
    per = Reference(v, f).per_element(w, "hausdorff")
    assert per.shape == (25,)
    assert per[12] == pytest.approx(0.2 / np.sqrt(2), rel=1e-12)
    assert per[0] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_array_equal(per, Reference(v, f).per_element(w, "surface_rms"))
