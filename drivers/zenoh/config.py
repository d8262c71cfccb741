"""Zenoh session settings (site file ``zenoh:`` section) and the configs built from them.

Default topology: the orchestrator's session is a router listening on loopback; robot agents
are clients that connect to it, so discovery works with multicast scouting off. Optional
user/password authentication, access control (only the orchestrator may query ``cmd/**``)
and TLS.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import zenoh
from pydantic import BaseModel, ConfigDict, Field, field_validator

# <protocol>/<host>:<port>, optionally followed by Zenoh's ?config or #metadata; IPv6 in [].
_IP_LOCATOR = re.compile(
    r"^(tcp|udp|tls|quic|ws)/(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})([?#].*)?$"
)
MAX_LEASE_S = 3600.0  # a peer silent for an hour is gone; longer is a unit mistake


def check_locator(locator: str) -> str:
    """A Zenoh locator such as 'tcp/127.0.0.1:7447' with a port in 1..65535.

    Raises:
        ValueError: naming what was expected.
    """
    if locator.startswith(("unixsock-stream/", "unixpipe/", "vsock/", "serial/")):
        return locator
    m = _IP_LOCATOR.match(locator)
    if m is None:
        raise ValueError(
            f"{locator!r} is not a Zenoh locator: expected <protocol>/<host>:<port>, "
            "e.g. 'tcp/127.0.0.1:7447'"
        )
    if not 1 <= int(m.group(3)) <= 65535:
        raise ValueError(f"{locator!r}: port {int(m.group(3))} is out of range 1..65535")
    return locator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Credentials(_Strict):
    """A user and the file holding its password (never the password itself)."""

    user: str
    password_file: Path


class AuthSettings(_Strict):
    """User/password authentication.

    Attributes:
        dictionary_file: the router's 'user:password' lines.
        orchestrator: the orchestrator's own user (subject of the access-control rules).
        robots: robot name -> its agent's credentials.
    """

    dictionary_file: Path
    orchestrator: Credentials
    robots: dict[str, Credentials] = Field(default_factory=dict)


class TlsSettings(_Strict):
    """TLS on the router's listener; clients verify it with the CA certificate."""

    root_ca_certificate: Path
    listen_certificate: Path
    listen_private_key: Path


class ZenohSettings(_Strict):
    """How the orchestrator and the agents reach each other."""

    prefix: str = Field("spotter", pattern=r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")
    router: str = Field(
        "tcp/127.0.0.1:7447", description="Locator the orchestrator listens on and agents connect to."
    )
    lease_s: float = Field(
        1.0,
        gt=0,
        le=MAX_LEASE_S,
        description="Transport lease: a frozen peer is dropped after this, seconds.",
    )
    request_timeout_s: float = Field(
        2.0, gt=0, le=MAX_LEASE_S, description="Time to wait for a robot to accept a command, seconds."
    )
    state_rate_hz: float = Field(10.0, gt=0, le=1000.0, description="Agents' state publication rate, Hz.")
    auth: AuthSettings | None = None
    access_control: bool = Field(False, description="Only the orchestrator may send commands (needs auth).")
    tls: TlsSettings | None = None

    @field_validator("router")
    @classmethod
    def _router_is_a_locator(cls, v: str) -> str:
        return check_locator(v)

    def resolve_paths(self, base: Path) -> ZenohSettings:
        """Make every file path absolute relative to ``base`` (the site file's folder)."""
        data = self.model_dump()

        def fix(d: dict) -> None:
            for k, v in d.items():
                if isinstance(v, dict):
                    fix(v)
                elif isinstance(v, Path) and not v.is_absolute():
                    d[k] = base / v

        fix(data)
        return ZenohSettings.model_validate(data)


def _base(mode: str, settings: ZenohSettings) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", str(int(settings.lease_s * 1000)))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    return conf


def router_config(settings: ZenohSettings) -> zenoh.Config:
    """Config of the orchestrator's router session."""
    conf = _base("router", settings)
    conf.insert_json5("listen/endpoints", json.dumps([_locator(settings)]))
    if settings.auth is not None:
        conf.insert_json5(
            "transport/auth/usrpwd/dictionary_file", json.dumps(str(settings.auth.dictionary_file))
        )
        if settings.access_control:
            conf.insert_json5("access_control", json.dumps(_acl(settings)))
    if settings.tls is not None:
        conf.insert_json5(
            "transport/link/tls/listen_certificate", json.dumps(str(settings.tls.listen_certificate))
        )
        conf.insert_json5(
            "transport/link/tls/listen_private_key", json.dumps(str(settings.tls.listen_private_key))
        )
        conf.insert_json5(
            "transport/link/tls/root_ca_certificate", json.dumps(str(settings.tls.root_ca_certificate))
        )
    return conf


def client_config(
    settings: ZenohSettings, credentials: Credentials | None = None, *, connect_timeout_s: float | None = None
) -> zenoh.Config:
    """Config of a client session (an agent, or a tool) connecting to the router.

    The client keeps retrying the router rather than exiting, so agents may start first.
    ``zenoh.open`` waits for the router up to ``connect_timeout_s`` (None: as long as it
    takes), then returns and goes on retrying in the background.
    """
    conf = _base("client", settings)
    conf.insert_json5("connect/endpoints", json.dumps([_locator(settings)]))
    conf.insert_json5("connect/exit_on_failure", "false")
    conf.insert_json5(
        "connect/timeout_ms", "-1" if connect_timeout_s is None else str(int(connect_timeout_s * 1000))
    )
    if credentials is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(credentials.user))
        conf.insert_json5(
            "transport/auth/usrpwd/password", json.dumps(credentials.password_file.read_text().strip())
        )
    if settings.tls is not None:
        conf.insert_json5(
            "transport/link/tls/root_ca_certificate", json.dumps(str(settings.tls.root_ca_certificate))
        )
    return conf


def _locator(settings: ZenohSettings) -> str:
    if settings.tls is not None and settings.router.startswith("tcp/"):
        return "tls/" + settings.router[len("tcp/") :]
    return settings.router


def _acl(settings: ZenohSettings) -> dict:
    """Default deny; robots may publish under their own key space and serve their queryables.

    The orchestrator is the router itself, so its own queries are not subject to these
    rules; what they stop is any *client* (a robot, or an authenticated tool) querying
    another robot's ``cmd/**`` or ``goal/*/cancel``.
    """
    assert settings.auth is not None
    p = settings.prefix
    robot_users = [c.user for c in settings.auth.robots.values()]
    rules = [
        {
            "id": "robots_publish",
            "messages": [
                "put",
                "delete",
                "liveliness_token",
                "declare_queryable",
                "reply",
                "declare_subscriber",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [f"{p}/**"],
        },
        {
            # Queries that reach a robot (egress from the router) come from the orchestrator.
            "id": "queries_to_robots",
            "messages": ["query"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [f"{p}/**"],
        },
    ]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": "robots", "usernames": robot_users}],
        "policies": [{"rules": ["robots_publish", "queries_to_robots"], "subjects": ["robots"]}],
    }
