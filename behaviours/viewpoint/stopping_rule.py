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

from behaviours.viewpoint.d_interval import log_det_pivot_mean, log_det_pivot_quantiles, sample_log_det
from behaviours.viewpoint.shape_samples import canonicalise, effective_sample_size

_MCD_MIN_N = 50  # below this the MCD-based interval under-covers (see shape_samples.robust_covariance)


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
    """

    decision: Decision
    n_used: int
    look: int
    d_point: float
    d_lower: float
    d_upper: float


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
        covariance: "sample" or "mcd" (robust to a few gross outliers).
        use_effective_n: Use the effective sample size of correlated frames in the pivot.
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

    def __post_init__(self) -> None:
        if not (0.0 < self.alpha < 0.5 and 0.0 < self.beta < 0.5):
            raise ValueError("alpha and beta must lie in (0, 0.5)")
        if self.threshold_d <= 0.0:
            raise ValueError("threshold_d must be positive")
        if self.indifference < 1.0:
            raise ValueError("indifference must be >= 1")
        s = self.schedule
        if any(b <= a for a, b in zip(s, s[1:])) or s[-1] != self.cap:
            raise ValueError("looks must increase strictly and end at cap")

    @functools.cached_property
    def schedule(self) -> tuple[int, ...]:
        """Look sizes, samples."""
        if self.looks is not None:
            return tuple(int(n) for n in self.looks)
        first = max(self.min_n, _MCD_MIN_N) if self.covariance == "mcd" else self.min_n
        return geometric_looks(first, self.growth, self.cap)

    @property
    def alpha_per_look(self) -> float:
        """Bonferroni share of alpha at each look."""
        return self.alpha / len(self.schedule)

    @property
    def beta_per_look(self) -> float:
        """Bonferroni share of beta at each look."""
        return self.beta / len(self.schedule)

    def _bounds_q(self, n_pivot: float, k: int) -> tuple[float, float]:
        # Cached inside log_det_pivot_quantiles, so this is a dictionary look-up per look.
        lo, hi = log_det_pivot_quantiles(n_pivot, k, (self.alpha_per_look, 1.0 - self.beta_per_look))
        return float(lo), float(hi)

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
        log_det_s, n_cov = sample_log_det(x, self.unit_scale, self.covariance)
        n_pivot = min(effective_sample_size(x), n_cov) if self.use_effective_n else n_cov
        q_lo, q_hi = self._bounds_q(n_pivot, x.shape[1])
        log_d = -log_det_s
        log_t, log_delta = math.log(self.threshold_d), math.log(self.indifference)
        above, below = log_d + q_lo > log_t - log_delta, log_d + q_hi < log_t + log_delta
        if above and below:  # only possible inside the indifference zone (delta > 1)
            above = log_d + log_det_pivot_mean(n_pivot, x.shape[1]) > log_t
            below = not above
        if above:
            decision = Decision.ABOVE
        elif below:
            decision = Decision.BELOW
        elif n_j >= self.cap:
            decision = Decision.UNDECIDED
        else:
            decision = Decision.CONTINUE
        return LookResult(decision, n_j, j, math.exp(log_d), math.exp(log_d + q_lo), math.exp(log_d + q_hi))

    def decide(self, samples_so_far: np.ndarray, yaws_rad: np.ndarray | None = None) -> Decision:
        """The :class:`Decision` of :meth:`assess`."""
        return self.assess(samples_so_far, yaws_rad).decision
