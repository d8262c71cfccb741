"""Class-agnostic tabletop detector: connected depth clusters standing on the support plane.

Needs no model, so it works on real robots without weights and in the simulation. The plane
is known (camera-to-table calibration) or fitted by RANSAC on the whole frame; pixels higher
than ``min_height_m`` above it are grouped by ``cv2.connectedComponentsWithStats`` after
cutting depth discontinuities, so objects that touch in the image but not in depth separate.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from drivers.camera_types import RGBDFrame
from drivers.messages import BoundingBox2D, Detection, Vector3
from drivers.perception.cuboid_depth import fit_plane_ransac
from drivers.perception.cuboid_types import SupportPlane
from drivers.perception.quantiles import median


class TabletopDetector:
    """Objects as clusters above the support plane.

    Args:
        plane: Known support plane in the camera frame; RANSAC per frame when None.
        label: Label given to every detection (the detector is class-agnostic).
        min_height_m: Height above the plane that counts as object, metres.
        max_height_m: Higher points are ignored (walls, people), metres.
        min_area_px: Smallest cluster, pixels at full resolution.
        step_px: Work on every ``step_px``-th pixel (boxes are scaled back), for speed.
        depth_jump_m: Neighbouring depths differing by more than this are not connected, metres.
        frame_id: Frame name of the detection centres.
    """

    def __init__(
        self,
        plane: SupportPlane | None = None,
        label: str = "object",
        min_height_m: float = 0.012,
        max_height_m: float = 0.5,
        min_area_px: int = 300,
        step_px: int = 2,
        depth_jump_m: float = 0.03,
        frame_id: str = "monitor/camera",
    ) -> None:
        self.plane = plane
        self.label = label
        self.min_height_m = min_height_m
        self.max_height_m = max_height_m
        self.min_area_px = min_area_px
        self.step_px = step_px
        self.depth_jump_m = depth_jump_m
        self.frame_id = frame_id
        self.last_plane: SupportPlane | None = None

    def detect(self, frame: RGBDFrame, label: str | None = None) -> list[Detection]:
        """Detections sorted by descending area (score = 1: geometric, no confidence model)."""
        if label is not None and label != self.label:
            return []
        intr = frame.intrinsics
        s = self.step_px
        z = np.ascontiguousarray(frame.depth_m[::s, ::s])  # strided views made every pass below 2x slower
        plane = self.plane
        if plane is None:
            stride = max(1, int(math.sqrt(z.size / 5000.0)))
            pts = self._points(z[::stride, ::stride], intr, s * stride)
            plane = fit_plane_ransac(pts[pts[:, 2] > 0], seed=int(frame.frame_number))
            if plane is None:
                return []
        self.last_plane = plane
        # Height per pixel without building the (h, w, 3) points: n . (u z, v z, z) + d.
        hh, ww = z.shape
        u = (np.arange(ww, dtype=np.float32) * s - intr.cx_px) / intr.fx_px
        v = (np.arange(hh, dtype=np.float32) * s - intr.cy_px) / intr.fy_px
        nx, ny, nz = (float(c) for c in plane.normal)
        h = z * ((nx * u)[None, :] + (ny * v + nz)[:, None]) + plane.offset_m
        mask = (z > 0) & (h > self.min_height_m) & (h < self.max_height_m)
        # Cut depth discontinuities so objects overlapping in the image stay apart.
        jump = np.zeros_like(mask)
        jump[:, 1:] |= cv2.absdiff(z[:, 1:], z[:, :-1]) > self.depth_jump_m
        jump[1:, :] |= cv2.absdiff(z[1:], z[:-1]) > self.depth_jump_m
        mask &= ~jump
        mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        # BBDT (CCL_GRANA): the same labels as the default (Spaghetti) and, measured on this
        # build with one thread, 2-3x faster on a 424x240 mask.
        n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask, 8, cv2.CV_32S, cv2.CCL_GRANA
        )
        out = []
        min_area = self.min_area_px / (s * s)
        for k in np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1:
            x, y, w, hgt, area = stats[k]
            if area < min_area:
                break
            rows, cols = np.nonzero(labels[y : y + hgt, x : x + w] == k)
            zs = z[rows + y, cols + x]
            c = (median(u[cols + x] * zs), median(v[rows + y] * zs), median(zs))  # the centre's median point
            box = BoundingBox2D(
                x1_px=float(x * s),
                y1_px=float(y * s),
                x2_px=float(min(intr.width_px, (x + w) * s)),
                y2_px=float(min(intr.height_px, (y + hgt) * s)),
            )
            out.append(
                Detection(
                    label=self.label,
                    score=1.0,
                    box=box,
                    centre=Vector3(frame_id=self.frame_id, x_m=float(c[0]), y_m=float(c[1]), z_m=float(c[2])),
                    stamp_s=frame.stamp_s,
                )
            )
        return out

    @staticmethod
    def _grid_points(z: np.ndarray, intr, step: int) -> np.ndarray:
        h, w = z.shape
        u = (np.arange(w, dtype=np.float32) * step - intr.cx_px) / intr.fx_px
        v = (np.arange(h, dtype=np.float32) * step - intr.cy_px) / intr.fy_px
        return np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1)

    @classmethod
    def _points(cls, z: np.ndarray, intr, step: int) -> np.ndarray:
        return cls._grid_points(z, intr, step).reshape(-1, 3).astype(np.float64)
