"""CubeSLAM-style single-image cuboid on clean analytic renders."""

import math

import numpy as np
import pytest

from drivers.perception.cuboid_estimator import make_estimator
from drivers.perception.cuboid_monocular import MonocularCuboidEstimator
from sim_stubs.sim.analytic_scene import VGA, Box, frame, gt_detection, mean_corner_error_px, scene_at_range


@pytest.mark.parametrize("yaw_deg,y_m", [(0.0, 0.0), (20.0, 0.1), (35.0, -0.1), (60.0, 0.05), (80.0, 0.0)])
def test_monocular_projected_corners_match_the_box_within_5px(yaw_deg, y_m):
    scene, x = scene_at_range(VGA, pitch_deg=35.0, range_m=1.0)
    box = Box(x, y_m, 0.20, 0.12, 0.10, math.radians(yaw_deg))
    colour, _ = scene.render([box])
    est = MonocularCuboidEstimator(scene.support_plane())
    fit = est.fit(frame(colour, np.zeros((480, 640), np.float32), VGA), gt_detection(scene, box))
    assert mean_corner_error_px(scene, fit.corners_m, scene.box_corners_camera(box)) < 5.0
    assert fit.info["n_proposals"] > 50


def test_monocular_dimensions_are_metric_through_the_ground_plane():
    scene, x = scene_at_range(VGA, pitch_deg=35.0, range_m=1.0)
    box = Box(x, 0.05, 0.20, 0.12, 0.10, math.radians(30))
    colour, _ = scene.render([box])
    e = MonocularCuboidEstimator(scene.support_plane()).estimate(
        frame(colour, np.zeros((480, 640), np.float32), VGA), gt_detection(scene, box)
    )
    assert e.length_m == pytest.approx(0.20, abs=0.015)
    assert e.width_m == pytest.approx(0.12, abs=0.015)
    assert e.height_m == pytest.approx(0.10, abs=0.015)


def test_monocular_needs_the_support_plane():
    with pytest.raises(ValueError, match="plane"):
        make_estimator("monocular", plane=None)
