"""Grasp along the shortest horizontal edge (paper §3.1).

The fingers close across the short edge, so the approach runs along the long axis: the base
target lies on the perpendicular of the short side through the object centre, at a standoff.
Pure geometry in whatever gravity-aligned frame the cuboid is given in.

Planned with its uncertainty: the fingers straddle the object only when the error of the
centre across the closing axis is at most the clearance, (opening - width) / 2. With the
centre's error normal with standard deviation ``centre_sd_m`` per axis (the estimate's spread
and the robots' localisation errors, combined in quadrature) and the width taken at its
upper ``width_sd_m`` bound (two standard deviations), a grasp whose probability of
straddling is below ``min_straddle_prob`` is refused rather than tried. Along the approach the
fingers reach past the centre by half the object's depth, so the error there matters less and
is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.messages import CuboidEstimate, wrap_angle


class GraspRefused(Exception):
    """The object cannot be grasped as asked; the message says why."""


@dataclass(frozen=True)
class GraspPlan:
    """A planned short-edge grasp, in the frame of the cuboid it was planned from.

    Attributes:
        closing_width_m: object extent across the fingers (the short edge), metres.
        approach_yaw_rad: heading of the approach (from base target towards the object), radians.
        base_x_m, base_y_m: where the base should stand, metres.
        base_yaw_rad: base heading facing the object along the approach, radians.
        clearance_m: opening left on each side of the object, metres.
        straddle_prob: probability that the fingers straddle the object, given the spread.
    """

    closing_width_m: float
    approach_yaw_rad: float
    base_x_m: float
    base_y_m: float
    base_yaw_rad: float
    clearance_m: float
    straddle_prob: float = 1.0


def plan_short_edge_grasp(
    cuboid: CuboidEstimate,
    *,
    max_opening_m: float,
    margin_m: float,
    standoff_m: float,
    from_x_m: float = 0.0,
    from_y_m: float = 0.0,
    centre_sd_m: float = 0.0,
    width_sd_m: float = 0.0,
    min_straddle_prob: float = 0.9,
) -> GraspPlan:
    """Plan a grasp across the shortest horizontal edge.

    Of the two base targets on the long axis (one each side), the one nearer
    ``(from_x_m, from_y_m)`` (the robot's current position in the cuboid's frame) is chosen.

    Args:
        cuboid: object estimate; ``width_m`` is its short horizontal edge.
        max_opening_m: gripper's maximum opening, metres (AMIR 740: ``GRIPPER_MAX_OPENING_M``).
        margin_m: opening the fingers need beyond the object, metres.
        standoff_m: distance from object centre to base target, metres.
        from_x_m: robot's current x in the cuboid's frame, metres.
        from_y_m: robot's current y in the cuboid's frame, metres.
        centre_sd_m: standard deviation of the centre's error per horizontal axis, metres.
        width_sd_m: standard deviation of the short edge, metres.
        min_straddle_prob: refuse grasps less likely than this to straddle the object.

    Raises:
        GraspRefused: when the short edge plus margin exceeds the opening, or the grasp is
            unlikely to straddle the object (the message gives the probability and why).
    """
    short = min(cuboid.length_m, cuboid.width_m)
    if short + margin_m > max_opening_m:
        raise GraspRefused(
            f"short edge {short * 100:.1f} cm + margin {margin_m * 100:.1f} cm exceeds "
            f"gripper opening {max_opening_m * 100:.1f} cm"
        )
    wide = short + 2.0 * width_sd_m  # upper bound of the width (two standard deviations)
    clearance = (max_opening_m - wide) / 2.0
    prob = straddle_probability(clearance, centre_sd_m)
    if prob < min_straddle_prob:
        raise GraspRefused(
            f"unlikely to straddle the object: P = {prob:.2f} < {min_straddle_prob:.2f} "
            f"(centre uncertain by {centre_sd_m * 100:.1f} cm per axis against "
            f"{max(clearance, 0.0) * 100:.1f} cm clearance each side of a "
            f"{short * 100:.1f} +/- {width_sd_m * 100:.1f} cm edge)"
        )
    # The long axis is the approach line; with length == width either axis serves.
    long_axis = cuboid.yaw_rad if cuboid.length_m >= cuboid.width_m else cuboid.yaw_rad + math.pi / 2
    cx, cy = cuboid.centre.x_m, cuboid.centre.y_m
    candidates = []
    for side in (0.0, math.pi):
        out = long_axis + side  # direction from the object to the base target
        bx, by = cx + standoff_m * math.cos(out), cy + standoff_m * math.sin(out)
        candidates.append((math.hypot(bx - from_x_m, by - from_y_m), bx, by, out))
    _, bx, by, out = min(candidates)
    approach = wrap_angle(out + math.pi)
    return GraspPlan(
        closing_width_m=short,
        approach_yaw_rad=approach,
        base_x_m=bx,
        base_y_m=by,
        base_yaw_rad=approach,
        clearance_m=(max_opening_m - short) / 2.0,
        straddle_prob=prob,
    )


def straddle_probability(clearance_m: float, centre_sd_m: float) -> float:
    """P(|e| <= clearance) for a normal centre error e with standard deviation ``centre_sd_m``."""
    if clearance_m <= 0.0:
        return 0.0
    if centre_sd_m <= 0.0:
        return 1.0
    return math.erf(clearance_m / (centre_sd_m * math.sqrt(2.0)))
