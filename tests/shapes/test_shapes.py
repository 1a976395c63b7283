"""Every procedural shape: deterministic, watertight, consistently and outward oriented, no zero-area face."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshstudy.errors import UnknownNameError
from meshstudy.geometry.mesh import Mesh
from meshstudy.geometry.topology import edge_topology
from meshstudy.shapes import all_shapes, get
from meshstudy.shapes._build import revolve, voxel_surface

NAMES = sorted(all_shapes())


def test_the_three_promised_shapes_are_registered() -> None:
    assert {"chess_king", "blob", "bracket"} <= set(NAMES)
    for shape in all_shapes().values():
        assert shape.version and shape.description


@pytest.fixture(params=NAMES)
def shape_mesh(request: pytest.FixtureRequest) -> tuple[str, Mesh]:
    return request.param, get(request.param)()


def _trimesh(mesh: Mesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.array(mesh.vertices), np.array(mesh.faces), process=False)


def test_deterministic(shape_mesh: tuple[str, Mesh]) -> None:
    name, mesh = shape_mesh
    fresh = all_shapes()[name].build()  # bypass the cache: a second, independent build
    assert np.array_equal(fresh.vertices, mesh.vertices)
    assert np.array_equal(fresh.faces, mesh.faces)


def test_watertight_and_consistently_oriented(shape_mesh: tuple[str, Mesh]) -> None:
    _, mesh = shape_mesh
    tm = _trimesh(mesh)
    assert tm.is_watertight
    assert tm.is_winding_consistent
    topo = edge_topology(mesh.faces)
    assert (topo.edge_face_count == 2).all()
    assert topo.n_inconsistent == 0


def test_outward_normals(shape_mesh: tuple[str, Mesh]) -> None:
    _, mesh = shape_mesh
    tm = _trimesh(mesh)
    assert tm.volume > 0
    # Each closed component encloses positive volume (a flipped component would subtract from the total).
    for part in tm.split(only_watertight=False):
        assert part.volume > 0


def test_every_face_has_positive_area_and_every_vertex_is_used(shape_mesh: tuple[str, Mesh]) -> None:
    _, mesh = shape_mesh
    area = _trimesh(mesh).area_faces
    assert area.min() > 1e-3 * area.mean()
    assert len(np.unique(mesh.faces)) == mesh.n_vertices
    # No two vertices at the same place (a seam left open would hide behind that).
    assert len(np.unique(mesh.vertices.round(12), axis=0)) == mesh.n_vertices


def test_size_and_frame(shape_mesh: tuple[str, Mesh]) -> None:
    _, mesh = shape_mesh
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert np.allclose((lo + hi) / 2, 0, atol=1e-12)
    assert 0.99 < (hi - lo).max() < 1.01


def test_chess_king_is_about_the_papers_size_and_stands_up() -> None:
    mesh = get("chess_king")()
    assert 11_000 <= mesh.n_faces <= 13_000  # the paper's king: 12,170 triangles
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    assert extent[1] == extent.max()  # y is up
    # A surface of revolution: the body's rings are circles around the y axis.
    ring = mesh.vertices[1:65]
    assert np.allclose(np.ptp(ring[:, 1]), 0)
    assert np.allclose(np.hypot(ring[:, 0], ring[:, 2]), np.hypot(ring[0, 0], ring[0, 2]))


def test_bracket_has_sharp_creases_and_no_right_angles() -> None:
    mesh = get("bracket")()
    tm = _trimesh(mesh)
    # interior dihedral angle = pi - angle between the two face normals
    interior = np.pi - tm.face_adjacency_angles
    creases = interior[interior < np.pi - 1e-6]
    assert len(creases) > 100
    assert (creases < np.radians(80)).sum() > 50  # sharp creases, where the edge weights act
    assert np.abs(creases - np.pi / 2).min() > np.radians(5)  # none on the weights' pi/2 threshold


def test_blob_is_smooth() -> None:
    tm = _trimesh(get("blob")())
    assert tm.face_adjacency_angles.max() < np.radians(15)


def test_unknown_shape_lists_the_known_ones() -> None:
    with pytest.raises(UnknownNameError, match=r"known shapes: .*chess_king"):
        get("queen")


def test_revolve_rejects_an_open_profile() -> None:
    with pytest.raises(ValueError, match="radii must be 0 at both ends"):
        revolve(np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 2.0]]), 8)


def test_voxel_surface_of_one_cube() -> None:
    v, f = voxel_surface(np.ones((1, 1, 1), dtype=bool), subdivisions=2)
    tm = trimesh.Trimesh(v, f, process=False)
    assert len(f) == 6 * 2 * 2 * 2
    assert tm.is_watertight and tm.is_winding_consistent
    assert np.isclose(tm.volume, 1.0)
