"""Cuboid estimates of the whole object on frames from the simulated camera chain (renderer with
depth and colour noise -> RealSense software device -> simulated detector -> estimator), at the
site's monitor camera 1 m from the object: centre and width within the 3 mm target, for the
depth and the monocular method."""

import math

import numpy as np
import pytest

from benchmarks.accuracy import Case, case_frames, measure
from drivers.perception.cuboid_depth import DepthCuboidEstimator
from drivers.perception.cuboid_monocular import MonocularCuboidEstimator

TARGET_M = 0.003
FRAMES = 10


def _bias(case, method="depth", frames=FRAMES):
    err = measure(case, {method: frames})[method]
    assert not np.isnan(err[:, :6]).any(), "the estimator missed a frame"  # column 6: yaw, NaN for a cylinder
    return np.mean(err, axis=0)  # L, W, H, centre along, across, z, yaw


def test_depth_estimate_of_the_bottle_at_1m_is_unbiased_in_centre_and_width():
    bias = _bias(Case("cylinder", (0.06, 0.06, 0.205), 1.0, 0.0, 0.0))
    assert abs(bias[1]) <= TARGET_M, f"width bias {bias[1] * 1000:.1f} mm"
    assert math.hypot(bias[3], bias[4]) <= TARGET_M, f"centre bias {bias[3:5] * 1000} mm"
    assert abs(bias[5]) <= TARGET_M


def test_depth_estimate_of_a_yawed_box_at_1m_is_unbiased_in_centre_and_width():
    bias = _bias(Case("box", (0.07, 0.05, 0.20), 1.0, 0.6, 0.0))
    assert abs(bias[1]) <= TARGET_M, f"width bias {bias[1] * 1000:.1f} mm"
    assert math.hypot(bias[3], bias[4]) <= TARGET_M, f"centre bias {bias[3:5] * 1000} mm"
    assert abs(bias[5]) <= TARGET_M


@pytest.mark.parametrize(
    "case",
    [Case("cylinder", (0.06, 0.06, 0.205), 1.0, 0.0, 0.0), Case("box", (0.07, 0.05, 0.20), 1.0, 0.6, 0.0)],
    ids=lambda c: c.name(),
)
def test_monocular_estimate_at_1m_is_unbiased_in_centre_and_width(case):
    bias = _bias(case, "monocular", frames=3)
    assert abs(bias[1]) <= TARGET_M, f"width bias {bias[1] * 1000:.1f} mm"
    assert math.hypot(bias[3], bias[4]) <= TARGET_M, f"centre bias {bias[3:5] * 1000} mm"
    assert abs(bias[5]) <= TARGET_M


@pytest.mark.parametrize(
    "case, primitive",
    [
        (Case("cylinder", (0.06, 0.06, 0.205), 1.0, 0.0, 0.0), "cylinder"),
        (Case("cylinder", (0.08, 0.08, 0.09), 1.3, 0.0, 2.0), "cylinder"),
        (Case("box", (0.08, 0.07, 0.125), 1.0, 0.0, 0.0), "box"),
        (Case("box", (0.07, 0.05, 0.20), 1.0, 0.6, 0.0), "box"),
    ],
)
def test_the_data_decide_between_box_and_cylinder(case, primitive):
    frames, plane, _, _ = case_frames(case, 5, seed=3)
    est = DepthCuboidEstimator(plane=plane)
    assert [est.fit(f, d).info["primitive"] for f, d in frames] == [primitive] * 5


def test_monocular_estimates_of_repeated_frames_differ_with_colour_noise():
    frames, plane, _, _ = case_frames(Case("box", (0.08, 0.07, 0.125), 1.0, 0.3, 0.0), 6, seed=3)
    mono = MonocularCuboidEstimator(plane)
    ests = [mono.estimate(f, d) for f, d in frames]
    assert all(e is not None for e in ests)
    dims = {(e.length_m, e.width_m, e.height_m, e.centre.x_m) for e in ests}
    assert len(dims) > 1


def test_depth_refuses_a_tall_box_seen_face_on_from_afar_rather_than_fitting_it_too_shallow():
    # 1.3 m away the 7 x 5 x 20 cm box's top face is seen at 6.6 deg and returns almost no depth:
    # only the front face is measured, so its depth along the view is unobserved (it came out 15 mm).
    err = measure(Case("box", (0.07, 0.05, 0.20), 1.3, 0.0, 0.0), {"depth": 3})["depth"]
    assert np.isnan(err[:, 1]).all()


def test_depth_still_fits_a_squat_box_face_on_at_the_same_distance():
    err = measure(Case("box", (0.08, 0.07, 0.125), 1.3, 0.0, 0.0), {"depth": 3})["depth"]
    assert not np.isnan(err[:, 1]).any() and abs(np.mean(err[:, 1])) < 0.008
