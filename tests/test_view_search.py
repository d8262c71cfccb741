"""Tests of view-angle planning (behaviours.viewpoint.search_plan)."""

import math

import numpy as np
import pytest

from behaviours.viewpoint.search_plan import (
    best_view,
    circle_travel_m,
    fold_beta,
    plan_view_angles,
    sweep_angles,
    symmetric_angles,
    wrap,
)
from behaviours.viewpoint.view_record import ViewRecord, ViewStatistics


def _view(bearing_rad, d_lower, d_point, decision="below"):
    stats = ViewStatistics(d_optimality=d_point, log10_d=math.log10(d_point), ci95=(d_lower, 2 * d_point))
    return ViewRecord(
        alpha_deg=math.degrees(bearing_rad),
        bearing_rad=bearing_rad,
        n_samples=100,
        decision=decision,
        stats=stats,
    )


def _degenerate(bearing_rad):
    return ViewRecord(
        alpha_deg=math.degrees(bearing_rad),
        bearing_rad=bearing_rad,
        n_samples=100,
        decision="degenerate",
        reason="sample covariance is singular",
    )


def test_sweep_visits_fixed_steps_from_start():
    a = sweep_angles(30.0, 10.0, 360.0)
    assert len(a) == 36
    np.testing.assert_allclose(np.degrees(wrap(np.diff(a))), 10.0)
    assert math.degrees(a[0]) == pytest.approx(30.0)


@pytest.mark.parametrize("seed", range(20))
def test_symmetric_covers_the_90_degrees_of_distinct_views_once(seed):
    rng = np.random.default_rng(seed)
    yaw, bearing = rng.uniform(-math.pi, math.pi, 2)
    plan = symmetric_angles(yaw, bearing, 15.0)
    beta = np.sort(np.degrees(fold_beta(plan, yaw)))
    np.testing.assert_allclose(beta, np.arange(0.0, 90.1, 15.0), atol=1e-6)  # all of [0, 90], each once


@pytest.mark.parametrize("seed", range(20))
def test_symmetric_starts_at_nearest_face_normal_or_diagonal(seed):
    rng = np.random.default_rng(100 + seed)
    yaw, bearing = rng.uniform(-math.pi, math.pi, 2)
    first = symmetric_angles(yaw, bearing, 15.0)[0]
    assert abs(wrap(first - bearing)) <= math.radians(22.5) + 1e-9
    axis = wrap(first - yaw) / math.radians(45.0)
    assert axis == pytest.approx(round(axis), abs=1e-9)


def test_symmetric_travels_at_most_135_degrees_where_sweep_may_travel_the_circle():
    yaw, bearing, r = 0.2, 1.0, 1.5
    sym = symmetric_angles(yaw, bearing, 10.0)
    assert circle_travel_m(sym, r, start_rad=bearing) <= math.radians(135.0 + 22.5) * r + 1e-9
    assert circle_travel_m(sweep_angles(math.degrees(bearing), 10.0), r) == pytest.approx(
        math.radians(350.0) * r
    )


def test_circle_travel_takes_the_shorter_arc():
    assert circle_travel_m(np.radians([170.0, -170.0]), 2.0) == pytest.approx(math.radians(20.0) * 2.0)


def test_best_view_falls_back_to_max_lower_bound():
    records = [
        _view(0.0, d_lower=2e5, d_point=9e5),  # high estimate, wide interval
        _view(0.5, d_lower=6e5, d_point=8e5),
        _view(1.0, d_lower=4e5, d_point=7e5),
    ]
    choice = best_view(records)
    assert choice.index == 1 and not choice.threshold_met


def test_best_view_returns_the_accepted_view():
    records = [_view(0.0, 9e5, 1e6), _view(0.5, 1.1e6, 2e6, decision="above")]
    choice = best_view(records)
    assert choice.index == 1 and choice.threshold_met


def test_best_view_never_chooses_a_degenerate_view():
    records = [_degenerate(0.0), _view(0.5, 1e3, 2e3), _degenerate(1.0)]
    choice = best_view(records)
    assert choice.index == 1 and choice.record is records[1]


def test_best_view_of_only_degenerate_views_is_an_error():
    with pytest.raises(ValueError, match="no view with a D"):
        best_view([_degenerate(0.0), _degenerate(0.5)])


def test_view_record_round_trips_through_its_report_form():
    for record in (_view(0.5, 1e3, 2e3, decision="above"), _degenerate(1.0)):
        again = ViewRecord.from_json(record.to_json())
        assert again.degenerate is record.degenerate and again.decision == record.decision
        assert again.bearing_rad == pytest.approx(record.bearing_rad) and again.stats == record.stats
    assert (
        _degenerate(1.0).to_json()["above_threshold"] is False
        and "d_optimality" not in _degenerate(1.0).to_json()
    )


def test_plan_view_angles_dispatches_by_strategy_name():
    sym = plan_view_angles("symmetric", object_yaw_rad=0.0, current_bearing_rad=0.1, step_deg=15.0)
    np.testing.assert_allclose(sym, symmetric_angles(0.0, 0.1, 15.0))
    with pytest.raises(ValueError):
        plan_view_angles("spiral", object_yaw_rad=0.0, current_bearing_rad=0.0, step_deg=15.0)
