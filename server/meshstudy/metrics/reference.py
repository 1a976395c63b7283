"""A precomputed reference mesh that scores many distorted variants of itself.

Everything that depends only on the reference is built once in :class:`Reference`: edge vectors and the
strain-kernel coefficients (inverse edge Gram factors), areas, face and vertex normals, edge topology,
reference dihedral angles and the edge weights, degenerate-face masks, the referenced-vertex mask and the
bounding-box diagonal. :meth:`Reference.compute` then costs a few passes over (m,) arrays per variant.

Arrays are kept as (3, m) / (3, n) rows (one row per coordinate) so that the kernels do component-wise
arithmetic on contiguous (m,) arrays.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from meshstudy.geometry.mesh import as_faces, as_vertices
from meshstudy.geometry.normals import degenerate_tolerance, vertex_normals
from meshstudy.geometry.topology import edge_topology, referenced_vertices
from meshstudy.metrics import baselines, displacement, strain, surface
from meshstudy.metrics.registry import MetricInputError, get, resolve

_ASE = ("ase", "ase_projected", "ase_weighted", "ase_projected_weighted")


@dataclass
class Diagnostics:
    """What was left out or could not be computed, for one evaluation (or the reference alone).

    - ``degenerate_faces``: reference faces of (near) zero area, left out of the strain sums;
    - ``degenerate_distorted_faces``: distorted faces of (near) zero area (valid input: a stretch of 0);
    - ``inconsistent_edges``: interior edges whose two faces traverse them the same way (orientation is used
      as given, not fixed);
    - ``nonmanifold_edges``: edges with more than two faces (they count neither for FNVANG nor for weights);
    - ``fnvang_edges_used`` / ``fnvang_edges_left_out``: interior edges used by FNVANG, and those left out
      because a face of theirs is degenerate in either mesh;
    - ``undefined``: metric name -> the reason its value is NaN.
    """

    degenerate_faces: int = 0
    degenerate_distorted_faces: int = 0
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
        v.flags.writeable = False
        f.flags.writeable = False
        self.vertices = v
        self.faces = f
        self.n_vertices, self.n_faces = len(v), len(f)
        self._vt = np.ascontiguousarray(v.T)
        self._f0, self._f1, self._f2 = (np.ascontiguousarray(f[:, c]) for c in range(3))

        a = self._gather(self._vt, self._f1) - self._gather(self._vt, self._f0)
        b = self._gather(self._vt, self._f2) - self._gather(self._vt, self._f0)
        cross = baselines.cross_columns(a, b)
        cross_norm = baselines.column_norms(cross)
        self.tolerance = degenerate_tolerance(v)
        self.valid = cross_norm > self.tolerance
        self.valid.flags.writeable = False
        self.frames = strain.strain_frames(a, b, cross_norm, self.valid)
        self.area = self.frames.area
        self.total_area = float(self.area.sum())
        self.all_area = 0.5 * cross_norm  # FTAR sums over all faces
        self._normals = baselines.unit_columns(cross, cross_norm, self.valid)

        topo = edge_topology(f)
        self.topology = topo
        pairs = topo.interior_faces
        both_valid = self.valid[pairs[:, 0]] & self.valid[pairs[:, 1]] if len(pairs) else np.zeros(0, bool)
        self._edge_pairs = pairs[both_valid]
        self._edge_ids = np.flatnonzero(both_valid)
        self._phi_ref = baselines.normal_angles(self._normals, self._edge_pairs)
        self.weights = strain.dihedral_weights(self.n_faces, self._edge_pairs, self._phi_ref)
        self._vertex_normals = np.ascontiguousarray(vertex_normals(v, f).T)
        self.referenced = referenced_vertices(f, self.n_vertices)
        used = v[self.referenced]
        self.diagonal = float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))
        self.n_degenerate = int((~self.valid).sum())
        self.n_interior_edges = len(pairs)

    # ----------------------------------------------------------------- public API
    @property
    def diagnostics(self) -> Diagnostics:
        """Reference-only diagnostics (degenerate faces, orientation, non-manifold edges)."""
        return Diagnostics(
            degenerate_faces=self.n_degenerate,
            inconsistent_edges=self.topology.n_inconsistent,
            nonmanifold_edges=self.topology.n_nonmanifold_edges,
            fnvang_edges_used=len(self._edge_pairs),
            fnvang_edges_left_out=self.n_interior_edges - len(self._edge_pairs),
        )

    @property
    def interior_edges(self) -> np.ndarray:
        """(k, 2) vertex pairs of all interior edges, the elements of the per-edge form (``fnvang``)."""
        return self.topology.edges[self.topology.interior]

    def compute(self, dist_vertices: npt.ArrayLike, metrics: Iterable[str] | str | None = None) -> dict[str, float]:
        """Metric values for one distorted mesh: name -> float (NaN when undefined, see :meth:`evaluate`).

        ``dist_vertices``: (n, 3), vertex i corresponding to reference vertex i; ``metrics``: names, or None
        for every conforming metric.
        """
        return self.evaluate(dist_vertices, metrics).values

    def evaluate(self, dist_vertices: npt.ArrayLike, metrics: Iterable[str] | str | None = None) -> Evaluation:
        """Like :meth:`compute`, with :class:`Diagnostics` (what was left out, why a value is undefined)."""
        names = resolve(None if metrics is None else (metrics if isinstance(metrics, str) else tuple(metrics)))
        var = _Variant(self, self._check_distorted(dist_vertices))
        values = {name: var.value(name) for name in names}
        diag = self.diagnostics
        if var.has_dist_normals:
            diag.degenerate_distorted_faces = int((~var.dist_valid).sum())
        if "fnvang" in names:
            used = var.fnvang_mask
            diag.fnvang_edges_used = int(used.sum())
            diag.fnvang_edges_left_out = self.n_interior_edges - diag.fnvang_edges_used
        diag.undefined = {name: var.reasons[name] for name in names if name in var.reasons}
        return Evaluation(values, diag)

    def per_element(self, dist_vertices: npt.ArrayLike, name: str) -> np.ndarray:
        """The per-element form of metric ``name`` (its kind is ``get(name).element``).

        - face metrics (``ase*``: weighted strain energy per unit area ``w_i W_i / S_i``, whose
          area-weighted mean is the metric; ``ftar``: ``|S'_i - S_i| / S_i``): (m,), NaN on degenerate
          reference faces;
        - ``fnvang``: ``|phi'_e - phi_e|`` in radians over :attr:`interior_edges` (k,), NaN where left out;
        - ``rms`` / ``max_disp``: ``|Y_k - X_k| / diagonal`` (n,), NaN for unreferenced vertices.
        """
        info = get(name)
        if info.element == "sample":
            raise MetricInputError(
                f"metric '{name}' is sampled and has no per-element form; use one of the face, edge or "
                "vertex metrics"
            )
        return _Variant(self, self._check_distorted(dist_vertices)).per_element(name)

    def per_face(self, dist_vertices: npt.ArrayLike, name: str = "ase") -> np.ndarray:
        """(m,) per-face map of a face metric (``ase``, its variants, ``ftar``); see :meth:`per_element`."""
        if get(name).element != "face":
            raise MetricInputError(f"metric '{name}' is not per face (it is per {get(name).element}); "
                                   "use per_element")
        return self.per_element(dist_vertices, name)

    # ----------------------------------------------------------------- helpers
    @staticmethod
    def _gather(rows: np.ndarray, index: np.ndarray) -> np.ndarray:
        return np.take(rows, index, axis=1)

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
        return d


class _Variant:
    """The per-variant quantities of one distorted mesh, each computed once and only when needed."""

    def __init__(self, ref: Reference, dist: np.ndarray) -> None:
        self.ref = ref
        self.dist = dist
        self.reasons: dict[str, str] = {}
        self.has_dist_normals = False

    # --- displacement and its gathers
    @cached_property
    def u(self) -> np.ndarray:
        """Displacement (3, n) = distorted - reference, computed once (cancellation-free differences)."""
        return np.ascontiguousarray((self.dist - self.ref.vertices).T)

    def _edge_differences(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = self.ref
        u0 = np.take(u, r._f0, axis=1)
        da = np.take(u, r._f1, axis=1)
        da -= u0
        db = np.take(u, r._f2, axis=1)
        db -= u0
        return da, db

    @cached_property
    def diffs(self) -> tuple[np.ndarray, np.ndarray]:
        return self._edge_differences(self.u)

    @cached_property
    def u_projected(self) -> np.ndarray:
        """Displacement along the reference vertex normals only: ((U . N) N), (3, n)."""
        n = self.ref._vertex_normals
        dot = np.einsum("ij,ij->j", self.u, n)
        return n * dot

    # --- strain
    def _density(self, projected: bool) -> np.ndarray:
        da, db = self._edge_differences(self.u_projected) if projected else self.diffs
        e1, e2 = strain.principal_strains(*strain.green_strain(self.ref.frames, da, db))
        return strain.energy_density(e1, e2, self.ref.E, self.ref.nu)

    @cached_property
    def density(self) -> np.ndarray:
        return self._density(False)

    @cached_property
    def density_projected(self) -> np.ndarray:
        return self._density(True)

    def _ase_density(self, name: str) -> np.ndarray:
        dens = self.density_projected if "projected" in name else self.density
        return dens * self.ref.weights if "weighted" in name else dens

    # --- distorted areas and normals
    @cached_property
    def dist_cross(self) -> tuple[np.ndarray, np.ndarray]:
        da, db = self.diffs
        fr = self.ref.frames
        cross = baselines.cross_columns(fr.a + da, fr.b + db)
        self.has_dist_normals = True
        return cross, baselines.column_norms(cross)

    @cached_property
    def dist_area(self) -> np.ndarray:
        return 0.5 * self.dist_cross[1]

    @cached_property
    def dist_valid(self) -> np.ndarray:
        return self.dist_cross[1] > degenerate_tolerance(self.dist)

    @cached_property
    def fnvang_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mask over the reference-valid edges, phi_ref, phi_dist) for the edges FNVANG uses."""
        r = self.ref
        cross, norm = self.dist_cross
        valid = self.dist_valid
        pairs = r._edge_pairs
        keep = valid[pairs[:, 0]] & valid[pairs[:, 1]]
        normals = baselines.unit_columns(cross, norm, valid)
        phi_dist = baselines.normal_angles(normals, pairs[keep])
        return keep, r._phi_ref[keep], phi_dist

    @property
    def fnvang_mask(self) -> np.ndarray:
        return self.fnvang_parts[0]

    @cached_property
    def lengths(self) -> np.ndarray:
        return displacement.displacement_lengths(self.u)

    # --- values
    def value(self, name: str) -> float:
        r = self.ref
        if name in _ASE:
            if r.total_area <= 0:
                self.reasons[name] = "every reference face is degenerate (zero area): the strain is undefined"
                return float("nan")
            dens = self._ase_density(name)
            return float(np.dot(dens, r.area)) / r.total_area
        if name == "ftar":
            total = float(r.all_area.sum())
            if total <= 0:
                self.reasons[name] = "the reference has zero total area"
                return float("nan")
            return baselines.ftar(r.all_area, self.dist_area)
        if name == "fnvang":
            _, phi_ref, phi_dist = self.fnvang_parts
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
            func = displacement.rms if name == "rms" else displacement.max_disp
            if r.diagonal <= 0:
                self.reasons[name] = "the reference vertices span no space (zero bounding-box diagonal)"
                return float("nan")
            return func(self.lengths, r.referenced, r.diagonal)
        if name in ("hausdorff", "surface_rms"):
            dists = self.surface
            return dists.hausdorff if name == "hausdorff" else dists.rms
        raise AssertionError(f"metric {name} is registered but not computed by Reference")  # pragma: no cover

    @cached_property
    def surface(self) -> surface.SurfaceDistances:
        r = self.ref
        return surface.surface_distances(
            r.vertices, r.faces, self.dist, r.faces, samples=r.samples, seed=r.seed, diagonal=r.diagonal
        )

    def per_element(self, name: str) -> np.ndarray:
        r = self.ref
        if name in _ASE:
            out = self._ase_density(name).copy()
            out[~r.valid] = np.nan
            return out
        if name == "ftar":
            return baselines.ftar_per_face(r.all_area, self.dist_area)
        if name == "fnvang":
            keep, phi_ref, phi_dist = self.fnvang_parts
            out = np.full(r.n_interior_edges, np.nan)
            out[r._edge_ids[keep]] = np.abs(phi_dist - phi_ref)
            return out
        if name in ("rms", "max_disp"):
            return displacement.per_vertex(self.lengths, r.referenced, r.diagonal)
        raise AssertionError(f"metric {name} has no per-element form")  # pragma: no cover
