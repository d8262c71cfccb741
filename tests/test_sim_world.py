"""The simulated world's ground truth: what the fingers straddle, what a base does."""

import math

import pytest

from drivers.messages import Pose
from sim_stubs.sim.base import SimBase
from sim_stubs.sim.world import SimObject, WorldState

BOTTLE = SimObject(
    name="bottle1",
    label="bottle",
    shape="cylinder",
    length_m=0.06,
    width_m=0.06,
    height_m=0.205,
    x_m=0.0,
    y_m=1.5,
    z_m=0.35,
)
BOX = SimObject(
    name="box1",
    label="box",
    shape="box",
    length_m=0.12,
    width_m=0.07,
    height_m=0.1,
    x_m=1.0,
    y_m=0.0,
    z_m=0.3,
    yaw_rad=0.0,
)


def _world():
    return WorldState([BOTTLE, BOX], {"manipulator": Pose(frame_id="map")})


def test_fingers_centred_on_the_object_hold_it():
    w = _world()
    r = w.grip("manipulator", tool_m=(0.0, 1.5, 0.35), closing_axis=(1.0, 0.0, 0.0), opening_m=0.09)
    assert r.object == "bottle1" and r.width_m == pytest.approx(0.06)
    assert w.object("bottle1").held_by == "manipulator"


def test_fingers_off_by_more_than_the_clearance_miss():
    w = _world()
    r = w.grip(
        "manipulator", tool_m=(0.016, 1.5, 0.35), closing_axis=(1.0, 0.0, 0.0), opening_m=0.09
    )  # clearance is 1.5 cm
    assert r.object is None and "no object between the fingers" in r.reason


def test_box_too_long_across_the_fingers_is_not_held_but_fits_the_other_way():
    w = _world()
    assert (
        w.grip("manipulator", tool_m=(1.0, 0.0, 0.3), closing_axis=(1.0, 0.0, 0.0), opening_m=0.09).object
        is None
    )  # 12 cm across
    r = w.grip(
        "manipulator", tool_m=(1.0, 0.0, 0.3), closing_axis=(0.0, 1.0, 0.0), opening_m=0.09
    )  # 7 cm across
    assert r.object == "box1" and r.width_m == pytest.approx(0.07)


def test_release_puts_the_held_object_down_at_the_target():
    w = _world()
    w.grip("manipulator", tool_m=(0.0, 1.5, 0.35), closing_axis=(0.0, 1.0, 0.0), opening_m=0.09)
    assert w.release("manipulator", centre_m=(1.2, 0.8, 0.36), support_z_m=0.25) == "bottle1"
    o = w.object("bottle1")
    assert (o.x_m, o.y_m, o.z_m, o.held_by) == (1.2, 0.8, pytest.approx(0.25 + 0.1025), None)


def test_sim_base_reaches_its_target_within_the_speed_limit_in_simulated_time():
    seen = []
    base = SimBase(start=Pose(frame_id="map"), max_speed_mps=0.5, time_scale=50.0, on_true_pose=seen.append)
    h = base.move_to(Pose(frame_id="map", x_m=1.0, y_m=0.0, yaw_rad=math.pi / 2))
    assert h.join(5.0) and h.result().ok
    p = base.true_pose()
    assert (p.x_m, p.y_m, p.yaw_rad) == pytest.approx((1.0, 0.0, math.pi / 2), abs=1e-3)
    steps = [math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(seen, seen[1:])]
    assert max(steps) <= 0.5 * 0.005 * 50.0 + 1e-9  # speed x wall step x time scale
    assert base.distance_m == pytest.approx(1.0, abs=1e-3)


def test_sim_base_localisation_error_is_redrawn_when_it_stops():
    base = SimBase(start=Pose(frame_id="map"), time_scale=100.0, localisation_sigma_m=0.01, seed=3)
    before = base.pose()
    base.move_to(Pose(frame_id="map", x_m=0.2)).join(5.0)
    err = [base.pose().x_m - base.true_pose().x_m for _ in range(3)]
    assert len(set(err)) == 1 and err[0] != 0.0  # constant while standing
    assert before.x_m - 0.0 != err[0]


def test_cancel_stops_the_sim_base_short_of_its_target():
    base = SimBase(start=Pose(frame_id="map"), time_scale=1.0)
    h = base.move_to(Pose(frame_id="map", x_m=10.0))
    h.cancel()
    assert h.join(2.0)
    assert h.result().state.value == "CANCELLED" and base.true_pose().x_m < 1.0
