"""Driver clients: MonitorDriver / ManipulatorDriver over Zenoh, for the orchestrator.

Every call returns at once. Commands are sent as non-blocking queries; acceptance, feedback
and results arrive on Zenoh's threads and are read by ``state()`` from the tick loop. Every
request has a deadline: acceptance within ``request_timeout_s``, a result within the
command's timeout (then the goal is cancelled). A robot whose liveliness token disappears
fails its pending goals with a reason naming it.

``connect`` claims the robot for the client's run (owner token, then a claim query that
every agent serving the robot answers, carrying the run's secret): a robot owned by another
run, or served by two agents, fails the connection before anything moves. The claim is then
renewed four times per lease from a thread of its own; a renewal refused means the robot
dropped the claim, and its goals fail naming it. Commands go at a higher Zenoh priority
than Zenoh's default, with the secret in the attachment, so the agent serves them first.
Stops and cancels are flushed (their replies awaited, bounded) before the client closes.
"""

from __future__ import annotations

import dataclasses
import secrets
import threading
import time
import uuid
from collections import deque
from typing import Any

import zenoh

from drivers.messages import (
    CommandResult,
    CommandState,
    GraspCommand,
    PlaceCommand,
    Pose,
    Progress,
    Vector3,
)
from drivers.zenoh.wire import (
    COMMANDS,
    LIMITS_BYTES,
    CancelRequest,
    ClaimReply,
    ClaimRequest,
    ErrorReply,
    GoalFeedback,
    GoalRequest,
    Keys,
    RobotInfo,
    RobotState,
    WireError,
    decode_result,
    dump,
    json_encoding,
    last_chunks,
    owner_attachment,
    parse,
)

OWNER_PRIORITY = zenoh.Priority.INTERACTIVE_HIGH  # above Zenoh's default (DATA) for strangers
# The router drops a session's queries to a robot that come closer than 1/session_query_rate_hz
# (drivers.zenoh.config.query_caps); clients space theirs this much wider, for the jitter between
# sending and the router's receiving.
PACE_MARGIN = 1.5


class Pacer:
    """Spaces one session's queries to one robot at least ``period_s`` apart: each call reserves
    the next free slot and says how long to wait for it."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next = 0.0
        self._lock = threading.Lock()

    def delay(self) -> float:
        with self._lock:
            now = time.monotonic()
            at = max(now, self._next)
            self._next = at + self.period_s
            return at - now


@dataclasses.dataclass
class StopReceipt:
    """When a stop went to the robot and when its agent said the robot had stopped (epoch s)."""

    t_sent_s: float
    t_acked_s: float | None = None  # None: no reply (yet), or an error reply
    error: str = ""
    done: threading.Event = dataclasses.field(default_factory=threading.Event, repr=False)


# Seconds a command may take once accepted; generous, since they bound hangs, not speed.
DEFAULT_COMMAND_TIMEOUTS_S = {
    "move_base": 120.0,
    "detect": 10.0,
    "collect_shape_samples": 300.0,
    "observe_spot": 60.0,
    "grasp": 120.0,
    "place": 120.0,
    "stop": 2.0,
}


class RobotUnavailable(ConnectionError):
    """The robot's agent could not be reached; the message names it and where it was sought."""


class ClaimRefused(RobotUnavailable):
    """The robot is owned by another run, or served by more than one agent; names the robot."""


class ClaimTaken(ClaimRefused):
    """The robot is owned by another run (which may let it go: worth a retry)."""


class ZenohGoalHandle:
    """A goal sent to a robot agent; see :class:`drivers.interfaces.CommandHandle`."""

    def __init__(
        self,
        client: ZenohRobotClient,
        command: str,
        goal_id: str,
        accept_timeout_s: float,
        result_timeout_s: float,
    ) -> None:
        self.client, self.command, self.goal_id = client, command, goal_id
        self._lock = threading.Lock()
        self._state = CommandState.PENDING
        self._result: CommandResult | None = None
        self._feedback = ""
        self._progress: Progress | None = None
        now = time.monotonic()
        self._accept_deadline = now + accept_timeout_s
        self._result_timeout_s = result_timeout_s
        self._result_deadline = float("inf")

    # -- called from Zenoh threads ----------------------------------------------------------
    def _accepted(self) -> None:
        with self._lock:
            if self._state is CommandState.PENDING:
                self._state = CommandState.RUNNING
                self._result_deadline = time.monotonic() + self._result_timeout_s

    def _finish(self, result: CommandResult) -> None:
        with self._lock:
            if self._result is None:
                self._result, self._state = result, result.state

    def _set_feedback(self, text: str, progress: Progress | None = None) -> None:
        with self._lock:
            self._feedback, self._progress = text, progress

    # -- CommandHandle -------------------------------------------------------------------
    def state(self) -> CommandState:
        now = time.monotonic()
        lost = self.client.lost_reason
        expired = ""
        with self._lock:
            if self._result is None:
                if lost:
                    self._result = CommandResult(state=CommandState.FAILED, reason=lost)
                elif self._state is CommandState.PENDING and now > self._accept_deadline:
                    self._result = CommandResult(
                        state=CommandState.FAILED,
                        reason=f"robot '{self.client.name}' did not accept '{self.command}' "
                        "in time (no reply)",
                    )
                elif now > self._result_deadline:
                    expired = (
                        f"robot '{self.client.name}' did not finish '{self.command}' "
                        f"within {self._result_timeout_s:g} s"
                    )
                    self._result = CommandResult(state=CommandState.FAILED, reason=expired)
                if self._result is not None:
                    self._state = self._result.state
            state = self._state
        if expired:
            self.client._send_cancel(self.goal_id)
        return state

    def result(self) -> CommandResult:
        with self._lock:
            return self._result or CommandResult(state=self._state)

    def feedback(self) -> str:
        with self._lock:
            return self._feedback or self._state.value.lower()

    def progress(self) -> Progress | None:
        """Latest structured progress the robot reported, None if none (yet)."""
        with self._lock:
            return self._progress

    def cancel(self) -> None:
        with self._lock:
            if self._result is not None:
                return
            self._result = CommandResult(state=CommandState.CANCELLED, reason="cancelled by the orchestrator")
            self._state = CommandState.CANCELLED
        self.client._send_cancel(self.goal_id)


class ZenohRobotClient:
    """Common part of the monitor and manipulator clients.

    Args:
        session: an open session (owned by the caller).
        prefix: key prefix.
        name: robot name.
        request_timeout_s: deadline for a robot to accept a command, seconds.
        command_timeouts_s: per-command result deadlines, seconds.
        run_id: the run this client commands for (default: a new id).
        secret: the run's secret (32 hex digits; default: a new one), never sent on a key
            other sessions can read.
        query_rate_hz: the router's cap on this session's queries to the robot (site
            ``zenoh.session_query_rate_hz``); queries are paced below it, and one the router
            dropped anyway is sent again until its deadline.
    """

    def __init__(
        self,
        session: zenoh.Session,
        *,
        prefix: str,
        name: str,
        request_timeout_s: float = 2.0,
        command_timeouts_s: dict[str, float] | None = None,
        run_id: str | None = None,
        secret: str | None = None,
        query_rate_hz: float = 20.0,
    ) -> None:
        self.session, self._name = session, name
        # One pacer per kind of query, as the router caps each kind separately.
        self._pacers = {kind: Pacer(PACE_MARGIN / query_rate_hz) for kind in ("claim", "cmd", "goal", "info")}
        self._closed = False
        self.run_id = run_id or _new_id()
        self._secret = secret or secrets.token_hex(16)
        self._attachment = owner_attachment(self.run_id, self._secret)
        self._owner_token: Any = None
        self._renewing = threading.Event()
        self._renewer: threading.Thread | None = None
        self._flush: deque[threading.Event] = deque(maxlen=64)  # stops/cancels awaited at close
        self.last_stop: StopReceipt | None = None
        self.keys = Keys(prefix, name)
        self.request_timeout_s = request_timeout_s
        self.command_timeouts_s = {**DEFAULT_COMMAND_TIMEOUTS_S, **(command_timeouts_s or {})}
        self._lock = threading.Lock()
        self._goals: dict[str, ZenohGoalHandle] = {}
        self._state: RobotState | None = None
        self._alive = False
        self.lost_reason = ""
        self.info: RobotInfo | None = None
        self._entities = [
            session.declare_subscriber(self.keys.goal_any, self._on_goal_sample),
            session.declare_subscriber(self.keys.state, self._on_state),
            session.liveliness().declare_subscriber(self.keys.alive, self._on_alive, history=True),
        ]

    @property
    def name(self) -> str:
        return self._name

    @property
    def alive(self) -> bool:
        return self._alive and not self.lost_reason

    def connect(self, timeout_s: float) -> None:
        """Wait (bounded) for the robot's token, first state and info, then claim it. Call
        before ticking.

        Raises:
            RobotUnavailable: when any of them does not arrive within ``timeout_s``.
            ClaimRefused: see :meth:`claim`.
        """
        deadline = time.monotonic() + timeout_s
        self.reach(timeout_s)
        self.claim(max(0.5, deadline - time.monotonic()))
        self.lost_reason = ""

    def reach(self, timeout_s: float) -> None:
        """Wait (bounded) for the robot's token, first state and info.

        Raises:
            RobotUnavailable: when any of them does not arrive within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not (self._alive and self._state is not None):
            time.sleep(0.01)
        if not (self._alive and self._state is not None):
            raise RobotUnavailable(
                f"robot '{self.name}' is not reachable: no agent announced {self.keys.alive} "
                f"within {timeout_s:g} s"
            )
        time.sleep(self._pacers["info"].delay())
        replies = self.session.get(self.keys.info, timeout=max(0.1, deadline - time.monotonic()))
        for reply in replies:
            if reply.ok is not None:
                self.info = parse(RobotInfo, reply.ok.payload.to_bytes(), "info")
        if self.info is None:
            raise RobotUnavailable(f"robot '{self.name}' did not answer {self.keys.info}")

    def claim(self, timeout_s: float) -> ClaimReply:
        """Own the robot for this run: declare the owner token, then ask every agent serving it.

        Raises:
            ClaimRefused: another run owns it, or two agents answered for it.
            RobotUnavailable: no agent answered within ``timeout_s``.
        """
        if self._owner_token is None:
            self._owner_token = self.session.liveliness().declare_token(self.keys.owner(self.run_id))
        deadline = time.monotonic() + timeout_s
        request = dump(ClaimRequest(run_id=self.run_id, secret=self._secret))
        while True:
            oks: list[ClaimReply] = []
            errors: list[str] = []
            time.sleep(self._pacers["claim"].delay())
            for reply in self.session.get(
                self.keys.claim,
                payload=request,
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=min(self.request_timeout_s, max(0.1, deadline - time.monotonic())),
            ):
                if reply.ok is not None:
                    oks.append(parse(ClaimReply, reply.ok.payload.to_bytes(), "claim", "claim"))
                else:
                    errors.append(_error_text(reply.err.payload.to_bytes()))
            agents = {r.agent_id for r in oks}
            if len(agents) + len(errors) > 1:
                raise ClaimRefused(
                    f"robot '{self.name}' is served by {len(agents) + len(errors)} agents on "
                    f"{self.keys.root}: stop all but one (two processes would drive one robot)"
                )
            if oks:
                self._start_renewing(oks[0].lease_s)
                return oks[0]
            # The agent may not have seen our owner token yet (it travels beside the query).
            if errors and "no live owner token" not in errors[0]:
                kind = ClaimTaken if "is owned by run" in errors[0] else ClaimRefused
                raise kind(f"robot '{self.name}' refused the claim of run {self.run_id}: {errors[0]}")
            if time.monotonic() > deadline:
                why = errors[0] if errors else "no reply"
                raise RobotUnavailable(
                    f"robot '{self.name}' did not grant the claim ({self.keys.claim}): {why}"
                )
            time.sleep(0.02)

    def _start_renewing(self, lease_s: float) -> None:
        if self._renewer is not None or lease_s <= 0:
            return
        self._renewing.clear()
        request = dump(ClaimRequest(run_id=self.run_id, secret=self._secret))

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.err is None or self._renewing.is_set():
                return
            raw = reply.err.payload.to_bytes()
            if raw != b"Timeout":  # a late renewal is retried; a refusal means the claim is gone
                self.lost_reason = (
                    f"robot '{self.name}' dropped the claim of run {self.run_id}: {_error_text(raw)}"
                )

        def renew() -> None:
            while not self._renewing.wait(lease_s / 4):
                self._paced_get(
                    self.keys.claim,
                    on_reply,
                    lambda: None,
                    min(self.request_timeout_s, lease_s / 2),
                    payload=request,
                    priority=OWNER_PRIORITY,
                    express=True,
                )

        self._renewer = threading.Thread(target=renew, name=f"{self.name}-claim", daemon=True)
        self._renewer.start()

    def release(self) -> None:
        """Give the robot up (bounded wait for the reply); the run may claim it again."""
        self._stop_renewing()
        request = dump(ClaimRequest(run_id=self.run_id, secret=self._secret, release=True))
        time.sleep(self._pacers["claim"].delay())
        for _ in self.session.get(self.keys.claim, payload=request, timeout=self.request_timeout_s):
            pass

    def _stop_renewing(self) -> None:
        self._renewing.set()
        if self._renewer is not None:
            self._renewer.join(timeout=2.0)
            self._renewer = None

    def close(self) -> None:
        """Wait (bounded) for outstanding stops and cancels, drop the claim, undeclare."""
        self._stop_renewing()
        deadline = time.monotonic() + self.request_timeout_s
        while self._flush and time.monotonic() < deadline:
            self._flush.popleft().wait(max(0.0, deadline - time.monotonic()))  # replied or timed out
        self._closed = True  # no more resends
        for e in self._entities:
            e.undeclare()
        if self._owner_token is not None:
            self._owner_token.undeclare()
            self._owner_token = None

    # -- RobotDriver ---------------------------------------------------------------------
    def robot_pose(self) -> Pose:
        """Latest pose from the state stream (global frame)."""
        if self._state is None:
            raise RobotUnavailable(f"robot '{self.name}' has published no state yet")
        return self._state.pose

    def move_base(self, target: Pose) -> ZenohGoalHandle:
        return self._send("move_base", {"target": target.model_dump(mode="json")})

    def stop(self) -> None:
        """Ask the robot to stop everything; returns at once, the reply is awaited at close.
        The agent replies once its robot has stopped: :meth:`stop_acknowledged` says when."""
        receipt = StopReceipt(t_sent_s=time.time())

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                receipt.t_acked_s = time.time()
            else:
                receipt.error = _error_text(reply.err.payload.to_bytes())

        self.last_stop = receipt
        receipt.done = self._query(
            self.keys.cmd("stop"), dump(GoalRequest(goal_id=_new_id(), run_id=self.run_id)), on_reply
        )
        with self._lock:
            pending = list(self._goals.values())
        for h in pending:
            h._finish(CommandResult(state=CommandState.CANCELLED, reason="robot stopped"))

    # -- plumbing --------------------------------------------------------------------------
    def _send(self, command: str, args: dict[str, Any]) -> ZenohGoalHandle:
        goal_id = _new_id()
        handle = ZenohGoalHandle(
            self, command, goal_id, self.request_timeout_s, self.command_timeouts_s[command]
        )
        with self._lock:
            self._goals[goal_id] = handle
        if self.lost_reason:
            return handle  # state() reports the loss

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                handle._accepted()
                return
            raw = reply.err.payload.to_bytes()
            if raw == b"Timeout":  # Zenoh's own error when no reply came in time, not the robot's
                handle._finish(
                    CommandResult(
                        state=CommandState.FAILED,
                        reason=f"robot '{self.name}' did not accept '{command}' in time "
                        f"(no reply within {self.request_timeout_s:g} s)",
                    )
                )
            else:
                error = _error_text(raw)
                handle._finish(
                    CommandResult(
                        state=CommandState.FAILED, reason=f"robot '{self.name}' refused '{command}': {error}"
                    )
                )

        request = GoalRequest(goal_id=goal_id, args=args, run_id=self.run_id)
        self._paced_get(
            self.keys.cmd(command),
            on_reply,
            lambda: None,
            self.request_timeout_s,
            payload=dump(request),
            encoding=json_encoding("GoalRequest"),
            attachment=self._attachment,
            priority=OWNER_PRIORITY,
            express=True,
        )
        return handle

    def _paced_get(self, key: str, on_reply: Any, on_done: Any, timeout_s: float, **options: Any) -> None:
        """Send a query in this robot's next free slot (:class:`Pacer`), without blocking. A query
        that ended with no reply at all before its deadline was dropped by the router's rate cap
        (an agent answers every query of its owner, and Zenoh's timeout is an error reply): it is
        sent again in the next slot, until the deadline. ``on_done`` is called once, at the end."""
        deadline = time.monotonic() + timeout_s
        pacer = self._pacers[key[len(self.keys.root) + 1 :].split("/")[0]]

        def attempt() -> None:
            replied = False

            def reply(r: zenoh.Reply) -> None:
                nonlocal replied
                replied = True
                on_reply(r)

            def done() -> None:
                if not replied and not self._closed and time.monotonic() + pacer.period_s < deadline:
                    schedule(resend=True)
                else:
                    on_done()

            try:
                self.session.get(
                    key,
                    zenoh.handlers.Callback(reply, done),
                    timeout=max(0.05, deadline - time.monotonic()),
                    **options,
                )
            except zenoh.ZError:  # the session closed under us: the run is ending
                on_done()

        def schedule(resend: bool = False) -> None:
            wait_s = pacer.delay()
            if wait_s <= 0 and not resend:  # a resend comes from a Zenoh callback: never query from one
                attempt()
                return
            timer = threading.Timer(max(0.0, wait_s), attempt)
            timer.daemon = True
            timer.start()

        schedule()

    def stop_acknowledged(self, timeout_s: float | None = None) -> StopReceipt | None:
        """The last stop's receipt once its reply came or its query ended (at most ``timeout_s``,
        default the request timeout); None if no stop was sent."""
        receipt = self.last_stop
        if receipt is not None:
            receipt.done.wait(self.request_timeout_s if timeout_s is None else timeout_s)
        return receipt

    def _send_cancel(self, goal_id: str) -> None:
        self._query(self.keys.goal(goal_id, "cancel"), dump(CancelRequest(run_id=self.run_id)))

    def _query(self, key: str, payload: str | bytes, on_reply: Any = None) -> threading.Event:
        """A stop or cancel: sent at once, its end (reply or timeout) awaited at close."""
        done = threading.Event()
        self._paced_get(
            key,
            on_reply or (lambda _reply: None),
            done.set,
            self.request_timeout_s,
            payload=payload,
            attachment=self._attachment,
            priority=OWNER_PRIORITY,
            express=True,
        )
        self._flush.append(done)
        return done

    def _on_goal_sample(self, sample: zenoh.Sample) -> None:
        goal_id, part = last_chunks(sample.key_expr, 2)
        with self._lock:
            handle = self._goals.get(goal_id)
        if handle is None:
            return
        limit = LIMITS_BYTES["feedback" if part == "feedback" else "result"]
        if len(sample.payload) > limit:  # checked before a byte is copied or decoded
            if part == "result":
                handle._finish(
                    CommandResult(
                        state=CommandState.FAILED,
                        reason=f"robot '{self.name}' sent a result of {len(sample.payload)} bytes "
                        f"(limit {limit})",
                    )
                )
            return
        payload = sample.payload.to_bytes()
        if part == "feedback":
            try:
                fb = parse(GoalFeedback, payload, "feedback")
                handle._set_feedback(fb.text, fb.progress)
            except WireError:
                pass
        elif part == "result":
            value_type = COMMANDS[handle.command][1]
            try:
                _, result = decode_result(payload, str(sample.encoding), value_type)
            except WireError as exc:
                result = CommandResult(
                    state=CommandState.FAILED, reason=f"robot '{self.name}' sent a bad result: {exc}"
                )
            handle._finish(result)
            with self._lock:
                self._goals.pop(goal_id, None)

    def _on_state(self, sample: zenoh.Sample) -> None:
        if len(sample.payload) > LIMITS_BYTES["state"]:
            return
        try:
            self._state = parse(RobotState, sample.payload.to_bytes(), "state")
        except WireError:
            pass

    def _on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._alive = True
        else:
            self._alive = False
            self.lost_reason = f"robot '{self.name}' disappeared (liveliness token lost)"


class ZenohMonitorClient(ZenohRobotClient):
    """:class:`drivers.interfaces.MonitorDriver` over Zenoh."""

    def camera_to_base(self) -> Pose:
        if self.info is None or self.info.camera_to_base is None:
            raise RobotUnavailable(f"robot '{self.name}' has not reported its camera calibration")
        return self.info.camera_to_base

    def detect(self, label: str | None = None) -> ZenohGoalHandle:
        return self._send("detect", {"label": label})

    def collect_shape_samples(self, label: str, n: int) -> ZenohGoalHandle:
        return self._send("collect_shape_samples", {"label": label, "n": n})

    def observe_spot(self, spot: str, centre: Vector3, radius_m: float) -> ZenohGoalHandle:
        return self._send(
            "observe_spot", {"spot": spot, "centre": centre.model_dump(mode="json"), "radius_m": radius_m}
        )


class ZenohManipulatorClient(ZenohRobotClient):
    """:class:`drivers.interfaces.ManipulatorDriver` over Zenoh."""

    def grasp(self, command: GraspCommand) -> ZenohGoalHandle:
        return self._send("grasp", command.model_dump(mode="json"))

    def place(self, command: PlaceCommand) -> ZenohGoalHandle:
        return self._send("place", command.model_dump(mode="json"))


def _new_id() -> str:
    return uuid.uuid4().hex[:16]


def _error_text(payload: bytes) -> str:
    try:
        return parse(ErrorReply, payload, "error").error
    except WireError:
        return payload.decode(errors="replace")
