"""GraspShortEdge: plan across the short edge, drive the base there, then grasp."""

import pytest
from py_trees.common import Status

from behaviours.leaves import GraspShortEdge
from drivers.amir740_kinematics import GRIPPER_MAX_OPENING_M
from drivers.messages import CuboidEstimate, Vector3
from sim_stubs.stub.world import StubDelays, StubObject, paper_lab_scenario


def _object(length_m=0.06, width_m=0.06, frame_id="map") -> CuboidEstimate:
    """The paper lab's bottle as SharePose's object_global gives it (or another size)."""
    return CuboidEstimate(
        label="bottle",
        centre=Vector3(frame_id=frame_id, x_m=0.0, y_m=1.5, z_m=0.3525),
        yaw_rad=0.0,
        length_m=length_m,
        width_m=width_m,
        height_m=0.205,
    )


def _grasp(leaf_on_stub, obj=None, **kwargs):
    return leaf_on_stub(GraspShortEdge, {"robot": "manipulator", "object": obj or _object()}, **kwargs)


def test_drives_to_the_grasp_pose_then_grasps_the_object(leaf_on_stub):
    t = _grasp(leaf_on_stub)
    assert t.run() is Status.SUCCESS
    assert [h.name for h in t.world.handles] == ["move manipulator", "grasp"]
    assert t.world.held is not None and t.world.held.label == "bottle"
    assert t.feedback == "grasped across 6.0 cm edge" and t.report["grasp"]["succeeded"] is True


def test_shows_each_phase_with_the_robots_progress(leaf_on_stub):
    t = _grasp(leaf_on_stub, scenario=paper_lab_scenario(delays=StubDelays(move=2, grasp=2)))
    assert t.tick() is Status.RUNNING and t.feedback == "moving to grasp pose: move manipulator 1/2"
    assert t.tick() is Status.RUNNING and t.feedback == "grasping: sent"
    assert t.tick() is Status.RUNNING and t.feedback == "grasping: grasp 1/2"


def test_refuses_an_object_wider_than_the_gripper_without_moving(leaf_on_stub):
    wide = StubObject("bottle", 0.0, 1.5, 0.3525, 0.12, 0.10, 0.205)
    t = _grasp(leaf_on_stub, _object(0.12, 0.10), objects=[wide])
    assert t.run() is Status.FAILURE
    assert "exceeds gripper opening 9.0 cm" in t.feedback and "refused" in t.report["grasp"]
    assert t.world.handles == []


def test_the_default_opening_is_the_amir740_grippers(leaf_on_stub):
    # 8.5 cm plus the 1 cm margin does not fit the 9 cm opening; the port was not set.
    t = _grasp(leaf_on_stub, _object(0.12, 0.085))
    assert t.run() is Status.FAILURE
    assert f"exceeds gripper opening {GRIPPER_MAX_OPENING_M * 100:.1f} cm" in t.feedback


def test_fails_with_the_robots_reason_when_the_grasp_fails(leaf_on_stub):
    t = _grasp(leaf_on_stub, grasp_failure="gripper jammed")
    assert t.run() is Status.FAILURE
    assert t.feedback == "grasping failed: gripper jammed"
    assert t.report["grasp"]["succeeded"] is False


def test_refuses_an_object_outside_the_global_frame(leaf_on_stub):
    t = _grasp(leaf_on_stub, _object(frame_id="manipulator/base"))
    assert t.run() is Status.FAILURE
    assert t.feedback.startswith("object is in frame 'manipulator/base', expected the global frame 'map'")
    assert t.world.handles == []


def test_refuses_an_object_out_of_the_arms_reach_with_the_reason(leaf_on_stub):
    high = _object().model_copy(update={"centre": Vector3(frame_id="map", x_m=0.0, y_m=1.5, z_m=1.6)})
    t = _grasp(leaf_on_stub, high)
    assert t.run() is Status.FAILURE
    assert t.feedback.startswith("grasp refused: unreachable for the amir740 arm:")


@pytest.mark.parametrize("margin_m", ["-0.01", "1.5"])
def test_a_margin_outside_its_bounds_fails_before_moving(leaf_on_stub, margin_m):
    t = leaf_on_stub(
        GraspShortEdge, {"robot": "manipulator", "object": _object(), "margin_m": float(margin_m)}
    )
    assert t.run() is Status.FAILURE
    assert t.feedback == f"port 'margin_m'={float(margin_m)!r}: expected a value in [0, 1]"
    assert t.world.handles == []
