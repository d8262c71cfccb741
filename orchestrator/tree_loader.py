"""Build a py_trees tree from a validated tree file, with each leaf given the run's context."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import py_trees
from py_trees.parsers.behaviour_tree_xml import parse_behaviour_tree_xml

from behaviours.context import LeafContext
from behaviours.leaves import LEAVES
from orchestrator.errors import UserError
from orchestrator.site import Site
from orchestrator.tree_validation import validate_tree


def load_tree(path: str | Path, site: Site, context: LeafContext) -> py_trees.behaviour.Behaviour:
    """Validate ``path`` against the leaves and ``site``, then parse it with py_trees.

    The blackboard is cleared first: constant port values are written to it while parsing.

    Raises:
        UserError: any problem in the file, naming its line where the validator found it.
    """
    path = Path(path)
    validate_tree(path, LEAVES, site)
    registry = {tag: functools.partial(cls, context=context) for tag, cls in LEAVES.items()}
    py_trees.blackboard.Blackboard.clear()
    try:
        return parse_behaviour_tree_xml(str(path), node_registry=registry)
    except Exception as exc:  # the experimental parser raises many types; all are file problems here
        raise UserError(str(path), "", f"tree could not be built: {exc}") from None


@dataclass(frozen=True)
class LoadedTree:
    """A tree file built once for a run, and the context its leaves were given.

    The context's ``drivers`` start empty: leaves touch drivers only in ``setup()``, so the
    runner fills them in (once the robots are connected) before setting the tree up.
    """

    path: Path
    root: py_trees.behaviour.Behaviour
    context: LeafContext


def load_run_tree(path: str | Path, site: Site) -> LoadedTree:
    """Validate and build ``path`` for a run on ``site`` (see :func:`load_tree`)."""
    context = LeafContext(
        drivers={},
        roles=site.roles(),
        spots=site.spots(),
        arms=site.arms(),
        localisation_sd_m=site.localisation_sd_m(),
    )
    return LoadedTree(Path(path), load_tree(path, site, context), context)
