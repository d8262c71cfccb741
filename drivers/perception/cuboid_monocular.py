"""Single-image cuboid (CubeSLAM-style, Yang & Scherer 2019) with a known support plane.

Proposals: the object yaw is sampled around the camera-facing direction (+-45 deg, 6 deg steps;
a cuboid repeats every 90 deg), which fixes the three vanishing points. For each yaw a contact
point is sampled along the 2D box's bottom edge (CubeSLAM samples the top corner instead; with
a known ground plane the bottom contact lifts to 3D exactly, which is the same one-parameter
family). The remaining corners follow from ray intersections: the side extents from the
left/right box edges, the depth from the top edge, the height from the remaining side; both
2-face and 3-face configurations come out of the same construction because each box edge is
matched against the extreme projected corner. Proposals that do not fit the box are dropped.
Scoring is CubeSLAM's: Canny distance-transform error along the visible edges, LSD line-angle
alignment with the vanishing points, and a skew prior. The best proposal is refined on a finer
yaw/contact grid (coarse-to-fine), and is already 3D (ground-plane lift).

The construction is vectorised numpy over all proposals, written here because there is no
library implementation of CubeSLAM's proposal geometry.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from drivers.camera_types import RGBDFrame
from drivers.messages import Detection
from drivers.perception.cuboid_types import CuboidFit, SupportPlane, make_cuboid

# Edges as corner index pairs (corners: bottom 0-3 = B, B+aR, B+aR+aL, B+aL; top 4-7 likewise).
_EDGES = np.array(
    [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]]
)
# Faces as corner quads; the two faces adjacent to each edge.
_FACES = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
_EDGE_FACES = np.array(
    [[0, 2], [0, 3], [0, 4], [0, 5], [1, 2], [1, 3], [1, 4], [1, 5], [2, 5], [2, 3], [3, 4], [4, 5]]
)


def _solve_along(p0: np.ndarray, d: np.ndarray, coord: np.ndarray, axis: int) -> np.ndarray:
    """Length l with the projection of p0 + l d at normalised image coordinate ``coord`` on
    ``axis`` (0 = x, 1 = y): p_axis = coord * p_z, linear in l."""
    with np.errstate(divide="ignore", invalid="ignore"):
        num = coord * p0[..., 2] - p0[..., axis]
        den = d[..., axis] - coord * d[..., 2]
        length = num / den
    return np.where(np.isfinite(length) & (length > 0), length, np.inf)


class MonocularCuboidEstimator:
    """Cuboid from the colour image, the 2D box and the support plane.

    Args:
        plane: Support plane in the camera frame (the camera-to-support-plane transform, e.g.
            ``SupportPlane.from_camera_pose(height_m, pitch_rad)``).
        yaw_range_rad: Half-range of the yaw samples around the camera-facing direction.
        yaw_step_rad: Coarse yaw step.
        n_contacts: Contact-point samples along the box's bottom edge.
        box_tolerance_px: Largest allowed gap between a proposal's projected box and the 2D box.
        weight_angle: Weight of the line-angle error (CubeSLAM default 0.8).
        weight_skew: Weight of the skew prior (CubeSLAM default 1.5).
        max_skew: Aspect ratio above which the skew prior penalises.
        frame_id: Frame name of the outputs.
    """

    method = "monocular"

    def __init__(
        self,
        plane: SupportPlane,
        yaw_range_rad: float = math.radians(45),
        yaw_step_rad: float = math.radians(6),
        n_contacts: int = 10,
        box_tolerance_px: float = 3.0,
        weight_angle: float = 0.8,
        weight_skew: float = 1.5,
        max_skew: float = 3.0,
        refine: bool = True,
        frame_id: str = "monitor/camera",
    ) -> None:
        if plane is None:
            raise ValueError(
                "MonocularCuboidEstimator: plane (camera-to-support-plane transform) is required"
            )
        self.plane = plane
        self.yaw_range_rad = yaw_range_rad
        self.yaw_step_rad = yaw_step_rad
        self.n_contacts = n_contacts
        self.box_tolerance_px = box_tolerance_px
        self.weight_angle = weight_angle
        self.weight_skew = weight_skew
        self.max_skew = max_skew
        self.refine = refine
        self.frame_id = frame_id
        self._lsd = cv2.createLineSegmentDetector() if hasattr(cv2, "createLineSegmentDetector") else None

    # ---- geometry -------------------------------------------------------------------------
    def proposals(
        self, box: tuple[float, float, float, float], K: np.ndarray, yaws: np.ndarray, contacts_px: np.ndarray
    ):
        """All proposals for the yaw and contact samples.

        Returns:
            (corners (P, 8, 3) camera frame metres, yaw per proposal (P,), lengths (P, 2) along
            (a, b) metres, heights (P,) metres), only proposals that fit the box.
        """
        x1, y1, x2, y2 = box
        n = self.plane.normal
        e1, e2 = self.plane.basis()
        Kinv = np.linalg.inv(K)
        xn1, xn2 = (x1 - K[0, 2]) / K[0, 0], (x2 - K[0, 2]) / K[0, 0]
        yn1 = (y1 - K[1, 2]) / K[1, 1]
        # Bottom contact on the ground plane (ray-plane intersection).
        rays = (Kinv @ np.stack([contacts_px, np.full_like(contacts_px, y2), np.ones_like(contacts_px)])).T
        t = -self.plane.offset_m / (rays @ n)
        B = rays * t[:, None]
        g = B.mean(axis=0) - (B.mean(axis=0) @ n) * n  # viewing direction in the plane
        A = np.cos(yaws)[:, None] * e1 + np.sin(yaws)[:, None] * e2
        Bd = np.cross(n, A)
        a1 = A * np.where(A @ g >= 0, 1.0, -1.0)[:, None]
        a2 = Bd * np.where(Bd @ g >= 0, 1.0, -1.0)[:, None]
        right_first = a1[:, 0] >= a2[:, 0]
        aR = np.where(right_first[:, None], a1, a2)
        aL = np.where(right_first[:, None], a2, a1)
        Y, C = len(yaws), len(contacts_px)
        h_max = 3.0 * (y2 - y1) / K[1, 1] * float(np.max(B[:, 2]))
        hs = np.linspace(0.005, h_max, 48)
        # Broadcast: (Y, C, H, 3)
        Bb = B[None, :, None, :]
        aRb, aLb = aR[:, None, None, :], aL[:, None, None, :]
        hn = hs[None, None, :, None] * n
        out = []
        for variant in (0, 1):
            first, second = (aRb, aLb) if variant == 0 else (aLb, aRb)
            edge_first, edge_check = (xn2, x1) if variant == 0 else (xn1, x2)
            l1 = np.minimum(
                _solve_along(Bb, first, edge_first, 0), _solve_along(Bb + hn, first, edge_first, 0)
            )
            l1 = np.broadcast_to(l1, (Y, C, len(hs)))
            P0 = Bb + l1[..., None] * first + hn
            l2 = _solve_along(P0, np.broadcast_to(second, P0.shape), yn1, 1)
            corners = self._corners(
                np.broadcast_to(Bb, P0.shape),
                l1[..., None] * first,
                l2[..., None] * second,
                np.broadcast_to(hn, P0.shape),
            )
            uv = self._project(corners, K)
            resid = (uv[..., 0].min(-1) - x1) if variant == 0 else (uv[..., 0].max(-1) - x2)
            ok = np.isfinite(l1) & np.isfinite(l2) & np.isfinite(resid)
            resid = np.where(ok, resid, np.nan)
            # First sign change of the residual along h, linear interpolation.
            s = np.sign(resid)
            change = (
                (s[..., :-1] * s[..., 1:] <= 0) & np.isfinite(resid[..., :-1]) & np.isfinite(resid[..., 1:])
            )
            has = change.any(-1)
            k = np.argmax(change, axis=-1)
            r0 = np.take_along_axis(resid, k[..., None], -1)[..., 0]
            r1 = np.take_along_axis(resid, k[..., None] + 1, -1)[..., 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.clip(np.where(r0 != r1, r0 / (r0 - r1), 0.0), 0, 1)
            h = hs[k] + frac * (hs[1] - hs[0])
            yi, ci = np.nonzero(has)
            out.append(self._build(B[ci], yi, h[yi, ci], variant, aR, aL, right_first, yaws, edge_first, yn1))
            # 2-face configuration: the contact corner's own vertical edge touches the side of
            # the box, so the contact is pinned to the box corner and the free parameter is the
            # height (CubeSLAM samples the top corner for this case).
            Bc = ray_corner = Kinv @ np.array([x1 if variant == 0 else x2, y2, 1.0])
            Bc = ray_corner * (-self.plane.offset_m / float(ray_corner @ n))
            yi2, hi2 = np.meshgrid(np.arange(Y), np.arange(len(hs)), indexing="ij")
            out.append(
                self._build(
                    np.broadcast_to(Bc, (yi2.size, 3)),
                    yi2.ravel(),
                    hs[hi2.ravel()],
                    variant,
                    aR,
                    aL,
                    right_first,
                    yaws,
                    edge_first,
                    yn1,
                )
            )
        corners = np.concatenate([o[0] for o in out])
        yaw = np.concatenate([o[1] for o in out])
        dims = np.concatenate([o[2] for o in out])
        hh = np.concatenate([o[3] for o in out])
        uv = self._project(corners, K)
        gap = np.max(
            np.abs(
                np.stack(
                    [
                        uv[..., 0].min(-1) - x1,
                        uv[..., 1].min(-1) - y1,
                        uv[..., 0].max(-1) - x2,
                        uv[..., 1].max(-1) - y2,
                    ],
                    -1,
                )
            ),
            -1,
        )
        keep = (gap < self.box_tolerance_px) & (corners[..., 2].min(-1) > 0.05)
        return corners[keep], yaw[keep], dims[keep], hh[keep]

    def _build(self, Bs, yi, h, variant, aR, aL, right_first, yaws, edge_first, yn1):
        """Corners of the proposals with contacts ``Bs`` (n, 3), yaw indices ``yi`` and heights ``h``:
        first side from the left/right box edge, second from the top edge."""
        n = self.plane.normal
        hv = h[:, None] * n
        f, sd = (aR, aL) if variant == 0 else (aL, aR)
        fr, sc = f[yi], sd[yi]
        l1 = np.minimum(_solve_along(Bs, fr, edge_first, 0), _solve_along(Bs + hv, fr, edge_first, 0))
        l2 = _solve_along(Bs + l1[:, None] * fr + hv, sc, yn1, 1)
        good = np.isfinite(l1) & np.isfinite(l2)
        corners = self._corners(Bs, l1[:, None] * fr, l2[:, None] * sc, hv)
        la = np.where(right_first[yi] == (variant == 0), l1, l2)  # length along the yaw axis
        lb = np.where(right_first[yi] == (variant == 0), l2, l1)
        return corners[good], yaws[yi][good], np.stack([la, lb], -1)[good], h[good]

    @staticmethod
    def _corners(B, dR, dL, hv):
        with np.errstate(invalid="ignore"):  # inf lengths of rejected proposals
            bottom = [B, B + dR, B + dR + dL, B + dL]
            return np.stack(bottom + [c + hv for c in bottom], axis=-2)

    @staticmethod
    def _project(p, K):
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.stack([K[0, 0] * p[..., 0] / z + K[0, 2], K[1, 1] * p[..., 1] / z + K[1, 2]], -1)

    # ---- scoring ----------------------------------------------------------------------------
    def _image_cues(self, image: np.ndarray, box):
        x1, y1, x2, y2 = box
        H, W = image.shape[:2]
        m = 10
        X1, Y1 = max(0, int(x1) - m), max(0, int(y1) - m)
        X2, Y2 = min(W, int(math.ceil(x2)) + m), min(H, int(math.ceil(y2)) + m)
        grey = (
            cv2.cvtColor(image[Y1:Y2, X1:X2], cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image[Y1:Y2, X1:X2]
        )
        edges = cv2.Canny(grey, 30, 90)
        dist = cv2.distanceTransform(255 - edges, cv2.DIST_L2, 3)
        if self._lsd is not None:
            lines = self._lsd.detect(grey)[0]
        else:  # headless builds without LSD: probabilistic Hough on the Canny edges
            lines = cv2.HoughLinesP(edges, 1, math.pi / 180, 20, minLineLength=10, maxLineGap=3)
        segs = np.zeros((0, 4)) if lines is None else lines.reshape(-1, 4).astype(np.float64)
        segs = segs + np.array([X1, Y1, X1, Y1])
        seg_len = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
        segs, seg_len = segs[seg_len > 8], seg_len[seg_len > 8]
        return dist, (X1, Y1), segs, seg_len

    def _scores(self, corners, yaws, dims, K, cues):
        dist, (X1, Y1), segs, seg_len = cues
        uv = self._project(corners, K)
        # Visible faces: outward normal facing the camera.
        centre = corners.mean(axis=1, keepdims=True)
        fc = corners[:, _FACES].mean(axis=2)  # (P, 6, 3)
        fn = fc - centre
        visible = np.einsum("pfk,pfk->pf", fn, fc) < 0
        edge_vis = visible[:, _EDGE_FACES].any(-1)  # (P, 12)
        ts = np.linspace(0.05, 0.95, 10)
        p0, p1 = uv[:, _EDGES[:, 0]], uv[:, _EDGES[:, 1]]
        pts = p0[:, :, None, :] + (p1 - p0)[:, :, None, :] * ts[None, None, :, None]  # (P, 12, 10, 2)
        xi = np.clip(np.rint(pts[..., 0] - X1).astype(int), 0, dist.shape[1] - 1)
        yi = np.clip(np.rint(pts[..., 1] - Y1).astype(int), 0, dist.shape[0] - 1)
        d = np.minimum(dist[yi, xi], 20.0).mean(-1)  # (P, 12), px
        dist_err = (d * edge_vis).sum(-1) / np.maximum(edge_vis.sum(-1), 1)
        # Line-angle alignment with the vanishing points (a function of yaw only).
        uyaw, inv = np.unique(yaws, return_inverse=True)
        ang_err = np.zeros(len(uyaw))
        if len(segs):
            n = self.plane.normal
            e1, e2 = self.plane.basis()
            mid = 0.5 * (segs[:, :2] + segs[:, 2:])
            seg_ang = np.arctan2(segs[:, 3] - segs[:, 1], segs[:, 2] - segs[:, 0])
            for j, yw in enumerate(uyaw):
                a = math.cos(yw) * e1 + math.sin(yw) * e2
                best = np.full(len(segs), math.pi / 2)
                for dirn in (a, np.cross(n, a), n):
                    vp = K @ dirn  # homogeneous vanishing point
                    vx, vy = vp[0] - mid[:, 0] * vp[2], vp[1] - mid[:, 1] * vp[2]
                    diff = np.abs((np.arctan2(vy, vx) - seg_ang + math.pi / 2) % math.pi - math.pi / 2)
                    best = np.minimum(best, diff)
                ang_err[j] = float((best * seg_len).sum() / seg_len.sum())
        ang = ang_err[inv]
        skew = np.maximum(dims.max(-1) / np.maximum(dims.min(-1), 1e-6) - self.max_skew, 0.0)
        dn = dist_err / max(float(dist_err.max()), 1e-9)
        an = ang / max(float(ang.max()), 1e-9)
        return dn + self.weight_angle * an + self.weight_skew * skew, dist_err, ang

    # ---- interface --------------------------------------------------------------------------
    def fit(self, frame: RGBDFrame, detection: Detection) -> CuboidFit | None:
        """Best cuboid proposal, or None when no proposal fits the box."""
        if detection.box is None:
            raise ValueError("MonocularCuboidEstimator: Detection.box is required (an image box in pixels)")
        t0 = time.perf_counter()
        b = detection.box
        box = (b.x1_px, b.y1_px, b.x2_px, b.y2_px)
        K = frame.intrinsics.matrix()
        cues = self._image_cues(frame.colour, box)
        # Camera-facing yaw: the viewing direction through the box centre, in the plane basis.
        e1, e2 = self.plane.basis()
        ray = np.linalg.inv(K) @ np.array([0.5 * (box[0] + box[2]), box[3], 1.0])
        face = math.atan2(float(ray @ e2), float(ray @ e1))
        k = int(self.yaw_range_rad / self.yaw_step_rad + 1e-9)
        yaws = face + self.yaw_step_rad * np.arange(-k, k + 1)  # symmetric, includes face-on
        contacts = np.linspace(box[0] + 0.5, box[2] - 0.5, self.n_contacts)
        best = self._best(box, K, yaws, contacts, cues)
        n_prop = best[-1] if best else 0
        if best and self.refine:
            step = math.radians(1.0)
            fine_yaws = best[1] + np.arange(-self.yaw_step_rad, self.yaw_step_rad + 1e-9, step)
            w = (box[2] - box[0]) / max(self.n_contacts - 1, 1)
            c0 = best[4]
            fine_c = np.clip(np.linspace(c0 - w, c0 + w, 9), box[0] + 0.5, box[2] - 0.5)
            fine = self._best(box, K, fine_yaws, fine_c, cues)
            if fine:
                n_prop += fine[-1]
                best = fine
        if not best:
            return None
        corners, yaw, dims, h, _, score, _ = best
        footprint = corners[:4].mean(axis=0)
        centre_uv = (float(footprint @ e1), float(footprint @ e2))
        elapsed = time.perf_counter() - t0
        return make_cuboid(
            detection.label,
            self.plane,
            centre_uv,
            (float(dims[0]), float(dims[1])),
            float(yaw),
            float(h),
            self.frame_id,
            frame.stamp_s,
            self.method,
            {
                "n_proposals": int(n_prop),
                "score": float(score),
                "time_per_proposal_s": elapsed / max(n_prop, 1),
            },
        )

    def _best(self, box, K, yaws, contacts, cues):
        corners, yaw, dims, h = self.proposals(box, K, yaws, contacts)
        if len(corners) == 0:
            return None
        score, _, _ = self._scores(corners, yaw, dims, K, cues)
        i = int(np.argmin(score))
        # Recover the contact pixel of the winner (bottom-most projected corner).
        uv = self._project(corners[i], K)
        contact = float(uv[np.argmax(uv[:, 1]), 0])
        return corners[i], yaw[i], dims[i], h[i], contact, score[i], len(corners)

    def estimate(self, frame: RGBDFrame, detection: Detection):
        """Wire message of :meth:`fit`, or None."""
        fit = self.fit(frame, detection)
        return None if fit is None else fit.estimate
