"""Metric benchmarking: correlations agree with scipy, the logistic mapping recovers a known curve,
bootstrap intervals cover, and Williams' test detects a real difference between dependent correlations."""

import warnings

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


def test_vectorised_kendall_equals_scipy_on_data_with_ties():
    from meshstudy.stats.correlation import kendall_tau_b

    rng = np.random.default_rng(11)
    nan_cases = 0
    for _ in range(300):
        n = int(rng.integers(2, 45))
        x = rng.integers(0, int(rng.integers(1, 8)), n).astype(float)  # heavy ties, sometimes all equal
        y = np.round(rng.normal(size=n) + 0.5 * x, int(rng.integers(0, 2)))
        ours, ref = kendall_tau_b(x, y), stats.kendalltau(x, y).statistic
        if np.isnan(ref):
            nan_cases += 1
            assert np.isnan(ours)
        else:
            assert ours == pytest.approx(ref, abs=1e-12)
    assert nan_cases > 0  # the all-tied case was exercised
    x, y = rng.normal(size=200), rng.normal(size=200)
    assert kendall_tau_b(x, y) == pytest.approx(stats.kendalltau(x, y).statistic, abs=1e-12)


def _curve_fit_logistic(x, y, maxfev):
    """fit_logistic as it was, with scipy's curve_fit: the reference for the faster fit."""
    from scipy import optimize

    def logistic(x, b1, b2, b3, b4):
        return LogisticMapping(b1, b2, b3, abs(b4) + 1e-300)(x)

    spread = float(np.ptp(x)) or 1.0
    increasing = stats.pearsonr(x, y).statistic >= 0 if np.ptp(x) > 0 and np.ptp(y) > 0 else True
    p0 = [y.min(), y.max()] if increasing else [y.max(), y.min()]
    p0 += [float(np.median(x)), spread / 4]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            popt, _ = optimize.curve_fit(logistic, x, y, p0=p0, maxfev=maxfev)
        mapping = LogisticMapping(float(popt[0]), float(popt[1]), float(popt[2]), abs(float(popt[3])))
        if np.all(np.isfinite(mapping(x))):
            return mapping
    except (RuntimeError, ValueError):
        pass
    return LogisticMapping(p0[0], p0[1], p0[2], spread * 2)


def test_fit_logistic_equals_curve_fit_on_resamples_including_failed_fits():
    rng = np.random.default_rng(14)
    fallbacks = 0
    for trial in range(6):
        n = (12, 25, 50)[trial % 3]
        x = rng.uniform(0, 1, n)
        # a clear logistic, a weak relation, a steep step: fits that converge, stall and fail
        scale, noise = ((0.15, 0.8), (0.5, 3.0), (0.01, 0.2))[trial // 2]
        y = 1 + 8 / (1 + np.exp(-(x - 0.5) / scale)) + rng.normal(0, noise, n)
        for i in rng.integers(0, n, (40, n)):
            ours, ref = fit_logistic(x[i], y[i], maxfev=400), _curve_fit_logistic(x[i], y[i], 400)
            assert ours == ref  # bit for bit
            fallbacks += ref.b4 == (float(np.ptp(x[i])) or 1.0) * 2
    assert fallbacks > 0  # failed fits were exercised


def _previous_intervals(x, y, n_resamples, seed):
    """The CIs as computed before the bootstrap was sped up: the same scipy calls in the same rng order, with
    scipy's kendalltau per resample and the mapping refitted by curve_fit in each resample."""
    from meshstudy.stats.correlation import _pearson, _spearman

    rng = np.random.default_rng(seed)

    def ci(statistic, resamples, vectorized):
        res = stats.bootstrap((x, y), statistic, paired=True, vectorized=vectorized, n_resamples=resamples,
                              method="percentile", rng=rng)
        return res.confidence_interval.low, res.confidence_interval.high

    def mapped_r(xs, ys):
        return float(_pearson(_curve_fit_logistic(xs, ys, 400)(xs), ys))

    return {
        "pearson_ci": ci(_pearson, n_resamples, True),
        "pearson_mapped_ci": ci(mapped_r, max(200, n_resamples // 10), False),
        "spearman_ci": ci(_spearman, n_resamples, True),
        "kendall_ci": ci(lambda a, b: stats.kendalltau(a, b).statistic, n_resamples, False),
    }


def test_intervals_equal_the_previous_implementation():
    rng = np.random.default_rng(12)
    n = 40
    metric = np.round(rng.uniform(0, 1, n), 2)  # some tied metric values
    mos = 1 + 8 / (1 + np.exp(-(metric - 0.5) / 0.15)) + rng.normal(0, 0.8, n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = _previous_intervals(metric, mos, 600, seed=3)
    r = benchmark_metric(metric, mos, n_resamples=600, seed=3)
    assert r.pearson_ci == ref["pearson_ci"]
    assert r.spearman_ci == ref["spearman_ci"]
    assert r.kendall_ci == pytest.approx(ref["kendall_ci"], abs=1e-12)
    assert r.pearson_mapped_ci == ref["pearson_mapped_ci"]


def test_same_seed_same_result_and_another_seed_another_interval():
    rng = np.random.default_rng(13)
    metric = rng.uniform(0, 1, 30)
    mos = 10 * metric + rng.normal(0, 1, 30)
    a = benchmark_metric(metric, mos, n_resamples=300, seed=5)
    b = benchmark_metric(metric, mos, n_resamples=300, seed=5)
    c = benchmark_metric(metric, mos, n_resamples=300, seed=6)
    assert a == b
    assert c.kendall_ci != a.kendall_ci and c.pearson_mapped_ci != a.pearson_mapped_ci
    assert c.kendall == a.kendall
