"""Metric benchmarking: correlations agree with scipy, the logistic mapping recovers a known curve,
bootstrap intervals cover, and Williams' test detects a real difference between dependent correlations."""

import numpy as np
import pytest
from scipy import stats

from meshstudy.stats import benchmark_metric, compare_dependent_correlations, fit_logistic
from meshstudy.stats.correlation import LogisticMapping


def test_logistic_mapping_recovers_known_curve():
    true = LogisticMapping(0.5, 9.0, 2.0, 0.7)
    x = np.linspace(-1, 5, 40)
    fit = fit_logistic(x, true(x))
    assert fit(x) == pytest.approx(true(x), abs=1e-4)


def test_decreasing_relation_gives_decreasing_mapping():
    x = np.linspace(0, 1, 20)
    fit = fit_logistic(x, 10 - 8 * x)
    assert np.all(np.diff(fit(x)) < 0)


def test_benchmark_agrees_with_scipy_and_mapping_helps_a_nonlinear_metric():
    rng = np.random.default_rng(6)
    metric = rng.uniform(0, 1, 40) ** 3  # MOS depends on the cube root: monotonic but nonlinear
    mos = 10 * np.cbrt(metric) + rng.normal(0, 0.3, 40)
    r = benchmark_metric(metric, mos, n_resamples=500, seed=1)
    assert r.n == 40
    assert r.pearson == pytest.approx(stats.pearsonr(metric, mos).statistic)
    assert r.spearman == pytest.approx(stats.spearmanr(metric, mos).statistic)
    assert r.kendall == pytest.approx(stats.kendalltau(metric, mos).statistic)
    assert r.pearson_mapped > r.pearson
    assert r.rmse_mapped < np.std(mos)
    for value, (lo, hi) in [(r.pearson, r.pearson_ci), (r.spearman, r.spearman_ci), (r.kendall, r.kendall_ci)]:
        assert lo <= value <= hi


def test_undefined_metric_values_are_left_out_and_noted():
    x = np.array([0.1, 0.2, np.nan, 0.4, 0.5, 0.6])
    y = np.array([1.0, 2.0, 3.0, 4.1, 5.0, 6.2])
    r = benchmark_metric(x, y, n_resamples=200)
    assert r.n == 5
    assert r.notes == ["1 stimuli without a finite value left out"]


def test_williams_test_detects_a_better_metric_and_not_an_equal_one():
    rng = np.random.default_rng(7)
    n = 60
    mos = rng.normal(size=n)
    good = mos + rng.normal(0, 0.3, n)
    poor = mos + rng.normal(0, 1.5, n)
    res = compare_dependent_correlations(mos, good, poor)
    assert res.r_a > res.r_b and res.p_value < 0.01 and res.df == n - 3
    same = compare_dependent_correlations(mos, good, 2 * good + 1)
    assert same.p_value > 0.5


def test_williams_test_keeps_its_size_under_the_null():
    # Two metrics equally good: the test should reject at about its nominal 5 % rate.
    rng = np.random.default_rng(8)
    rejections = 0
    runs = 300
    for _ in range(runs):
        mos = rng.normal(size=40)
        a = mos + rng.normal(0, 1, 40)
        b = mos + rng.normal(0, 1, 40)
        rejections += compare_dependent_correlations(mos, a, b).p_value < 0.05
    assert 0.01 <= rejections / runs <= 0.10
