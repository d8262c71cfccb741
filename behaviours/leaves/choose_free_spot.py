"""Step 5: the monitor looks at each candidate spot and picks a vacant one."""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from behaviours.placement.spot_choice import NoVacantSpot, SpotAssessment, assess_spot, choose_spot
from drivers.messages import SpotObservation, Vector3


class ChooseFreeSpot(RobotLeaf):
    """Observe ``spots`` in order, classify each (vacant iff nothing within ``radius_m``), choose.

    Among vacant spots the one farthest from its nearest object wins; none vacant is a
    failure naming what occupies each spot.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "spots": PortInformation(
            data_type=list[str],
            required=True,
            description="Candidate spot names from the site file, ';'-separated.",
        ),
        "radius_m": PortInformation(
            data_type=float, required=False, default_value=0.2, description="Vacancy radius, metres."
        ),
    }
    OUTPUT_PORTS = {
        "spot": PortInformation(data_type=str, required=True, description="Chosen spot name."),
        "spot_position": PortInformation(
            data_type=Vector3, required=True, description="Chosen spot centre, global frame."
        ),
    }
    PORT_BOUNDS = {"radius_m": (0.0, 5.0)}
    SPOT_PORTS = ("spots",)

    def start(self) -> None:
        self.names: list[str] = self.get_input("spots")
        if not self.names:
            raise LeafFailure("no candidate spots given")
        self.radius_m = self.get_input("radius_m")
        self.centres = {n: self.context.spot(n) for n in self.names}
        self.assessments: dict[str, SpotAssessment] = {}
        self._observe(0)

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        obs: SpotObservation = result.value
        name = self.names[self.index]
        self.assessments[name] = assess_spot(name, self.centres[name], obs.objects, radius_m=self.radius_m)
        self._report(None)
        if self.index + 1 < len(self.names):
            self._observe(self.index + 1)
            return self.running(
                f"{name} is {self.assessments[name].occupancy}; looking at {self.names[self.index]}"
            )
        try:
            chosen = choose_spot(self.assessments)
        except NoVacantSpot as exc:
            raise LeafFailure(str(exc)) from None
        self._set_output("spot", chosen.name)
        self._set_output("spot_position", self.centres[chosen.name])
        self._report(chosen.name)
        summary = ", ".join(f"{a.name} {a.occupancy}" for a in self.assessments.values())
        return self.succeed(f"chose {chosen.name} ({summary})")

    def _observe(self, index: int) -> None:
        self.index = index
        name = self.names[index]
        self.send(f"observing spot {name}", self.driver.observe_spot(name, self.centres[name], self.radius_m))

    def _report(self, chosen: str | None) -> None:
        self.context.report.set(
            "placement",
            {
                "spot": chosen,
                "occupancy": {n: a.occupancy for n, a in self.assessments.items()},
                "nearest_object_m": {
                    n: (a.nearest_m if a.nearest_m != float("inf") else None)
                    for n, a in self.assessments.items()
                },
            },
        )
