"""Build a task tree from a BT.CPP 4 file, with BT.CPP's semantics and Spotter's leaves.

The file is read by :mod:`orchestrator.btcpp` (BT.CPP's standard nodes, scripts, subtree scopes,
Groot2 files); each Spotter leaf is built as ``cls(name=..., context=context)`` with its BT.CPP
ports read from the attributes (``{key}`` is a blackboard entry, in the subtree's scope), and its
port values are checked against the site by :func:`orchestrator.tree_validation.check_leaf`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import py_trees
from py_trees.ports import CONST_PREFIX, DOT_REPLACEMENT

from behaviours.context import LeafContext
from behaviours.leaves import LEAVES
from orchestrator.btcpp import nodes
from orchestrator.btcpp.blackboard import PyTreesStore, Scope
from orchestrator.btcpp.build import LeafKind, build_tree
from orchestrator.errors import UserError
from orchestrator.site import Site
from orchestrator.tree_validation import XmlNode, check_leaf


def leaf_kinds(path: Path, site: Site, context: LeafContext) -> dict[str, LeafKind]:
    """Spotter's leaves as the BT.CPP builder sees them: how to build and check each."""

    def kind(cls: type) -> LeafKind:
        def build(name: str, ports: dict[str, str], scope: Scope) -> py_trees.behaviour.Behaviour:
            leaf = cls(name=name, context=context)
            remap = {}
            for port, value in ports.items():
                if nodes.is_blackboard_ref(value):
                    remap[port] = scope.storage_key(value[1:-1])
                else:  # py_trees' ports take a constant as a key with this prefix
                    remap[port] = CONST_PREFIX + value.replace(".", DOT_REPLACEMENT)
            try:
                leaf.setup_ports(port_remappings=remap)
            except (KeyError, ValueError) as exc:
                raise UserError(str(path), "", f"<{cls.__name__}> '{name}': {exc}") from None
            return leaf

        def check(element: XmlNode) -> None:
            check_leaf(element, str(path), cls, site)

        return LeafKind(build, check, frozenset([*cls.input_ports(), *cls.output_ports()]))

    return {tag: kind(cls) for tag, cls in LEAVES.items()}


def load_tree(
    path: str | Path, site: Site, context: LeafContext, main: str | None = None
) -> py_trees.behaviour.Behaviour:
    """Check and build ``path`` against the leaves and ``site``.

    The blackboard is cleared first: constant port values are written to it while building.

    Args:
        main: ID of the tree to run (default: ``main_tree_to_execute``, the single tree, or the
            single tree that no other includes, as Groot2 saves projects).

    Raises:
        UserError: any problem in the file, naming its line.
    """
    path = Path(path)
    py_trees.blackboard.Blackboard.clear()
    built = build_tree(path, leaves=leaf_kinds(path, site, context), store=PyTreesStore(), main=main)
    root = built.root
    if not isinstance(root, nodes.BtNode):  # a single-leaf tree: tick it through BT.CPP's rules too
        wrapper = nodes.SubTree(built.main, children=[root])
        wrapper._btcpp = nodes.BtState(scope=built.scope, enums={}, tag="SubTree")
        root = wrapper
    return root


@dataclass(frozen=True)
class LoadedTree:
    """A tree file built once for a run, and the context its leaves were given.

    The context's ``drivers`` start empty: leaves touch drivers only in ``setup()``, so the
    runner fills them in (once the robots are connected) before setting the tree up.
    """

    path: Path
    root: py_trees.behaviour.Behaviour
    context: LeafContext


def load_run_tree(path: str | Path, site: Site, main: str | None = None) -> LoadedTree:
    """Check and build ``path`` for a run on ``site`` (see :func:`load_tree`)."""
    context = LeafContext(drivers={}, roles=site.roles(), spots=site.spots(), arms=site.arms())
    return LoadedTree(Path(path), load_tree(path, site, context, main), context)
