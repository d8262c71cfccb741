"""Property: whatever JSON or bytes arrive on ``cmd/<command>``, the request parser refuses with a
reason naming the field, or accepts only finite, in-bounds values; a real stub agent over Zenoh
does the same, never crashes, keeps serving, and its robots' states stay finite.

Bounded in CI (profile 'ci'); ``make fuzz`` runs the 'fuzz' profile.
"""

from __future__ import annotations

import itertools
import json
import math
import threading
import time

import pytest
import zenoh
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

from drivers.zenoh.client import ZenohManipulatorClient, ZenohMonitorClient
from drivers.zenoh.config import ZenohSettings, router_config
from drivers.zenoh.wire import (
    COMMANDS,
    GoalRequest,
    RobotState,
    WireError,
    owner_attachment,
    parse,
    parse_args,
)
from tests.bad_inputs.wire_strategies import (
    AGENT_EXAMPLES,
    VALID_ARGS,
    any_json,
    check_in_bounds,
    near_valid,
    requests,
    weighted,
)
from tests.zenoh_processes import START_TIMEOUT_S, Proc, free_port, prefix_of, start_agent, write_site


@pytest.mark.parametrize("command", sorted(COMMANDS))
@given(data=st.data())
def test_parser_refuses_with_a_reason_or_accepts_only_finite_in_bounds_args(command, data):
    args = data.draw(weighted(near_valid(command), any_json))
    try:
        parsed = parse_args(command, args) if isinstance(args, dict) else parse_args(command, {"_": args})
    except WireError as exc:
        assert str(exc).startswith(f"{command}: args"), exc
        event("refused")
        return
    event("accepted")
    check_in_bounds(parsed.model_dump())


@given(
    body=any_json | st.fixed_dictionaries({"goal_id": any_json, "args": any_json}), raw=st.binary(max_size=32)
)
def test_goal_envelope_parser_refuses_with_a_reason_or_accepts_a_valid_envelope(body, raw):
    for payload in (json.dumps(body, allow_nan=True).encode(), raw):
        try:
            request = parse(GoalRequest, payload, "cmd/detect")
        except WireError as exc:
            assert str(exc).startswith("cmd/detect: "), exc
            continue
        assert 1 <= len(request.goal_id) <= 64 and isinstance(request.args, dict)


def test_the_valid_arguments_of_the_fuzzer_are_accepted():
    for command, args in VALID_ARGS.items():
        check_in_bounds(parse_args(command, args).model_dump())


# -- a real stub agent over Zenoh ---------------------------------------------------------


class _States:
    """The latest RobotState of each robot, as received."""

    def __init__(self, session: zenoh.Session) -> None:
        self.latest: dict[str, tuple[float, RobotState]] = {}
        self.bad: list[str] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(f"{_RUN['prefix']}/*/state", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            state = parse(RobotState, sample.payload.to_bytes(), "state")
        except WireError as exc:
            self.bad.append(str(exc))
            return
        with self._lock:
            self.latest[state.robot] = (time.monotonic(), state)

    def fresh(self, robot: str, after: float, timeout_s: float = 5.0) -> RobotState:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                got = self.latest.get(robot)
            if got is not None and got[0] > after:
                return got[1]
            time.sleep(0.02)
        raise AssertionError(f"no state from {robot} within {timeout_s} s")


# The test's key prefix and the run that owns both robots (agents obey only their owner, so
# every fuzzed envelope that is an object carries this run's id and reaches argument parsing).
_RUN: dict[str, str] = {}
# The run's owner secret: fuzzed requests carry it, so they get past the ownership check (which
# comes before any decoding) and reach argument parsing.
FUZZ_SECRET = "0123456789abcdef0123456789abcdef"


@pytest.fixture(scope="module")
def stub_agent(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    port = free_port()
    site = write_site(tmp, port)
    settings = ZenohSettings(router=f"tcp/127.0.0.1:{port}", prefix=prefix_of(site))
    _RUN["prefix"] = settings.prefix
    with zenoh.open(router_config(settings)) as session:
        agent: Proc = start_agent(tmp, site, "monitor", "manipulator")
        owners = [
            cls(
                session,
                prefix=settings.prefix,
                name=name,
                request_timeout_s=2.0,
                run_id="fuzz-run",
                secret=FUZZ_SECRET,
            )
            for cls, name in ((ZenohMonitorClient, "monitor"), (ZenohManipulatorClient, "manipulator"))
        ]
        try:
            agent.wait_for("spotter agent: serving", timeout_s=30)
            for owner in owners:
                owner.connect(START_TIMEOUT_S)  # claims the robot for run 'fuzz-run'
            _RUN["run_id"] = "fuzz-run"
            states = _States(session)
            states.fresh("monitor", 0.0, timeout_s=15)
            states.fresh("manipulator", 0.0, timeout_s=15)
            yield session, agent, states
        finally:
            for owner in owners:
                owner.close()
            agent.close()


def _ask(session: zenoh.Session, robot: str, command: str, payload: bytes) -> tuple[bool, str]:
    replies = list(
        session.get(
            f"{_RUN['prefix']}/{robot}/cmd/{command}",
            payload=payload,
            attachment=owner_attachment(_RUN["run_id"], FUZZ_SECRET),
            timeout=3.0,
        )
    )
    assert len(replies) == 1, f"{len(replies)} replies to cmd/{command}"
    r = replies[0]
    return (
        (True, r.ok.payload.to_bytes().decode())
        if r.ok is not None
        else (False, r.err.payload.to_bytes().decode())
    )


def _finite(state: RobotState) -> bool:
    p = state.pose
    return all(math.isfinite(v) for v in (p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad))


def test_non_finite_move_base_is_refused_naming_the_field_and_the_robot_does_not_move(stub_agent):
    session, agent, states = stub_agent
    before = states.fresh("monitor", time.monotonic())
    for number in ("NaN", "Infinity", "-Infinity", "1e400"):
        payload = (
            f'{{"goal_id": "nan-{number.strip("-")}{len(number)}", "args": {{"target": '
            f'{{"frame_id": "map", "x_m": {number}, "y_m": 1.0, "yaw_rad": 0.0}}}}, '
            f'"run_id": "{_RUN["run_id"]}"}}'
        ).encode()
        ok, text = _ask(session, "monitor", "move_base", payload)
        assert not ok, text
        assert "move_base: args.target.x_m: Input should be a finite number" in json.loads(text)["error"]
    time.sleep(0.5)  # several state periods: a move would show
    after = states.fresh("monitor", time.monotonic())
    assert after.pose == before.pose and not after.active_goals


_goal_ids = weighted(st.from_regex(r"[A-Za-z0-9_-]{1,16}", fullmatch=True), any_json)


_sent = itertools.count()


def _fresh_goal_id(payload: bytes) -> bytes:
    """A well-formed goal_id made unique per request, so that acceptance is not hidden behind
    'goal_id already used' (hypothesis repeats short ids)."""
    try:
        body = json.loads(payload)
    except ValueError:
        return payload
    if not isinstance(body, dict):
        return payload
    body["run_id"] = _RUN["run_id"]
    if isinstance(body.get("goal_id"), str) and body["goal_id"].isascii():
        if body["goal_id"].replace("_", "").replace("-", "").isalnum():
            body["goal_id"] = f"{body['goal_id'][:40]}-{next(_sent)}"
    return json.dumps(body, allow_nan=True).encode()


def _valid(robot: str, command: str) -> tuple[str, str, bytes]:
    return (
        robot,
        command,
        json.dumps({"goal_id": f"valid-{robot}-{command}", "args": VALID_ARGS[command]}).encode(),
    )


@settings(max_examples=AGENT_EXAMPLES)
@given(request=requests(_goal_ids))
@example(request=_valid("monitor", "move_base"))
@example(request=_valid("monitor", "collect_shape_samples"))
@example(request=_valid("monitor", "observe_spot"))
@example(request=_valid("manipulator", "move_base"))
@example(request=_valid("manipulator", "grasp"))
def test_agent_refuses_or_accepts_in_bounds_and_keeps_serving_with_finite_state(stub_agent, request):
    session, agent, states = stub_agent
    robot, command, payload = request
    payload = _fresh_goal_id(payload)
    ok, text = _ask(session, robot, command, payload)
    reply = json.loads(text)
    event(f"{command} {'accepted' if ok else 'refused'}")
    if not ok:
        assert reply["error"].strip(), text
    else:
        # Accepted: the same request parses, and only to finite, in-bounds values.
        body = json.loads(payload)
        check_in_bounds(parse_args(command, body["args"]).model_dump())
    assert agent.p.poll() is None, agent.text()[-2000:]
    state = states.fresh(robot, time.monotonic())
    assert _finite(state), state
    assert not states.bad, states.bad[:3]


def test_agent_still_serves_a_valid_request_after_the_fuzzing(stub_agent):
    session, agent, states = stub_agent
    request = {"goal_id": "after-fuzz", "args": {}, "run_id": _RUN["run_id"]}
    ok, text = _ask(session, "monitor", "detect", json.dumps(request).encode())
    assert ok, text
    assert agent.p.poll() is None
