"""DetectTarget: the best detection of a label, its centre taken to the global frame."""

import pytest
from py_trees.common import Status

from behaviours.leaves import DetectTarget
from sim_stubs.stub.world import StubDelays, paper_lab_scenario


def test_outputs_the_detection_with_its_centre_in_the_global_frame(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle"})
    assert t.run() is Status.SUCCESS
    target = t.output("target")
    assert target.label == "bottle" and target.centre.frame_id == "map"
    assert [target.centre.x_m, target.centre.y_m, target.centre.z_m] == pytest.approx([0.0, 1.5, 0.3525])


def test_reports_the_target_and_its_global_centre(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle"})
    t.run()
    assert t.report["target"]["label"] == "bottle" and t.report["target"]["score"] == 0.9
    assert t.report["target"]["centre_global_m"] == pytest.approx([0.0, 1.5, 0.3525])


def test_fails_naming_what_it_saw_when_no_detection_reaches_min_score(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle", "min_score": 0.95})
    assert t.run() is Status.FAILURE
    # The monitor sees both bottles of the lab (the target and the one on spot A).
    assert t.feedback == "no 'bottle' with score >= 0.95 and a depth; saw bottle (0.90), bottle (0.90)"


def test_stays_running_with_the_robots_progress_until_the_detection_arrives(leaf_on_stub):
    t = leaf_on_stub(
        DetectTarget,
        {"robot": "monitor", "label": "bottle"},
        scenario=paper_lab_scenario(delays=StubDelays(detect=3)),
    )
    assert t.tick() is Status.RUNNING and t.feedback == "detecting: detect 1/3"
    assert t.tick() is Status.RUNNING and t.feedback == "detecting: detect 2/3"
    assert t.tick() is Status.SUCCESS


def test_passes_over_a_same_label_object_standing_on_a_placement_spot(leaf_on_stub):
    # The stub lab's second bottle stands on spot A (1.2, 0.0): it is reported first, at the same score.
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle"})
    assert t.run() is Status.SUCCESS
    assert t.output("target").centre.y_m == pytest.approx(1.5)
    assert t.report["target"]["passed_over_at_spots"] == ["A"]
    assert t.feedback.endswith("not the one on spot A")


def test_fails_naming_the_spot_when_the_only_detection_stands_on_one(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle", "spot_clearance_m": 2.0})
    assert t.run() is Status.FAILURE
    assert t.feedback.startswith("every 'bottle' seen stands on a placement spot (A)")


def test_a_zero_clearance_keeps_detections_on_spots(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle", "spot_clearance_m": 0.0})
    assert t.run() is Status.SUCCESS
    assert t.report["target"]["passed_over_at_spots"] == []
