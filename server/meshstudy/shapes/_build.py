"""Building blocks of the procedural shapes: surfaces of revolution and subdivided voxel surfaces.

Both return ``(vertices (n, 3) float64, faces (m, 3) int64)`` that are watertight and consistently oriented
with outward normals (counter-clockwise seen from outside), so the shapes built from them are too.
"""

from __future__ import annotations

import numpy as np


def resample_polyline(points: np.ndarray, count: int, smoothing: int = 0) -> np.ndarray:
    """``count`` points at equal arc length along the polyline ``points`` (k, 2), ends kept.

    ``smoothing`` rounds corners by that many passes of a [1, 2, 1] / 4 filter on the interior points
    (the ends stay fixed), then resamples again so the spacing stays even.
    """
    p = np.asarray(points, dtype=np.float64)
    out = _resample(p, count)
    for _ in range(smoothing):
        out[1:-1] = 0.25 * out[:-2] + 0.5 * out[1:-1] + 0.25 * out[2:]
    return _resample(out, count) if smoothing else out


def _resample(p: np.ndarray, count: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def revolve(profile: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed surface of revolution about the y axis.

    ``profile`` (k, 2) holds (radius, height) pairs from the bottom pole to the top pole: the first and last
    radius must be 0 (the poles), the others > 0. ``segments`` vertices per ring. Returns
    ``2 * segments * (k - 2)`` triangles; vertex 0 is the bottom pole, the last vertex the top pole.
    """
    prof = np.asarray(profile, dtype=np.float64)
    r, y = prof[:, 0], prof[:, 1]
    if r[0] != 0 or r[-1] != 0 or np.any(r[1:-1] <= 0):
        raise ValueError("profile radii must be 0 at both ends and positive in between")
    rings = len(prof) - 2
    theta = 2 * np.pi * np.arange(segments) / segments
    ring_r, ring_y = r[1:-1, None], y[1:-1, None]
    ring = np.stack(
        [ring_r * np.cos(theta), np.broadcast_to(ring_y, (rings, segments)), -ring_r * np.sin(theta)], axis=2
    ).reshape(-1, 3)
    vertices = np.vstack([[0.0, y[0], 0.0], ring, [0.0, y[-1], 0.0]])
    top = len(vertices) - 1

    def idx(row: np.ndarray | int, col: np.ndarray) -> np.ndarray:
        return 1 + np.asarray(row) * segments + col % segments

    j = np.arange(segments)
    faces = [np.column_stack([np.zeros(segments, np.int64), idx(0, j + 1), idx(0, j)])]
    for i in range(rings - 1):
        a, b, c, d = idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)
        faces.append(np.column_stack([a, b, c]))
        faces.append(np.column_stack([a, c, d]))
    faces.append(np.column_stack([np.full(segments, top), idx(rings - 1, j), idx(rings - 1, j + 1)]))
    return vertices, np.vstack(faces).astype(np.int64)


def voxel_surface(occupied: np.ndarray, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of a union of unit cubes, each square face cut into ``subdivisions``² pairs of triangles.

    ``occupied`` (X, Y, Z) bool: cell (i, j, k) is the cube [i, i+1] x [j, j+1] x [k, k+1]. Cells that touch
    only along an edge or at a corner would make a non-manifold surface: the caller avoids them. Vertices are
    shared through their lattice coordinates, so the surface is watertight; their order is lexicographic in
    (x, y, z), hence deterministic. Coordinates are in cell units.
    """
    occ = np.pad(np.asarray(occupied, dtype=bool), 1)
    s = int(subdivisions)
    quads: list[np.ndarray] = []  # (q, 4, 3) integer lattice corners, counter-clockwise seen from outside
    grid_u, grid_w = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
    u, w = grid_u.reshape(-1), grid_w.reshape(-1)
    for d in range(3):
        a, b = (d + 1) % 3, (d + 2) % 3
        ea, eb = np.eye(3, dtype=np.int64)[a], np.eye(3, dtype=np.int64)[b]
        here = occ
        before = np.roll(occ, 1, axis=d)  # the cell on the -d side of each cell
        for sign, exposed in ((+1, before & ~here), (-1, here & ~before)):
            # exposed[c]: the face between cell c - e_d and cell c is on the surface; its outward normal is
            # +d when the solid cell is on the -d side, -d otherwise.
            cells = np.argwhere(exposed) - 1  # undo the padding
            if len(cells) == 0:
                continue
            origin = cells[:, None, :] * s + u[None, :, None] * ea + w[None, :, None] * eb  # (k, s*s, 3)
            c00, c10, c11, c01 = origin, origin + ea, origin + ea + eb, origin + eb
            corners = np.stack([c00, c10, c11, c01], axis=2).reshape(-1, 4, 3)
            if sign < 0:
                corners = corners[:, ::-1]
            quads.append(corners)
    allq = np.concatenate(quads)
    lattice, inverse = np.unique(allq.reshape(-1, 3), axis=0, return_inverse=True)
    q = inverse.reshape(-1, 4)
    # Alternate the diagonal in a checkerboard so the triangulation has no preferred direction.
    parity = allq[:, 0].sum(axis=1) % 2 == 0
    t1 = np.where(parity[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(parity[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    faces = np.stack([t1, t2], axis=1).reshape(-1, 3).astype(np.int64)
    return lattice.astype(np.float64) / s, faces
