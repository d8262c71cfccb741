"""Tests of sample canonicalisation, robust covariance and effective sample size."""

import numpy as np
import pytest
from scipy import signal

from behaviours.viewpoint.d_interval import d_optimality_interval
from behaviours.viewpoint.shape_samples import canonicalise, effective_sample_size, robust_covariance

SD_M = np.array([0.002, 0.0015, 0.001])
MEAN_M = np.array([0.30, 0.20, 0.10])


def clean(rng, n, yaw_rad=0.3, yaw_sd=0.02):
    return MEAN_M + rng.standard_normal((n, 3)) * SD_M, yaw_rad + yaw_sd * rng.standard_normal(n)


def relabel(x, yaw, rng, fraction):
    """Report some frames as (L2, L1, L3) with yaw + 90 deg (+ 180 deg at random): same cuboid."""
    x, yaw = x.copy(), yaw.copy()
    idx = rng.random(len(x)) < fraction
    x[idx] = x[idx][:, [1, 0, 2]]
    yaw[idx] += np.pi / 2 + np.pi * rng.integers(0, 2, idx.sum())
    return x, yaw


def test_canonicalise_restores_samples_and_d_of_swapped_frames():
    rng = np.random.default_rng(1)
    x, yaw = clean(rng, 500)
    mixed, mixed_yaw = relabel(x, yaw, rng, 0.3)
    assert d_optimality_interval(mixed).log10_d < d_optimality_interval(x).log10_d - 2.0
    canon, _ = canonicalise(mixed, mixed_yaw)
    np.testing.assert_array_equal(canon, x)
    assert d_optimality_interval(canon).d_point == pytest.approx(d_optimality_interval(x).d_point, rel=1e-9)


def test_canonicalise_folds_yaws_into_one_90_degree_range():
    rng = np.random.default_rng(2)
    x, yaw = clean(rng, 400, yaw_rad=np.radians(44.0), yaw_sd=np.radians(3.0))  # straddles 45 deg
    mixed, mixed_yaw = relabel(x, yaw, rng, 0.5)
    canon, folded = canonicalise(mixed, mixed_yaw)
    assert np.ptp(folded) < np.pi / 2
    np.testing.assert_array_equal(canon, x)  # no spurious swaps at the 45 deg boundary


def test_canonicalise_puts_the_longer_edge_first():
    rng = np.random.default_rng(3)
    x, yaw = clean(rng, 100)
    canon, folded = canonicalise(x[:, [1, 0, 2]], yaw + np.pi / 2)  # every frame labelled width-first
    np.testing.assert_array_equal(canon, x)
    assert np.median(canon[:, 0]) > np.median(canon[:, 1])


def test_mcd_holds_log10_d_with_one_percent_undetected_flips():
    rng = np.random.default_rng(4)
    x, _ = clean(rng, 1000)
    bad = x.copy()
    idx = rng.choice(1000, 10, replace=False)
    bad[idx] = bad[idx][:, [1, 0, 2]]  # L1/L2 swapped, yaw not telling
    reference = d_optimality_interval(x).log10_d
    assert d_optimality_interval(bad).log10_d < reference - 1.0  # sample covariance loses a decade or more
    assert abs(d_optimality_interval(bad, covariance="mcd").log10_d - reference) < 0.04


def test_robust_covariance_keeps_clean_samples():
    rng = np.random.default_rng(5)
    x, _ = clean(rng, 300)
    cov, support = robust_covariance(x * 100.0)
    assert support.mean() > 0.99
    assert np.log(np.linalg.det(cov) / np.linalg.det(np.cov(x * 100.0, rowvar=False))) == pytest.approx(
        0.0, abs=0.05
    )


def test_effective_sample_size_is_n_for_independent_frames():
    x, _ = clean(np.random.default_rng(6), 1000)
    assert effective_sample_size(x) > 900


def test_effective_sample_size_matches_ar1_variance_formula():
    rng = np.random.default_rng(7)
    rho, n = 0.7, 20_000
    e = signal.lfilter([1.0], [1.0, -rho], rng.standard_normal((n, 3)), axis=0)
    expected = n * (1 - rho**2) / (1 + rho**2)
    assert effective_sample_size(e) == pytest.approx(expected, rel=0.1)
    assert effective_sample_size(e, target="mean") == pytest.approx(n * (1 - rho) / (1 + rho), rel=0.1)
