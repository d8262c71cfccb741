"""The orchestrator's side of Zenoh: its router session and one driver client per robot."""

from __future__ import annotations

from collections.abc import Mapping

import zenoh

from drivers.zenoh.client import ZenohManipulatorClient, ZenohMonitorClient, ZenohRobotClient
from drivers.zenoh.config import ZenohSettings, router_config

CLIENTS = {"monitor": ZenohMonitorClient, "manipulator": ZenohManipulatorClient}


class ZenohFleet:
    """Open the router, make a client per robot, and wait (bounded) for every robot.

    Use as a context manager so the session is always closed.

    Args:
        settings: the site's Zenoh settings.
        roles: robot name -> role.
        command_timeouts_s: per-command result deadlines, seconds.
    """

    def __init__(
        self,
        settings: ZenohSettings,
        roles: Mapping[str, str],
        command_timeouts_s: Mapping[str, float] | None = None,
    ) -> None:
        self.settings = settings
        self.session = zenoh.open(router_config(settings))
        self.clients: dict[str, ZenohRobotClient] = {
            name: CLIENTS[role](
                self.session,
                prefix=settings.prefix,
                name=name,
                request_timeout_s=settings.request_timeout_s,
                command_timeouts_s=dict(command_timeouts_s or {}),
            )
            for name, role in roles.items()
        }

    def __enter__(self) -> ZenohFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def connect(self, timeout_s: float) -> None:
        """Wait for every robot's agent.

        Raises:
            RobotUnavailable: naming the first robot that did not appear.
        """
        for client in self.clients.values():
            client.connect(timeout_s)

    def health(self) -> str:
        """'' while every robot is present, else why not (names the robot)."""
        return "; ".join(c.lost_reason for c in self.clients.values() if c.lost_reason)

    def close(self) -> None:
        for c in self.clients.values():
            c.close()
        self.session.close()
