"""The stub agent honours cancel: a cancelled goal ends CANCELLED, a finished one says how it ended."""

import json
import time

import pytest
import zenoh

from drivers.messages import CommandState
from drivers.zenoh.client import ZenohMonitorClient
from drivers.zenoh.config import ZenohSettings, router_config
from tests.zenoh_processes import START_TIMEOUT_S, Proc, free_port, prefix_of, start_agent, write_site


@pytest.fixture
def procs():
    started: list[Proc] = []
    yield started
    for p in started:
        p.close()


def _monitor(tmp_path, procs, site, *agent_args):
    procs.append(start_agent(tmp_path, site, "monitor", extra=agent_args))


def _ask(session, key, payload=None, attachment=None):
    (reply,) = list(session.get(key, payload=payload, attachment=attachment, timeout=2.0))
    return (reply.ok or reply.err).payload.to_bytes(), reply.ok is not None


def _until(pred, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while not pred() and time.monotonic() < deadline:
        time.sleep(0.01)
    return pred()


def test_a_cancelled_goal_ends_cancelled_on_the_robot_and_a_finished_one_is_not_cancelled(tmp_path, procs):
    port = free_port()
    site = write_site(tmp_path, port)
    settings = ZenohSettings(router=f"tcp/127.0.0.1:{port}", prefix=prefix_of(site))
    with zenoh.open(router_config(settings)) as session:
        _monitor(tmp_path, procs, site, "--stub-move-polls", "500")  # about 10 s at 50 polls a second
        client = ZenohMonitorClient(session, prefix=settings.prefix, name="monitor", request_timeout_s=1.0)
        try:
            client.connect(START_TIMEOUT_S)
            long = client.move_base(client.robot_pose())
            assert _until(lambda: long.state() is CommandState.RUNNING)
            long.cancel()
            key = f"{settings.prefix}/monitor/goal/{long.goal_id}/result"

            def agent_state():
                payload, ok = _ask(session, key)
                return json.loads(payload)["state"] if ok else None

            assert _until(lambda: agent_state() == "CANCELLED"), agent_state()

            quick = client.detect("bottle")
            assert _until(lambda: quick.state().done) and quick.state() is CommandState.SUCCEEDED
            payload, ok = _ask(
                session,
                f"{settings.prefix}/monitor/goal/{quick.goal_id}/cancel",
                json.dumps({"run_id": client.run_id}),
                attachment=client._attachment,  # the owner's run id and secret, as its own cancels carry
            )
            assert not ok and f"goal '{quick.goal_id}' already ended SUCCEEDED" in payload.decode()
        finally:
            client.close()
