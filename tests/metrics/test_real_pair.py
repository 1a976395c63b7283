"""The real conforming Bimba pair (../shared/data/pairs): loads, conforms, finite metric values."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.geometry import check_conforming, load_mesh
from meshstudy.metrics import Reference, all_metrics
from tests.conftest import shared_file

pytestmark = pytest.mark.shared_data


@pytest.fixture(scope="module")
def bimba():
    ref = load_mesh(shared_file("pairs/bimba_original.off"))
    dist = load_mesh(shared_file("pairs/bimba_deformed.obj"))
    return ref, dist


def test_bimba_loads_and_conforms(bimba):
    ref, dist = bimba
    assert (ref.n_vertices, ref.n_faces) == (8857, 17710)
    assert (dist.n_vertices, dist.n_faces) == (8857, 17710)
    check_conforming(ref, dist)
    np.testing.assert_array_equal(ref.faces, dist.faces)


def test_bimba_gives_finite_values_for_every_metric(bimba):
    ref, dist = bimba
    r = Reference(ref.vertices, ref.faces, samples=5000)
    ev = r.evaluate(dist.vertices, list(all_metrics()))
    assert ev.diagnostics.undefined == {}
    for name, value in ev.values.items():
        assert np.isfinite(value) and value > 0, (name, value)
    # Its README: max displacement 1.114e-3 of the bounding-box diagonal, RMS 5.40e-4.
    assert ev.values["max_disp"] == pytest.approx(1.114e-3, rel=1e-3)
    assert ev.values["rms"] == pytest.approx(5.40e-4, rel=1e-2)
    # A small distortion: the sampled Hausdorff distance cannot exceed the largest vertex displacement by much.
    assert ev.values["hausdorff"] <= ev.values["max_disp"] * 1.01
