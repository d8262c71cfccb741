"""User-facing errors: one line naming the file, the place in it, and what was expected."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in a file the user wrote; printed as one line, exit code 2.

    Args:
        path: the file.
        where: line ('line 12') or key ('robots.monitor.role'), or '' when the whole file.
        message: what was wrong and what was expected.
    """

    exit_code = 2

    def __init__(self, path: str, where: str, message: str) -> None:
        self.path, self.where, self.message = str(path), where, message
        super().__init__(str(self))

    def __str__(self) -> str:
        place = f"{self.path}:{self.where}" if self.where else self.path
        return f"{place}: {self.message}"
