"""Step 2: visit views on a circle until one's optimality crosses the threshold (Algorithm 1)."""

from __future__ import annotations

import dataclasses
import math

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from behaviours.optimality import criteria_from_samples
from behaviours.viewpoints import ViewRecord, bearing_rad, summarise_batch, viewpoint_pose
from drivers.messages import Detection, ObjectObservation, ShapeSampleBatch

CRITERIA = ("D", "A", "E")


class SweepViewpoints(RobotLeaf):
    """Visit views ``start_deg, start_deg + step_deg, ...`` within ``span_deg`` on a circle.

    At each view, move there, collect ``n_samples`` shape samples and compute the criterion
    (D in cm^-6, A and E in cm^-2). Succeed at the first view whose criterion reaches
    ``threshold``, with that view's observation; fail when none does. Every view is recorded
    in the report.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "target": PortInformation(data_type=Detection, required=True, description="Target detection, centre in the global frame."),
        "radius_m": PortInformation(data_type=float, required=False, default_value=1.0, description="Camera-to-object distance, metres."),
        "step_deg": PortInformation(data_type=float, required=False, default_value=10.0, description="Angle between views, degrees."),
        "start_deg": PortInformation(data_type=float, required=False, default_value=0.0, description="First view angle from the initial bearing, degrees."),
        "span_deg": PortInformation(data_type=float, required=False, default_value=360.0, description="Angular range of views, degrees."),
        "n_samples": PortInformation(data_type=int, required=False, default_value=1000, description="Shape samples per view."),
        "threshold": PortInformation(data_type=float, required=False, default_value=1.0e6, description="Criterion threshold (D: cm^-6; A, E: cm^-2)."),
        "criterion": PortInformation(data_type=str, required=False, default_value="D", description="'D', 'A' or 'E'."),
    }
    OUTPUT_PORTS = {
        "observation": PortInformation(data_type=ObjectObservation, required=True, description="Cuboid from the chosen view, camera frame."),
        "alpha_deg": PortInformation(data_type=float, required=True, description="Chosen view angle, degrees."),
    }
    PORT_BOUNDS = {
        "radius_m": (0.05, 10.0),
        "step_deg": (0.1, 360.0),
        "span_deg": (0.0, 360.0),
        "n_samples": (4, 1_000_000),
        "threshold": (0.0, math.inf),
    }

    def start(self) -> None:
        self.target: Detection = self.get_input("target")
        self.radius_m = self.get_input("radius_m")
        self.n_samples = self.get_input("n_samples")
        self.threshold = self.get_input("threshold")
        self.criterion = self.get_input("criterion")
        if self.criterion not in CRITERIA:
            raise LeafFailure(f"criterion '{self.criterion}' is not one of {', '.join(CRITERIA)}")
        start, step, span = self.get_input("start_deg"), self.get_input("step_deg"), self.get_input("span_deg")
        count = max(1, math.ceil(span / step - 1e-9))
        self.alphas_deg = [start + i * step for i in range(count)]
        self.bearing0 = bearing_rad(self.target.centre, self.driver.robot_pose())
        self.camera_forward_m = self.driver.camera_to_base().x_m
        self.records: list[ViewRecord] = []
        self._report()
        self._go_to(0)

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        alpha = self.alphas_deg[self.view]
        if self.phase.startswith("moving"):
            self.pose_at_view = result.value
            self.send(f"sampling at {alpha:g} deg", self.driver.collect_shape_samples(self.target.label, self.n_samples))
            return Status.RUNNING
        batch: ShapeSampleBatch = result.value
        record = self._evaluate(alpha, batch)
        if record.above_threshold:
            obs = ObjectObservation(
                cuboid=summarise_batch(batch),
                observer_pose=batch.observer_pose,
                camera_to_base=self.driver.camera_to_base(),
                n_samples=len(batch.samples_m),
            )
            self._set_output("observation", obs)
            self._set_output("alpha_deg", float(alpha))
            self.context.report.set("chosen_viewpoint", {"alpha_deg": alpha, "d_optimality": record.d_optimality})
            return self.succeed(f"view {alpha:g} deg: {self.criterion} = {record.criterion_value:.3g} >= {self.threshold:.3g}")
        if self.view + 1 < len(self.alphas_deg):
            self._go_to(self.view + 1)
            return self.running(f"view {alpha:g} deg: {self.criterion} = {record.criterion_value:.3g} below {self.threshold:.3g}; next")
        best = max(self.records, key=lambda r: r.criterion_value)
        raise LeafFailure(
            f"no view reached {self.criterion} >= {self.threshold:.3g} in {len(self.records)} views; "
            f"best {best.criterion_value:.3g} at {best.alpha_deg:g} deg"
        )

    def _go_to(self, index: int) -> None:
        self.view = index
        alpha = self.alphas_deg[index]
        bearing = self.bearing0 + math.radians(alpha)
        pose = viewpoint_pose(self.target.centre, bearing, radius_m=self.radius_m, camera_forward_m=self.camera_forward_m)
        self.send(f"moving to {alpha:g} deg", self.driver.move_base(pose))

    def _evaluate(self, alpha: float, batch: ShapeSampleBatch) -> ViewRecord:
        try:
            c = criteria_from_samples(batch.array_m())
        except ValueError as exc:
            raise LeafFailure(f"view {alpha:g} deg: {exc}") from None
        value = c.value(self.criterion)
        record = ViewRecord(
            alpha_deg=alpha,
            n_samples=c.n_samples,
            d_optimality=c.d_optimality,
            log10_d=c.log10_d,
            a_optimality=c.a_optimality,
            e_optimality=c.e_optimality,
            criterion_value=value,
            above_threshold=value >= self.threshold,
        )
        self.records.append(record)
        self._report()
        return record

    def _report(self) -> None:
        self.context.report.set("viewpoints", [dataclasses.asdict(r) for r in self.records])
