"""Step 7: the monitor looks at the spot and confirms the object is there."""

from __future__ import annotations

import enum

from py_trees.common import Status

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, Send
from behaviours.placement.placement_check import verify_placement
from behaviours.ports import input_port, robot_port
from drivers.messages import CommandResult, SpotObservation, Vector3


class Phase(enum.Enum):
    OBSERVING = "observing spot"


class VerifyPlacement(RobotLeaf):
    """Observe the spot; succeed iff an object labelled ``label`` is within ``tolerance_m`` of it."""

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "spot": input_port(str, description="Spot name.", refers_to="spot"),
        "spot_position": input_port(Vector3, description="Spot centre, global frame."),
        "label": input_port(str, description="Label of the placed object."),
        "tolerance_m": input_port(float, 0.05, "Accepted placement error, metres.", bounds=(0.0, 5.0)),
    }
    OUTPUT_PORTS = {}

    def start(self) -> Send:
        self.spot_name = self.get_input("spot")
        self.centre: Vector3 = self.get_input("spot_position")
        self.object_label = self.get_input("label")
        self.tolerance_m = self.get_input("tolerance_m")
        self.context.report.set("verified", False)
        return Send(
            Phase.OBSERVING,
            self.driver.observe_spot(self.spot_name, self.centre, self.tolerance_m),
            activity=f"observing spot {self.spot_name}",
        )

    def on_result(self, phase: Phase, result: CommandResult) -> Status:
        obs: SpotObservation = result.value
        verdict = verify_placement(self.centre, self.object_label, obs.objects, tolerance_m=self.tolerance_m)
        self.context.report.set("verified", verdict.verified)
        self.context.report.set(
            "verification",
            {"error_m": verdict.error_m if verdict.verified else None, "reason": verdict.reason},
        )
        if not verdict.verified:
            raise LeafFailure(f"placement not verified at {self.spot_name}: {verdict.reason}")
        return self.succeed(f"verified at {self.spot_name}: {verdict.reason}")
