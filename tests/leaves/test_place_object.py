"""PlaceObject: drive to where the arm reaches the spot, then put the held object down."""

import math

import pytest
from py_trees.common import Status

from behaviours.leaves import PlaceObject
from drivers.messages import CuboidEstimate, Vector3

SPOT_B = Vector3(frame_id="map", x_m=1.2, y_m=0.8, z_m=0.25)
HELD = CuboidEstimate(
    label="bottle",
    centre=Vector3(frame_id="map", x_m=0.0, y_m=1.5, z_m=0.3525),
    yaw_rad=0.0,
    length_m=0.06,
    width_m=0.06,
    height_m=0.205,
)


def _place(leaf_on_stub, spot=SPOT_B, hold=True, **kwargs):
    t = leaf_on_stub(PlaceObject, {"robot": "manipulator", "spot_position": spot, "object": HELD}, **kwargs)
    if hold:
        t.world.held = t.world.objects[0]  # the target bottle, as a grasp left it
    return t


def test_drives_to_the_spot_then_places_the_held_object_on_it(leaf_on_stub):
    t = _place(leaf_on_stub)
    assert t.run() is Status.SUCCESS
    assert [h.name for h in t.world.handles] == ["move manipulator", "place"]
    bottle = t.world.objects[0]
    assert t.world.held is None and math.hypot(bottle.x_m - 1.2, bottle.y_m - 0.8) < 1e-6
    assert bottle.z_m == pytest.approx(0.25 + 0.205 / 2)
    assert t.feedback == "placed at (1.200, 0.800) m"


def test_fails_with_the_robots_reason_when_nothing_is_held(leaf_on_stub):
    t = _place(leaf_on_stub, hold=False)
    assert t.run() is Status.FAILURE
    assert t.feedback == "placing failed: nothing held"


def test_refuses_a_spot_out_of_the_arms_reach_without_moving(leaf_on_stub):
    t = _place(leaf_on_stub, Vector3(frame_id="map", x_m=1.2, y_m=0.8, z_m=2.0))
    assert t.run() is Status.FAILURE
    assert t.feedback.startswith("place refused: unreachable for the amir740 arm:")
    assert t.world.handles == []
