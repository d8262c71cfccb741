"""Is one view good enough? Samples in, a decision with its confidence out (pure).

Two rules, chosen by the sweep's ``decision_rule`` port:

* ``point``: the paper's rule. Collect ``n_samples`` (1000) and compare the point estimate of
  the criterion with the threshold: "above" or "below", never "undecided".
* ``sequential``: :class:`behaviours.viewpoint.stopping_rule.SequentialDRule` on D. Samples come in
  growing batches; the view is decided "above" or "below" as soon as the exact interval
  allows at the stated error rates (corrected for the repeated looks), or "undecided" at
  the cap (``n_samples``).

Either way the samples are first put in canonical (L1, L2) order, and every view reports D,
its bias-corrected value and an exact 95 % interval (with the effective sample size of
correlated frames when ``effective_n``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from behaviours.viewpoint.d_interval import DInterval, d_optimality_interval
from behaviours.viewpoint.optimality import CM_PER_M, Criteria, criteria_from_samples
from behaviours.viewpoint.shape_samples import canonicalise, effective_sample_size
from behaviours.viewpoint.stopping_rule import Decision, SequentialDRule

RULES = ("point", "sequential")
CRITERIA = ("D", "A", "E")
COVARIANCES = ("sample", "mcd")


@dataclass(frozen=True)
class ViewPolicy:
    """How views are judged.

    Attributes:
        criterion: 'D' (cm^-6), 'A' or 'E' (cm^-2); the sequential rule needs 'D'.
        threshold: value the criterion must reach, in the criterion's unit.
        rule: 'point' or 'sequential'.
        n_samples: samples per view (point) or the cap (sequential).
        false_above_rate: sequential: bound on deciding "above" when D is below the threshold
            (the test's alpha).
        false_below_rate: sequential: bound on deciding "below" when D is above it (beta).
        indifference: sequential: the rates hold for D <= threshold / indifference and
            D >= threshold * indifference; 1 holds them at the threshold itself.
        covariance: 'sample' or 'mcd'.
        canonical: fold yaws into 90 deg and swap L1/L2 to match before statistics.
        effective_n: use the effective sample size of correlated frames in the interval.
    """

    criterion: str = "D"
    threshold: float = 1.0e6
    rule: str = "point"
    n_samples: int = 1000
    false_above_rate: float = 0.05
    false_below_rate: float = 0.05
    indifference: float = 1.0
    covariance: str = "sample"
    canonical: bool = True
    effective_n: bool = True

    def problems(self) -> list[str]:
        """What is wrong with this combination of settings (empty when it is usable).

        Each setting's own choices are declared on the sweep's ports and checked there; this
        is the rule between settings.
        """
        if self.rule == "sequential" and self.criterion != "D":
            return ["decision_rule 'sequential' decides on D only: set criterion='D'"]
        return []

    @cached_property
    def sequential(self) -> SequentialDRule:
        return SequentialDRule(
            threshold_d=self.threshold,
            alpha=self.false_above_rate,
            beta=self.false_below_rate,
            cap=self.n_samples,
            covariance=self.covariance,
            use_effective_n=self.effective_n,
            indifference=self.indifference,
        )

    def next_batch(self, n_so_far: int) -> int:
        """Samples to collect before the next look (0: decide now)."""
        if self.rule == "sequential":
            return self.sequential.next_n(n_so_far)
        return max(0, self.n_samples - n_so_far)


@dataclass(frozen=True)
class ViewAssessment:
    """The verdict on one view.

    Attributes:
        decision: 'above', 'below' or 'undecided'.
        criteria: D, A, E of the samples used (cm units).
        interval: exact 95 % interval and bias-corrected estimate of D (cm^-6).
        n_samples: samples used.
        samples_m: the canonical samples used, (n, 3), metres.
        yaws_rad: their canonical yaws, radians.
    """

    decision: str
    criteria: Criteria
    interval: DInterval
    n_samples: int
    samples_m: np.ndarray
    yaws_rad: np.ndarray

    @property
    def above(self) -> bool:
        return self.decision == "above"


def assess_view(policy: ViewPolicy, samples_m: np.ndarray, yaws_rad: np.ndarray) -> ViewAssessment | None:
    """Judge the samples collected so far at one view; None means "collect more".

    Args:
        policy: the rule and its parameters.
        samples_m: (n, 3) samples (L1, L2, L3) in capture order, metres.
        yaws_rad: (n,) yaw of each sample's L1 edge, radians.

    Raises:
        DegenerateSamples: the samples do not vary in some direction, so D has no interval.
    """
    x = np.asarray(samples_m, dtype=float)
    yaws = np.asarray(yaws_rad, dtype=float)
    if policy.next_batch(len(x)) > 0 and policy.rule == "point":
        return None
    if policy.canonical:
        x, yaws = canonicalise(x, yaws)
    if policy.rule == "sequential":
        look = policy.sequential.assess(x)
        if look.decision is Decision.CONTINUE:
            return None
        decision, n = look.decision.value, look.n_used
    else:
        decision, n = "", len(x)
    x, yaws = x[:n], yaws[:n]
    criteria = criteria_from_samples(x, policy.covariance)
    n_eff = effective_sample_size(x) if policy.effective_n else None
    interval = d_optimality_interval(
        x, level=0.95, unit_scale=CM_PER_M, n_eff=n_eff, covariance=policy.covariance
    )
    if not decision:
        decision = "above" if criteria.value(policy.criterion) >= policy.threshold else "below"
    return ViewAssessment(decision, criteria, interval, n, x, yaws)
