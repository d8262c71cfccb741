"""The project's tick-by-tick tests on :class:`orchestrator.testkit.TreeTest` (the one implementation),
with py_trees' statuses, which these tests compare by identity."""

from __future__ import annotations

from pathlib import Path

import py_trees

from orchestrator.testkit import SIM_LAB, TreeTest
from sim_stubs.stub.world import StubWorld

REPO = Path(__file__).resolve().parents[1]
PAPER_TREE = REPO / "trees" / "paper_original.xml"
__all__ = ["PAPER_TREE", "REPO", "SIM_LAB", "TickedTree"]


class TickedTree(TreeTest):
    """A tree loaded from a file over a stub world, ticked by hand (py_trees statuses)."""

    def __init__(self, world: StubWorld, tree_file: Path = PAPER_TREE) -> None:
        super().__init__(tree_file, world)

    def tick(self) -> None:
        super().tick()

    def leaf(self, short_name: str) -> py_trees.behaviour.Behaviour:
        """The node whose own name is ``short_name`` (py_trees prefixes parents' names)."""
        return self.node(short_name)

    def status(self, short_name: str) -> py_trees.common.Status:
        return self.node(short_name).status

    def run(self, max_ticks: int = 500) -> py_trees.common.Status:
        """Tick until the root ends; fail the test if it never does."""
        super().run(max_ticks)
        return self.root.status
