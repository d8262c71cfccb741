"""Reproduction test of Kameyama et al. 2025 §5.2 (project issue 6): grasping by view D.

The paper grasped its 8 x 7 x 12.5 cm box 10 times from a low-D and a high-D view: 0/10 vs
8/10 successes, mean centre error X/Y 1.48/5.49 cm vs 0.16/0.14 cm. benchmarks/grasp_by_view.py
runs the same experiment in simulation through the production pipeline (rendered frames ->
perception -> SweepViewpoints' summary -> SharePose's chain -> GraspShortEdge's planning ->
manipulator driver over the firmware stand-ins -> the world's straddle check on the TRUE box).

What the simulation supports, and therefore what is asserted here (see the benchmark's
numbers in the issue note):

* The D ordering of views reproduces: a view's D is a repeatable property of the view, so
  the view with the highest D in the profile has a higher D than the lowest-D view in every
  independent trial (30 deg: ~4e7 cm^-6 vs 180 deg: ~1e6 cm^-6 in the benchmark).
* What D does track here is the yaw estimate: the high-D views (near face-on) have |yaw
  error| ~1 deg, the low-D views (near a diagonal) ~4 deg. Over the 11 sampled views of the
  benchmark's profile, the Spearman rank correlation of D with |yaw error| is -0.71 (p 0.01)
  and with |horizontal centre error| +0.03 (p 0.94).
* The paper's claim does NOT reproduce. The centre error is not smaller at the high-D view:
  with the monitor's localisation error off (perception alone) both views are within ~0.4 cm
  horizontally, the low-D view no worse (0.34 vs 0.37 cm, 20 trials each in the benchmark),
  and every grasp from both views succeeds (20/20 and 20/20). D is the inverse generalised
  variance of the DIMENSION samples within one view: it measures their precision, not the
  accuracy of the centre (a consistently wrong estimate has a high D: the high-D view's width
  is biased ~0.4 cm low with a tiny spread), and it cannot see the localisation error, which
  is drawn once per visit and is the same for every frame.
* With the default 5 mm / 5 mrad localisation error (40 trials each) the high-D view
  succeeds 36/40 and the low-D view 32/40 (one-sided Fisher p = 0.17), at the same centre
  error (0.92 vs 0.93 cm): the low-D view's ~4 deg yaw error (1 deg at the high-D view) widens the box across the
  fingers by ~0.4 cm more and so takes ~0.2 cm of the 1 cm clearance on each side. That is the
  only route from D to grasp success seen here, and it is small.

The localisation error is switched off here because it is view-independent noise that would
turn a 4-trial comparison of views into a coin flip; the benchmark reports both settings.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import grasp_by_view as gbv  # noqa: E402

VIEWS_DEG = [30.0, 120.0, 180.0]  # two near face-on views (high D) and one near a diagonal (low D)
TRIALS = 4
SAMPLES = 100
SEED = 0


def test_high_d_view_does_not_predict_centre_error_or_grasp_success_in_simulation():
    lab, profile, (high, low) = gbv.run_experiment(alphas=VIEWS_DEG, trials=TRIALS, samples=SAMPLES, seed=SEED, sigma_m=0.0, log=None)
    assert all(v.assessment is not None for v in profile), [v.reason for v in profile]
    for r in (high, low):
        assert len(r.trials) == TRIALS
        assert all(t.view.estimate is not None and t.grasp is not None for t in r.trials), [t.view.reason for t in r.trials]

    d_high = [t.view.assessment.criteria.d_optimality for t in high.trials]
    d_low = [t.view.assessment.criteria.d_optimality for t in low.trials]
    # The ordering of views by D repeats over independent trials (fresh noise each time).
    assert min(d_high) > max(d_low), (d_high, d_low)
    # The paper's D gap (8203 vs 392,462 cm^-6) is ~48x; ours is also more than 10x.
    assert np.median(d_high) > 10 * np.median(d_low)

    s_high, s_low = gbv.summarise(lab, high), gbv.summarise(lab, low)
    # What D tracks here: the yaw of the estimate.
    assert s_high.mean_abs_yaw_err_rad < s_low.mean_abs_yaw_err_rad, (s_high.mean_abs_yaw_err_rad, s_low.mean_abs_yaw_err_rad)

    # What does not reproduce: the centre error is not markedly smaller at the high-D view
    # (paper: 5.69 cm vs 0.21 cm horizontally, ~27x). Both views are within 1 cm, and the
    # low-D view's error is less than twice the high-D view's.
    assert s_high.mean_horizontal_err_m < 0.01 and s_low.mean_horizontal_err_m < 0.01, (s_high.mean_horizontal_err_m, s_low.mean_horizontal_err_m)
    assert s_low.mean_horizontal_err_m < 2.0 * s_high.mean_horizontal_err_m, (s_high.mean_horizontal_err_m, s_low.mean_horizontal_err_m)
    # ... and the grasp succeeds from both views every time (paper: 8/10 vs 0/10).
    assert s_high.successes == TRIALS, s_high.reasons
    assert s_low.successes == TRIALS, s_low.reasons

    # The estimated dimensions are close to the truth from both views (within 1 cm per edge).
    truth = np.array([lab.truth.length_m, lab.truth.width_m, lab.truth.height_m])
    for s in (s_high, s_low):
        assert np.all(np.abs(s.dims_m - truth) < 0.01), s.dims_m
