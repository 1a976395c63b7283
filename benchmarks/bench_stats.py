"""Speed of stats.correlation.benchmark_metric (the bootstrap per metric x group of a study's analysis), as the
ratio to the previous implementation measured in the same run.

Baseline: ``previous_benchmark_metric`` below, a copy of the function before the bootstrap was sped up (the
mapping refitted in each resample by scipy's curve_fit, scipy's kendalltau per resample). Data: k stimuli, metric
uniform on [0, 1], MOS a logistic of it plus noise (sd 0.8 on a 1-9 scale, ``--noise``), a new dataset per
repeat (the same one for both). Prints, per k, the median seconds of each, the median ratio, and whether every
field of the results is identical (point estimates, mapping, all four CIs).

Usage: .venv/bin/python benchmarks/bench_stats.py [--repeats 3] [--resamples 2000] [--sizes 15 30 60 120]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy import optimize, stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))

from meshstudy.stats.correlation import (
    CorrelationResult,
    LogisticMapping,
    _ci,
    _pearson,
    _spearman,
    benchmark_metric,
)


def previous_fit_logistic(xv: np.ndarray, yv: np.ndarray, *, maxfev: int = 20000) -> LogisticMapping:
    def logistic(x: np.ndarray, b1: float, b2: float, b3: float, b4: float) -> np.ndarray:
        return LogisticMapping(b1, b2, b3, abs(b4) + 1e-300)(x)

    spread = float(np.ptp(xv)) or 1.0
    increasing = stats.pearsonr(xv, yv).statistic >= 0 if np.ptp(xv) > 0 and np.ptp(yv) > 0 else True
    lo, hi = float(yv.min()), float(yv.max())
    p0 = [lo, hi] if increasing else [hi, lo]
    p0 += [float(np.median(xv)), spread / 4]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)
            popt, _ = optimize.curve_fit(logistic, xv, yv, p0=p0, maxfev=maxfev)
        mapping = LogisticMapping(float(popt[0]), float(popt[1]), float(popt[2]), abs(float(popt[3])))
        if np.all(np.isfinite(mapping(xv))):
            return mapping
    except (RuntimeError, ValueError):
        pass
    return LogisticMapping(p0[0], p0[1], p0[2], spread * 2)


def previous_benchmark_metric(metric: np.ndarray, mos: np.ndarray, *, n_resamples: int = 2000,
                              seed: int = 0) -> CorrelationResult:
    x = np.asarray(metric, dtype=np.float64)
    y = np.asarray(mos, dtype=np.float64)
    rng = np.random.default_rng(seed)
    mapping = previous_fit_logistic(x, y)
    pred = mapping(x)

    def mapped_r(xs: np.ndarray, ys: np.ndarray) -> float:
        return float(_pearson(previous_fit_logistic(xs, ys, maxfev=400)(xs), ys))

    return CorrelationResult(
        n=len(x),
        pearson=float(stats.pearsonr(x, y).statistic),
        pearson_ci=_ci(_pearson, x, y, n_resamples, rng, True),
        pearson_mapped=float(_pearson(pred, y)),
        pearson_mapped_ci=_ci(mapped_r, x, y, max(200, n_resamples // 10), rng, False),
        spearman=float(stats.spearmanr(x, y).statistic),
        spearman_ci=_ci(_spearman, x, y, n_resamples, rng, True),
        kendall=float(stats.kendalltau(x, y).statistic),
        kendall_ci=_ci(lambda a, b: stats.kendalltau(a, b).statistic, x, y, n_resamples, rng, False),
        rmse_mapped=float(np.sqrt(np.mean((pred - y) ** 2))),
        mapping=mapping,
        notes=[],
    )


FIELDS = ("pearson", "pearson_mapped", "spearman", "kendall", "rmse_mapped", "mapping", "pearson_ci",
          "pearson_mapped_ci", "spearman_ci", "kendall_ci")


def same(a: object, b: object) -> bool:
    return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object))) or repr(a) == repr(b)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 30, 60, 120])
    parser.add_argument("--noise", type=float, default=0.8, help="sd of the MOS noise (3 for a weak metric)")
    args = parser.parse_args()
    print(f"benchmark_metric, {args.resamples} resamples, noise sd {args.noise}, median of {args.repeats} datasets")
    print(f"{'k':>5} {'previous s':>11} {'now s':>8} {'ratio':>6} {'identical':>10}")
    for k in args.sizes:
        old_t, new_t, ratios, exact = [], [], [], True
        for rep in range(args.repeats):
            rng = np.random.default_rng(1000 * k + rep)
            x = rng.uniform(0, 1, k)
            y = 1 + 8 / (1 + np.exp(-(x - 0.5) / 0.15)) + rng.normal(0, args.noise, k)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                old = previous_benchmark_metric(x, y, n_resamples=args.resamples)
                t1 = time.perf_counter()
                new = benchmark_metric(x, y, n_resamples=args.resamples)
                t2 = time.perf_counter()
            old_t.append(t1 - t0)
            new_t.append(t2 - t1)
            ratios.append((t1 - t0) / (t2 - t1))
            exact &= all(same(getattr(old, f), getattr(new, f)) for f in FIELDS)
        print(f"{k:>5} {statistics.median(old_t):>11.3f} {statistics.median(new_t):>8.3f} "
              f"{statistics.median(ratios):>6.1f} {'yes' if exact else 'NO':>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
