"""Wire messages: every value that crosses a robot boundary.

All lengths are metres, all angles radians, all times seconds (POSIX epoch unless a
field says otherwise). Conversion to other units happens at the edges (display,
hardware links), never in these models.
"""

from __future__ import annotations

import enum
import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class Message(BaseModel):
    """Base of all wire messages: immutable, unknown fields rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class Vector3(Message):
    """A point or displacement in a named frame."""

    frame_id: str = Field(description="Frame the coordinates are expressed in, e.g. 'map', 'monitor/camera'.")
    x_m: float = Field(description="x in metres.")
    y_m: float = Field(description="y in metres.")
    z_m: float = Field(0.0, description="z in metres.")

    def as_array(self) -> np.ndarray:
        """Return the coordinates as a float array of shape (3,), metres."""
        return np.array([self.x_m, self.y_m, self.z_m], dtype=float)


class Pose(Message):
    """A rigid pose of a child frame in a parent frame (roll-pitch-yaw, XYZ fixed axes)."""

    frame_id: str = Field(description="Parent frame the pose is expressed in.")
    x_m: float = Field(0.0, description="Translation x in metres.")
    y_m: float = Field(0.0, description="Translation y in metres.")
    z_m: float = Field(0.0, description="Translation z in metres.")
    roll_rad: float = Field(0.0, description="Rotation about the parent x axis, radians.")
    pitch_rad: float = Field(0.0, description="Rotation about the parent y axis, radians.")
    yaw_rad: float = Field(0.0, description="Rotation about the parent z axis, radians.")

    @property
    def position(self) -> Vector3:
        """The translation as a point in the parent frame."""
        return Vector3(frame_id=self.frame_id, x_m=self.x_m, y_m=self.y_m, z_m=self.z_m)


class BoundingBox2D(Message):
    """An axis-aligned image box in pixels of the colour image."""

    x1_px: float
    y1_px: float
    x2_px: float
    y2_px: float

    @model_validator(mode="after")
    def _ordered(self) -> BoundingBox2D:
        if self.x2_px < self.x1_px or self.y2_px < self.y1_px:
            raise ValueError("expected x1_px <= x2_px and y1_px <= y2_px")
        return self


class Detection(Message):
    """One detected object."""

    label: str = Field(description="Class name, e.g. 'bottle'.")
    score: float = Field(ge=0.0, le=1.0, description="Detector confidence, 0..1.")
    box: BoundingBox2D | None = Field(None, description="Image box, when the detector works on images.")
    centre: Vector3 = Field(description="Object centre, metres, in the frame named by centre.frame_id.")
    stamp_s: float = Field(0.0, description="Capture time of the frame, seconds.")


class CuboidEstimate(Message):
    """A cuboid fitted to one object: centre, dimensions and yaw about the support normal.

    Dimensions are in canonical order: ``length_m >= width_m`` are the horizontal edges,
    ``height_m`` is vertical. ``yaw_rad`` is the direction of the length edge about the
    frame's vertical axis.
    """

    label: str
    centre: Vector3 = Field(description="Cuboid centre, metres.")
    yaw_rad: float = Field(description="Heading of the length edge about the frame's vertical axis, radians.")
    length_m: float = Field(gt=0.0, description="Longer horizontal edge, metres.")
    width_m: float = Field(gt=0.0, description="Shorter horizontal edge, metres.")
    height_m: float = Field(gt=0.0, description="Vertical edge, metres.")
    stamp_s: float = Field(0.0, description="Time of the estimate, seconds.")
    centre_sd_m: float = Field(
        0.0, ge=0.0, description="Spread of the horizontal centre per axis (one standard deviation), metres."
    )
    width_sd_m: float = Field(0.0, ge=0.0, description="Spread of width_m (one standard deviation), metres.")

    @model_validator(mode="after")
    def _canonical(self) -> CuboidEstimate:
        if self.width_m > self.length_m + 1e-12:
            raise ValueError("expected length_m >= width_m (canonical order)")
        return self

    @property
    def frame_id(self) -> str:
        """Frame of the centre."""
        return self.centre.frame_id


class ShapeSampleBatch(Message):
    """Repeated shape estimates of one object from one viewpoint.

    ``samples_m`` rows are (L1, L2, L3) = (length, width, height) in metres as the
    estimator produced them; ``yaws_rad`` and ``centres_m`` are per-sample.
    """

    label: str
    frame_id: str = Field(description="Frame of the centres and yaws (usually the camera frame).")
    samples_m: list[tuple[float, float, float]] = Field(description="Per-frame (L1, L2, L3), metres.")
    yaws_rad: list[float] = Field(description="Per-frame yaw of the L1 edge, radians.")
    centres_m: list[tuple[float, float, float]] = Field(description="Per-frame centre (x, y, z), metres.")
    stamps_s: list[float] = Field(description="Per-frame capture times, seconds.")
    observer_pose: Pose = Field(
        description="Pose of the observing robot's base in the global frame at capture."
    )

    @model_validator(mode="after")
    def _lengths_match(self) -> ShapeSampleBatch:
        n = len(self.samples_m)
        for name in ("yaws_rad", "centres_m", "stamps_s"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"{name} has {len(getattr(self, name))} entries, expected {n} (one per sample)"
                )
        return self

    def array_m(self) -> np.ndarray:
        """Samples as an (n, 3) array, metres."""
        return np.asarray(self.samples_m, dtype=float).reshape(-1, 3)


class ObservedObject(Message):
    """An object seen near a placement spot, in the global frame."""

    label: str
    position: Vector3


class SpotObservation(Message):
    """What the monitor saw around one placement spot."""

    spot: str
    centre: Vector3 = Field(description="Spot centre, global frame, metres.")
    objects: list[ObservedObject] = Field(default_factory=list)
    stamp_s: float = 0.0


class GraspCommand(Message):
    """A grasp for the manipulator, expressed in its base frame at the time of the command."""

    object_centre: Vector3 = Field(description="Object centre in the manipulator base frame, metres.")
    approach_yaw_rad: float = Field(
        description="Heading of the approach direction in the base frame, radians."
    )
    closing_width_m: float = Field(gt=0.0, description="Object extent across the fingers, metres.")
    object_height_m: float = Field(gt=0.0, description="Object height, metres.")


class PlaceCommand(Message):
    """Put the held object down at a point given in the manipulator base frame."""

    target: Vector3 = Field(
        description="Where the object's base centre goes, manipulator base frame, metres."
    )


class CommandState(str, enum.Enum):
    """Lifecycle of a long-running command."""

    PENDING = "PENDING"
    RUNNING = "RUNNING"
    SUCCEEDED = "SUCCEEDED"
    FAILED = "FAILED"
    CANCELLED = "CANCELLED"

    @property
    def done(self) -> bool:
        """True for the terminal states."""
        return self in (CommandState.SUCCEEDED, CommandState.FAILED, CommandState.CANCELLED)


class CommandResult(Message):
    """Outcome of a command; ``reason`` says why when it did not succeed."""

    state: CommandState
    reason: str = ""
    value: object = Field(None, description="The command's product (a message), when it has one.")

    @field_validator("reason")
    @classmethod
    def _strip(cls, v: str) -> str:
        return v.strip()

    @property
    def ok(self) -> bool:
        """True when the command succeeded."""
        return self.state is CommandState.SUCCEEDED


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class ObjectObservation(Message):
    """What the monitor shares about an object: a camera-frame cuboid and the frames to place it.

    With T_cm = ``camera_to_base`` and T_mG = ``observer_pose``, the object's centre in the
    global frame is T_mG · T_cm · centre.
    """

    cuboid: CuboidEstimate = Field(description="Cuboid in the monitor's camera frame.")
    observer_pose: Pose = Field(
        description="Monitor base pose in the global frame when the samples were taken."
    )
    camera_to_base: Pose = Field(description="Static camera pose in the monitor base frame (T_cm).")
    n_samples: int = Field(ge=1, description="Shape samples the cuboid summarises.")
