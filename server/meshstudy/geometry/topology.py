"""Adjacency of triangle meshes: edges, interior edges with their two faces, vertex neighbours."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class EdgeTopology:
    """Undirected edges of a triangle mesh and, for interior ones, the two faces they join.

    - ``edges``: (e, 2) sorted vertex pairs, unique.
    - ``face_edges``: (m, 3) index into ``edges`` of edge (corner c, corner c+1) of each face.
    - ``edge_face_count``: (e,) number of faces using each edge (1 = boundary, 2 = interior, >2 = non-manifold).
    - ``interior``: (k,) indices of edges shared by exactly two faces.
    - ``interior_faces``: (k, 2) the two faces of each interior edge.
    - ``inconsistent``: (k,) True where both faces traverse the shared edge in the same direction.
    """

    edges: np.ndarray
    face_edges: np.ndarray
    edge_face_count: np.ndarray
    interior: np.ndarray
    interior_faces: np.ndarray
    inconsistent: np.ndarray

    @property
    def n_inconsistent(self) -> int:
        return int(self.inconsistent.sum())

    @property
    def n_nonmanifold_edges(self) -> int:
        return int((self.edge_face_count > 2).sum())


def edge_topology(faces: np.ndarray) -> EdgeTopology:
    """Build :class:`EdgeTopology` for ``faces`` (m, 3) in O(m log m)."""
    m = len(faces)
    directed = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)  # (3m, 2)
    undirected = np.sort(directed, axis=1)
    edges, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    face_edges = inverse.reshape(m, 3)
    interior = np.flatnonzero(counts == 2)
    # For each directed half-edge, its face; group the half-edges by edge to find the pairs.
    order = np.argsort(inverse, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    first = order[starts[interior]]
    second = order[starts[interior] + 1]
    interior_faces = np.column_stack([first // 3, second // 3])
    inconsistent = directed[first, 0] == directed[second, 0]
    return EdgeTopology(edges, face_edges, counts, interior, interior_faces, inconsistent)


def vertex_adjacency(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency matrix (n, n) of the mesh edges, as CSR."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    rows = np.concatenate([directed[:, 0], directed[:, 1]])
    cols = np.concatenate([directed[:, 1], directed[:, 0]])
    adj = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    adj.data[:] = 1.0  # duplicates were summed
    return adj


def referenced_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Boolean mask (n,) of the vertices that at least one face uses."""
    mask = np.zeros(n_vertices, dtype=bool)
    mask[faces.reshape(-1)] = True
    return mask
