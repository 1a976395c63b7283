"""Tiny analytic meshes for the metric tests (generated, never downloaded)."""

from __future__ import annotations

import numpy as np
import trimesh


def flat_grid(n: int = 8, size: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n-cell grid in the z = 0 plane, two triangles per cell: ((n+1)^2, 3) vertices, (2 n^2, 3) faces."""
    xs = np.linspace(0.0, size, n + 1)
    x, y = np.meshgrid(xs, xs, indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return v, f


def sphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere: vertices (n, 3), faces (m, 3), outward orientation."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.array(s.vertices, dtype=np.float64), np.array(s.faces, dtype=np.int64)


def box() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube with sharp 90-degree edges (where edge weights matter)."""
    s = trimesh.creation.box()
    return np.array(s.vertices, dtype=np.float64), np.array(s.faces, dtype=np.int64)


def rotation(seed: int = 0) -> np.ndarray:
    """A random proper rotation matrix (3, 3) from a seeded generator."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q
