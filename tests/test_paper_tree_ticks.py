"""The paper's tree, tick by tick, over the scripted stub world."""

import math

import py_trees
from py_trees.common import Status

from behaviours.context import LeafContext
from behaviours.leaves import SweepViewpoints
from drivers.messages import Detection, Vector3
from sim_stubs.stub.world import StubDelays, StubObject, StubWorld, paper_lab_scenario
from tests.stub_tree import TickedTree

# Stub delays: detect 1 poll, move 2, sample 2. Detect ends on tick 1 and the sweep starts
# in the same tick (its first move is polled at once); a command sent from update() is first
# polled on the next tick. So views are evaluated at ticks 4, 8, 12, ...
DELAYS = StubDelays(detect=1, move=2, sample=2, observe=1, grasp=2, place=2)


def _tree(**scenario) -> TickedTree:
    return TickedTree(StubWorld(paper_lab_scenario(delays=DELAYS, **scenario)))


def test_sweep_stays_running_while_views_are_below_threshold_and_succeeds_on_first_above():
    t = _tree(d_profile={0: 1e4, 10: 2e4, 20: 1e8, 30: 1e9})
    evaluated_at = {4: 1, 8: 2, 12: 3}
    for tick in range(1, 13):
        t.tick()
        expected = Status.SUCCESS if tick == 12 else Status.RUNNING
        assert t.status("sweep_viewpoints") is expected, f"tick {tick}"
        if tick < 12:
            assert t.status("grasp_short_edge") is Status.INVALID
        if tick in evaluated_at:
            assert len(t.report["viewpoints"]) == evaluated_at[tick]
    views = t.report["viewpoints"]
    assert [v["alpha_deg"] for v in views] == [0.0, 10.0, 20.0]
    assert [v["above_threshold"] for v in views] == [False, False, True]
    assert t.report["chosen_viewpoint"]["alpha_deg"] == 20.0
    # D is computed from the stub's samples, so it lands near (not on) the scripted value.
    assert 7.5 < views[2]["log10_d"] < 8.5 and 3.5 < views[0]["log10_d"] < 4.5


def test_sweep_fails_naming_the_best_view_when_none_crosses():
    t = _tree(d_profile={0: 1e4, 90: 5e5, 180: 1e4, 270: 1e4})
    assert t.run() is Status.FAILURE
    sweep = t.leaf("sweep_viewpoints")
    assert sweep.status is Status.FAILURE
    assert sweep.feedback_message.startswith("no view of 36 decided above D >= 1e+06; best lower 95% bound")
    assert sweep.feedback_message.endswith("at 90 deg")
    assert len(t.report["viewpoints"]) == 36


def test_view_whose_samples_do_not_vary_is_recorded_degenerate_and_the_sweep_goes_on():
    t = _tree(d_profile={0: math.inf, 10: 1e8})  # inf: the stub repeats one sample, like a frozen estimator
    for tick in range(1, 9):
        t.tick()
        assert t.status("sweep_viewpoints") is (Status.SUCCESS if tick == 8 else Status.RUNNING), (
            f"tick {tick}"
        )
        if tick == 4:
            assert "view 0 deg: degenerate samples" in t.leaf("sweep_viewpoints").feedback_message
    first, second = t.report["viewpoints"]
    assert first["decision"] == "degenerate" and not first["above_threshold"] and "d_optimality" not in first
    assert "singular" in first["reason"]
    assert second["above_threshold"] and t.report["chosen_viewpoint"]["alpha_deg"] == 10.0


def test_sweep_fails_naming_a_frozen_stream_when_every_view_is_degenerate():
    t = _tree(d_profile={0: math.inf})
    assert t.run() is Status.FAILURE
    sweep = t.leaf("sweep_viewpoints")
    assert (
        sweep.feedback_message
        == "all 36 views gave degenerate samples (estimates that do not vary): is the camera stream frozen?"
    )
    assert t.status("grasp_short_edge") is Status.INVALID


def test_paper_tree_succeeds_places_at_vacant_spot_b_and_verifies():
    t = _tree()
    assert t.run() is Status.SUCCESS
    assert t.report["chosen_viewpoint"]["alpha_deg"] == 70.0  # the scripted profile's first view over 1e6
    assert t.report["placement"]["occupancy"] == {"A": "occupied", "B": "vacant"}
    assert t.report["placement"]["spot"] == "B"
    assert t.report["verified"] is True
    placed = [
        o for o in t.world.objects if o.label == "bottle" and math.hypot(o.x_m - 1.2, o.y_m - 0.8) < 0.01
    ]
    assert len(placed) == 1


def test_grasp_refuses_too_wide_object_without_moving_the_manipulator():
    wide = StubObject("bottle", 0.0, 1.5, 0.35, 0.12, 0.10, 0.2)
    t = _tree(objects=[wide], d_profile={0: 1e8})
    start = t.world.manipulator.pose
    assert t.run() is Status.FAILURE
    grasp = t.leaf("grasp_short_edge")
    assert grasp.status is Status.FAILURE
    assert "exceeds gripper opening 9.0 cm" in grasp.feedback_message
    assert t.world.manipulator.pose == start
    assert "refused" in t.report["grasp"]


def test_spot_choice_picks_the_vacant_spot():
    t = _tree(d_profile={0: 1e8})
    t.run()
    assert t.leaf("choose_free_spot").status is Status.SUCCESS
    assert t.report["placement"]["spot"] == "B"


def test_spot_choice_picks_the_spot_farther_from_objects_when_both_are_vacant():
    objects = [
        StubObject("bottle", 0.0, 1.5, 0.35, 0.06, 0.06, 0.205),
        StubObject("cup", 1.2, 0.5, 0.3, 0.08, 0.08, 0.09),  # 30 cm from B, 50 cm from A
    ]
    t = _tree(objects=objects, d_profile={0: 1e8})
    assert t.run() is Status.SUCCESS
    assert t.report["placement"]["occupancy"] == {"A": "vacant", "B": "vacant"}
    assert t.report["placement"]["spot"] == "A"


def test_spot_choice_fails_with_reason_when_no_spot_is_vacant():
    objects = [
        StubObject("bottle", 0.0, 1.5, 0.35, 0.06, 0.06, 0.205),
        StubObject("cup", 1.2, 0.05, 0.3, 0.08, 0.08, 0.09),
        StubObject("book", 1.25, 0.8, 0.27, 0.2, 0.15, 0.03),
    ]
    t = _tree(objects=objects, d_profile={0: 1e8})
    assert t.run() is Status.FAILURE
    leaf = t.leaf("choose_free_spot")
    assert leaf.status is Status.FAILURE
    assert leaf.feedback_message == "no vacant placement spot: A (cup at 5 cm), B (book at 5 cm)"


def test_failed_grasp_fails_the_tree_with_the_robots_reason():
    t = _tree(d_profile={0: 1e8}, grasp_failure="gripper jammed")
    assert t.run() is Status.FAILURE
    assert "grasping failed: gripper jammed" in t.leaf("grasp_short_edge").feedback_message
    assert t.status("choose_free_spot") is Status.INVALID


def test_preemption_terminates_the_sweep_and_cancels_its_driver_handle():
    world = StubWorld(paper_lab_scenario(delays=StubDelays(move=50)))
    context = LeafContext(
        drivers=world.drivers(),
        roles={"monitor": "monitor", "manipulator": "manipulator"},
        statistics_in_background=False,
    )
    sweep = SweepViewpoints(name="sweep", context=context)
    sweep.setup_ports(port_remappings={"robot": "/robot", "target": "/target"})
    writer = py_trees.blackboard.Client(name="test")
    for key in ("/robot", "/target"):
        writer.register_key(key, access=py_trees.common.Access.WRITE)
    writer.set("/robot", "monitor")
    writer.set(
        "/target",
        Detection(label="bottle", score=0.9, centre=Vector3(frame_id="map", x_m=0.0, y_m=1.5, z_m=0.35)),
    )
    # Higher-priority branch fails twice, then succeeds: the selector preempts the sweep.
    guard = py_trees.behaviours.StatusQueue(
        name="guard", queue=[Status.FAILURE, Status.FAILURE, Status.SUCCESS], eventually=Status.SUCCESS
    )
    root = py_trees.composites.Selector(name="root", memory=False, children=[guard, sweep])
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(timeout=5.0)
    tree.tick()
    tree.tick()
    assert sweep.status is Status.RUNNING
    move = world.handles[-1]
    assert not move.cancelled
    tree.tick()
    assert sweep.status is Status.INVALID
    assert move.cancelled
    assert sweep.feedback_message == "cancelled during moving to 0 deg"


def test_grasp_base_pose_puts_the_object_on_the_arms_radial_line_within_reach():
    t = _tree(d_profile={0: 1e8})
    for _ in range(200):
        t.tick()
        if t.status("grasp_short_edge") is Status.SUCCESS:
            break
    assert t.status("grasp_short_edge") is Status.SUCCESS
    pose = t.world.manipulator.pose
    dx, dy = 0.0 - pose.x_m, 1.5 - pose.y_m  # the bottle, global frame
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    x_base, y_base = c * dx + s * dy, -s * dx + c * dy
    assert abs(x_base) < 0.005  # on the arm's zero direction (+y of the base)
    assert 0.15 < y_base < 0.6


def test_grasp_out_of_the_arms_reach_is_refused_with_the_reason():
    high = StubObject("bottle", 0.0, 1.5, 1.6, 0.06, 0.06, 0.2)  # 1.3 m above the arm base
    t = _tree(objects=[high], d_profile={0: 1e8})
    start = t.world.manipulator.pose
    assert t.run() is Status.FAILURE
    grasp = t.leaf("grasp_short_edge")
    assert grasp.feedback_message.startswith("grasp refused: unreachable for the amir740 arm:")
    assert t.world.manipulator.pose == start
