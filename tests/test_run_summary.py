"""The lines a run ends with say the outcome, duration, the chosen view, the spot and, in the
simulation, the error against the truth, with angles people can read."""

from __future__ import annotations

import math

import pytest

from orchestrator.records.summary import angle_deg, summary_lines


@pytest.mark.parametrize(
    ("value", "wrap", "shown"),
    [
        (0.000638, 360.0, "0.0°"),
        (359.985, 360.0, "0.0°"),
        (-0.0, 360.0, "0.0°"),
        (-0.02, 180.0, "0.0°"),
        (70.04, 360.0, "70.0°"),
        (-90.0, 360.0, "270.0°"),
        (190.0, 180.0, "-170.0°"),
        (-180.0, 180.0, "180.0°"),
    ],
)
def test_angles_are_wrapped_and_rounded_to_a_tenth_of_a_degree(value, wrap, shown):
    assert angle_deg(value, wrap=wrap) == shown


def test_a_sim_run_summary_names_the_view_the_spot_and_the_error_against_the_truth():
    report = {
        "outcome": "SUCCESS",
        "duration_s": 42.04,
        "ticks": 300,
        "viewpoints": [
            {"alpha_deg": 0.0, "above_threshold": False, "d_optimality": 3e5},
            {"alpha_deg": 70.0, "above_threshold": True, "d_optimality": 2.4e6},
        ],
        "chosen_viewpoint": {"alpha_deg": 70.0, "d_optimality": 2.4e6, "threshold_met": True},
        "placement": {"spot": "B"},
        "placed_at_m": [1.2, 0.8, 0.25],
        "verified": True,
        "verification": {"error_m": 0.004},
        "ground_truth": {
            "error": {
                "centre_horizontal_m": 0.0031,
                "dims_m": [0.001, -0.002, 0.0],
                "yaw_rad": math.radians(-2),
            }
        },
    }
    assert summary_lines(report) == [
        "SUCCESS in 42.0 s (300 ticks)",
        "2 view(s) measured, 1 rejected; chose 70.0°, D = 2.4e+06 cm^-6",
        "placed on spot B, verified 0.4 cm from it",
        "estimate vs truth: centre 0.3 cm off (horizontal), size +1 / -2 / +0 mm (l / w / h), yaw -2.0°",
    ]


def test_a_run_that_chose_a_spot_but_failed_to_place_does_not_say_it_placed():
    report = {"outcome": "FAILURE", "failure_reason": "place failed", "placement": {"spot": "B4"}}
    assert summary_lines(report) == [
        "FAILURE: place failed",
        "chose spot B4; the object was not placed",
    ]


def test_a_failed_run_without_views_says_why_and_nothing_it_does_not_know():
    report = {"outcome": "FAILURE", "ticks": 3, "failure_reason": "no 'bottle' detected"}
    assert summary_lines(report) == ["FAILURE (3 ticks): no 'bottle' detected"]


def test_a_cylinders_chosen_view_is_shown_in_the_unit_of_its_d():
    report = {
        "outcome": "SUCCESS",
        "viewpoints": [
            {"alpha_deg": 0.0, "above_threshold": True, "d_optimality": 1.49e6, "d_unit": "cm^-4"}
        ],
        "chosen_viewpoint": {"alpha_deg": 0.0, "d_optimality": 1.49e6, "threshold_met": True},
    }
    assert summary_lines(report)[1] == "1 view(s) measured, 0 rejected; chose 0.0°, D = 1.49e+06 cm^-4"
