"""Distortions that make graded, reproducible, conforming variants of a reference mesh.

One module per family; each registers itself in :mod:`meshstudy.distortions.registry` on import:
``noise`` (:mod:`.noise`), ``laplacian`` and ``taubin`` (:mod:`.smoothing`), ``bilateral`` (:mod:`.bilateral`),
``quantize`` (:mod:`.quantize`), ``tsq`` (:mod:`.tsq`), ``cho`` (:mod:`.cho`). Regions: :mod:`.regions`.
"""

from meshstudy.distortions import bilateral, cho, noise, quantize, smoothing, tsq  # noqa: F401  (they register)
from meshstudy.distortions.registry import Distortion, all_distortions, get, register

__all__ = ["Distortion", "all_distortions", "get", "register"]
