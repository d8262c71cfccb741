"""Depth cuboid fit (Intel box-dimensioner style, made robust to D4xx noise): the object, not its
visible surface.

Points inside the detection box are deprojected, the support plane (known, or fitted by RANSAC
on a ring of pixels around the box) is removed, and the rest is described in plane
coordinates, without the footprints of other objects that stand inside the box
(:func:`drop_other_objects`). Two primitives are fitted and the data decide between them
(not the label): the side-face points of a vertical cylinder lie on a circle, those of a box
on at most two straight faces; the primitive with the smaller median residual wins (the
cylinder must beat the box by ``cylinder_preference``).

* Box: ``cv2.minAreaRect`` gives the initial footprint and yaw; because the hull of noisy
  points overestimates every side by ~2-3 sigma, each side is then placed robustly: at the
  median of the side-face points that see it, or, for hidden sides, by extrapolating the
  2nd/98th percentiles of the top face (uniform-density assumption).
* Cylinder: a robust circle fit to the visible arc places the centre and the hidden half by
  symmetry (the hidden side is assumed to mirror the seen one).

Height is the top of the points (:meth:`DepthCuboidEstimator._height`). Assumed: the object
stands upright on the plane, is convex, and is a box or a vertical cylinder; what is hidden
(behind, or by a nearer object) is its mirror image of what is seen. A side face counts as
seen only from its outer side (convexity), and a box whose far side neither a side face nor
the top face shows is not fitted rather than fitted too shallow. Measured bias in the
simulation: ``python -m benchmarks.accuracy``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from drivers.camera_types import CameraIntrinsics, RGBDFrame
from drivers.messages import Detection
from drivers.perception.cuboid_types import CuboidFit, SupportPlane, make_cuboid
from drivers.perception.quantiles import median, median_columns, percentiles
from drivers.perception.robust_fit import soft_l1_fit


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
    dist = sub @ normals.T  # in place from here: the (points, hypotheses) array is the loop's bulk
    dist += offsets
    np.abs(dist, out=dist)
    counts = np.count_nonzero(dist < threshold_m, axis=0)
    best = int(np.argmax(counts))
    inl = points[np.abs(points @ normals[best] + offsets[best]) < threshold_m]
    if len(inl) < 3:
        return None
    # The normal is the scatter matrix's least eigenvector: the same as the SVD of the centred
    # inliers up to rounding, at half its cost; column means for the same reason (axis-0 means
    # of an (n, 3) array stride through memory).
    c = np.array([inl[:, 0].mean(), inl[:, 1].mean(), inl[:, 2].mean()])
    d = inl - c
    normal = np.linalg.eigh(d.T @ d)[1][:, 0]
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
    # Per column: numpy's axis-0 reductions of an (n, 2) array are several times slower.
    lo = np.array([uv_m[:, 0].min(), uv_m[:, 1].min()])
    ij = ((uv_m - lo) * (1.0 / cell_m)).astype(np.int32)  # non-negative: truncation is floor
    cols, rows = int(ij[:, 0].max()) + 1, int(ij[:, 1].max()) + 1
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


def _rectangle_residual_m(uv: np.ndarray, angle: float, lo_hi, faces) -> float:
    """Median distance of side-face points (plane coordinates) to the nearest seen side of a
    footprint rectangle, metres (every side when none was seen): a box shows at most two
    planar faces, so an arc fits them badly however thin the rectangle."""
    ca, sa = math.cos(angle), math.sin(angle)
    coords = (uv[:, 0] * ca + uv[:, 1] * sa, -uv[:, 0] * sa + uv[:, 1] * ca)
    seen = [(k, end) for k in (0, 1) for end in (0, 1) if faces[k][end]]
    sides = seen or [(k, end) for k in (0, 1) for end in (0, 1)]
    d = np.minimum.reduce([np.abs(coords[k] - lo_hi[k][end]) for k, end in sides])
    return median(d)


def _yaw_of_faces(side_uv: np.ndarray, step_rad: float = math.radians(2.0)) -> float:
    """Yaw (plane basis, radians, in [0, pi/2)) at which the side points lie best on two
    perpendicular lines through the ends of their extents (the two faces a box can show).

    A grid search (numpy, every 2 degrees) because the first yaw of the rectangle fit comes
    from a hull and can be far off when a box is seen corner-on from afar.
    """
    # A seed only: 300 points rank the yaws as well as all of them (the rectangle fit refines it).
    pts = side_uv[:: max(1, len(side_uv) // 300)]
    th = np.arange(0.0, math.pi / 2, step_rad)
    c, s = np.cos(th), np.sin(th)
    a = c[:, None] * pts[:, 0] + s[:, None] * pts[:, 1]  # (k, n): yaws by rows
    b = -s[:, None] * pts[:, 0] + c[:, None] * pts[:, 1]
    a_ends = percentiles(a, (2.0, 98.0), axis=1)[..., None]  # (2, k, 1)
    b_ends = percentiles(b, (2.0, 98.0), axis=1)[..., None]
    da, db = np.abs(a - a_ends), np.abs(b - b_ends)  # (2, k, n)
    mid = a.shape[-1] // 2
    # Each yaw's residual: the median's rank of the distance to the nearer face, the least over
    # the end pairs. Selected in float32 first (half the float64 partition's cost): rounding to
    # float32 is monotonic, so a yaw's float32 residual is its float64 one rounded, and the float64
    # least lies among the yaws that tie for the float32 least. Those few are selected again in
    # float64, so the yaw is exactly the one the float64 search picks (the first of equals).
    da32, db32 = da.astype(np.float32), db.astype(np.float32)
    d = np.empty((2, 2) + a.shape, dtype=np.float32)  # filled pair by pair: a broadcast was 8x slower
    for i in (0, 1):
        for j in (0, 1):
            np.minimum(da32[i], db32[j], out=d[i, j])
    d.partition(mid, axis=-1)  # in place: d is scratch
    res32 = d[..., mid].min(axis=(0, 1))
    tied = np.flatnonzero(res32 == res32.min())
    if len(tied) > 1:
        exact = np.minimum(da[:, None, tied], db[None, :, tied])  # (2, 2, tied, n)
        exact.partition(mid, axis=-1)
        tied = tied[[int(np.argmin(exact[..., mid].min(axis=(0, 1))))]]
    return float(th[int(tied[0])])


def _along_ray_residual(p: np.ndarray, ray: np.ndarray, rng_m: np.ndarray) -> np.ndarray:
    """Distance along each ray from the circle ``p`` = (cx, cy, r) to the point, metres.

    Plane coordinates: the camera projects to the origin, so a point's ray projects onto the
    line from the origin through it (unit ``ray``, the point at ``rng_m``). A ray that misses
    the circle counts its miss distance.
    """
    return _along_ray(p, ray, rng_m)[0]


def _along_ray(p: np.ndarray, ray: np.ndarray, rng_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_along_ray_residual` and its Jacobian (n, 3) in closed form.

    Why analytic: scipy's finite differences cost three extra residual evaluations per step,
    which was most of the fit's time. Where the ray hits, r = rng - (u - sqrt(disc)) with
    u = ray . c and disc = u^2 - |c|^2 + r^2; where it misses, r = sqrt(|q - c|^2 - r^2), q the point.
    """
    c = p[:2]
    uc = ray @ c
    disc = uc * uc - (c @ c) + p[2] * p[2]
    hit = disc >= 0
    s = np.sqrt(np.abs(disc))
    q = ray * rng_m[:, None]
    miss = np.hypot(rng_m - uc, s)
    res = np.where(hit, rng_m - uc + s, miss)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_s = np.where(hit & (s > 1e-12), 1.0 / np.maximum(s, 1e-12), 0.0)
        inv_m = np.where(~hit, 1.0 / np.maximum(miss, 1e-12), 0.0)
    # hit: d/dc = -ray + (u ray - c) / s, d/dr = r / s; miss: d/dc = (c - q) / m, d/dr = -r / m.
    jc = np.where(hit[:, None], -ray + (uc[:, None] * ray - c) * inv_s[:, None], (c - q) * inv_m[:, None])
    jr = np.where(hit, p[2] * inv_s, -p[2] * inv_m)
    return res, np.column_stack([jc, jr])


def _distinct_mod_quarter(angles: list[float], tol_rad: float) -> list[float]:
    """The angles less those within ``tol_rad`` of an earlier one modulo 90 deg (a rectangle's
    yaw repeats every quarter turn, so such seeds refine to the same rectangle)."""
    out: list[float] = []
    for a in angles:
        if all(abs((a - b + math.pi / 4) % (math.pi / 2) - math.pi / 4) > tol_rad for b in out):
            out.append(a)
    return out


def _extent(values: np.ndarray) -> tuple[float, float]:
    """Ends of a uniform distribution from its 2nd and 98th percentiles (noise-robust)."""
    lo, hi = percentiles(values, (2.0, 98.0))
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
        max_cylinder_radius_m: Largest cylinder radius considered, metres.
        cylinder_preference: The cylinder is chosen when its median residual is below this
            share of the box's (the box, with more freedom, wins ties).
        search_points: About how many points the yaw search uses (an even sub-sample); the
            sides are placed from all of them.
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
        max_cylinder_radius_m: float = 0.25,
        cylinder_preference: float = 0.9,
        search_points: int = 1500,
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
        self.max_cylinder_radius_m = max_cylinder_radius_m
        self.cylinder_preference = cylinder_preference
        self.search_points = search_points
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
        """Fit a cuboid; None when too few object points remain above the plane, the fit is degenerate,
        or a box's depth along the view is not observed (one side face seen, and almost no top-face
        points behind it: a tall box seen face-on from afar, its top at a grazing angle).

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
        z, h, uv = pts[own, 2], h[own], uv[own]  # of the points, only their depth is used below

        height = self._height(h)
        top = np.abs(h - height) < self.top_band_m
        side = h < height - self.top_band_m

        # The yaw search runs on an even sub-sample of the points (every k-th pixel, about
        # ``search_points``): it only chooses among the seeds; the winner's yaw is refined once
        # more and the sides placed at it from every point, so the reported yaw and extents keep
        # the full data's precision.
        step = max(1, len(h) // self.search_points)
        uv_s, top_s, side_s = uv[::step], top[::step], side[::step]
        n_top, n_side_pts = int(top.sum()), int(side.sum())
        # Initial yaws: the top face alone (side-face points smear the hull along the view), and
        # all points (a sparse top face, seen far and corner-on, can give a poor first yaw); the
        # rectangle whose seen faces fit the side points best is kept.
        seeds = [uv_s]
        if n_top >= self.min_points // 2 and top_s.sum() >= 3:
            seeds.insert(0, uv_s[top_s])
        yaws = [math.radians(cv2.minAreaRect(p.astype(np.float32))[2]) for p in seeds]
        if n_side_pts >= self.min_points // 2 and side_s.any():
            yaws.append(_yaw_of_faces(uv_s[side_s]))
        half_px = 0.5 * median(z) / frame.intrinsics.fx_px
        counts = (n_top, n_side_pts)
        best = None
        split_s = self._split(uv_s, top_s, side_s, counts)
        for yaw0 in _distinct_mod_quarter(yaws, math.radians(0.5)):
            angle = self._refine_yaw(split_s, yaw0, counts, weight=step)
            _, lo_hi, _, faces = self._sides(
                split_s, angle, counts, weight=step, refit=False
            )  # its sides only
            res = _rectangle_residual_m(split_s[1], angle, lo_hi, faces) if side_s.any() else 0.0
            if best is None or res < best[0]:
                best = (res, angle)
        # The winner's yaw refined on every point, twice as each seed was: its face line fits
        # then have their 400 points, as without the sub-sample (one pass left the yaw's spread
        # 18 % wider on a box at 1 m).
        split = self._split(uv, top, side, counts)
        side_uv = split[1]
        angle = self._refine_yaw(split, best[1], counts)
        lo_hi, faces = self._place_sides(split, angle, counts, half_px)
        box_res = _rectangle_residual_m(side_uv, angle, lo_hi, faces) if len(side_uv) else 0.0
        n_side = int(sum(faces[k][e] for k in (0, 1) for e in (0, 1)))
        (a0, a1), (b0, b1) = lo_hi
        info = {"n_points": int(len(h)), "n_side_faces": n_side, "primitive": "box"}
        if top.sum() >= self.min_points // 2:  # the sides were placed from the top face (see _sides)
            info["hidden_sides_seen_on_top"] = self._hidden_sides_on_top(uv[top], angle, lo_hi, faces)
        cyl = self._cylinder(side_uv, box_res) if len(side_uv) >= self.min_points // 2 else None
        if cyl is not None:
            info.update(box_residual_m=box_res, cylinder_residual_m=cyl[3])
            if cyl[3] < self.cylinder_preference * box_res:
                centre_uv, dims_ab, angle = cyl[0], cyl[1], cyl[2]
                info["primitive"] = "cylinder"
        if info["primitive"] == "box":
            if min(a1 - a0, b1 - b0, height) < self.min_edge_m:
                return None
            # A side placed from a handful of top points is a guess: measured, the fits with
            # fewer than 16 (of 80 minimum) came out 3.5 cm too shallow, those with 22 or more
            # within 5 mm (python -m benchmarks.accuracy, 7x5x20 cm box face-on at 1.3 m).
            if info.get("hidden_sides_seen_on_top", self.min_points) < self.min_points // 5:
                return None
            ca, sa = math.cos(angle), math.sin(angle)
            ac, bc = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
            centre_uv, dims_ab = (ca * ac - sa * bc, sa * ac + ca * bc), (a1 - a0, b1 - b0)
        if min(*dims_ab, height) < self.min_edge_m:
            return None
        return make_cuboid(
            detection.label,
            plane,
            centre_uv,
            dims_ab,
            angle,
            height,
            self.frame_id,
            frame.stamp_s,
            self.method,
            info,
        )

    def _height(self, h: np.ndarray) -> float:
        """Top of the object above the plane, metres.

        Side-face points are spread evenly in height (image rows) up to the top, so without a
        visible top face the top is the upper end of that distribution, taken as its 99.5th
        percentile (the D4xx noise on a height is about 1 mm here; flying pixels at the top edge
        fall behind it, i.e. lower). A visible top face is a spike of points at the top, whose
        median is then the height: a narrow band (``top_band_m`` / 3) is moved to the median of
        the points inside it, and kept when it holds more points than an even spread would put
        there.
        """
        lo, hi = (float(v) for v in percentiles(h, (0.5, 99.5)))
        band = self.top_band_m / 3
        top = hi
        for _ in range(3):
            near = np.abs(h - top) < band
            if near.sum() < 10:
                return hi
            top = median(h[near])
        expected = len(h) * (2 * band) / max(hi - lo, band)
        return top if (np.abs(h - top) < band).sum() > 2.0 * expected else hi

    def _cylinder(self, side_uv: np.ndarray, box_residual_m: float = math.inf):
        """A vertical cylinder fitted to the side-face points (plane coordinates), or None.

        The footprint of a vertical cylinder's side is a circle: its centre and radius come from a
        robust geometric fit (soft-L1 loss, :func:`drivers.perception.robust_fit.soft_l1_fit`, so
        flying pixels at the silhouette weigh little) to the visible arc, which places the hidden half by the
        object's symmetry. Each point's error is measured along its camera ray (the depth noise
        runs along it; :func:`_along_ray_residual`). Both horizontal extents are the one
        fitted diameter. Assumed: the axis is vertical and the hidden half mirrors the seen one.

        Returns:
            (centre uv, (diameter, diameter), direction across the view in the plane basis,
            median absolute radial residual) in metres and radians, or None when the fit fails.
        """
        # Flying pixels far from the object (sparse specks the footprint labelling keeps) would
        # pull the algebraic start: keep the points near the footprint's median.
        m0, m1 = median_columns(side_uv)
        off = np.sqrt((side_uv[:, 0] - m0) ** 2 + (side_uv[:, 1] - m1) ** 2)  # np.linalg.norm, unstrided
        side_uv = side_uv[off < 4 * median(off) + 1e-3]
        if len(side_uv) < 20:
            return None
        pts = side_uv[:: max(1, len(side_uv) // 600)].astype(np.float64)  # 600 points fix a circle well
        # Algebraic (Kasa) fit as the start: x^2 + y^2 = 2 a x + 2 b y + c.
        A = np.column_stack([2 * pts, np.ones(len(pts))])
        sol, *_ = np.linalg.lstsq(A, (pts**2).sum(axis=1), rcond=None)
        c0 = sol[:2]
        r0 = math.sqrt(max(float(sol[2] + c0 @ c0), 1e-8))
        if not math.isfinite(r0) or r0 > self.max_cylinder_radius_m:
            return None

        def resid(p):
            return np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]) - p[2]

        # Points that lie on no circle (a box's two faces): the algebraic circle's median residual
        # is then several times the box's, and the geometric fits below (which move the circle by
        # the ray bias, ~1.5 mm) cannot bring it under the box's; measured 10x on a box at 1 m.
        kasa_res = median(np.abs(resid(np.array([c0[0], c0[1], r0]))))
        if kasa_res > 4.0 * box_residual_m / self.cylinder_preference + 0.002:
            return None

        def resid_jac(p):  # d/dc = (c - q) / |q - c|, d/dr = -1
            d = np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])
            g = (p[:2] - pts) / np.maximum(d, 1e-12)[:, None]
            return d - p[2], np.column_stack([g, -np.ones(len(pts))])

        x = soft_l1_fit(resid_jac, np.array([c0[0], c0[1], r0]), f_scale=0.004, max_nfev=50).x
        # The depth noise runs along the camera rays, which project onto the plane as lines from
        # the origin: near the silhouette it is tangential, and a radial fit reads it as a smaller
        # circle nearer the camera (-1.5 mm at 1 m). Measure each point's error along its ray.
        rng_m = np.linalg.norm(pts, axis=1)
        ray = pts / rng_m[:, None]
        x = soft_l1_fit(lambda p: _along_ray(p, ray, rng_m), x, f_scale=0.004, max_nfev=50).x
        cx, cy, r = x
        if not (self.min_edge_m / 2 < r < self.max_cylinder_radius_m):
            return None
        res = median(np.abs(resid(x)))
        # An upright cylinder's footprint has one parameter, its diameter: both horizontal
        # extents are 2 r, and D is taken over (diameter, height)
        # (behaviours.viewpoint.shape_samples.shape_parameters).
        view = np.array([cx, cy]) / math.hypot(cx, cy)  # the camera projects to the plane origin
        across = np.array([-view[1], view[0]])
        return (float(cx), float(cy)), (2 * r, 2 * r), math.atan2(across[1], across[0]), res

    def _hidden_sides_on_top(self, top_uv: np.ndarray, angle: float, lo_hi, faces) -> int:
        """Fewest top-face points behind a seen side face, over the axes with one seen face.

        The far end of such an axis is placed from the top face alone; when the top face is seen
        at a grazing angle (far views of a tall object) the sensor returns almost nothing behind
        the front face, and the box's depth along the view is not observed at all."""
        ca, sa = math.cos(angle), math.sin(angle)
        coords = (top_uv[:, 0] * ca + top_uv[:, 1] * sa, -top_uv[:, 0] * sa + top_uv[:, 1] * ca)
        fewest = len(top_uv)
        for k in (0, 1):
            if faces[k][0] != faces[k][1]:
                front = lo_hi[k][0] if faces[k][0] else lo_hi[k][1]
                behind = coords[k] - front if faces[k][0] else front - coords[k]
                fewest = min(fewest, int(np.sum(behind > 0.012)))
        return fewest

    def _split(self, uv, top, side, counts) -> tuple[np.ndarray, np.ndarray]:
        """The points that place the sides' first ends (the top face's, or all when it is too
        sparse) and the side-face points: selected once for every :meth:`_sides` pass."""
        return (uv[top] if counts[0] >= self.min_points // 2 else uv), uv[side]

    def _refine_yaw(self, split, angle, counts, weight=1):
        """Yaw after two rounds of placing the sides and re-fitting the best-seen face, radians."""
        for _ in range(2):
            angle, _, _, _ = self._sides(split, angle, counts, weight)
        return angle

    def _place_sides(self, split, angle, counts, half_px):
        """Footprint sides at the reported yaw from every point: (side ends, faces seen), metres."""
        _, lo_hi, _, faces = self._sides(split, angle, counts, refit=False)
        # Ends not placed by a face's points are silhouettes, which the sensor samples at pixel
        # centres and whose outermost pixels it often drops: half a pixel short on average.
        lo_hi = [
            (lo - (0.0 if faces[k][0] else half_px), hi + (0.0 if faces[k][1] else half_px))
            for k, (lo, hi) in enumerate(lo_hi)
        ]
        return lo_hi, faces

    def _sides(
        self,
        split: tuple[np.ndarray, np.ndarray],
        angle: float,
        counts: tuple[int, int],
        weight: int = 1,
        refit: bool = True,
    ):
        """Place the four footprint sides for a given yaw, then (``refit``) re-estimate the yaw
        from the best-populated visible side face (cv2.fitLine, Huber).

        ``counts`` are the numbers of top and side points of the whole object, ``weight`` how many
        of them each given point stands for (a sub-sample), so that the thresholds on point
        counts mean the same on a sub-sample. ``split`` is :meth:`_split`'s."""
        ca, sa = math.cos(angle), math.sin(angle)
        src_uv, side_uv = split
        ext = [
            _extent(src_uv[:, 0] * ca + src_uv[:, 1] * sa),
            _extent(-src_uv[:, 0] * sa + src_uv[:, 1] * ca),
        ]
        a = side_uv[:, 0] * ca + side_uv[:, 1] * sa
        b = -side_uv[:, 0] * sa + side_uv[:, 1] * ca
        tol = 0.012
        # A face seen at a grazing angle holds a few points near an end: not enough to place it.
        min_face = max(30, int(0.1 * counts[1]))
        best = (0, None, None)
        n_side = 0
        faces = [[False, False], [False, False]]
        for k, coord in enumerate((a, b)):
            for end in (0, 1):
                # A face of a convex box is seen only from its outer side: the camera (the origin
                # of these plane coordinates) must lie beyond it. Without this, a face-on view
                # whose top face is a few pixels tall let the front face place both ends of the
                # axis along the view (a 5 cm deep box came out 6 mm deep at 1.3 m).
                if not (ext[k][0] > 0.0 if end == 0 else ext[k][1] < 0.0):
                    continue
                near = np.abs(coord - ext[k][end]) < tol
                # Side points belong to this side only if they are within the other axis' span.
                other = b if k == 0 else a
                oe = ext[1 - k]
                near &= (other > oe[0] + tol) & (other < oe[1] - tol)
                cnt = int(near.sum()) * weight
                if cnt >= min_face:
                    n_side += cnt
                    faces[k][end] = True
                    lo, hi = ext[k]
                    if end == 0:
                        ext[k] = (median(coord[near]), hi)
                    else:
                        ext[k] = (lo, median(coord[near]))
                    span = float(np.ptp(other[near]))
                    if span > best[0]:
                        best = (span, near, k)
        if refit and best[1] is not None:
            line_pts = side_uv[best[1]][:: max(1, int(best[1].sum()) // 400)]  # 400 points fix a line well
            vx, vy, _, _ = cv2.fitLine(line_pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
            line = math.atan2(vy, vx)
            # The side of axis k runs along the other axis: along b for k == 0.
            target = angle + (math.pi / 2 if best[2] == 0 else 0.0)
            delta = (line - target + math.pi / 2) % math.pi - math.pi / 2
            if abs(delta) < math.radians(10):
                angle += delta
        return angle, ext, n_side, faces

    def estimate(self, frame: RGBDFrame, detection: Detection, plane: SupportPlane | None = None):
        """Wire message of :meth:`fit`, or None."""
        fit = self.fit(frame, detection, plane)
        return None if fit is None else fit.estimate
