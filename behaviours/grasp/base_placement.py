"""Where the manipulator's base should stand to reach a point (pure).

With a described arm (site ``robots.<name>.arm``), the arm's inverse kinematics decide: the
point on the arm's radial line at a reachable distance, or a refusal with the reason. Without
one, the base stands ``standoff_m`` from the point, facing it.
"""

from __future__ import annotations

import math
from typing import Any

from drivers import amir740_kinematics
from drivers.messages import Pose, wrap_angle


class Unreachable(Exception):
    """No base pose lets the arm reach the point; the message says why."""


def base_pose_for_reach(
    *,
    x_m: float,
    y_m: float,
    z_m: float,
    approach_yaw_rad: float,
    frame_id: str,
    arm: Any | None,
    standoff_m: float,
) -> Pose:
    """Base pose (in ``frame_id``) from which the gripper reaches (x, y, z) heading ``approach_yaw_rad``.

    Args:
        x_m, y_m, z_m: the point the tool must reach (object centre), metres, in ``frame_id``.
        approach_yaw_rad: heading of the approach (gripper -> point), radians.
        frame_id: a gravity-aligned frame (global, or the robot's base frame).
        arm: the site's arm description (``model``, ``mount``), or None.
        standoff_m: without an arm: distance from the point to the base origin, metres.

    Raises:
        Unreachable: the arm cannot reach the point from any base distance.
    """
    if arm is None:
        out = approach_yaw_rad + math.pi
        return Pose(
            frame_id=frame_id,
            x_m=x_m + standoff_m * math.cos(out),
            y_m=y_m + standoff_m * math.sin(out),
            yaw_rad=wrap_angle(approach_yaw_rad),
        )
    try:
        pose = amir740_kinematics.base_pose_for_grasp(
            (x_m, y_m),
            approach_yaw_rad,
            z_m,
            arm_mount_xy_m=(arm.mount.x_m, arm.mount.y_m),
            arm_mount_height_m=arm.mount.z_m,
        )
    except amir740_kinematics.UnreachableError as exc:
        raise Unreachable(f"unreachable for the {arm.model} arm: {exc.reason}") from None
    return pose.as_pose(frame_id)
