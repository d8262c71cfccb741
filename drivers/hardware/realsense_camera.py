"""RealSense RGB-D capture on pyrealsense2: depth aligned to colour, intrinsics from the device.

The capture class takes an optional ``device``: tests, the benchmark and the simulation pass
an ``rs.software_device`` (see :mod:`drivers.hardware.software_camera`) so the real pipeline, syncer and
``rs.align`` run on synthetic frames. Without it the first connected camera (or the one with
``serial``) is used.

Stale frames: librealsense keeps the newest frameset queued, so the first read after the base
stops may return one captured while it still moved (up to a frame period before the stop, more
when the host lags). With ``not_before_s`` (the base's ``stopped_at_s``) a read drops framesets
captured before that moment plus ``settle_s`` (:mod:`drivers.fresh_frames`) and waits for the
next. Clocks: librealsense stamps a frame in ms on the host's ``std::chrono::system_clock``
when its domain is ``global_time`` (the camera's hardware clock mapped to the host's, the
default on D400 cameras, which :meth:`RealSenseCapture.start` enables) or ``system_time`` (the
host's time of arrival, when the frame has no metadata: later than the capture by the transfer,
so up to about a frame period of motion can pass; ``settle_s`` covers it). That is Python's
``time.time()``, the clock of ``stopped_at_s``: one clock on one computer, no synchronisation
needed. A frame on the ``hardware_clock`` domain (the camera's own, from its power-up: with
``global_time_enabled`` off, or before librealsense has fitted the two clocks just after the
start) cannot be compared and is never returned under a bound.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
import pyrealsense2 as rs

from drivers.camera_types import CameraIntrinsics, RGBDFrame
from drivers.fresh_frames import earliest_capture_s, frame_is_fresh, stale_summary

#: Post-processing filters by site-file name, applied to depth in this order before alignment
#: (Intel's recommended order; spatial/temporal run in the disparity domain).
FILTER_ORDER = ("decimation", "threshold", "spatial", "temporal", "hole_filling")

#: Timestamp domains on the host's system clock (``time.time()``), in ms.
HOST_CLOCK_DOMAINS = (rs.timestamp_domain.global_time, rs.timestamp_domain.system_time)


def intrinsics_from_rs(intr: rs.intrinsics) -> CameraIntrinsics:
    """From a pyrealsense2 ``intrinsics`` (distortion is ignored: the D4xx colour stream
    reports Brown-Conrady with zero or near-zero coefficients)."""
    return CameraIntrinsics(
        float(intr.fx), float(intr.fy), float(intr.ppx), float(intr.ppy), int(intr.width), int(intr.height)
    )


def intrinsics_to_rs(intrinsics: CameraIntrinsics) -> rs.intrinsics:
    """As a pyrealsense2 ``intrinsics`` without distortion."""
    intr = rs.intrinsics()
    intr.width, intr.height = int(intrinsics.width_px), int(intrinsics.height_px)
    intr.fx, intr.fy, intr.ppx, intr.ppy = (
        intrinsics.fx_px,
        intrinsics.fy_px,
        intrinsics.cx_px,
        intrinsics.cy_px,
    )
    intr.model = rs.distortion.none
    intr.coeffs = [0.0] * 5
    return intr


class RealSenseCapture:
    """Depth + colour capture with depth aligned to colour.

    Args:
        width_px: Stream width, pixels (same for depth and colour).
        height_px: Stream height, pixels.
        fps: Stream rate, frames per second.
        filters: Names from :data:`FILTER_ORDER` to apply to depth before alignment.
        device: An already-built device (e.g. ``rs.software_device``); it is assigned to the
            pipeline with ``pipeline.set_device`` instead of enumerating USB devices.
        serial: Serial number of the camera to open when ``device`` is None.
        timeout_s: How long :meth:`read` waits for a frameset, seconds.
        not_before_s: returns the earliest capture time a read may return, seconds on the
            host's ``time.time()`` clock (the ``stopped_at_s`` of the base the camera rides
            on); None: no bound (see the module note on stale frames).
        settle_s: framesets captured less than this after ``not_before_s()`` are dropped too
            (a base that rocks on its suspension after it stops), seconds.

    Attributes:
        stale_dropped: framesets a read dropped as captured before its bound (or stamped on
            the camera's hardware clock, which cannot be compared with it).
    """

    def __init__(
        self,
        width_px: int = 848,
        height_px: int = 480,
        fps: int = 30,
        filters: Sequence[str] = (),
        device: rs.device | None = None,
        serial: str | None = None,
        timeout_s: float = 1.0,
        not_before_s: Callable[[], float] | None = None,
        settle_s: float = 0.0,
    ) -> None:
        unknown = [f for f in filters if f not in FILTER_ORDER]
        if unknown:
            raise ValueError(f"camera filters: unknown {unknown}, expected names from {FILTER_ORDER}")
        self._size = (int(width_px), int(height_px))
        self._fps = int(fps)
        self._filter_names = [f for f in FILTER_ORDER if f in filters]
        self._device = device
        self._serial = serial
        self._timeout_ms = int(timeout_s * 1000)
        self.not_before_s, self.settle_s = not_before_s, float(settle_s)
        earliest_capture_s(None, self.settle_s)  # refuses a negative settle time now, not on a read
        self.stale_dropped = 0
        self._pipe: rs.pipeline | None = None
        self._align = rs.align(rs.stream.color)
        self._filters: list = []
        self.depth_scale_m: float = 0.0
        self.intrinsics: CameraIntrinsics | None = None

    def start(self) -> RealSenseCapture:
        """Start streaming; reads intrinsics and depth scale from the device."""
        w, h = self._size
        cfg = rs.config()
        cfg.enable_stream(rs.stream.depth, w, h, rs.format.z16, self._fps)
        cfg.enable_stream(rs.stream.color, w, h, rs.format.bgr8, self._fps)
        pipe = rs.pipeline()
        if self._device is not None:
            # ctx-based routes (software_device.add_to) do not reach the pipeline in 2.59;
            # set_device does.
            pipe.set_device(self._device)
        elif self._serial:
            cfg.enable_device(self._serial)
        profile = pipe.start(cfg)
        self._pipe = pipe
        for sensor in profile.get_device().query_sensors():
            # Stamps on the host clock (the default on D400; a software device has no such option).
            if sensor.supports(rs.option.global_time_enabled):
                sensor.set_option(rs.option.global_time_enabled, 1.0)
        self.depth_scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
        colour_profile = profile.get_stream(rs.stream.color).as_video_stream_profile()
        self.intrinsics = intrinsics_from_rs(colour_profile.get_intrinsics())
        self._filters = self._build_filters()
        return self

    def _build_filters(self) -> list:
        makers = {
            "decimation": rs.decimation_filter,
            "threshold": rs.threshold_filter,
            "spatial": rs.spatial_filter,
            "temporal": rs.temporal_filter,
            "hole_filling": rs.hole_filling_filter,
        }
        names = self._filter_names
        in_disparity = [n for n in names if n in ("spatial", "temporal")]
        out = []
        for name in names:
            if in_disparity and name == in_disparity[0]:
                out.append(rs.disparity_transform(True))  # edge-preserving filters work on disparity
            out.append(makers[name]())
            if in_disparity and name == in_disparity[-1]:
                out.append(rs.disparity_transform(False))
        return out

    def read(self) -> RGBDFrame:
        """Wait for the next frameset captured no earlier than ``not_before_s()`` + ``settle_s``
        (so never while the base still moved), align depth to colour and convert to SI units.

        Raises:
            RuntimeError: not started, or no such frameset within ``timeout_s`` (saying how many
                arrived too old).
        """
        if self._pipe is None:
            raise RuntimeError("RealSenseCapture.read: call start() first")
        frames = self._wait_fresh()
        for block in self._filters:
            # librealsense blocks given a frameset filter its depth and return a frameset.
            frames = block.process(frames).as_frameset()
        aligned = self._align.process(frames)
        aligned_depth = aligned.get_depth_frame()
        colour = aligned.get_color_frame()
        depth_m = np.multiply(
            np.asanyarray(aligned_depth.get_data()), np.float32(self.depth_scale_m), dtype=np.float32
        )
        colour_img = np.array(colour.get_data(), dtype=np.uint8, copy=True)
        return RGBDFrame(
            colour=colour_img,
            depth_m=depth_m,
            intrinsics=self.intrinsics,
            stamp_s=colour.get_timestamp() / 1000.0,
            frame_number=int(colour.get_frame_number()),
        )

    def _wait_fresh(self) -> rs.composite_frame:
        """The next frameset within ``timeout_s`` captured at or after the bound."""
        earliest_s = earliest_capture_s(
            None if self.not_before_s is None else self.not_before_s(), self.settle_s
        )
        deadline = time.monotonic() + self._timeout_ms / 1000.0
        stale, newest_stale_s, unclocked = 0, -math.inf, 0
        while True:
            left_s = deadline - time.monotonic()
            ok, frames = (
                self._pipe.try_wait_for_frames(max(1, round(left_s * 1000.0)))
                if left_s > 0
                else (False, None)
            )
            if not ok:
                why = ""
                if stale:
                    why += "; " + stale_summary(stale, newest_stale_s, earliest_s)
                if unclocked:
                    why += (
                        f"; {unclocked} were stamped on the camera's hardware clock, not the host's "
                        "(is the sensors' global_time_enabled off?)"
                    )
                bounded = ""
                if earliest_s != -math.inf:
                    settle = f" + {self.settle_s:g} s" if self.settle_s else ""
                    bounded = f" captured at or after the base stopped{settle}"
                raise RuntimeError(
                    f"RealSenseCapture.read: no frameset{bounded} within {self._timeout_ms} ms{why}"
                )
            if earliest_s == -math.inf:
                return frames
            pair = (frames.get_depth_frame(), frames.get_color_frame())
            if any(f.get_frame_timestamp_domain() not in HOST_CLOCK_DOMAINS for f in pair):
                unclocked += 1
            else:
                # Both must be fresh: the depth is what the cuboid is fitted to.
                stamp_s = min(f.get_timestamp() for f in pair) / 1000.0
                if frame_is_fresh(stamp_s, earliest_s):
                    return frames
                stale += 1
                newest_stale_s = max(newest_stale_s, stamp_s)
            self.stale_dropped += 1

    def stop(self) -> None:
        """Stop streaming (idempotent)."""
        if self._pipe is not None:
            self._pipe.stop()
            self._pipe = None

    def __enter__(self) -> RealSenseCapture:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
