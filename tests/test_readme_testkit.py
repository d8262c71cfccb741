"""The README's test of a tree with the test kit, run as written (and checked to be the README's)."""

import inspect
from pathlib import Path

import pytest

from orchestrator.testkit import TreeTest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _in_the_repo(monkeypatch):
    monkeypatch.chdir(REPO)  # the README's paths are relative to the repository, as a user runs it


def test_the_paper_tree_places_the_bottle_on_the_vacant_spot():
    t = TreeTest("trees/paper_original.xml")  # stub robots in the paper's lab, sites/sim_lab.yaml
    assert t.tick() == "RUNNING" and t.status("detect_target") == "SUCCESS"
    assert t.status("sweep_viewpoints") == "RUNNING" and t.status("grasp_short_edge") == "IDLE"
    t.tick_until("sweep_viewpoints", "SUCCESS")
    assert t.report["chosen_viewpoint"]["alpha_deg"] == 70.0
    assert t.run() == "SUCCESS"
    assert t.blackboard("spot") == "B"


def test_the_readme_shows_this_test_as_it_is_here():
    source = inspect.getsource(test_the_paper_tree_places_the_bottle_on_the_vacant_spot)
    assert source in (REPO / "README.md").read_text()
