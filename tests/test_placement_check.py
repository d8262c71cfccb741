"""Placement verification."""

import pytest

from behaviours.placement.placement_check import verify_placement
from drivers.messages import ObservedObject, Vector3

SPOT = Vector3(frame_id="map", x_m=1.0, y_m=1.0)


def _obj(label, x, y):
    return ObservedObject(label=label, position=Vector3(frame_id="map", x_m=x, y_m=y))


def test_object_within_tolerance_is_verified():
    v = verify_placement(SPOT, "bottle", [_obj("bottle", 1.03, 1.0)], tolerance_m=0.05)
    assert v.verified and v.error_m == pytest.approx(0.03)


def test_object_beyond_tolerance_is_not_verified():
    v = verify_placement(SPOT, "bottle", [_obj("bottle", 1.1, 1.0)], tolerance_m=0.05)
    assert not v.verified and "10.0 cm from the spot" in v.reason


def test_other_labels_do_not_count():
    v = verify_placement(SPOT, "bottle", [_obj("cup", 1.0, 1.0)], tolerance_m=0.05)
    assert not v.verified and v.reason == "no 'bottle' seen at the spot (saw cup)"
