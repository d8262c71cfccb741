"""Step 5: the monitor looks at each candidate spot and picks a vacant one."""

from __future__ import annotations

import enum

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, Send, Step
from behaviours.placement.spot_choice import NoVacantSpot, SpotAssessment, assess_spot, choose_spot
from behaviours.ports import input_port, output_port, robot_port
from drivers.messages import CommandResult, SpotObservation, Vector3


class Phase(enum.Enum):
    OBSERVING = "observing spot"


class ChooseFreeSpot(RobotLeaf):
    """Observe ``spots`` in order, classify each (vacant iff nothing within ``radius_m``), choose.

    Among vacant spots the one farthest from its nearest object wins; none vacant is a
    failure naming what occupies each spot.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "spots": input_port(
            list[str], description="Candidate spot names from the site file, ';'-separated.", refers_to="spot"
        ),
        "radius_m": input_port(float, 0.2, "Vacancy radius, metres.", bounds=(0.0, 5.0)),
    }
    OUTPUT_PORTS = {
        "spot": output_port(str, "Chosen spot name."),
        "spot_position": output_port(Vector3, "Chosen spot centre, global frame."),
    }

    def start(self) -> Send:
        self.names: list[str] = self.get_input("spots")
        if not self.names:
            raise LeafFailure("no candidate spots given")
        self.radius_m = self.get_input("radius_m")
        self.centres = {n: self.context.spot(n) for n in self.names}
        self.assessments: dict[str, SpotAssessment] = {}
        return self._observe(0, note="")

    def on_result(self, phase: Phase, result: CommandResult) -> Step:
        obs: SpotObservation = result.value
        name = self.names[self.index]
        self.assessments[name] = assess_spot(name, self.centres[name], obs.objects, radius_m=self.radius_m)
        self._report(None)
        if self.index + 1 < len(self.names):
            following = self.names[self.index + 1]
            return self._observe(
                self.index + 1, note=f"{name} is {self.assessments[name].occupancy}; looking at {following}"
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

    def _observe(self, index: int, *, note: str) -> Send:
        self.index = index
        name = self.names[index]
        return Send(
            Phase.OBSERVING,
            self.driver.observe_spot(name, self.centres[name], self.radius_m),
            activity=f"observing spot {name}",
            note=note,
        )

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
