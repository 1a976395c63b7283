"""The baselines of the paper (section 5.2): FTAR (area change) and FNVANG (normal-angle change).

Pure functions over per-face and per-edge arrays; :class:`meshstudy.metrics.reference.Reference` feeds them
the reference-only parts once and the distorted parts per variant.
"""

from __future__ import annotations

import numpy as np


def cross_columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of column vectors: ``a``, ``b`` (3, m) -> (3, m), component-wise (no (m, 3) strides)."""
    out = np.empty_like(a)
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


def column_norms(x: np.ndarray) -> np.ndarray:
    """Euclidean norms of the columns of ``x`` (3, m) -> (m,)."""
    out = x[0] * x[0]
    out += x[1] * x[1]
    out += x[2] * x[2]
    return np.sqrt(out, out=out)


def unit_columns(x: np.ndarray, norms: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``x / norms`` column-wise, zero where not ``valid``; (3, m)."""
    inv = np.divide(1.0, norms, out=np.zeros_like(norms), where=valid)
    return x * inv


def normal_angles(normals: np.ndarray, face_a: np.ndarray, face_b: np.ndarray) -> np.ndarray:
    """Angle (radians, in [0, pi]) between the unit normals of faces ``face_a[e]`` and ``face_b[e]``.

    ``normals``: (3, m) unit face normals; ``face_a``, ``face_b``: (k,) face indices. Uses Kahan's
    ``2 atan2(|na - nb|, |na + nb|)``, accurate for tiny and near-pi angles alike (as
    ``atan2(|na x nb|, na . nb)``, with fewer operations). Returns (k,).
    """
    na = np.take(normals, face_a, axis=1)
    nb = np.take(normals, face_b, axis=1)
    diff = na - nb
    na += nb
    out = np.arctan2(column_norms(diff), column_norms(na))
    out *= 2.0
    return out


def ftar(ref_area: np.ndarray, dist_area: np.ndarray) -> float:
    """Fractional change in total area: ``sum |S'_i - S_i| / sum S_i`` over all faces (areas (m,))."""
    total = float(ref_area.sum())
    return float(np.abs(dist_area - ref_area).sum()) / total if total > 0 else float("nan")


def ftar_per_face(ref_area: np.ndarray, dist_area: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``|S'_i - S_i| / S_i`` per face (m,), NaN where the reference face is degenerate (``valid`` False).

    The area-weighted mean of this map is :func:`ftar` (up to the degenerate faces' tiny areas).
    """
    diff = np.abs(dist_area - ref_area)
    return np.divide(diff, ref_area, out=np.full_like(diff, np.nan), where=valid & (ref_area > 0))


def fnvang(phi_ref: np.ndarray, phi_dist: np.ndarray) -> float:
    """``sum_e |phi'_e - phi_e| / sum_e phi_e`` over the edges given ((k,) each); NaN when sum phi_e = 0."""
    total = float(phi_ref.sum())
    return float(np.abs(phi_dist - phi_ref).sum()) / total if total > 0 else float("nan")
