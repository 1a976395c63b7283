"""Face and vertex normals, with an explicit validity mask for degenerate faces."""

from __future__ import annotations

import numpy as np

# Relative tolerance for "zero area": a face whose doubled area is below DEGENERATE_RTOL * diag**2 is
# degenerate. One documented place, used by normals and metrics alike.
DEGENERATE_RTOL = 1e-14


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(X1 - X0) x (X2 - X0)`` per face, shape (m, 3): twice the area times the unit normal."""
    v0 = vertices[faces[:, 0]]
    return np.cross(vertices[faces[:, 1]] - v0, vertices[faces[:, 2]] - v0)


def degenerate_tolerance(vertices: np.ndarray) -> float:
    """The doubled-area threshold below which a face counts as degenerate, relative to the mesh size."""
    if len(vertices) == 0:
        return 0.0
    diag2 = float(np.sum((vertices.max(axis=0) - vertices.min(axis=0)) ** 2))
    return DEGENERATE_RTOL * diag2


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals ``(m, 3)`` and a validity mask ``(m,)``; degenerate faces get a zero normal."""
    cross = face_cross(vertices, faces)
    norm = np.linalg.norm(cross, axis=1)
    valid = norm > degenerate_tolerance(vertices)
    normals = np.zeros_like(cross)
    normals[valid] = cross[valid] / norm[valid, None]
    return normals, valid


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted unit vertex normals ``(n, 3)`` (as trimesh's ``vertex_normals``).

    Each face adds its unit normal times its interior angle at the corner. A vertex that no valid face
    touches gets a zero vector, which callers treat as "no normal".
    """
    n = len(vertices)
    normals, valid = face_normals(vertices, faces)
    f = faces[valid]
    fn = normals[valid]
    tri = vertices[f]  # (k, 3, 3)
    angles = np.empty((len(f), 3))
    for c in range(3):
        a = tri[:, (c + 1) % 3] - tri[:, c]
        b = tri[:, (c + 2) % 3] - tri[:, c]
        angles[:, c] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    out = np.zeros((n, 3))
    for c in range(3):
        _accumulate(out, f[:, c], fn * angles[:, c, None])
    length = np.linalg.norm(out, axis=1)
    ok = length > 0
    out[ok] /= length[ok, None]
    out[~ok] = 0.0
    return out


def _accumulate(out: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``np.add.at`` for large arrays, via bincount (an order of magnitude faster)."""
    n = len(out)
    for d in range(out.shape[1]):
        out[:, d] += np.bincount(index, weights=values[:, d], minlength=n)
