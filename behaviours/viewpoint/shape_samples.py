"""Making repeated shape samples honest before their covariance is taken.

Samples are rows (L1, L2, L3): the two horizontal edges and the height, metres,
with ``yaw_rad`` the heading of the L1 edge about the vertical, radians. A cuboid's
footprint looks the same after a 90 deg turn with L1 and L2 swapped, so a
shape estimator may report either labelling; mixing them inflates det(S)
(1 % of swapped frames lowers D about 100x at n = 1000).
"""

from __future__ import annotations

import numpy as np
from scipy import stats
from sklearn.covariance import MinCovDet

_QUARTER = np.pi / 2.0


class DegenerateSamples(ValueError):
    """The samples do not vary in some direction (singular covariance): D is undefined.

    Seen when an estimator repeats itself exactly, e.g. on a frozen camera stream or a
    noise-free simulated image.
    """


def reference_yaw(yaws_rad: np.ndarray) -> float:
    """Circular mean of yaws modulo 90 deg, radians in [-pi/4, pi/4).

    Uses the mean of exp(4i yaw), which is the same for yaw and yaw + k * 90 deg, so the
    labelling the estimator chose does not move the reference.
    """
    z = np.mean(np.exp(4j * np.asarray(yaws_rad, dtype=float)))
    if abs(z) < 1e-12:
        return 0.0
    return float(np.angle(z) / 4.0)


def canonicalise(
    samples: np.ndarray, yaws_rad: np.ndarray, reference_yaw_rad: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Fold each yaw into one 90 deg range and swap L1/L2 to match.

    A frame (L1, L2, L3, yaw) describes the same cuboid as (L2, L1, L3, yaw + 90 deg).
    Each yaw is moved by a multiple of 90 deg into [ref - 45 deg, ref + 45 deg); an odd
    multiple swaps L1 and L2. Folding about the samples' own reference (not about 0)
    keeps the fold boundary 45 deg away from the data, so noise near 45 deg cannot split
    the cluster. Finally, the labelling is chosen so that L1 is the longer edge (median),
    the canonical order of ``CuboidEstimate`` (length >= width); the yaws then give the
    heading of the length edge.

    Args:
        samples: (n, 3) array of (L1, L2, L3), metres.
        yaws_rad: (n,) heading of the L1 edge for each sample, radians.
        reference_yaw_rad: Centre of the fold range, radians; default: the 4-fold circular
            mean of ``yaws_rad``.

    Returns:
        (samples, yaws): canonical (n, 3) samples in metres and the (n,) yaws of their L1
        edge in radians, within 45 deg of the reference (+90 deg if the edges were relabelled
        so that L1 is the longer).
    """
    x = np.array(samples, dtype=float)
    yaw = np.asarray(yaws_rad, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or yaw.shape != (x.shape[0],):
        raise ValueError("samples must be (n, 3) and yaws_rad (n,)")
    ref = reference_yaw(yaw) if reference_yaw_rad is None else float(reference_yaw_rad)
    turns = np.floor((yaw - ref + _QUARTER / 2.0) / _QUARTER)  # multiples of 90 deg to remove
    folded = yaw - turns * _QUARTER
    odd = (turns.astype(int) % 2) == 1
    x[odd] = x[odd][:, [1, 0, 2]]
    if np.median(x[:, 0]) < np.median(x[:, 1]):  # relabel so that L1 is the length
        x[:, [0, 1]] = x[:, [1, 0]]
        folded = folded + _QUARTER
    return x, folded


def robust_covariance(
    samples: np.ndarray, random_state: int = 0, support_fraction: float = 0.9, cutoff: float = 0.999
) -> tuple[np.ndarray, np.ndarray]:
    """Robust covariance: MCD (scikit-learn) to find outliers, then the covariance of the rest.

    Why: D is a determinant, so a few gross outliers (a mislabelled yaw, a bad
    segmentation) dominate it: 1 % of L1/L2-swapped frames lowers D about 100x. The
    Minimum Covariance Determinant fits the most concentrated subset and ignores the rest;
    scikit-learn's FastMCD is well tested, so it is used rather than our own.

    Two choices differ from sklearn's defaults, both so that the exact Wishart pivot of
    :mod:`behaviours.viewpoint.d_interval` still applies (checked by simulation: 95 % coverage for
    n >= 50; 86-93 % for 10 <= n < 50):

    * ``support_fraction=0.9`` (breakdown 10 %) instead of about 0.5: shape samples carry a
      few per cent of gross errors, not half; the 50 % estimator is biased and inefficient at
      small n (1/2 to 1/10 of the samples' worth of information below n = 50).
    * our own reweighting step (hand-written, a few lines): keep the samples whose squared
      Mahalanobis distance under the MCD fit is below the ``cutoff`` chi-square quantile and
      take their plain sample covariance, divided by the exact truncation factor
      P(chi2(k+2) < c) / P(chi2(k) < c). With cutoff 0.999 almost no good sample is lost, so
      the result behaves like a sample covariance of the kept samples.

    Args:
        samples: (n, k) array, any unit (the covariance is in that unit squared).
        random_state: Seed of FastMCD's random subsets, fixed so the result is reproducible.
        support_fraction: Fraction of samples in the MCD subset.
        cutoff: Chi-square probability beyond which a sample is an outlier.

    Returns:
        (covariance (k, k) in the samples' unit squared, support (n,) bool mask of the
        samples kept).
    """
    x = np.asarray(samples, dtype=float)
    k = x.shape[1]
    try:
        mcd = MinCovDet(random_state=random_state, support_fraction=support_fraction).fit(x)
    except ValueError as exc:  # sklearn refuses a support whose covariance is zero
        raise DegenerateSamples(f"robust covariance: {exc}") from None
    c = stats.chi2.ppf(cutoff, k)
    keep = mcd.mahalanobis(x) < c
    if np.count_nonzero(keep) <= k + 1:  # degenerate fit: fall back to MCD's own estimate
        return mcd.covariance_, mcd.support_
    shrink = stats.chi2.cdf(c, k + 2) / stats.chi2.cdf(c, k)  # variance kept by truncation
    return np.cov(x[keep], rowvar=False) / shrink, keep


def covariance_matrix(samples: np.ndarray, method: str = "sample") -> tuple[np.ndarray, int]:
    """Covariance of (n, k) samples by ``method`` and the number of samples behind it.

    Args:
        samples: (n, k) array with n > k, any unit (the result is in that unit squared).
        method: "sample" (unbiased sample covariance) or "mcd" (:func:`robust_covariance`;
            n is then the size of the reweighted support).

    Raises:
        ValueError: too few samples or an unknown method.
        DegenerateSamples: "mcd" on samples whose majority does not vary.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2 or x.shape[0] <= x.shape[1]:
        raise ValueError(f"need an (n, k) array with n > k, got shape {x.shape}")
    if method == "sample":
        return np.cov(x, rowvar=False), x.shape[0]
    if method == "mcd":
        cov, support = robust_covariance(x)
        return cov, int(np.count_nonzero(support))
    raise ValueError(f"covariance must be 'sample' or 'mcd', got {method!r}")


def lag1_autocorrelation(series: np.ndarray) -> float:
    """Lag-1 autocorrelation of a 1-D series (mean removed), 0 for a constant series."""
    x = np.asarray(series, dtype=float)
    x = x - x.mean()
    denom = float(np.dot(x, x))
    if x.size < 3 or denom <= 0.0:
        return 0.0
    return float(np.dot(x[:-1], x[1:]) / denom)


def effective_sample_size(samples: np.ndarray, target: str = "covariance") -> float:
    """Effective number of independent samples among correlated consecutive frames.

    Each component is treated as an AR(1) series with lag-1 autocorrelation rho,
    estimated from the data; the smallest component value is returned (the most
    correlated component limits the precision of det S).

    For ``target="covariance"`` (what the D interval needs) the variance of a sample
    variance of a Gaussian AR(1) series is (2 sigma^4 / n) (1 + rho^2) / (1 - rho^2), so
    n_eff = n (1 - rho^2) / (1 + rho^2). For ``target="mean"`` it is the familiar
    n (1 - rho) / (1 + rho), which is smaller and would make the D interval conservative.
    Hand-written because scipy/sklearn have no effective-sample-size helper; the AR(1)
    formulas are standard.

    Args:
        samples: (n, k) array in capture order, any unit.
        target: "covariance" or "mean".

    Returns:
        n_eff, a float in [k + 1, n] (never above n: negative correlation is not
        credited).
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n, k = x.shape
    rho = np.clip([lag1_autocorrelation(x[:, j]) for j in range(k)], 0.0, 0.99)
    if target == "covariance":
        ratio = (1.0 - rho**2) / (1.0 + rho**2)
    elif target == "mean":
        ratio = (1.0 - rho) / (1.0 + rho)
    else:
        raise ValueError(f"target must be 'covariance' or 'mean', got {target!r}")
    return float(np.clip(n * np.min(ratio), min(k + 1.0, n), n))
