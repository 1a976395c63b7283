"""Vertex-to-vertex displacement metrics: ``rms`` and ``max_disp`` (beyond the paper).

Both are over the vertices that at least one face references (unreferenced vertices are kept in the arrays
but ignored) and divided by the bounding-box diagonal of those reference vertices, so they are
dimensionless and invariant to scaling both meshes. The vertex-wise RMS is the classic error of e.g.
Karni & Gotsman (2000); the maximum is its L-infinity counterpart.
"""

from __future__ import annotations

import numpy as np


def displacement_lengths(displacement: np.ndarray) -> np.ndarray:
    """|Y_k - X_k| per vertex from the displacement given as (3, n) rows; returns (n,)."""
    sq = displacement[0] * displacement[0]
    sq += displacement[1] * displacement[1]
    sq += displacement[2] * displacement[2]
    return np.sqrt(sq, out=sq)


def rms(lengths: np.ndarray, referenced: np.ndarray, diagonal: float) -> float:
    """RMS of ``lengths`` (n,) over ``referenced`` (n,) bool, divided by ``diagonal``."""
    used = lengths[referenced]
    if len(used) == 0 or diagonal <= 0:
        return float("nan")
    return float(np.sqrt(np.mean(used * used))) / diagonal


def max_disp(lengths: np.ndarray, referenced: np.ndarray, diagonal: float) -> float:
    """Maximum of ``lengths`` (n,) over ``referenced`` (n,) bool, divided by ``diagonal``."""
    used = lengths[referenced]
    if len(used) == 0 or diagonal <= 0:
        return float("nan")
    return float(used.max()) / diagonal


def per_vertex(lengths: np.ndarray, referenced: np.ndarray, diagonal: float) -> np.ndarray:
    """``|Y_k - X_k| / diagonal`` per vertex (n,), NaN for unreferenced vertices (they are ignored)."""
    out = lengths / diagonal if diagonal > 0 else np.full_like(lengths, np.nan)
    out[~referenced] = np.nan
    return out
