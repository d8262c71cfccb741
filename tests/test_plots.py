"""Figures: wrapped angles, colours that match the drawn threshold, the rule stated, a map in every record."""

import json
import warnings

import pytest

from orchestrator.cli.main import main
from orchestrator.records.figures import (
    decision_rule_text,
    plot_d_by_view,
    plot_map,
    view_positions,
    wrap_angles_deg,
)
from orchestrator.runs.calibrate import judged_against
from tests.stub_tree import PAPER_TREE


def test_views_either_side_of_zero_plot_next_to_each_other():
    assert wrap_angles_deg([358.757, 8.0, 18.0]) == pytest.approx([-1.243, 8.0, 18.0])


def test_a_sweep_over_most_of_the_circle_stays_in_0_to_360():
    assert wrap_angles_deg([0.0, 90.0, 180.0, 270.0]) == [0.0, 90.0, 180.0, 270.0]


def test_calibration_colours_come_from_the_suggested_threshold_not_the_trees():
    # The evaluation tree's threshold (1e300) makes every view 'below'.
    views = [
        {"alpha_deg": a, "n_samples": 10, "d_optimality": d, "decision": "below", "above_threshold": False}
        for a, d in ((0, 1e5), (30, 3e6))
    ]
    judged = judged_against({"viewpoints": views, "view_search": {"threshold": 1e300}}, 1e6)
    assert [v["decision"] for v in judged["viewpoints"]] == ["below", "above"]
    assert judged["view_search"]["threshold"] == 1e6


def test_the_calibration_trees_never_passed_threshold_is_not_drawn(tmp_path):
    # Its 1e300 on a log axis overflowed matplotlib (a RuntimeWarning on every calibration).
    views = [
        {"alpha_deg": a, "n_samples": 10, "d_optimality": d, "decision": "below"}
        for a, d in ((0, 1e5), (30, 3e6))
    ]
    report = {"viewpoints": views, "view_search": {"threshold": 1e300, "decision_rule": "point"}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert plot_d_by_view(report, tmp_path / "d.png").exists()


def test_legend_states_the_sequential_rule_and_its_indifference_zone():
    text = decision_rule_text(
        {
            "decision_rule": "sequential",
            "threshold": 1e6,
            "false_above_rate": 0.05,
            "false_below_rate": 0.05,
            "indifference": 1.414,
        }
    )
    assert "indifference zone [1e+06/1.414, 1e+06x1.414]" in text and "0.05" in text
    assert "D >= 1e+06" in decision_rule_text({"decision_rule": "point", "threshold": 1e6})


def test_every_run_record_has_a_map_with_the_robots_paths_and_the_spots(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["run", str(PAPER_TREE), "--stub", "--rate", "50", "--quiet", "--record", str(rec)]) == 0
    report = json.loads((rec / "report.json").read_text())
    assert set(report["spots"]) == {"A", "B"}
    assert len(report["paths"]["monitor"]) >= 3  # start, and the views it drove to
    assert (rec / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Each measured view is placed where the monitor stood, on its bearing from the target.
    placed = view_positions(report)
    assert len(placed) == len(report["viewpoints"])
    (rec / "map.png").unlink()
    assert plot_map(report, rec / "map.png").exists()


def test_a_single_view_just_short_of_a_full_turn_is_shown_as_a_small_negative_angle():
    assert wrap_angles_deg([358.757]) == pytest.approx([-1.243])
