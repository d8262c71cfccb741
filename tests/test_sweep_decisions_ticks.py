"""The sweep's confident decisions and fallback, through tree files over the stub world."""

import math

import pytest
from py_trees.common import Status

from orchestrator.sites.site import load_site
from sim_stubs.stub.world import StubDelays, StubWorld, paper_lab_scenario
from tests.stub_tree import REPO, TickedTree

CONFIDENT_TREE = REPO / "trees" / "cooperative_pick_place.xml"
# The tree reads the site's calibrated threshold: "far" views are far from whatever it is.
THRESHOLD_CM6 = load_site(REPO / "sites" / "sim_lab.yaml").calibration.d_threshold_cm6
FAST = StubDelays(detect=1, move=1, sample=1, observe=1, grasp=1, place=1)


def _confident(**scenario) -> TickedTree:
    return TickedTree(StubWorld(paper_lab_scenario(delays=FAST, **scenario)), CONFIDENT_TREE)


def test_sequential_rule_decides_far_views_with_a_few_dozen_samples():
    t = _confident(d_profile={0: THRESHOLD_CM6 / 200, 10: 5 * THRESHOLD_CM6})
    assert t.run() is Status.SUCCESS
    views = t.report["viewpoints"]
    assert [v["decision"] for v in views[:2]] == ["below", "above"]
    assert all(v["n_samples"] <= 100 for v in views[:2])  # the paper takes 1000 at every view


def test_every_view_reports_its_interval_decision_and_sample_count():
    t = _confident(d_profile={0: 1e4, 10: 1e7})
    t.run()
    for v in t.report["viewpoints"]:
        lo, hi = v["ci95"]
        assert lo < v["d_optimality"] < hi
        assert v["decision"] in ("above", "below", "undecided") and v["n_samples"] > 0
    assert t.report["viewpoints_visited"] == len(t.report["viewpoints"])
    assert t.report["travel_m"] > 0


def test_symmetric_search_covers_only_the_90_degrees_of_distinct_views():
    t = _confident(d_profile={0: 1e4})
    t.run()
    alphas = [v["alpha_deg"] for v in t.report["viewpoints"]]
    assert len(alphas) == 10 and max(alphas) - min(alphas) <= 90.0 + 1e-6


def test_no_view_above_falls_back_to_the_best_view_and_the_tree_grasps_carefully():
    t = _confident(d_profile={0: 1e4, 20: 1e4, 30: 3e5, 40: 1e4, 60: 2e4})
    for _ in range(400):
        t.tick()
        if t.status("find_view") is not Status.RUNNING:
            break
    sweep = t.leaf("find_view")
    assert sweep.status is Status.SUCCESS and "best effort, threshold not met" in sweep.feedback_message
    assert t.report["chosen_viewpoint"]["threshold_met"] is False
    assert t.report["chosen_viewpoint"]["alpha_deg"] == 30.0
    best = [v for v in t.report["viewpoints"] if v["alpha_deg"] == 30.0][0]
    assert best["ci95"][0] == max(v["ci95"][0] for v in t.report["viewpoints"])
    # The monitor went back to the best view: 1 m from the object (plus the camera offset), at 30 deg.
    pose = t.world.monitor.pose
    assert math.hypot(pose.x_m, pose.y_m - 1.5) == pytest.approx(1.1)
    assert math.degrees(math.atan2(pose.y_m - 1.5, pose.x_m)) == pytest.approx(best["bearing_deg"])
    assert t.run() is Status.SUCCESS
    seen = t.seen
    assert Status.FAILURE in seen["view_met_threshold"] and Status.SUCCESS not in seen["view_met_threshold"]
    assert seen["grasp"] == {Status.INVALID}  # never ticked
    assert Status.SUCCESS in seen["careful_grasp"]


def test_view_meeting_the_threshold_takes_the_confident_grasp():
    t = _confident(d_profile={0: 1e8})
    assert t.run() is Status.SUCCESS
    assert t.status("view_met_threshold") is Status.SUCCESS and t.status("grasp") is Status.SUCCESS
    assert t.status("careful_grasp") is Status.INVALID


def test_retry_after_a_failed_grasp_replans_from_where_the_robot_now_stands():
    t = _confident(d_profile={0: 1e8}, grasp_failure="slipped", grasp_failure_times=1)
    while Status.SUCCESS not in t.seen.get("careful_grasp", set()):
        t.tick()
        assert t.ticks < 400
    assert Status.FAILURE in t.seen["grasp"]
    # The second plan started from the first attempt's pose and still put the bottle on the arm's line.
    pose = t.world.manipulator.pose
    dx, dy = 0.0 - pose.x_m, 1.5 - pose.y_m
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    assert abs(c * dx + s * dy) < 0.005 and 0.15 < -s * dx + c * dy < 0.6
    assert t.run() is Status.SUCCESS
