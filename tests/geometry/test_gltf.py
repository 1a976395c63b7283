"""GLB export for the viewer: order, normals, colours."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.geometry.gltf import read_glb, to_glb
from meshstudy.geometry.normals import vertex_normals
from tests.metrics.meshes import sphere


def test_round_trip_keeps_order_and_normals():
    v, f = sphere(2)
    v = v + 0.01 * np.random.default_rng(0).normal(size=v.shape)
    m = read_glb(to_glb(v, f))
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_allclose(m.vertices, v, atol=1e-6)
    np.testing.assert_allclose(m.vertex_normals, vertex_normals(v, f), atol=1e-5)


def test_vertex_colours():
    v, f = sphere(1)
    colours = np.random.default_rng(1).random((len(v), 3))
    m = read_glb(to_glb(v, f, vertex_colors=colours))
    np.testing.assert_array_equal(m.visual.vertex_colors[:, :3], np.round(colours * 255).astype(np.uint8))


def test_face_colours_unmerge_the_copy_in_face_order():
    v, f = sphere(1)
    colours = np.random.default_rng(2).integers(0, 256, size=(len(f), 4)).astype(np.uint8)
    m = read_glb(to_glb(v, f, face_colors=colours))
    assert len(m.vertices) == 3 * len(f)
    np.testing.assert_array_equal(m.faces, np.arange(3 * len(f)).reshape(-1, 3))
    np.testing.assert_allclose(m.vertices, v[f].reshape(-1, 3), atol=1e-6)
    np.testing.assert_array_equal(m.visual.vertex_colors, np.repeat(colours, 3, axis=0))


def test_bad_colour_shape_is_refused():
    v, f = sphere(0)
    with pytest.raises(ValueError, match=r"shape \(k, 3\) or \(k, 4\)"):
        to_glb(v, f, vertex_colors=np.zeros((len(v), 2)))
