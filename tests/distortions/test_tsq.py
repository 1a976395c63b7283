"""tsq: round trips, blind extraction, nothing on unmarked meshes, capacity, region, invariance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshstudy.distortions import get
from meshstudy.distortions.regions import region_mask
from meshstudy.distortions.registry import DistortionParameterError
from meshstudy.distortions.tsq import tsq_capacity, tsq_extract
from tests.distortions.meshes import blob, box, bumpy_plane, sphere

TSQ = get("tsq")


@pytest.fixture(scope="module")
def mesh() -> tuple[np.ndarray, np.ndarray]:
    return blob(4)


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"message": "Bian, Hu, Martin 2009"},
        {"message_hex": "00ff10c0ffee"},
        {"message": "é✓ unicode"},
        {"message": "x" * 255},
        {"message": "small step", "step": 0.0005},
    ],
)
def test_round_trip_reads_the_message_back_exactly(params: dict, mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = TSQ.apply(v, f, params, seed=1)
    p = TSQ.validate_params(params)
    found = tsq_extract(out, f, step=p.step)  # type: ignore[attr-defined]
    assert found.message == p.payload()  # type: ignore[attr-defined]


@pytest.mark.parametrize("make", [lambda: blob(4), lambda: sphere(4), lambda: box(10), lambda: bumpy_plane(40)])
def test_unmarked_meshes_give_nothing(make) -> None:  # type: ignore[no-untyped-def]
    v, f = make()
    found = tsq_extract(v, f)
    assert found.message is None


def test_other_distortions_are_not_read_as_watermarks(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    for name, params in [("noise", {"amplitude": 0.001}), ("quantize", {"bits": 8}), ("cho", {"message": "hi"})]:
        assert tsq_extract(get(name).apply(v, f, params, seed=2), f).message is None, name


def test_the_wrong_key_reads_nothing(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = TSQ.apply(v, f, {"message": "secret", "step": 0.004}, seed=1)
    assert tsq_extract(out, f, step=0.004).message == b"secret"
    assert tsq_extract(out, f, step=0.003).message is None


def test_similarity_invariant(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = TSQ.apply(v, f, {"message": "rotate me"}, seed=1)
    moved = 3.7 * Rotation.from_euler("xyz", [30, -50, 110], degrees=True).apply(out) + [5.0, -2.0, 1.0]
    assert tsq_extract(moved, f).message == b"rotate me"


def test_survives_float32_export(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = TSQ.apply(v, f, {"message": "glb"}, seed=1)
    assert tsq_extract(out.astype(np.float32).astype(np.float64), f).message == b"glb"


def test_more_primitives_repeat_the_message_and_move_more(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    few = TSQ.apply(v, f, {"message": "hi"}, seed=1)  # 4 primitives: (2 + 5 bytes + 1 pad) / 2
    many = TSQ.apply(v, f, {"message": "hi", "primitives": 40}, seed=1)
    assert (few != v).any(axis=1).sum() <= 4 * 3
    assert (many != v).any(axis=1).sum() > 100
    found = tsq_extract(many, f)
    assert found.message == b"hi" and found.copies == 10 and found.candidates == 40


def test_only_apexes_move_in_their_own_plane(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    out = TSQ.apply(v, f, {"message": "plane", "step": 0.002}, seed=4)
    moved = np.flatnonzero((out != v).any(axis=1))
    # each moved vertex stays within 8 steps (both axes) of its base: a small move relative to the edges
    e = np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1).mean()
    assert np.linalg.norm(out[moved] - v[moved], axis=1).max() < 16 * 0.002 * 1.5 * e


def test_region_restricts_the_primitives(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    mask = region_mask(v, f, {"kind": "ball", "center": 10, "radius": 0.25})
    out = TSQ.apply(v, f, {"message": "here", "primitives": 8}, seed=3, mask=mask)
    assert np.array_equal(out[~mask], v[~mask])
    assert tsq_extract(out, f).message == b"here"


def test_capacity_and_too_much_data(mesh: tuple[np.ndarray, np.ndarray]) -> None:
    v, f = mesh
    cap = tsq_capacity(v, f)
    assert 100 < cap.primitives < len(f) // 4 and cap.message_bytes == 255
    small = region_mask(v, f, {"kind": "ball", "center": 10, "radius": 0.05})
    small_cap = tsq_capacity(v, f, small)
    assert small_cap.primitives < 20 and small_cap.message_bytes == max(0, 2 * small_cap.primitives - 5)
    with pytest.raises(DistortionParameterError, match="the region offers only"):
        TSQ.apply(v, f, {"message": "much too long for so small a region"}, seed=1, mask=small)
    with pytest.raises(DistortionParameterError, match="needs 8 primitives"):
        TSQ.apply(v, f, {"message": "0123456789", "primitives": 3})
    assert tsq_capacity(*box(8)).primitives == 0  # right isosceles triangles: no unambiguous edge order
