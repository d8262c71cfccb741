"""Step 1: find the target object among what the monitor sees."""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, robot_port
from drivers import frames
from drivers.messages import Detection


class DetectTarget(RobotLeaf):
    """Detect ``label`` and output its centre in the global frame.

    The detection's camera-frame centre goes through T_mG · T_cm with the monitor's pose at
    detection time. Fails when no detection of ``label`` reaches ``min_score``.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "label": PortInformation(
            data_type=str, required=True, description="Class name of the target, e.g. 'bottle'."
        ),
        "min_score": PortInformation(
            data_type=float,
            required=False,
            default_value=0.5,
            description="Lowest accepted detector score, 0..1.",
        ),
    }
    OUTPUT_PORTS = {
        "target": PortInformation(
            data_type=Detection,
            required=True,
            description="Best detection, centre in the global frame ('map').",
        ),
    }
    PORT_BOUNDS = {"min_score": (0.0, 1.0)}

    def start(self) -> None:
        self.label = self.get_input("label")
        self.min_score = self.get_input("min_score")
        self.pose_at_detection = self.driver.robot_pose()
        self.send("detecting", self.driver.detect(self.label))

    def step(self) -> Status:
        result = self.poll()
        if result is None:
            return Status.RUNNING
        detections: list[Detection] = result.value or []
        matching = [
            d
            for d in detections
            if d.label == self.label and d.score >= self.min_score and d.centre is not None
        ]
        if not matching:
            seen = (
                ", ".join(f"{d.label} ({d.score:.2f}{'' if d.centre else ', no depth'})" for d in detections)
                or "nothing"
            )
            raise LeafFailure(f"no '{self.label}' with score >= {self.min_score:.2f} and a depth; saw {seen}")
        best = max(matching, key=lambda d: d.score)
        T_cG = frames.matrix_from_pose(self.pose_at_detection) @ frames.matrix_from_pose(
            self.driver.camera_to_base()
        )
        centre = frames.transform_point(best.centre, T_cG, self.pose_at_detection.frame_id)
        target = best.model_copy(update={"centre": centre})
        self._set_output("target", target)
        self.context.report.set(
            "target",
            {
                "label": target.label,
                "score": target.score,
                "centre_global_m": [centre.x_m, centre.y_m, centre.z_m],
            },
        )
        return self.succeed(
            f"'{self.label}' at ({centre.x_m:.3f}, {centre.y_m:.3f}) m, score {best.score:.2f}"
        )
