"""A chess king: a turned body (surface of revolution about +y) with a cross on top, about 12,000 triangles.

The paper's experiment I used a chess king of 12,170 triangles that is not publicly available; this one has
the same role and size. The body is one closed surface of revolution (base with a bevel and rings, a tapering
stem, a collar, a flared crown, a dome and a knob); the cross is a second closed surface (a subdivided
union of cubes) whose foot is sunk into the knob, so the mesh is two watertight, outward-oriented
components that overlap inside the knob. Height 1 (model units), y up (the glTF convention), centred on
its bounding box.
"""

from __future__ import annotations

import numpy as np

from meshstudy.geometry.mesh import Mesh
from meshstudy.shapes._build import resample_polyline, revolve, voxel_surface
from meshstudy.shapes.registry import register

# (radius, height) of the body's outline in millimetres of a real piece, from the bottom centre to the
# top of the knob.
_OUTLINE_MM = [
    (0.0, 0.0), (20.0, 0.0), (20.0, 3.0), (18.5, 5.0), (19.0, 6.5), (16.0, 9.0), (13.0, 11.0), (12.5, 13.0),
    (10.0, 16.0), (7.5, 30.0), (7.0, 40.0), (8.0, 46.0), (11.0, 48.0), (11.0, 50.0), (8.5, 51.5), (8.0, 53.0),
    (13.0, 66.0), (13.5, 68.0), (12.0, 69.0), (9.0, 71.0), (5.0, 72.5), (2.6, 73.6),
]
_KNOB_CENTRE_MM, _KNOB_RADIUS_MM = 76.0, 3.2
_SEGMENTS = 64  # vertices per ring
_ROWS = 93  # profile samples, poles included: 2 * 64 * 91 = 11,648 body triangles (+ 468 for the cross)
_CROSS_CELL_MM = 3.0
_CROSS_FOOT_MM = 78.0  # inside the knob: the sphere's radius there is 2.5 mm > the cross's half-diagonal 2.1 mm


def _profile() -> np.ndarray:
    # The knob: a sphere from where the neck meets it up to its top pole.
    start = np.arcsin((73.6 - _KNOB_CENTRE_MM) / _KNOB_RADIUS_MM)
    phi = np.linspace(start, np.pi / 2, 12)[1:]
    knob = np.column_stack([_KNOB_RADIUS_MM * np.cos(phi), _KNOB_CENTRE_MM + _KNOB_RADIUS_MM * np.sin(phi)])
    knob[-1, 0] = 0.0
    outline = np.vstack([np.array(_OUTLINE_MM), knob])
    prof = resample_polyline(outline, _ROWS, smoothing=2)
    prof[0] = (0.0, 0.0)
    prof[-1, 0] = 0.0
    return prof


def _cross() -> tuple[np.ndarray, np.ndarray]:
    occ = np.zeros((3, 1, 4), dtype=bool)  # (x, depth, up) in cells
    occ[1, 0, :] = True  # the upright
    occ[:, 0, 2] = True  # the arms
    v, f = voxel_surface(occ, subdivisions=3)
    v = v * _CROSS_CELL_MM
    # cells (x, depth, up) -> model (x, y up, z), keeping a right-handed frame: (x, d, u) -> (x, u, -d)
    v = np.column_stack([v[:, 0] - 1.5 * _CROSS_CELL_MM, v[:, 2] + _CROSS_FOOT_MM, -(v[:, 1] - 0.5 * _CROSS_CELL_MM)])
    return v, f


@register("chess_king", "1", "chess king: surface of revolution with a cross on top, 12,116 triangles")
def chess_king() -> Mesh:
    body_v, body_f = revolve(_profile(), _SEGMENTS)
    cross_v, cross_f = _cross()
    vertices = np.vstack([body_v, cross_v])
    faces = np.vstack([body_f, cross_f + len(body_v)])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    vertices = (vertices - (lo + hi) / 2) / (hi[1] - lo[1])
    return Mesh(vertices, faces, source="shape:chess_king")
