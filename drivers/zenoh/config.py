"""Zenoh session settings (site file ``zenoh:`` section) and the configs built from them.

Topology: a standing router per site (``spotter router --site SITE``) listens on
``zenoh.router``; agents, orchestrators and viewers are all clients of it, so discovery works
with multicast scouting off and robots stay visible while no task runs. Optional
user/password authentication, access control by role (see :func:`_acl`) and TLS.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import zenoh
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from drivers.zenoh.wire import LIMITS_BYTES, MAX_MESSAGE_BYTES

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
        orchestrator: the orchestrator's user: the only role that may command robots.
        robots: robot name -> its agent's credentials; each may write only its own key space.
        viewers: viewer name -> credentials of a read-only client.
        operators: operator name -> credentials of a viewer who may also stop a run and answer
            its ``WaitForOperator`` leaves (`spotter view --operator NAME`).
        world: the simulated world server's credentials (simulation only).
    """

    dictionary_file: Path
    orchestrator: Credentials
    robots: dict[str, Credentials] = Field(default_factory=dict)
    viewers: dict[str, Credentials] = Field(
        default_factory=dict, description="Read-only users: state, liveliness and info, no commands."
    )
    operators: dict[str, Credentials] = Field(
        default_factory=dict,
        description="Viewers who may also stop a run and approve its WaitForOperator steps.",
    )
    world: Credentials | None = Field(
        None, description="The simulated world's user (`spotter sim`, `spotter run --sim`)."
    )


class TlsSettings(_Strict):
    """TLS on the router's listener; clients verify it with the CA certificate."""

    root_ca_certificate: Path
    listen_certificate: Path
    listen_private_key: Path


class ZenohSettings(_Strict):
    """How the orchestrator and the agents reach each other."""

    prefix: str = Field("spotter", pattern=r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")
    router: str = Field(
        "tcp/127.0.0.1:7447",
        description="Locator of the site's router: `spotter router` listens on it, the others connect.",
    )
    lease_s: float = Field(
        1.0,
        gt=0,
        le=MAX_LEASE_S,
        description="Transport lease: a frozen peer is dropped after this, seconds.",
    )
    owner_lease_s: float = Field(
        3.0,
        gt=0,
        le=MAX_LEASE_S,
        description="A claim not renewed by its run for this long is dropped and the robot stopped, "
        "seconds (the run renews it four times as often).",
    )
    request_timeout_s: float = Field(
        2.0, gt=0, le=MAX_LEASE_S, description="Time to wait for a robot to accept a command, seconds."
    )
    state_rate_hz: float = Field(10.0, gt=0, le=1000.0, description="Agents' state publication rate, Hz.")
    session_query_rate_hz: float = Field(
        20.0,
        gt=0,
        le=10000.0,
        description="Queries a second the router admits from one session to one robot (claim, commands, "
        "cancels, info); closer ones it answers at once with no reply. Spotter's clients pace "
        "themselves below it. Bounds what any flood can make an agent read.",
    )
    max_sessions: int = Field(
        64,
        ge=2,
        le=100000,
        description="Sessions the router admits at once (agents, runs, viewers, the world); with "
        "session_query_rate_hz it bounds the queries all strangers together can send one robot.",
    )
    auth: AuthSettings | None = None
    access_control: bool = Field(
        False,
        description="Enforce the roles: robots write only their own keys, only the orchestrator commands.",
    )
    tls: TlsSettings | None = None

    @field_validator("router")
    @classmethod
    def _router_is_a_locator(cls, v: str) -> str:
        return check_locator(v)

    @model_validator(mode="after")
    def _access_control_needs_auth(self) -> ZenohSettings:
        # Without users the router cannot tell the roles apart: silently ignoring the rules
        # would let an anonymous client send commands.
        if self.access_control and self.auth is None:
            raise ValueError("access_control: true needs an auth section (users to tell the roles apart)")
        return self

    def with_endpoint(self, *, router: str, prefix: str) -> ZenohSettings:
        """These settings on another router locator and key prefix (a run of its own)."""
        return self.model_copy(update={"router": router, "prefix": prefix})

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
    # Sizes bounded in Zenoh, before Python sees a byte: the defragmentation buffer caps any
    # message, and a low-pass filter per message kind drops the oversized ones of each kind.
    conf.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES))
    conf.insert_json5("low_pass_filter", json.dumps(size_filters(settings.prefix)))
    return conf


_KIND_KEYS = {
    "claim": "*/claim",
    "cmd": "*/cmd/*",
    "cancel": "*/goal/*/cancel",
    "feedback": "*/goal/*/feedback",
    "result": "*/goal/*/result",
    "state": "*/state",
    "info": "*/info",
}


def size_filters(prefix: str) -> list[dict]:
    """Zenoh ``low_pass_filter`` rules: each message kind's limit (wire.LIMITS_BYTES) on its keys,
    both ways, for queries, replies and puts."""
    return [
        {
            "id": f"size-{kind}",
            "flows": ["ingress", "egress"],
            "messages": ["put", "query", "reply"],
            "key_exprs": [f"{prefix}/{tail}"],
            "size_limit": LIMITS_BYTES[kind],
        }
        for kind, tail in _KIND_KEYS.items()
    ]


QUERIED_KINDS = ("claim", "cmd/*", "goal/**", "info")  # what a robot's agent serves


def query_caps(prefix: str, robots: Iterable[str], rate_hz: float) -> list[dict]:
    """Zenoh ``downsampling`` rules: each session's queries of each kind (claim, commands,
    goal cancels and results, info) to each robot, at most ``rate_hz``.

    Zenoh keeps a downsampler per transport (session) and per rule, on the router's ingress, so
    this caps every session separately, before routing and before any agent reads a byte: a
    flood from one session reaches an agent at ``4 rate_hz`` at most, whatever its priority or
    queries in flight. One rule per robot and kind, so a run's claim renewals, commands and
    cancels, or its two robots, never share one budget. (A wildcard query such as
    ``P/*/cmd/x`` counts against one rule only, so it adds at most ``rate_hz`` per robot.)
    """
    rules = [
        {"key_expr": f"{prefix}/{robot}/{kind}", "freq": rate_hz}
        for robot in sorted(robots)
        for kind in QUERIED_KINDS
    ]
    if not rules:
        return []
    return [{"id": "query-rate", "flows": ["ingress"], "messages": ["query"], "rules": rules}]


def router_config(settings: ZenohSettings, robots: Iterable[str] = ()) -> zenoh.Config:
    """Config of the site's router session (`spotter router`); ``robots``: the site's robot names,
    whose queries are capped per session (:func:`query_caps`)."""
    conf = _base("router", settings)
    conf.insert_json5("listen/endpoints", json.dumps([_locator(settings)]))
    conf.insert_json5("transport/unicast/max_sessions", str(settings.max_sessions))
    caps = query_caps(settings.prefix, robots, settings.session_query_rate_hz)
    if caps:
        conf.insert_json5("downsampling", json.dumps(caps))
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
    """Config of a client session (an agent, an orchestrator, a viewer) of the router.

    ``zenoh.open`` waits for the router up to ``connect_timeout_s`` (None: as long as it
    takes, inside Rust, where Python's signal handlers cannot run) and raises when it is
    not reached; once connected, the session reconnects by itself if the router restarts.
    Use :func:`open_client` to wait without blocking signals.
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


def open_client(
    settings: ZenohSettings,
    credentials: Credentials | None = None,
    *,
    timeout_s: float | None = None,
    interrupted: Callable[[], bool] = lambda: False,
    on_wait: Callable[[], None] | None = None,
    slice_s: float = 0.5,
) -> zenoh.Session | None:
    """Open a client session, retrying in short slices so the caller's signals are handled.

    Args:
        timeout_s: give up after this long, seconds (None: keep trying).
        interrupted: polled between attempts; True gives up.
        on_wait: called once when the first attempt fails (e.g. to print "waiting for ...").

    Returns:
        The open session, or None when it timed out or was interrupted.

    Raises:
        zenoh.ZError: any failure other than an unreachable router.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    waited = False
    while True:
        started = time.monotonic()
        left = slice_s if deadline is None else max(0.05, min(slice_s, deadline - started))
        try:
            return zenoh.open(client_config(settings, credentials, connect_timeout_s=left))
        except zenoh.ZError as exc:
            if "Unable to connect" not in str(exc):
                raise
        if interrupted() or (deadline is not None and time.monotonic() >= deadline):
            return None
        if on_wait is not None and not waited:
            on_wait()
        waited = True
        time.sleep(max(0.0, left - (time.monotonic() - started)))  # a refused connect returns at once


def _locator(settings: ZenohSettings) -> str:
    if settings.tls is not None and settings.router.startswith("tcp/"):
        return "tls/" + settings.router[len("tcp/") :]
    return settings.router


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: list[str]) -> dict:
    return {
        "id": rule_id,
        "messages": messages,
        "flows": [flow],
        "permission": "allow",
        "key_exprs": key_exprs,
    }


_DECLARE_ALL = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber"]
_RECEIVE = ["put", "delete", "reply", "liveliness_token"]


def _acl(settings: ZenohSettings) -> dict:
    """Access control by role; default deny. Flows are seen from the router.

    - orchestrator: may query anything under the prefix (commands, cancel, claim, info),
      subscribe to it, and hold owner tokens ``<prefix>/<robot>/owner/<run>``; it may not
      put, so it cannot forge a robot's state or results.
    - robot ``r``: may put, reply, declare queryables and liveliness tokens only under
      ``<prefix>/r/**`` (plus, for the simulation, its true pose and queries to the world);
      it receives queries only on its own keys, so no robot can command another.
    - viewer: subscribes to state, liveliness and results, queries ``info`` and a run's
      ``state``; nothing else. operator: a viewer who may also query a run's ``stop`` and
      ``approve``. The orchestrator puts its run under ``<prefix>/runs/**`` and serves those.
    - world (simulation): serves ``<prefix>/sim/world/**``.
    """
    assert settings.auth is not None
    p = settings.prefix
    auth = settings.auth
    world = f"{p}/sim/world"
    runs = f"{p}/runs/**"
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []

    def role(name: str, users: list[str], grants: list[dict]) -> None:
        if not users:
            return
        for n, g in enumerate(grants):
            g["id"] = f"{name}-{n}"
        rules.extend(grants)
        subjects.append({"id": name, "usernames": users})
        policies.append({"rules": [g["id"] for g in grants], "subjects": [name]})

    role(
        "orchestrator",
        [auth.orchestrator.user],
        [
            _rule(
                "", "ingress", ["query", "declare_subscriber", "declare_liveliness_subscriber"], [f"{p}/**"]
            ),
            _rule("", "ingress", ["liveliness_query"], [f"{p}/**"]),
            _rule("", "ingress", ["liveliness_token"], [f"{p}/*/owner/*"]),
            _rule("", "egress", [*_RECEIVE, *_DECLARE_ALL], [f"{p}/**"]),
            # Its run on the bus (`spotter view`): the only keys it may put, and its queryables.
            _rule("", "ingress", ["put", "reply", "liveliness_token", "declare_queryable"], [runs]),
            _rule("", "egress", ["query"], [runs]),
        ],
    )
    for robot, creds in auth.robots.items():
        own = f"{p}/{robot}/**"
        role(
            f"robot-{robot}",
            [creds.user],
            [
                _rule(
                    "",
                    "ingress",
                    ["put", "delete", "reply", "liveliness_token", *_DECLARE_ALL, "liveliness_query"],
                    [own],
                ),
                _rule("", "egress", ["query", *_RECEIVE], [own]),
                # Others' subscriptions may be wildcards (``<prefix>/*/state``): a robot must
                # hear of them to send its state, and a declaration carries no data.
                _rule("", "egress", _DECLARE_ALL, [f"{p}/**"]),
                # The simulation's world: report the true pose, ask for snapshots and grips.
                _rule("", "ingress", ["put"], [f"{world}/robot/{robot}/**"]),
                _rule("", "ingress", ["query"], [f"{world}/*"]),
                _rule("", "egress", ["reply", "declare_queryable"], [f"{world}/**"]),
            ],
        )

    def watch() -> list[dict]:  # what viewers and operators may do: read, ask for info and a run's state
        return [
            _rule(
                "",
                "ingress",
                ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
                [f"{p}/**"],
            ),
            _rule("", "ingress", ["query"], [f"{p}/*/info", f"{p}/runs/*/state"]),
            _rule("", "egress", [*_RECEIVE, *_DECLARE_ALL], [f"{p}/**"]),
        ]

    role("viewers", [c.user for c in auth.viewers.values()], watch())
    # Operators also stop a run and answer its WaitForOperator leaves; never command a robot.
    role(
        "operators",
        [c.user for c in auth.operators.values()],
        [*watch(), _rule("", "ingress", ["query"], [f"{p}/runs/*/stop", f"{p}/runs/*/approve"])],
    )
    if auth.world is not None:
        role(
            "world",
            [auth.world.user],
            [
                _rule(
                    "",
                    "ingress",
                    ["reply", "liveliness_token", "declare_queryable", "declare_subscriber"],
                    [f"{world}/**"],
                ),
                _rule(
                    "", "egress", ["query", "put", "declare_subscriber", "declare_queryable"], [f"{world}/**"]
                ),
            ],
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
