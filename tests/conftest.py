"""Shared fixtures: a clean blackboard for every test, and the waiting helpers tests share.

py_trees' blackboard is process-global, so every test starts and ends with it empty.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import py_trees
import pytest


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def poll_until(predicate: Callable[[], bool], *, timeout_s: float, interval_s: float = 0.002) -> bool:
    """Poll ``predicate`` until it is true or ``timeout_s`` (wall time) passed; its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return predicate()


def tick_until(tick: Callable[[], object], done: Callable[[], bool], *, max_ticks: int) -> int:
    """Call ``tick`` until ``done()``; the number of ticks it took.

    Raises:
        AssertionError: still not done after ``max_ticks`` ticks.
    """
    for n in range(1, max_ticks + 1):
        tick()
        if done():
            return n
    raise AssertionError(f"not done after {max_ticks} ticks")


@pytest.fixture
def wait_until() -> Callable[..., bool]:
    """:func:`poll_until`: wait on something another thread or process does, bounded in time."""
    return poll_until


@pytest.fixture
def ticks_until() -> Callable[..., int]:
    """:func:`tick_until`: tick by hand until a condition holds, bounded in ticks."""
    return tick_until
