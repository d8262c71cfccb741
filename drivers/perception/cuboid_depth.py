"""Depth cuboid fit (Intel box-dimensioner style, made robust to D4xx noise).

Points inside the detection box are deprojected, the support plane (known, or fitted by RANSAC
on a ring of pixels around the box) is removed, and the rest is described in plane
coordinates, without the footprints of other objects that stand inside the box
(:func:`drop_other_objects`). ``cv2.minAreaRect`` gives the initial footprint and yaw; because the hull of noisy
points overestimates every side by ~2-3 sigma, each side is then placed robustly: at the median
of the side-face points that see it, or, for hidden sides, by extrapolating the 2nd/98th
percentiles of the top face (uniform-density assumption). Height is the median of the top band.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from drivers.camera_types import CameraIntrinsics, RGBDFrame
from drivers.messages import Detection
from drivers.perception.cuboid_types import CuboidFit, SupportPlane, make_cuboid


def deproject(
    depth_m: np.ndarray, intr: CameraIntrinsics, x0_px: int = 0, y0_px: int = 0, stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points of a depth crop.

    Args:
        depth_m: (h, w) depth crop, metres, whose top-left pixel is (x0_px, y0_px).
        stride: Pixel step.

    Returns:
        (points (n, 3) metres, flat indices into the strided crop) of pixels with depth > 0.
    """
    z = depth_m[::stride, ::stride]
    ys, xs = np.nonzero(z > 0)
    zz = z[ys, xs].astype(np.float64)
    u = xs * stride + x0_px
    v = ys * stride + y0_px
    pts = np.stack([(u - intr.cx_px) / intr.fx_px * zz, (v - intr.cy_px) / intr.fy_px * zz, zz], axis=1)
    return pts, ys * z.shape[1] + xs


def fit_plane_ransac(
    points: np.ndarray,
    threshold_m: float = 0.006,
    iterations: int = 48,
    seed: int = 0,
    max_score_points: int = 1500,
) -> SupportPlane | None:
    """Dominant plane of ``points`` (n, 3) by RANSAC, refined by least squares on the inliers.

    Hand-written (vectorised numpy): OpenCV has no 3D plane RANSAC in the headless build.
    The normal is oriented towards the camera (origin).
    """
    n = len(points)
    if n < 30:
        return None
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(iterations, 3))
    p0, p1, p2 = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(p1 - p0, p2 - p0)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-9
    if not ok.any():
        return None
    normals = normals[ok] / norms[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, p0[ok])
    # Hypotheses are scored on a subsample; the refit below uses every inlier.
    sub = points if n <= max_score_points else points[rng.choice(n, max_score_points, replace=False)]
    counts = (np.abs(sub @ normals.T + offsets) < threshold_m).sum(axis=0)
    best = int(np.argmax(counts))
    inl = points[np.abs(points @ normals[best] + offsets[best]) < threshold_m]
    if len(inl) < 3:
        return None
    c = inl.mean(axis=0)
    normal = np.linalg.svd(inl - c, full_matrices=False)[2][2]
    offset = -float(normal @ c)
    if offset < 0:  # camera on the positive side
        normal, offset = -normal, -offset
    return SupportPlane(normal=normal, offset_m=offset)


def _box_px(detection: Detection, intr: CameraIntrinsics, grow: float = 0.0) -> tuple[int, int, int, int]:
    if detection.box is None:
        raise ValueError("cuboid estimation: Detection.box is required (an image box in pixels)")
    b = detection.box
    gx, gy = grow * (b.x2_px - b.x1_px), grow * (b.y2_px - b.y1_px)
    x1 = int(max(0, math.floor(b.x1_px - gx)))
    y1 = int(max(0, math.floor(b.y1_px - gy)))
    x2 = int(min(intr.width_px, math.ceil(b.x2_px + gx)))
    y2 = int(min(intr.height_px, math.ceil(b.y2_px + gy)))
    return x1, y1, x2, y2


def drop_other_objects(
    uv_m: np.ndarray, cell_m: float = 0.01, min_points_per_cell: int = 2, min_region_points: int = 10
) -> np.ndarray:
    """Mask of the points that do not belong to another object's footprint (plane coordinates, metres).

    A detection box also holds whatever stands behind or beside the object; on the table plane
    those points form separate regions. Points are binned into ``cell_m`` cells, cells with
    fewer than ``min_points_per_cell`` points are left out of the labelling (flying pixels would
    otherwise bridge the gap between objects), and cv2.connectedComponents labels the rest
    (8-connected). The largest region is the object; every other region of at least
    ``min_region_points`` points is dropped. Points of sparse cells and specks (a few flying
    pixels) stay, as they did before any labelling, so the fit does not flip between
    frames with and without a speck: the extents' percentiles absorb them.
    """
    if len(uv_m) == 0:
        return np.zeros(0, dtype=bool)
    ij = ((uv_m - uv_m.min(axis=0)) * (1.0 / cell_m)).astype(np.int32)  # non-negative: truncation is floor
    cols, rows = ij.max(axis=0) + 1
    cell = ij[:, 1] * cols + ij[:, 0]
    counts = np.bincount(cell, minlength=rows * cols).reshape(rows, cols)
    n, labels = cv2.connectedComponents((counts >= min_points_per_cell).astype(np.uint8), connectivity=8)
    label = labels.ravel()[cell]
    sizes = np.bincount(label, minlength=n)
    sizes[0] = 0  # label 0: sparse cells
    other = sizes >= min_region_points
    other[0] = False
    other[int(np.argmax(sizes))] = False
    return ~other[label]


def _extent(values: np.ndarray) -> tuple[float, float]:
    """Ends of a uniform distribution from its 2nd and 98th percentiles (noise-robust)."""
    lo, hi = np.percentile(values, (2.0, 98.0))
    pad = (hi - lo) * 0.02 / 0.96
    return float(lo - pad), float(hi + pad)


class DepthCuboidEstimator:
    """Cuboid from aligned depth inside a detection box.

    Args:
        plane: Known support plane (camera frame); fitted per detection when None.
        min_height_m: Points lower than this above the plane belong to the plane.
        max_height_m: Points higher than this above the plane are ignored (background clutter).
        ring: How far the plane-fitting ring extends around the box, as a fraction of its size.
        min_points: Fewest object points for a fit.
        top_band_m: Half-thickness of the band of heights taken as the top face, metres.
        footprint_cell_m: Cell size of the footprint labelling that drops other objects inside
            the box (:func:`drop_other_objects`), metres.
        min_edge_m: Shortest edge of a fit, metres; a shorter one is degenerate (seen when
            a nearer, taller object hides the box: its side faces' extents cross) and the frame
            is a miss rather than an invalid estimate.
        frame_id: Frame name of the outputs.
    """

    method = "depth"

    def __init__(
        self,
        plane: SupportPlane | None = None,
        min_height_m: float = 0.008,
        max_height_m: float = 0.6,
        ring: float = 0.3,
        min_points: int = 80,
        top_band_m: float = 0.012,
        footprint_cell_m: float = 0.01,
        min_edge_m: float = 0.005,
        frame_id: str = "monitor/camera",
    ) -> None:
        self.plane = plane
        self.min_height_m = min_height_m
        self.max_height_m = max_height_m
        self.ring = ring
        self.min_points = min_points
        self.top_band_m = top_band_m
        self.footprint_cell_m = footprint_cell_m
        self.min_edge_m = min_edge_m
        self.frame_id = frame_id

    def support_plane(self, frame: RGBDFrame, detection: Detection) -> SupportPlane | None:
        """The known plane, or RANSAC on the pixels of a ring around the box (the local table)."""
        if self.plane is not None:
            return self.plane
        intr = frame.intrinsics
        X1, Y1, X2, Y2 = _box_px(detection, intr, grow=self.ring)
        x1, y1, x2, y2 = _box_px(detection, intr)
        crop = frame.depth_m[Y1:Y2, X1:X2].copy()
        crop[y1 - Y1 : y2 - Y1, x1 - X1 : x2 - X1] = 0.0
        stride = max(1, int(math.sqrt(crop.size / 4000.0)))
        pts, _ = deproject(crop, intr, X1, Y1, stride)
        return fit_plane_ransac(pts, seed=int(frame.frame_number))

    def fit(
        self, frame: RGBDFrame, detection: Detection, plane: SupportPlane | None = None
    ) -> CuboidFit | None:
        """Fit a cuboid; None when too few object points remain above the plane or the fit is degenerate.

        ``plane`` overrides the estimator's own (e.g. the plane the tabletop detector just
        fitted on the same frame, :attr:`TabletopDetector.last_plane`).
        """
        plane = plane or self.support_plane(frame, detection)
        if plane is None:
            return None
        intr = frame.intrinsics
        x1, y1, x2, y2 = _box_px(detection, intr)
        pts, _ = deproject(frame.depth_m[y1:y2, x1:x2], intr, x1, y1)
        h = plane.height_m(pts)
        keep = (h > self.min_height_m) & (h < self.max_height_m)
        if keep.sum() < self.min_points:
            return None
        pts, h = pts[keep], h[keep]
        e1, e2 = plane.basis()
        uv = np.stack([pts @ e1, pts @ e2], axis=1)
        own = drop_other_objects(uv, self.footprint_cell_m)
        if own.sum() < self.min_points:
            return None
        pts, h, uv = pts[own], h[own], uv[own]

        top_ref = float(np.percentile(h, 98.0))
        top = h > top_ref - 2 * self.top_band_m
        height = float(np.median(h[top]))
        top = np.abs(h - height) < self.top_band_m
        side = h < height - self.top_band_m

        # Initial yaw from the top face alone: side-face points smear the hull along the view.
        seed_pts = uv[top] if top.sum() >= self.min_points // 2 else uv
        (_, _), (_, _), ang_deg = cv2.minAreaRect(seed_pts.astype(np.float32))
        angle = math.radians(ang_deg)
        for _ in range(2):
            angle, lo_hi, n_side = self._sides(uv, top, side, angle)
        (a0, a1), (b0, b1) = lo_hi
        if min(a1 - a0, b1 - b0, height) < self.min_edge_m:
            return None
        ca, sa = math.cos(angle), math.sin(angle)
        ac, bc = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
        centre_uv = (ca * ac - sa * bc, sa * ac + ca * bc)
        return make_cuboid(
            detection.label,
            plane,
            centre_uv,
            (a1 - a0, b1 - b0),
            angle,
            height,
            self.frame_id,
            frame.stamp_s,
            self.method,
            {"n_points": int(len(h)), "n_side_points": n_side},
        )

    def _sides(self, uv: np.ndarray, top: np.ndarray, side: np.ndarray, angle: float):
        """Place the four footprint sides for a given yaw, then re-estimate the yaw from the
        best-populated visible side face (cv2.fitLine, Huber)."""
        ca, sa = math.cos(angle), math.sin(angle)
        a = uv[:, 0] * ca + uv[:, 1] * sa
        b = -uv[:, 0] * sa + uv[:, 1] * ca
        src = top if top.sum() >= self.min_points // 2 else np.ones_like(top)
        ext = [_extent(a[src]), _extent(b[src])]
        tol = 0.012
        best = (0, None, None)
        n_side = 0
        for k, coord in enumerate((a, b)):
            for end in (0, 1):
                near = side & (np.abs(coord - ext[k][end]) < tol)
                # Side points belong to this side only if they are within the other axis' span.
                other = b if k == 0 else a
                oe = ext[1 - k]
                near &= (other > oe[0] + tol) & (other < oe[1] - tol)
                cnt = int(near.sum())
                if cnt >= 30:
                    n_side += cnt
                    lo, hi = ext[k]
                    if end == 0:
                        ext[k] = (float(np.median(coord[near])), hi)
                    else:
                        ext[k] = (lo, float(np.median(coord[near])))
                    span = float(np.ptp(other[near]))
                    if span > best[0]:
                        best = (span, near, k)
        if best[1] is not None:
            line_pts = uv[best[1]][:: max(1, int(best[1].sum()) // 400)]  # 400 points fix a line well
            vx, vy, _, _ = cv2.fitLine(line_pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
            line = math.atan2(vy, vx)
            # The side of axis k runs along the other axis: along b for k == 0.
            target = angle + (math.pi / 2 if best[2] == 0 else 0.0)
            delta = (line - target + math.pi / 2) % math.pi - math.pi / 2
            if abs(delta) < math.radians(10):
                angle += delta
        return angle, ext, n_side

    def estimate(self, frame: RGBDFrame, detection: Detection, plane: SupportPlane | None = None):
        """Wire message of :meth:`fit`, or None."""
        fit = self.fit(frame, detection, plane)
        return None if fit is None else fit.estimate
