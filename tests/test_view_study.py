"""The view study's statistics (benchmarks/view_study.py): ROC AUC, Wilson intervals, and the
study's conclusion recomputed from its recorded views with the production D."""

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks.view_study import VISIBLE, analyse, auc, grasp_criterion, paper_d, wilson

ROWS = Path(__file__).resolve().parent / "data" / "view_study_rows.json"
# The paper's monocular pipeline on the same scenes: `python -m benchmarks.view_study --seeds
# 0,1,2,3 --alphas 0:360:30 --samples 40 --targets box --methods monocular`, and `--seeds 0,1
# --targets bottle`, merged (issue 20; regenerated in session 29 with the confident rule's own
# grasp, every earlier field unchanged).
MONOCULAR_ROWS = ROWS.with_name("view_study_rows_monocular.json")


def test_auc_is_the_share_of_success_failure_pairs_ranked_the_right_way():
    assert auc([3, 4, 1, 2], [True, True, False, False]) == 1.0
    assert auc([1, 2, 3, 4], [True, True, False, False]) == 0.0
    assert auc([1, 2, 2, 1], [True, False, True, False]) == 0.5
    assert np.isnan(auc([1, 2], [True, True]))


def test_wilson_interval_covers_the_proportion_and_stays_in_0_1():
    lo, hi = wilson(8, 10)
    assert 0.44 < lo < 0.8 < hi < 0.98
    assert wilson(0, 10)[0] == pytest.approx(0.0, abs=1e-12) and wilson(10, 10)[1] == pytest.approx(1.0)


def test_the_confident_rules_rows_count_the_grasp_from_its_own_estimate():
    # A view whose paper estimate (every sample) missed while the confident rule's (its robust
    # support) held: the confident rows count it held, the paper's D rows missed.
    base = {"n": 40, "d_paper": 1e7, "g_grasp": 1.0, "centre_err_m": 0.01, "yaw_err_rad": 0.01}
    base.update(short_edge_err_m=0.001, centre_err_xy_m=[0.01, 0.0], scene="clear", seed=0, alpha_deg=0.0)
    rows = [
        {**base, "confident": "above", "success": False, "success_confident": True},
        {**base, "confident": "above", "success": True, "success_confident": None},  # undecided: paper's
        {**base, "confident": "below", "success": True, "success_confident": False},
    ]
    a = analyse(rows, threshold=1.0, reps=10)
    assert a["confident above"]["successes"] == 2
    assert a["confident not above"]["successes"] == 0
    assert a["D above threshold"]["successes"] == 2


def test_grasp_criterion_is_zero_for_a_view_that_fails_the_visibility_check():
    rng = np.random.default_rng(0)
    s = np.abs(rng.normal([0.08, 0.07, 0.125], 0.001, (50, 3)))
    y, c = rng.normal(0, 0.01, 50), rng.normal(0, 0.002, (50, 3))
    assert grasp_criterion(s, y, c, visible=True) > 0
    assert grasp_criterion(s, y, c, visible=False) == 0.0


@functools.cache
def _all_rows(method: str = "depth") -> list[dict]:
    """The study's views as recorded by ``python -m benchmarks.view_study --seeds 0,1,2,3
    --alphas 0:360:30 --samples 40 --targets box,bottle --out tests/data/view_study_rows.json``
    (issue 20, on the final code: the target gates, the simulated D435), or the monocular
    method's (:data:`MONOCULAR_ROWS`)."""
    rows = json.loads((ROWS if method == "depth" else MONOCULAR_ROWS).read_text())["rows"]
    assert {r.get("method", "depth") for r in rows} == {method}
    return rows


def _recorded(target: str = "box", method: str = "depth") -> list[dict]:
    return [r for r in _all_rows(method) if r["target"] == target]


def _d(r: dict) -> float:
    """The paper's D of a row, recomputed from its samples by the production code."""
    return paper_d(np.asarray(r["samples_m"]), r["primitive"])


def _median_d(target: str) -> float:
    """The study's threshold for the paper's D at 40 samples: the median view's D (the site's
    threshold is for the tree's robust D at its sample sizes, another quantity)."""
    return float(np.median([r["d_paper"] for r in _recorded(target) if r["n"]]))


@functools.cache
def _study(target: str = "box"):
    """The study's figures with D recomputed from each view's samples by the production code."""
    return analyse(_recorded(target), _median_d(target), d_of=_d, reps=1000)


@pytest.mark.parametrize("method", ["depth", "monocular"])
def test_the_recorded_d_is_what_the_production_code_computes_from_the_samples(method):
    rows = [r for r in _all_rows(method) if r["n"]]
    assert {r["primitive"] for r in rows} == {"box", "cylinder"}  # the box and the bottle
    for r in rows:
        assert _d(r) == pytest.approx(r["d_paper"], rel=1e-9)


@pytest.mark.parametrize("method", ["depth", "monocular"])
def test_the_recorded_g_is_the_d_of_the_grasp_parameters_the_production_code_takes(method):
    for r in _all_rows(method):
        if r["n"]:
            g = grasp_criterion(
                np.asarray(r["samples_m"]),
                np.asarray(r["yaws_rad"]),
                np.asarray(r["centres_xy_m"]),
                r["detected_fraction"] >= VISIBLE,
                r["primitive"],
            )
            assert g == pytest.approx(r["g_grasp"], rel=1e-9)


def _on_target(rows: list[dict]) -> list[dict]:
    """Views whose samples were of the target (the sweep refuses the others)."""
    return [r for r in rows if r["n"] and r["target_offset_m"] <= 0.10]


def test_among_views_of_the_box_itself_the_grasps_that_missed_are_the_lowest_d_views():
    # The box hidden by the bottle (alpha 330): the lowest D, and its grasps missed.
    a = analyse(_on_target(_recorded("box")), _median_d("box"), d_of=_d, reps=1000)
    auc_point, auc_lo, _ = a["D (paper)"]["auc"]
    assert a["views"] - a["successes"] >= 2  # there are misses to predict
    assert auc_point >= 0.95 and auc_lo >= 0.9


def test_the_papers_d_is_highest_at_views_whose_samples_are_of_another_object():
    # The study's first "no": a consistent fit of the wrong object gives a high D. The paper's D
    # alone does not predict the grasp; the sweep's target gate (and G's visibility check) do.
    rows = [r for r in _recorded("box") if r["n"]]
    top = max(rows, key=_d)
    assert top["target_offset_m"] > 0.10 and not top["success"]
    assert _study("box")["D (paper)"]["auc"][0] < 0.8


def test_the_grasp_criterion_with_its_visibility_check_predicts_the_grasp():
    auc_point, auc_lo, _ = _study("box")["G (grasp)"]["auc"]
    assert auc_point >= 0.95 and auc_lo >= 0.9


def test_views_above_the_median_d_held_but_for_samples_of_another_object_and_most_below_held():
    a, median = _study("box"), _median_d("box")
    above = a["D above threshold"]
    assert above["n"] >= 20 and above["rate"][0] > 0.8
    missed = [r for r in _recorded("box") if r["n"] and _d(r) >= median and not r["success"]]
    assert all(r["target_offset_m"] > 0.10 for r in missed)
    # ... and D below it does not mean a miss: most of those grasps held too.
    assert a["D below threshold"]["rate"][0] > 0.5


def test_among_views_d_says_nothing_of_the_yaw_error():
    # Another "no": D does not rank the yaw error either way. (Before the pitched camera's yaw
    # was converted exactly, face-on views' repeatable samples were 3-5 deg off, and higher D
    # seemed to go with a LARGER yaw error: +0.77 [+0.52, +0.91].)
    rho, lo, hi = _study("box")["D (paper)"]["spearman_yaw_err_rad"]
    assert lo < 0 < hi and abs(rho) < 0.3


def test_every_grasp_from_a_view_of_the_bottle_itself_held_the_misses_were_of_another_object():
    rows = [r for r in _recorded("bottle") if r["n"]]
    on, off = _on_target(rows), [r for r in rows if r["target_offset_m"] > 0.10]
    assert len(on) >= 40 and all(r["success"] for r in on)
    assert off and not any(r["success"] for r in off)
    # ... and the paper's D rated such a view above the median: it cannot tell it apart.
    assert max(_d(r) for r in off) > _median_d("bottle")


def test_a_rank_correlation_over_fewer_than_ten_views_is_not_reported():
    # The bottle has no yaw: only the monocular views that fitted it as a box have a yaw error.
    rows = [r for r in _recorded("bottle", "monocular") if r["n"]]
    assert 2 < sum(np.isfinite(r["yaw_err_rad"]) for r in rows) < 10
    rho = analyse(rows, 1e5, d_of=_d, reps=50)["D (paper)"]["spearman_yaw_err_rad"]
    assert all(np.isnan(x) for x in rho)


def test_with_the_papers_monocular_pipeline_the_grasps_that_missed_are_the_low_d_views():
    # The paper's own method reproduces its finding on the box: the views the bottle hides
    # (alpha 330, and 0-30 in one clutter seed) have the lowest D, and their grasps miss.
    rows = _on_target(_recorded("box", "monocular"))
    a = analyse(rows, float(np.median([_d(r) for r in rows])), d_of=_d, reps=1000)
    auc_point, auc_lo, _ = a["D (paper)"]["auc"]
    assert a["views"] - a["successes"] >= 5
    assert auc_point >= 0.85 and auc_lo >= 0.7
    # ... and every view the confident tree would certify held, grasped from its own estimate:
    # at the bimodal view (clutter seed 3, 180 deg: 12 of 40 fits flipped) the paper's mean of
    # every sample missed by 1.2 cm and 13 deg.
    certified = a["confident certified"]
    assert certified["n"] >= 40 and certified["successes"] == certified["n"]
    assert certified["rate"][0] > 0.9
