"""Step 6: carry the held object to the chosen spot and put it down."""

from __future__ import annotations

import math

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.grasp.base_placement import Unreachable, base_pose_for_reach
from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from drivers import frames
from drivers.messages import CuboidEstimate, PlaceCommand, Pose, Vector3


class PlaceObject(RobotLeaf):
    """Drive to where the arm reaches the spot, approaching from the side the robot comes from, and place.

    The base pose comes from the arm's kinematics when the site describes the arm (the held
    object's centre, half its height above the spot, on the arm's radial line), else from
    ``standoff_m``; an unreachable spot is refused with the reason, without moving.
    """

    ROLE = "manipulator"
    INPUT_PORTS = {
        "robot": robot_port("manipulator"),
        "spot_position": PortInformation(
            data_type=Vector3, required=True, description="Spot centre, global frame."
        ),
        "object": PortInformation(
            data_type=CuboidEstimate,
            required=True,
            description="The held object (its height sets the release height).",
        ),
        "standoff_m": PortInformation(
            data_type=float, required=False, default_value=0.35, description="Spot centre to base, metres."
        ),
    }
    OUTPUT_PORTS = {}
    PORT_BOUNDS = {"standoff_m": (0.0, 5.0)}

    def start(self) -> None:
        self.spot: Vector3 = self.get_input("spot_position")
        here = self.driver.robot_pose()
        standoff = self.get_input("standoff_m")
        height = self.get_input("object").height_m
        approach = math.atan2(self.spot.y_m - here.y_m, self.spot.x_m - here.x_m)
        try:
            target = base_pose_for_reach(
                x_m=self.spot.x_m,
                y_m=self.spot.y_m,
                z_m=self.spot.z_m + height / 2,
                approach_yaw_rad=approach,
                frame_id=here.frame_id,
                arm=self.context.arms.get(self.get_input("robot")),
                standoff_m=standoff,
            )
        except Unreachable as exc:
            raise LeafFailure(f"place refused: {exc}") from None
        self.send("moving to spot", self.driver.move_base(target))

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        if self.phase == "moving to spot":
            reached: Pose = result.value
            T_Ga = frames.invert(frames.matrix_from_pose(reached))
            target = frames.transform_point(self.spot, T_Ga, f"{self.get_input('robot')}/base")
            self.send("placing", self.driver.place(PlaceCommand(target=target)))
            return Status.RUNNING
        return self.succeed(f"placed at ({self.spot.x_m:.3f}, {self.spot.y_m:.3f}) m")
