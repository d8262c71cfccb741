"""A command handle that completes after a scripted number of polls."""

from __future__ import annotations

from collections.abc import Callable

from drivers.messages import CommandResult, CommandState, Progress


class StubHandle:
    """Completes on the ``delay_polls``-th call of :meth:`state` by running ``complete``.

    Counting polls rather than wall time makes tick-by-tick tests deterministic: a leaf
    polls once per tick, so a delay of 3 means RUNNING for 2 ticks and done on the 3rd.

    Args:
        name: command name for feedback.
        delay_polls: polls until completion (>= 1).
        complete: called once at completion; returns the command's result.
    """

    def __init__(self, name: str, delay_polls: int, complete: Callable[[], CommandResult]) -> None:
        self.name = name
        self.delay_polls = max(1, delay_polls)
        self.polls = 0
        self.cancelled = False
        self._complete = complete
        self._result: CommandResult | None = None

    def state(self) -> CommandState:
        if self._result is None and not self.cancelled:
            self.polls += 1
            if self.polls >= self.delay_polls:
                self._result = self._complete()
        if self.cancelled:
            return CommandState.CANCELLED
        return CommandState.RUNNING if self._result is None else self._result.state

    def result(self) -> CommandResult:
        if self.cancelled:
            return CommandResult(state=CommandState.CANCELLED, reason=f"{self.name} cancelled")
        if self._result is None:
            return CommandResult(state=CommandState.RUNNING)
        return self._result

    def feedback(self) -> str:
        return f"{self.name} {self.polls}/{self.delay_polls}"

    def progress(self) -> Progress:
        """Polls counted towards completion (the stub's only notion of work done)."""
        return Progress.of(min(self.polls, self.delay_polls), self.delay_polls, "polls")

    def cancel(self) -> None:
        if self._result is None:
            self.cancelled = True
