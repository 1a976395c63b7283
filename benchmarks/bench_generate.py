"""Speed of stimulus generation: the whole paper-2009 study (target < 60 s) and the demo, with figures.

For each config, in one run:
- ``generate, 1 worker`` and ``generate, N workers`` (N = CPUs): the full ``generate_study`` into a fresh
  folder (plan, every distortion, every file, every metric, the manifest), median of REPEATS;
- ``ensure_generated, up to date``: the same call on a folder that is already complete (hashing the files);
- baseline ``files only``: writing the float64 OFF master and the GLB of the model's original once per
  stimulus (what any generator must do at least), measured in the same run; the ratios are against it;
- a breakdown of one serial pass: time spent per distortion kind, in file writing, and in the metrics;
- CPU seconds (this process and its finished workers) beside the wall time of the generate rows: on a shared,
  loaded machine the wall-clock speed-up of the pool understates what it gives on idle CPUs, the CPU column
  shows the pool's overhead (pickling, worker start, each worker building its model references).

Usage: .venv/bin/python benchmarks/bench_generate.py [--repeats 3] [--quick] [--models-dir DIR]
(the paper-2009 config reads horse_vhacd.off from ../shared/data/models or MESHSTUDY_MODELS_DIR).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from meshstudy.geometry.gltf import to_glb
from meshstudy.geometry.io import off_bytes
from meshstudy.geometry.mesh import Mesh
from meshstudy.studies import generate as gen
from meshstudy.studies.config import load_study_config

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "study_configs"
SHARED_DATA = Path(os.environ.get("MESHSTUDY_SHARED_DATA", REPO.parent / "shared" / "data"))
SHARED_MODELS = Path(os.environ.get("MESHSTUDY_MODELS_DIR", SHARED_DATA / "models"))


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


CPU: dict[str, list[float]] = defaultdict(list)  # label -> CPU seconds (this process + finished workers)


def timed(fn: Callable[[], object], label: str = "") -> float:
    c0, t0 = _cpu(), time.perf_counter()
    fn()
    wall = time.perf_counter() - t0
    CPU[label].append(_cpu() - c0)
    return wall


def files_only(config_path: Path, models_dir: Path | None, out: Path) -> float:
    """Write each model's original (OFF + GLB) once per stimulus of that model: the I/O floor."""
    cfg = load_study_config(config_path)
    _, jobs, _ = gen._plan(cfg, config_path.parent, models_dir, out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for k, job in enumerate(jobs):
        mesh = Mesh(job.ref_vertices, job.faces)
        (out / f"{k}.off").write_bytes(off_bytes(mesh))
        (out / f"{k}.glb").write_bytes(to_glb(mesh.vertices, mesh.faces))
    return time.perf_counter() - t0


def breakdown(config_path: Path, models_dir: Path | None, out: Path) -> dict[str, float]:
    """Seconds per phase of one serial pass: plan, each distortion kind, files, metrics."""
    cfg = load_study_config(config_path)
    spent: dict[str, float] = defaultdict(float)
    t0 = time.perf_counter()
    _, jobs, _ = gen._plan(cfg, config_path.parent, models_dir, out)
    spent["plan (load, check, region masks)"] = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    for job in jobs:
        kind = "original" if job.kind == "original" else "+".join(s["distortion"] for s in job.steps) or job.kind
        t0 = time.perf_counter()
        v = gen._vertices(job)
        spent[f"distortion {kind}"] += time.perf_counter() - t0
        mesh = Mesh(v, job.faces)
        t0 = time.perf_counter()
        (out / f"{job.sid}.off").write_bytes(off_bytes(mesh))
        (out / f"{job.sid}.glb").write_bytes(to_glb(mesh.vertices, mesh.faces))
        spent["files (OFF + GLB)"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        gen._score(job, mesh.vertices)
        spent["metrics (incl. building each model's reference)"] += time.perf_counter() - t0
    gen._REFERENCES.clear()
    return dict(spent)


def bench(name: str, models_dir: Path | None, repeats: int, tmp: Path) -> None:
    path = CONFIGS / f"{name}.yaml"
    cfg = load_study_config(path)
    n_stimuli = sum(len(m.stimulus_ids()) for m in cfg.models)
    cpus = os.cpu_count() or 1
    rows: dict[str, list[float]] = defaultdict(list)
    for r in range(repeats):
        rows["files only (baseline)"].append(files_only(path, models_dir, tmp / f"{name}-base-{r}"))
        for w in sorted({1, cpus}):
            out = tmp / f"{name}-{w}-{r}"
            label = f"generate, {w} worker{'s' if w > 1 else ''}"
            rows[label].append(
                timed(lambda out=out, w=w: gen.generate_study(
                    cfg, base_dir=path.parent, out_dir=out, models_dir=models_dir, workers=w, progress=False),
                    f"{name}/{label}")
            )
        done = tmp / f"{name}-1-{r}"
        rows["ensure_generated, up to date"].append(
            timed(lambda done=done: gen.ensure_generated(
                cfg, base_dir=path.parent, out_dir=done, models_dir=models_dir, workers=1, progress=False))
        )
    base = statistics.median(rows["files only (baseline)"])
    print(f"\n{name}: {n_stimuli} stimuli, {len(cfg.models)} models; median of {repeats} on {cpus} CPUs")
    print(f"  {'step':40s} {'median s':>9s} {'x baseline':>11s} {'s/stimulus':>11s} {'CPU s':>7s}")
    for label, values in rows.items():
        med = statistics.median(values)
        cpu = CPU.get(f"{name}/{label}")
        shown = f"{statistics.median(cpu):7.2f}" if cpu else f"{'':7s}"
        print(f"  {label:40s} {med:9.2f} {med / base:11.1f} {med / n_stimuli:11.3f} {shown}")
    if cpus > 1:
        one = statistics.median(rows["generate, 1 worker"])
        many = statistics.median(rows[f"generate, {cpus} workers"])
        print(f"  speed-up with {cpus} workers: {one / many:.2f}x (load average now {os.getloadavg()[0]:.1f}: "
              "other work on the machine takes its share of the CPUs)")
    print("  one serial pass, by phase:")
    for label, seconds in sorted(breakdown(path, models_dir, tmp / f"{name}-parts").items(), key=lambda kv: -kv[1]):
        print(f"    {label:48s} {seconds:7.2f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one repeat, demo only")
    parser.add_argument("--models-dir", type=Path, default=SHARED_MODELS)
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats
    with tempfile.TemporaryDirectory(prefix="bench-generate-") as tmp:
        bench("demo", None, repeats, Path(tmp))
        if args.quick:
            return 0
        if not (args.models_dir / "horse_vhacd.off").is_file():
            print(f"\npaper-2009: skipped, {args.models_dir / 'horse_vhacd.off'} not found (use --models-dir)")
            return 0
        bench("paper-2009", args.models_dir, repeats, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
