"""One owner per robot: claims, refusals naming the owner, duplicate agents, and the claim
dropped when the owner goes. Real agent processes and a router process on loopback."""

import time

import pytest
import zenoh

from drivers.messages import CommandState
from drivers.zenoh.agent import RobotAgent
from drivers.zenoh.client import ClaimRefused, ZenohMonitorClient
from drivers.zenoh.config import client_config
from drivers.zenoh.wire import GoalRequest, dump
from orchestrator.sites.site import load_site
from sim_stubs.stub.world import StubWorld, paper_lab_scenario
from tests.zenoh_processes import (
    REPO,
    START_TIMEOUT_S,
    Proc,
    free_port,
    start_agent,
    start_router,
    write_site,
)


@pytest.fixture
def lab(tmp_path):
    site = write_site(tmp_path, free_port())
    procs = [start_router(tmp_path, site)]
    yield tmp_path, site, load_site(site).zenoh, procs
    for p in procs:
        p.close()


def _client(session, settings, run_id):
    return ZenohMonitorClient(
        session, prefix=settings.prefix, name="monitor", request_timeout_s=1.0, run_id=run_id
    )


def _session(settings):
    return zenoh.open(client_config(settings, connect_timeout_s=5.0))


def test_a_second_agent_for_a_served_robot_exits_2_naming_it(lab):
    tmp, site, _, procs = lab
    first = start_agent(tmp, site, "monitor")
    procs.append(first)
    first.wait_for("spotter agent: serving")
    second = Proc(["agent", "monitor", "--site", str(site), "--stub"], tmp / "second.log")
    procs.append(second)
    assert second.wait(30) == 2
    assert "robot 'monitor' is already served by another agent" in second.text()
    assert "Traceback" not in second.text()


def test_a_robot_owned_by_a_run_refuses_another_run_naming_the_owner(lab):
    tmp, site, settings, procs = lab
    agent = start_agent(tmp, site, "monitor")
    procs.append(agent)
    with _session(settings) as a, _session(settings) as b:
        owner = _client(a, settings, "runA")
        owner.connect(START_TIMEOUT_S)
        intruder = _client(b, settings, "runB")
        with pytest.raises(ClaimRefused, match="robot 'monitor' is owned by run runA"):
            intruder.connect(5.0)
        # Even a raw command naming itself is refused with the owner's name.
        request = dump(GoalRequest(goal_id="x1", args={"label": "bottle"}, run_id="runB"))
        (reply,) = list(b.get(f"{settings.prefix}/monitor/cmd/detect", payload=request, timeout=2.0))
        assert (
            reply.err is not None
            and "owned by run runA; refused 'detect' from run runB" in reply.err.payload.to_bytes().decode()
        )
        handle = owner.detect("bottle")
        deadline = time.monotonic() + 5
        while not handle.state().done and time.monotonic() < deadline:
            time.sleep(0.01)
        assert handle.state() is CommandState.SUCCEEDED
        intruder.close()
        owner.close()  # the owner goes: its token disappears, the claim is dropped
        agent.wait_for("owner run runA gone", timeout_s=5)
        again = _client(b, settings, "runC")
        again.connect(5.0)  # now free for another run
        again.close()


def test_an_agent_that_finds_a_newer_agent_for_its_robot_steps_down_saying_so(lab):
    tmp, site, settings, procs = lab
    old = start_agent(tmp, site, "monitor")
    procs.append(old)
    old.wait_for("spotter agent: serving")
    # A second agent for the monitor that skipped the start-up check (as one started while the
    # first was frozen past its lease does): a real agent on a real session in this process.
    world = StubWorld(paper_lab_scenario())
    with _session(settings) as session:
        newer = RobotAgent(
            session, prefix=settings.prefix, name="monitor", role="monitor", driver=world.monitor
        )
        newer.start()
        try:
            assert old.wait(20) == 1, old.text()
            assert f"served by a newer agent {newer.agent_id}" in old.text()
            assert "stepping down" in old.text() and "Traceback" not in old.text()
            assert newer.stepped_down == ""
            with _session(settings) as s2:
                client = _client(s2, settings, "runA")
                client.reach(10.0)
                assert client.claim(5.0).agent_id == newer.agent_id  # one agent answered
                client.close()
        finally:
            newer.close()


def test_a_run_claims_only_the_robots_its_tree_names(tmp_path):
    from orchestrator.loading.tree_loader import load_run_tree
    from orchestrator.runs.worlds import robots_used

    tree = tmp_path / "detect_only.xml"
    tree.write_text(
        '<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
        '<DetectTarget name="detect" robot="monitor" label="bottle" min_score="0.5" target="{target}"/>'
        "</BehaviorTree></root>"
    )
    site = load_site(REPO / "sites" / "sim_lab.yaml")
    assert robots_used(load_run_tree(tree, site), site) == {"monitor": "monitor"}
    paper = load_run_tree(REPO / "trees" / "paper_original.xml", site)
    assert robots_used(paper, site) == {"monitor": "monitor", "manipulator": "manipulator"}


def test_a_run_with_no_router_exits_2_naming_the_locator_and_writes_its_record(tmp_path):
    site = write_site(tmp_path, free_port())  # nobody listens there
    record = tmp_path / "rec"
    orch = Proc(
        [
            "run",
            str(REPO / "trees" / "paper_original.xml"),
            "--site",
            str(site),
            "--quiet",
            "--record",
            str(record),
            "--connect-timeout",
            "1",
        ],
        tmp_path / "orchestrator.log",
    )
    try:
        assert orch.wait(30) == 2, orch.text()
        assert "no Zenoh router at tcp/127.0.0.1:" in orch.text() and "spotter router" in orch.text()
        assert "Traceback" not in orch.text()
        assert "no Zenoh router" in (record / "report.json").read_text()
    finally:
        orch.close()
