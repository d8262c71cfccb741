"""The preliminary evaluation: D at a few views and a suggested threshold."""

import dataclasses
import json
import re
from pathlib import Path

import pytest
import yaml

from behaviours.viewpoint.view_record import ViewRecord, ViewStatistics
from orchestrator.cli.main import main
from orchestrator.errors import UserError
from orchestrator.runs.calibrate import (
    DEFAULT_POLICY_TREE,
    read_calibration,
    suggest_pooled_threshold,
    suggest_tail_kappa,
    suggest_threshold,
    table,
    threshold_in_shape_units,
    uncalibrated_tails_warning,
)


def _view(alpha, d, lo):
    stats = ViewStatistics(d_optimality=d, log10_d=0.0, ci95=(lo, d * 1.2))
    return ViewRecord(alpha_deg=alpha, bearing_rad=0.0, n_samples=1000, decision="below", stats=stats)


def test_threshold_lies_between_the_typical_view_and_the_best_views_lower_bound():
    views = [_view(0, 1e4, 8e3), _view(30, 4e5, 3e5), _view(60, 2e4, 1.5e4), _view(90, 1e4, 8e3)]
    threshold, why = suggest_threshold(views)
    assert 1.5e4 < threshold < 3e5
    assert threshold == pytest.approx((1.5e4 * 3e5) ** 0.5)  # median of D is 1.5e4
    assert "at 30 deg" in why


def test_views_that_do_not_differ_get_the_best_lower_bound():
    views = [_view(0, 1e5, 9e4), _view(30, 1.1e5, 9.5e4)]
    threshold, why = suggest_threshold(views)
    assert threshold == 9.5e4 and "not clearly different" in why


def test_degenerate_views_are_left_out_of_the_suggestion_and_shown_in_the_table():
    degenerate = ViewRecord(
        alpha_deg=60,
        bearing_rad=0.0,
        n_samples=1000,
        decision="degenerate",
        reason="sample covariance is singular",
    )
    views = [_view(0, 1e5, 9e4), degenerate, _view(30, 1.1e5, 9.5e4)]
    assert suggest_threshold(views)[0] == 9.5e4
    assert "60.0  1000 degenerate: sample covariance is singular" in table(views)


def test_tail_kappa_is_the_sample_weighted_mean_of_the_views_point_estimates():
    def view(alpha, n, kappa):
        stats = ViewStatistics(
            d_optimality=1e5, log10_d=5.0, ci95=(9e4, 1.1e5), decision_details={"kurtosis_kappa_point": kappa}
        )
        return ViewRecord(alpha_deg=alpha, bearing_rad=0.0, n_samples=n, decision="below", stats=stats)

    degenerate = ViewRecord(alpha_deg=60, bearing_rad=0.0, n_samples=1000, decision="degenerate")
    assert suggest_tail_kappa([view(0, 1000, 0.2), view(30, 3000, 0.6), degenerate]) == pytest.approx(0.5)


def test_calibrate_on_the_stub_world_prints_views_and_a_suggestion(tmp_path, capsys):
    assert main(["calibrate", "--stub", "--samples", "200", "--record", str(tmp_path / "cal")]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if re.match(r"^\s+\d+\.\d\s+200\s", line)]
    assert [float(r[0]) for r in rows] == [0.0, 30.0, 60.0, 90.0]  # the paper's four views
    assert "suggested threshold: D =" in out
    # One meaning of the threshold: D is measured as the tree that will use it measures it, and said so.
    assert (
        "D measured with the policy of cooperative_pick_place.xml node 'find_view' (and 'find_view_again', "
        "which measure D the same way): covariance=robust" in out
    )
    assert "d_threshold_cm6:" in out and "# for cooperative_pick_place.xml node 'find_view'" in out
    # The camera's tails are measured on the same long views and go to the site with the threshold.
    assert re.search(
        r"calibration: \{d_threshold_cm6: [0-9.e+]+, tail_kappa: [0-9.e+-]+, cuboid_method: depth\}", out
    )
    assert 'covariance="robust"' in (tmp_path / "cal" / "calibrate.xml").read_text()
    assert (tmp_path / "cal" / "calibrate.xml").exists() and (tmp_path / "cal" / "d_by_view.png").exists()
    assert "spotter calibrate:" not in out  # progress goes to stderr, results to stdout


def test_calibrate_reports_progress_while_it_samples_and_each_view_when_done(tmp_path, capsys):
    assert main(["calibrate", "--stub", "--samples", "200", "--record", str(tmp_path / "cal")]) == 0
    err = capsys.readouterr().err
    done = re.findall(
        r"spotter calibrate: \[\s*\d+ s\] view (\d)/4 \(alpha (\d+) deg\) done: 200 samples, D = ", err
    )
    assert done == [("1", "0"), ("2", "30"), ("3", "60"), ("4", "90")]
    assert re.search(r"view 1/4: .*\[\s*\d+%: \d+/\d+ ", err)  # a line while the first view samples


def test_a_run_warns_when_a_sequential_sweep_takes_its_tail_kappa_from_a_site_without_one():
    tree = DEFAULT_POLICY_TREE
    assert "no calibration.tail_kappa" in uncalibrated_tails_warning(tree, None)
    assert uncalibrated_tails_warning(tree, 0.0) == ""  # calibrated as Gaussian: nothing to say
    assert uncalibrated_tails_warning(tree.parent / "paper_original.xml", None) == ""  # the point rule


def test_a_cylinders_views_are_mapped_to_cm6_before_the_threshold_is_suggested():
    # A cylinder's D is over (diameter, height), cm^-4; the site's threshold is in cm^-6.
    def cylinder(alpha, d, lo):
        stats = ViewStatistics(
            d_optimality=d, log10_d=0.0, ci95=(lo, d * 1.2), decision_details={"parameters": ["d", "h"]}
        )
        return ViewRecord(alpha_deg=alpha, bearing_rad=0.0, n_samples=1000, decision="below", stats=stats)

    views = [cylinder(0, 1e4, 8e3), cylinder(30, 4e5, 3e5), cylinder(60, 2e4, 1.5e4)]
    threshold, _ = suggest_threshold(views)
    assert threshold == pytest.approx(((2e4) ** 1.5 * (3e5) ** 1.5) ** 0.5)


def test_the_table_states_each_views_d_in_its_shapes_unit_and_the_threshold_mapped_to_it():
    # The bottle's D is over (diameter, height): cm^-4 in the table, with the cm^-6 it stands for.
    stats = ViewStatistics(
        d_optimality=1e4,
        log10_d=4.0,
        ci95=(8e3, 1.2e4),
        decision_details={"parameters": ["diameter", "height"], "primitive": "cylinder"},
    )
    views = [ViewRecord(alpha_deg=0, bearing_rad=0.0, n_samples=300, decision="below", stats=stats)]
    header, row = table(views).splitlines()
    assert "cm^-6" not in header.split("as")[0]  # the D column has no unit of its own
    assert row.split()[2:4] == ["1e+04", "cm^-4"] and row.split()[-1] == "1e+06"
    assert threshold_in_shape_units(views, 1e6) == (
        "the cylinder's D is over its 2 parameters (diameter, height), in cm^-4: "
        "a sweep compares its views with 1e+06^(2/3) = 1e+04 cm^-4"
    )
    box = _view(0, 1e6, 9e5)
    assert threshold_in_shape_units([box], 1e6) == "" and table([box]).splitlines()[1].split()[3] == "cm^-6"


def _placement(best, typical):
    # One placement's evaluation: a typical view and a best one whose lower bound is 0.8 of it.
    return [_view(0, typical, typical * 0.8), _view(30, best, best * 0.8), _view(60, typical, typical * 0.8)]


def test_a_pooled_threshold_is_the_low_quantile_of_the_placements_own_thresholds():
    bests = [1e5, 2e5, 3e5, 4e5, 5e5]
    placements = {f"seed {i}": _placement(b, b / 10) for i, b in enumerate(bests)}
    own = sorted(suggest_threshold(views)[0] for views in placements.values())
    threshold, why = suggest_pooled_threshold(placements, quantile=0.25)
    assert threshold == pytest.approx(own[1])  # 0.25 of the way through five: the second lowest
    assert threshold < suggest_threshold(placements["seed 2"])[0]  # below one placement's own
    assert "25% quantile of 5 placements' own thresholds" in why and "at seed 0" in why


def test_a_placement_without_two_views_with_a_d_is_left_out_of_the_pool_and_said_so():
    degenerate = ViewRecord(alpha_deg=0, bearing_rad=0.0, n_samples=10, decision="degenerate")
    placements = {"a": _placement(1e5, 1e4), "b": _placement(2e5, 2e4), "c": [degenerate]}
    threshold, why = suggest_pooled_threshold(placements)
    assert threshold < suggest_threshold(placements["b"])[0]
    assert "1 placement(s) with fewer than two views with a D left out" in why
    with pytest.raises(ValueError, match="at least two are needed"):
        suggest_pooled_threshold({"a": placements["a"], "c": [degenerate]})


def test_a_refused_view_does_not_set_the_bar():
    # An occluded view's robust D can be high; the sweep never certifies it, so it is not the best.
    hidden = dataclasses.replace(
        _view(90, 1e7, 9e6), refused="target occluded or truncated in 60 % of frames"
    )
    views = [_view(0, 1e5, 9e4), _view(30, 1.1e5, 9.5e4), hidden]
    assert suggest_threshold(views)[0] == 9.5e4
    assert table(views).splitlines()[-1].endswith("refused: target occluded or truncated in 60 % of frames")
    assert table(views).splitlines()[-1].endswith("refused: target occluded or truncated in 60 % of frames")


def test_calibrate_over_seeds_pools_them_into_one_threshold_a_later_calibration_can_pool(tmp_path, capsys):
    args = ["calibrate", "--stub", "--samples", "100", "--seeds", "0-2", "--record", str(tmp_path / "a")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert [line for line in out.splitlines() if line.startswith("seed ")] == [
        "seed 0:",
        "seed 1:",
        "seed 2:",
    ]
    assert "quantile of 3 placements' own thresholds" in out
    assert all((tmp_path / "a" / f"seed-{i}" / "d_by_view.png").exists() for i in range(3))
    assert (
        main(
            [
                "calibrate",
                "--stub",
                "--samples",
                "100",
                "--seed",
                "5",
                "--pool",
                str(tmp_path / "a"),
                "--record",
                str(tmp_path / "b"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "a seed 1 (pooled):" in out and "quantile of 4 placements' own thresholds" in out


def test_pooling_a_directory_that_is_not_a_calibration_names_the_file(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    assert main(["calibrate", "--stub", "--pool", str(tmp_path / "x"), "--record", str(tmp_path / "c")]) == 2
    assert f"{tmp_path / 'x' / 'report.json'}: not a calibration record" in capsys.readouterr().err


def test_seeds_place_the_object_only_in_a_simulated_or_stub_world(capsys):
    assert main(["calibrate", "--site", "sites/sim_lab.yaml", "--seeds", "1-2"]) == 2
    assert "--seeds" in capsys.readouterr().err


def _site_with_monocular_monitor(tmp_path: Path) -> Path:
    site = yaml.safe_load(Path("sites/sim_lab.yaml").read_text())
    site["robots"]["monitor"]["perception"] = {"cuboid_method": "monocular"}
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(site))
    return path


def test_a_run_is_refused_when_the_threshold_was_calibrated_with_another_cuboid_method(tmp_path, capsys):
    site = _site_with_monocular_monitor(tmp_path)  # still calibration.cuboid_method: depth
    args = [
        "run",
        "--stub",
        "--site",
        str(site),
        "trees/cooperative_pick_place.xml",
        "--record",
        str(tmp_path / "r"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert (
        f"{site}:robots.monitor.perception.cuboid_method: is 'monocular', but calibration.cuboid_method"
        in err
    )
    assert "Traceback" not in err


def test_calibrate_records_the_cuboid_method_and_refuses_to_pool_views_of_another(tmp_path, capsys):
    assert main(["calibrate", "--stub", "--samples", "100", "--record", str(tmp_path / "a")]) == 0
    summary = tmp_path / "a" / "calibration.json"
    assert json.loads(summary.read_text())["cuboid_method"] == "depth"
    assert read_calibration(tmp_path / "a", "depth")  # the same method pools
    with pytest.raises(UserError, match="views measured with the 'depth' method cannot be pooled"):
        read_calibration(tmp_path / "a", "monocular")
