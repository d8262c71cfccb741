"""Tests of the group-sequential D rule (behaviours.viewpoint.stopping_rule)."""

import functools

import numpy as np
import pytest

from behaviours.viewpoint.d_interval import log_det_pivot_quantiles
from behaviours.viewpoint.stopping_rule import Decision, SequentialDRule, geometric_looks

SD_M = np.array([0.002, 0.0015, 0.001])
MEAN_M = np.array([0.30, 0.20, 0.10])
TRUE_D_CM6 = 1.0 / np.prod((SD_M * 100.0) ** 2)
TRIALS = 2000
SLACK = 0.015  # 3 Monte Carlo standard errors at a rate of 5 % over 2000 trials


def run(rule, x):
    """Drive the rule as the behaviour would: collect next_n, look, repeat."""
    n = 0
    while True:
        n += rule.next_n(n)
        result = rule.assess(x[:n])
        if result.decision is not Decision.CONTINUE:
            return result


@functools.cache
def paths(seed):
    return MEAN_M + np.random.default_rng(seed).standard_normal((TRIALS, 1000, 3)).astype(np.float64) * SD_M


@functools.cache
def outcomes(ratio, indifference, seed):
    rule = SequentialDRule(threshold_d=TRUE_D_CM6 / ratio, indifference=indifference)
    res = [run(rule, x) for x in paths(seed)]
    return np.array([r.decision.value for r in res]), np.array([r.n_used for r in res])


def test_false_above_rate_at_threshold_is_within_alpha():
    decisions, _ = outcomes(1.0, 1.0, 11)
    assert np.mean(decisions == "above") <= 0.05 + SLACK


def test_false_below_rate_at_threshold_is_within_beta():
    decisions, _ = outcomes(1.0, 1.0, 11)
    assert np.mean(decisions == "below") <= 0.05 + SLACK


def test_naive_peeking_at_the_same_looks_exceeds_alpha():
    looks = geometric_looks(10, 1.5, 1000)
    crit = {n: float(log_det_pivot_quantiles(n, 3, 0.05)) for n in looks}  # uncorrected 5 % per look
    log_t = np.log(TRUE_D_CM6)
    false_above = 0
    for x in paths(11):
        for n in looks:
            log_d = -np.linalg.slogdet(np.cov(x[:n] * 100.0, rowvar=False))[1]
            if log_d + crit[n] > log_t:
                false_above += 1
                break
    assert false_above / TRIALS > 0.05 + 0.05  # about 26 %


def test_false_above_rate_at_half_threshold_is_within_alpha_with_indifference():
    decisions, _ = outcomes(0.5, np.sqrt(2.0), 12)
    assert np.mean(decisions == "above") <= 0.05 + SLACK


def test_false_below_rate_at_twice_threshold_is_within_beta_with_indifference():
    decisions, _ = outcomes(2.0, np.sqrt(2.0), 13)
    assert np.mean(decisions == "below") <= 0.05 + SLACK


def test_decides_at_twice_threshold_with_10x_fewer_samples_than_paper():
    decisions, n_used = outcomes(2.0, np.sqrt(2.0), 13)
    assert np.mean(decisions == "above") > 0.95
    assert np.mean(n_used) <= 100


def test_undecided_at_cap_when_estimate_equals_threshold():
    rng = np.random.default_rng(14)
    z = rng.standard_normal((1000, 3))
    z = (z - z.mean(0)) @ np.linalg.inv(np.linalg.cholesky(np.cov(z, rowvar=False))).T  # sample cov = I
    x = MEAN_M + z * SD_M  # so 1/det(S) equals the threshold exactly
    rule = SequentialDRule(threshold_d=TRUE_D_CM6)
    assert rule.decide(x) is Decision.UNDECIDED


def test_repeated_calls_between_looks_reuse_the_last_look():
    x = paths(11)[0]
    rule = SequentialDRule(threshold_d=TRUE_D_CM6)
    assert rule.assess(x[:14]) == rule.assess(x[:10])
    assert rule.assess(x[:14]).n_used == 10
    assert rule.decide(x[:9]) is Decision.CONTINUE


def test_next_n_counts_samples_to_the_next_look():
    rule = SequentialDRule(threshold_d=1e6)
    assert rule.schedule[:3] == (10, 15, 22) and rule.schedule[-1] == 1000
    assert [rule.next_n(0), rule.next_n(10), rule.next_n(12), rule.next_n(1000)] == [10, 5, 3, 0]


def test_mcd_rule_starts_looking_at_50_samples():
    assert SequentialDRule(threshold_d=1e6, covariance="mcd").schedule[0] == 50


def test_invalid_configuration_is_rejected():
    with pytest.raises(ValueError):
        SequentialDRule(threshold_d=1e6, looks=(10, 20, 500))  # does not end at cap
    with pytest.raises(ValueError):
        SequentialDRule(threshold_d=1e6, indifference=0.5)
