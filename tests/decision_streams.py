"""Camera-like streams of shape samples for the decision tests (shared by tests/test_decisions_*)."""

import math

import numpy as np
from scipy import stats

from behaviours.viewpoint.optimality import criteria_from_samples

SD_M = np.array([0.002, 0.0015, 0.001])
CORR = np.array([[1.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 1.0]])
CHOL = np.linalg.cholesky(CORR * np.outer(SD_M, SD_M))
MEAN_M = np.array([0.30, 0.20, 0.10])
TRUE_D_CM6 = 1.0 / np.linalg.det(CORR * np.outer(SD_M, SD_M) * 1e4)


def stream(rng, kind: str, n: int) -> np.ndarray:
    """n frames (L1, L2, L3), metres, covariance Sigma: 'iid', 'ar<rho>', 't5' or 'flip2%'."""
    z = rng.standard_normal((n, 3))
    if kind.startswith("ar"):
        rho = float(kind[2:])
        e = z * math.sqrt(1.0 - rho * rho)
        z = np.empty_like(e)
        z[0] = rng.standard_normal(3)
        for t in range(1, n):
            z[t] = rho * z[t - 1] + e[t]
    if kind == "t5":
        z *= np.sqrt(3.0 / rng.chisquare(5.0, size=(n, 1)))
    x = MEAN_M + z @ CHOL.T
    if kind == "flip2%":
        idx = rng.random(n) < 0.02
        x[idx] = x[idx][:, [1, 0, 2]]
    return x


def policy_d(kind: str, covariance: str) -> float:
    """The D the estimator converges to (for a robust one on t samples: the core's), cm^-6."""
    if kind != "t5" or covariance == "sample":
        return float(TRUE_D_CM6)
    return float(
        criteria_from_samples(stream(np.random.default_rng(99), "t5", 200_000), covariance).d_optimality
    )


def max_rate(rate: float, trials: int, p_false_alarm: float = 0.001) -> float:
    """Largest observed rate a true ``rate`` gives with probability 1 - p_false_alarm (binomial)."""
    return float(stats.binom.isf(p_false_alarm, trials, rate)) / trials
