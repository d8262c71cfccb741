"""The orchestrator's side of Zenoh: a client session of the site's router, one driver client per
robot, all claimed for one run."""

from __future__ import annotations

import random
import secrets
import time
import uuid
from collections.abc import Mapping

import zenoh

from drivers.zenoh.client import (
    ClaimTaken,
    RobotUnavailable,
    ZenohManipulatorClient,
    ZenohMonitorClient,
    ZenohRobotClient,
)
from drivers.zenoh.config import ZenohSettings, open_client

CLIENTS = {"monitor": ZenohMonitorClient, "manipulator": ZenohManipulatorClient}
CLAIM_ATTEMPTS = 6  # tries at claiming every robot before a run gives up
CLAIM_BACKOFF_S = (0.05, 1.0)  # first back-off and its cap, seconds, doubled each try, jittered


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
        self.secret = secrets.token_hex(16)  # binds the claims to this session (docs/protocol.md)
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
                query_rate_hz=settings.session_query_rate_hz,
                run_id=self.run_id,
                secret=self.secret,
            )
            for name, role in sorted(roles.items())  # canonical order: claims never deadlock
        }

    def __enter__(self) -> ZenohFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def connect(self, timeout_s: float, attempts: int = CLAIM_ATTEMPTS) -> None:
        """Wait for every robot's agent, then claim every robot for this run: in order of robot
        name (two runs never hold one robot each of the same pair), all or nothing (a robot
        owned by another run releases those claimed so far), retried after a jittered,
        doubling back-off up to ``attempts`` times.

        Raises:
            ClaimRefused: a robot owned by another run after every attempt, or served by two agents.
            RobotUnavailable: naming the first robot that did not appear.
        """
        deadline = time.monotonic() + timeout_s
        for client in self.clients.values():
            client.reach(max(0.5, deadline - time.monotonic()))
        started = time.monotonic()
        for attempt in range(1, attempts + 1):
            held: list[ZenohRobotClient] = []
            try:
                for client in self.clients.values():
                    client.claim(max(0.5, deadline - time.monotonic()))
                    held.append(client)
                for client in held:
                    client.lost_reason = ""
                return
            except ClaimTaken as exc:
                for client in held:
                    client.release()
                if attempt == attempts:
                    raise ClaimTaken(
                        f"{exc} (gave up after {attempts} attempts over "
                        f"{time.monotonic() - started:.1f} s, releasing the robots claimed meanwhile)"
                    ) from None
                first, cap = CLAIM_BACKOFF_S
                time.sleep(min(cap, first * 2 ** (attempt - 1)) * random.uniform(0.5, 1.5))

    def health(self) -> str:
        """'' while every robot is present, else why not (names the robot)."""
        return "; ".join(c.lost_reason for c in self.clients.values() if c.lost_reason)

    def close(self) -> None:
        for c in self.clients.values():
            c.close()
        self.session.close()
