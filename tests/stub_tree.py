"""Helpers for tick-by-tick tests: load a tree file against a stub world and tick it."""

from __future__ import annotations

from pathlib import Path

import py_trees

from behaviours.context import LeafContext
from orchestrator.runner import site_blackboard
from orchestrator.site import load_site
from orchestrator.tree_loader import load_tree
from sim_stubs.stub.world import StubWorld

REPO = Path(__file__).resolve().parents[1]
PAPER_TREE = REPO / "trees" / "paper_original.xml"
SIM_LAB = REPO / "sites" / "sim_lab.yaml"


class TickedTree:
    """A tree loaded from a file over a stub world, ticked by hand."""

    def __init__(self, world: StubWorld, tree_file: Path = PAPER_TREE) -> None:
        self.world = world
        self.site = load_site(SIM_LAB)
        self.context = LeafContext(
            statistics_in_background=False,  # count ticks exactly
            drivers=world.drivers(),
            roles=self.site.roles(),
            spots=self.site.spots(),
            arms=self.site.arms(),
        )
        self.root = load_tree(tree_file, self.site, self.context)
        for key, value in site_blackboard(self.site).items():
            py_trees.blackboard.Blackboard.set(key, value)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tree.add_visitor(_Seen(self))
        self.tree.setup(timeout=5.0)
        self.ticks = 0
        self.seen: dict[str, set[py_trees.common.Status]] = {}

    def tick(self) -> None:
        self.tree.tick()
        self.ticks += 1
        for node in self.root.iterate():
            self._saw(node)

    def _saw(self, node: py_trees.behaviour.Behaviour) -> None:
        self.seen.setdefault(node.name.split(".")[-1], set()).add(node.status)

    def leaf(self, short_name: str) -> py_trees.behaviour.Behaviour:
        """The node whose name ends with ``short_name`` (py_trees prefixes parents' names)."""
        matches = [n for n in self.root.iterate() if n.name.split(".")[-1] == short_name]
        assert len(matches) == 1, f"no unique node named {short_name}"
        return matches[0]

    def status(self, short_name: str) -> py_trees.common.Status:
        return self.leaf(short_name).status

    def run(self, max_ticks: int = 500) -> py_trees.common.Status:
        """Tick until the root ends; fail the test if it never does."""
        for _ in range(max_ticks):
            self.tick()
            if self.root.status in (py_trees.common.Status.SUCCESS, py_trees.common.Status.FAILURE):
                return self.root.status
        raise AssertionError(f"tree still {self.root.status} after {max_ticks} ticks")

    @property
    def report(self) -> dict:
        return self.context.report.sections


class _Seen(py_trees.visitors.VisitorBase):
    """Records every status a node shows as it is ticked (a FAILURE can be reset within a tick)."""

    def __init__(self, tree: TickedTree) -> None:
        super().__init__(full=False)
        self.tree = tree

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        self.tree._saw(behaviour)
