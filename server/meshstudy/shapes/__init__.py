"""Procedural models shipped with the package, so the demo study needs no files.

``get(name)()`` returns a :class:`meshstudy.geometry.Mesh`; ``all_shapes()`` lists them. Each shape is
deterministic, watertight, consistently oriented with outward normals, and has no zero-area face.
"""

from meshstudy.shapes import blob, bracket, chess_king  # noqa: F401  (each registers itself)
from meshstudy.shapes.registry import Shape, all_shapes, get, register

__all__ = ["Shape", "all_shapes", "get", "register"]
