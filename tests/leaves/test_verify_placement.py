"""VerifyPlacement: the monitor looks at the spot; success iff the object is within tolerance of it."""

import pytest
from py_trees.common import Status

from behaviours.leaves import VerifyPlacement
from drivers.messages import Vector3
from sim_stubs.stub.world import StubObject

SPOT_B = Vector3(frame_id="map", x_m=1.2, y_m=0.8, z_m=0.25)


def _verify(leaf_on_stub, label="bottle", **kwargs):
    ports = {"robot": "monitor", "spot": "B", "spot_position": SPOT_B, "label": label}
    return leaf_on_stub(VerifyPlacement, ports, **kwargs)


def _placed_at_b(dx_m: float) -> list[StubObject]:
    return [StubObject("bottle", 1.2 + dx_m, 0.8, 0.35, 0.06, 0.06, 0.205)]


def test_succeeds_when_the_object_stands_within_tolerance_of_the_spot(leaf_on_stub):
    t = _verify(leaf_on_stub, objects=_placed_at_b(0.03))
    assert t.run() is Status.SUCCESS
    assert t.report["verified"] is True
    assert t.report["verification"]["error_m"] == pytest.approx(0.03)


def test_fails_with_the_reason_when_the_object_is_farther_than_tolerance(leaf_on_stub):
    t = _verify(leaf_on_stub, objects=_placed_at_b(0.08))
    assert t.run() is Status.FAILURE
    assert t.feedback.startswith("placement not verified at B: ")
    assert t.report["verified"] is False and t.report["verification"]["error_m"] is None


def test_an_object_of_another_label_at_the_spot_does_not_count(leaf_on_stub):
    t = _verify(leaf_on_stub, label="cup", objects=_placed_at_b(0.0))
    assert t.run() is Status.FAILURE
    assert t.report["verified"] is False


def test_says_which_spot_it_is_looking_at_while_it_looks(leaf_on_stub):
    t = _verify(leaf_on_stub, objects=_placed_at_b(0.0))
    t.leaf.initialise()
    assert t.feedback == "observing spot B: sent"
