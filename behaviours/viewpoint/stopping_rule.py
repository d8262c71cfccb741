"""Sequential stopping rule: is a view's D-optimality above or below the threshold?

Group-sequential test on the exact pivot of :mod:`behaviours.viewpoint.d_interval`.

Samples are examined only at fixed looks n_1 < n_2 < ... < n_J = cap (a geometric
schedule: 10, 15, 22, 33, ... by default). At look j the rule says

* ABOVE if the one-sided lower confidence bound of D at level 1 - alpha_j exceeds the
  threshold,
* BELOW if the one-sided upper bound at level 1 - beta_j is under it,
* otherwise CONTINUE, or UNDECIDED at the cap.

Error control (Bonferroni alpha-spending): alpha_j = alpha / J and beta_j = beta / J.
For any true D <= threshold, P(false ABOVE at look j) <= alpha_j exactly, because the
pivot log det S - log det Sigma has a known distribution whatever Sigma is; the union
bound over looks gives P(false ABOVE at any look) <= alpha (likewise BELOW and beta).
The bound holds for any dependence between looks. It is conservative (looks are highly
correlated), which costs some samples but needs no simulation or recursive numerical
integration; the equal split is uniform spending in log n for a geometric schedule, so
early looks (which decide clear cases, D 5x or more from the threshold) and late ones get
the same share. Critical values per look are computed once and cached.

Indifference factor delta >= 1 (default 1: the rates hold right at the threshold). With
delta > 1 the rule says ABOVE when the lower bound exceeds threshold / delta and BELOW when
the upper bound is under threshold * delta (both true: the bias-corrected estimate picks),
so P(ABOVE | D <= threshold / delta) <= alpha and P(BELOW | D >= threshold * delta) <= beta,
like Wald's SPRT, whose rates hold at two hypotheses, not between them. Views inside the zone
are decided either way, early. delta = sqrt(2) meets the target "10x fewer samples than the
paper's 1000 at 2x from the threshold, error <= 5 %"; delta = 1 needs about 8x fewer there.

Why not an SPRT: with the five nuisance parameters of Sigma's shape there is no simple
likelihood ratio in D alone; the pivot-based group-sequential test is exact instead.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass

import numpy as np

from behaviours.viewpoint.d_interval import log_det_pivot_mean, log_det_pivot_quantiles
from behaviours.viewpoint.look_statistic import LookStatistic, look_statistic
from behaviours.viewpoint.shape_samples import canonicalise

_MCD_MIN_N = 50  # below this the FastMCD-based interval under-covers (see shape_samples.robust_covariance)
_ROBUST_MIN_N = (
    15  # the OGK start with exact finite-n cuts keeps the pivot from here (tests/test_decisions_*)
)


class Decision(enum.Enum):
    """Outcome of one look."""

    ABOVE = "above"  # D exceeds the threshold (false-ABOVE rate <= alpha)
    BELOW = "below"  # D is under the threshold (false-BELOW rate <= beta)
    CONTINUE = "continue"  # undecided so far: collect ``next_n`` more samples
    UNDECIDED = "undecided"  # undecided at the cap: D is too close to the threshold to tell


@dataclass(frozen=True)
class LookResult:
    """What one look saw.

    Attributes:
        decision: The :class:`Decision`.
        n_used: Samples the look used (the largest scheduled look <= samples supplied; 0 if
            none yet).
        look: Index of the look in the schedule (-1 if none yet).
        d_point: 1/det(S), cm^-6 (nan if no look yet).
        d_lower: One-sided lower bound of D at level 1 - alpha_j, cm^-6 (nan if no look).
        d_upper: One-sided upper bound of D at level 1 - beta_j, cm^-6 (nan if no look).
        statistic: What the look tested (None if no look yet): n_eff, rho, kurtosis, and
            whether there were enough samples for the dependence correction (an invalid look
            decides nothing).
        looks: Number of looks J in the schedule (their Bonferroni split is alpha / J).
    """

    decision: Decision
    n_used: int
    look: int
    d_point: float
    d_lower: float
    d_upper: float
    statistic: LookStatistic | None = None
    looks: int = 0


def geometric_looks(min_n: int, growth: float, cap: int) -> tuple[int, ...]:
    """Look sizes min_n, min_n*growth, ... (rounded, strictly increasing), ending at cap."""
    if min_n < 4 or growth <= 1.0 or cap < min_n:
        raise ValueError("need min_n >= 4, growth > 1 and cap >= min_n")
    looks, x = [], float(min_n)
    while round(x) < cap:
        n = int(round(x))
        if not looks or n > looks[-1]:
            looks.append(n)
        x *= growth
    looks.append(int(cap))
    return tuple(looks)


SIMULATION_PATHS = 4000
SIMULATION_SEED = 20260101


@functools.lru_cache(maxsize=64)
def simultaneous_level(schedule: tuple[int, ...], k: int, rate: float, lower: bool) -> float:
    """Per-look level whose family-wise error over the looks of ``schedule`` is ``rate``.

    For i.i.d. Gaussian samples the whole sequence T_j = log det S_(n_j) - log det Sigma over
    the looks has a joint law that does not depend on Sigma (S_n = A S'_n A^T for any Sigma =
    A A^T, with S' the covariance of standard normal samples). So one simulation, with
    Sigma = I, gives the exact multiple-look correction for every view: with u_j = F_j(T_j)
    (F_j the exact pivot CDF at n_j), a false ABOVE happens at some look iff min_j u_j <
    alpha_j; alpha_j is the ``rate`` quantile of min_j u_j (max_j u_j and 1 - beta_j for
    BELOW). Looks are strongly correlated, so this is 2-3x larger than Bonferroni's rate / J
    and the rule needs fewer samples. The quantile is taken at a 90 % lower confidence bound
    of the order statistic (``SIMULATION_PATHS`` paths, fixed seed: deterministic), so Monte
    Carlo error makes it smaller, not larger. Costs about 1 s once per schedule (cached).

    Args:
        schedule: Look sizes, increasing.
        k: Parameters (3).
        rate: Family-wise error to spend (alpha or beta).
        lower: True for the lower bounds (false ABOVE), False for the upper ones (false BELOW).

    Returns:
        The per-look level.
    """
    from behaviours.viewpoint.d_interval import pivot_cdf

    rng = np.random.default_rng(SIMULATION_SEED)
    looks = np.asarray(schedule)
    extreme = []
    for _ in range(SIMULATION_PATHS // 500):
        x = rng.standard_normal((500, int(looks[-1]), k))
        s1 = np.cumsum(x, axis=1)[:, looks - 1]  # (paths, J, k)
        s2 = np.cumsum(x[..., :, None] * x[..., None, :], axis=1)[:, looks - 1]  # (paths, J, k, k)
        n = looks[None, :, None, None].astype(float)
        cov = (s2 - s1[..., :, None] * s1[..., None, :] / n) / (n - 1.0)
        t = np.linalg.slogdet(cov)[1]  # (paths, J)
        u = np.stack([pivot_cdf(t[:, j], int(nj), k) for j, nj in enumerate(looks)], axis=1)
        extreme.append(u.min(axis=1) if lower else 1.0 - u.max(axis=1))
    e = np.sort(np.concatenate(extreme))
    m = e.size
    index = int(math.floor(rate * m - 1.2816 * math.sqrt(m * rate * (1.0 - rate))))
    return float(e[max(index, 0)])


@dataclass(frozen=True)
class SequentialDRule:
    """Group-sequential decision whether a view's D exceeds ``threshold_d``.

    Attributes:
        threshold_d: Threshold on D, cm^-6 (samples in metres, ``unit_scale=100``).
        alpha: Bound on P(decide ABOVE) when D <= threshold.
        beta: Bound on P(decide BELOW) when D >= threshold.
        min_n: First look; raised to 50 for ``covariance="mcd"``.
        growth: Ratio of consecutive looks.
        cap: Last look (the paper's n = 1000); undecided there -> UNDECIDED.
        looks: Explicit schedule (increasing, last = cap); overrides min_n/growth.
        covariance: "sample", "robust" (OGK start; first look 15) or "mcd" (FastMCD start,
            slow; first look 50), both robust to a few gross outliers.
        use_effective_n: Correct for correlated consecutive frames (see
            :mod:`behaviours.viewpoint.look_statistic`): S is corrected for the bias of the mean,
            the pivot uses an effective n from an upper bound of the autocorrelation, and a look
            decides only when it has at least 8 autocorrelation times of samples.
        tails: Widen for heavy tails: the pivot's n is divided by 1 + 2.5 kappa, kappa the
            larger of the samples' elliptical kurtosis diagnostic and ``tail_kappa``.
        tail_kappa: The stream's elliptical kurtosis parameter as calibrated on a long stream
            (:func:`behaviours.viewpoint.look_statistic.calibrated_kappa`, written to the site by
            ``spotter calibrate``); 0 assumes Gaussian tails unless a look shows otherwise.
        spending: How alpha and beta are shared over the looks: "bonferroni" (alpha / J each)
            or "exact" (the largest equal per-look level whose family-wise rate is alpha for
            i.i.d. Gaussian samples, :func:`simultaneous_level`).
        unit_scale: Factor from sample units to those of the threshold (100: m -> cm).
        indifference: delta >= 1 (see the module docstring); 1 controls the rates at the
            threshold itself.
    """

    threshold_d: float
    alpha: float = 0.05
    beta: float = 0.05
    min_n: int = 10
    growth: float = 1.5
    cap: int = 1000
    looks: tuple[int, ...] | None = None
    covariance: str = "sample"
    use_effective_n: bool = False
    unit_scale: float = 100.0
    indifference: float = 1.0
    tails: bool = False
    spending: str = "bonferroni"
    tail_kappa: float = 0.0

    def __post_init__(self) -> None:
        if self.spending not in ("bonferroni", "exact"):
            raise ValueError("spending must be 'bonferroni' or 'exact'")
        if not (0.0 < self.alpha < 0.5 and 0.0 < self.beta < 0.5):
            raise ValueError("alpha and beta must lie in (0, 0.5)")
        if self.threshold_d <= 0.0:
            raise ValueError("threshold_d must be positive")
        if self.indifference < 1.0:
            raise ValueError("indifference must be >= 1")
        if not (0.0 <= self.tail_kappa < 1e3):
            raise ValueError("tail_kappa must be >= 0")
        s = self.schedule
        if any(b <= a for a, b in zip(s, s[1:])) or s[-1] != self.cap:
            raise ValueError("looks must increase strictly and end at cap")

    @functools.cached_property
    def schedule(self) -> tuple[int, ...]:
        """Look sizes, samples."""
        if self.looks is not None:
            return tuple(int(n) for n in self.looks)
        floor = {"mcd": _MCD_MIN_N, "robust": _ROBUST_MIN_N}.get(self.covariance, 0)
        first = max(self.min_n, floor)
        return geometric_looks(first, self.growth, self.cap)

    @property
    def alpha_per_look(self) -> float:
        """Nominal level of each look's lower bound: P(false ABOVE at any look) = alpha."""
        return self.per_look_levels[0]

    @property
    def beta_per_look(self) -> float:
        """Nominal level of each look's upper bound: P(false BELOW at any look) = beta."""
        return self.per_look_levels[1]

    @functools.cached_property
    def per_look_levels(self) -> tuple[float, float]:
        """(alpha_j, beta_j), the same at every look, spending alpha and beta exactly over the looks.

        ``spending="bonferroni"``: alpha / J (valid for any dependence, conservative).
        ``spending="exact"``: see :func:`simultaneous_level`; never below alpha / J.
        """
        j = len(self.schedule)
        if self.spending == "bonferroni":
            return self.alpha / j, self.beta / j
        a = simultaneous_level(self.schedule, 3, self.alpha, lower=True)
        b = simultaneous_level(self.schedule, 3, self.beta, lower=False)
        return max(a, self.alpha / j), max(b, self.beta / j)

    def _bounds_q(self, n_pivot: float, k: int, n_bias: float | None = None) -> tuple[float, float]:
        """Quantiles of log det S - log det Sigma: spread of the pivot at ``n_pivot``, mean at ``n_bias``."""
        # Cached inside log_det_pivot_quantiles, so this is a dictionary look-up per look.
        lo, hi = log_det_pivot_quantiles(n_pivot, k, (self.alpha_per_look, 1.0 - self.beta_per_look))
        shift = 0.0
        if n_bias is not None and n_bias > n_pivot:
            shift = log_det_pivot_mean(n_bias, k) - log_det_pivot_mean(n_pivot, k)
        return float(lo) + shift, float(hi) + shift

    def next_n(self, n_so_far: int) -> int:
        """How many more samples to collect before the next look (0 at or past the cap)."""
        for n in self.schedule:
            if n > n_so_far:
                return n - n_so_far
        return 0

    def assess(self, samples_so_far: np.ndarray, yaws_rad: np.ndarray | None = None) -> LookResult:
        """Look at the samples collected so far (pure; cheap: one covariance per call).

        Only the first n_j samples are used, n_j the largest scheduled look not above the
        number supplied, so calling again before the next look repeats the same test and
        does not spend error rate.

        Args:
            samples_so_far: (n, 3) samples (L1, L2, L3) in capture order, metres.
            yaws_rad: Optional (n,) yaws of the L1 edge, radians; if given the samples are
                canonicalised first (see :func:`behaviours.viewpoint.shape_samples.canonicalise`).

        Returns:
            A :class:`LookResult`; D values in cm^-6.
        """
        x = np.asarray(samples_so_far, dtype=float)
        n_have = 0 if x.size == 0 else x.shape[0]
        done = [j for j, n in enumerate(self.schedule) if n <= n_have]
        if not done:
            return LookResult(Decision.CONTINUE, 0, -1, math.nan, math.nan, math.nan)
        j = done[-1]
        n_j = self.schedule[j]
        x = x[:n_j]
        if yaws_rad is not None:
            x, _ = canonicalise(x, np.asarray(yaws_rad, dtype=float)[:n_j])
        stat = look_statistic(
            x, self.unit_scale, self.covariance, self.use_effective_n, self.tails, self.tail_kappa
        )
        n_pivot = stat.n_eff
        n_bias = stat.n_bias or n_pivot
        q_lo, q_hi = self._bounds_q(n_pivot, x.shape[1], n_bias)
        log_d = -stat.log_det_s
        log_t, log_delta = math.log(self.threshold_d), math.log(self.indifference)
        above, below = log_d + q_lo > log_t - log_delta, log_d + q_hi < log_t + log_delta
        if not stat.valid:  # too few samples to correct for the correlation: no decision yet
            above = below = False
        if above and below:  # only possible inside the indifference zone (delta > 1)
            above = log_d + log_det_pivot_mean(n_bias, x.shape[1]) > log_t
            below = not above
        if above:
            decision = Decision.ABOVE
        elif below:
            decision = Decision.BELOW
        elif n_j >= self.cap:
            decision = Decision.UNDECIDED
        else:
            decision = Decision.CONTINUE
        return LookResult(
            decision,
            n_j,
            j,
            math.exp(log_d),
            math.exp(log_d + q_lo),
            math.exp(log_d + q_hi),
            stat,
            len(self.schedule),
        )

    def decide(self, samples_so_far: np.ndarray, yaws_rad: np.ndarray | None = None) -> Decision:
        """The :class:`Decision` of :meth:`assess`."""
        return self.assess(samples_so_far, yaws_rad).decision
