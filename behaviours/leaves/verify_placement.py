"""Step 7: the monitor looks at the spot and confirms the object is there."""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from behaviours.placement.placement_check import verify_placement
from drivers.messages import SpotObservation, Vector3


class VerifyPlacement(RobotLeaf):
    """Observe the spot; succeed iff an object labelled ``label`` is within ``tolerance_m`` of it."""

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "spot": PortInformation(data_type=str, required=True, description="Spot name."),
        "spot_position": PortInformation(
            data_type=Vector3, required=True, description="Spot centre, global frame."
        ),
        "label": PortInformation(data_type=str, required=True, description="Label of the placed object."),
        "tolerance_m": PortInformation(
            data_type=float,
            required=False,
            default_value=0.05,
            description="Accepted placement error, metres.",
        ),
    }
    OUTPUT_PORTS = {}
    PORT_BOUNDS = {"tolerance_m": (0.0, 5.0)}
    SPOT_PORTS = ("spot",)

    def start(self) -> None:
        self.spot_name = self.get_input("spot")
        self.centre: Vector3 = self.get_input("spot_position")
        self.label = self.get_input("label")
        self.tolerance_m = self.get_input("tolerance_m")
        self.context.report.set("verified", False)
        self.send(
            f"observing spot {self.spot_name}",
            self.driver.observe_spot(self.spot_name, self.centre, self.tolerance_m),
        )

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        obs: SpotObservation = result.value
        verdict = verify_placement(self.centre, self.label, obs.objects, tolerance_m=self.tolerance_m)
        self.context.report.set("verified", verdict.verified)
        self.context.report.set(
            "verification",
            {"error_m": verdict.error_m if verdict.verified else None, "reason": verdict.reason},
        )
        if not verdict.verified:
            raise LeafFailure(f"placement not verified at {self.spot_name}: {verdict.reason}")
        return self.succeed(f"verified at {self.spot_name}: {verdict.reason}")
