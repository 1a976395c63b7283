"""quantize: on the lattice, bounded error, nothing merged."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.distortions import get
from meshstudy.distortions.quantize import QuantizeParams, quantization_lattice
from tests.distortions.meshes import blob

QUANTIZE = get("quantize")


@pytest.mark.parametrize("cells", ["cube", "per_axis"])
@pytest.mark.parametrize("bits", [4, 8, 12])
def test_lands_on_the_lattice(bits: int, cells: str) -> None:
    v, f = blob(3)
    out = QUANTIZE.apply(v, f, {"bits": bits, "cells": cells})
    lo, step = quantization_lattice(v, f, QuantizeParams(bits=bits, cells=cells))  # type: ignore[arg-type]
    k = (out - lo) / step
    assert np.allclose(k, np.round(k), atol=1e-6)
    assert k.min() >= -1e-9 and k.max() <= 2**bits - 1 + 1e-9
    assert np.all(np.abs(out - v) <= step / 2 * (1 + 1e-9))
    if cells == "per_axis":  # every axis uses its full range of levels
        assert np.allclose(k.max(axis=0), 2**bits - 1)


def test_cube_cells_share_one_step() -> None:
    v, f = blob(3)
    _, step = quantization_lattice(v, f, QuantizeParams(bits=8))
    assert step[0] == step[1] == step[2] == pytest.approx((v.max(0) - v.min(0)).max() / 255)


def test_coarse_quantisation_keeps_every_vertex() -> None:
    v, f = blob(3)
    out = QUANTIZE.apply(v, f, {"bits": 3})
    assert out.shape == v.shape
    # many vertices now coincide, and still none was merged or dropped
    assert len(np.unique(out, axis=0)) < len(v)


def test_more_bits_smaller_error() -> None:
    v, f = blob(3)
    errors = [np.abs(QUANTIZE.apply(v, f, {"bits": b}) - v).max() for b in (6, 10, 14)]
    assert errors[0] > errors[1] > errors[2]
