"""Exact confidence interval and bias correction for the D-optimality of shape samples.

D = 1 / det(S), where S is the sample covariance of repeated shape estimates
X = (L1, L2, L3). With samples in metres and ``unit_scale=100`` the samples are
converted to centimetres first, so D is in cm^-6 (a threshold of 1e6 is the
paper's threshold).

The pivot (Bartlett): for n i.i.d. Gaussian samples of k parameters,

    T = log det S - log det Sigma = sum_{i=1..k} log chi2(n - i) - k log(n - 1),

with independent chi-squares. T does not depend on Sigma, so its quantiles give
an exact interval for log D = -log det Sigma at any n and any Sigma.

Quantiles of T. scipy has no distribution for a product of chi-squares, but each
term is a shifted ``scipy.stats.loggamma``: log chi2(nu) = log 2 + log Gamma(nu/2).
We convolve the k exact log-gamma densities numerically on a fine grid (FFT) and
invert the CDF by interpolation. This is exact up to grid error (checked in the tests
against the closed forms for k = 1 and k = 2 and by Monte Carlo for k = 3), works for
small n where the normal approximation is skewed, and costs about a millisecond;
results are cached per (n, k, probs).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import signal, special, stats

_GRID_POINTS = 1 << 14
_TAIL = 1e-12  # each term's density is evaluated between its 1e-12 and 1 - 1e-12 quantiles


@dataclass(frozen=True)
class DInterval:
    """Point estimate, bias-corrected estimate and confidence interval for D.

    All D values are in (unit)^-2k of the scaled samples: cm^-6 for k = 3 and
    ``unit_scale=100`` applied to samples in metres.

    Attributes:
        d_point: 1 / det(S), the paper's point estimate.
        d_bias_corrected: exp(E-unbiased estimate of log D); removes the upward bias of
            d_point (about 2x at n = 10, k = 3).
        ci_low: Lower confidence bound for D at ``level`` (equal tails).
        ci_high: Upper confidence bound for D at ``level``.
        log10_d: log10 of d_point.
        n: Number of samples used for S (for MCD: the size of the reweighted support).
        n_eff: Sample size used in the pivot (n unless an effective sample size was given).
        level: Two-sided confidence level of [ci_low, ci_high].
        kind: "fixed-n" (valid when n was fixed in advance) or "repeated" (a repeated-
            confidence interval: its level holds simultaneously at every look of a
            sequential rule, so also at the look where the rule stopped).
        looks: Looks the level is shared over (1 for "fixed-n").
    """

    d_point: float
    d_bias_corrected: float
    ci_low: float
    ci_high: float
    log10_d: float
    n: int
    n_eff: float
    level: float
    kind: str = "fixed-n"
    looks: int = 1


def _check_df(n: float, k: int) -> None:
    if k < 1 or n - k < 1e-9:
        raise ValueError(f"need n > k to estimate a {k}x{k} covariance (got n={n})")


def log_det_pivot_mean(n: float, k: int) -> float:
    """E[log det S - log det Sigma] for n Gaussian samples of k parameters (closed form).

    E[log chi2(nu)] = digamma(nu / 2) + log 2, so the mean is
    sum_i (digamma((n - i) / 2) + log 2) - k log(n - 1). It is negative: det S is
    biased low and 1/det S high.

    Args:
        n: Sample size (may be a non-integer effective sample size), n > k.
        k: Number of parameters.

    Returns:
        The mean of the pivot T (natural-log units).
    """
    _check_df(n, k)
    nu = n - np.arange(1, k + 1)
    return float(np.sum(special.digamma(nu / 2.0) + np.log(2.0)) - k * np.log(n - 1.0))


def log_det_pivot_var(n: float, k: int) -> float:
    """Var[log det S - log det Sigma] = sum_i trigamma((n - i) / 2) (closed form)."""
    _check_df(n, k)
    nu = n - np.arange(1, k + 1)
    return float(np.sum(special.polygamma(1, nu / 2.0)))


@functools.lru_cache(maxsize=4096)
def _pivot_cdf_grid(n: float, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid and CDF of T by numerical convolution of exact log-gamma densities."""
    shapes = (n - np.arange(1, k + 1)) / 2.0
    lows = np.array([stats.loggamma.ppf(_TAIL, c) for c in shapes])
    highs = np.array([stats.loggamma.isf(_TAIL, c) for c in shapes])
    step = float(np.sum(highs - lows)) / _GRID_POINTS
    density = np.array([1.0])
    for c, lo, hi in zip(shapes, lows, highs):
        x = lo + step * np.arange(int(np.ceil((hi - lo) / step)) + 1)
        term = stats.loggamma.pdf(x, c) * step  # probability mass per grid cell
        density = signal.fftconvolve(density, term) if density.size > 1 else term
    density = np.clip(density, 0.0, None)
    cdf = np.cumsum(density)
    cdf /= cdf[-1]  # absorbs the (tiny) discretisation and tail-truncation error
    # Cell masses sit at grid points; shift by half a cell so the CDF is piecewise linear
    # between cell edges, then add the constant shift of the pivot.
    grid = float(np.sum(lows)) + step * (np.arange(cdf.size) + 0.5)
    grid += k * np.log(2.0) - k * np.log(n - 1.0)
    return grid, cdf


@functools.lru_cache(maxsize=4096)
def _quantiles_cached(n: float, k: int, probs: tuple[float, ...]) -> tuple[float, ...]:
    grid, cdf = _pivot_cdf_grid(n, k)
    return tuple(float(v) for v in np.interp(probs, cdf, grid))


def pivot_cdf(t, n: float, k: int) -> np.ndarray:
    """P(T <= t) for the pivot T at n samples of k parameters (exact up to grid error)."""
    grid, cdf = _pivot_cdf_grid(float(n), int(k))
    return np.interp(np.asarray(t, dtype=float), grid, cdf)


def _grid_n(n: float, k: int) -> float:
    """A fractional n rounded down onto a grid (steps of 0.25 below 50, then 0.5 % apart), >= k + 0.01.

    Effective sample sizes are continuous, and each new n costs a convolution (about 20 ms);
    on this grid the cache stays small. Rounding down only widens the interval (by < 0.3 %).
    """
    if float(n).is_integer():
        return float(n)  # whole sample sizes are few: exact
    if n < 50.0:
        g = math.floor(n * 4.0) / 4.0
    else:
        g = 50.0 * 1.005 ** math.floor(math.log(n / 50.0) / math.log(1.005) + 1e-9)
    return max(g, k + 0.01) if n > k + 0.01 else n


def log_det_pivot_quantiles(n: float, k: int, probs) -> np.ndarray:
    """Quantiles of T = log det S - log det Sigma for n Gaussian samples of k parameters.

    Exact up to grid error (|error| < 1e-4 in T for n >= 4, k <= 3): the k independent
    log-chi-square densities are convolved numerically (see the module docstring).

    Args:
        n: Sample size, n > k. A non-integer effective sample size is allowed
            (chi-squares with fractional degrees of freedom).
        k: Number of parameters (3 for (L1, L2, L3)).
        probs: Probabilities in (0, 1), scalar or sequence.

    Returns:
        Quantiles of T (natural-log units), same shape as ``probs``.
    """
    _check_df(n, k)
    p = np.asarray(probs, dtype=float)
    if np.any((p <= 0.0) | (p >= 1.0)):
        raise ValueError("probabilities must lie in (0, 1)")
    key = tuple(float(v) for v in p.ravel())
    q = _quantiles_cached(_grid_n(float(n), int(k)), int(k), key)
    return np.asarray(q).reshape(p.shape)


def sample_log_det(
    samples: np.ndarray, unit_scale: float = 100.0, covariance: str = "sample"
) -> tuple[float, int]:
    """log det of the covariance of scaled samples and the sample count it stands for.

    Args:
        samples: (n, k) array, metres (or any unit that ``unit_scale`` converts).
        unit_scale: Factor applied to the samples before the covariance (100: m -> cm).
        covariance: "sample" (unbiased sample covariance) or "mcd" (Minimum Covariance
            Determinant, see :func:`behaviours.viewpoint.shape_samples.robust_covariance`).

    Returns:
        (log det S in (unit)^2k, natural log; n used). For MCD, n is the size of the
        reweighted support, the samples that the final estimate is computed from.

    Raises:
        DegenerateSamples: the covariance is singular.
    """
    from behaviours.viewpoint.shape_samples import DegenerateSamples, covariance_matrix

    cov, n = covariance_matrix(np.asarray(samples, dtype=float) * unit_scale, covariance)
    sign, logdet = np.linalg.slogdet(np.atleast_2d(cov))
    if sign <= 0:
        raise DegenerateSamples("sample covariance is singular: the samples do not vary in some direction")
    return float(logdet), int(n)


def interval_from_log_det(
    log_det_s: float,
    n: int,
    k: int,
    level: float = 0.95,
    n_eff: float | None = None,
    looks: int = 1,
    tail_probability: float | None = None,
    n_bias: float | None = None,
) -> DInterval:
    """D interval from a precomputed log det S (natural log, (unit)^2k).

    log D lies in [-log det S + q_(1-level)/2, -log det S + q_(1+level)/2] with q the
    pivot quantiles, since log D = -log det S + T.

    Args:
        log_det_s: Natural log of det S.
        n: Number of samples behind S.
        k: Number of parameters.
        level: Two-sided confidence level in (0, 1).
        n_eff: Effective sample size for the pivot (defaults to n).
        looks: For a sequential rule, the number of looks J of its schedule: the interval is
            then the Bonferroni repeated-confidence interval, each tail at (1 - level) / (2 J),
            whose coverage is at least ``level`` simultaneously at all looks, hence also at a
            data-dependent stopping look (Jennison & Turnbull 2000, ch. 9). 1: fixed n.
        tail_probability: Per-look tail of a repeated-confidence interval computed more
            exactly than Bonferroni's (see
            :func:`behaviours.viewpoint.stopping_rule.simultaneous_level`); None: Bonferroni.
        n_bias: Sample size whose pivot mean is the bias of log det S, when it differs from the
            spread's (heavy tails: :attr:`behaviours.viewpoint.look_statistic.LookStatistic.n_bias`);
            the interval and the bias-corrected estimate are centred there, as the sequential
            rule centres its bounds. None: ``n_eff``.

    Returns:
        A :class:`DInterval`.
    """
    if not 0.0 < level < 1.0:
        raise ValueError("level must lie in (0, 1)")
    if looks < 1:
        raise ValueError("looks must be >= 1")
    m = float(n if n_eff is None else min(n_eff, n))
    tail = (1.0 - level) / (2.0 * looks) if tail_probability is None else float(tail_probability)
    lo_q, hi_q = log_det_pivot_quantiles(m, k, (tail, 1.0 - tail))
    centre = m if n_bias is None else float(min(max(n_bias, m), n))
    shift = log_det_pivot_mean(centre, k) - log_det_pivot_mean(m, k) if centre > m else 0.0
    log_d = -log_det_s
    return DInterval(
        d_point=float(np.exp(log_d)),
        d_bias_corrected=float(np.exp(log_d + log_det_pivot_mean(centre, k))),
        ci_low=float(np.exp(log_d + lo_q + shift)),
        ci_high=float(np.exp(log_d + hi_q + shift)),
        log10_d=float(log_d / np.log(10.0)),
        n=int(n),
        n_eff=m,
        level=float(level),
        kind="fixed-n" if looks == 1 else "repeated",
        looks=int(looks),
    )


def d_optimality_interval(
    samples: np.ndarray,
    level: float = 0.95,
    unit_scale: float = 100.0,
    n_eff: float | None = None,
    covariance: str = "sample",
) -> DInterval:
    """Point estimate, bias-corrected estimate and exact CI for D = 1 / det(S).

    Args:
        samples: (n, k) shape samples, metres (rows (L1, L2, L3) for k = 3), already in
            canonical order (see :func:`behaviours.viewpoint.shape_samples.canonicalise`).
        level: Two-sided confidence level.
        unit_scale: Factor applied before the covariance; 100 converts metres to
            centimetres so that D is in cm^-6.
        n_eff: Effective sample size for correlated frames (see
            :func:`behaviours.viewpoint.shape_samples.effective_sample_size`); None means i.i.d.
        covariance: "sample" or "mcd" (robust). The MCD interval uses the Gaussian pivot
            with n = number of samples kept after MCD outlier rejection: an approximation,
            checked by simulation (about 95 % coverage for n >= 50; 86-93 % below).

    Returns:
        A :class:`DInterval` with D values in cm^-6 (for k = 3, unit_scale = 100).
    """
    log_det_s, n = sample_log_det(samples, unit_scale, covariance)
    return interval_from_log_det(log_det_s, n, np.asarray(samples).shape[1], level, n_eff)
