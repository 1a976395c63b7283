"""Statistics of a study: arrays in, numbers out (no database, no web).

- :mod:`.mos`: mean opinion scores with Student-t confidence intervals, DMOS against a hidden reference,
  per-observer z-score normalisation.
- :mod:`.screening`: observer screening of ITU-R BT.500 (the beta2 kurtosis test with P/Q counts).
- :mod:`.correlation`: metric benchmarking: Pearson (raw and after a monotonic logistic mapping, as VQEG /
  ITU-T P.1401), Spearman, Kendall, RMSE, bootstrap confidence intervals, and the test of whether two metrics'
  correlations with the same MOS differ.

Statistics come from scipy (pearsonr, spearmanr, kendalltau, bootstrap, curve_fit, t); only the BT.500
screening rule and Williams' test for dependent correlations, which scipy does not have, are written here.
"""

from meshstudy.stats.correlation import (
    CorrelationResult,
    LogisticMapping,
    benchmark_metric,
    compare_dependent_correlations,
    fit_logistic,
)
from meshstudy.stats.mos import MosRow, dmos, mean_opinion_scores, zscore_by_observer
from meshstudy.stats.screening import ObserverScreening, bt500_screening

__all__ = [
    "CorrelationResult",
    "LogisticMapping",
    "MosRow",
    "ObserverScreening",
    "benchmark_metric",
    "bt500_screening",
    "compare_dependent_correlations",
    "dmos",
    "fit_logistic",
    "mean_opinion_scores",
    "zscore_by_observer",
]
