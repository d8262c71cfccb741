"""Single-image cuboid: CubeSLAM-style on clean analytic renders, and the outline fits (box or
cylinder, decided from the image) on noisy frames of the simulated camera chain."""

import math

import cv2
import numpy as np
import pytest

from benchmarks.accuracy import Case, case_frames
from drivers.perception.cuboid_estimator import make_estimator
from drivers.perception.cuboid_monocular import (
    MonocularCuboidEstimator,
    _channel_norm,
    _cross,
    shading_contrast,
    signed_distance_convex,
)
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


# ---- on frames of the simulated camera chain (renderer with colour noise -> RealSense device) ----

BOTTLE = Case("cylinder", (0.06, 0.06, 0.205), 1.0, 0.0, 0.0)
FACE_ON_BOX = Case("box", (0.08, 0.07, 0.125), 1.0, 0.0, 0.0)


def _centre_error_m(fit, T, truth):
    c = fit.estimate.centre
    return T[:3, :3] @ np.array([c.x_m, c.y_m, c.z_m]) + T[:3, 3] - truth


def test_monocular_fits_the_bottle_from_its_silhouette_within_2mm():
    # Exact boxes: this test is about the silhouette fit (the detector's jitter is the tests
    # of the box's edges below).
    frames, plane, T, truth = case_frames(BOTTLE, 1, exact_boxes=True)
    fit = MonocularCuboidEstimator(plane).fit(*frames[0])
    assert fit.info["primitive"] == "cylinder"
    assert fit.estimate.width_m == pytest.approx(0.06, abs=0.002)
    assert fit.estimate.length_m == pytest.approx(0.06, abs=0.002)
    assert fit.estimate.height_m == pytest.approx(0.205, abs=0.002)
    assert np.linalg.norm(_centre_error_m(fit, T, truth)) < 0.002


def test_monocular_fits_a_face_on_box_within_3mm():
    # Exact boxes, as for the bottle.
    frames, plane, T, truth = case_frames(FACE_ON_BOX, 1, exact_boxes=True)
    fit = MonocularCuboidEstimator(plane).fit(*frames[0])
    assert fit.info["primitive"] == "box"
    assert not fit.info["ill_posed"]
    assert fit.estimate.length_m == pytest.approx(0.08, abs=0.003)
    assert fit.estimate.width_m == pytest.approx(0.07, abs=0.003)
    assert np.linalg.norm(_centre_error_m(fit, T, truth)) < 0.003


@pytest.mark.parametrize(
    "case",
    [
        BOTTLE,
        Case("cylinder", (0.08, 0.08, 0.09), 1.3, 0.0, 2.0),
        FACE_ON_BOX,
        Case("box", (0.07, 0.05, 0.20), 1.0, math.pi / 4, 0.0),
    ],
    ids=lambda c: c.name(),
)
def test_the_image_decides_between_box_and_cylinder_not_the_label(case):
    (frame_det,), plane, _, _ = case_frames(case, 1)
    assert frame_det[1].label == "target"  # the same label for every shape
    assert MonocularCuboidEstimator(plane).fit(*frame_det).info["primitive"] == case.shape


def test_repeated_frames_of_a_still_bottle_give_differing_monocular_estimates():
    frames, plane, _, _ = case_frames(BOTTLE, 3)
    mono = MonocularCuboidEstimator(plane)
    ests = [mono.estimate(f, d) for f, d in frames]
    assert len({(e.width_m, e.centre.x_m, e.centre.z_m) for e in ests}) == 3


def test_monocular_edges_come_from_the_image_not_the_detector_box():
    (frame_det,), plane, _, _ = case_frames(BOTTLE, 1)
    f, d = frame_det
    mono = MonocularCuboidEstimator(plane)
    a = mono.estimate(f, d)
    b = d.box
    shifted = d.model_copy(
        update={
            "box": b.model_copy(update={"x1_px": b.x1_px - 2, "x2_px": b.x2_px + 1, "y2_px": b.y2_px + 2})
        }
    )
    c = mono.estimate(f, shifted)
    assert abs(c.width_m - a.width_m) < 0.0005
    assert abs(c.centre.z_m - a.centre.z_m) < 0.0005


def test_a_detector_box_inside_the_outline_gives_the_tight_boxs_fit():
    # The detector's box jitters by 1.5 px per edge (docs/sim_camera.md); 2 px inside the object
    # on every side, within the 4 px the outline is searched around the box, the face-on box's
    # top face (a band a few rows high, the only edge that fixes its depth) must still be seen.
    (frame_det,), plane, T, truth = case_frames(FACE_ON_BOX, 1, exact_boxes=True)
    f, d = frame_det
    b = d.box
    inside = b.model_copy(
        update={"x1_px": b.x1_px + 2, "y1_px": b.y1_px + 2, "x2_px": b.x2_px - 2, "y2_px": b.y2_px - 2}
    )
    mono = MonocularCuboidEstimator(plane)
    tight, shrunk = mono.fit(f, d), mono.fit(f, d.model_copy(update={"box": inside}))
    assert not shrunk.info["ill_posed"]
    for name in ("length_m", "width_m", "height_m"):
        assert getattr(shrunk.estimate, name) == pytest.approx(getattr(tight.estimate, name), abs=0.0005)
    assert np.linalg.norm(_centre_error_m(shrunk, T, truth) - _centre_error_m(tight, T, truth)) < 0.0005


@pytest.mark.parametrize("dy_px", [1.0, -1.0])
def test_a_pixel_of_box_jitter_leaves_the_rows_a_tall_objects_fit_sees(dy_px):
    # The bottle is taller than max_lines rows, so every second row is fitted: which ones must
    # be fixed in the image, or a 1 px move of the box's top edge swaps them all and the
    # repeated estimates take a few discrete values set by the detector's jitter.
    (frame_det,), plane, _, _ = case_frames(BOTTLE, 1, exact_boxes=True)
    f, d = frame_det
    mono = MonocularCuboidEstimator(plane)
    moved = d.model_copy(update={"box": d.box.model_copy(update={"y1_px": d.box.y1_px + dy_px})})
    a, b = mono.estimate(f, d), mono.estimate(f, moved)
    assert abs(b.height_m - a.height_m) < 5e-5
    assert abs(b.centre.z_m - a.centre.z_m) < 5e-5


def test_monocular_reports_the_spread_of_its_centre_and_width():
    (frame_det,), plane, _, _ = case_frames(BOTTLE, 1)
    e = MonocularCuboidEstimator(plane).estimate(*frame_det)
    assert 0.0 < e.centre_sd_m < 0.003
    assert 0.0 < e.width_sd_m < 0.003


def test_a_face_on_box_with_its_top_out_of_sight_is_flagged_ill_posed():
    # 42 cm tall on the 25 cm table: the top is above the 60 cm camera, so no edge fixes the depth.
    (frame_det,), plane, _, _ = case_frames(Case("box", (0.08, 0.07, 0.42), 1.0, 0.0, 0.0), 1)
    fit = MonocularCuboidEstimator(plane).fit(*frame_det)
    assert fit.info["ill_posed"]
    assert fit.estimate.centre_sd_m > 0.005


def test_signed_distance_to_a_convex_polygon_is_negative_inside():
    square = np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 2.0], [2.0, 0.0]])
    d = signed_distance_convex(square, np.array([[1.0, 1.0], [3.0, 1.0], [1.0, -0.5]]))
    assert d == pytest.approx([-1.0, 1.0, 0.5])


def _shading_by_rows(image, rows, inset_px=1.5):
    """shading_contrast's definition, row by row (as it was written before it was vectorised)."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float64)
    res, diffs = [], []
    for r, xl, xr in rows:
        a, b = int(math.ceil(xl + inset_px)), int(math.floor(xr - inset_px)) + 1
        if b - a < 8 or int(r) + 1 >= grey.shape[0]:
            continue
        g = grey[int(r), a:b]
        n = len(g)
        c1, c2 = np.cumsum(g), np.cumsum(g * g)
        k = np.arange(1, n)
        sse = (c2[k - 1] - c1[k - 1] ** 2 / k) + ((c2[-1] - c2[k - 1]) - (c1[-1] - c1[k - 1]) ** 2 / (n - k))
        res.append(math.sqrt(max(float(sse.min()), 0.0) / n))
        diffs.append(np.abs(grey[int(r) + 1, a:b] - g))
    sigma = max(float(np.median(np.concatenate(diffs))) / (0.6745 * math.sqrt(2.0)), 0.5)
    return float(np.median(res)) / sigma


def test_shading_contrast_is_the_best_two_level_fit_per_row_over_the_column_noise():
    # A flat face beside a shaded one, with noise; rows of different lengths, one too short.
    rng = np.random.default_rng(4)
    x = np.arange(120)
    level = np.where(x < 50, 90.0, 60.0 + 80.0 * np.sin(np.clip(x - 50, 0, 60) / 60 * math.pi))
    grey = np.clip(level[None, :] + rng.normal(0, 2.0, (60, 120)), 0, 255).astype(np.uint8)
    image = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    rows = np.array([[r, 10.4 + r % 7, 100.6 - r % 5] for r in range(5, 50)] + [[52.0, 30.0, 37.0]])
    assert shading_contrast(image, rows) == _shading_by_rows(image, rows)
    assert shading_contrast(image, rows[:1]) == _shading_by_rows(image, rows[:1])


def test_the_hand_written_cross_product_and_channel_norm_are_numpys_to_the_last_bit():
    rng = np.random.default_rng(5)
    for n in (1, 16, 33):
        a, b = rng.standard_normal(3), rng.standard_normal((n, 3))
        np.testing.assert_array_equal(_cross(a, b), np.cross(a, b))
        np.testing.assert_array_equal(_cross(b, a), np.cross(b, a))
    g = rng.normal(0, 300, (40, 50, 3)).astype(np.float32)
    np.testing.assert_array_equal(_channel_norm(g), np.sqrt((g * g).sum(-1)))
