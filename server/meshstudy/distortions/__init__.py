"""Distortions that make graded, reproducible, conforming variants of a reference mesh.

One module per family; each registers itself in :mod:`meshstudy.distortions.registry` on import.
"""

from meshstudy.distortions.registry import Distortion, all_distortions, get, register

__all__ = ["Distortion", "all_distortions", "get", "register"]
