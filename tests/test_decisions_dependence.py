"""Decisions on correlated frames: the stated one-sided rates hold for AR(1) streams."""

import functools

import numpy as np

from behaviours.viewpoint.assessment import ViewPolicy, assess_view
from behaviours.viewpoint.d_interval import interval_from_log_det
from behaviours.viewpoint.look_statistic import look_statistic
from tests.decision_streams import TRUE_D_CM6, max_rate, stream

TRIALS = 300


@functools.cache
def one_sided_errors(kind: str, n: int, seed: int) -> tuple[float, float, float]:
    """(P(lower 95% bound > D), P(upper 95% bound < D), P(look invalid)) at a fixed n."""
    rng = np.random.default_rng(seed)
    low = high = invalid = 0
    for _ in range(TRIALS):
        st = look_statistic(stream(rng, kind, n), 100.0, "robust", dependence=True, tails=True)
        ci = interval_from_log_det(st.log_det_s, st.n_used, 3, 0.90, n_eff=st.n_eff)
        low += ci.ci_low > TRUE_D_CM6
        high += ci.ci_high < TRUE_D_CM6
        invalid += not st.valid
    return low / TRIALS, high / TRIALS, invalid / TRIALS


def test_bounds_hold_their_5_percent_on_ar1_frames_with_rho_0_9():
    low, high, _ = one_sided_errors("ar0.9", 300, 1)
    assert low <= max_rate(0.05, TRIALS) and high <= max_rate(0.05, TRIALS)


def test_bounds_hold_their_5_percent_on_ar1_frames_with_rho_0_5_at_small_n():
    low, high, _ = one_sided_errors("ar0.5", 60, 2)
    assert low <= max_rate(0.05, TRIALS) and high <= max_rate(0.05, TRIALS)


def test_a_look_at_strongly_correlated_frames_waits_for_enough_samples():
    rng = np.random.default_rng(3)
    few = look_statistic(stream(rng, "ar0.9", 40), 100.0, "robust")
    many = look_statistic(stream(rng, "ar0.9", 1000), 100.0, "robust")
    assert not few.valid and "autocorrelation time" in few.reason
    assert many.valid and 0.8 < many.rho < 0.97


def test_independent_frames_are_not_penalised():
    st = look_statistic(stream(np.random.default_rng(4), "iid", 200), 100.0, "robust")
    assert st.valid and st.n_eff > 0.8 * 200


def test_sequential_rule_on_rho_0_5_frames_rarely_accepts_a_view_at_the_indifference_boundary():
    # The tree's setting: sequential, indifference 1.414, robust covariance; the true D is 1/1.414 of
    # the threshold, where P(accept) must stay <= alpha = 5 %.
    policy = ViewPolicy(
        threshold=TRUE_D_CM6 * 1.414, rule="sequential", indifference=1.414, covariance="robust"
    )
    rng = np.random.default_rng(5)
    trials, accepted = 100, 0
    for _ in range(trials):
        x = stream(rng, "ar0.5", 1000)
        yaws = np.full(len(x), 0.3)
        n = 0
        while True:
            n += policy.next_batch(n)
            verdict = assess_view(policy, x[:n], yaws[:n])
            if verdict is not None:
                break
        accepted += verdict.above
    assert accepted / trials <= max_rate(0.05, trials)
