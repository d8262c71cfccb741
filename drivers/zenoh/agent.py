"""A robot agent: serves one local driver (hardware or simulated) on Zenoh.

State is published at a rate, commands arrive as goals (id, feedback, result, cancel), a
liveliness token announces the robot, and each goal runs in its own worker thread so a slow
command never blocks the session. Malformed or unknown requests get an error reply that
names the problem; the agent keeps serving.

One owner: commands are obeyed only from the run that claimed the robot (see
:mod:`drivers.zenoh.wire`); when that run's liveliness token disappears the agent cancels
every goal, stops the robot and drops the claim (dead-man stop, within the transport lease).
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import zenoh

from drivers.interfaces import CommandHandle
from drivers.messages import CommandResult, CommandState
from drivers.zenoh.wire import (
    COMMANDS,
    CancelRequest,
    ClaimReply,
    ClaimRequest,
    ErrorReply,
    GoalAccepted,
    GoalFeedback,
    GoalRequest,
    Keys,
    RobotInfo,
    RobotState,
    WireError,
    decode_result,
    dump,
    encode_result,
    json_encoding,
    last_chunks,
    parse,
    parse_args,
)

log = logging.getLogger(__name__)
POLL_PERIOD_S = 0.02  # how often a worker polls its local handle
KEPT_RESULTS = 64  # finished goals whose results late readers can still query


class AlreadyServed(RuntimeError):
    """Another agent already serves this robot on the router; the message names the robot."""


def check_unserved(session: zenoh.Session, prefix: str, robot: str, timeout_s: float = 1.0) -> None:
    """Refuse to serve a robot whose liveliness token is already declared by someone else.

    Raises:
        AlreadyServed: naming the robot and the key.
    """
    key = Keys(prefix, robot).alive
    if any(r.ok is not None for r in session.liveliness().get(key, timeout=timeout_s)):
        raise AlreadyServed(
            f"robot '{robot}' is already served by another agent ({key} is live): "
            "stop that agent first, or use another prefix"
        )


def _error(query: zenoh.Query, text: str) -> None:
    query.reply_err(dump(ErrorReply(error=text)), encoding=json_encoding("ErrorReply"))


class _Serialised:
    """Calls into a driver (and the handles it returns) one at a time.

    Queryable callbacks, goal workers and the state publisher run on different threads;
    local drivers are written for one caller, so the agent serialises access. Driver calls
    are non-blocking by contract, so the lock is held only briefly.
    """

    def __init__(self, target: Any, lock: threading.RLock) -> None:
        self._target, self._lock = target, lock

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._target, name)
        if not callable(attr):
            return attr

        def call(*args: Any, **kwargs: Any) -> Any:
            with self._lock:
                out = attr(*args, **kwargs)
            return _Serialised(out, self._lock) if hasattr(out, "state") and hasattr(out, "cancel") else out

        return call


class RobotAgent:
    """Serve ``driver`` as robot ``name`` with ``role`` on an open Zenoh session.

    Args:
        session: an open session (the caller owns and closes it).
        prefix: key prefix, e.g. 'spotter'.
        name: robot name as in the site file.
        role: 'monitor' or 'manipulator'.
        driver: the local driver (implements the role's protocol).
        state_rate_hz: state publication rate, Hz.
        faults: fault injection for the fault suite only: command -> seconds to delay its
            acceptance reply (``math.inf``: never reply, the query is dropped).
    """

    def __init__(
        self,
        session: zenoh.Session,
        *,
        prefix: str,
        name: str,
        role: str,
        driver: Any,
        state_rate_hz: float = 10.0,
        faults: Mapping[str, float] | None = None,
    ) -> None:
        self.session, self.name, self.role = session, name, role
        self.agent_id = uuid.uuid4().hex[:12]
        self.faults = dict(faults or {})
        self.owner: str | None = None
        self._live_owners: set[str] = set()
        self.driver = _Serialised(driver, threading.RLock())
        self.keys = Keys(prefix, name)
        self.state_period_s = 1.0 / state_rate_hz
        self.commands = [c for c, (_, _, roles) in COMMANDS.items() if role in roles]
        self._lock = threading.Lock()
        self._goals: dict[str, CommandHandle] = {}
        self._results: OrderedDict[str, tuple[bytes, str]] = OrderedDict()
        self._stop = threading.Event()
        self._entities: list[Any] = []
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
        """Declare queryables, the liveliness token, and start the state publisher."""
        s = self.session
        self._entities = [
            s.declare_queryable(self.keys.cmd_any, self._on_command),
            s.declare_queryable(self.keys.goal_any, self._on_goal_query),
            s.declare_queryable(self.keys.info, self._on_info),
            s.declare_queryable(self.keys.claim, self._on_claim),
            s.liveliness().declare_subscriber(self.keys.owner_any, self._on_owner, history=True),
        ]
        self._state_pub = s.declare_publisher(self.keys.state, encoding=json_encoding("RobotState"))
        self._token = s.liveliness().declare_token(self.keys.alive)
        t = threading.Thread(target=self._publish_state, name=f"{self.name}-state", daemon=True)
        t.start()
        self._threads.append(t)
        log.info("agent %s (%s) serving %s", self.name, self.role, self.keys.root)

    def close(self) -> None:
        """Cancel running goals, stop the robot (and say so), publish the results, undeclare."""
        with self._lock:
            handles = list(self._goals.values())
        for h in handles:
            h.cancel()
        try:
            self.driver.stop()
            log.info("%s: robot stopped (agent shutting down)", self.name)
        finally:
            self._stop.set()
            for t in self._threads:
                t.join(timeout=2.0)
            for e in [*self._entities, self._state_pub, self._token]:
                e.undeclare()

    # -- ownership ------------------------------------------------------------------------
    def _on_owner(self, sample: zenoh.Sample) -> None:
        (run_id,) = last_chunks(sample.key_expr, 1)
        if sample.kind == zenoh.SampleKind.PUT:
            with self._lock:
                self._live_owners.add(run_id)
            return
        with self._lock:
            self._live_owners.discard(run_id)
            dead = self.owner == run_id
            if dead:
                self.owner = None
                handles = list(self._goals.values())
        if dead:
            # The owner died or froze past the lease: nobody is in control, so stop now.
            for h in handles:
                h.cancel()
            self.driver.stop()
            log.warning(
                "%s: owner run %s gone: %d goal(s) cancelled, robot stopped, claim dropped",
                self.name,
                run_id,
                len(handles),
            )

    def _on_claim(self, query: zenoh.Query) -> None:
        with query:
            try:
                request = parse(ClaimRequest, query.payload.to_bytes() if query.payload else b"", "claim")
            except WireError as exc:
                _error(query, str(exc))
                return
            with self._lock:
                owner, live = self.owner, request.run_id in self._live_owners
                if owner not in (None, request.run_id):
                    refusal = f"robot '{self.name}' is owned by run {owner}"
                elif not live:
                    refusal = (
                        f"run {request.run_id} has no live owner token {self.keys.owner(request.run_id)}"
                    )
                else:
                    refusal, self.owner = "", request.run_id
            if refusal:
                log.warning("%s: claim by run %s refused: %s", self.name, request.run_id, refusal)
                _error(query, refusal)
                return
            if owner is None:
                log.info("%s: claimed by run %s", self.name, request.run_id)
            reply = ClaimReply(robot=self.name, owner=request.run_id, agent_id=self.agent_id)
            query.reply(self.keys.claim, dump(reply), encoding=json_encoding("ClaimReply"))

    def _obeys(self, run_id: str, what: str) -> str:
        """'' when ``run_id`` owns the robot, else why the request is refused."""
        with self._lock:
            owner = self.owner
        if owner is None:
            return f"robot '{self.name}' is not claimed: claim it ({self.keys.claim}) before '{what}'"
        if run_id != owner:
            return (
                f"robot '{self.name}' is owned by run {owner}; refused '{what}' from run {run_id or '(none)'}"
            )
        return ""

    # -- queryables ---------------------------------------------------------------------------
    def _on_info(self, query: zenoh.Query) -> None:
        with query:
            cam = self.driver.camera_to_base() if self.role == "monitor" else None
            info = RobotInfo(robot=self.name, role=self.role, camera_to_base=cam, commands=self.commands)
            query.reply(self.keys.info, dump(info), encoding=json_encoding("RobotInfo"))

    def _on_command(self, query: zenoh.Query) -> None:
        (command,) = last_chunks(query.key_expr, 1)
        delay_s = self.faults.get(command)
        if delay_s is None:
            self._serve_command(query, command)
        elif math.isinf(delay_s):
            with query:
                log.warning("%s: fault injected: request on cmd/%s dropped", self.name, command)
        else:
            log.warning("%s: fault injected: reply on cmd/%s delayed %g s", self.name, command, delay_s)
            threading.Timer(delay_s, self._serve_command, args=(query, command)).start()

    def _serve_command(self, query: zenoh.Query, command: str) -> None:
        with query:
            try:
                request = parse(
                    GoalRequest, query.payload.to_bytes() if query.payload else b"", f"cmd/{command}"
                )
                if command not in self.commands:
                    raise WireError(
                        f"unknown command '{command}' for {self.role} '{self.name}' "
                        f"(commands: {', '.join(self.commands)})"
                    )
                args = parse_args(command, request.args)
                refusal = "" if command == "stop" else self._obeys(request.run_id, command)
                if refusal:
                    raise WireError(refusal)
                with self._lock:
                    if request.goal_id in self._goals or request.goal_id in self._results:
                        raise WireError(f"goal_id '{request.goal_id}' already used")
                self._dispatch(command, request.goal_id, args)
            except WireError as exc:
                log.warning("%s: refused request on cmd/%s: %s", self.name, command, exc)
                query.reply_err(dump(ErrorReply(error=str(exc))), encoding=json_encoding("ErrorReply"))
                return
            except Exception as exc:  # a driver refusing at once: report, keep serving
                log.exception("command %s failed to start", command)
                query.reply_err(
                    dump(ErrorReply(error=f"{command}: {type(exc).__name__}: {exc}")),
                    encoding=json_encoding("ErrorReply"),
                )
                return
            query.reply(
                query.key_expr,
                dump(GoalAccepted(goal_id=request.goal_id)),
                encoding=json_encoding("GoalAccepted"),
            )

    def _on_goal_query(self, query: zenoh.Query) -> None:
        with query:
            goal_id, part = last_chunks(query.key_expr, 2)
            if part == "cancel":
                try:
                    run_id = parse(
                        CancelRequest, query.payload.to_bytes() if query.payload else b"{}", "cancel"
                    ).run_id
                except WireError as exc:
                    _error(query, str(exc))
                    return
                refusal = self._obeys(run_id, "cancel")
                if refusal:
                    _error(query, refusal)
                    return
                with self._lock:
                    handle = self._goals.get(goal_id)
                if handle is None and goal_id not in self._results:
                    query.reply_err(
                        dump(ErrorReply(error=f"unknown goal '{goal_id}'")),
                        encoding=json_encoding("ErrorReply"),
                    )
                    return
                if handle is None:  # finished before the cancel came: say how, do not pretend to cancel
                    ended = self._final_state(goal_id)
                    query.reply_err(
                        dump(ErrorReply(error=f"goal '{goal_id}' already ended {ended}")),
                        encoding=json_encoding("ErrorReply"),
                    )
                    return
                handle.cancel()
                query.reply(
                    query.key_expr,
                    dump(GoalAccepted(goal_id=goal_id)),
                    encoding=json_encoding("GoalAccepted"),
                )
            elif part == "result":
                with self._lock:
                    kept = self._results.get(goal_id)
                    running = goal_id in self._goals
                if kept is not None:
                    query.reply(query.key_expr, kept[0], encoding=kept[1])
                elif running:
                    payload, enc = encode_result(goal_id, CommandResult(state=CommandState.RUNNING))
                    query.reply(query.key_expr, payload, encoding=enc)
                else:
                    query.reply_err(
                        dump(ErrorReply(error=f"unknown goal '{goal_id}'")),
                        encoding=json_encoding("ErrorReply"),
                    )
            else:
                query.reply_err(
                    dump(ErrorReply(error=f"goal/<id>/{part}: expected 'cancel' or 'result'")),
                    encoding=json_encoding("ErrorReply"),
                )

    # -- goals --------------------------------------------------------------------------------
    def _dispatch(self, command: str, goal_id: str, args: Any) -> None:
        log.info("%s: goal %s %s accepted", self.name, goal_id, command)
        if command == "stop":
            self.driver.stop()
            self._finish(goal_id, CommandResult(state=CommandState.SUCCEEDED))
            return
        handle = self._start_local(command, args)
        with self._lock:
            self._goals[goal_id] = handle
        t = threading.Thread(
            target=self._work, args=(goal_id, handle), name=f"{self.name}-{command}-{goal_id}", daemon=True
        )
        t.start()
        self._threads = [w for w in self._threads if w.is_alive()] + [t]

    def _start_local(self, command: str, args: Any) -> CommandHandle:
        d = self.driver
        if command == "move_base":
            return d.move_base(args.target)
        if command == "detect":
            return d.detect(args.label)
        if command == "collect_shape_samples":
            return d.collect_shape_samples(args.label, args.n)
        if command == "observe_spot":
            return d.observe_spot(args.spot, args.centre, args.radius_m)
        if command == "grasp":
            return d.grasp(args)
        if command == "place":
            return d.place(args)
        raise WireError(f"unknown command '{command}'")

    def _work(self, goal_id: str, handle: CommandHandle) -> None:
        last = None
        try:
            while not self._stop.is_set():
                state = handle.state()
                if state.done:
                    break
                text = handle.feedback()
                progress = handle.progress() if hasattr(handle, "progress") else None
                if (text, progress) != last:
                    last = (text, progress)
                    fb = GoalFeedback(goal_id=goal_id, text=text, stamp_s=time.time(), progress=progress)
                    self.session.put(
                        self.keys.goal(goal_id, "feedback"), dump(fb), encoding=json_encoding("GoalFeedback")
                    )
                time.sleep(POLL_PERIOD_S)
            result = (
                handle.result()
                if handle.state().done
                else CommandResult(state=CommandState.CANCELLED, reason="agent shutting down")
            )
        except Exception as exc:  # a driver bug must not kill the agent
            log.exception("goal %s crashed", goal_id)
            result = CommandResult(
                state=CommandState.FAILED, reason=f"driver error: {type(exc).__name__}: {exc}"
            )
        self._finish(goal_id, result)

    def _finish(self, goal_id: str, result: CommandResult) -> None:
        log.info(
            "%s: goal %s %s%s",
            self.name,
            goal_id,
            result.state.value,
            f": {result.reason}" if result.reason else "",
        )
        payload, enc = encode_result(goal_id, result)
        with self._lock:
            self._goals.pop(goal_id, None)
            self._results[goal_id] = (payload, enc)
            while len(self._results) > KEPT_RESULTS:
                self._results.popitem(last=False)
        self.session.put(self.keys.goal(goal_id, "result"), payload, encoding=enc)

    def _final_state(self, goal_id: str) -> str:
        with self._lock:
            kept = self._results.get(goal_id)
        if kept is None:
            return "(result no longer kept)"
        payload, enc = kept
        try:
            return decode_result(payload, enc, object)[1].state.value
        except WireError:
            return "unknown"

    def _publish_state(self) -> None:
        while not self._stop.wait(self.state_period_s):
            try:
                with self._lock:
                    active = list(self._goals)
                state = RobotState(
                    robot=self.name,
                    role=self.role,
                    pose=self.driver.robot_pose(),
                    active_goals=active,
                    stamp_s=time.time(),
                )
                self._state_pub.put(dump(state))
            except Exception:  # keep publishing; a transient driver error is logged
                log.exception("state publication failed")
