"""Shared fixtures: a clean blackboard for every test (py_trees' blackboard is process-global)."""

import py_trees
import pytest


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()
