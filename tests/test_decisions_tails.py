"""Heavy tails and outliers: the robust D is the sample D on Gaussian data, and the rates hold."""

import numpy as np

from behaviours.viewpoint.d_interval import interval_from_log_det
from behaviours.viewpoint.look_statistic import elliptical_kappa, look_statistic
from behaviours.viewpoint.optimality import criteria_from_samples
from tests.decision_streams import TRUE_D_CM6, max_rate, policy_d, stream

TRIALS = 300


def test_robust_d_estimates_the_same_d_as_the_sample_covariance_on_gaussian_samples():
    rng = np.random.default_rng(11)
    ratios = []
    for n in (15, 50, 200):
        for _ in range(100):
            x = stream(rng, "iid", n)
            robust = criteria_from_samples(x, "robust").log10_d
            ratios.append(robust - criteria_from_samples(x, "sample").log10_d)
    # Mean log10 ratio within 0.01 (2 %): the estimator is Gaussian-consistent at every n.
    assert abs(np.mean(ratios)) < 0.01


def test_robust_d_of_many_gaussian_samples_is_the_true_d():
    x = stream(np.random.default_rng(12), "iid", 100_000)
    assert abs(criteria_from_samples(x, "robust").d_optimality / TRUE_D_CM6 - 1.0) < 0.02


def test_two_percent_flips_leave_the_robust_d_within_5_percent_of_the_truth():
    x = stream(np.random.default_rng(13), "flip2%", 2000)
    assert abs(criteria_from_samples(x, "robust").d_optimality / TRUE_D_CM6 - 1.0) < 0.05
    assert criteria_from_samples(x, "sample").d_optimality < TRUE_D_CM6 / 100.0  # what it protects from


def test_gaussian_samples_pass_the_tail_diagnostic_and_t5_samples_do_not():
    rng = np.random.default_rng(14)
    assert np.mean([elliptical_kappa(stream(rng, "iid", 200) * 100) == 0.0 for _ in range(50)]) > 0.9
    assert np.mean([elliptical_kappa(stream(rng, "t5", 200) * 100) > 0.5 for _ in range(50)]) > 0.7


def test_bounds_hold_their_5_percent_on_multivariate_t5_samples():
    truth = policy_d("t5", "robust")
    rng = np.random.default_rng(15)
    low = high = 0
    for _ in range(TRIALS):
        st = look_statistic(stream(rng, "t5", 200), 100.0, "robust", dependence=True, tails=True)
        ci = interval_from_log_det(st.log_det_s, st.n_used, 3, 0.90, n_eff=st.n_eff)
        low += ci.ci_low > truth
        high += ci.ci_high < truth
    assert low / TRIALS <= max_rate(0.05, TRIALS) and high / TRIALS <= max_rate(0.05, TRIALS)
