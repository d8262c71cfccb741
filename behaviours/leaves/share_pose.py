"""Step 3: express the monitor's observation in the manipulator's base frame (paper §3.2)."""

from __future__ import annotations

from py_trees.common import Status

from behaviours.leaves.robot_leaf import RobotLeaf
from behaviours.ports import input_port, output_port, robot_port
from drivers import frames
from drivers.messages import CuboidEstimate, ObjectObservation


def cuboid_report(c: CuboidEstimate) -> dict:
    """Report form of a cuboid: frame, centre, yaw and dimensions in SI units."""
    return {
        "frame_id": c.frame_id,
        "centre_m": [c.centre.x_m, c.centre.y_m, c.centre.z_m],
        "yaw_rad": c.yaw_rad,
        "dims_m": [c.length_m, c.width_m, c.height_m],
    }


class SharePose(RobotLeaf):
    """Apply p_a = (T_aG)^-1 · T_mG · T_cm · p_c to the observation; output both frames.

    ``robot`` names the receiving manipulator, whose localised pose gives T_aG. Instant:
    sends nothing and succeeds on its first tick.
    """

    ROLE = "manipulator"
    INPUT_PORTS = {
        "robot": robot_port("manipulator"),
        "observation": input_port(ObjectObservation, description="Monitor's observation (camera frame)."),
    }
    OUTPUT_PORTS = {
        "object": output_port(CuboidEstimate, "Object in the manipulator base frame."),
        "object_global": output_port(CuboidEstimate, "Object in the global frame."),
    }

    def start(self) -> Status:
        obs: ObjectObservation = self.get_input("observation")
        T_cm = frames.matrix_from_pose(obs.camera_to_base)
        T_mG = frames.matrix_from_pose(obs.observer_pose)
        T_aG = frames.matrix_from_pose(self.driver.robot_pose())
        in_global = frames.cuboid_from_camera(obs.cuboid, T_mG @ T_cm, obs.observer_pose.frame_id)
        in_base = frames.cuboid_from_camera(
            obs.cuboid, frames.camera_to_manipulator(T_cm, T_mG, T_aG), f"{self.get_input('robot')}/base"
        )
        self._set_output("object_global", in_global)
        self._set_output("object", in_base)
        self.context.report.set(
            "object",
            {
                "global": cuboid_report(in_global),
                "manipulator": cuboid_report(in_base),
                "label": obs.cuboid.label,
            },
        )
        c = in_base.centre
        return self.succeed(
            f"'{obs.cuboid.label}' at ({c.x_m:.3f}, {c.y_m:.3f}, {c.z_m:.3f}) m in {c.frame_id}"
        )
