"""The real pyrealsense2 pipeline (syncer, rs.align, filters) on a software device."""

import numpy as np
import pytest

from drivers.camera_types import CameraIntrinsics
from drivers.hardware.realsense_camera import RealSenseCapture
from drivers.hardware.software_camera import SoftwareCamera

INTR = CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)


def _scene(rng):
    depth = np.full((480, 640), 1.0, np.float32)
    depth[100:200, 300:400] = 0.8
    colour = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    return colour, depth


def test_capture_returns_si_depth_colour_intrinsics_and_stamps():
    rng = np.random.default_rng(0)
    cam = SoftwareCamera(INTR)
    with cam.capture() as cap:
        colour, depth = _scene(rng)
        cam.push(colour, depth, stamp_s=12.5, frame_number=7)
        f = cap.read()
    assert f.frame_number == 7
    assert f.stamp_s == pytest.approx(12.5)
    assert f.intrinsics == INTR
    assert cap.depth_scale_m == pytest.approx(0.001)
    np.testing.assert_array_equal(f.colour, colour)
    assert f.depth_m.dtype == np.float32
    assert f.depth_m[150, 350] == pytest.approx(0.8, abs=1e-6)
    assert f.depth_m[400, 100] == pytest.approx(1.0, abs=1e-6)


def test_successive_frames_keep_their_order_and_numbers():
    rng = np.random.default_rng(1)
    cam = SoftwareCamera(INTR)
    with cam.capture() as cap:
        numbers = []
        for k in range(4):
            colour, depth = _scene(rng)
            cam.push(colour, depth, stamp_s=1.0 + k / 30)
            numbers.append(cap.read().frame_number)
    assert numbers == sorted(numbers) and len(set(numbers)) == 4


def test_align_shifts_depth_by_the_registered_baseline():
    # 5 cm depth->colour offset: a depth edge at 1 m moves by f * b / z = 30 px in colour.
    cam = SoftwareCamera(INTR, depth_to_colour_m=(0.05, 0.0, 0.0))
    depth = np.full((480, 640), 1.0, np.float32)
    depth[:, 320:] = 0.0
    with cam.capture() as cap:
        cam.push(np.zeros((480, 640, 3), np.uint8), depth, 1.0)
        f = cap.read()
    last_valid = int(np.nonzero(f.depth_m[240] > 0)[0].max())
    assert abs(last_valid - (319 + 30)) <= 2


def test_hole_filling_filter_fills_missing_depth():
    depth = np.full((480, 640), 1.0, np.float32)
    depth[200:210, 300:310] = 0.0
    cam = SoftwareCamera(INTR)
    with cam.capture(filters=("spatial", "temporal", "hole_filling")) as cap:
        cam.push(np.zeros((480, 640, 3), np.uint8), depth, 1.0)
        f = cap.read()
    assert (f.depth_m[200:210, 300:310] > 0.9).all()


def test_unknown_filter_name_is_rejected():
    with pytest.raises(ValueError, match="unknown"):
        RealSenseCapture(filters=("median",))


def test_read_times_out_without_frames():
    cam = SoftwareCamera(INTR)
    with cam.capture(timeout_s=0.1) as cap, pytest.raises(RuntimeError, match="no frameset"):
        cap.read()
