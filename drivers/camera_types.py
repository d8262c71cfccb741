"""RGB-D frame and camera-intrinsics types shared by the camera drivers, perception and the
simulation (no device library here: pyrealsense2 conversions live in
:mod:`drivers.hardware.realsense_camera`)."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the colour image (depth is aligned to it), pixels."""

    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    width_px: int
    height_px: int

    def matrix(self) -> np.ndarray:
        """3x3 camera matrix K, pixels."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])


@dataclasses.dataclass(frozen=True)
class RGBDFrame:
    """One synchronised colour + depth capture.

    Attributes:
        colour: (H, W, 3) uint8 BGR image.
        depth_m: (H, W) float32 depth along the optical axis, metres, aligned to ``colour``;
            0 where the sensor has no return.
        intrinsics: Intrinsics of ``colour`` (and therefore of ``depth_m``).
        stamp_s: Capture time of the colour frame, seconds, in the device's timestamp domain
            (system time for ``global_time_enabled`` devices; the software device uses
            whatever the caller pushed).
        frame_number: Colour frame counter from the device.
    """

    colour: np.ndarray
    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    stamp_s: float
    frame_number: int
