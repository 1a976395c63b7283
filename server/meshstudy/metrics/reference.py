"""A precomputed reference mesh that scores many distorted variants of itself.

Everything that depends only on the reference is built once in :class:`Reference`: edge vectors and the
strain-kernel coefficients (inverse edge Gram factors), areas, face and vertex normals, edge topology,
reference dihedral angles and the edge weights, degenerate-face masks, the referenced-vertex mask and the
bounding-box diagonal. :meth:`Reference.compute` then costs a few passes over (m,) arrays per variant.

Arrays are kept as (3, m) / (3, n) rows (one row per coordinate) so that the kernels do component-wise
arithmetic on contiguous (m,) arrays, and every per-variant pass runs over chunks of faces (or edges), so
its temporaries stay in cache and the memory of a variant grows by a few (m,) outputs only.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from meshstudy.geometry.mesh import as_faces, as_vertices
from meshstudy.geometry.normals import angle_weighted_normals, degenerate_tolerance
from meshstudy.geometry.topology import interior_edges, referenced_vertices
from meshstudy.metrics import baselines, displacement, strain, surface
from meshstudy.metrics.alignment import rigid_align
from meshstudy.metrics.registry import MetricInputError, get, resolve

_ASE = ("ase", "ase_projected", "ase_weighted", "ase_projected_weighted")
_CHUNK = 1 << 16  # faces or edges per pass of the per-variant kernels


@dataclass
class Diagnostics:
    """What was left out or could not be computed, for one evaluation (or the reference alone).

    - ``degenerate_faces``: reference faces of (near) zero area, left out of the strain sums;
    - ``degenerate_distorted_faces``: distorted faces of (near) zero area (valid input: a stretch of 0);
      None when no requested metric needed the distorted areas (only ``ftar`` and ``fnvang`` do);
    - ``inconsistent_edges``: interior edges whose two faces traverse them the same way (orientation is used
      as given, not fixed);
    - ``nonmanifold_edges``: edges with more than two faces (they count neither for FNVANG nor for weights);
    - ``fnvang_edges_used`` / ``fnvang_edges_left_out``: interior edges used by FNVANG, and those left out
      because a face of theirs is degenerate in either mesh;
    - ``undefined``: metric name -> the reason its value is NaN.
    """

    degenerate_faces: int = 0
    degenerate_distorted_faces: int | None = None
    inconsistent_edges: int = 0
    nonmanifold_edges: int = 0
    fnvang_edges_used: int = 0
    fnvang_edges_left_out: int = 0
    undefined: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {
            "degenerate_faces": self.degenerate_faces,
            "degenerate_distorted_faces": self.degenerate_distorted_faces,
            "inconsistent_edges": self.inconsistent_edges,
            "nonmanifold_edges": self.nonmanifold_edges,
            "fnvang_edges_used": self.fnvang_edges_used,
            "fnvang_edges_left_out": self.fnvang_edges_left_out,
            "undefined": dict(self.undefined),
        }


@dataclass(frozen=True)
class Evaluation:
    """Metric values (name -> float, NaN when undefined) and the diagnostics of one distorted mesh."""

    values: dict[str, float]
    diagnostics: Diagnostics


class Reference:
    """A reference mesh prepared for scoring distorted variants that conform to it.

    - ``ref_vertices``: (n, 3) float; ``faces``: (m, 3) int, indices into the vertices. Copied, never changed.
    - ``E``, ``nu``: Young's modulus (> 0) and Poisson's ratio (0 <= nu < 0.5) of the strain energy; the
      paper's defaults E = 1, nu = 0.
    - ``samples``, ``seed``: sample count per surface and seed of the sampled ``hausdorff`` / ``surface_rms``.
    - ``align``: rigidly pre-align each distorted mesh onto the reference (Kabsch) before scoring; off by
      default, since both meshes are expected in the same frame (see :mod:`meshstudy.metrics.alignment`).

    >>> import numpy as np
    >>> v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]); f = np.array([[0, 1, 2]])
    >>> round(Reference(v, f).compute(1.1 * v, ["ase"])["ase"], 12)
    0.01
    """

    def __init__(
        self,
        ref_vertices: npt.ArrayLike,
        faces: npt.ArrayLike,
        *,
        E: float = 1.0,
        nu: float = 0.0,
        samples: int = 100_000,
        seed: int = 0,
        align: bool = False,
    ) -> None:
        try:
            v = as_vertices(ref_vertices, "reference vertices").copy()
            f = as_faces(faces, len(v), "faces").copy()
        except ValueError as exc:
            raise MetricInputError(str(exc)) from None
        if len(f) == 0:
            raise MetricInputError("faces: the mesh has no faces; metrics need at least one triangle")
        self.E, self.nu = strain.check_material(E, nu)
        self.samples, self.seed = surface.check_sampling(samples, seed)
        self.align = bool(align)
        v.flags.writeable = False
        f.flags.writeable = False
        self.vertices = v
        self.faces = f
        self.n_vertices, self.n_faces = len(v), len(f)
        index = np.int32 if self.n_vertices < 2**31 and self.n_faces < 2**31 else np.int64
        fi: npt.NDArray[np.signedinteger[Any]] = f.astype(index)
        self._f0, self._f1, self._f2 = (np.ascontiguousarray(fi[:, c]) for c in range(3))
        del fi

        vt = np.ascontiguousarray(v.T)
        p0 = np.take(vt, self._f0, axis=1)
        a = np.take(vt, self._f1, axis=1)
        a -= p0
        b = np.take(vt, self._f2, axis=1)
        b -= p0
        del p0, vt
        cross = baselines.cross_columns(a, b)
        cross_norm = baselines.column_norms(cross)
        self.tolerance = degenerate_tolerance(v)
        self.valid = cross_norm > self.tolerance
        self.valid.flags.writeable = False
        self.frames = strain.strain_frames(a, b, cross_norm, self.valid)
        self.area = self.frames.area
        self.total_area = float(self.area.sum())
        self.all_area = 0.5 * cross_norm  # FTAR sums over all faces
        self._vertex_normals = angle_weighted_normals(f, self.n_vertices, a, b, cross, cross_norm, self.valid)
        normals = baselines.unit_columns(cross, cross_norm, self.valid)
        del cross, cross_norm

        topo = interior_edges(f)
        self.n_inconsistent = int(topo.inconsistent.sum())
        self.n_nonmanifold = topo.n_nonmanifold
        self.n_interior_edges = len(topo.faces)
        self.interior_edges = topo.vertices.astype(index)
        """(k, 2) vertex pairs of the interior edges (two faces each): the elements of ``fnvang``'s per-edge
        form."""
        pairs = topo.faces
        del topo
        both_valid = self.valid[pairs[:, 0]] & self.valid[pairs[:, 1]]
        self._edge_a = np.ascontiguousarray(pairs[both_valid, 0], dtype=index)
        self._edge_b = np.ascontiguousarray(pairs[both_valid, 1], dtype=index)
        self._edge_ids = np.flatnonzero(both_valid).astype(index)
        del pairs, both_valid
        self._phi_ref = _edge_angles(normals, self._edge_a, self._edge_b)
        del normals
        self.weights = strain.dihedral_weights(self.n_faces, self._edge_a, self._edge_b, self._phi_ref)
        self.referenced = referenced_vertices(f, self.n_vertices)
        used = v[self.referenced]
        self.diagonal = float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))
        self.n_degenerate = int((~self.valid).sum())

    # ----------------------------------------------------------------- public API
    @property
    def diagnostics(self) -> Diagnostics:
        """Reference-only diagnostics (degenerate faces, orientation, non-manifold edges)."""
        return Diagnostics(
            degenerate_faces=self.n_degenerate,
            inconsistent_edges=self.n_inconsistent,
            nonmanifold_edges=self.n_nonmanifold,
            fnvang_edges_used=len(self._edge_a),
            fnvang_edges_left_out=self.n_interior_edges - len(self._edge_a),
        )

    @property
    def vertex_normals(self) -> np.ndarray:
        """(n, 3) angle-weighted unit vertex normals of the reference (zero where a vertex has none)."""
        return self._vertex_normals.T

    def compute(self, dist_vertices: npt.ArrayLike, metrics: Iterable[str] | str | None = None) -> dict[str, float]:
        """Metric values for one distorted mesh: name -> float (NaN when undefined, see :meth:`evaluate`).

        ``dist_vertices``: (n, 3), vertex i corresponding to reference vertex i; ``metrics``: names, or None
        for every conforming metric.
        """
        return self.evaluate(dist_vertices, metrics).values

    def evaluate(self, dist_vertices: npt.ArrayLike, metrics: Iterable[str] | str | None = None) -> Evaluation:
        """Like :meth:`compute`, with :class:`Diagnostics` (what was left out, why a value is undefined)."""
        names = resolve(None if metrics is None else (metrics if isinstance(metrics, str) else tuple(metrics)))
        var = _Variant(self, self._check_distorted(dist_vertices), names)
        values = {name: var.value(name) for name in names}
        diag = self.diagnostics
        if var.dist_valid is not None:
            diag.degenerate_distorted_faces = int((~var.dist_valid).sum())
        if var.fnvang_keep is not None:
            diag.fnvang_edges_used = int(var.fnvang_keep.sum())
            diag.fnvang_edges_left_out = self.n_interior_edges - diag.fnvang_edges_used
        diag.undefined = {name: var.reasons[name] for name in names if name in var.reasons}
        return Evaluation(values, diag)

    def per_element(self, dist_vertices: npt.ArrayLike, name: str) -> np.ndarray:
        """The per-element form of metric ``name`` (its kind is ``get(name).element``).

        - face metrics (``ase*``: weighted strain energy per unit area ``w_i W_i / S_i``, whose
          area-weighted mean is the metric; ``ftar``: ``|S'_i - S_i| / S_i``): (m,), NaN on degenerate
          reference faces;
        - ``fnvang``: ``|phi'_e - phi_e|`` in radians over :attr:`interior_edges` (k,), NaN where left out;
        - ``rms`` / ``max_disp``: ``|Y_k - X_k| / diagonal`` (n,), NaN for unreferenced vertices;
        - ``hausdorff`` / ``surface_rms``: the exact distance of each distorted vertex to the reference
          surface / diagonal (n,) (what Metro colours vertices by), NaN for unreferenced vertices.
        """
        get(name)
        return _Variant(self, self._check_distorted(dist_vertices), (name,)).per_element(name)

    def per_face(self, dist_vertices: npt.ArrayLike, name: str = "ase") -> np.ndarray:
        """(m,) per-face map of a face metric (``ase``, its variants, ``ftar``); see :meth:`per_element`."""
        kind = get(name).element
        if kind != "face":
            raise MetricInputError(f"metric '{name}' is not per face (it is per {kind}); use per_element")
        return self.per_element(dist_vertices, name)

    # ----------------------------------------------------------------- helpers
    def _check_distorted(self, dist_vertices: npt.ArrayLike) -> np.ndarray:
        try:
            d = as_vertices(dist_vertices, "distorted vertices")
        except ValueError as exc:
            raise MetricInputError(str(exc)) from None
        if d.shape != self.vertices.shape:
            raise MetricInputError(
                f"distorted vertices have shape {d.shape} but the reference has {self.vertices.shape}: a "
                "conforming pair has the same vertices in the same order"
            )
        return rigid_align(self.vertices, d, self.referenced) if self.align else d


def _edge_angles(normals: np.ndarray, face_a: np.ndarray, face_b: np.ndarray) -> np.ndarray:
    """:func:`baselines.normal_angles` over chunks of edges (k,)."""
    out = np.empty(len(face_a))
    for start in range(0, len(face_a), _CHUNK):
        sl = slice(start, start + _CHUNK)
        out[sl] = baselines.normal_angles(normals, face_a[sl], face_b[sl])
    return out


class _Variant:
    """Everything one distorted mesh needs for the requested metrics, computed in chunked passes."""

    def __init__(self, ref: Reference, dist: np.ndarray, names: tuple[str, ...]) -> None:
        self.ref = ref
        self.dist = dist
        self.reasons: dict[str, str] = {}
        wanted = set(names)
        m = ref.n_faces
        self.u = np.ascontiguousarray((dist - ref.vertices).T)  # displacement (3, n): exact differences
        plain = bool(wanted & {"ase", "ase_weighted"})
        projected = bool(wanted & {"ase_projected", "ase_projected_weighted"})
        areas = bool(wanted & {"ftar", "fnvang"})
        self.density = np.empty(m) if plain else None
        self.density_projected = np.empty(m) if projected else None
        self.dist_area = np.empty(m) if areas else None
        self.dist_valid: np.ndarray | None = None
        self.fnvang_keep: np.ndarray | None = None
        self._normals = np.empty((3, m)) if "fnvang" in wanted else None
        self._tolerance = degenerate_tolerance(dist) if areas else 0.0
        if plain or areas:
            self._face_pass(self.u, self.density, self.dist_area)
            if areas:
                assert self.dist_area is not None
                self.dist_valid = 2.0 * self.dist_area > self._tolerance
        if projected:
            n = ref._vertex_normals
            u_proj = n * np.einsum("ij,ij->j", self.u, n)  # only the displacement along the reference normal
            self._face_pass(u_proj, self.density_projected, None)
        if "fnvang" in wanted:
            self._edge_pass()
        self.lengths = displacement.displacement_lengths(self.u) if wanted & {"rms", "max_disp"} else None
        self._surface: surface.SurfaceDistances | None = None

    def _face_pass(self, u: np.ndarray, density: np.ndarray | None, dist_area: np.ndarray | None) -> None:
        """One pass over chunks of faces: strain-energy density and/or distorted areas (and normals)."""
        r = self.ref
        fr = r.frames
        for start in range(0, r.n_faces, _CHUNK):
            sl = slice(start, start + _CHUNK)
            u0 = np.take(u, r._f0[sl], axis=1)
            da = np.take(u, r._f1[sl], axis=1)
            da -= u0
            db = np.take(u, r._f2[sl], axis=1)
            db -= u0
            if density is not None:
                e1, e2 = strain.principal_strains(*strain.green_strain(fr.part(sl), da, db))
                density[sl] = strain.energy_density(e1, e2, r.E, r.nu)
            if dist_area is not None:
                da += fr.a[:, sl]  # the distorted edges Y1 - Y0 and Y2 - Y0
                db += fr.b[:, sl]
                cross = baselines.cross_columns(da, db)
                norm = baselines.column_norms(cross)
                np.multiply(norm, 0.5, out=dist_area[sl])
                if self._normals is not None:
                    valid = norm > self._tolerance
                    self._normals[:, sl] = baselines.unit_columns(cross, norm, valid)

    def _edge_pass(self) -> None:
        r = self.ref
        assert self._normals is not None and self.dist_valid is not None
        self._phi_dist = _edge_angles(self._normals, r._edge_a, r._edge_b)
        if self.dist_valid.all():
            self.fnvang_keep = np.ones(len(r._edge_a), dtype=bool)
        else:
            self.fnvang_keep = self.dist_valid[r._edge_a] & self.dist_valid[r._edge_b]

    def _ase_density(self, name: str) -> np.ndarray:
        dens = self.density_projected if "projected" in name else self.density
        assert dens is not None
        return dens * self.ref.weights if "weighted" in name else dens

    def _fnvang_parts(self) -> tuple[np.ndarray, np.ndarray]:
        keep = self.fnvang_keep
        assert keep is not None
        if keep.all():
            return self.ref._phi_ref, self._phi_dist
        return self.ref._phi_ref[keep], self._phi_dist[keep]

    # --- values
    def value(self, name: str) -> float:
        r = self.ref
        if name in _ASE:
            if r.total_area <= 0:
                self.reasons[name] = "every reference face is degenerate (zero area): the strain is undefined"
                return float("nan")
            return float(np.dot(self._ase_density(name), r.area)) / r.total_area
        if name == "ftar":
            assert self.dist_area is not None
            if float(r.all_area.sum()) <= 0:
                self.reasons[name] = "the reference has zero total area"
                return float("nan")
            return baselines.ftar(r.all_area, self.dist_area)
        if name == "fnvang":
            phi_ref, phi_dist = self._fnvang_parts()
            if len(phi_ref) == 0:
                self.reasons[name] = (
                    "no interior edge (shared by exactly two non-degenerate faces) to measure normal angles on"
                )
                return float("nan")
            if float(phi_ref.sum()) <= 0:
                self.reasons[name] = (
                    "the reference is planar (every normal angle is 0), so the fractional change in normal "
                    "angles divides by zero"
                )
                return float("nan")
            return baselines.fnvang(phi_ref, phi_dist)
        if name in ("rms", "max_disp"):
            assert self.lengths is not None
            if r.diagonal <= 0:
                self.reasons[name] = "the reference vertices span no space (zero bounding-box diagonal)"
                return float("nan")
            func = displacement.rms if name == "rms" else displacement.max_disp
            return func(self.lengths, r.referenced, r.diagonal)
        if name in ("hausdorff", "surface_rms"):
            if self._surface is None:
                self._surface = surface.surface_distances(
                    r.vertices, r.faces, self.dist, r.faces, samples=r.samples, seed=r.seed, diagonal=r.diagonal
                )
            return self._surface.hausdorff if name == "hausdorff" else self._surface.rms
        raise AssertionError(f"metric {name} is registered but not computed by Reference")  # pragma: no cover

    def per_element(self, name: str) -> np.ndarray:
        r = self.ref
        if name in _ASE:
            out = np.array(self._ase_density(name), copy=True)
            out[~r.valid] = np.nan
            return out
        if name == "ftar":
            assert self.dist_area is not None
            return baselines.ftar_per_face(r.all_area, self.dist_area, r.valid)
        if name == "fnvang":
            keep = self.fnvang_keep
            assert keep is not None
            out = np.full(r.n_interior_edges, np.nan)
            out[r._edge_ids[keep]] = np.abs(self._phi_dist[keep] - r._phi_ref[keep])
            return out
        if name in ("rms", "max_disp"):
            assert self.lengths is not None
            return displacement.per_vertex(self.lengths, r.referenced, r.diagonal)
        if name in ("hausdorff", "surface_rms"):
            out = np.full(r.n_vertices, np.nan)
            if r.diagonal > 0:
                used = r.referenced
                out[used] = surface.point_surface_distance(self.dist[used], r.vertices, r.faces) / r.diagonal
            return out
        raise AssertionError(f"metric {name} has no per-element form")  # pragma: no cover
