"""Step 2: visit views on a circle until one is decided good enough (Algorithm 1, and beyond)."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from behaviours.viewpoint.assessment import (
    COVARIANCES,
    CRITERIA,
    RULES,
    ViewAssessment,
    ViewPolicy,
    assess_view,
)
from behaviours.viewpoint.circle_geometry import bearing_rad, merge_batches, summarise_samples, viewpoint_pose
from behaviours.viewpoint.search_plan import ViewRecord as SearchRecord
from behaviours.viewpoint.search_plan import best_view, circle_travel_m, plan_view_angles
from behaviours.viewpoint.shape_samples import DegenerateSamples, canonicalise
from drivers import frames
from drivers.messages import Detection, ObjectObservation, ShapeSampleBatch

STRATEGIES = ("sweep", "symmetric")
NO_VIEW_ACTIONS = ("fail", "best_view")


def _port(data_type, default, description):
    return PortInformation(
        data_type=data_type, required=False, default_value=default, description=description
    )


class SweepViewpoints(RobotLeaf):
    """Search views on a circle around the target for one whose shape estimates are good.

    The view plan comes from ``strategy``: ``sweep`` (the paper: ``start_deg``, then steps of
    ``step_deg`` over ``span_deg``, angles from the bearing at which the monitor first saw
    the target) or ``symmetric`` (a probe of ``probe_samples`` estimates the object's yaw,
    then each of the 90 deg of distinct views of a cuboid is visited once, from the nearest
    face normal or diagonal). Each view is judged by ``decision_rule`` (see
    :mod:`behaviours.viewpoint.assessment`). The leaf succeeds at the first view decided "above",
    with ``threshold_met`` true. When none is: ``on_no_view='fail'`` fails; ``'best_view'``
    drives back to the view with the highest lower 95 % bound of D and succeeds with
    ``threshold_met`` false (best effort), so the tree can decide what to do.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "target": PortInformation(
            data_type=Detection, required=True, description="Target detection, centre in the global frame."
        ),
        "radius_m": _port(float, 1.0, "Camera-to-object distance, metres."),
        "strategy": _port(str, "sweep", "'sweep' (the paper) or 'symmetric' (90 deg of distinct views)."),
        "step_deg": _port(float, 10.0, "Angle between views, degrees."),
        "start_deg": _port(float, 0.0, "sweep: first view angle from the initial bearing, degrees."),
        "span_deg": _port(float, 360.0, "sweep: angular range of views, degrees."),
        "n_samples": _port(int, 1000, "Samples per view (point rule) or the cap (sequential)."),
        "threshold": _port(float, 1.0e6, "Criterion threshold (D: cm^-6; A, E: cm^-2)."),
        "criterion": _port(str, "D", "'D', 'A' or 'E'."),
        "decision_rule": _port(str, "point", "'point' (the paper) or 'sequential' (decide with confidence)."),
        "alpha": _port(float, 0.05, "sequential: false-'above' rate."),
        "beta": _port(float, 0.05, "sequential: false-'below' rate."),
        "indifference": _port(
            float, 1.0, "sequential: rates hold outside [threshold/x, threshold*x]; 1 = at the threshold."
        ),
        "covariance": _port(str, "sample", "'sample' or 'mcd' (robust to outliers)."),
        "canonical": _port(bool, True, "Fold yaws into 90 deg and swap L1/L2 to match before statistics."),
        "effective_n": _port(bool, True, "Use the effective sample size of correlated frames."),
        "probe_samples": _port(int, 30, "symmetric: samples taken first to estimate the object's yaw."),
        "on_no_view": _port(str, "fail", "'fail' or 'best_view' (best effort, threshold_met false)."),
    }
    OUTPUT_PORTS = {
        "observation": PortInformation(
            data_type=ObjectObservation,
            required=True,
            description="Cuboid from the chosen view, camera frame.",
        ),
        "alpha_deg": PortInformation(
            data_type=float, required=True, description="Chosen view angle, degrees."
        ),
        "threshold_met": PortInformation(
            data_type=bool, required=True, description="False when the view is a best-effort fallback."
        ),
    }
    PORT_BOUNDS = {
        "radius_m": (0.05, 10.0),
        "step_deg": (0.1, 360.0),
        "span_deg": (0.1, 360.0),
        "n_samples": (4, 1_000_000),
        "threshold": (0.0, math.inf),
        "alpha": (1e-6, 0.5),
        "beta": (1e-6, 0.5),
        "indifference": (1.0, 100.0),
        "probe_samples": (4, 100_000),
    }
    PORT_CHOICES = {
        "strategy": STRATEGIES,
        "criterion": CRITERIA,
        "decision_rule": RULES,
        "covariance": COVARIANCES,
        "on_no_view": NO_VIEW_ACTIONS,
    }

    def start(self) -> None:
        self.target: Detection = self.get_input("target")
        self.radius_m = self.get_input("radius_m")
        self.strategy = self.get_input("strategy")
        self.on_no_view = self.get_input("on_no_view")
        self.policy = ViewPolicy(
            criterion=self.get_input("criterion"),
            threshold=self.get_input("threshold"),
            rule=self.get_input("decision_rule"),
            n_samples=self.get_input("n_samples"),
            alpha=self.get_input("alpha"),
            beta=self.get_input("beta"),
            indifference=self.get_input("indifference"),
            covariance=self.get_input("covariance"),
            canonical=self.get_input("canonical"),
            effective_n=self.get_input("effective_n"),
        )
        problems = self.policy.problems()
        if self.strategy not in STRATEGIES:
            problems.append(f"strategy '{self.strategy}' is not one of {', '.join(STRATEGIES)}")
        if self.on_no_view not in NO_VIEW_ACTIONS:
            problems.append(f"on_no_view '{self.on_no_view}' is not one of {', '.join(NO_VIEW_ACTIONS)}")
        if problems:
            raise LeafFailure("; ".join(problems))
        self.start_pose = self.driver.robot_pose()
        self.bearing0 = bearing_rad(self.target.centre, self.start_pose)
        self.camera_to_base = self.driver.camera_to_base()
        self.records: list[dict] = []
        self.assessments: list[tuple[ShapeSampleBatch, ViewAssessment] | None] = []  # None: degenerate view
        self.bearings: list[float] = []
        self.visited: list[float] = []
        self._report()
        if self.strategy == "symmetric":
            self.send(
                "probing the object's yaw",
                self.driver.collect_shape_samples(self.target.label, self.get_input("probe_samples")),
            )
        else:
            self._plan(object_yaw_rad=0.0)

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        if self.phase.startswith("probing"):
            self._plan(object_yaw_rad=self._yaw_from_probe(result.value))
            return self.running(
                f"object yaw {math.degrees(self.object_yaw):.0f} deg; {len(self.bearings)} views planned"
            )
        if self.phase.startswith("moving to best"):
            return self._succeed_with(self.best_index, threshold_met=False)
        if self.phase.startswith("moving"):
            self.visited.append(self.bearings[self.view])
            self.batch = None
            return self._collect_more()
        self.batch = merge_batches(self.batch, result.value)
        alpha = self._alpha_deg(self.view)
        try:
            verdict = assess_view(self.policy, self.batch.array_m(), np.asarray(self.batch.yaws_rad))
        except DegenerateSamples as exc:
            # One view whose estimates do not vary says nothing about the others: note it and go on.
            self._record_degenerate(str(exc))
            outcome = f"view {alpha:g} deg: degenerate samples ({exc})"
        else:
            if verdict is None:
                return self._collect_more()
            self._record(verdict)
            if verdict.above:
                return self._succeed_with(len(self.assessments) - 1, threshold_met=True)
            outcome = f"view {alpha:g} deg: {verdict.decision} (D = {verdict.criteria.d_optimality:.3g})"
        if self.view + 1 < len(self.bearings):
            self._go_to(self.view + 1)
            return self.running(outcome + "; next view")
        return self._no_view_above()

    # -- phases --------------------------------------------------------------------------
    def _plan(self, object_yaw_rad: float) -> None:
        self.object_yaw = object_yaw_rad
        first = self.bearing0 + math.radians(self.get_input("start_deg"))
        current = (
            first if self.strategy == "sweep" else bearing_rad(self.target.centre, self.driver.robot_pose())
        )
        self.bearings = [
            float(b)
            for b in plan_view_angles(
                self.strategy,
                object_yaw_rad=object_yaw_rad,
                current_bearing_rad=current,
                step_deg=self.get_input("step_deg"),
                span_deg=self.get_input("span_deg"),
            )
        ]
        self._go_to(0)

    def _yaw_from_probe(self, probe: ShapeSampleBatch) -> float:
        x, yaws = canonicalise(probe.array_m(), np.asarray(probe.yaws_rad))
        cuboid = summarise_samples(probe, x, yaws)
        T_cG = frames.matrix_from_pose(probe.observer_pose) @ frames.matrix_from_pose(self.camera_to_base)
        yaw = frames.cuboid_from_camera(cuboid, T_cG, probe.observer_pose.frame_id).yaw_rad
        self.context.report.set("yaw_probe", {"n_samples": len(x), "object_yaw_rad": yaw})
        return yaw

    def _go_to(self, index: int) -> None:
        self.view = index
        pose = viewpoint_pose(
            self.target.centre,
            self.bearings[index],
            radius_m=self.radius_m,
            camera_forward_m=self.camera_to_base.x_m,
        )
        self.send(f"moving to {self._alpha_deg(index):g} deg", self.driver.move_base(pose))

    def _collect_more(self) -> Status:
        have = 0 if self.batch is None else len(self.batch.samples_m)
        more = self.policy.next_batch(have)
        self.send(
            f"sampling at {self._alpha_deg(self.view):g} deg ({have} so far)",
            self.driver.collect_shape_samples(self.target.label, more),
        )
        return Status.RUNNING

    def _no_view_above(self) -> Status:
        # visited[i], records[i] and assessments[i] describe the i-th view; degenerate ones have no assessment.
        usable = [i for i, a in enumerate(self.assessments) if a is not None]
        if not usable:
            raise LeafFailure(
                f"all {len(self.records)} views gave degenerate samples (estimates that do not vary): "
                "is the camera stream frozen?"
            )
        records = [
            SearchRecord(
                bearing_rad=self.visited[i],
                d_lower=self.assessments[i][1].interval.ci_low,
                d_point=self.assessments[i][1].criteria.d_optimality,
            )
            for i in usable
        ]
        self.best_index = usable[best_view(records).index]
        r = self.records[self.best_index]
        summary = f"no view of {len(self.records)} decided above {self.policy.criterion} >= {self.policy.threshold:.3g}; best lower 95% bound {r['ci95'][0]:.3g} at {r['alpha_deg']:g} deg"
        if self.on_no_view == "fail":
            raise LeafFailure(summary)
        bearing = self.visited[self.best_index]
        pose = viewpoint_pose(
            self.target.centre, bearing, radius_m=self.radius_m, camera_forward_m=self.camera_to_base.x_m
        )
        self.visited.append(bearing)
        self.send(f"moving to best view {r['alpha_deg']:g} deg", self.driver.move_base(pose))
        return self.running(summary + "; returning there (best effort)")

    def _succeed_with(self, index: int, *, threshold_met: bool) -> Status:
        batch, verdict = self.assessments[index]
        record = self.records[index]
        obs = ObjectObservation(
            cuboid=summarise_samples(batch, verdict.samples_m, verdict.yaws_rad),
            observer_pose=batch.observer_pose,
            camera_to_base=self.camera_to_base,
            n_samples=verdict.n_samples,
        )
        self._set_output("observation", obs)
        self._set_output("alpha_deg", float(record["alpha_deg"]))
        self._set_output("threshold_met", threshold_met)
        self.context.report.set(
            "chosen_viewpoint",
            {
                "alpha_deg": record["alpha_deg"],
                "d_optimality": record["d_optimality"],
                "ci95": record["ci95"],
                "threshold_met": threshold_met,
            },
        )
        self._report()
        kind = "threshold met" if threshold_met else "best effort, threshold not met"
        return self.succeed(
            f"view {record['alpha_deg']:g} deg: D = {record['d_optimality']:.3g} cm^-6, 95% CI [{record['ci95'][0]:.3g}, {record['ci95'][1]:.3g}] ({kind})"
        )

    # -- records ---------------------------------------------------------------------------
    def _alpha_deg(self, index: int) -> float:
        return round(math.degrees(self.bearings[index] - self.bearing0) % 360.0, 6) % 360.0

    def _record(self, verdict: ViewAssessment) -> None:
        c, ci = verdict.criteria, verdict.interval
        self.assessments.append((self.batch, verdict))
        self.records.append(
            {
                "alpha_deg": self._alpha_deg(self.view),
                "bearing_deg": math.degrees(self.bearings[self.view]),
                "n_samples": verdict.n_samples,
                "d_optimality": c.d_optimality,
                "log10_d": c.log10_d,
                "d_bias_corrected": ci.d_bias_corrected,
                "ci95": [ci.ci_low, ci.ci_high],
                "n_eff": ci.n_eff,
                "decision": verdict.decision,
                "a_optimality": c.a_optimality,
                "e_optimality": c.e_optimality,
                "criterion_value": c.value(self.policy.criterion),
                "above_threshold": verdict.above,
                # Five-number summaries of the canonical samples, for box plots against ground truth.
                "dims_percentiles_m": {
                    name: np.percentile(verdict.samples_m[:, i], [0, 25, 50, 75, 100]).tolist()
                    for i, name in enumerate(("L1", "L2", "L3"))
                },
                "centre_global_percentiles_m": self._centre_percentiles(),
            }
        )
        self._report()

    def _centre_percentiles(self) -> dict[str, list[float]]:
        """Five-number summaries of the view's centre estimates in the global frame (x, y, z), metres."""
        batch = self.batch
        T_cG = frames.matrix_from_pose(batch.observer_pose) @ frames.matrix_from_pose(self.camera_to_base)
        c = np.asarray(batch.centres_m, float).reshape(-1, 3)
        g = c @ T_cG[:3, :3].T + T_cG[:3, 3]
        return {k: np.percentile(g[:, i], [0, 25, 50, 75, 100]).tolist() for i, k in enumerate("xyz")}

    def _record_degenerate(self, reason: str) -> None:
        self.assessments.append(None)
        self.records.append(
            {
                "alpha_deg": self._alpha_deg(self.view),
                "bearing_deg": math.degrees(self.bearings[self.view]),
                "n_samples": len(self.batch.samples_m),
                "decision": "degenerate",
                "reason": reason,
                "above_threshold": False,
            }
        )
        self._report()

    def _report(self) -> None:
        r = self.context.report
        r.set("viewpoints", self.records)
        r.set("viewpoints_visited", len(self.records))
        approach = 0.0
        if self.visited:
            first = viewpoint_pose(
                self.target.centre,
                self.visited[0],
                radius_m=self.radius_m,
                camera_forward_m=self.camera_to_base.x_m,
            )
            approach = math.hypot(first.x_m - self.start_pose.x_m, first.y_m - self.start_pose.y_m)
        r.set("travel_m", approach + circle_travel_m(self.visited, self.radius_m + self.camera_to_base.x_m))
        r.set(
            "view_search",
            {
                "strategy": self.strategy,
                "decision_rule": self.policy.rule,
                "criterion": self.policy.criterion,
                "threshold": self.policy.threshold,
                "alpha": self.policy.alpha,
                "beta": self.policy.beta,
                "indifference": self.policy.indifference,
            },
        )
