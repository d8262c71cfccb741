"""ChooseFreeSpot: observe each candidate spot in turn and choose a vacant one."""

import pytest
from py_trees.common import Status

from behaviours.leaves import ChooseFreeSpot
from sim_stubs.stub.world import StubObject

BOTTLE = StubObject("bottle", 0.0, 1.5, 0.35, 0.06, 0.06, 0.205)


def _choose(leaf_on_stub, spots=("A", "B"), **kwargs):
    return leaf_on_stub(ChooseFreeSpot, {"robot": "monitor", "spots": list(spots)}, **kwargs)


def test_chooses_the_vacant_spot_and_outputs_its_centre(leaf_on_stub):
    t = _choose(leaf_on_stub)  # the paper's lab: another bottle stands on A
    assert t.run() is Status.SUCCESS
    assert t.output("spot") == "B"
    centre = t.output("spot_position")
    assert [centre.x_m, centre.y_m, centre.z_m] == pytest.approx([1.2, 0.8, 0.25])
    assert t.feedback == "chose B (A occupied, B vacant)"


def test_observes_the_spots_in_order_saying_what_it_found(leaf_on_stub):
    t = _choose(leaf_on_stub)
    assert t.tick() is Status.RUNNING
    assert t.feedback == "A is occupied; looking at B"
    assert [h.name for h in t.world.handles] == ["observe A", "observe B"]


def test_prefers_the_vacant_spot_farther_from_any_object(leaf_on_stub):
    cup = StubObject("cup", 1.2, 0.5, 0.3, 0.08, 0.08, 0.09)  # 30 cm from B, 50 cm from A
    t = _choose(leaf_on_stub, objects=[BOTTLE, cup])
    assert t.run() is Status.SUCCESS
    assert t.output("spot") == "A"


def test_fails_naming_what_occupies_each_spot_when_none_is_vacant(leaf_on_stub):
    cup = StubObject("cup", 1.2, 0.05, 0.3, 0.08, 0.08, 0.09)
    book = StubObject("book", 1.25, 0.8, 0.27, 0.2, 0.15, 0.03)
    t = _choose(leaf_on_stub, objects=[BOTTLE, cup, book])
    assert t.run() is Status.FAILURE
    assert t.feedback == "no vacant placement spot: A (cup at 5 cm), B (book at 5 cm)"
    assert t.report["placement"]["occupancy"] == {"A": "occupied", "B": "occupied"}


def test_an_unknown_spot_fails_naming_the_sites_spots(leaf_on_stub):
    t = _choose(leaf_on_stub, spots=("A", "C"))
    assert t.run() is Status.FAILURE
    assert t.feedback == "unknown placement spot 'C' (site has: A, B)"
    assert t.world.handles == []


def test_no_candidate_spots_is_a_failure(leaf_on_stub):
    t = _choose(leaf_on_stub, spots=())
    assert t.run() is Status.FAILURE
    assert t.feedback == "no candidate spots given"
