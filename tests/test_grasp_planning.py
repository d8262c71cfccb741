"""Short-edge grasp planning."""

import math

import pytest

from behaviours.grasp.short_edge import GraspRefused, plan_short_edge_grasp
from drivers.messages import CuboidEstimate, Vector3


def _box(length, width, yaw=0.0, x=1.0, y=0.0):
    return CuboidEstimate(
        label="box",
        centre=Vector3(frame_id="a", x_m=x, y_m=y, z_m=0.3),
        yaw_rad=yaw,
        length_m=length,
        width_m=width,
        height_m=0.2,
    )


def test_fingers_close_across_the_short_edge_and_base_stands_on_the_long_axis():
    plan = plan_short_edge_grasp(_box(0.12, 0.06), max_opening_m=0.09, margin_m=0.01, standoff_m=0.35)
    assert plan.closing_width_m == 0.06
    assert (plan.base_x_m, plan.base_y_m) == pytest.approx((0.65, 0.0))
    assert plan.approach_yaw_rad == pytest.approx(0.0)
    assert plan.clearance_m == pytest.approx(0.015)


def test_base_target_is_the_side_nearer_the_robot():
    plan = plan_short_edge_grasp(
        _box(0.12, 0.06, yaw=math.pi / 2),
        max_opening_m=0.09,
        margin_m=0.01,
        standoff_m=0.35,
        from_x_m=0.0,
        from_y_m=-1.0,
    )
    assert (plan.base_x_m, plan.base_y_m) == pytest.approx((1.0, -0.35))
    assert plan.approach_yaw_rad == pytest.approx(math.pi / 2)
    assert plan.base_yaw_rad == plan.approach_yaw_rad


def test_refuses_when_short_edge_plus_margin_exceeds_opening():
    with pytest.raises(
        GraspRefused, match="short edge 8.5 cm \\+ margin 1.0 cm exceeds gripper opening 9.0 cm"
    ):
        plan_short_edge_grasp(_box(0.12, 0.085), max_opening_m=0.09, margin_m=0.01, standoff_m=0.35)


def test_accepts_an_edge_exactly_at_the_limit():
    plan = plan_short_edge_grasp(_box(0.12, 0.08), max_opening_m=0.09, margin_m=0.01, standoff_m=0.35)
    assert plan.clearance_m == pytest.approx(0.005)
