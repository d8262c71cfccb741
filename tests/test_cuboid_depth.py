"""Depth cuboid fit on analytic renders with D435-like noise."""

import math

import numpy as np
import pytest

from drivers.perception import cuboid_depth as cd
from drivers.perception.cuboid_depth import DepthCuboidEstimator, fit_plane_ransac
from drivers.perception.cuboid_estimator import make_estimator
from sim_stubs.sim.analytic_scene import (
    D435_848,
    Box,
    expected_camera_yaw,
    frame,
    gt_detection,
    noisy,
    scene_at_range,
    yaw_error_deg,
)


@pytest.mark.parametrize("yaw_deg", [0.0, 25.0, 50.0, 75.0])
@pytest.mark.parametrize("plane_known", [True, False])
def test_depth_fit_recovers_dimensions_within_1cm_and_yaw_within_3deg_at_1m(yaw_deg, plane_known):
    scene, x = scene_at_range(D435_848, pitch_deg=35.0, range_m=1.0)
    box = Box(x, 0.04, 0.20, 0.12, 0.10, math.radians(yaw_deg))
    colour, depth = scene.render([box])
    rng = np.random.default_rng(int(yaw_deg))
    est = DepthCuboidEstimator(plane=scene.support_plane() if plane_known else None)
    e = est.estimate(
        frame(colour, noisy(depth, D435_848.fx_px, rng), D435_848), gt_detection(scene, box, margin_px=4)
    )
    assert abs(e.length_m - 0.20) < 0.01 and abs(e.width_m - 0.12) < 0.01 and abs(e.height_m - 0.10) < 0.01
    assert yaw_error_deg(e.yaw_rad, expected_camera_yaw(scene, box)) < 3.0
    centre = scene.to_camera(np.array([box.x_m, box.y_m, box.height_m / 2]))
    assert np.linalg.norm(e.centre.as_array() - centre) < 0.01


def test_depth_fit_outputs_canonical_order_when_the_long_side_faces_away():
    scene, x = scene_at_range(D435_848, pitch_deg=35.0)
    box = Box(x, 0.0, 0.08, 0.18, 0.06, 0.0)  # "width" argument is the longer edge
    colour, depth = scene.render([box])
    e = DepthCuboidEstimator(plane=scene.support_plane()).estimate(
        frame(colour, depth, D435_848), gt_detection(scene, box, 4)
    )
    assert e.length_m == pytest.approx(0.18, abs=0.01) and e.width_m == pytest.approx(0.08, abs=0.01)
    assert (
        yaw_error_deg(e.yaw_rad, expected_camera_yaw(scene, Box(x, 0.0, 0.18, 0.08, 0.06, math.pi / 2))) < 3.0
    )


def test_repeated_estimates_vary_more_at_a_grazing_view_than_a_steep_one():
    def spread(pitch_deg):
        scene, x = scene_at_range(D435_848, pitch_deg)
        box = Box(x, 0.0, 0.20, 0.12, 0.10, math.radians(45))
        colour, depth = scene.render([box])
        det = gt_detection(scene, box, 4)
        est = DepthCuboidEstimator(plane=scene.support_plane())
        rng = np.random.default_rng(7)
        s = [
            est.estimate(frame(colour, noisy(depth, D435_848.fx_px, rng), D435_848, k), det)
            for k in range(12)
        ]
        dims = np.array([(e.length_m, e.width_m, e.height_m) for e in s])
        return float(np.linalg.norm(dims.std(axis=0)))

    assert spread(15.0) > 2.0 * spread(60.0)


def test_ransac_plane_matches_the_table():
    scene, _ = scene_at_range(D435_848, 35.0)
    _, depth = scene.render([])
    v, u = np.mgrid[0:480:8, 0:848:8]
    z = depth[::8, ::8]
    pts = np.stack([(u - 424) / 447 * z, (v - 240) / 447 * z, z], -1).reshape(-1, 3)
    plane = fit_plane_ransac(pts[pts[:, 2] > 0])
    truth = scene.support_plane()
    assert plane.normal @ truth.normal > math.cos(math.radians(0.5))
    assert plane.offset_m == pytest.approx(truth.offset_m, abs=0.002)


def test_factory_builds_by_site_file_name_and_rejects_unknown():
    assert make_estimator("depth").method == "depth"
    with pytest.raises(ValueError, match="cuboid_method"):
        make_estimator("lidar")


def test_box_hidden_behind_a_taller_nearer_object_is_a_missed_frame_not_an_invalid_estimate():
    # Seen in the simulated lab at 330 deg: the bottle in front of the box made the side faces'
    # extents cross and the fit had zero width, which failed the whole sampling command.
    scene, x = scene_at_range(D435_848, pitch_deg=20.0, range_m=1.0)
    box = Box(x, 0.0, 0.08, 0.07, 0.125, 0.3)
    bottle = Box(x - 0.10, 0.0, 0.06, 0.06, 0.205, 0.0)
    colour, depth = scene.render([box, bottle])
    est = DepthCuboidEstimator(plane=scene.support_plane())
    assert est.estimate(frame(colour, depth, D435_848), gt_detection(scene, box, 2)) is None


def test_taller_object_behind_the_box_inside_its_detection_box_is_left_out_of_the_fit():
    scene, x = scene_at_range(D435_848, pitch_deg=20.0, range_m=1.0)
    box = Box(x, 0.0, 0.08, 0.07, 0.125, 0.3)
    behind = Box(x + 0.15, 0.0, 0.06, 0.06, 0.205, 0.0)
    colour, depth = scene.render([box, behind])
    e = DepthCuboidEstimator(plane=scene.support_plane()).estimate(
        frame(colour, noisy(depth, D435_848.fx_px, np.random.default_rng(3)), D435_848),
        gt_detection(scene, box, 2),
    )
    assert abs(e.length_m - 0.08) < 0.01 and abs(e.width_m - 0.07) < 0.01 and abs(e.height_m - 0.125) < 0.01


def _yaw_of_faces_float64(side_uv):
    """The yaw search as first written, all in float64 (2 deg steps): the specification of
    _yaw_of_faces."""
    pts = side_uv[:: max(1, len(side_uv) // 300)]
    th = np.arange(0.0, math.pi / 2, math.radians(2.0))
    c, s = np.cos(th), np.sin(th)
    a = c[:, None] * pts[:, 0] + s[:, None] * pts[:, 1]
    b = -s[:, None] * pts[:, 0] + c[:, None] * pts[:, 1]
    a_ends = np.percentile(a, (2.0, 98.0), axis=1)[..., None]
    b_ends = np.percentile(b, (2.0, 98.0), axis=1)[..., None]
    d = np.minimum(np.abs(a - a_ends)[:, None], np.abs(b - b_ends)[None])
    mid = d.shape[-1] // 2
    return float(th[int(np.argmin(np.partition(d, mid, axis=-1)[..., mid].min(axis=(0, 1))))])


def test_the_yaw_search_picks_exactly_the_yaw_a_float64_search_picks():
    # Its float32 pre-selection must not change the seed, ties included (points on a coarse grid).
    rng = np.random.default_rng(7)
    for trial in range(600):
        n = int(rng.integers(40, 400))
        if trial % 2:
            uv = np.round(rng.uniform(-0.05, 0.05, (n, 2)), 2) + [0.0, 0.8]
        else:
            s = rng.uniform(0.0, 0.1, n)
            faces = np.where((rng.random(n) < 0.5)[:, None], np.c_[s, 0 * s], np.c_[0 * s, s])
            yaw = rng.uniform(0.0, math.pi / 2)
            rot = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
            uv = (faces + rng.normal(0.0, 0.002, (n, 2))) @ rot + [0.0, 0.8]
        assert cd._yaw_of_faces(uv) == _yaw_of_faces_float64(uv), trial
