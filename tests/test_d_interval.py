"""Tests of the exact D-optimality interval (behaviours.viewpoint.d_interval)."""

import numpy as np
import pytest
from scipy import signal, stats

from behaviours.viewpoint.d_interval import d_optimality_interval, log_det_pivot_mean, log_det_pivot_quantiles

SD_M = np.array([0.002, 0.0015, 0.001])  # per-dimension sd, metres
CORR = np.array([[1.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 1.0]])
SIGMA_M2 = CORR * np.outer(SD_M, SD_M)
TRUE_D_CM6 = 1.0 / np.linalg.det(SIGMA_M2 * 1e4)
MEAN_M = np.array([0.30, 0.20, 0.10])
PROBS = (0.001, 0.025, 0.5, 0.975, 0.999)


def draw(rng, n, size=None):
    shape = (n, 3) if size is None else (size, n, 3)
    return MEAN_M + rng.standard_normal(shape) @ np.linalg.cholesky(SIGMA_M2).T


@pytest.mark.parametrize("n", [3, 10, 1000])
def test_pivot_quantiles_equal_chi2_closed_form_for_one_parameter(n):
    exact = np.log(stats.chi2.ppf(PROBS, n - 1) / (n - 1))
    np.testing.assert_allclose(log_det_pivot_quantiles(n, 1, PROBS), exact, atol=1e-4)


@pytest.mark.parametrize("n", [4, 10, 1000])
def test_pivot_quantiles_equal_duplication_formula_for_two_parameters(n):
    # chi2(n-1) chi2(n-2) has the law of (chi2(2n-4) / 2)^2 (Legendre duplication).
    exact = 2.0 * np.log(stats.chi2.ppf(PROBS, 2 * n - 4) / 2.0) - 2.0 * np.log(n - 1)
    np.testing.assert_allclose(log_det_pivot_quantiles(n, 2, PROBS), exact, atol=1e-4)


def test_pivot_quantiles_match_monte_carlo_for_three_parameters():
    rng = np.random.default_rng(3)
    n = 12
    draws = sum(
        np.log(stats.chi2.rvs(n - i, size=400_000, random_state=rng)) for i in (1, 2, 3)
    ) - 3 * np.log(n - 1)
    np.testing.assert_allclose(
        log_det_pivot_quantiles(n, 3, PROBS[1:4]), np.quantile(draws, PROBS[1:4]), atol=0.02
    )


def test_pivot_mean_matches_monte_carlo():
    rng = np.random.default_rng(4)
    w = stats.wishart.rvs(df=9, scale=np.eye(3), size=100_000, random_state=rng) / 9.0
    assert log_det_pivot_mean(10, 3) == pytest.approx(np.mean(np.linalg.slogdet(w)[1]), abs=0.01)


def test_interval_covers_true_d_in_95_percent_of_2000_draws():
    rng = np.random.default_rng(5)
    hits = [
        (r := d_optimality_interval(x, level=0.95)).ci_low <= TRUE_D_CM6 <= r.ci_high
        for x in draw(rng, 30, 2000)
    ]
    assert 0.93 <= np.mean(hits) <= 0.97


def test_interval_is_in_cm6_for_samples_in_metres():
    x = draw(np.random.default_rng(6), 50)
    r = d_optimality_interval(x)
    assert r.d_point == pytest.approx(1.0 / np.linalg.det(np.cov(x * 100.0, rowvar=False)), rel=1e-9)
    assert r.log10_d == pytest.approx(np.log10(r.d_point))
    assert r.ci_low < r.d_point < r.ci_high


def test_bias_correction_removes_upward_bias_at_n_10():
    rng = np.random.default_rng(7)
    res = [d_optimality_interval(x) for x in draw(rng, 10, 2000)]
    point = np.log([r.d_point / TRUE_D_CM6 for r in res])
    corrected = np.log([r.d_bias_corrected / TRUE_D_CM6 for r in res])
    assert np.exp(np.median(point)) > 1.7  # the point estimate is about 2x too high
    assert abs(np.mean(corrected)) < 0.06  # log D is unbiased after correction (s.e. 0.02)


def _ar1_draws(rng, rho, n, size):
    z = rng.standard_normal((size, n, 3))
    z[:, 0, :] /= np.sqrt(1.0 - rho**2)  # stationary start
    e = signal.lfilter([np.sqrt(1.0 - rho**2)], [1.0, -rho], z, axis=1)
    return MEAN_M + e @ np.linalg.cholesky(SIGMA_M2).T


def test_effective_sample_size_restores_coverage_for_correlated_frames():
    from behaviours.viewpoint.shape_samples import effective_sample_size

    rng = np.random.default_rng(8)
    xs = _ar1_draws(rng, 0.8, 200, 600)
    naive = np.mean([(r := d_optimality_interval(x)).ci_low <= TRUE_D_CM6 <= r.ci_high for x in xs])
    fixed = np.mean(
        [
            (r := d_optimality_interval(x, n_eff=effective_sample_size(x))).ci_low <= TRUE_D_CM6 <= r.ci_high
            for x in xs
        ]
    )
    assert naive < 0.8
    assert 0.92 <= fixed <= 0.98


def test_mcd_interval_covers_near_95_percent_at_n_100():
    rng = np.random.default_rng(9)
    hits = [
        (r := d_optimality_interval(x, covariance="mcd")).ci_low <= TRUE_D_CM6 <= r.ci_high
        for x in draw(rng, 100, 150)
    ]
    assert 0.90 <= np.mean(hits) <= 0.99


def test_rejects_too_few_samples():
    with pytest.raises(ValueError):
        d_optimality_interval(np.zeros((3, 3)))
