"""A RealSense ``software_device`` fed with synthetic frames.

Builds a device with a depth sensor (z16) and a colour sensor (bgr8), registers the
depth->colour extrinsics and the depth units, and selects the ``dlr_c`` matcher so the
pipeline's syncer pairs depth and colour by frame number. :class:`RealSenseCapture` then runs
on it unchanged (``pipeline.set_device``), including ``rs.align`` and post-processing.
Verified on pyrealsense2 2.59.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyrealsense2 as rs

from drivers.camera_types import CameraIntrinsics
from drivers.hardware.realsense_camera import RealSenseCapture, intrinsics_to_rs


class SoftwareCamera:
    """Synthetic RealSense device.

    Args:
        intrinsics: Colour intrinsics, pixels; depth uses the same unless ``depth_intrinsics``.
        depth_intrinsics: Depth-sensor intrinsics (same size as colour), pixels.
        depth_to_colour_m: Translation of the colour sensor seen from the depth sensor, metres
            (rotation is identity).
        depth_units_m: Metres per z16 count.
        fps: Nominal stream rate, frames per second.
    """

    def __init__(
        self,
        intrinsics: CameraIntrinsics,
        depth_intrinsics: CameraIntrinsics | None = None,
        depth_to_colour_m: Sequence[float] = (0.0, 0.0, 0.0),
        depth_units_m: float = 0.001,
        fps: int = 30,
    ) -> None:
        d_intr = depth_intrinsics or intrinsics
        if (d_intr.width_px, d_intr.height_px) != (intrinsics.width_px, intrinsics.height_px):
            raise ValueError("SoftwareCamera: depth_intrinsics must have the colour image size")
        self.intrinsics = intrinsics
        self.depth_units_m = float(depth_units_m)
        self.fps = int(fps)
        self._w, self._h = int(intrinsics.width_px), int(intrinsics.height_px)
        dev = rs.software_device()
        dev.register_info(rs.camera_info.name, "Spotter software RGB-D camera")
        dev.register_info(rs.camera_info.serial_number, "SW-0001")
        self._depth_sensor = dev.add_sensor("Stereo Module")
        self._colour_sensor = dev.add_sensor("RGB Camera")
        self._depth_profile = self._depth_sensor.add_video_stream(
            self._stream(rs.stream.depth, 0, rs.format.z16, 2, d_intr), True
        )
        self._colour_profile = self._colour_sensor.add_video_stream(
            self._stream(rs.stream.color, 1, rs.format.bgr8, 3, intrinsics), True
        )
        self._depth_sensor.add_read_only_option(rs.option.depth_units, self.depth_units_m)
        ext = rs.extrinsics()
        ext.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        ext.translation = [float(v) for v in depth_to_colour_m]
        self._depth_profile.register_extrinsics_to(self._colour_profile, ext)
        dev.create_matcher(rs.matchers.dlr_c)
        self.device = dev
        self._next_number = 1

    def _stream(
        self, kind: rs.stream, uid: int, fmt: rs.format, bpp: int, intr: CameraIntrinsics
    ) -> rs.video_stream:
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = kind, 0, uid
        vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = self._w, self._h, self.fps, bpp, fmt
        vs.intrinsics = intrinsics_to_rs(intr)
        return vs

    def capture(self, filters: Sequence[str] = (), timeout_s: float = 1.0) -> RealSenseCapture:
        """A (not yet started) :class:`RealSenseCapture` on this device."""
        return RealSenseCapture(
            self._w, self._h, self.fps, filters=filters, device=self.device, timeout_s=timeout_s
        )

    def push(
        self,
        colour_bgr: np.ndarray | None,
        depth_m: np.ndarray,
        stamp_s: float,
        frame_number: int | None = None,
        domain: rs.timestamp_domain = rs.timestamp_domain.system_time,
    ) -> int:
        """Inject one depth + colour pair.

        Args:
            colour_bgr: (H, W, 3) uint8 BGR; None: the colour frame is lost on the way, only the
                depth arrives (the pipeline then completes the set with the last colour frame).
            depth_m: (H, W) depth in metres (0 or non-finite = no return).
            stamp_s: Capture time, seconds (stored as the frame timestamp in ms).
            frame_number: Frame counter; consecutive from 1 when None.
            domain: The stamp's timestamp domain (``system_time``: the host's ``time.time()``
                clock, as ``global_time``; ``hardware_clock``: a camera's own).

        Returns:
            The frame number used.
        """
        if colour_bgr is not None and (
            colour_bgr.shape != (self._h, self._w, 3) or colour_bgr.dtype != np.uint8
        ):
            raise ValueError(
                f"SoftwareCamera.push: colour must be ({self._h}, {self._w}, 3) uint8, got "
                f"{colour_bgr.shape} {colour_bgr.dtype}"
            )
        if depth_m.shape != (self._h, self._w):
            raise ValueError(
                f"SoftwareCamera.push: depth_m must be ({self._h}, {self._w}), got {depth_m.shape}"
            )
        n = self._next_number if frame_number is None else int(frame_number)
        self._next_number = n + 1
        # In place, one array: np.nan_to_num's copies took 3-6 ms of a 848x480 frame.
        counts = np.divide(depth_m, self.depth_units_m, dtype=np.float64)
        np.rint(counts, out=counts)
        np.copyto(counts, 0.0, where=~np.isfinite(counts))  # no return
        np.clip(counts, 0, 65535, out=counts)
        z16 = counts.astype(np.uint16)
        self._push(self._depth_sensor, self._depth_profile, z16, 2, stamp_s, n, domain, depth=True)
        if colour_bgr is None:
            return n
        self._push(
            self._colour_sensor,
            self._colour_profile,
            np.ascontiguousarray(colour_bgr),
            3,
            stamp_s,
            n,
            domain,
            depth=False,
        )
        return n

    def _push(
        self,
        sensor,
        profile,
        pixels: np.ndarray,
        bpp: int,
        stamp_s: float,
        n: int,
        domain: rs.timestamp_domain,
        depth: bool,
    ) -> None:
        f = rs.software_video_frame()
        f.pixels = pixels  # the binding copies the buffer, so the array may be reused
        f.bpp = bpp
        f.stride = self._w * bpp
        f.timestamp = stamp_s * 1000.0
        f.domain = domain
        f.frame_number = n
        f.profile = profile.as_video_stream_profile()
        if depth:
            f.depth_units = self.depth_units_m
        sensor.on_video_frame(f)
