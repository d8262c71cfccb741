"""Step 1: find the target object among what the monitor sees."""

from __future__ import annotations

import enum

from py_trees.common import Status

from behaviours.leaves.robot_leaf import LeafFailure, RobotLeaf, Send
from behaviours.ports import input_port, output_port, robot_port
from drivers import frames
from drivers.messages import CommandResult, Detection


class Phase(enum.Enum):
    DETECTING = "detecting"


class DetectTarget(RobotLeaf):
    """Detect ``label`` and output its centre in the global frame.

    The detection's camera-frame centre goes through T_mG · T_cm with the monitor's pose at
    detection time. Fails when no detection of ``label`` reaches ``min_score``.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "label": input_port(str, description="Class name of the target, e.g. 'bottle'."),
        "min_score": input_port(float, 0.5, "Lowest accepted detector score, 0..1.", bounds=(0.0, 1.0)),
    }
    OUTPUT_PORTS = {
        "target": output_port(Detection, "Best detection, centre in the global frame ('map')."),
    }

    def start(self) -> Send:
        self.target_label = self.get_input("label")
        self.min_score = self.get_input("min_score")
        self.pose_at_detection = self.driver.robot_pose()
        return Send(Phase.DETECTING, self.driver.detect(self.target_label))

    def on_result(self, phase: Phase, result: CommandResult) -> Status:
        detections: list[Detection] = result.value or []
        matching = [
            d
            for d in detections
            if d.label == self.target_label and d.score >= self.min_score and d.centre is not None
        ]
        if not matching:
            seen = (
                ", ".join(f"{d.label} ({d.score:.2f}{'' if d.centre else ', no depth'})" for d in detections)
                or "nothing"
            )
            raise LeafFailure(
                f"no '{self.target_label}' with score >= {self.min_score:.2f} and a depth; saw {seen}"
            )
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
            f"'{self.target_label}' at ({centre.x_m:.3f}, {centre.y_m:.3f}) m, score {best.score:.2f}"
        )
