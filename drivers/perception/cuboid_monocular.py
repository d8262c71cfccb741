"""Single-image estimate of the whole object, box or cylinder, on a known support plane.

The estimate is of the object, not of its 2D box: the primitive is fitted to the object's
outline measured in the colour image, to a fraction of a pixel, and which primitive it is (box
or vertical cylinder) is decided from the image, not from the detector's label.

1. **Outline** (:func:`outline_points`): the outermost colour-gradient edge along every row and
   column of the detector's box (cv2.Sobel, parabolic sub-pixel peak), and the second edge below
   the top (the near boundary of the top face). The detector's box only says where to look
   (within ``search_px``); the edges, and so the estimate, carry the image's own noise.
2. **Box start** (CubeSLAM, Yang & Scherer 2019): the object yaw is sampled around the
   camera-facing direction (+-45 deg, 6 deg steps; a cuboid repeats every 90 deg), which fixes
   the three vanishing points. For each yaw a contact point is sampled along the 2D box's
   bottom edge (CubeSLAM samples the top corner instead; with a known ground plane the bottom
   contact lifts to 3D exactly, which is the same one-parameter family). The remaining corners
   follow from ray intersections: the side extents from the left/right box edges, the depth
   from the top edge, the height from the remaining side; both 2-face and 3-face
   configurations come out of the same construction because each box edge is matched against
   the extreme projected corner. Proposals that do not fit the box are dropped. Scoring is
   CubeSLAM's: Canny distance-transform error along the visible edges, LSD line-angle alignment
   with the vanishing points, and a skew prior. The best proposal is refined on a finer
   yaw/contact grid (coarse-to-fine), and is already 3D (ground-plane lift).
3. **Outline fits** (:class:`_Silhouette`, robust least squares with scipy's soft-L1 loss,
   :func:`drivers.perception.robust_fit.soft_l1_fit`): a box
   (centre, yaw, two sides, height) from the CubeSLAM start, and an upright cylinder (centre,
   radius, height) from a closed-form start. The outline of an upright convex solid is the
   convex hull of its projected vertices; for a cylinder that is the two tangent lines of its
   side, which fix its diameter and axis, and the elliptic arcs of its end circles, which fix
   the ground contact (on the known plane) and the top. A box seen face-on has a depth its
   outline does not fix; the top face's near edge does, which is why it is fitted as well.
4. **Decision**: the cylinder wins when the side's shading varies across the rows as a
   curved surface's does (:func:`shading_contrast`) and its outline residual is not clearly
   above the box's (or, when the object is too narrow for the shading, when its outline
   residual is clearly below the box's); else the box. The box outline fit replaces CubeSLAM's box
   when its robust residual scale is small (CubeSLAM's box is kept otherwise).

Assumed: the object stands upright on the known plane (the camera-to-plane transform is
given), is convex, and is a box or a vertical cylinder; the image has no lens distortion
(rectified) and the object's outline differs from its background in colour; its faces are
untextured enough that the outermost edge along a row is the outline and that a box face is
evenly lit. What an occluder hides is not modelled beyond the robust loss: the occluder's
edges inside the outline count as outliers, so a large occlusion biases the fit (measured in
``python -m benchmarks.accuracy``, the "occluded" cases). The covariance of the outline fit
gives ``centre_sd_m`` and ``width_sd_m`` (independent edge errors of the residual scale, at
least the 1/sqrt(12) px of pixel quantisation: a lower bound); a fit whose centre or width
is not fixed by the image to ``ill_posed_sd_m`` is flagged ``info["ill_posed"]``.

The CubeSLAM construction is vectorised numpy over all proposals, written here because there
is no library implementation of CubeSLAM's proposal geometry; the outline scans and the
convex-polygon distance are hand-written for the same reason (noted where they are).
"""

from __future__ import annotations

import dataclasses
import math
import time

import cv2
import numpy as np

from drivers.camera_types import RGBDFrame
from drivers.messages import Detection
from drivers.perception.cuboid_types import CuboidFit, SupportPlane, make_cuboid
from drivers.perception.quantiles import median, percentiles
from drivers.perception.robust_fit import soft_l1_fit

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
    return _solve_along_xyz(p0[..., axis], p0[..., 2], d[..., axis], d[..., 2], coord)


def _solve_along_xyz(p_axis, p_z, d_axis, d_z, coord) -> np.ndarray:
    """:func:`_solve_along` on the coordinates (arrays that broadcast): the proposal grid keeps
    one array per coordinate."""
    with np.errstate(divide="ignore", invalid="ignore"):
        length = (coord * p_z - p_axis) / (d_axis - coord * d_z)
    return np.where(np.isfinite(length) & (length > 0), length, np.inf)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (broadcast over the leading axes), numpy's products in numpy's
    order: np.cross's own overhead (~20 us a call) is more than the work on a few yaws."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0], out[..., 1], out[..., 2] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return out


def _project(p: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pinhole projection of camera-frame points (..., 3) to pixels (..., 2)."""
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([K[0, 0] * p[..., 0] / z + K[0, 2], K[1, 1] * p[..., 1] / z + K[1, 2]], -1)


# ---- image outline ---------------------------------------------------------------------------


def _first_peaks(prof: np.ndarray, floor: float, start: np.ndarray | None = None):
    """The outermost strong edge of every row of ``prof`` (k, L), from column ``start`` (k,) on
    (0 when None): the first local maximum that reaches 40 % of the row's largest value (and
    ``floor``), located to a fraction of a sample by a parabola through it and its neighbours
    (hand-written, no library call for it; a step between two pixels gives two equal Sobel
    responses, and the parabola puts the edge at their midpoint). Vectorised over the rows.

    Returns:
        (positions (k,), NaN where a row has no such edge; integer peak indices (k,)).
    """
    k, n = prof.shape
    out = np.full(k, np.nan)
    if n < 3 or k == 0:
        return out, np.zeros(k, int)
    p = prof if start is None else np.where(np.arange(n)[None, :] >= start[:, None], prof, 0.0)
    if start is not None:  # too short a rest, like _first_peak's
        short = n - start < 3
    else:
        short = np.zeros(k, bool)
    thr = np.maximum(0.4 * p.max(axis=1), floor)
    above = p >= thr[:, None]
    ok = above.any(axis=1) & ~short
    i = np.argmax(above, axis=1)
    r = np.arange(k)
    for _ in range(n):  # climb to the local maximum
        up = (i + 1 < n) & (p[r, np.minimum(i + 1, n - 1)] > p[r, i])
        if not up.any():
            break
        i = np.where(up, i + 1, i)
    inner = (i > 0) & (i + 1 < n)  # the parabola uses the samples either side, masked or not
    g0, g1, g2 = prof[r, np.maximum(i - 1, 0)], prof[r, i], prof[r, np.minimum(i + 1, n - 1)]
    den = g0 - 2.0 * g1 + g2
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(inner & (den < 0), np.clip(0.5 * (g0 - g2) / den, -0.5, 0.5), 0.0)
    out[ok] = (i + off)[ok]
    return out, i


def _channel_norm(g: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last (colour channel) axis, the channels added one after the
    other as ``.sum(-1)`` adds them: numpy's reduction over an axis of 3 costs ~10x as much."""
    q = g * g
    total = q[..., 0]
    for c in range(1, q.shape[-1]):
        total = total + q[..., c]
    return np.sqrt(total)


@dataclasses.dataclass(frozen=True)
class Outline:
    """Sub-pixel edge points of one object in the image (x, y pixels, pixel centres at integers).

    Attributes:
        points: (n, 2) points of the outer outline.
        top_inner: (m, 2) points of the second edge below the outline's top, per column: the
            near boundary of a visible top face (a box's front top edges, a cylinder's near rim).
        rows: (k, 3) per scanned row: row, left and right outline x.
    """

    points: np.ndarray
    top_inner: np.ndarray
    rows: np.ndarray


def outline_points(
    image: np.ndarray,
    box: tuple[float, float, float, float],
    search_px: int = 4,
    floor: float = 40.0,
    max_lines: int = 96,
) -> Outline:
    """The object's outline inside (and ``search_px`` around) a 2D box, from the image gradients.

    Each row of the box grown by ``search_px`` is scanned from the left and from the right for the
    first strong colour-gradient peak (cv2.Sobel per channel, gradient norm), located to a fraction
    of a pixel; each column of it likewise from the top and the bottom. The grown box, not the box:
    a detector box jitters by a pixel or two, and a box edge inside the outline must not lose the
    outline's rows beyond it (a face-on box's top face is a band a few rows high, and the depth is
    in it). Which rows are kept when ``max_lines`` thins them is fixed in image rows, not box
    rows. Only the outermost edge counts, so the object's inner edges (face boundaries, a
    cylinder's shading) do not; a column hit counts only inside the rows' left/right extent (a
    column beside the object would find the background's edges).
    The edges come from the image, not from the box, so they carry the colour sensor's noise.

    Args:
        image: BGR (or grey) image.
        box: (x1, y1, x2, y2) pixels; the edges may be off by up to ``search_px``.
        max_lines: Most rows (and columns) whose points are returned; a larger object gives
            every k-th (the fits' cost grows with the points, their information hardly: the
            edge errors of neighbouring rows are correlated). All rows are scanned for ``rows``.
        floor: Smallest gradient norm that counts as an edge (Sobel units; colour noise of ~2 DN
            gives ~15).
    """
    x1, y1, x2, y2 = box
    H, W = image.shape[:2]
    m = search_px + 2
    X1, Y1 = max(0, int(math.floor(x1)) - m), max(0, int(math.floor(y1)) - m)
    X2, Y2 = min(W, int(math.ceil(x2)) + m), min(H, int(math.ceil(y2)) + m)
    crop = image[Y1:Y2, X1:X2].astype(np.float32)
    gx = cv2.Sobel(crop, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(crop, cv2.CV_32F, 0, 1, ksize=3)
    if crop.ndim == 3:
        gx, gy = _channel_norm(gx), _channel_norm(gy)
    else:
        gx, gy = np.abs(gx), np.abs(gy)
    lo_x, hi_x = max(1, int(round(x1)) - X1 - search_px), min(X2 - X1 - 1, int(round(x2)) - X1 + search_px)
    lo_y, hi_y = max(1, int(round(y1)) - Y1 - search_px), min(Y2 - Y1 - 1, int(round(y2)) - Y1 + search_px)
    mid_x, mid_y = int(0.5 * (x1 + x2)) - X1, int(0.5 * (y1 + y2)) - Y1
    r0, r1, c0, c1 = lo_y, hi_y, lo_x, hi_x
    row_step = max(1, math.ceil((r1 - r0) / max_lines))
    col_step = max(1, math.ceil((c1 - c0) / max_lines))
    c_first = c0 + (-(c0 + X1)) % col_step  # thinned columns at fixed image columns
    empty = np.zeros((0, 2))
    if r1 <= r0 or c1 <= c0:
        return Outline(empty, empty, np.zeros((0, 3)))
    # Rows: from the left and from the right.
    rr = np.arange(r0, r1)
    xl = lo_x + _first_peaks(gx[r0:r1, lo_x : mid_x + 1], floor)[0]
    xr = hi_x - 1 - _first_peaks(gx[r0:r1, mid_x:hi_x][:, ::-1], floor)[0]
    seen = np.isfinite(xl) & np.isfinite(xr)
    span_l = np.full(Y2 - Y1 + 1, np.nan)
    span_r = np.full(Y2 - Y1 + 1, np.nan)
    span_l[rr[seen]], span_r[rr[seen]] = xl[seen], xr[seen]
    pick = seen & ((rr + Y1) % row_step == 0)
    row_pts = np.concatenate([np.stack([xl[pick], rr[pick]], 1), np.stack([xr[pick], rr[pick]], 1)])
    # Columns: from the top (and the next edge below it) and from the bottom.
    cc = np.arange(c_first, c1, col_step)
    top_p = gy[lo_y : mid_y + 1, cc].T
    t_top, i_top = _first_peaks(top_p, floor)
    y_top = lo_y + t_top
    y_bot = hi_y - 1 - _first_peaks(gy[mid_y:hi_y, cc][::-1].T, floor)[0]

    def within_rows(y):  # the column hit lies inside the left/right extent of its row
        fin = np.isfinite(y)
        yy = np.where(fin, y, 0.0)
        a = np.clip(np.rint(yy - 0.5).astype(int), 0, len(span_l) - 1)
        b = np.clip(np.rint(yy + 0.5).astype(int), 0, len(span_l) - 1)
        use_a = np.isfinite(span_l[a])
        left, right = np.where(use_a, span_l[a], span_l[b]), np.where(use_a, span_r[a], span_r[b])
        with np.errstate(invalid="ignore"):
            return fin & np.isfinite(left) & (left - 1.0 <= cc) & (cc <= right + 1.0)

    keep_top, keep_bot = within_rows(y_top), within_rows(y_bot)
    col_pts = np.concatenate(
        [np.stack([cc[keep_top], y_top[keep_top]], 1), np.stack([cc[keep_bot], y_bot[keep_bot]], 1)]
    )
    t_in = _first_peaks(top_p, floor, start=i_top + 2)[0]  # the next edge below the top one
    has_in = keep_top & np.isfinite(t_in)
    inner = np.stack([cc[has_in], lo_y + t_in[has_in]], 1)
    off = np.array([X1, Y1], float)
    rows_a = np.stack([rr[seen] + Y1, xl[seen] + X1, xr[seen] + X1], 1)
    return Outline(np.concatenate([row_pts, col_pts]) + off, inner + off, rows_a)


def shading_contrast(image: np.ndarray, rows: np.ndarray, inset_px: float = 1.5) -> float:
    """How far the object's brightness across each row departs from at most two flat faces.

    A box seen from anywhere shows at most two side faces across a row, each evenly lit (one
    normal); a cylinder's side turns continuously, so its shading varies across the row. Per
    row the interior grey levels are fitted by two constants with the best split (cumulative
    sums, hand-written: O(n)); the median residual RMS over the rows is divided by the image
    noise, measured down the columns (an upright box face and an upright cylinder's side are
    both uniform along the vertical, so the difference to the next row is noise alone). About
    1 for flat faces, more for a shaded curved side.

    Args:
        rows: (k, 3) rows of the object: row, left and right x (:attr:`Outline.rows`), pixels.
        inset_px: Pixels left out next to the outline (mixed with the background).
    """
    # All rows at once, each padded to the longest (a loop over the rows was ~10 numpy calls
    # a row); the cumulative sums of a row's own samples come out the same with the padding
    # after them. Grey levels only of the rows' bounding box (cvtColor is per pixel).
    rows = np.asarray(rows, float).reshape(-1, 3)
    r = rows[:, 0].astype(int)
    a = np.ceil(rows[:, 1] + inset_px).astype(int)
    n = np.floor(rows[:, 2] - inset_px).astype(int) + 1 - a
    use = (n >= 8) & (r + 1 < image.shape[0])
    if not use.any():
        return math.nan
    r, a, n = r[use], a[use], n[use]
    r0, c0 = int(r.min()), int(a.min())
    crop = image[r0 : int(r.max()) + 2, c0 : int((a + n).max())]
    grey = (cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else crop).astype(np.float64)
    L = int(n.max())
    j = np.arange(L)
    inside = j < n[:, None]
    cols = np.minimum(a[:, None] - c0 + j, grey.shape[1] - 1)
    g = np.where(inside, grey[(r - r0)[:, None], cols], 0.0)
    c1, c2 = np.cumsum(g, axis=1), np.cumsum(g * g, axis=1)
    last = (np.arange(len(n)), n - 1)
    k = j[1:]
    nk = n[:, None] - k
    with np.errstate(divide="ignore", invalid="ignore"):  # splits beyond a row's end, masked
        sse_l = c2[:, :-1] - c1[:, :-1] ** 2 / k
        sse_r = (c2[last][:, None] - c2[:, :-1]) - (c1[last][:, None] - c1[:, :-1]) ** 2 / nk
        sse = np.where(nk > 0, sse_l + sse_r, np.inf).min(axis=1)
    res = np.sqrt(np.maximum(sse, 0.0) / n)
    diffs = np.abs(grey[(r - r0 + 1)[:, None], cols] - g)[inside]
    sigma = max(median(diffs) / (0.6745 * math.sqrt(2.0)), 0.5)
    return median(res) / sigma


def _closest_on_convex(poly: np.ndarray, pts: np.ndarray):
    """Signed distance of ``pts`` (n, 2) to the boundary of the convex polygon ``poly`` (m, 2)
    (negative inside), the index of the nearest edge, the position ``t`` (0..1) of the closest
    point on it, and the gradient ``g`` (n, 2) of the distance with respect to that closest
    point (minus the outward unit normal there). Vectorised numpy (cv2.pointPolygonTest takes
    one point per call and gives no closest point)."""
    # Edges by points (m, n), not (n, m): numpy's inner loop runs along the last axis, and
    # along the few edges it was mostly loop overhead (the same arithmetic either way).
    ab = np.concatenate((poly[1:], poly[:1])) - poly  # np.roll(poly, -1, 0) - poly, less overhead
    abx, aby = ab[:, 0:1], ab[:, 1:2]  # (m, 1)
    apx, apy = pts[:, 0] - poly[:, 0:1], pts[:, 1] - poly[:, 1:2]  # (m, n)
    t = np.clip((apx * abx + apy * aby) / np.maximum(abx * abx + aby * aby, 1e-12), 0.0, 1.0)
    ox, oy = apx - t * abx, apy - t * aby  # closest point -> point, per edge
    k = np.argmin(ox * ox + oy * oy, axis=0)
    cols = np.arange(len(pts))
    okx, oky, tk = ox[k, cols], oy[k, cols], t[k, cols]
    d = np.sqrt(okx * okx + oky * oky)
    orient = math.copysign(1.0, -float(np.sum(ab[:, 0] * (poly[:, 1] + 0.5 * ab[:, 1]))))  # polygon's turn
    cross = abx * apy - aby * apx
    inside = np.all(cross >= 0 if orient > 0 else cross <= 0, axis=0)  # cross * orient >= 0
    sign = np.where(inside, -1.0, 1.0)
    # Outward normal at the closest point: along the offset, or the edge's normal on the edge
    # (per edge, then per point: the same quotients).
    unit = ab / np.maximum(np.hypot(ab[:, 0], ab[:, 1]), 1e-12)[:, None]
    edge_g = np.stack([-(orient * unit[:, 1]), -(orient * -unit[:, 0])], 1)[k]
    off = d > 1e-9
    s = sign / np.maximum(d, 1e-12)
    g = np.empty((len(pts), 2))  # minus the outward normal
    g[:, 0] = np.where(off, -(s * okx), edge_g[:, 0])
    g[:, 1] = np.where(off, -(s * oky), edge_g[:, 1])
    return sign * d, k, tk, g


def signed_distance_convex(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance of ``pts`` (n, 2) to the boundary of the convex polygon ``poly`` (m, 2),
    negative inside."""
    return _closest_on_convex(poly, pts)[0]


def _hull_index(uv: np.ndarray) -> np.ndarray:
    """Vertex indices of the convex hull of image points (cv2.convexHull, float32 input)."""
    return cv2.convexHull(uv.astype(np.float32), returnPoints=False).reshape(-1)


def _robust_scale(r: np.ndarray) -> float:
    """Residual scale, pixels: 1.4826 x the median absolute residual."""
    return float(1.4826 * median(np.abs(r))) if len(r) else math.inf


@dataclasses.dataclass(frozen=True)
class OutlineFit:
    """A primitive fitted to the outline: parameters, their covariance, and the residuals.

    ``params`` are the plane coordinates (u, v) of the footprint centre, metres, then for a
    cylinder (radius, height) and for a box (yaw, side a, side b, height), metres/radians.
    ``rms_px`` is the residual RMS with each residual capped at 2 px (the model comparison: a
    wrong primitive misfits many points by a pixel or two, a stray edge is one point far off),
    ``scale_px`` the robust scale of the residuals.
    """

    primitive: str
    params: np.ndarray
    cov: np.ndarray
    scale_px: float
    rms_px: float
    n_points: int


class _Silhouette:
    """Image outline of an upright convex primitive standing on the support plane: the convex
    hull of its projected vertices (a projection keeps convex hulls, and a cylinder is the
    convex hull of its two end circles, so its outline is the two tangent lines of its side,
    which fix the diameter and the axis, and the elliptic arcs of its ends, which fix the
    ground contact and the top). The top face's outline is scored against the inner top points."""

    def __init__(self, plane: SupportPlane, K: np.ndarray, n_theta: int = 32) -> None:
        self.plane, self.K = plane, K
        self.e1, self.e2 = plane.basis()
        self.n, self.o = plane.normal, plane.origin()
        th = np.linspace(0.0, 2 * math.pi, n_theta, endpoint=False)
        # Polygon of the end circles, vertices a little outside the circle so that its edges
        # are on average on it (error r (1 - cos(pi/n)) / (1 + cos(pi/n)): 0.1 % of r).
        grow = 2.0 / (1.0 + math.cos(math.pi / n_theta))
        self.ring = grow * (np.cos(th)[:, None] * self.e1 + np.sin(th)[:, None] * self.e2)

    _BOX_SIGNS = np.array(
        [[1, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0], [1, 1, 1], [-1, 1, 1], [-1, -1, 1], [1, -1, 1]],
        float,
    )

    def vertices(self, primitive: str, x: np.ndarray, jac: bool = False):
        """Bottom then top vertices (k, 3), camera frame, metres; with ``jac`` also their
        derivatives (k, 3, len(x)) (the vertices are linear in everything but the yaw)."""
        x = np.asarray(x, float)
        if primitive == "cylinder":
            u, v, r, h = x
            z = np.repeat([0.0, 1.0], len(self.ring))[:, None]
            ring = np.concatenate([self.ring, self.ring])
            p = self.o + u * self.e1 + v * self.e2 + r * ring + z * h * self.n
            if not jac:
                return p
            d = np.stack(
                [np.broadcast_to(self.e1, p.shape), np.broadcast_to(self.e2, p.shape), ring, z * self.n], -1
            )
            return p, d
        u, v, yaw, a, b, h = x
        c, s_ = math.cos(yaw), math.sin(yaw)
        da, db = c * self.e1 + s_ * self.e2, c * self.e2 - s_ * self.e1  # db = n x da (e2 = n x e1)
        sa, sb, z = self._BOX_SIGNS[:, :1], self._BOX_SIGNS[:, 1:2], self._BOX_SIGNS[:, 2:]
        p = self.o + u * self.e1 + v * self.e2 + sa * (a / 2) * da + sb * (b / 2) * db + z * h * self.n
        if not jac:
            return p
        d = np.empty(p.shape + (6,))  # filled column by column: np.stack of broadcasts costs more
        d[..., 0], d[..., 1] = self.e1, self.e2
        d[..., 2] = sa * (a / 2) * db - sb * (b / 2) * da
        d[..., 3], d[..., 4], d[..., 5] = sa / 2 * da, sb / 2 * db, z * self.n
        return p, d

    def residuals(self, primitive: str, x: np.ndarray, outline: Outline, jac: bool = False):
        """Signed distances, pixels: outline points to the projected hull, inner top points to
        the projected top face (when the camera is above the top); with ``jac`` also their
        Jacobian (n, len(x)).

        The Jacobian is the chain rule: each distance moves with the two vertices of its
        nearest hull edge (weights 1 - t and t, along the normal), and those with the
        parameters through the pinhole projection.
        """
        p, dp = self.vertices(primitive, x, jac=True) if jac else (self.vertices(primitive, x), None)
        n_all = len(outline.points) + len(outline.top_inner)
        if (p[:, 2] <= 0.05).any():
            return (np.full(n_all, 1e3), np.zeros((n_all, len(x)))) if jac else np.full(n_all, 1e3)
        uv = _project(p, self.K)
        sets = [(outline.points, np.arange(len(uv)))]
        if len(outline.top_inner):
            sets.append(
                (
                    outline.top_inner,
                    np.arange(len(uv) // 2, len(uv)) if self.plane.offset_m > x[-1] + 1e-3 else None,
                )
            )
        duv = None
        if jac:  # pinhole projection's derivative: f (dX Z - X dZ) / Z^2
            zc = p[:, 2:3]
            f = np.array([self.K[0, 0], self.K[1, 1]])[None, :, None]
            duv = f * (dp[:, :2, :] * zc[..., None] - p[:, :2, None] * dp[:, 2:3, :]) / (zc * zc)[..., None]
        r = np.zeros(n_all)  # zero where the top face is out of sight: those points say nothing
        rows, near = [], []  # per set: its rows, and its points' edge end vertices, t and g
        start = 0
        for pts, verts in sets:
            stop = start + len(pts)
            if verts is not None:
                idx = verts[_hull_index(uv[verts])]
                d, k, t, g = _closest_on_convex(uv[idx], pts)
                r[start:stop] = d
                rows.append(slice(start, stop))
                near.append((idx[k], idx[(k + 1) % len(idx)], t, g))
            start = stop
        if not jac:
            return r
        J = np.zeros((n_all, len(x)))
        if near:  # the sets' chain rule in one go (numpy's per-call cost, the same arithmetic)
            ia, ib, t, g = (np.concatenate(c) for c in zip(*near)) if len(near) > 1 else near[0]
            da = np.einsum("nc,ncp->np", g, duv[ia])
            db = np.einsum("nc,ncp->np", g, duv[ib])
            Jn = (1 - t)[:, None] * da + t[:, None] * db
            if len(Jn) == n_all:  # every set in sight: its rows in order are all the rows
                J = Jn
            else:
                J[np.r_[tuple(rows)]] = Jn
        return r, J

    def fit(
        self,
        primitive: str,
        x0: np.ndarray,
        outline: Outline,
        f_scale_px: float = 0.5,
        trim: float | None = 3.0,
    ) -> OutlineFit:
        """Robust least squares (soft-L1) of the outline to the edge points, from ``x0``.

        With ``trim``, the points farther than ``trim`` robust scales (and 1 px) from the first
        fit's outline are dropped (when more than 2 % are) and the fit is repeated: an
        occluder's or the background's edges pull a soft-L1 fit by a constant force each, and
        are many where an occluder is.
        ``rms_px`` and ``scale_px`` are of all the points (the model comparison sees them all).
        """
        if primitive == "cylinder":
            lo, hi = [-np.inf, -np.inf, 0.002, 0.005], [np.inf, np.inf, 1.0, 2.0]
        else:
            lo, hi = [-np.inf, -np.inf, -np.inf, 0.005, 0.005, 0.005], [np.inf, np.inf, np.inf, 2.0, 2.0, 2.0]
        x = np.clip(np.asarray(x0, float), np.array(lo) + 1e-6, np.array(hi) - 1e-6)
        used = outline
        for attempt in range(1 if trim is None else 2):
            seen = []  # (x, residuals) the solver evaluated on all the points

            def fun(p, o=used, seen=seen):
                r, J = self.residuals(primitive, p, o, jac=True)
                if o is outline:
                    seen.append((p, r))
                return r, J

            res = soft_l1_fit(
                fun,
                x,
                f_scale=f_scale_px,
                bounds=(np.asarray(lo, float), np.asarray(hi, float)),
                max_nfev=100,
                ftol=1e-6,  # of the cost: ~1e-4 px of RMS, far below the edges' quantisation
                xtol=1e-6,
            )
            x = res.x
            # The solution's residuals on all the points, as the solver already had them (one
            # evaluation less), else computed.
            r = next((r for p, r in reversed(seen) if np.array_equal(p, x)), None)
            r = self.residuals(primitive, x, outline) if r is None else r
            scale = _robust_scale(r)
            if attempt == 0 and trim is not None:
                keep = np.abs(r) <= max(trim * scale, 1.0)
                n = len(outline.points)
                if keep.mean() > 0.98 or keep[:n].sum() < 10:  # nothing worth a second pass
                    break
                used = dataclasses.replace(
                    outline, points=outline.points[keep[:n]], top_inner=outline.top_inner[keep[n:]]
                )
        # Covariance for independent edge errors of the residual scale (at least the 1/sqrt(12)
        # px of pixel quantisation). A direction the image does not fix has a near-zero
        # eigenvalue and comes out with a large variance instead of failing.
        s = max(scale, 1.0 / math.sqrt(12.0))
        w, V = np.linalg.eigh(res.jac.T @ res.jac)
        cov = (V / np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))) @ V.T * (s * s)
        rms = float(np.sqrt(np.mean(np.minimum(r * r, 4.0))))  # a stray edge counts as 2 px at most
        return OutlineFit(primitive, x, cov, scale, rms, len(r))

    def cylinder_start(self, outline: Outline) -> np.ndarray:
        """Closed-form start from the outline's extremes: the ground contact below the middle,
        the radius from the width at that depth, the height from the back rim on the top row."""
        pts, Kinv = outline.points, np.linalg.inv(self.K)
        x1, x2 = percentiles(pts[:, 0], (2.0, 98.0))
        y1, y2 = percentiles(pts[:, 1], (2.0, 99.0))
        xc = 0.5 * (x1 + x2)
        ray = Kinv @ np.array([xc, y2, 1.0])
        B = ray * (-self.plane.offset_m / float(ray @ self.n))
        r0 = 0.5 * (x2 - x1) * B[2] / self.K[0, 0]
        g = B - self.o
        g -= (g @ self.n) * self.n
        g /= np.linalg.norm(g)
        c = B + r0 * g
        back = c + r0 * g
        yn = float((Kinv @ np.array([xc, y1, 1.0]))[1])
        h0 = (yn * back[2] - back[1]) / (self.n[1] - yn * self.n[2])  # back rim on the top row
        h0 = h0 if np.isfinite(h0) and h0 > 0.005 else 0.1
        return np.array([(c - self.o) @ self.e1, (c - self.o) @ self.e2, r0, h0])

    def box_start(self, corners: np.ndarray) -> np.ndarray:
        """Box parameters of CubeSLAM corners (8, 3)."""
        c = corners[:4].mean(0) - self.o
        dR, dL = corners[1] - corners[0], corners[3] - corners[0]
        return np.array(
            [
                c @ self.e1,
                c @ self.e2,
                math.atan2(dR @ self.e2, dR @ self.e1),
                np.linalg.norm(dR),
                np.linalg.norm(dL),
                (corners[4] - corners[0]) @ self.n,
            ]
        )


class MonocularCuboidEstimator:
    """Cuboid from the colour image, the 2D box and the support plane.

    Args:
        plane: Support plane in the camera frame (the camera-to-support-plane transform, e.g.
            ``SupportPlane.from_camera_pose(height_m, pitch_rad)``).
        yaw_range_rad: Half-range of the yaw samples around the camera-facing direction.
        yaw_step_rad: Coarse yaw step.
        n_contacts: Contact-point samples along the box's bottom edge.
        n_heights: Height samples along which each proposal's side is matched to the box edge
            (linear interpolation between them; the outline fit refines the winner).
        box_tolerance_px: Largest allowed gap between a proposal's projected box and the 2D box.
        weight_angle: Weight of the line-angle error (CubeSLAM default 0.8).
        weight_skew: Weight of the skew prior (CubeSLAM default 1.5).
        max_skew: Aspect ratio above which the skew prior penalises.
        refine: Run CubeSLAM's finer yaw/contact grid around the coarse winner.
        min_outline_points: Fewest outline points for the outline fits (else CubeSLAM alone).
        cylinder_rms_ratio: Without a shading measurement (a narrow object), the cylinder
            wins when its outline RMS is below this fraction of the box's.
        ambiguous_rms_ratio: With one, it wins when the shading says curved and its outline
            RMS is below this fraction of the box's.
        shading_threshold: :func:`shading_contrast` above which the side is curved.
        max_outline_scale_px: Largest robust residual scale of a box outline fit that replaces
            CubeSLAM's box, pixels (an occluder's edges inflate the RMS, not the scale).
        ill_posed_sd_m: Standard deviation of the centre or the width above which the fit is
            flagged ``ill_posed``, metres.
        restart_scale_px: Robust residual scale of the box outline fit above which it is
            restarted from CubeSLAM's yaw +- ``yaw_step_rad`` (a local minimum), pixels; edges
            quantised to whole pixels alone give ~0.3.
        frame_id: Frame name of the outputs.
    """

    method = "monocular"

    def __init__(
        self,
        plane: SupportPlane,
        yaw_range_rad: float = math.radians(45),
        yaw_step_rad: float = math.radians(6),
        n_contacts: int = 10,
        n_heights: int = 24,
        box_tolerance_px: float = 3.0,
        weight_angle: float = 0.8,
        weight_skew: float = 1.5,
        max_skew: float = 3.0,
        refine: bool = True,
        min_outline_points: int = 40,
        cylinder_rms_ratio: float = 0.8,
        ambiguous_rms_ratio: float = 1.25,
        shading_threshold: float = 2.0,
        max_outline_scale_px: float = 1.0,
        ill_posed_sd_m: float = 0.005,
        restart_scale_px: float = 0.4,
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
        self.n_heights = n_heights
        self.box_tolerance_px = box_tolerance_px
        self.weight_angle = weight_angle
        self.weight_skew = weight_skew
        self.max_skew = max_skew
        self.refine = refine
        self.min_outline_points = min_outline_points
        self.cylinder_rms_ratio = cylinder_rms_ratio
        self.ambiguous_rms_ratio = ambiguous_rms_ratio
        self.shading_threshold = shading_threshold
        self.max_outline_scale_px = max_outline_scale_px
        self.ill_posed_sd_m = ill_posed_sd_m
        self.restart_scale_px = restart_scale_px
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
        Bd = _cross(n, A)
        a1 = A * np.where(A @ g >= 0, 1.0, -1.0)[:, None]
        a2 = Bd * np.where(Bd @ g >= 0, 1.0, -1.0)[:, None]
        right_first = a1[:, 0] >= a2[:, 0]
        aR = np.where(right_first[:, None], a1, a2)
        aL = np.where(right_first[:, None], a2, a1)
        Y, C = len(yaws), len(contacts_px)
        h_max = 3.0 * (y2 - y1) / K[1, 1] * float(np.max(B[:, 2]))
        hs = np.linspace(0.005, h_max, self.n_heights)
        # The (Y, C, H) grid per coordinate (x, y, z arrays that broadcast), not as (Y, C, H, 8, 3)
        # corners: only the extreme image column of each is needed here, and building, stacking
        # and projecting all the corners was most of the search's time (the same arithmetic).
        Bx, By, Bz = (B[None, :, None, j] for j in range(3))  # (1, C, 1)
        hx, hy, hz = (hs[None, None, :] * n[j] for j in range(3))  # (1, 1, H)
        fx_, cx_ = K[0, 0], K[0, 2]
        yi2, hi2 = np.repeat(np.arange(Y), len(hs)), np.tile(np.arange(len(hs)), Y)  # (yaw, height) pairs
        groups = []
        for variant in (0, 1):
            first, second = (aR, aL) if variant == 0 else (aL, aR)
            f_x, f_y, f_z = (first[:, None, None, j] for j in range(3))  # (Y, 1, 1)
            s_x, s_y, s_z = (second[:, None, None, j] for j in range(3))
            edge_first = xn2 if variant == 0 else xn1
            l1 = np.minimum(
                _solve_along_xyz(Bx, Bz, f_x, f_z, edge_first),
                _solve_along_xyz(Bx + hx, Bz + hz, f_x, f_z, edge_first),
            )
            l1 = np.broadcast_to(l1, (Y, C, len(hs)))
            l2 = _solve_along_xyz(By + l1 * f_y + hy, Bz + l1 * f_z + hz, s_y, s_z, yn1)
            with np.errstate(divide="ignore", invalid="ignore"):  # inf lengths of rejected proposals
                dRx, dRz, dLx, dLz = l1 * f_x, l1 * f_z, l2 * s_x, l2 * s_z
                bx = [Bx, Bx + dRx, Bx + dRx + dLx, Bx + dLx]  # the corners' order of _corners
                bz = [Bz, Bz + dRz, Bz + dRz + dLz, Bz + dLz]
                u = [fx_ * X / Z + cx_ for X, Z in zip(bx + [c + hx for c in bx], bz + [c + hz for c in bz])]
            extreme = np.minimum if variant == 0 else np.maximum
            col = u[0]
            for ui in u[1:]:
                col = extreme(col, ui)  # propagates NaN as .min/.max do
            resid = col - x1 if variant == 0 else col - x2
            ok = np.isfinite(l1) & np.isfinite(l2) & np.isfinite(resid)
            resid = np.where(ok, resid, np.nan)
            # First sign change of the residual along h, linear interpolation.
            s = np.sign(resid)
            change = (
                (s[..., :-1] * s[..., 1:] <= 0) & np.isfinite(resid[..., :-1]) & np.isfinite(resid[..., 1:])
            )
            has = change.any(-1)
            k = np.argmax(change, axis=-1)
            at = k + np.arange(0, resid.size, resid.shape[-1]).reshape(k.shape)  # flat: take_along_axis's
            r0, r1 = resid.ravel()[at], resid.ravel()[at + 1]  # wrapper costs more than the gather
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.clip(np.where(r0 != r1, r0 / (r0 - r1), 0.0), 0, 1)
            h = hs[k] + frac * (hs[1] - hs[0])
            yi, ci = np.nonzero(has)
            groups.append((B[ci], yi, h[yi, ci], variant, edge_first))
            # 2-face configuration: the contact corner's own vertical edge touches the side of
            # the box, so the contact is pinned to the box corner and the free parameter is the
            # height (CubeSLAM samples the top corner for this case).
            Bc = ray_corner = Kinv @ np.array([x1 if variant == 0 else x2, y2, 1.0])
            Bc = ray_corner * (-self.plane.offset_m / float(ray_corner @ n))
            groups.append((np.broadcast_to(Bc, (Y * len(hs), 3)), yi2, hs[hi2], variant, edge_first))
        # All four groups in one _build call (numpy's per-call cost, not the arithmetic, was
        # most of four calls on a few hundred proposals each); same order as four calls.
        corners, yaw, dims, hh, good = self._build(
            np.concatenate([g[0] for g in groups]),
            np.concatenate([g[1] for g in groups]),
            np.concatenate([g[2] for g in groups]),
            np.concatenate([np.full(len(g[1]), g[3] == 0) for g in groups]),
            np.concatenate([np.full(len(g[1]), g[4]) for g in groups]),
            aR,
            aL,
            right_first,
            yaws,
            yn1,
        )
        # Projected corners as (8, P): the extremes over the 8 corners then run along the
        # proposals (numpy's inner loop), not 8 at a time; _project's arithmetic.
        X, Y_, Z = corners[..., 0], corners[..., 1], corners[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):  # NaN corners of the rejected (not good) ones
            u, v = K[0, 0] * X / Z + K[0, 2], K[1, 1] * Y_ / Z + K[1, 2]
            gap = np.maximum(
                np.maximum(np.abs(u.min(0) - x1), np.abs(v.min(0) - y1)),
                np.maximum(np.abs(u.max(0) - x2), np.abs(v.max(0) - y2)),
            )
            keep = good & (gap < self.box_tolerance_px) & (Z.min(0) > 0.05)
        return corners.transpose(1, 0, 2)[keep], yaw[keep], dims[keep], hh[keep]

    def _build(self, Bs, yi, h, first_right, edge_first, aR, aL, right_first, yaws, yn1):
        """Corners of the proposals with contacts ``Bs`` (n, 3), yaw indices ``yi`` and heights ``h``:
        first side from the left/right box edge (the right one where ``first_right``, at
        normalised image column ``edge_first``, both (n,)), second from the top edge. Returns
        corners (8, n, 3), yaws, lengths (a, b), heights and which are ``good`` (finite sides)."""
        n = self.plane.normal
        hv = h[:, None] * n
        fr = np.where(first_right[:, None], aR[yi], aL[yi])
        sc = np.where(first_right[:, None], aL[yi], aR[yi])
        l1 = np.minimum(_solve_along(Bs, fr, edge_first, 0), _solve_along(Bs + hv, fr, edge_first, 0))
        l2 = _solve_along(Bs + l1[:, None] * fr + hv, sc, yn1, 1)
        good = np.isfinite(l1) & np.isfinite(l2)
        corners = self._corners(Bs, l1[:, None] * fr, l2[:, None] * sc, hv)
        along = right_first[yi] == first_right
        la = np.where(along, l1, l2)  # length along the yaw axis
        lb = np.where(along, l2, l1)
        return corners, yaws[yi], np.stack([la, lb], -1), h, good

    @staticmethod
    def _corners(B, dR, dL, hv):
        """Corners (8, n, 3), corner first (the search takes extremes over the corners)."""
        with np.errstate(invalid="ignore"):  # inf lengths of rejected proposals
            bottom = [B, B + dR, B + dR + dL, B + dL]
            return np.stack(bottom + [c + hv for c in bottom])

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
        uv = _project(corners, K)
        # Visible faces: outward normal facing the camera.
        centre = corners.mean(axis=1, keepdims=True)
        fc = corners[:, _FACES].mean(axis=2)  # (P, 6, 3)
        fn = fc - centre
        visible = np.einsum("pfk,pfk->pf", fn, fc) < 0
        edge_vis = visible[:, _EDGE_FACES].any(-1)  # (P, 12)
        ts = np.linspace(0.05, 0.95, 10)

        def along(c):  # (P, 12, 10) samples of one image coordinate along the edges (not (..., 2):
            c0, c1 = c[:, _EDGES[:, 0]], c[:, _EDGES[:, 1]]  # an inner axis of 2 is slow in numpy)
            return c0[:, :, None] + (c1 - c0)[:, :, None] * ts

        xi = np.rint(along(uv[..., 0]) - X1).astype(int)
        yi = np.rint(along(uv[..., 1]) - Y1).astype(int)
        np.clip(xi, 0, dist.shape[1] - 1, out=xi)  # in place: ~17,000 samples
        np.clip(yi, 0, dist.shape[0] - 1, out=yi)
        # dist[yi, xi], not a flat take: the fancy index's memory order sets the order in which
        # the float32 sums below add up, and the scores are to stay the same to the last bit.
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
            # All yaws and their three directions at once (U, 3, segments): a loop over them
            # was ~50 small numpy calls per yaw.
            a = np.cos(uyaw)[:, None] * e1 + np.sin(uyaw)[:, None] * e2  # (U, 3)
            dirs = np.empty((len(uyaw), 3, 3))  # (U, 3 directions, 3)
            dirs[:, 0], dirs[:, 1], dirs[:, 2] = a, _cross(n, a), n
            vp = dirs @ K.T  # homogeneous vanishing points
            vx = vp[..., 0:1] - mid[:, 0] * vp[..., 2:3]
            vy = vp[..., 1:2] - mid[:, 1] * vp[..., 2:3]
            diff = np.abs((np.arctan2(vy, vx) - seg_ang + math.pi / 2) % math.pi - math.pi / 2)
            best = np.minimum(diff.min(1), math.pi / 2)
            ang_err = (best * seg_len).sum(-1) / seg_len.sum()
        ang = ang_err[inv]
        skew = np.maximum(dims.max(-1) / np.maximum(dims.min(-1), 1e-6) - self.max_skew, 0.0)
        dn = dist_err / max(float(dist_err.max()), 1e-9)
        an = ang / max(float(ang.max()), 1e-9)
        return dn + self.weight_angle * an + self.weight_skew * skew, dist_err, ang

    # ---- interface --------------------------------------------------------------------------
    def cubeslam(self, image: np.ndarray, box, K: np.ndarray, refine: bool | None = None):
        """CubeSLAM's search on a 2D box: coarse yaw/contact grid, then (``refine``, default the
        estimator's) a finer one around the winner. Returns (corners (8, 3), plane yaw, (a, b),
        height, contact px, score, number of proposals) of the best proposal, or None when none
        fits the box."""
        cues = self._image_cues(image, box)
        # Camera-facing yaw: the viewing direction through the box centre, in the plane basis.
        e1, e2 = self.plane.basis()
        ray = np.linalg.inv(K) @ np.array([0.5 * (box[0] + box[2]), box[3], 1.0])
        face = math.atan2(float(ray @ e2), float(ray @ e1))
        k = int(self.yaw_range_rad / self.yaw_step_rad + 1e-9)
        yaws = face + self.yaw_step_rad * np.arange(-k, k + 1)  # symmetric, includes face-on
        contacts = np.linspace(box[0] + 0.5, box[2] - 0.5, self.n_contacts)
        best = self._best(box, K, yaws, contacts, cues)
        n_prop = best[-1] if best else 0
        if best and (self.refine if refine is None else refine):
            # The coarse winner lies within half a coarse step of the best proposal (in yaw and
            # in contact), so the fine grid spans that: 1 deg steps over +-yaw_step / 2, and five
            # contacts over +-half a contact step.
            step = math.radians(1.0)
            half = 0.5 * self.yaw_step_rad
            fine_yaws = best[1] + np.arange(-half, half + 1e-9, step)
            w = (box[2] - box[0]) / max(self.n_contacts - 1, 1)
            c0 = best[4]
            fine_c = np.clip(np.linspace(c0 - 0.5 * w, c0 + 0.5 * w, 5), box[0] + 0.5, box[2] - 0.5)
            fine = self._best(box, K, fine_yaws, fine_c, cues)
            if fine:
                n_prop += fine[-1]
                best = fine
        if not best:
            return None
        return (*best[:-1], n_prop)

    def fit(self, frame: RGBDFrame, detection: Detection) -> CuboidFit | None:
        """The primitive that fits the image best, as a cuboid; None when nothing fits the box.

        ``info`` holds ``primitive`` ("box" | "cylinder"), the residual RMS of both outline fits
        (``box_rms_px``, ``cylinder_rms_px``), ``shading_contrast``, ``ill_posed`` (a dimension
        or the centre the image does not fix to ``ill_posed_sd_m``) and CubeSLAM's
        ``n_proposals`` and ``score``.
        """
        if detection.box is None:
            raise ValueError("MonocularCuboidEstimator: Detection.box is required (an image box in pixels)")
        t0 = time.perf_counter()
        b = detection.box
        box = (b.x1_px, b.y1_px, b.x2_px, b.y2_px)
        K = frame.intrinsics.matrix()
        outline = outline_points(frame.colour, box)
        enough = len(outline.points) >= self.min_outline_points
        best = self.cubeslam(frame.colour, box, K)
        if not best and not enough:
            return None
        n_prop = best[-1] if best else 0
        info = {
            "n_proposals": int(n_prop),
            "score": float(best[5]) if best else math.nan,
            "primitive": "box",
            "ill_posed": False,
        }
        centre_uv, sd = None, None
        if best:
            corners, angle, dims_ab, h = best[:4]
            e1, e2 = self.plane.basis()
            footprint = corners[:4].mean(axis=0)
            centre_uv = (float(footprint @ e1), float(footprint @ e2))
        if enough:
            sil = _Silhouette(self.plane, K)
            cyl_start = sil.cylinder_start(outline)
            if best:
                box_start = sil.box_start(corners)
            else:  # no CubeSLAM proposal (e.g. the top face is out of sight): a square start
                u0, v0, r0, h0 = cyl_start
                box_start = np.array([u0, v0, math.atan2(v0, u0), 2 * r0, 2 * r0, h0])
            box_fit = sil.fit("box", box_start, outline)
            # Shading from the rows of the side alone: below the top face (of the box fit; on a
            # cylinder it covers the cap), in the upper part of the rest, above most occluders
            # (which stand on the same plane, in front, and hide the lower part first).
            uv = _project(sil.vertices("box", box_fit.params), K)
            top = max(float(uv[4:, 1].max()) + 1.0, outline.rows[0, 0])
            bottom = min(float(uv[:4, 1].min()) - 1.0, outline.rows[-1, 0])
            if bottom - top < 8:  # the side is hardly seen: the middle rows of the outline
                top, bottom = outline.rows[0, 0], outline.rows[-1, 0]
            rows = outline.rows
            shade = shading_contrast(
                frame.colour, rows[(rows[:, 0] >= top) & (rows[:, 0] <= top + 0.5 * (bottom - top))]
            )
            curved = math.isfinite(shade) and shade > self.shading_threshold
            if not curved and box_fit.scale_px > self.restart_scale_px:  # poor: try the next yaws
                for dyaw in (-self.yaw_step_rad, self.yaw_step_rad):
                    other = sil.fit("box", box_start + np.array([0, 0, dyaw, 0, 0, 0]), outline)
                    box_fit = other if other.scale_px < box_fit.scale_px else box_fit
            # Flat shading decides for the box whatever the outline says: no cylinder fit then.
            cyl = sil.fit("cylinder", cyl_start, outline) if curved or not math.isfinite(shade) else None
            info.update(
                box_rms_px=box_fit.rms_px,
                cylinder_rms_px=cyl.rms_px if cyl else math.nan,
                shading_contrast=shade,
            )
            ratio = cyl.rms_px / max(box_fit.rms_px, 1e-9) if cyl else math.inf
            if math.isfinite(shade):  # the side's shading is seen: it decides, the outline may veto
                is_cylinder = curved and ratio < self.ambiguous_rms_ratio
            else:  # too narrow for the shading: the outline alone
                is_cylinder = ratio < self.cylinder_rms_ratio
            if is_cylinder:
                u, v, r, h = cyl.params
                info["primitive"] = "cylinder"
                centre_uv, dims_ab, h = (u, v), (2 * r, 2 * r), h
                angle = math.atan2(v, u)  # a cylinder has no yaw: the direction from the camera
                sd = (math.sqrt(0.5 * (cyl.cov[0, 0] + cyl.cov[1, 1])), 2 * math.sqrt(cyl.cov[2, 2]))
            elif box_fit.scale_px <= self.max_outline_scale_px or not best:
                u, v, angle, a, bb, h = box_fit.params
                centre_uv, dims_ab = (u, v), (a, bb)
                k_w = 3 if a >= bb else 4  # the shorter side is the width
                sd = (
                    math.sqrt(0.5 * (box_fit.cov[0, 0] + box_fit.cov[1, 1])),
                    math.sqrt(box_fit.cov[k_w, k_w]),
                )
        if centre_uv is None:
            return None
        if sd is not None:
            info["ill_posed"] = bool(max(sd) > self.ill_posed_sd_m)
        fit = make_cuboid(
            detection.label,
            self.plane,
            (float(centre_uv[0]), float(centre_uv[1])),
            (float(dims_ab[0]), float(dims_ab[1])),
            float(angle),
            float(h),
            self.frame_id,
            frame.stamp_s,
            self.method,
            info,
        )
        if fit is None:
            return None
        fit.info["time_per_proposal_s"] = (time.perf_counter() - t0) / max(n_prop, 1)
        if sd is None:
            return fit
        est = fit.estimate.model_copy(
            update={"centre_sd_m": min(sd[0], 10.0), "width_sd_m": min(sd[1], 10.0)}
        )
        return dataclasses.replace(fit, estimate=est)

    def _best(self, box, K, yaws, contacts, cues):
        corners, yaw, dims, h = self.proposals(box, K, yaws, contacts)
        if len(corners) == 0:
            return None
        score, _, _ = self._scores(corners, yaw, dims, K, cues)
        i = int(np.argmin(score))
        # Recover the contact pixel of the winner (bottom-most projected corner).
        uv = _project(corners[i], K)
        contact = float(uv[np.argmax(uv[:, 1]), 0])
        return corners[i], yaw[i], dims[i], h[i], contact, score[i], len(corners)

    def estimate(self, frame: RGBDFrame, detection: Detection):
        """Wire message of :meth:`fit`, or None."""
        fit = self.fit(frame, detection)
        return None if fit is None else fit.estimate
