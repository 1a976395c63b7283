"""Speed of stats.correlation.benchmark_metric (the bootstrap per metric x group of a study's analysis), as the
ratio to the previous implementation measured in the same run.

Baseline: ``previous_benchmark_metric`` below, a copy of the function before the bootstrap was sped up (mapped
Pearson refitted from each resample's own data-based start with finite differences, scipy's kendalltau per
resample). Data: k stimuli, metric uniform on [0, 1], MOS a logistic of it plus noise (sd 0.8 on a 1-9 scale),
a new dataset per repeat (the same one for both). Prints, per k, the median seconds of each, the median ratio,
and whether the results agree (point estimates and the Pearson / Spearman / Kendall CIs identical, the largest
move of a mapped-Pearson CI bound).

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
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))

from meshstudy.stats.correlation import (
    CorrelationResult,
    _ci,
    _pearson,
    _spearman,
    benchmark_metric,
    fit_logistic,
)


def previous_benchmark_metric(metric: np.ndarray, mos: np.ndarray, *, n_resamples: int = 2000,
                              seed: int = 0) -> CorrelationResult:
    x = np.asarray(metric, dtype=np.float64)
    y = np.asarray(mos, dtype=np.float64)
    rng = np.random.default_rng(seed)
    mapping = fit_logistic(x, y)
    pred = mapping(x)

    def mapped_r(xs: np.ndarray, ys: np.ndarray) -> float:
        return float(_pearson(fit_logistic(xs, ys, maxfev=400)(xs), ys))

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


EXACT = ("pearson", "pearson_mapped", "spearman", "kendall", "rmse_mapped", "pearson_ci", "spearman_ci",
         "kendall_ci")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 30, 60, 120])
    args = parser.parse_args()
    print(f"benchmark_metric, {args.resamples} resamples, median of {args.repeats} datasets per size")
    print(f"{'k':>5} {'previous s':>11} {'now s':>8} {'ratio':>6} {'exact':>6} {'max mapped-CI move':>19}")
    for k in args.sizes:
        old_t, new_t, ratios, moves, exact = [], [], [], [], True
        for rep in range(args.repeats):
            rng = np.random.default_rng(1000 * k + rep)
            x = rng.uniform(0, 1, k)
            y = 1 + 8 / (1 + np.exp(-(x - 0.5) / 0.15)) + rng.normal(0, 0.8, k)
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
            exact &= all(getattr(old, f) == getattr(new, f) for f in EXACT)
            moves.append(float(np.max(np.abs(np.subtract(old.pearson_mapped_ci, new.pearson_mapped_ci)))))
        print(f"{k:>5} {statistics.median(old_t):>11.3f} {statistics.median(new_t):>8.3f} "
              f"{statistics.median(ratios):>6.1f} {'yes' if exact else 'NO':>6} {max(moves):>19.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
