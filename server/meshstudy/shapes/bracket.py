"""An angle bracket: flat faces and sharp creases, where the edge-weighted ASE matters.

An L of two plates (a base and an upright) with two square holes through each, made as a subdivided union
of cubes and then sheared, so that its creases are sharp (interior dihedral angles of about 59 and 76
degrees, which the edge weights single out: they weight faces at creases under 90 degrees) or obtuse, and
none is a right angle (a crease of exactly 90 degrees sits on the weights' threshold, where round-off would
decide). Watertight, outward-oriented, genus 4. Largest extent 1 (model units), y up, centred on its bounding
box.
"""

from __future__ import annotations

import numpy as np

from meshstudy.geometry.mesh import Mesh
from meshstudy.shapes._build import voxel_surface
from meshstudy.shapes.registry import register

_SUBDIVISIONS = 4
# Shear applied to the cell coordinates (x along the bracket, y across the base, z up): x += 0.6 z, y += 0.25 z.
_SHEAR = np.array([[1.0, 0.0, 0.6], [0.0, 1.0, 0.25], [0.0, 0.0, 1.0]])


def _cells() -> np.ndarray:
    occ = np.zeros((10, 6, 7), dtype=bool)  # (x, y, z)
    occ[:, :, 0] = True  # base plate
    occ[:, 0, :] = True  # upright plate
    for x0 in (2, 6):
        occ[x0 : x0 + 2, 3:5, 0] = False  # holes through the base
        occ[x0 : x0 + 2, 0, 3:5] = False  # holes through the upright
    return occ


@register("bracket", "1", "sheared angle bracket with holes: flat faces, sharp and obtuse creases, ~9,000 triangles")
def bracket() -> Mesh:
    v, f = voxel_surface(_cells(), _SUBDIVISIONS)
    v = v @ _SHEAR.T  # determinant 1: orientation and watertightness are kept
    v = v[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0])  # (x, y, z up) -> (x, y up, z) keeping handedness
    lo, hi = v.min(axis=0), v.max(axis=0)
    v = (v - (lo + hi) / 2) / (hi - lo).max()
    return Mesh(v, f, source="shape:bracket")
