"""The robot-side agent process: serve robots' drivers on Zenoh until SIGINT, SIGTERM or SIGHUP
(or, when started by another Spotter process, until that parent dies); and the site's router.

The drivers come from the caller (``drivers.agent.hardware`` on a robot, ``sim_stubs.agent_drivers``
in the simulation), so this module knows no site file and no simulation.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable
from contextlib import ExitStack

import zenoh

from drivers.user_files import UserError
from drivers.zenoh.agent import AlreadyServed, RobotAgent, check_unserved
from drivers.zenoh.config import Credentials, ZenohSettings, open_client, router_config

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PARENT_ENV = "SPOTTER_PARENT_PID"  # set by sim_launch: its children exit when it dies


def until_signalled() -> threading.Event:
    """An event set by any stop signal, or when the Spotter process that started us is gone.

    Watching the parent is what leaves no orphans after a SIGKILL of `spotter run --sim`: the
    children cannot be told, so they notice they were re-parented.
    """
    done = threading.Event()
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: done.set())
    parent = os.environ.get(PARENT_ENV)
    if parent and parent.isdigit():

        def watch() -> None:
            while not done.wait(0.2):
                if os.getppid() != int(parent):
                    print("spotter: the process that started me is gone: stopping", flush=True)
                    done.set()

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return done


def open_session(
    z: ZenohSettings, creds: Credentials | None, done: threading.Event, who: str
) -> zenoh.Session | None:
    """A client session of the router, waiting for it as long as needed but never deaf to signals."""
    return open_client(
        z,
        creds,
        interrupted=done.is_set,
        on_wait=lambda: print(f"{who}: waiting for the Zenoh router at {z.router}", flush=True),
    )


def serve_router(z: ZenohSettings, *, site_name: str, site_path: str, robots: Iterable[str] = ()) -> int:
    """The site's standing Zenoh router: agents, orchestrators and viewers connect to it; each
    session's queries to each of ``robots`` are capped (``zenoh.session_query_rate_hz``)."""
    done = until_signalled()
    try:
        session = zenoh.open(router_config(z, robots))
    except zenoh.ZError as exc:
        raise UserError(site_path, "zenoh.router", f"cannot listen on {z.router}: {exc}") from None
    with session:
        access = "access control on" if z.access_control else "no access control"
        print(
            f"spotter router: serving site {site_name} on {z.router} (prefix {z.prefix}, {access})",
            flush=True,
        )
        done.wait()
    print("spotter router: stopped", flush=True)
    return 0


DriversBefore = Callable[[ExitStack], dict[str, object]]
DriversWithSessions = Callable[[dict[str, zenoh.Session], ExitStack], dict[str, object]]


def serve_agents(
    z: ZenohSettings,
    *,
    site_path: str,
    roles: dict[str, str],
    drivers_before: DriversBefore | None = None,
    drivers_with_sessions: DriversWithSessions | None = None,
    faults: dict[str, float] | None = None,
    world: str = "hardware",
    seed: int = 0,
) -> int:
    """Robot agents for the robots in ``roles`` (name -> role).

    Hardware and stubs are built by ``drivers_before``, before any session, so their errors show
    at once rather than after the router appears; the simulation's need the sessions first and
    come from ``drivers_with_sessions``.
    """
    if (drivers_before is None) == (drivers_with_sessions is None):
        raise ValueError("give exactly one of drivers_before and drivers_with_sessions")
    robots = list(roles)
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s %(message)s")
    done = until_signalled()
    with ExitStack() as cleanup:
        drivers = drivers_before(cleanup) if drivers_before is not None else None
        # One session per robot, each with that robot's credentials: access control then
        # confines every robot to its own key space even when one process serves several.
        sessions: dict[str, zenoh.Session] = {}
        for n in robots:
            session = open_session(z, z.auth.robots[n] if z.auth else None, done, "spotter agent")
            if session is None:
                return 0
            sessions[n] = cleanup.enter_context(session)
            try:
                check_unserved(sessions[n], z.prefix, n)
            except AlreadyServed as exc:
                raise UserError(site_path, f"robots.{n}", str(exc)) from None
        if drivers is None:
            drivers = drivers_with_sessions(sessions, cleanup)
        stepped_down: list[str] = []

        def step_down(reason: str) -> None:
            # A newer agent serves this robot (this process was frozen and replaced): say so, and
            # exit once no robot is left to serve.
            print(f"spotter agent: {reason}", flush=True)
            stepped_down.append(reason)
            if len(stepped_down) == len(robots):
                done.set()

        agents = [
            RobotAgent(
                sessions[n],
                prefix=z.prefix,
                name=n,
                role=roles[n],
                driver=drivers[n],
                state_rate_hz=z.state_rate_hz,
                owner_lease_s=z.owner_lease_s,
                faults=faults or {},
                on_step_down=step_down,
            )
            for n in robots
        ]
        for agent in agents:
            agent.start()
            cleanup.callback(agent.close)
        for n in robots:  # the monitor's latest frame for `spotter view` (JPEG, throttled)
            if roles[n] == "monitor" and hasattr(drivers[n], "camera") and hasattr(drivers[n], "detector"):
                from drivers.agent.camera_stream import CameraStream

                cleanup.callback(CameraStream(sessions[n], z.prefix, n, drivers[n]).close)
        print(
            f"spotter agent: serving {', '.join(robots)} ({world}, seed {seed}) via {z.router}",
            flush=True,
        )
        done.wait()
        print("spotter agent: stopping (goals cancelled, robots stopped)", flush=True)
    if stepped_down and len(stepped_down) == len(robots):
        print("spotter agent: stopped (stepped down: a newer agent serves every robot)", flush=True)
        return 1
    print("spotter agent: stopped", flush=True)
    return 0
