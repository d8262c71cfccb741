"""SharePose: the monitor's camera-frame observation in the manipulator's base frame and the global one."""

import math

import pytest
from py_trees.common import Status

from behaviours.leaves import SharePose
from drivers import frames
from drivers.messages import CuboidEstimate, ObjectObservation, Pose, Vector3
from sim_stubs.stub.world import paper_lab_scenario

MONITOR = Pose(frame_id="map", x_m=0.0, y_m=2.7, yaw_rad=-math.pi / 2)


def _observation(x_m, y_m, z_m, yaw_rad=0.3) -> ObjectObservation:
    """An observation of a 6 x 4 x 20 cm cuboid at (x, y, z) in the global frame, seen by the monitor."""
    camera = paper_lab_scenario().camera_to_base
    T_Gc = frames.invert(frames.matrix_from_pose(MONITOR) @ frames.matrix_from_pose(camera))
    in_map = CuboidEstimate(
        label="bottle",
        centre=Vector3(frame_id="map", x_m=x_m, y_m=y_m, z_m=z_m),
        yaw_rad=yaw_rad,
        length_m=0.06,
        width_m=0.04,
        height_m=0.2,
    )
    centre = frames.transform_point(in_map.centre, T_Gc, "monitor/camera")
    # Optical frame: the length edge's direction is (cos yaw, 0, sin yaw); a level edge maps into x-z.
    d = T_Gc[:3, :3] @ [math.cos(yaw_rad), math.sin(yaw_rad), 0.0]
    in_camera = in_map.model_copy(update={"centre": centre, "yaw_rad": math.atan2(d[2], d[0])})
    return ObjectObservation(cuboid=in_camera, observer_pose=MONITOR, camera_to_base=camera, n_samples=100)


def test_outputs_the_object_in_the_manipulators_base_frame(leaf_on_stub):
    # The manipulator stands at the origin facing +y: global (0, 1.5) is 1.5 m along its base x.
    t = leaf_on_stub(SharePose, {"robot": "manipulator", "observation": _observation(0.0, 1.5, 0.35)})
    assert t.tick() is Status.SUCCESS
    obj = t.output("object")
    assert obj.frame_id == "manipulator/base"
    assert [obj.centre.x_m, obj.centre.y_m, obj.centre.z_m] == pytest.approx([1.5, 0.0, 0.35], abs=1e-9)


def test_outputs_the_object_in_the_global_frame(leaf_on_stub):
    t = leaf_on_stub(SharePose, {"robot": "manipulator", "observation": _observation(0.2, 1.4, 0.3)})
    t.tick()
    obj = t.output("object_global")
    assert obj.frame_id == "map"
    assert [obj.centre.x_m, obj.centre.y_m, obj.centre.z_m] == pytest.approx([0.2, 1.4, 0.3], abs=1e-9)


def test_succeeds_on_its_first_tick_without_commanding_any_robot(leaf_on_stub):
    t = leaf_on_stub(SharePose, {"robot": "manipulator", "observation": _observation(0.0, 1.5, 0.35)})
    assert t.tick() is Status.SUCCESS
    assert t.world.handles == []
    assert t.feedback == "'bottle' at (1.500, 0.000, 0.350) m in manipulator/base"


def test_a_monitor_named_as_the_receiving_robot_is_refused_at_setup(leaf_on_stub):
    with pytest.raises(RuntimeError, match="robot 'monitor' is a monitor, expected a manipulator"):
        leaf_on_stub(SharePose, {"robot": "monitor", "observation": _observation(0.0, 1.5, 0.35)})
