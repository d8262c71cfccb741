"""Types every cuboid estimator shares: the support plane, a full fit, and the builder of a
fit from a footprint rectangle (own module so the estimators and the factory do not import
each other)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from pydantic import ValidationError

from drivers.messages import CuboidEstimate, Vector3, wrap_angle


@dataclasses.dataclass(frozen=True)
class SupportPlane:
    """The support (table) plane in the camera frame: ``normal · p + offset_m = 0``.

    ``normal`` is a unit vector pointing from the plane towards the camera ("up"), so
    ``offset_m`` is the camera's height above the plane and ``height_m(p)`` is positive above.
    """

    normal: np.ndarray
    offset_m: float
    _basis: tuple[np.ndarray, np.ndarray] | None = dataclasses.field(
        default=None, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if not norm > 0:
            raise ValueError("SupportPlane.normal: expected a non-zero 3-vector")
        n = n / norm
        n.setflags(write=False)  # the basis below is cached from it
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "offset_m", float(self.offset_m) / norm)

    @classmethod
    def from_camera_pose(cls, height_m: float, pitch_rad: float, roll_rad: float = 0.0) -> SupportPlane:
        """Plane of a camera ``height_m`` above it, pitched down by ``pitch_rad`` (radians) and
        rolled by ``roll_rad`` about its optical axis (the camera-to-support-plane transform)."""
        n0 = np.array([0.0, -math.cos(pitch_rad), -math.sin(pitch_rad)])
        c, s = math.cos(roll_rad), math.sin(roll_rad)
        n = np.array([c * n0[0] - s * n0[1], s * n0[0] + c * n0[1], n0[2]])
        return cls(normal=n, offset_m=height_m)

    def height_m(self, points: np.ndarray) -> np.ndarray:
        """Signed height above the plane of points (..., 3), metres."""
        return np.asarray(points) @ self.normal + self.offset_m

    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane axes (e1, e2): e1 is the camera x axis projected on the plane, e2 = n x e1
        (points away from the camera for a forward-looking camera). Read-only arrays, computed
        once per plane: a fit asks for them several times, at ~30 us a call."""
        if self._basis is None:
            x = np.array([1.0, 0.0, 0.0]) - self.normal[0] * self.normal
            if np.linalg.norm(x) < 1e-6:  # camera x parallel to the normal: use the optical axis
                x = np.array([0.0, 0.0, 1.0]) - self.normal[2] * self.normal
            e1 = x / np.linalg.norm(x)
            e2 = np.cross(self.normal, e1)
            for e in (e1, e2):
                e.setflags(write=False)
            object.__setattr__(self, "_basis", (e1, e2))
        return self._basis

    def origin(self) -> np.ndarray:
        """The plane point closest to the camera, metres."""
        return -self.offset_m * self.normal


@dataclasses.dataclass(frozen=True)
class CuboidFit:
    """A cuboid with everything the fit knows; :attr:`estimate` is the wire message."""

    estimate: CuboidEstimate
    plane: SupportPlane
    plane_yaw_rad: float
    corners_m: np.ndarray  # (8, 3) camera frame, bottom face first
    method: str
    info: dict[str, Any] = dataclasses.field(default_factory=dict)


def make_cuboid(
    label: str,
    plane: SupportPlane,
    centre_uv_m: tuple[float, float],
    dims_ab_m: tuple[float, float],
    angle_rad: float,
    height_m: float,
    frame_id: str,
    stamp_s: float,
    method: str,
    info: dict | None = None,
) -> CuboidFit | None:
    """Build a :class:`CuboidFit` from a footprint rectangle in plane coordinates.

    Args:
        centre_uv_m: Footprint centre in the plane basis (e1, e2), metres.
        dims_ab_m: Footprint side lengths along angle_rad and perpendicular to it, metres.
        angle_rad: Direction of the first side in the plane basis, radians.
        height_m: Height above the plane, metres.

    Returns:
        The fit, or None when it breaks the wire's physical bounds (non-finite, or an edge
        over ``MAX_EXTENT_M``): such a fit is no fit, and counts as a miss.
    """
    a_len, b_len = dims_ab_m
    if b_len > a_len:  # canonical order: length is the longer horizontal edge
        a_len, b_len = b_len, a_len
        angle_rad += math.pi / 2
    e1, e2 = plane.basis()
    n = plane.normal
    da = math.cos(angle_rad) * e1 + math.sin(angle_rad) * e2
    db = np.cross(n, da)
    base = plane.origin() + centre_uv_m[0] * e1 + centre_uv_m[1] * e2
    centre = base + 0.5 * height_m * n
    corners = np.array(
        [
            base + sa * a_len / 2 * da + sb * b_len / 2 * db + z * n
            for z in (0.0, height_m)
            for sa, sb in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
    )
    try:
        est = CuboidEstimate(
            label=label,
            centre=Vector3(
                frame_id=frame_id, x_m=float(centre[0]), y_m=float(centre[1]), z_m=float(centre[2])
            ),
            yaw_rad=wrap_angle(math.atan2(da[2], da[0])),
            length_m=float(a_len),
            width_m=float(b_len),
            height_m=float(height_m),
            stamp_s=stamp_s,
            primitive=(info or {}).get("primitive", "box"),
        )
    except ValidationError:
        return None
    return CuboidFit(est, plane, wrap_angle(angle_rad), corners, method, dict(info or {}))
