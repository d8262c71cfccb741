"""Geometric tabletop detector on analytic renders of a box and a cylinder."""

import math

import numpy as np

from drivers.perception.tabletop_detector import TabletopDetector
from sim_stubs.sim.analytic_scene import VGA, Box, Cylinder, frame, gt_detection, noisy, scene_at_range


def _scene():
    scene, x = scene_at_range(VGA, 35.0)
    box = Box(x, 0.15, 0.15, 0.10, 0.08, math.radians(20))
    cyl = Cylinder(x + 0.05, -0.15, 0.04, 0.12)
    colour, depth = scene.render([box, cyl])
    return scene, box, cyl, colour, noisy(depth, VGA.fx_px, np.random.default_rng(3))


def test_detects_a_box_and_a_cylinder_with_boxes_around_them():
    scene, box, cyl, colour, depth = _scene()
    dets = TabletopDetector().detect(frame(colour, depth, VGA))
    assert len(dets) == 2
    truth = gt_detection(scene, box).box
    # The box detection (left in the image: +y_T is the camera's left) covers the true box.
    left = min(dets, key=lambda d: d.box.x1_px).box
    assert abs(left.x1_px - truth.x1_px) < 6 and abs(left.x2_px - truth.x2_px) < 6
    assert abs(left.y1_px - truth.y1_px) < 6
    # The lowest min_height_m (1.2 cm, ~7 px here) is indistinguishable from the table.
    assert 0 <= truth.y2_px - left.y2_px < 10


def test_cylinder_centre_is_on_its_surface_facing_the_camera():
    scene, box, cyl, colour, depth = _scene()
    right = max(TabletopDetector().detect(frame(colour, depth, VGA)), key=lambda d: d.box.x1_px)
    axis = scene.to_camera(np.array([cyl.x_m, cyl.y_m, cyl.height_m / 2]))
    # Median of visible points: between the axis and the near surface, at mid height.
    assert np.linalg.norm(right.centre.as_array() - axis) < cyl.radius_m + 0.02


def test_empty_table_gives_no_detections_with_known_plane():
    scene, _ = scene_at_range(VGA, 35.0)
    colour, depth = scene.render([])
    depth = noisy(depth, VGA.fx_px, np.random.default_rng(5))
    assert TabletopDetector(plane=scene.support_plane()).detect(frame(colour, depth, VGA)) == []
