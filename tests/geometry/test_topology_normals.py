"""Edge topology, vertex adjacency, face and vertex normals (against trimesh and by hand)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshstudy.geometry.normals import face_normals, vertex_normals
from meshstudy.geometry.topology import edge_topology, referenced_vertices, vertex_adjacency
from tests.metrics.meshes import box, flat_grid, sphere


def test_closed_surface_has_only_interior_edges():
    v, f = sphere(2)
    topo = edge_topology(f)
    assert len(topo.edges) == 3 * len(f) // 2
    assert (topo.edge_face_count == 2).all() and len(topo.interior) == len(topo.edges)
    assert topo.n_inconsistent == 0 and topo.n_nonmanifold_edges == 0
    ref = trimesh.Trimesh(v, f, process=False)
    np.testing.assert_array_equal(topo.edges, np.unique(np.sort(ref.edges_unique, axis=1), axis=0))


def test_face_edges_and_interior_faces_are_consistent():
    _, f = flat_grid(3)
    topo = edge_topology(f)
    for k in range(len(f)):
        for c in range(3):
            assert sorted(topo.edges[topo.face_edges[k, c]].tolist()) == sorted([f[k, c], f[k, (c + 1) % 3]])
    for e, (a, b) in zip(topo.interior, topo.interior_faces, strict=True):
        assert a < b
        assert e in topo.face_edges[a] and e in topo.face_edges[b]
    boundary = (topo.edge_face_count == 1).sum()
    assert boundary == 4 * 3


def test_inconsistent_and_nonmanifold_edges_are_counted():
    _, f = flat_grid(2)
    f = f.copy()
    f[0] = f[0, ::-1]
    topo = edge_topology(np.vstack([f, f[1:2]]))  # face 1 twice: its edges get 3 faces (or 2 the same way)
    assert topo.n_inconsistent >= 1
    assert topo.n_nonmanifold_edges >= 1


def test_empty_faces():
    topo = edge_topology(np.zeros((0, 3), dtype=np.int64))
    assert topo.edges.shape == (0, 2) and topo.n_inconsistent == 0


def test_vertex_adjacency_and_referenced_vertices():
    _, f = box()
    adj = vertex_adjacency(f, 9)
    assert adj.shape == (9, 9) and (adj != adj.T).nnz == 0
    assert adj.sum() == 2 * 18  # 18 unique edges of the triangulated cube
    assert set(np.unique(adj.data)) == {1.0}
    mask = referenced_vertices(f, 9)
    assert mask[:8].all() and not mask[8]


def test_face_normals_and_validity_mask():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    normals, valid = face_normals(v, np.array([[0, 1, 2], [0, 1, 3]]))
    np.testing.assert_allclose(normals[0], [0, 0, 1])
    assert valid.tolist() == [True, False] and normals[1].tolist() == [0, 0, 0]


@pytest.mark.parametrize("mesh", [sphere(2), box()])
def test_vertex_normals_match_trimesh(mesh):
    v, f = mesh
    np.testing.assert_allclose(vertex_normals(v, f), trimesh.Trimesh(v, f, process=False).vertex_normals,
                               atol=1e-12)


def test_vertex_without_valid_face_gets_zero_normal():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 3, 3], [2, 0, 0]])
    n = vertex_normals(v, np.array([[0, 1, 2], [0, 1, 4]]))  # second face degenerate, vertex 3 unused
    np.testing.assert_allclose(n[:3], [[0, 0, 1]] * 3)
    assert n[3].tolist() == [0, 0, 0] and n[4].tolist() == [0, 0, 0]


@pytest.mark.parametrize("case", ["sphere", "grid", "flipped", "nonmanifold", "empty"])
def test_interior_edges_match_edge_topology(case):
    from meshstudy.geometry.topology import interior_edges

    _, f = sphere(2) if case == "sphere" else flat_grid(3)
    f = f.copy()
    if case == "flipped":
        f[0] = f[0, ::-1]
    if case == "nonmanifold":
        f = np.vstack([f, f[2:4], [[0, 1, 15]]])
    if case == "empty":
        f = np.zeros((0, 3), dtype=np.int64)
    full, lean = edge_topology(f), interior_edges(f)
    np.testing.assert_array_equal(lean.vertices.reshape(-1, 2), full.edges[full.interior])
    np.testing.assert_array_equal(lean.faces.reshape(-1, 2), full.interior_faces)
    np.testing.assert_array_equal(lean.inconsistent, full.inconsistent)
    assert lean.n_nonmanifold == full.n_nonmanifold_edges
    if case == "nonmanifold":
        assert lean.n_nonmanifold > 0
