"""Tiny analytic test meshes (generated, never downloaded): vertices (n, 3) float64, faces (m, 3) int64."""

from __future__ import annotations

import numpy as np
import trimesh


def sphere(subdivisions: int = 3, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere (closed, consistently oriented); 642 vertices at subdivisions=3."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.array(m.vertices, dtype=np.float64), np.array(m.faces, dtype=np.int64)


def box(divisions: int = 8, size: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed cube of edge ``size`` with each face split into ``divisions``^2 quads (two triangles each).

    Its 12 edges are sharp 90-degree creases; flat faces elsewhere. Vertices are merged along the creases
    so the mesh is watertight.
    """
    t = np.linspace(-size / 2, size / 2, divisions + 1)
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    offset = 0
    u, w = np.meshgrid(t, t, indexing="ij")
    grid_faces = []
    k = divisions + 1
    for i in range(divisions):
        for j in range(divisions):
            a, b, c, d = i * k + j, (i + 1) * k + j, (i + 1) * k + j + 1, i * k + j + 1
            grid_faces += [[a, b, c], [a, c, d]]
    gf = np.array(grid_faces)
    half = size / 2
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((k * k, 3))
            others = [d for d in range(3) if d != axis]
            p[:, axis] = sign * half
            p[:, others[0]] = u.ravel()
            p[:, others[1]] = w.ravel()
            # orient outward: (e0 x e1) must point along sign * axis
            e0 = np.zeros(3)
            e0[others[0]] = 1
            e1 = np.zeros(3)
            e1[others[1]] = 1
            flip = np.dot(np.cross(e0, e1), np.eye(3)[axis]) * sign < 0
            verts.append(p)
            faces.append((gf[:, ::-1] if flip else gf) + offset)
            offset += len(p)
    v = np.concatenate(verts)
    f = np.concatenate(faces)
    m = trimesh.Trimesh(v, f, process=False)
    m.merge_vertices()
    return np.array(m.vertices, dtype=np.float64), np.array(m.faces, dtype=np.int64)


def bumpy_plane(n: int = 30, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A square height field: the left half flat, the right half rough (random heights); open boundary."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = np.where(x > 0.5, rng.normal(0, 0.02, x.shape), 0.0)
    v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    f = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            f += [[a, b, c], [a, c, d]]
    return v, np.array(f, dtype=np.int64)


def blob(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A closed, smooth, irregular shape: an icosphere stretched to an ellipsoid (1, 0.7, 0.5) with a gentle
    low-frequency bump. Its triangles have distinct edge lengths and its vertex norms spread over a range."""
    v, f = sphere(subdivisions)
    bump = 1.0 + 0.15 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    return v * bump[:, None] * np.array([1.0, 0.7, 0.5]), f
