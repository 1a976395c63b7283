"""The mesh type shared by every layer: float64 vertices and int64 triangle faces, nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


def as_vertices(vertices: npt.ArrayLike, what: str = "vertices") -> np.ndarray:
    """Return ``vertices`` as a C-contiguous ``(n, 3)`` float64 array (a copy only when needed).

    Raises ValueError naming ``what`` when the shape is wrong or a coordinate is not finite.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{what} must have shape (n, 3), got {v.shape}")
    if not np.isfinite(v).all():
        bad = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
        raise ValueError(f"{what} contain a non-finite coordinate (first at vertex {bad}): {v[bad].tolist()}")
    return v


def as_faces(faces: npt.ArrayLike, n_vertices: int, what: str = "faces") -> np.ndarray:
    """Return ``faces`` as a C-contiguous ``(m, 3)`` int64 array with every index in ``[0, n_vertices)``."""
    f = np.asarray(faces)
    if f.size == 0:
        f = f.reshape(0, 3)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"{what} must have shape (m, 3) (triangles), got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.mod(f, 1) == 0):
            raise ValueError(f"{what} must hold integer vertex indices")
    f = np.ascontiguousarray(f, dtype=np.int64)
    if f.size:
        lo, hi = int(f.min()), int(f.max())
        if lo < 0 or hi >= n_vertices:
            row = int(np.flatnonzero(((f < 0) | (f >= n_vertices)).any(axis=1))[0])
            raise ValueError(
                f"{what}: face {row} = {f[row].tolist()} refers to a vertex outside 0..{n_vertices - 1}"
            )
    return f


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh: ``vertices`` (n, 3) float64 and ``faces`` (m, 3) int64, both read-only.

    Vertex i stays vertex i: nothing here merges, drops or reorders, so two meshes of one model stay in
    correspondence. ``source`` names where the mesh came from, for error messages.
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str = "<array>"

    def __post_init__(self) -> None:
        v = as_vertices(self.vertices, f"{self.source}: vertices").copy()
        f = as_faces(self.faces, len(v), f"{self.source}: faces").copy()
        v.flags.writeable = False
        f.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def with_vertices(self, vertices: npt.ArrayLike, source: str | None = None) -> Mesh:
        """A new mesh with the same faces and new vertex positions (same count)."""
        v = as_vertices(vertices)
        if v.shape != self.vertices.shape:
            raise ValueError(f"new vertices have shape {v.shape}, expected {self.vertices.shape}")
        return Mesh(v, self.faces, source or self.source)

    def bounding_box_diagonal(self) -> float:
        """Diagonal of the axis-aligned bounding box of the vertices that faces reference."""
        used = self.vertices[np.unique(self.faces)] if self.n_faces else self.vertices
        if len(used) == 0:
            return 0.0
        return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))

    def __repr__(self) -> str:
        return f"Mesh({self.source!r}, {self.n_vertices} vertices, {self.n_faces} faces)"
