"""Ownership that another session of the same user cannot forge (issue 22): with access control
on, a second orchestrator session reads the owner's run id, copies its owner token, replays its
run id in claims, commands and cancels; none of it is obeyed, and when the owner is killed the
robot still stops within the claim's lease. Real router, agent and owner processes."""

import signal
import subprocess
import sys
import time

import pytest
import zenoh

from drivers.zenoh.client import PACE_MARGIN
from drivers.zenoh.config import ZenohSettings, client_config
from drivers.zenoh.wire import CancelRequest, ClaimRequest, GoalRequest, RobotState, dump, owner_attachment
from orchestrator.sites.site import load_site
from tests.test_zenoh_roles import AUTH, USERS
from tests.zenoh_processes import REPO, free_port, start_agent, start_router, write_site

OWNER_LEASE_S = 1.0
TARGET = {"frame_id": "map", "x_m": 0.5, "y_m": 0.0, "yaw_rad": 0.0}
OWNER = """
import sys, time, zenoh
from drivers.messages import Pose
from drivers.zenoh.client import ZenohManipulatorClient
from drivers.zenoh.config import client_config
from orchestrator.sites.site import load_site
z = load_site(sys.argv[1]).zenoh
s = zenoh.open(client_config(z, z.auth.orchestrator, connect_timeout_s=10.0))
c = ZenohManipulatorClient(s, prefix=z.prefix, name="manipulator", run_id="ownerrun", request_timeout_s=2.0)
c.connect(20.0)
h = c.move_base(Pose(frame_id="map", x_m=3.0, y_m=0.0, yaw_rad=0.0))
while h.state().value == "PENDING":
    time.sleep(0.01)
print("owner running", h.goal_id, h.state().value, flush=True)
time.sleep(600)
"""


@pytest.fixture
def lab(tmp_path):
    (tmp_path / "users.txt").write_text("".join(f"{u}:{u}-secret\n" for u in USERS))
    for u in USERS:
        (tmp_path / f"{u}.pw").write_text(f"{u}-secret\n")
    site = write_site(tmp_path, free_port(), extra_zenoh=AUTH + f"owner_lease_s: {OWNER_LEASE_S}\n")
    settings = load_site(site).zenoh
    procs = [start_router(tmp_path, site)]
    agent = start_agent(tmp_path, site, "manipulator", extra=("--stub-move-polls", "100000"))
    procs.append(agent)
    owner = None
    try:
        agent.wait_for("spotter agent: serving", timeout_s=30)
        log = (tmp_path / "owner.log").open("w")
        owner = subprocess.Popen(
            [sys.executable, "-c", OWNER, str(site)], cwd=REPO, stdout=log, stderr=subprocess.STDOUT
        )
        deadline = time.monotonic() + 60
        while "owner running" not in (tmp_path / "owner.log").read_text():
            assert owner.poll() is None and time.monotonic() < deadline, (tmp_path / "owner.log").read_text()
            time.sleep(0.05)
        goal_id = (tmp_path / "owner.log").read_text().split("owner running ")[1].split()[0]
        forger = zenoh.open(client_config(settings, settings.auth.orchestrator, connect_timeout_s=5.0))
        yield settings, agent, owner, forger, goal_id
        forger.close()
    finally:
        if owner is not None and owner.poll() is None:
            owner.kill()
            owner.wait(10)
        for p in procs:
            p.close()


def _errors(session, key, payload, attachment=None):
    # Spaced as Spotter's clients space theirs: the router drops a session's queries of one kind
    # to one robot that come closer than 1/session_query_rate_hz, with no reply.
    time.sleep(PACE_MARGIN / ZenohSettings().session_query_rate_hz)
    replies = list(session.get(key, payload=payload, attachment=attachment, timeout=2.0))
    assert replies, f"no reply on {key}"
    return [r.err.payload.to_bytes().decode() if r.err is not None else "OK" for r in replies]


def _active_goals(session, prefix):
    got = []
    sub = session.declare_subscriber(
        f"{prefix}/manipulator/state",
        lambda s: got.append(RobotState.model_validate_json(s.payload.to_bytes())),
    )
    deadline = time.monotonic() + 3
    while not got and time.monotonic() < deadline:
        time.sleep(0.02)
    sub.undeclare()
    assert got, "no state from the manipulator"
    return got[-1].active_goals


def test_a_replayed_run_id_gets_no_claim_no_command_and_no_cancel(lab):
    settings, agent, _, forger, goal_id = lab
    p = settings.prefix
    owners = [str(r.ok.key_expr) for r in forger.liveliness().get(f"{p}/*/owner/*", timeout=1.0) if r.ok]
    assert owners == [f"{p}/manipulator/owner/ownerrun"]  # anyone with the user reads the run id
    secret = "0" * 32
    claim = _errors(forger, f"{p}/manipulator/claim", dump(ClaimRequest(run_id="ownerrun", secret=secret)))
    assert claim == [
        '{"error":"run id ownerrun is bound to another claimant (a replayed run id gets nothing)"}'
    ]
    move = dump(GoalRequest(goal_id="forged1", args={"target": TARGET}, run_id="ownerrun"))
    for attachment in (None, owner_attachment("ownerrun", secret)):
        (err,) = _errors(forger, f"{p}/manipulator/cmd/move_base", move, attachment)
        assert "without the claimant's secret: refused" in err
    cancel = dump(CancelRequest(run_id="ownerrun"))
    (err,) = _errors(
        forger, f"{p}/manipulator/goal/{goal_id}/cancel", cancel, owner_attachment("ownerrun", secret)
    )
    assert "without the claimant's secret: refused" in err
    assert _active_goals(forger, p) == [goal_id]  # the owner's goal runs on
    assert "forged1" not in agent.text()


def test_a_copied_owner_token_neither_keeps_the_robot_moving_nor_lets_it_be_commanded(lab):
    settings, agent, owner, forger, goal_id = lab
    p = settings.prefix
    token = forger.liveliness().declare_token(f"{p}/manipulator/owner/ownerrun")
    try:
        time.sleep(0.3)
        t0 = time.monotonic()
        owner.send_signal(signal.SIGKILL)
        owner.wait(10)
        # The copy hides the token's disappearance; the lease, renewed only with the secret, does not.
        deadline = t0 + OWNER_LEASE_S + 3.0
        while "claim not renewed" not in agent.text():
            assert time.monotonic() < deadline, agent.text()
            time.sleep(0.02)
        print(
            f"robot stopped {time.monotonic() - t0:.2f} s after the owner's SIGKILL (lease {OWNER_LEASE_S} s)"
        )
        assert "owner run ownerrun gone: 1 goal(s) cancelled, robot stopped, claim dropped" in agent.text()
        assert _active_goals(forger, p) == []
        secret = "1" * 32
        move = dump(GoalRequest(goal_id="forged2", args={"target": TARGET}, run_id="ownerrun"))
        (err,) = _errors(forger, f"{p}/manipulator/cmd/move_base", move, owner_attachment("ownerrun", secret))
        assert "is not claimed" in err
        claim = dump(ClaimRequest(run_id="ownerrun", secret=secret))
        (err,) = _errors(forger, f"{p}/manipulator/claim", claim)
        assert "bound to another claimant" in err
    finally:
        token.undeclare()
