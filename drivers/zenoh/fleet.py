"""The orchestrator's side of Zenoh: a client session of the site's router, one driver client per
robot, all claimed for one run."""

from __future__ import annotations

import time
import uuid
from collections.abc import Mapping

import zenoh

from drivers.zenoh.client import (
    RobotUnavailable,
    ZenohManipulatorClient,
    ZenohMonitorClient,
    ZenohRobotClient,
)
from drivers.zenoh.config import ZenohSettings, open_client

CLIENTS = {"monitor": ZenohMonitorClient, "manipulator": ZenohManipulatorClient}


class RouterUnavailable(RobotUnavailable):
    """No Zenoh router answered at the site's locator."""


class ZenohFleet:
    """Connect to the router, make a client per robot, wait (bounded) for every robot and claim it.

    Use as a context manager so the session is always closed (and the claims dropped).

    Args:
        settings: the site's Zenoh settings.
        roles: robot name -> role.
        command_timeouts_s: per-command result deadlines, seconds.
        run_id: this run's id, in the owner tokens and every command (default: a new one).
        router_timeout_s: how long to wait for the router, seconds.

    Raises:
        RouterUnavailable: no router answered at the site's locator in time.
    """

    def __init__(
        self,
        settings: ZenohSettings,
        roles: Mapping[str, str],
        command_timeouts_s: Mapping[str, float] | None = None,
        run_id: str | None = None,
        router_timeout_s: float = 15.0,
    ) -> None:
        self.settings = settings
        self.run_id = run_id or uuid.uuid4().hex[:12]
        creds = settings.auth.orchestrator if settings.auth else None
        session = open_client(settings, creds, timeout_s=router_timeout_s)
        if session is None:
            raise RouterUnavailable(
                f"no Zenoh router at {settings.router} within {router_timeout_s:g} s "
                "(start one with `spotter router --site SITE`)"
            )
        self.session: zenoh.Session = session
        self.clients: dict[str, ZenohRobotClient] = {
            name: CLIENTS[role](
                self.session,
                prefix=settings.prefix,
                name=name,
                request_timeout_s=settings.request_timeout_s,
                command_timeouts_s=dict(command_timeouts_s or {}),
                run_id=self.run_id,
            )
            for name, role in roles.items()
        }

    def __enter__(self) -> ZenohFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def connect(self, timeout_s: float) -> None:
        """Wait for every robot's agent, then claim every robot for this run.

        Raises:
            ClaimRefused: a robot owned by another run, or served by two agents.
            RobotUnavailable: naming the first robot that did not appear.
        """
        deadline = time.monotonic() + timeout_s
        for client in self.clients.values():
            client.connect(max(0.5, deadline - time.monotonic()))

    def health(self) -> str:
        """'' while every robot is present, else why not (names the robot)."""
        return "; ".join(c.lost_reason for c in self.clients.values() if c.lost_reason)

    def close(self) -> None:
        for c in self.clients.values():
            c.close()
        self.session.close()
