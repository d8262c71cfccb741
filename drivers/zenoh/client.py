"""Driver clients: MonitorDriver / ManipulatorDriver over Zenoh, for the orchestrator.

Every call returns at once. Commands are sent as non-blocking queries; acceptance, feedback
and results arrive on Zenoh's threads and are read by ``state()`` from the tick loop. Every
request has a deadline: acceptance within ``request_timeout_s``, a result within the
command's timeout (then the goal is cancelled). A robot whose liveliness token disappears
fails its pending goals with a reason naming it.
"""

from __future__ import annotations

import threading
import time
import uuid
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
    parse,
)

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
                        reason=f"robot '{self.client.name}' did not accept '{self.command}' in time (no reply)",
                    )
                elif now > self._result_deadline:
                    expired = f"robot '{self.client.name}' did not finish '{self.command}' within {self._result_timeout_s:g} s"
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
    """

    def __init__(
        self,
        session: zenoh.Session,
        *,
        prefix: str,
        name: str,
        request_timeout_s: float = 2.0,
        command_timeouts_s: dict[str, float] | None = None,
    ) -> None:
        self.session, self._name = session, name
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
        """Wait (bounded) for the robot's token, first state and info. Call before ticking.

        Raises:
            RobotUnavailable: when any of them does not arrive within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not (self._alive and self._state is not None):
            time.sleep(0.01)
        if not (self._alive and self._state is not None):
            raise RobotUnavailable(
                f"robot '{self.name}' is not reachable: no agent announced {self.keys.alive} within {timeout_s:g} s"
            )
        replies = self.session.get(self.keys.info, timeout=max(0.1, deadline - time.monotonic()))
        for reply in replies:
            if reply.ok is not None:
                self.info = parse(RobotInfo, reply.ok.payload.to_bytes(), "info")
        if self.info is None:
            raise RobotUnavailable(f"robot '{self.name}' did not answer {self.keys.info}")
        self.lost_reason = ""

    def close(self) -> None:
        for e in self._entities:
            e.undeclare()

    # -- RobotDriver ---------------------------------------------------------------------
    def robot_pose(self) -> Pose:
        """Latest pose from the state stream (global frame)."""
        if self._state is None:
            raise RobotUnavailable(f"robot '{self.name}' has published no state yet")
        return self._state.pose

    def move_base(self, target: Pose) -> ZenohGoalHandle:
        return self._send("move_base", {"target": target.model_dump(mode="json")})

    def stop(self) -> None:
        """Ask the robot to stop everything; fire and forget (bounded by the request timeout)."""
        self.session.get(
            self.keys.cmd("stop"),
            lambda reply: None,
            payload=dump(GoalRequest(goal_id=_new_id())),
            timeout=self.request_timeout_s,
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
            else:
                try:
                    error = parse(ErrorReply, reply.err.payload.to_bytes(), "error").error
                except WireError:
                    error = reply.err.payload.to_bytes().decode(errors="replace")
                handle._finish(
                    CommandResult(
                        state=CommandState.FAILED, reason=f"robot '{self.name}' refused '{command}': {error}"
                    )
                )

        request = GoalRequest(goal_id=goal_id, args=args)
        self.session.get(
            self.keys.cmd(command),
            on_reply,
            payload=dump(request),
            encoding=json_encoding("GoalRequest"),
            timeout=self.request_timeout_s,
        )
        return handle

    def _send_cancel(self, goal_id: str) -> None:
        self.session.get(
            self.keys.goal(goal_id, "cancel"), lambda reply: None, timeout=self.request_timeout_s
        )

    def _on_goal_sample(self, sample: zenoh.Sample) -> None:
        goal_id, part = last_chunks(sample.key_expr, 2)
        with self._lock:
            handle = self._goals.get(goal_id)
        if handle is None:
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
