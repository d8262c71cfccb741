"""Site files (``sites/*.yaml``): robots, roles, endpoints, calibration, placement spots.

Validated with pydantic; errors name the file, the key path and its line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from drivers.messages import Pose, Vector3
from drivers.zenoh.config import ZenohSettings
from orchestrator.errors import UserError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PoseConfig(_Strict):
    """A pose in the parent frame: metres and radians."""

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    def to_pose(self, frame_id: str) -> Pose:
        return Pose(frame_id=frame_id, **self.model_dump())


class ArmConfig(_Strict):
    """The manipulator's arm: its model (for inverse kinematics) and where it sits on the base."""

    model: Literal["amir740"] = "amir740"
    mount: PoseConfig = Field(
        default_factory=PoseConfig, description="Arm base frame in the robot base frame."
    )


class PerceptionConfig(_Strict):
    """How the monitor sees: detector and cuboid method (drivers/perception).

    ``labels`` is the simulation's detector that reads the render's object ids; ``tabletop``
    the class-agnostic depth-cluster detector; ``yolo`` an ONNX model at ``model_path`` with
    class names from its metadata or ``class_names``.
    """

    detector: Literal["labels", "tabletop", "yolo"] = "labels"
    cuboid_method: Literal["depth", "monocular"] = "depth"
    model_path: Path | None = None
    class_names: list[str] | None = None

    @model_validator(mode="after")
    def _model_for_yolo(self) -> PerceptionConfig:
        if self.detector == "yolo" and self.model_path is None:
            raise ValueError("detector 'yolo' needs model_path (an ONNX file; no weights are downloaded)")
        return self


class HardwareConfig(_Strict):
    """Where a robot's hardware is attached (used by `spotter agent` without --stub/--sim)."""

    base_port: str | None = Field(
        None, description="Serial device of the mecanum base controller, e.g. /dev/ttyUSB0."
    )
    arm_port: str | None = Field(
        None, description="Manipulator: serial device of the arm's rosserial firmware."
    )
    baudrate: int = Field(115200, gt=0)
    camera_serial: str | None = Field(
        None, description="Monitor: RealSense serial number (None: the only camera)."
    )
    camera_width_px: int = Field(848, gt=0)
    camera_height_px: int = Field(480, gt=0)
    camera_fps: int = Field(30, gt=0)
    depth_filters: list[str] = Field(
        default_factory=list, description="RealSense post-processing filters before alignment."
    )
    support_height_m: float = Field(
        0.25, ge=0, description="Monitor: height of the surfaces objects stand on, metres."
    )


class RobotConfig(_Strict):
    """One robot of the site."""

    role: Literal["monitor", "manipulator"]
    camera_to_base: PoseConfig | None = Field(
        None, description="Monitor only: camera pose in the base frame (T_cm)."
    )
    start_pose: PoseConfig | None = Field(
        None, description="Simulation only: initial base pose, global frame."
    )
    gripper_max_opening_m: float | None = Field(
        None, gt=0, description="Manipulator only: gripper opening, metres."
    )
    arm: ArmConfig | None = Field(
        None, description="Manipulator only: arm model and mount, for reachable base poses."
    )
    perception: PerceptionConfig = Field(
        default_factory=PerceptionConfig, description="Monitor only: detector and cuboid method."
    )
    localisation_sd_m: float = Field(
        0.0, ge=0, description="Localisation error of what this robot places, per axis (1 sd), metres."
    )
    hardware: HardwareConfig | None = Field(None, description="Serial ports and camera of the real robot.")


class SpotConfig(_Strict):
    """A placement spot centre in the global frame, metres."""

    x_m: float
    y_m: float
    z_m: float = 0.0


class CalibrationConfig(_Strict):
    """Thresholds found by the preliminary evaluation (``spotter calibrate``)."""

    d_threshold_cm6: float = Field(1.0e6, gt=0, description="D-optimality threshold, cm^-6.")


class Site(_Strict):
    """A whole site file."""

    name: str
    frame_id: str = Field("map", description="Global frame all poses and spots are given in.")
    robots: dict[str, RobotConfig]
    placement_spots: dict[str, SpotConfig] = Field(default_factory=dict)
    calibration: CalibrationConfig = Field(default_factory=CalibrationConfig)
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    command_timeouts_s: dict[str, float] = Field(
        default_factory=dict, description="Per-command result deadlines, seconds."
    )

    def roles(self) -> dict[str, str]:
        return {name: r.role for name, r in self.robots.items()}

    def arms(self) -> dict[str, ArmConfig]:
        return {name: r.arm for name, r in self.robots.items() if r.arm is not None}

    def localisation_sd_m(self) -> dict[str, float]:
        return {name: r.localisation_sd_m for name, r in self.robots.items()}

    def spots(self) -> dict[str, Vector3]:
        return {n: Vector3(frame_id=self.frame_id, **s.model_dump()) for n, s in self.placement_spots.items()}


def load_site(path: str | Path) -> Site:
    """Read and validate a site file.

    Raises:
        UserError: unreadable file, YAML syntax, or a value that fails validation; names the key and line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(str(path), "", f"cannot read site file: {exc.strerror}") from None
    try:
        node = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else ""
        raise UserError(str(path), where, f"YAML syntax error: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise UserError(str(path), "", "expected a mapping with keys name, robots, placement_spots")
    try:
        site = Site.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = [str(p) for p in err["loc"]]
        line = _line_of(node, loc)
        where = f"line {line}" if line else ""
        raise UserError(str(path), where, f"{'.'.join(loc)}: {err['msg']}") from None
    site = site.model_copy(update={"zenoh": site.zenoh.resolve_paths(path.parent)})
    for robot in site.robots.values():
        model = robot.perception.model_path
        if model is not None and not model.is_absolute():
            # frozen model: paths resolve once, at load
            robot.perception.__dict__["model_path"] = path.parent / model
    for name, robot in site.robots.items():
        if robot.role == "monitor" and robot.camera_to_base is None:
            raise UserError(
                str(path),
                f"line {_line_of(node, ['robots', name])}",
                f"robots.{name}.camera_to_base: required for a monitor",
            )
    return site


def _line_of(node: yaml.Node | None, loc: list[str]) -> int | None:
    """1-based line of the deepest node along ``loc`` that exists in the YAML."""
    line = None
    for key in loc:
        if not isinstance(node, yaml.MappingNode):
            break
        for k, v in node.value:
            if k.value == key:
                line, node = k.start_mark.line + 1, v
                break
        else:
            break
    return line
