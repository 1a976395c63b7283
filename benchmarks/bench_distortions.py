"""Speed of every registered distortion on the Happy Buddha (59,589 faces): target < 2 s each.

For each distortion (its default parameters, plus the paper's settings where they differ: Laplacian 1 / 3 /
10 iterations, the bilateral filter 1 and 3 times, TSQ with 100 primitives) the median of REPEATS calls of
``Distortion.apply`` (validation, copies and the region check included), and its ratio to a trivial baseline
measured in the same run: ``vertex_normals`` of the same mesh (one pass over the faces). Also timed: the
blind extractors and the capacity functions, and ``region_mask`` for each kind of region.

Usage: .venv/bin/python benchmarks/bench_distortions.py [--repeats 5] [--mesh PATH]
(default mesh: ../shared/data/models/happy_buddha_vhacd_monk.off, or MESHSTUDY_SHARED_DATA/models/...).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

from meshstudy.distortions import all_distortions, get
from meshstudy.distortions.cho import cho_capacity, cho_extract
from meshstudy.distortions.regions import region_mask
from meshstudy.distortions.tsq import tsq_capacity, tsq_extract
from meshstudy.geometry.io import load_mesh
from meshstudy.geometry.normals import vertex_normals

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("MESHSTUDY_SHARED_DATA", REPO.parent / "shared" / "data"))
DEFAULT_MESH = SHARED_DATA / "models" / "happy_buddha_vhacd_monk.off"
TARGET_SECONDS = 2.0

EXTRA_CASES: dict[str, list[dict[str, object]]] = {
    "laplacian": [{"iterations": 3}, {"iterations": 10}],
    "bilateral": [{"iterations": 3}],
    "tsq": [{"primitives": 100}],
}


def median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mesh", type=Path, default=DEFAULT_MESH)
    args = ap.parse_args()
    if not args.mesh.is_file():
        print(f"bench_distortions: mesh not found: {args.mesh} (set MESHSTUDY_SHARED_DATA or pass --mesh)")
        return 2
    mesh = load_mesh(args.mesh)
    v, f = mesh.vertices, mesh.faces
    print(f"{args.mesh.name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces; median of {args.repeats} runs")
    base = median_time(lambda: vertex_normals(v, f), args.repeats)
    print(f"baseline vertex_normals: {base * 1000:.1f} ms\n")
    print(f"{'case':64s} {'median':>10s} {'x baseline':>11s}  target < {TARGET_SECONDS:.0f} s")
    slow = []

    def row(label: str, seconds: float, check: bool = True) -> None:
        verdict = ("ok" if seconds < TARGET_SECONDS else "SLOW") if check else ""
        if check and seconds >= TARGET_SECONDS:
            slow.append(label)
        print(f"{label:64s} {seconds * 1000:8.1f} ms {seconds / base:10.1f}x  {verdict}")

    for name, d in all_distortions().items():
        for params in [{}, *EXTRA_CASES.get(name, [])]:
            label = f"{name} {params or '(defaults)'}"
            row(label, median_time(lambda d=d, params=params: d.apply(v, f, params, seed=1), args.repeats))
    # informative, outside the per-distortion target: the paper's "10 times" is 10 passes, and the other
    # reading of it, one pass with sigma_f * sqrt(10), reaches about 10x the triangles per vertex
    for extra in ({"iterations": 10}, {"repeat": "widen", "iterations": 10}):
        seconds = median_time(lambda p=extra: get("bilateral").apply(v, f, p), args.repeats)
        row(f"bilateral {extra} (informative)", seconds, False)
    print()
    marked_tsq = get("tsq").apply(v, f, {}, seed=1)
    marked_cho = get("cho").apply(v, f, {}, seed=1)
    row("tsq_extract (marked)", median_time(lambda: tsq_extract(marked_tsq, f), args.repeats), False)
    row("tsq_extract (unmarked)", median_time(lambda: tsq_extract(v, f), args.repeats), False)
    row("tsq_capacity", median_time(lambda: tsq_capacity(v, f), args.repeats), False)
    row("cho_extract (marked)", median_time(lambda: cho_extract(marked_cho, f), args.repeats), False)
    row("cho_extract (unmarked: tries all 255 lengths)", median_time(lambda: cho_extract(v, f), args.repeats), False)
    row("cho_capacity", median_time(lambda: cho_capacity(v, f), args.repeats), False)
    for region in ("whole", "rough", {"kind": "ball", "center": 0, "radius": 0.2}):
        row(f"region_mask {region}", median_time(lambda r=region: region_mask(v, f, r), args.repeats), False)
    print()
    if slow:
        print(f"over the {TARGET_SECONDS:.0f} s target: {', '.join(slow)}")
        return 1
    print(f"every distortion under the {TARGET_SECONDS:.0f} s target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
