"""The router caps each session's queries to each robot (site `zenoh.session_query_rate_hz`,
Zenoh's per-transport `downsampling` on the router's ingress), so no flood, whatever its priority
or queries in flight, makes an agent read more than the cap; Spotter's own clients pace their
queries under it and resend one the router dropped, so the owner loses nothing.
Checked on outcomes (counts), never on timings."""

import threading
import time

import zenoh

from drivers.messages import CommandState
from drivers.zenoh.client import ZenohMonitorClient
from drivers.zenoh.config import client_config
from orchestrator.sites.site import load_site
from tests.zenoh_processes import free_port, start_agent, start_router, write_site

RATE_HZ = 10.0


def _site(tmp_path):
    return write_site(tmp_path, free_port(), f"session_query_rate_hz: {RATE_HZ}\n")


def test_a_flooding_session_reaches_a_robot_no_faster_than_the_routers_cap(tmp_path):
    site = _site(tmp_path)
    z = load_site(site).zenoh
    router = start_router(tmp_path, site)
    try:
        with (
            zenoh.open(client_config(z, connect_timeout_s=10.0)) as robot,
            zenoh.open(client_config(z, connect_timeout_s=10.0)) as flooder,
        ):
            read = []
            key = f"{z.prefix}/monitor/cmd/*"
            queryable = robot.declare_queryable(key, lambda q: read.append(q.key_expr))
            time.sleep(0.5)  # the router learns the queryable
            ended = threading.Semaphore(0)
            sent = 300
            t0 = time.monotonic()
            for _ in range(sent):  # as fast as Python sends, all in flight at once, at a high priority
                flooder.get(
                    f"{z.prefix}/monitor/cmd/detect",
                    zenoh.handlers.Callback(lambda _r: None, ended.release),
                    payload=b"{}",
                    priority=zenoh.Priority.INTERACTIVE_HIGH,
                    timeout=5.0,
                )
            for _ in range(sent):
                assert ended.acquire(timeout=10.0)  # dropped queries end at once, with no reply
            took_s = time.monotonic() - t0
            queryable.undeclare()
        # The cap is a minimum spacing per session: at most one query per 1/RATE_HZ, plus the first.
        assert len(read) <= RATE_HZ * took_s + 2, (len(read), took_s)
        assert len(read) >= 1
    finally:
        router.close()


def test_the_owners_back_to_back_commands_to_one_robot_are_all_accepted_under_the_cap(tmp_path):
    site = _site(tmp_path)
    z = load_site(site).zenoh
    router = start_router(tmp_path, site)
    agent = start_agent(tmp_path, site, "monitor")
    try:
        agent.wait_for("spotter agent: serving")
        with zenoh.open(client_config(z, connect_timeout_s=10.0)) as s:
            owner = ZenohMonitorClient(
                s, prefix=z.prefix, name="monitor", request_timeout_s=5.0, query_rate_hz=RATE_HZ
            )
            owner.connect(20.0)
            goals = [owner.detect("bottle") for _ in range(4)]  # far closer than 1/RATE_HZ
            deadline = time.monotonic() + 20.0
            while not all(g.state().done for g in goals) and time.monotonic() < deadline:
                time.sleep(0.02)
            assert [g.state() for g in goals] == [CommandState.SUCCEEDED] * 4, [
                g.result().reason for g in goals
            ]
            owner.close()
    finally:
        agent.close()
        router.close()
