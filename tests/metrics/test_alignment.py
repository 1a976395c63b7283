"""Optional rigid pre-alignment (Kabsch): off by default, removes a rigid motion when asked."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.metrics import compute
from tests.metrics.meshes import box, rotation, sphere


def test_alignment_removes_a_rigid_motion():
    v, f = sphere(2)
    w = v + 0.01 * np.random.default_rng(0).normal(size=v.shape)
    moved = w @ rotation(3).T + np.array([4.0, -1.0, 2.0])
    aligned = compute(v, moved, f, ["rms", "ase_projected", "ase", "fnvang"], align=True)
    plain = compute(v, w, f, ["rms", "ase_projected", "ase", "fnvang"])
    unaligned = compute(v, moved, f, ["rms"])
    assert unaligned["rms"] > 1.0
    # The best rigid fit of a noisy copy is not exactly the identity, so rms can only get smaller.
    assert aligned["rms"] <= plain["rms"] + 1e-12 and aligned["rms"] == pytest.approx(plain["rms"], rel=0.05)
    assert aligned["ase_projected"] == pytest.approx(plain["ase_projected"], rel=0.1)
    assert aligned["ase"] == pytest.approx(plain["ase"], rel=1e-9)  # ASE ignores rigid motion anyway
    assert aligned["fnvang"] == pytest.approx(plain["fnvang"], rel=1e-9)


def test_alignment_of_an_exact_copy_gives_zero():
    v, f = box()
    moved = v @ rotation(5).T + 3.0
    values = compute(v, moved, f, ["rms", "max_disp"], align=True)
    assert values["rms"] < 1e-12 and values["max_disp"] < 1e-12


def test_alignment_is_off_by_default_and_inputs_unchanged():
    v, f = box()
    moved = v + 1.0
    before = moved.copy()
    assert compute(v, moved, f, ["max_disp"])["max_disp"] == pytest.approx(np.sqrt(3) / np.sqrt(3))
    compute(v, moved, f, ["max_disp"], align=True)
    np.testing.assert_array_equal(moved, before)
