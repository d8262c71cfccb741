"""Analytic RGB-D renderer: boxes and upright cylinders on a table plane.

Per-pixel ray casting in numpy (slab test for boxes, quadratic for cylinders); no meshes, no
GL. Depth is z along the optical axis in metres, colour a Lambert-shaded BGR image with a
distinct tint per face so edges are visible to Canny/LSD. Optional D435-like depth noise
(RMS ≈ Z² · 0.08 / (f · 50 mm), Intel's stereo-depth formula with 0.08 px subpixel error and
a 50 mm baseline), seeded.

Frames: table frame T has z up; the camera sits at ``(0, 0, camera_height_m)`` looking along
+x_T, pitched down by ``pitch_rad``; camera frame is optical (x right, y down, z forward).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from drivers.camera_types import CameraIntrinsics, RGBDFrame
from drivers.messages import BoundingBox2D, Detection, Vector3
from drivers.perception.cuboid_types import SupportPlane


@dataclasses.dataclass(frozen=True)
class Box:
    """A box standing on the table: centre of its base (x, y) in T, yaw about z_T, metres/radians."""

    x_m: float
    y_m: float
    length_m: float
    width_m: float
    height_m: float
    yaw_rad: float = 0.0
    colour_bgr: tuple[int, int, int] = (60, 140, 220)


@dataclasses.dataclass(frozen=True)
class Cylinder:
    """An upright cylinder on the table, base centre (x, y) in T, metres."""

    x_m: float
    y_m: float
    radius_m: float
    height_m: float
    colour_bgr: tuple[int, int, int] = (200, 120, 60)


def d435_depth_rms_m(z_m: np.ndarray, fx_px: float) -> np.ndarray:
    """D435 depth RMS error in metres at depth ``z_m`` for focal length ``fx_px``."""
    z_mm = np.asarray(z_m) * 1000.0
    return z_mm**2 * 0.08 / (fx_px * 50.0) / 1000.0


class TableScene:
    """A camera above a table plane.

    Args:
        intrinsics: Camera intrinsics, pixels.
        camera_height_m: Optical centre height above the table, metres.
        pitch_rad: Downward pitch of the optical axis from horizontal, radians.
        table_colour_bgr: Table colour.
    """

    def __init__(
        self,
        intrinsics: CameraIntrinsics,
        camera_height_m: float = 0.6,
        pitch_rad: float = math.radians(35),
        table_colour_bgr: tuple[int, int, int] = (90, 90, 90),
    ) -> None:
        self.intrinsics = intrinsics
        self.camera_height_m = float(camera_height_m)
        self.pitch_rad = float(pitch_rad)
        self.table_colour = np.array(table_colour_bgr, float)
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        x_c = np.array([0.0, -1.0, 0.0])
        y_c = np.array([-sp, 0.0, -cp])
        z_c = np.array([cp, 0.0, -sp])
        #: Rotation camera -> table (columns are the camera axes in T).
        self.R_ct = np.stack([x_c, y_c, z_c], axis=1)
        #: Camera position in T.
        self.t_ct = np.array([0.0, 0.0, self.camera_height_m])
        w, h = intrinsics.width_px, intrinsics.height_px
        u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        rays_c = np.stack(
            [
                (u - intrinsics.cx_px) / intrinsics.fx_px,
                (v - intrinsics.cy_px) / intrinsics.fy_px,
                np.ones_like(u),
            ],
            -1,
        )
        self._rays_c = rays_c  # z component 1: ray parameter t equals optical depth
        self._rays_t = rays_c @ self.R_ct.T

    def support_plane(self) -> SupportPlane:
        """The table plane in the camera frame."""
        n_c = self.R_ct.T @ np.array([0.0, 0.0, 1.0])
        return SupportPlane(normal=n_c, offset_m=self.camera_height_m)

    def to_camera(self, p_t: np.ndarray) -> np.ndarray:
        """Table-frame points (..., 3) to camera frame."""
        return (np.asarray(p_t, float) - self.t_ct) @ self.R_ct

    def direction_to_camera(self, d_t: np.ndarray) -> np.ndarray:
        """Table-frame direction to camera frame."""
        return np.asarray(d_t, float) @ self.R_ct

    def point_at(self, x_px: float, y_px: float, on_table_z_m: float = 0.0) -> tuple[float, float]:
        """Table (x, y) where pixel (x_px, y_px) meets the plane z_T = on_table_z_m."""
        i = self.intrinsics
        ray = self.R_ct @ np.array([(x_px - i.cx_px) / i.fx_px, (y_px - i.cy_px) / i.fy_px, 1.0])
        t = (on_table_z_m - self.camera_height_m) / ray[2]
        p = self.t_ct + t * ray
        return float(p[0]), float(p[1])

    def box_corners_camera(self, box: Box) -> np.ndarray:
        """The 8 corners of ``box`` in the camera frame, (8, 3), bottom four first."""
        c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
        pts = []
        for z in (0.0, box.height_m):
            for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
                lx, ly = sx * box.length_m / 2, sy * box.width_m / 2
                pts.append([box.x_m + c * lx - s * ly, box.y_m + s * lx + c * ly, z])
        return self.to_camera(np.array(pts))

    def project(self, p_c: np.ndarray) -> np.ndarray:
        """Camera-frame points (n, 3) to pixels (n, 2)."""
        i = self.intrinsics
        p = np.asarray(p_c, float)
        return np.stack([i.fx_px * p[:, 0] / p[:, 2] + i.cx_px, i.fy_px * p[:, 1] / p[:, 2] + i.cy_px], -1)

    def render(self, objects, noise: bool = False, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Render colour (H, W, 3) uint8 BGR and depth (H, W) float32 metres."""
        rays = self._rays_t
        o = self.t_ct
        h, w = rays.shape[:2]
        t_best = np.full((h, w), np.inf)
        normal = np.zeros((h, w, 3))
        colour = np.zeros((h, w, 3))
        # Table plane z = 0.
        with np.errstate(divide="ignore", invalid="ignore"):
            t_tab = np.where(rays[..., 2] < 0, -o[2] / rays[..., 2], np.inf)
        hit = t_tab < t_best
        t_best[hit] = t_tab[hit]
        normal[hit] = (0.0, 0.0, 1.0)
        colour[hit] = self.table_colour
        for obj in objects:
            if isinstance(obj, Box):
                t, n_obj = self._hit_box(obj, rays, o)
            elif isinstance(obj, Cylinder):
                t, n_obj = self._hit_cylinder(obj, rays, o)
            else:
                raise TypeError(
                    f"render_analytic: unsupported object {type(obj).__name__}, expected Box or Cylinder"
                )
            hit = t < t_best
            t_best[hit] = t[hit]
            normal[hit] = n_obj[hit]
            # Per-face tint so adjacent faces differ even under equal lighting.
            tint = 0.75 + 0.25 * np.abs(n_obj[hit]) @ np.array([0.2, 0.6, 1.0])
            colour[hit] = np.array(obj.colour_bgr, float) * tint[:, None]
        light = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
        shade = 0.35 + 0.65 * np.clip(np.abs(normal @ light), 0.0, 1.0)
        img = np.clip(colour * shade[..., None], 0, 255).astype(np.uint8)
        depth = np.where(np.isfinite(t_best), t_best, 0.0)  # ray z_c = 1, so t is optical depth
        if noise:
            rng = np.random.default_rng(seed)
            depth = depth + rng.standard_normal(depth.shape) * d435_depth_rms_m(depth, self.intrinsics.fx_px)
            depth[t_best == np.inf] = 0.0
        return img, depth.astype(np.float32)

    @staticmethod
    def _hit_box(box: Box, rays: np.ndarray, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
        r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # box -> table
        centre = np.array([box.x_m, box.y_m, box.height_m / 2])
        d = rays @ r  # directions in the box frame
        p = (o - centre) @ r
        half = np.array([box.length_m, box.width_m, box.height_m]) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - p) / d
            t2 = (half - p) / d
        tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
        t_near = np.nanmax(tmin, axis=-1)
        t_far = np.nanmin(tmax, axis=-1)
        hit = (t_near <= t_far) & (t_near > 0)
        axis = np.nanargmax(tmin, axis=-1)
        sign = -np.sign(np.take_along_axis(d, axis[..., None], -1)[..., 0])
        n_box = np.zeros(rays.shape)
        np.put_along_axis(n_box, axis[..., None], sign[..., None], -1)
        return np.where(hit, t_near, np.inf), n_box @ r.T

    @staticmethod
    def _hit_cylinder(cyl: Cylinder, rays: np.ndarray, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = o - np.array([cyl.x_m, cyl.y_m, 0.0])
        dx, dy, dz = rays[..., 0], rays[..., 1], rays[..., 2]
        a = dx**2 + dy**2
        b = 2 * (p[0] * dx + p[1] * dy)
        cc = p[0] ** 2 + p[1] ** 2 - cyl.radius_m**2
        disc = b**2 - 4 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(disc)) / (2 * a)
            z_side = p[2] + t_side * dz
            side_ok = (disc >= 0) & (t_side > 0) & (z_side >= 0) & (z_side <= cyl.height_m)
            t_cap = (cyl.height_m - p[2]) / dz
            xc, yc = p[0] + t_cap * dx, p[1] + t_cap * dy
            cap_ok = (t_cap > 0) & (xc**2 + yc**2 <= cyl.radius_m**2)
        t = np.where(side_ok, t_side, np.inf)
        use_cap = cap_ok & (np.where(cap_ok, t_cap, np.inf) < t)
        t = np.where(use_cap, t_cap, t)
        n = np.zeros(rays.shape)
        n[..., 0] = p[0] + t_side * dx
        n[..., 1] = p[1] + t_side * dy
        n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
        n[use_cap] = (0.0, 0.0, 1.0)
        return t, n


# ---- helpers for tests and the benchmark ----------------------------------------------------

#: D435-like 848x480 and a VGA colour camera.
D435_848 = CameraIntrinsics(447.0, 447.0, 424.0, 240.0, 848, 480)
VGA = CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)


def scene_at_range(intr, pitch_deg, range_m=1.0):
    """Camera pitched down ``pitch_deg`` with the object at ``range_m`` along the optical axis."""
    p = math.radians(pitch_deg)
    return TableScene(intr, camera_height_m=range_m * math.sin(p), pitch_rad=p), range_m * math.cos(p)


def gt_detection(scene, box, margin_px=0.0, label="box"):
    """Detection whose image box is the tight box of the projected corners plus margin_px."""
    uv = scene.project(scene.box_corners_camera(box))
    (x1, y1), (x2, y2) = uv.min(0), uv.max(0)
    return Detection(
        label=label,
        score=1.0,
        box=BoundingBox2D(
            x1_px=x1 - margin_px, y1_px=y1 - margin_px, x2_px=x2 + margin_px, y2_px=y2 + margin_px
        ),
        centre=Vector3(frame_id="monitor/camera", x_m=0.0, y_m=0.0),
    )


def noisy(depth, fx_px, rng):
    """Depth plus D435-like Gaussian noise, float32 metres."""
    return (depth + rng.standard_normal(depth.shape) * d435_depth_rms_m(depth, fx_px)).astype(np.float32)


def frame(colour, depth, intr, n=1, stamp_s=0.0):
    """An RGBDFrame without going through a device."""
    return RGBDFrame(colour, depth, intr, stamp_s, n)


def expected_camera_yaw(scene, box):
    """Camera-frame yaw (x-z plane convention) of the box's length edge, radians."""
    d = scene.direction_to_camera([math.cos(box.yaw_rad), math.sin(box.yaw_rad), 0.0])
    return math.atan2(d[2], d[0])


def yaw_error_deg(a_rad, b_rad):
    """Difference modulo pi (the length edge has no sign)."""
    return abs(math.degrees((a_rad - b_rad + math.pi / 2) % math.pi - math.pi / 2))


def mean_corner_error_px(scene, corners_a, corners_b):
    """Mean pixel distance between two corner sets after optimal matching (cuboid symmetry)."""
    ua, ub = scene.project(corners_a), scene.project(corners_b)
    d = np.linalg.norm(ua[:, None] - ub[None], axis=-1)
    r, c = linear_sum_assignment(d)
    return float(d[r, c].mean())
