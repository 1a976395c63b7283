"""Non-iterative, feature-preserving mesh smoothing (Jones, Durand, Desbrun, SIGGRAPH 2003): the paper's
"Gaussian filter".

For every vertex p:

    p' = (1 / k(p)) * sum_q  Pi_q(p) a_q f(|c_q - p|) g(|Pi_q(p) - p|),   k(p) = sum_q a_q f(...) g(...)

over the triangles q whose centroid c_q lies within 2 sigma_f of p (a KD-tree ball query over the face
centroids, not a topological ring). a_q is the area of q, f and g are Gaussians exp(-x^2 / (2 sigma^2)) of
widths sigma_f (spatial) and sigma_g (influence), Pi_q(p) = p - ((p - c_q) . n_q) n_q is the projection of p
onto the plane of q (through c_q with normal n_q). The normals n_q are *mollified*: they are the face normals
of a copy of the mesh smoothed once by the same filter with sigma_f / 2, without the influence term and with
c_q in place of Pi_q(p) (Jones et al., section 3.2). A vertex with no triangle in reach keeps its place.
All vertices update at once from the same input.

The paper (Bian, Hu, Martin 2009) gives sigma_f = 0.7 and sigma_g = 0.3 without units, and filters "3 times"
and "10 times" without saying how; so both readings are parameters:

- ``units``: ``mean_edge`` (default; Jones et al. express their sigmas in mean edge lengths), ``model`` (model
  units, as the numbers would read literally) or ``bbox_diagonal``. The length unit is measured once, on the
  input mesh.
- ``iterations`` with ``repeat="reapply"`` (default): the filter is applied again to its own output; with
  ``repeat="widen"``: one pass whose spatial width is sigma_f * sqrt(iterations), the width that k passes of
  a Gaussian blur add up to (the non-iterative filter "run k times" in the only sense in which a
  non-iterative filter can be).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial import cKDTree

from meshstudy.distortions._mesh_ops import bbox_diagonal, mean_edge_length
from meshstudy.distortions.registry import DistortionParameterError, register
from meshstudy.geometry.normals import face_cross

VERSION = "1"
MAX_ITERATIONS = 100
# A ball query that would pair more vertex-triangle couples than this is refused (memory ~ 100 bytes a pair).
MAX_PAIRS = 20_000_000


class BilateralParams(BaseModel):
    """Parameters of :func:`bilateral`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sigma_f: float = Field(default=0.7, gt=0, description="spatial width sigma_f, in `units` (paper: 0.7)")
    sigma_g: float = Field(default=0.3, gt=0, description="influence width sigma_g, in `units` (paper: 0.3)")
    units: Literal["mean_edge", "model", "bbox_diagonal"] = Field(
        default="mean_edge",
        description="unit of the sigmas: 'mean_edge' (mean edge length of the input), 'model' (model units) "
        "or 'bbox_diagonal'",
    )
    iterations: int = Field(default=1, ge=1, le=MAX_ITERATIONS, description=f"times filtered, 1..{MAX_ITERATIONS}")
    repeat: Literal["reapply", "widen"] = Field(
        default="reapply",
        description="how `iterations` > 1 is read: 'reapply' to the filter's own output, or 'widen': one pass "
        "with sigma_f * sqrt(iterations)",
    )
    mollify: bool = Field(
        default=True, description="true: mollified normals (Jones et al.), false: the raw face normals"
    )


def _pairs(points: np.ndarray, tree: cKDTree, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All (point, centroid) index pairs within ``radius``, as two flat int arrays."""
    total = int(np.sum(tree.query_ball_point(points, radius, return_length=True)))
    if total > MAX_PAIRS:
        raise DistortionParameterError(
            f"bilateral: sigma_f is too large for this mesh ({total:,} vertex-triangle pairs within 2 sigma_f, "
            f"limit {MAX_PAIRS:,}); use a smaller sigma_f or units='mean_edge'"
        )
    found = cKDTree(points).sparse_distance_matrix(tree, radius, output_type="ndarray")
    return found["i"].astype(np.int64), found["j"].astype(np.int64)


def _gauss(d2: np.ndarray, sigma: float) -> np.ndarray:
    return np.asarray(np.exp(-d2 / (2.0 * sigma * sigma)))


def bilateral_pass(
    vertices: np.ndarray, faces: np.ndarray, sigma_f: float, sigma_g: float, active: np.ndarray, mollify: bool = True
) -> np.ndarray:
    """One pass of the filter; sigmas in model units; only ``active`` (n,) bool vertices are computed.

    Returns new vertices (n, 3); inactive vertices are copied unchanged.
    """
    n = len(vertices)
    tri = vertices[faces]  # (m, 3, 3)
    centroids = tri.mean(axis=1)
    cross = face_cross(vertices, faces)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    tree = cKDTree(centroids)
    idx = np.flatnonzero(active)
    out = vertices.copy()
    if len(idx) == 0 or len(faces) == 0:
        return out

    def weighted_mean(points: np.ndarray, rows: np.ndarray, targets: np.ndarray, w: np.ndarray) -> np.ndarray:
        k = np.bincount(rows, weights=w, minlength=len(points))
        acc = np.column_stack([np.bincount(rows, weights=w * targets[:, d], minlength=len(points)) for d in range(3)])
        return np.where(k[:, None] > 0, acc / np.where(k > 0, k, 1.0)[:, None], points)

    if mollify:
        # Mollified copy: every vertex smoothed once by the non-robust filter with sigma_f / 2, centroids as
        # predictors; its face normals are the n_q of the main pass.
        sm = sigma_f / 2
        used = np.zeros(n, dtype=bool)
        used[faces.ravel()] = True
        uidx = np.flatnonzero(used)
        r, c = _pairs(vertices[uidx], tree, 2 * sm)
        d2 = np.sum((centroids[c] - vertices[uidx][r]) ** 2, axis=1)
        moll = vertices.copy()
        moll[uidx] = weighted_mean(vertices[uidx], r, centroids[c], area[c] * _gauss(d2, sm))
        mc = face_cross(moll, faces)
    else:
        mc = cross
    ml = np.linalg.norm(mc, axis=1)
    raw_l = np.linalg.norm(cross, axis=1)
    normals = np.divide(mc, ml[:, None], out=np.zeros_like(mc), where=ml[:, None] > 0)
    fallback = (ml == 0) & (raw_l > 0)  # a face that collapsed when mollified keeps its own normal
    normals[fallback] = cross[fallback] / raw_l[fallback, None]

    p = vertices[idx]
    rows, cols = _pairs(p, tree, 2 * sigma_f)
    pr = p[rows]
    nq = normals[cols]
    height = np.einsum("ij,ij->i", pr - centroids[cols], nq)
    proj = pr - height[:, None] * nq
    d2f = np.sum((centroids[cols] - pr) ** 2, axis=1)
    w = area[cols] * _gauss(d2f, sigma_f) * _gauss(height * height, sigma_g)
    out[idx] = weighted_mean(p, rows, proj, w)
    return out


@register(
    "bilateral",
    VERSION,
    BilateralParams,
    "Jones-Durand-Desbrun 2003 non-iterative feature-preserving smoothing (the paper's 'Gaussian filter'), "
    "sigma_f / sigma_g in mean edge lengths by default",
)
def bilateral(
    vertices: np.ndarray, faces: np.ndarray, params: BilateralParams, rng: np.random.Generator, mask: np.ndarray
) -> np.ndarray:
    """New vertices (n, 3); see the module docstring for the two readings of ``iterations`` and the units."""
    if params.units == "mean_edge":
        unit = mean_edge_length(vertices, faces)
    elif params.units == "bbox_diagonal":
        unit = bbox_diagonal(vertices, faces)
    else:
        unit = 1.0
    sf, sg = params.sigma_f * unit, params.sigma_g * unit
    if params.repeat == "widen":
        return bilateral_pass(vertices, faces, sf * math.sqrt(params.iterations), sg, mask, params.mollify)
    x = vertices
    for _ in range(params.iterations):
        x = bilateral_pass(x, faces, sf, sg, mask, params.mollify)
    return x
