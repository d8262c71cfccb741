"""Step 1: find the target object among what the monitor sees."""

from __future__ import annotations

import enum
import math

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
    detection time. A detection standing on a placement spot of the site (within
    ``spot_clearance_m`` of its centre, horizontally) is an object already placed there, not the
    target, and is passed over. Fails when no other detection of ``label`` reaches ``min_score``.
    """

    ROLE = "monitor"
    INPUT_PORTS = {
        "robot": robot_port("monitor"),
        "label": input_port(str, description="Class name of the target, e.g. 'bottle'."),
        "min_score": input_port(float, 0.5, "Lowest accepted detector score, 0..1.", bounds=(0.0, 1.0)),
        "spot_clearance_m": input_port(
            float,
            0.10,
            "Detections within this horizontal distance of a placement spot's centre are taken for "
            "objects already placed there, not the target, metres (0: keep them).",
            bounds=(0.0, 10.0),
        ),
    }
    OUTPUT_PORTS = {
        "target": output_port(Detection, "Best detection, centre in the global frame ('map')."),
    }

    def start(self) -> Send:
        self.target_label = self.get_input("label")
        self.min_score = self.get_input("min_score")
        self.spot_clearance_m = self.get_input("spot_clearance_m")
        self.pose_at_detection = self.driver.robot_pose()
        return Send(Phase.DETECTING, self.driver.detect(self.target_label))

    def _spot_under(self, centre_global) -> str | None:
        """The placement spot the point stands on, if any."""
        for name, spot in self.context.spots.items():
            if (
                math.hypot(centre_global.x_m - spot.x_m, centre_global.y_m - spot.y_m)
                <= self.spot_clearance_m
            ):
                return name
        return None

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
        T_cG = frames.matrix_from_pose(self.pose_at_detection) @ frames.matrix_from_pose(
            self.driver.camera_to_base()
        )
        frame_id = self.pose_at_detection.frame_id
        candidates, on_spots = [], []
        for d in matching:
            centre = frames.transform_point(d.centre, T_cG, frame_id)
            spot = self._spot_under(centre)
            if spot is None:
                candidates.append(d.model_copy(update={"centre": centre}))
            else:
                on_spots.append(spot)
        if not candidates:
            raise LeafFailure(
                f"every '{self.target_label}' seen stands on a placement spot "
                f"({', '.join(sorted(set(on_spots)))}): an object placed there, not the target "
                f"(spot_clearance_m {self.spot_clearance_m:g})"
            )
        target = max(candidates, key=lambda d: d.score)
        centre = target.centre
        self._set_output("target", target)
        self.context.report.set(
            "target",
            {
                "label": target.label,
                "score": target.score,
                "centre_global_m": [centre.x_m, centre.y_m, centre.z_m],
                "passed_over_at_spots": sorted(on_spots),
            },
        )
        where = f"'{self.target_label}' at ({centre.x_m:.3f}, {centre.y_m:.3f}) m"
        passed = f"; not the one on spot {', '.join(sorted(on_spots))}" if on_spots else ""
        return self.succeed(f"{where}, score {target.score:.2f}{passed}")
