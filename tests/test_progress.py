"""Structured progress: on the wire, from the agent to the client, and in events.jsonl."""

import json
import time

import pytest
import zenoh

from drivers.messages import CommandState, Progress
from drivers.zenoh.client import ZenohMonitorClient
from drivers.zenoh.config import ZenohSettings, router_config
from drivers.zenoh.wire import GoalFeedback, dump, parse
from orchestrator.runs.runner import run_tree
from orchestrator.sites.site import load_site
from sim_stubs.stub.world import StubDelays, StubWorld, paper_lab_scenario
from tests.stub_tree import PAPER_TREE, SIM_LAB
from tests.zenoh_processes import START_TIMEOUT_S, Proc, free_port, prefix_of, start_agent, write_site


def test_progress_fraction_is_done_over_total_clipped_to_one():
    assert Progress.of(420, 1000, "frames").fraction == pytest.approx(0.42)
    assert Progress.of(1.5, 1.0, "m").fraction == 1.0
    assert Progress.of(0.3, 1.2, "m").remaining == pytest.approx(0.9)


def test_feedback_with_progress_round_trips_and_feedback_without_it_still_parses():
    fb = GoalFeedback(
        goal_id="g", text="420/1000 samples", stamp_s=1.0, progress=Progress.of(420, 1000, "frames")
    )
    back = parse(GoalFeedback, dump(fb), "feedback")
    assert back.progress == fb.progress
    legacy = parse(GoalFeedback, b'{"goal_id": "g", "text": "moving", "stamp_s": 2.0}', "feedback")
    assert legacy.progress is None


@pytest.fixture
def procs():
    started: list[Proc] = []
    yield started
    for p in started:
        p.close()


def test_client_sees_the_agents_progress_move_while_a_goal_runs(tmp_path, procs):
    port = free_port()
    site = write_site(tmp_path, port)
    settings = ZenohSettings(router=f"tcp/127.0.0.1:{port}", prefix=prefix_of(site))
    with zenoh.open(router_config(settings)) as session:
        # 100 polls at the agent's 50 Hz: the stub move takes about 2 s.
        procs.append(start_agent(tmp_path, site, "monitor", extra=("--stub-move-polls", "100")))
        client = ZenohMonitorClient(session, prefix=settings.prefix, name="monitor", request_timeout_s=1.0)
        try:
            client.connect(START_TIMEOUT_S)
            handle = client.move_base(client.robot_pose())
            fractions = []
            deadline = time.monotonic() + 10.0
            while not handle.state().done and time.monotonic() < deadline:
                p = handle.progress()
                if p is not None:
                    assert p.unit == "polls" and p.total == 100
                    fractions.append(p.fraction)
                time.sleep(0.05)
            assert handle.state() is CommandState.SUCCEEDED
        finally:
            client.close()
    assert fractions == sorted(fractions) and len(set(fractions)) >= 5, fractions
    assert 0.0 < fractions[0] < 0.5 and fractions[-1] > 0.8


def test_events_record_running_leaves_progress_at_most_twice_a_second(tmp_path):
    world = StubWorld(paper_lab_scenario(delays=StubDelays(move=25, sample=25)))
    run_tree(
        PAPER_TREE,
        site=load_site(SIM_LAB),
        drivers=world.drivers(),
        record_dir=tmp_path / "rec",
        rate_hz=100,
    )
    events = [json.loads(line) for line in (tmp_path / "rec" / "events.jsonl").read_text().splitlines()]
    feedback = [e for e in events if e["type"] == "feedback"]
    sweep = [e for e in feedback if e["node"].endswith("sweep_viewpoints")]
    assert len(sweep) >= 4
    assert all(b["t"] - a["t"] >= 0.5 for a, b in zip(sweep, sweep[1:]))
    assert any(e["progress"] and e["progress"]["unit"] == "polls" for e in sweep)
    assert all(set(e) >= {"t", "tick", "node", "feedback", "progress"} for e in feedback)
