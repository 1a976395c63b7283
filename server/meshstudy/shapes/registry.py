"""Registry of procedural shapes: name -> (version, builder).

A builder takes no argument and returns a :class:`meshstudy.geometry.Mesh`; it is deterministic (the same
vertices, faces and order on every call), so a study config can name a shape instead of shipping a file.
The version changes whenever a builder's output changes, so stored stimuli made from an older shape are
recognised as stale.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

from meshstudy.errors import UnknownNameError
from meshstudy.geometry.mesh import Mesh


@dataclass(frozen=True)
class Shape:
    """A registered procedural model; call it to get the mesh (built once, then cached: meshes are read-only)."""

    name: str
    version: str
    description: str
    build: Callable[[], Mesh]

    def __call__(self) -> Mesh:
        return _built(self.name)


_REGISTRY: dict[str, Shape] = {}


def register(name: str, version: str, description: str) -> Callable[[Callable[[], Mesh]], Callable[[], Mesh]]:
    """Decorator registering a mesh builder as shape ``name`` at ``version``."""

    def deco(build: Callable[[], Mesh]) -> Callable[[], Mesh]:
        if name in _REGISTRY:
            raise RuntimeError(f"shape '{name}' registered twice")
        _REGISTRY[name] = Shape(name, version, description, build)
        return build

    return deco


@cache
def _built(name: str) -> Mesh:
    shape = _REGISTRY[name]
    mesh = shape.build()
    return Mesh(mesh.vertices, mesh.faces, source=f"shape:{name}")


def get(name: str) -> Shape:
    """The registered shape ``name``; :class:`UnknownNameError` listing the known shapes otherwise."""
    _load_all()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise UnknownNameError(f"unknown shape '{name}'; known shapes: {', '.join(sorted(_REGISTRY))}") from None


def all_shapes() -> dict[str, Shape]:
    """Every registered shape, by name."""
    _load_all()
    return dict(sorted(_REGISTRY.items()))


def _load_all() -> None:
    import meshstudy.shapes  # noqa: F401  (importing the package imports every shape module)
