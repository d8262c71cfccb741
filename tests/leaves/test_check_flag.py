"""CheckFlag: a condition on a blackboard flag, decided on its first tick."""

from py_trees.common import Status

from behaviours.leaves import CheckFlag


def test_succeeds_when_the_flag_has_the_expected_value(leaf_on_stub):
    t = leaf_on_stub(CheckFlag, {"value": True})
    assert t.tick() is Status.SUCCESS
    assert t.feedback == "True (expected True)"


def test_fails_when_the_flag_differs_from_the_expected_value(leaf_on_stub):
    t = leaf_on_stub(CheckFlag, {"value": True, "expected": False})
    assert t.tick() is Status.FAILURE


def test_fails_naming_the_port_when_the_flag_was_never_written(leaf_on_stub):
    t = leaf_on_stub(CheckFlag, {})
    assert t.tick() is Status.FAILURE
    assert "Input port 'value'" in t.feedback and "has no data available" in t.feedback
