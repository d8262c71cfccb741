"""Step 6: carry the held object to the chosen spot and put it down."""

from __future__ import annotations

import math

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import RobotLeaf, robot_port
from drivers import frames
from drivers.messages import PlaceCommand, Pose, Vector3


class PlaceObject(RobotLeaf):
    """Drive to ``standoff_m`` from the spot, facing it from the side the robot comes from, and place."""

    ROLE = "manipulator"
    INPUT_PORTS = {
        "robot": robot_port("manipulator"),
        "spot_position": PortInformation(data_type=Vector3, required=True, description="Spot centre, global frame."),
        "standoff_m": PortInformation(data_type=float, required=False, default_value=0.35, description="Spot centre to base, metres."),
    }
    OUTPUT_PORTS = {}
    PORT_BOUNDS = {"standoff_m": (0.0, 5.0)}

    def start(self) -> None:
        self.spot: Vector3 = self.get_input("spot_position")
        here = self.driver.robot_pose()
        standoff = self.get_input("standoff_m")
        bearing = math.atan2(here.y_m - self.spot.y_m, here.x_m - self.spot.x_m)
        target = frames.planar_pose(
            here.frame_id, self.spot.x_m + standoff * math.cos(bearing), self.spot.y_m + standoff * math.sin(bearing), bearing + math.pi
        )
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
