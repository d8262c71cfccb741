"""User-facing errors: one line naming the file, the place in it, and what was expected.

The type lives in :mod:`drivers.user_files` so that scene files (``sim_stubs``, which may import
only ``drivers``) raise the same error as site and tree files.
"""

from __future__ import annotations

from drivers.user_files import UserError

__all__ = ["UserError"]
