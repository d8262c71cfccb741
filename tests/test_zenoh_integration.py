"""Agents and orchestrator as separate processes over real Zenoh on loopback."""

import contextlib
import json
import shutil
import signal
import subprocess
import time

import pytest
import zenoh

from drivers.messages import CommandState
from drivers.zenoh.client import ZenohMonitorClient
from drivers.zenoh.config import ZenohSettings, client_config, router_config
from drivers.zenoh.wire import GoalRequest, dump
from tests.zenoh_processes import (
    REPO,
    START_TIMEOUT_S,
    Proc,
    free_port,
    prefix_of,
    start_agent,
    start_router,
    write_site,
)

PAPER_TREE = str(REPO / "trees" / "paper_original.xml")


@pytest.fixture
def procs():
    started: list[Proc] = []
    yield started
    for p in started:
        p.close()


def _orchestrator(tmp_path, site, procs, *extra):
    p = Proc(
        [
            "run",
            PAPER_TREE,
            "--site",
            str(site),
            "--record",
            str(tmp_path / "rec"),
            "--rate",
            "50",
            "--quiet",
            *extra,
        ],
        tmp_path / "orchestrator.log",
    )
    procs.append(p)
    return p


def _report(tmp_path):
    return json.loads((tmp_path / "rec" / "report.json").read_text())


def _ended_at(tmp_path) -> float:
    """Wall time (s) of the run's end event: when the run was failed, before figures and exit."""
    lines = (tmp_path / "rec" / "events.jsonl").read_text().splitlines()
    return next(e["t"] for e in map(json.loads, reversed(lines)) if e.get("type") == "end")


def _wait_for_event(tmp_path, node_suffix, status, timeout_s=20.0):
    path = tmp_path / "rec" / "events.jsonl"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            for line in path.read_text().splitlines():
                e = json.loads(line)
                if e.get("type") == "status" and e["node"].endswith(node_suffix) and e["status"] == status:
                    return
        time.sleep(0.02)
    raise AssertionError(f"{node_suffix} never {status}")


def test_paper_tree_runs_end_to_end_over_zenoh(tmp_path, procs):
    site = write_site(tmp_path, free_port())
    procs.append(start_router(tmp_path, site))
    procs.append(start_agent(tmp_path, site, "monitor", "manipulator"))
    orch = _orchestrator(tmp_path, site, procs)
    assert orch.wait(60) == 0, orch.text()
    report = _report(tmp_path)
    assert report["mode"] == "zenoh"
    assert report["verified"] is True and report["placement"]["spot"] == "B"
    assert report["chosen_viewpoint"]["alpha_deg"] == 70.0


def test_killed_agent_fails_the_run_naming_the_robot_in_under_2_s_and_stops_the_other(tmp_path, procs):
    site = write_site(tmp_path, free_port())
    procs.append(start_router(tmp_path, site))
    monitor = start_agent(tmp_path, site, "monitor", extra=("--stub-move-polls", "50"))
    manipulator = start_agent(tmp_path, site, "manipulator")
    procs += [monitor, manipulator]
    orch = _orchestrator(tmp_path, site, procs)
    _wait_for_event(tmp_path, "sweep_viewpoints", "RUNNING")
    t0 = time.time()
    monitor.kill(signal.SIGKILL)
    assert orch.wait(20) == 1
    elapsed = _ended_at(tmp_path) - t0
    print(f"killed agent -> run ended in {elapsed:.3f} s")
    assert elapsed < 2.0
    assert "robot 'monitor' disappeared" in _report(tmp_path)["failure_reason"]
    manipulator.wait_for("stop accepted", timeout_s=5)


def test_frozen_agent_is_detected_after_the_lease(tmp_path, procs):
    site = write_site(tmp_path, free_port())
    procs.append(start_router(tmp_path, site))
    monitor = start_agent(tmp_path, site, "monitor", extra=("--stub-move-polls", "50"))
    procs += [monitor, start_agent(tmp_path, site, "manipulator")]
    orch = _orchestrator(tmp_path, site, procs)
    _wait_for_event(tmp_path, "sweep_viewpoints", "RUNNING")
    t0 = time.time()
    monitor.kill(signal.SIGSTOP)
    assert orch.wait(20) == 1
    elapsed = _ended_at(tmp_path) - t0
    print(f"frozen agent -> run ended in {elapsed:.3f} s")
    assert elapsed < 1.0 + 3.0  # lease 1 s, plus the router's lease check period
    assert "robot 'monitor'" in _report(tmp_path)["failure_reason"]
    monitor.kill(signal.SIGCONT)


def test_timed_out_command_fails_its_leaf_with_a_reason(tmp_path, procs):
    site = write_site(tmp_path, free_port(), extra="command_timeouts_s: {move_base: 0.5}\n")
    procs.append(start_router(tmp_path, site))
    procs.append(
        start_agent(tmp_path, site, "monitor", "manipulator", extra=("--stub-move-polls", "1000000"))
    )
    orch = _orchestrator(tmp_path, site, procs)
    assert orch.wait(30) == 1
    reason = _report(tmp_path)["failure_reason"]
    assert (
        "sweep_viewpoints: moving to 0 deg failed: robot 'monitor' did not finish 'move_base' within 0.5 s"
        in reason
    )


@contextlib.contextmanager
def _router_with_monitor(tmp_path, procs, *agent_args):
    """This test process as the router (the orchestrator's role), a monitor agent as a process."""
    port = free_port()
    site = write_site(tmp_path, port)
    settings = ZenohSettings(router=f"tcp/127.0.0.1:{port}", request_timeout_s=1.0, prefix=prefix_of(site))
    with zenoh.open(router_config(settings)) as session:
        agent = start_agent(tmp_path, site, "monitor", extra=agent_args)
        procs.append(agent)
        client = ZenohMonitorClient(session, prefix=settings.prefix, name="monitor", request_timeout_s=1.0)
        try:
            client.connect(START_TIMEOUT_S)
            yield session, client, agent, settings.prefix
        finally:
            client.close()


@pytest.fixture
def router_and_monitor(tmp_path, procs):
    with _router_with_monitor(tmp_path, procs) as parts:
        yield parts


def _ask(session, key, payload):
    replies = list(session.get(key, payload=payload, timeout=2.0))
    assert len(replies) == 1, f"expected one reply on {key}"
    r = replies[0]
    return (
        (True, r.ok.payload.to_bytes().decode())
        if r.ok is not None
        else (False, r.err.payload.to_bytes().decode())
    )


def _await(handle, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while not handle.state().done and time.monotonic() < deadline:
        time.sleep(0.01)
    return handle.state()


def test_malformed_payload_gets_an_error_reply_naming_the_problem(router_and_monitor):
    session, client, agent, prefix = router_and_monitor
    ok, text = _ask(session, f"{prefix}/monitor/cmd/detect", b"{not json")
    assert not ok and "cmd/detect" in text and "Invalid JSON" in text
    ok, text = _ask(
        session,
        f"{prefix}/monitor/cmd/collect_shape_samples",
        dump(GoalRequest(goal_id="g1", args={"label": "bottle", "n": "many"}, run_id=client.run_id)),
    )
    assert not ok and "collect_shape_samples: args.n: Input should be a valid integer" in text
    assert _await(client.detect("bottle")) is CommandState.SUCCEEDED  # still serving


def test_unknown_command_gets_an_error_reply_and_the_agent_stays_up(router_and_monitor):
    session, client, agent, prefix = router_and_monitor
    ok, text = _ask(session, f"{prefix}/monitor/cmd/fly", dump(GoalRequest(goal_id="g2")))
    assert not ok and "unknown command 'fly' for monitor 'monitor'" in text
    ok, text = _ask(session, f"{prefix}/monitor/cmd/grasp", dump(GoalRequest(goal_id="g3")))
    assert not ok and "unknown command 'grasp'" in text  # a monitor has no gripper
    handle = client.collect_shape_samples("bottle", 50)
    assert _await(handle) is CommandState.SUCCEEDED
    assert len(handle.result().value.samples_m) == 50


def test_cancel_on_the_client_cancels_the_goal_on_the_robot(tmp_path, procs):
    with _router_with_monitor(tmp_path, procs, "--stub-move-polls", "100000") as (session, client, agent, _):
        handle = client.move_base(client.robot_pose())
        deadline = time.monotonic() + 5
        while handle.state() is CommandState.PENDING and time.monotonic() < deadline:
            time.sleep(0.01)
        assert handle.state() is CommandState.RUNNING
        handle.cancel()
        assert handle.state() is CommandState.CANCELLED
        agent.wait_for(f"goal {handle.goal_id} CANCELLED", timeout_s=5)


def _make_certificates(folder):
    """A throwaway CA and a server certificate for 127.0.0.1, made with the openssl CLI."""

    def ssl(*args):
        subprocess.run(["openssl", *args], cwd=folder, check=True, capture_output=True, timeout=60)

    ssl(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        "ca.key",
        "-out",
        "ca.pem",
        "-days",
        "2",
        "-subj",
        "/CN=spotter-test-ca",
    )
    ssl(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        "server.key",
        "-out",
        "server.csr",
        "-subj",
        "/CN=localhost",
    )
    (folder / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n")
    ssl(
        "x509",
        "-req",
        "-in",
        "server.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-out",
        "server.pem",
        "-days",
        "2",
        "-extfile",
        "ext.cnf",
    )


@pytest.mark.skipif(
    shutil.which("openssl") is None, reason="needs the openssl command to make test certificates"
)
def test_paper_tree_runs_over_tls_and_a_plain_tcp_client_is_refused(tmp_path, procs):
    _make_certificates(tmp_path)
    port = free_port()
    tls = """\
        tls:
          root_ca_certificate: ca.pem
          listen_certificate: server.pem
          listen_private_key: server.key
        """
    site = write_site(tmp_path, port, extra_zenoh=tls)
    procs.append(start_router(tmp_path, site))
    procs.append(start_agent(tmp_path, site, "monitor", "manipulator"))
    orch = _orchestrator(tmp_path, site, procs)
    _wait_for_event(tmp_path, "detect_target", "SUCCESS")
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        zenoh.open(client_config(ZenohSettings(router=f"tcp/127.0.0.1:{port}"), connect_timeout_s=1.0))
    assert orch.wait(60) == 0, orch.text()
    assert _report(tmp_path)["verified"] is True
