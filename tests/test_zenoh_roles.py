"""Access control by role, probed with real processes over real Zenoh: a router with access
control, stub agents for both robots, and a client session per role in this process."""

import json
import subprocess
import sys
import time

import pytest
import zenoh

from drivers.messages import CommandState
from drivers.zenoh.client import ZenohMonitorClient
from drivers.zenoh.config import Credentials, client_config
from drivers.zenoh.wire import GoalRequest, dump
from orchestrator.sites.site import load_site
from tests.zenoh_processes import (
    ACL_USERS,
    REPO,
    acl_zenoh_block,
    free_port,
    start_agent,
    start_router,
    write_acl_site,
    write_site,
)

# test_zenoh_forgery.py reads these two.
USERS = ACL_USERS
AUTH = acl_zenoh_block()


def auth_site(tmp_path, port):
    return write_acl_site(tmp_path, port)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """Router with access control and both stub agents, as processes; the site's settings."""
    tmp = tmp_path_factory.mktemp("roles")
    site = auth_site(tmp, free_port())
    settings = load_site(site).zenoh
    procs = [start_router(tmp, site)]
    try:
        # The monitor's credentials try to hide the manipulator's agent before it starts.
        with session_as(settings, settings.auth.robots["monitor"]) as forger:
            fake = forger.liveliness().declare_token(f"{settings.prefix}/manipulator/alive")
            procs += [start_agent(tmp, site, "monitor"), start_agent(tmp, site, "manipulator")]
            for p in procs[1:]:
                p.wait_for("spotter agent: serving", timeout_s=30)
            yield settings, procs
            fake.undeclare()
    finally:
        for p in procs:
            p.close()


def session_as(settings, creds):
    return zenoh.open(client_config(settings, creds, connect_timeout_s=5.0))


def _collect(session, key, seconds):
    got = []
    sub = session.declare_subscriber(key, lambda s: got.append(s.payload.to_bytes()))
    time.sleep(seconds)
    sub.undeclare()
    return got


def _replies(session, key, payload=b"", timeout_s=1.0):
    return list(session.get(key, payload=payload, timeout=timeout_s))


def test_only_the_orchestrator_role_commands_and_it_is_obeyed(lab):
    settings, _ = lab
    p = settings.prefix
    with session_as(settings, settings.auth.orchestrator) as orch:
        client = ZenohMonitorClient(orch, prefix=p, name="monitor", request_timeout_s=1.0)
        client.connect(10.0)
        handle = client.detect("bottle")
        deadline = time.monotonic() + 5
        while not handle.state().done and time.monotonic() < deadline:
            time.sleep(0.01)
        assert handle.state() is CommandState.SUCCEEDED
        client.close()
    stop = dump(GoalRequest(goal_id="probe1"))
    for user in ("monitor", "manipulator", "viewer", "world"):
        creds = settings.auth.robots.get(user) or settings.auth.viewers.get(user) or settings.auth.world
        with session_as(settings, creds) as other:
            for robot in ("monitor", "manipulator"):
                assert _replies(other, f"{p}/{robot}/cmd/stop", stop) == [], (user, robot)
                assert _replies(other, f"{p}/{robot}/claim", b'{"run_id": "x"}') == [], (user, robot)


def test_a_robot_cannot_forge_another_robots_state_or_results(lab):
    settings, _ = lab
    p = settings.prefix
    forged = json.dumps({"forged": True}).encode()
    with session_as(settings, settings.auth.orchestrator) as orch:
        seen_state, seen_result = [], []
        subs = [
            orch.declare_subscriber(
                f"{p}/manipulator/state", lambda s: seen_state.append(s.payload.to_bytes())
            ),
            orch.declare_subscriber(
                f"{p}/manipulator/goal/*/result", lambda s: seen_result.append(s.payload.to_bytes())
            ),
        ]
        with session_as(settings, settings.auth.robots["monitor"]) as monitor:
            for _ in range(20):
                monitor.put(f"{p}/manipulator/state", forged)
                monitor.put(f"{p}/manipulator/goal/g1/result", forged)
                time.sleep(0.02)
            time.sleep(0.3)
        for s in subs:
            s.undeclare()
    assert seen_state, "the manipulator's own state must still arrive"
    assert forged not in seen_state and seen_result == []


def test_a_robot_cannot_fake_another_robots_liveliness(lab):
    settings, _ = lab
    # The fixture's forged token (monitor's credentials) was declared before the manipulator
    # agent started; the agent still started, so the token never reached the router's tables.
    with session_as(settings, settings.auth.viewers["viewer"]) as viewer:
        alive = list(viewer.liveliness().get(f"{settings.prefix}/*/alive", timeout=1.0))
    keys = sorted(str(r.ok.key_expr) for r in alive if r.ok is not None)
    assert keys == [f"{settings.prefix}/manipulator/alive", f"{settings.prefix}/monitor/alive"]


def test_the_viewer_reads_state_and_info_but_writes_nothing(lab):
    settings, _ = lab
    p = settings.prefix
    with session_as(settings, settings.auth.viewers["viewer"]) as viewer:
        states = _collect(viewer, f"{p}/*/state", 0.5)
        robots = {json.loads(s)["robot"] for s in states}
        assert robots == {"monitor", "manipulator"}
        info = _replies(viewer, f"{p}/monitor/info")
        assert len(info) == 1 and info[0].ok is not None
        with session_as(settings, settings.auth.orchestrator) as orch:
            seen = []
            sub = orch.declare_subscriber(f"{p}/monitor/state", lambda s: seen.append(s.payload.to_bytes()))
            for _ in range(10):
                viewer.put(f"{p}/monitor/state", b'{"viewer": 1}')
                time.sleep(0.02)
            time.sleep(0.3)
            sub.undeclare()
        assert seen and b'{"viewer": 1}' not in seen


def test_a_client_without_valid_credentials_is_refused(lab):
    settings, _ = lab
    for creds in (
        None,
        Credentials(user="intruder", password_file=settings.auth.dictionary_file.parent / "intruder.pw"),
    ):
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(client_config(settings, creds, connect_timeout_s=1.0))


def test_access_control_without_auth_is_refused_with_exit_2_naming_the_key(tmp_path):
    site = write_site(tmp_path, free_port(), extra_zenoh="access_control: true\n")
    for command in (["router"], ["validate", str(REPO / "trees" / "paper_original.xml")]):
        proc = subprocess.run(
            [sys.executable, "-m", "orchestrator.cli", *command, "--site", str(site)],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2, proc.stderr
        assert "zenoh" in proc.stderr and "access_control: true needs an auth section" in proc.stderr
        assert "Traceback" not in proc.stderr


def test_run_sim_works_on_a_site_with_auth_and_access_control(tmp_path):
    """The per-run router enforces the site's roles; the world and each agent use their own users."""
    site = auth_site(tmp_path, free_port())
    record = tmp_path / "rec"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.cli",
            "run",
            str(REPO / "trees" / "cooperative_pick_place.xml"),
            "--sim",
            "--site",
            str(site),
            "--quiet",
            "--record",
            str(record),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((record / "report.json").read_text())
    assert report["verified"] is True
    assert "access control on" in (record / "sim-router.log").read_text()
