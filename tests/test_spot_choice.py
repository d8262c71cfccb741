"""Placement-spot occupancy (vacant iff nothing within the radius) and choice."""

import math

import pytest

from behaviours.placement.spot_choice import NoVacantSpot, assess_spot, choose_spot
from drivers.messages import ObservedObject, Vector3


def _at(x, y, label="cup"):
    return ObservedObject(label=label, position=Vector3(frame_id="map", x_m=x, y_m=y, z_m=0.3))


SPOT = Vector3(frame_id="map", x_m=0.0, y_m=0.0, z_m=0.25)


def test_spot_with_an_object_inside_the_radius_is_occupied():
    a = assess_spot("A", SPOT, [_at(0.19, 0.0)], radius_m=0.2)
    assert not a.vacant and a.occupancy == "occupied"
    assert a.nearest_m == pytest.approx(0.19) and a.nearest_label == "cup"


def test_spot_with_objects_only_outside_the_radius_is_vacant():
    assert assess_spot("A", SPOT, [_at(0.21, 0.0), _at(0.0, -0.5)], radius_m=0.2).vacant


def test_height_does_not_count_towards_the_distance():
    above = ObservedObject(label="lamp", position=Vector3(frame_id="map", x_m=0.0, y_m=0.1, z_m=2.0))
    assert not assess_spot("A", SPOT, [above], radius_m=0.2).vacant


def test_empty_spot_is_vacant_with_infinite_clearance():
    a = assess_spot("A", SPOT, [], radius_m=0.2)
    assert a.vacant and math.isinf(a.nearest_m)


def test_choice_prefers_the_vacant_spot_farthest_from_objects():
    spots = {
        "A": assess_spot("A", SPOT, [_at(0.3, 0.0)], radius_m=0.2),
        "B": assess_spot("B", SPOT, [_at(0.6, 0.0)], radius_m=0.2),
        "C": assess_spot("C", SPOT, [_at(0.05, 0.0)], radius_m=0.2),
    }
    assert choose_spot(spots).name == "B"


def test_no_vacant_spot_fails_naming_each_spot_and_its_occupant():
    spots = {"A": assess_spot("A", SPOT, [_at(0.1, 0.0, "bottle")], radius_m=0.2)}
    with pytest.raises(NoVacantSpot, match=r"no vacant placement spot: A \(bottle at 10 cm\)"):
        choose_spot(spots)
