"""Base class of every leaf that commands a robot.

Follows py_trees' lifecycle: ``__init__`` offline configuration, ``setup`` resolves the
driver of the robot named by the ``robot`` port, ``initialise`` starts work, ``update``
polls and never blocks, ``terminate`` cancels whatever is in flight.
"""

from __future__ import annotations

from typing import Any, ClassVar

from py_trees.common import Status
from py_trees.ports import BehaviourWithPorts, NoDataAvailable, PortInformation

from behaviours.context import ContextError, LeafContext
from drivers.interfaces import CommandHandle
from drivers.messages import CommandResult, CommandState


class LeafFailure(Exception):
    """Raised inside a leaf's step to end it in FAILURE with this reason."""


def robot_port(role: str) -> PortInformation:
    """Declaration of the ``robot`` input port for a leaf that commands a ``role``."""
    return PortInformation(
        data_type=str, required=True, description=f"Name of the {role} robot in the site file."
    )


class RobotLeaf(BehaviourWithPorts):
    """A leaf bound to one robot's driver, running one command handle at a time.

    Subclasses set ``ROLE`` and implement :meth:`start` (called from ``initialise``) and
    :meth:`step` (called from ``update``); both raise :class:`LeafFailure` to fail.
    ``PORT_BOUNDS`` maps numeric ports to (low, high) inclusive bounds checked when the tree
    file is validated.
    """

    ROLE: ClassVar[str]
    PORT_BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {}

    def __init__(self, name: str, *, context: LeafContext, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.context = context
        self.driver: Any = None
        self.handle: CommandHandle | None = None
        self.phase = ""
        self.failure_reason = ""

    def setup(self, **kwargs: Any) -> None:
        """Resolve the driver of the robot named by the ``robot`` port."""
        try:
            self.driver = self.context.driver(self.get_input("robot"), self.ROLE)
        except ContextError as exc:
            raise RuntimeError(f"{self.name}: {exc}") from None

    def initialise(self) -> None:
        """Start the leaf's first command."""
        self.handle, self.phase, self.failure_reason = None, "", ""
        try:
            self.start()
        except (LeafFailure, NoDataAvailable, ContextError) as exc:
            self.failure_reason = str(exc)

    def update(self) -> Status:
        """Poll; never blocks."""
        if self.failure_reason:
            return self._fail(self.failure_reason)
        try:
            status = self.step()
        except (LeafFailure, NoDataAvailable, ContextError) as exc:
            return self._fail(str(exc))
        if status is Status.RUNNING and self.handle is not None and not self.feedback_message:
            self.feedback_message = f"{self.phase}: {self.handle.feedback()}"
        return status

    def terminate(self, new_status: Status) -> None:
        """Cancel the command in flight when preempted (RUNNING -> INVALID)."""
        if self.handle is not None and not self.handle.state().done:
            self.handle.cancel()
            self.feedback_message = f"cancelled during {self.phase}"
        self.handle = None

    # -- for subclasses --------------------------------------------------------------
    def start(self) -> None:
        """Begin work (send the first command)."""
        raise NotImplementedError

    def step(self) -> Status:
        """Advance work by one tick."""
        raise NotImplementedError

    def send(self, phase: str, handle: CommandHandle) -> None:
        """Make ``handle`` the command in flight, labelled ``phase`` in feedback."""
        self.phase, self.handle = phase, handle
        self.feedback_message = f"{phase}: sent"

    def poll(self) -> CommandResult | None:
        """The result of the command in flight once it succeeded, None while it runs.

        Raises:
            LeafFailure: when the command failed or was cancelled by the robot.
        """
        assert self.handle is not None, "poll() without a command in flight"
        state = self.handle.state()
        if not state.done:
            self.feedback_message = f"{self.phase}: {self.handle.feedback() or state.value.lower()}"
            return None
        result = self.handle.result()
        self.handle = None
        if state is not CommandState.SUCCEEDED:
            raise LeafFailure(f"{self.phase} {state.value.lower()}: {result.reason or 'no reason given'}")
        return result

    def succeed(self, message: str) -> Status:
        """End in SUCCESS with ``message`` as feedback."""
        self.feedback_message = message
        return Status.SUCCESS

    def running(self, message: str) -> Status:
        """Stay RUNNING with ``message`` as feedback."""
        self.feedback_message = message
        return Status.RUNNING

    def _fail(self, reason: str) -> Status:
        self.failure_reason = reason
        self.feedback_message = reason
        self.logger.debug(f"{self.name}: FAILURE: {reason}")
        return Status.FAILURE
