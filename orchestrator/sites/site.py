"""Site files (``sites/*.yaml``): robots, roles, endpoints, calibration, placement spots.

Read with :func:`drivers.user_files.load_yaml` and validated with pydantic; errors name the
file, the key path and its line. Every number is finite and within the wire's physical bounds
(``drivers.messages``), so nothing read here can become a command a robot refuses.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from drivers.messages import Distance, Extent, Metres, Name, Pose, Radians, Vector3
from drivers.ros2.config import Ros2Config
from drivers.user_files import line_of, load_yaml, validation_error
from drivers.zenoh.config import ZenohSettings
from drivers.zenoh.wire import COMMANDS, RESERVED_ROBOT_NAMES
from orchestrator.errors import UserError

# A robot name is one chunk of a Zenoh key (``<prefix>/<robot>/...``): no '/', '*', '$', '?', '#'.
ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
MAX_COMMAND_TIMEOUT_S = 86_400.0  # a day: any longer deadline is a unit mistake
RobotName = Annotated[str, Field(pattern=ROBOT_NAME.pattern)]
SpotName = Annotated[Name, Field(min_length=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class PoseConfig(_Strict):
    """A pose in the parent frame: metres and radians."""

    x_m: Metres = 0.0
    y_m: Metres = 0.0
    z_m: Metres = 0.0
    roll_rad: Radians = 0.0
    pitch_rad: Radians = 0.0
    yaw_rad: Radians = 0.0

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
    baudrate: int = Field(115200, gt=0, le=10_000_000)
    camera_serial: str | None = Field(
        None, description="Monitor: RealSense serial number (None: the only camera)."
    )
    camera_width_px: int = Field(848, gt=0, le=10_000)
    camera_height_px: int = Field(480, gt=0, le=10_000)
    camera_fps: int = Field(30, gt=0, le=1000)
    depth_filters: list[str] = Field(
        default_factory=list, description="RealSense post-processing filters before alignment."
    )
    support_height_m: Distance = Field(
        0.25, description="Monitor: height of the surfaces objects stand on, metres."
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
    gripper_max_opening_m: Extent | None = Field(
        None, description="Manipulator only: gripper opening, metres."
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
    driver: Literal["agent", "ros2"] = Field(
        "agent",
        description="How Spotter reaches the robot: a Spotter agent on it (`spotter agent`), or its "
        "ROS 2 stack (Nav2, ros2_control, realsense2_camera) over Zenoh, with no agent (docs/ros2.md).",
    )
    ros2: Ros2Config | None = Field(
        None, description="driver ros2: mode, domain id, distro, namespace and ROS names (standard defaults)."
    )

    footprint_radius_m: Distance = Field(
        0.0,
        description=(
            "Radius of the circle that holds the base seen from above, metres: base paths keep its "
            "centre this far (plus a clearance) from every obstacle."
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _ros2_defaults(cls, data: object) -> object:
        # `driver: ros2` alone means every ROS 2 setting at its standard default.
        if isinstance(data, dict) and data.get("driver") == "ros2" and data.get("ros2") is None:
            return {**data, "ros2": {}}
        return data

    @model_validator(mode="after")
    def _ros2_section_needs_ros2_driver(self) -> RobotConfig:
        if self.ros2 is not None and self.driver != "ros2":
            raise ValueError("a ros2 section needs `driver: ros2`")
        return self


class SpotConfig(_Strict):
    """A placement spot centre in the global frame, metres."""

    x_m: Metres
    y_m: Metres
    z_m: Metres = 0.0


class ObstacleConfig(_Strict):
    """A static obstacle on the floor (a table): a rectangle in the global frame."""

    name: Name
    x_m: Metres = Field(description="Centre x, metres.")
    y_m: Metres = Field(description="Centre y, metres.")
    length_m: Extent = Field(description="Extent along the obstacle's own x, metres.")
    width_m: Extent = Field(description="Extent along the obstacle's own y, metres.")
    yaw_rad: Radians = Field(0.0, description="Heading of the obstacle's own x, radians.")


MAX_D_THRESHOLD_CM6 = 1e30  # above every real D; `spotter calibrate` sweeps at 1e300 so that no view passes


class CalibrationConfig(_Strict):
    """Thresholds found by the preliminary evaluation (``spotter calibrate``)."""

    d_threshold_cm6: float = Field(
        1.0e6, gt=0, le=MAX_D_THRESHOLD_CM6, description="D-optimality threshold, cm^-6."
    )
    cuboid_method: Literal["depth", "monocular"] | None = Field(
        None,
        description=(
            "The monitor's cuboid method the threshold was measured with (`spotter calibrate` says "
            "it). A run whose monitor uses another is refused: the methods' D differ by orders of "
            "magnitude. Unset: not checked."
        ),
    )
    tail_kappa: float | None = Field(
        None,
        ge=0,
        le=100,
        description=(
            "Elliptical kurtosis parameter of the camera's shape estimates (0: Gaussian tails), "
            "dimensionless, from `spotter calibrate`; every sequential look widens its interval by "
            "at least this much. Unset: not calibrated, 0 is used and a run warns."
        ),
    )


class Site(_Strict):
    """A whole site file."""

    name: Name
    frame_id: Name = Field("map", description="Global frame all poses and spots are given in.")
    robots: dict[RobotName, RobotConfig]
    placement_spots: dict[SpotName, SpotConfig] = Field(default_factory=dict)
    obstacles: list[ObstacleConfig] = Field(
        default_factory=list,
        max_length=1000,
        description="Static obstacles (tables) base paths go around; --sim adds the scene's tables.",
    )
    calibration: CalibrationConfig = Field(default_factory=CalibrationConfig)
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    command_timeouts_s: dict[str, Annotated[float, Field(gt=0.0, le=MAX_COMMAND_TIMEOUT_S)]] = Field(
        default_factory=dict, description="Per-command result deadlines, seconds."
    )

    @field_validator("command_timeouts_s")
    @classmethod
    def _known_commands(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(v) - set(COMMANDS))
        if unknown:
            raise ValueError(f"unknown command {unknown[0]!r} (commands: {', '.join(COMMANDS)})")
        return v

    @field_validator("obstacles")
    @classmethod
    def _unique_obstacles(cls, v: list[ObstacleConfig]) -> list[ObstacleConfig]:
        names = [o.name for o in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"obstacle names must be unique, repeated {dup}")
        return v

    def footprints_m(self) -> dict[str, float]:
        return {name: r.footprint_radius_m for name, r in self.robots.items()}

    def free_spaces(self) -> dict:
        """Robot name -> :class:`drivers.base_paths.FreeSpace`: the obstacles grown by its footprint."""
        from drivers.base_paths import FreeSpace, obstacles_from

        obstacles = obstacles_from(self.obstacles)
        return {name: FreeSpace(obstacles, r.footprint_radius_m) for name, r in self.robots.items()}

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
    data, node = load_yaml(path, "site file")
    if not isinstance(data, dict):
        raise UserError(str(path), "", "expected a mapping with keys name, robots, placement_spots")
    robots = data.get("robots")
    for name in robots if isinstance(robots, dict) else []:
        if not ROBOT_NAME.match(str(name)):
            raise UserError(
                str(path),
                f"line {line_of(node, ['robots', str(name)])}",
                f"robots.{name}: a robot name is 1-64 letters, digits, '_' or '-' (it is a Zenoh key chunk)",
            )
        if str(name) in RESERVED_ROBOT_NAMES:
            raise UserError(
                str(path),
                f"line {line_of(node, ['robots', str(name)])}",
                f"robots.{name}: '{name}' is reserved for {RESERVED_ROBOT_NAMES[str(name)]}; "
                f"expected another robot name (not {', '.join(sorted(RESERVED_ROBOT_NAMES))})",
            )
    try:
        site = Site.model_validate(data)
    except ValidationError as exc:
        raise validation_error(path, node, exc) from None
    site = site.model_copy(update={"zenoh": site.zenoh.resolve_paths(path.parent)})
    _check_files_exist(path, node, site.zenoh.model_dump(), ["zenoh"])
    for robot in site.robots.values():
        model = robot.perception.model_path
        if model is not None and not model.is_absolute():
            # frozen model: paths resolve once, at load
            robot.perception.__dict__["model_path"] = path.parent / model
    for name, robot in site.robots.items():
        if robot.role == "monitor" and robot.camera_to_base is None:
            raise UserError(
                str(path),
                f"line {line_of(node, ['robots', name])}",
                f"robots.{name}.camera_to_base: required for a monitor",
            )
    return site


def _check_files_exist(path: Path, node, settings: dict, loc: list[str]) -> None:
    """Every file the Zenoh settings name (passwords, dictionary, TLS) must be readable now,
    rather than failing inside Zenoh with a traceback once a session opens."""
    for key, value in settings.items():
        here = [*loc, str(key)]
        if isinstance(value, dict):
            _check_files_exist(path, node, value, here)
        elif isinstance(value, Path) and not value.is_file():
            line = line_of(node, here)
            what = "does not exist" if not value.exists() else "is not a file"
            raise UserError(str(path), f"line {line}" if line else "", f"{'.'.join(here)}: {value} {what}")
