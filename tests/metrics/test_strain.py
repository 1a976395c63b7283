"""ASE and its variants: the known-answer cases of METRICS.md, invariances, nu != 0, d^4 vs d^2."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.metrics import MetricInputError, Reference, compute
from tests.metrics.meshes import box, flat_grid, rotation, sphere

ASE = ("ase", "ase_projected", "ase_weighted", "ase_projected_weighted")


def test_identity_gives_zero():
    v, f = sphere(2)
    values = compute(v, v, f, list(ASE))
    assert all(values[k] == 0.0 for k in ASE), values


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rigid_motion_gives_zero(seed):
    v, f = box()
    moved = v @ rotation(seed).T + np.array([3.0, -2.0, 0.5])
    values = compute(v, moved, f, ["ase", "ase_weighted"])
    assert values["ase"] < 1e-24 and values["ase_weighted"] < 1e-24, values


def test_large_rotation_is_not_strain():
    # A 90 degree rotation would read as large strain with the linear (small-strain) tensor.
    v, f = sphere(1)
    rot = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert compute(v, v @ rot.T, f, ["ase"])["ase"] < 1e-25


@pytest.mark.parametrize("s", [0.1, -0.05, 1e-3, 0.5])
def test_uniform_scaling_gives_s_squared(s):
    v, f = sphere(2)
    assert compute(v, (1 + s) * v, f, ["ase"])["ase"] == pytest.approx(s * s, rel=1e-12)


@pytest.mark.parametrize("s", [0.2, 1e-4, -0.1])
def test_stretch_of_flat_grid_gives_half_s_squared(s):
    v, f = flat_grid(6)
    w = v.copy()
    w[:, 0] *= 1 + s
    assert compute(v, w, f, ["ase"])["ase"] == pytest.approx(s * s / 2, rel=1e-12)


def test_stretch_along_any_axis_in_the_plane():
    v, f = flat_grid(5)
    theta = 0.3
    d = np.array([np.cos(theta), np.sin(theta), 0.0])
    w = v + 0.1 * np.outer(v @ d, d)
    assert compute(v, w, f, ["ase"])["ase"] == pytest.approx(0.01 / 2, rel=1e-12)


def test_cyclic_relabelling_of_corners_changes_nothing():
    v, f = sphere(2)
    rng = np.random.default_rng(3)
    w = v + 0.01 * rng.normal(size=v.shape)
    before = compute(v, w, f, list(ASE))
    for shift in (1, 2):
        after = compute(v, w, np.roll(f, shift, axis=1), list(ASE))
        for k in ASE:
            assert after[k] == pytest.approx(before[k], rel=1e-12), k


def test_scaling_both_meshes_changes_nothing():
    v, f = box()
    rng = np.random.default_rng(4)
    w = v + 0.02 * rng.normal(size=v.shape)
    before = compute(v, w, f, list(ASE))
    after = compute(7.5 * v, 7.5 * w, f, list(ASE))
    for k in ASE:
        assert after[k] == pytest.approx(before[k], rel=1e-10), k


def test_rigid_motion_of_both_changes_nothing():
    v, f = sphere(2)
    rng = np.random.default_rng(5)
    w = v + 0.01 * rng.normal(size=v.shape)
    rot, t = rotation(7), np.array([1.0, 2.0, 3.0])
    before = compute(v, w, f, list(ASE))
    after = compute(v @ rot.T + t, w @ rot.T + t, f, list(ASE))
    for k in ASE:
        assert after[k] == pytest.approx(before[k], rel=1e-9), k


def _independent_ase(v, w, f, E, nu):
    """ASE by SVD of Fg = Ds Dm^-1 in an explicit orthonormal frame of each reference triangle."""
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    g = E / (2 * (1 + nu))
    total_w = total_s = 0.0
    for i, j, k in f:
        x0, x1, x2 = v[i], v[j], v[k]
        e1 = x1 - x0
        n = np.cross(e1, x2 - x0)
        area = np.linalg.norm(n) / 2
        t1 = e1 / np.linalg.norm(e1)
        t2 = np.cross(n / np.linalg.norm(n), t1)
        frame = np.stack([t1, t2])  # (2, 3)
        dm = frame @ np.column_stack([x1 - x0, x2 - x0])
        ds = np.column_stack([w[j] - w[i], w[k] - w[i]])
        s = np.linalg.svd(ds @ np.linalg.inv(dm), compute_uv=False)
        eps = s - 1
        e3 = nu / (nu - 1) * eps.sum()
        tr = eps.sum() + e3
        total_w += area * (lam / 2 * tr**2 + g * (np.sum(eps**2) + e3**2))
        total_s += area
    return total_w / total_s


@pytest.mark.parametrize(("E", "nu"), [(1.0, 0.0), (1.0, 0.3), (2.5, 0.45), (0.7, 0.1)])
def test_general_material_matches_svd_in_a_frame(E, nu):
    v, f = sphere(1)
    w = v + 0.05 * np.random.default_rng(6).normal(size=v.shape)
    got = compute(v, w, f, ["ase"], E=E, nu=nu)["ase"]
    assert got == pytest.approx(_independent_ase(v, w, f, E, nu), rel=1e-10)


def test_nu_changes_the_value_for_area_change():
    v, f = sphere(1)
    w = 1.1 * v
    assert compute(v, w, f, ["ase"], nu=0.3)["ase"] != pytest.approx(compute(v, w, f, ["ase"])["ase"], rel=1e-3)


@pytest.mark.parametrize(("E", "nu"), [(0.0, 0.0), (-1.0, 0.0), (1.0, 0.5), (1.0, -0.1), (float("nan"), 0.0)])
def test_bad_material_is_refused_with_a_message(E, nu):
    v, f = sphere(0)
    with pytest.raises(MetricInputError, match=r"E|nu"):
        Reference(v, f, E=E, nu=nu)


def test_projection_removes_tangential_displacement():
    # Sliding the vertices of a flat grid within its plane is all tangential: projected ASE is 0.
    v, f = flat_grid(6)
    w = v.copy()
    w[:, 0] *= 1.1
    values = compute(v, w, f, ["ase", "ase_projected"])
    assert values["ase"] > 1e-3
    assert values["ase_projected"] == 0.0


def test_reference_vertex_normals_are_the_geometry_ones():
    from meshstudy.geometry.normals import vertex_normals

    v, f = box()
    np.testing.assert_allclose(Reference(v, f).vertex_normals, vertex_normals(v, f), atol=1e-15)


def test_projection_keeps_normal_displacement():
    v, f = flat_grid(6)
    w = v.copy()
    w[:, 2] += 0.01 * np.random.default_rng(11).normal(size=len(v))  # along the normal (z) only
    values = compute(v, w, f, ["ase", "ase_projected"])
    assert values["ase"] > 0
    assert values["ase_projected"] == pytest.approx(values["ase"], rel=1e-12)


def test_weights_raise_ase_at_sharp_edges_only():
    v, f = box()
    ref = Reference(v, f)
    # Every face of a cube has 90 degree neighbours: alpha = pi/2 is not < pi/2, so w = 1.
    assert np.all(ref.weights == 1.0)
    # Fold the cube's top into a wedge sharper than 90 degrees.
    w = v.copy()
    top = w[:, 2] > 0
    w[top, 0] *= 0.2
    sharp = Reference(w, f)
    assert sharp.weights.max() > np.pi / 2
    # Independently, with trimesh's face adjacency: w = largest normal angle to a neighbour if > pi/2, else 1.
    import trimesh

    tm = trimesh.Trimesh(w, f, process=False)
    maxphi = np.zeros(len(f))
    for (fa, fb), ang in zip(tm.face_adjacency, tm.face_adjacency_angles, strict=True):
        maxphi[fa] = max(maxphi[fa], ang)
        maxphi[fb] = max(maxphi[fb], ang)
    expected = np.where(maxphi > np.pi / 2, maxphi, 1.0)
    np.testing.assert_allclose(sharp.weights, expected, rtol=1e-12)
    assert (expected > 1).sum() >= 4
    noisy = w + 0.01 * np.random.default_rng(8).normal(size=w.shape)
    values = sharp.compute(noisy, ["ase", "ase_weighted"])
    assert values["ase_weighted"] > values["ase"]


def test_weights_of_a_flat_pair_are_one():
    v, f = flat_grid(3)
    assert np.all(Reference(v, f).weights == 1.0)


def _log_slope(v, f, normals, ds):
    rng = np.random.default_rng(9)
    noise = rng.normal(size=len(v))
    ref = Reference(v, f)
    values = [ref.compute(v + d * noise[:, None] * normals, ["ase"])["ase"] for d in ds]
    return np.polyfit(np.log(ds), np.log(values), 1)[0]


def test_normal_noise_grows_like_d4_on_flat_and_d2_on_curved():
    ds = np.array([1e-6, 1e-5, 1e-4])
    v, f = flat_grid(10)
    interior = (v[:, 0] > 0) & (v[:, 0] < 1) & (v[:, 1] > 0) & (v[:, 1] < 1)
    normals = np.zeros_like(v)
    normals[interior, 2] = 1.0
    flat = _log_slope(v, f, normals, ds)
    sv, sf = sphere(3)
    curved = _log_slope(sv, sf, sv / np.linalg.norm(sv, axis=1, keepdims=True), ds)
    assert flat == pytest.approx(4.0, abs=0.05)
    assert curved == pytest.approx(2.0, abs=0.05)


def test_tiny_flat_normal_noise_is_still_measured():
    # d = 1e-7 gives ASE ~ 1e-28: the cancellation-free strain keeps it (a naive form returns 0 or noise).
    v, f = flat_grid(4)
    w = v.copy()
    w[12, 2] = 1e-7
    value = compute(v, w, f, ["ase"])["ase"]
    w[12, 2] = 2e-7
    assert compute(v, w, f, ["ase"])["ase"] / value == pytest.approx(16.0, rel=1e-6)


def test_per_face_mean_is_the_metric():
    v, f = sphere(2)
    w = v + 0.01 * np.random.default_rng(10).normal(size=v.shape)
    ref = Reference(v, f)
    values = ref.compute(w, list(ASE))
    for name in ASE:
        per = ref.per_face(w, name)
        assert per.shape == (len(f),)
        assert np.dot(per, ref.area) / ref.area.sum() == pytest.approx(values[name], rel=1e-12)


def test_per_face_localises_the_strain():
    v, f = flat_grid(6)
    w = v.copy()
    w[24, 2] += 0.05
    per = Reference(v, f).per_face(w, "ase")
    touching = np.any(f == 24, axis=1)
    assert np.all(per[touching] > 0) and np.all(per[~touching] == 0)


def test_degenerate_reference_faces_are_left_out_and_counted():
    v, f = flat_grid(3)
    v = np.vstack([v, v[0], v[1]])  # two extra vertices
    n = len(v)
    f = np.vstack([f, [[n - 2, n - 1, 1]], [[0, 1, n - 1]]])  # collinear / repeated-point faces
    w = 1.1 * v
    ev = Reference(v, f).evaluate(w, ["ase"])
    assert ev.diagnostics.degenerate_faces == 2
    assert ev.values["ase"] == pytest.approx(0.01, rel=1e-12)
    per = Reference(v, f).per_face(w, "ase")
    assert np.isnan(per[-2:]).all() and np.isfinite(per[:-2]).all()


def test_collapsed_distorted_face_is_valid_input():
    v, f = flat_grid(1)
    w = v.copy()
    w[:, 1] = 0.0  # squash to a line: stretch 0 across
    value = compute(v, w, f, ["ase"])["ase"]
    assert np.isfinite(value) and value > 0.1


def test_all_degenerate_reference_is_undefined_with_reason():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    f = np.array([[0, 1, 2]])
    ev = Reference(v, f).evaluate(v * 2, ["ase"])
    assert np.isnan(ev.values["ase"])
    assert "degenerate" in ev.diagnostics.undefined["ase"]
