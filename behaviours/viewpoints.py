"""Viewpoints on a circle around the object, and what one view's samples say (Algorithm 1).

Angles: ``alpha`` is the view angle of Algorithm 1, measured from the bearing at which the
monitor first saw the target (alpha = 0 is where it started), counter-clockwise seen from
above. The bearing of a viewpoint is the direction from the object centre to the camera in
the global frame. Degrees appear only in ports and reports; code works in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.messages import CuboidEstimate, Pose, ShapeSampleBatch, Vector3, wrap_angle


def bearing_rad(centre: Vector3, pose: Pose) -> float:
    """Bearing of ``pose`` seen from ``centre`` in the global frame, radians."""
    return math.atan2(pose.y_m - centre.y_m, pose.x_m - centre.x_m)


def viewpoint_pose(centre: Vector3, bearing: float, *, radius_m: float, camera_forward_m: float = 0.0) -> Pose:
    """Base pose that puts the camera ``radius_m`` from ``centre`` at ``bearing``, facing it.

    Args:
        centre: object centre, global frame.
        bearing: direction from the object to the camera, radians.
        radius_m: camera-to-object horizontal distance, metres (paper: 1.0).
        camera_forward_m: how far the camera sits ahead of the base origin, metres.
    """
    r = radius_m + camera_forward_m
    return Pose(
        frame_id=centre.frame_id,
        x_m=centre.x_m + r * math.cos(bearing),
        y_m=centre.y_m + r * math.sin(bearing),
        yaw_rad=wrap_angle(bearing + math.pi),
    )


def summarise_batch(batch: ShapeSampleBatch) -> CuboidEstimate:
    """Mean cuboid of a batch, in the batch's frame, canonical order (length >= width).

    Each sample's longer horizontal edge is taken as its length; its yaw turns by 90 deg when
    the estimator reported the edges the other way round. Yaw is averaged as an axial
    quantity (period pi) because a cuboid's edge direction has no sign.
    """
    x = batch.array_m()
    yaws = np.asarray(batch.yaws_rad, dtype=float)
    swapped = x[:, 1] > x[:, 0]
    length = np.where(swapped, x[:, 1], x[:, 0])
    width = np.where(swapped, x[:, 0], x[:, 1])
    yaws = np.where(swapped, yaws + math.pi / 2, yaws)
    mean_yaw = 0.5 * math.atan2(float(np.mean(np.sin(2 * yaws))), float(np.mean(np.cos(2 * yaws))))
    cx, cy, cz = np.mean(np.asarray(batch.centres_m, dtype=float), axis=0)
    return CuboidEstimate(
        label=batch.label,
        centre=Vector3(frame_id=batch.frame_id, x_m=float(cx), y_m=float(cy), z_m=float(cz)),
        yaw_rad=mean_yaw,
        length_m=float(np.mean(length)),
        width_m=float(np.mean(width)),
        height_m=float(np.mean(x[:, 2])),
        stamp_s=float(batch.stamps_s[-1]) if batch.stamps_s else 0.0,
    )


@dataclass(frozen=True)
class ViewRecord:
    """One visited view, as the report lists it.

    Attributes:
        alpha_deg: view angle (see module docstring), degrees.
        n_samples: samples collected at the view.
        d_optimality: D in cm^-6.
        log10_d: log10 of D.
        a_optimality: 1/trace(S), cm^-2.
        e_optimality: 1/lambda_max(S), cm^-2.
        criterion_value: the value compared against the threshold.
        above_threshold: whether it crossed.
    """

    alpha_deg: float
    n_samples: int
    d_optimality: float
    log10_d: float
    a_optimality: float
    e_optimality: float
    criterion_value: float
    above_threshold: bool
