"""Where a distortion may act: a region of the mesh, turned into a vertex mask.

A :data:`Region` is one of

- ``{"kind": "whole"}``: every vertex (the default);
- ``{"kind": "roughness", "third": "smooth" | "intermediate" | "rough"}``: a third of the vertices ranked by
  :func:`meshstudy.distortions._mesh_ops.vertex_roughness` (ties broken by vertex index, so each third holds
  ``n // 3`` or ``n // 3 + 1`` referenced vertices and the split is deterministic);
- ``{"kind": "ball", "center": <vertex index> | [x, y, z], "radius": r}``: the vertices within Euclidean
  distance ``r * bounding-box diagonal`` of the centre ("different parts of the mesh" of the paper's
  experiment I). A centre given as a vertex index follows the mesh; coordinates are in model units.

In YAML a bare string is accepted as a shorthand: ``whole``, ``smooth``, ``intermediate``, ``rough``.
On the command line :func:`parse_region` reads ``whole``, ``smooth|intermediate|rough``,
``ball:VERTEX:RADIUS`` or ``ball:X,Y,Z:RADIUS``.

``region_mask(vertices, faces, region)`` returns the (n,) bool mask that
:meth:`meshstudy.distortions.registry.Distortion.apply` takes as ``mask``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError

from meshstudy.distortions._mesh_ops import bbox_diagonal, vertex_roughness
from meshstudy.errors import MeshstudyError
from meshstudy.geometry.topology import referenced_vertices

Third = Literal["smooth", "intermediate", "rough"]
THIRDS: tuple[str, ...] = ("smooth", "intermediate", "rough")


class RegionError(MeshstudyError, ValueError):
    """A region that cannot be applied to this mesh, or a region string that cannot be read."""


class WholeRegion(BaseModel):
    """Every vertex of the mesh."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Literal["whole"] = "whole"


class RoughnessRegion(BaseModel):
    """The smooth, intermediate or rough third of the referenced vertices by per-vertex roughness."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Literal["roughness"] = "roughness"
    third: Third = Field(description="which third by roughness: 'smooth', 'intermediate' or 'rough'")


class BallRegion(BaseModel):
    """The vertices within ``radius`` (fraction of the bounding-box diagonal) of ``center``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Literal["ball"] = "ball"
    center: int | tuple[float, float, float] = Field(
        description="a vertex index (0-based) or a point [x, y, z] in model units"
    )
    radius: float = Field(gt=0, description="radius as a fraction of the bounding-box diagonal, > 0 (e.g. 0.15)")


def _shorthand(value: Any) -> Any:
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "whole":
            return {"kind": "whole"}
        if text in THIRDS:
            return {"kind": "roughness", "third": text}
        raise ValueError(
            f"unknown region {value!r}; use 'whole', 'smooth', 'intermediate', 'rough' or a mapping "
            "{kind: ball, center: <vertex index or [x, y, z]>, radius: <fraction of the bbox diagonal>}"
        )
    return value


Region = Annotated[
    WholeRegion | RoughnessRegion | BallRegion,
    Field(discriminator="kind"),
    BeforeValidator(_shorthand),
]
"""A region of the mesh (pydantic discriminated union on ``kind``); see the module docstring."""

WHOLE = WholeRegion()

_ADAPTER: TypeAdapter[WholeRegion | RoughnessRegion | BallRegion] = TypeAdapter(Region)


def as_region(value: Any) -> WholeRegion | RoughnessRegion | BallRegion:
    """Validate a region given as a model, a mapping or a shorthand string; :class:`RegionError` otherwise."""
    if value is None:
        return WHOLE
    if isinstance(value, WholeRegion | RoughnessRegion | BallRegion):
        return value
    try:
        return _ADAPTER.validate_python(value)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or 'region'}: {e['msg']}" for e in exc.errors()
        )
        raise RegionError(f"bad region {value!r}: {problems}") from None


def parse_region(text: str) -> WholeRegion | RoughnessRegion | BallRegion:
    """Read a command-line region: ``whole``, ``smooth``, ``intermediate``, ``rough``,
    ``ball:VERTEX:RADIUS`` or ``ball:X,Y,Z:RADIUS`` (RADIUS a fraction of the bounding-box diagonal)."""
    usage = (
        "use 'whole', 'smooth', 'intermediate', 'rough', 'ball:VERTEX:RADIUS' or 'ball:X,Y,Z:RADIUS' "
        "(RADIUS a fraction of the bounding-box diagonal, e.g. ball:120:0.15)"
    )
    t = text.strip()
    if not t.lower().startswith("ball"):
        try:
            return as_region(t)
        except RegionError:
            raise RegionError(f"bad region {text!r}: {usage}") from None
    parts = t.split(":")
    if len(parts) != 3:
        raise RegionError(f"bad region {text!r}: {usage}")
    _, centre_text, radius_text = parts
    try:
        centre: int | list[float]
        if "," in centre_text:
            centre = [float(c) for c in centre_text.split(",")]
        else:
            centre = int(centre_text)
        radius = float(radius_text)
    except ValueError:
        raise RegionError(f"bad region {text!r}: {usage}") from None
    return as_region({"kind": "ball", "center": centre, "radius": radius})


def roughness_thirds(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n,) int8: 0 smooth, 1 intermediate, 2 rough, -1 for vertices no face uses.

    Referenced vertices are ranked by roughness (stable sort: ties go by vertex index) and cut into three
    parts of equal count (the first ``k % 3`` parts get one more).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    used = referenced_vertices(f, len(v))
    out = np.full(len(v), -1, dtype=np.int8)
    idx = np.flatnonzero(used)
    if len(idx) == 0:
        return out
    r = vertex_roughness(v, f)[idx]
    order = idx[np.argsort(r, kind="stable")]
    for k, part in enumerate(np.array_split(order, 3)):
        out[part] = k
    return out


def region_mask(vertices: np.ndarray, faces: np.ndarray, region: Any = None) -> np.ndarray:
    """The (n,) bool mask of the vertices in ``region`` (a :data:`Region`, mapping, shorthand or None = whole).

    ``vertices`` (n, 3) float64, ``faces`` (m, 3) int64; neither is modified. Raises :class:`RegionError` when
    the region does not fit the mesh (a vertex index out of range, a ball that holds no vertex).
    """
    reg = as_region(region)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    if isinstance(reg, WholeRegion):
        return np.ones(n, dtype=bool)
    if isinstance(reg, RoughnessRegion):
        return np.asarray(roughness_thirds(v, f) == THIRDS.index(reg.third))
    if isinstance(reg.center, int):
        if not 0 <= reg.center < n:
            raise RegionError(
                f"ball region: centre vertex {reg.center} does not exist; the mesh has vertices 0..{n - 1}"
            )
        centre = v[reg.center]
    else:
        centre = np.asarray(reg.center, dtype=np.float64)
        if not np.isfinite(centre).all():
            raise RegionError(f"ball region: centre {list(reg.center)} is not a finite point")
    radius = reg.radius * bbox_diagonal(v, f)
    mask = np.linalg.norm(v - centre, axis=1) <= radius
    if not mask.any():
        raise RegionError(
            f"ball region: no vertex lies within {reg.radius} x bounding-box diagonal ({radius:.6g} model units) "
            f"of {centre.tolist()}; move the centre onto the mesh or enlarge the radius"
        )
    return mask


def describe_region(region: Any) -> str:
    """A short human-readable description, e.g. ``rough third`` or ``ball r=0.15 diag around vertex 120``."""
    reg = as_region(region)
    if isinstance(reg, WholeRegion):
        return "whole mesh"
    if isinstance(reg, RoughnessRegion):
        return f"{reg.third} third by roughness"
    where = f"vertex {reg.center}" if isinstance(reg.center, int) else f"point {list(reg.center)}"
    return f"ball of radius {reg.radius} x bbox diagonal around {where}"
