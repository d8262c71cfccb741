"""RobotLeaf: the base polls the command in flight; what every robot leaf does alike."""

from py_trees.common import Status

from behaviours.leaves import DetectTarget
from sim_stubs.stub.world import StubDelays, paper_lab_scenario

SLOW = paper_lab_scenario(delays=StubDelays(detect=5))


def _detect(leaf_on_stub):
    return leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle"}, scenario=SLOW)


def test_a_command_cancelled_by_the_robot_fails_the_leaf_naming_what_it_was_doing(leaf_on_stub):
    t = _detect(leaf_on_stub)
    t.tick()
    t.world.handles[-1].cancel()  # the robot gave up (e.g. its own stop button)
    assert t.tick() is Status.FAILURE
    assert t.feedback == "detecting cancelled: detect cancelled"


def test_preemption_cancels_the_command_in_flight_and_says_during_what(leaf_on_stub):
    t = _detect(leaf_on_stub)
    t.tick()
    t.leaf.stop(Status.INVALID)
    assert t.world.handles[-1].cancelled
    assert t.feedback == "cancelled during detecting"


def test_a_finished_leaf_ticked_again_starts_over_with_a_new_command(leaf_on_stub):
    t = leaf_on_stub(DetectTarget, {"robot": "monitor", "label": "bottle"})
    assert t.tick() is Status.SUCCESS
    assert t.tick() is Status.SUCCESS
    assert len(t.world.handles) == 2


def test_a_failure_is_not_carried_into_the_next_run(leaf_on_stub):
    t = _detect(leaf_on_stub)
    t.tick()
    t.world.handles[-1].cancel()
    assert t.tick() is Status.FAILURE
    assert t.tick() is Status.RUNNING and t.feedback == "detecting: detect 1/5"
