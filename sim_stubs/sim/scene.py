"""Scene files (``sim_stubs/scenes/*.yaml``): what the simulated world contains.

Tables, objects, the simulated RGB-D camera and the robots' start poses, in the global frame
(``map``, z up, floor at z = 0). Metres and radians throughout; pixels are ``*_px``. Validated
with pydantic; errors name the file, the key path and its line (like ``orchestrator.site``,
which this module does not import).

Object poses in the file are static placements; what moves during a run (objects carried by
the manipulator) lives in :class:`ObjectState`, one per object, which the world mutates.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from drivers.camera_types import CameraIntrinsics


class SceneError(ValueError):
    """A mistake in a scene file, printed as one line.

    Args:
        path: The scene file.
        key: Key path in it, e.g. ``objects.cup.shape`` ('' for the whole file).
        message: What was wrong and what was expected (may end with the line number).
    """

    def __init__(self, path: str, key: str, message: str) -> None:
        self.path, self.key, self.message = str(path), key, message
        super().__init__(str(self))

    def __str__(self) -> str:
        place = f"{self.path}: {self.key}" if self.key else self.path
        return f"{place}: {self.message}"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


BGR = tuple[int, int, int]


class TableConfig(_Strict):
    """A table as a solid block from the floor to its top: centre, footprint, top height, yaw."""

    name: str
    x_m: float
    y_m: float
    length_m: float = Field(gt=0.0, description="Footprint along the table's own x, metres.")
    width_m: float = Field(gt=0.0, description="Footprint along the table's own y, metres.")
    height_m: float = Field(gt=0.0, description="Height of the top above the floor, metres.")
    yaw_rad: float = 0.0
    colour_bgr: BGR = (70, 100, 140)

    def contains(self, x_m: float, y_m: float) -> bool:
        """True when the floor point (x, y) lies under the table top."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx, dy = x_m - self.x_m, y_m - self.y_m
        return abs(c * dx + s * dy) <= self.length_m / 2 and abs(-s * dx + c * dy) <= self.width_m / 2


class ObjectConfig(_Strict):
    """A rigid object standing upright on a table or the floor.

    ``x_m, y_m`` is the centre of its footprint; cylinders have diameter ``length_m`` (which must
    equal ``width_m``). ``on`` is ``floor``, ``table`` (the table under (x, y)) or a table name.
    """

    name: str
    label: str
    shape: Literal["box", "cylinder"]
    length_m: float = Field(gt=0.0)
    width_m: float = Field(gt=0.0)
    height_m: float = Field(gt=0.0)
    x_m: float
    y_m: float
    yaw_rad: float = 0.0
    on: str = "table"
    colour_bgr: BGR = (60, 140, 220)

    @model_validator(mode="after")
    def _round_cylinder(self) -> ObjectConfig:
        if self.shape == "cylinder" and not math.isclose(self.length_m, self.width_m, abs_tol=1e-9):
            raise ValueError(
                f"cylinder {self.name!r}: length_m and width_m are the diameter and must be equal"
            )
        return self


class CameraConfig(_Strict):
    """The simulated RGB-D camera: colour intrinsics (depth is aligned to them) and the depth
    sensor model. Defaults are a D435 at 848x480."""

    width_px: int = Field(848, gt=0)
    height_px: int = Field(480, gt=0)
    fx_px: float = Field(447.0, gt=0.0)
    fy_px: float = Field(447.0, gt=0.0)
    cx_px: float = 424.0
    cy_px: float = 240.0
    fps: int = Field(30, gt=0)
    subpixel_px: float = Field(0.08, ge=0.0, description="Stereo matching error, pixels (Intel: 0.08).")
    baseline_m: float = Field(0.05, gt=0.0, description="Stereo baseline, metres.")
    depth_unit_m: float = Field(0.001, gt=0.0, description="Depth quantisation step (z16 unit), metres.")
    grazing_hole_rad: float = Field(
        math.radians(82.0),
        gt=0.0,
        le=math.pi / 2,
        description="Incidence angle from the surface normal beyond which depth is missing.",
    )
    edge_dropout_prob: float = Field(
        0.3, ge=0.0, le=1.0, description="Share of depth-edge pixels without depth."
    )
    flying_pixel_prob: float = Field(
        0.2, ge=0.0, le=1.0, description="Share of depth-edge pixels smeared towards the background."
    )
    min_range_m: float = Field(0.2, ge=0.0, description="Nearer returns are missing, metres.")
    max_range_m: float = Field(10.0, gt=0.0, description="Farther returns are missing, metres.")
    depth_to_colour_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0),
        description="Colour sensor origin seen from the depth sensor, metres; non-zero renders depth twice.",
    )

    @model_validator(mode="after")
    def _edge_probs(self) -> CameraConfig:
        if self.edge_dropout_prob + self.flying_pixel_prob > 1.0:
            raise ValueError("edge_dropout_prob + flying_pixel_prob must not exceed 1")
        return self

    def intrinsics(self) -> CameraIntrinsics:
        """The colour (and aligned depth) intrinsics, pixels."""
        return CameraIntrinsics(self.fx_px, self.fy_px, self.cx_px, self.cy_px, self.width_px, self.height_px)


class RobotStart(_Strict):
    """A robot base's start pose on the floor, global frame."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0


@dataclasses.dataclass
class ObjectState:
    """Where one object is now: centre in the global frame and yaw about z, metres/radians.

    Mutable on purpose: the world moves it while ``held_by`` names the robot carrying it.
    """

    name: str
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float = 0.0
    held_by: str | None = None

    def centre_m(self) -> np.ndarray:
        """Centre (x, y, z), metres."""
        return np.array([self.x_m, self.y_m, self.z_m], dtype=float)


class Scene(_Strict):
    """One simulated world."""

    name: str
    frame_id: str = "map"
    tables: list[TableConfig] = Field(default_factory=list)
    objects: list[ObjectConfig] = Field(default_factory=list)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    robots: dict[str, RobotStart] = Field(default_factory=dict)
    floor_colour_bgr: BGR = (95, 95, 95)
    background_colour_bgr: BGR = (170, 175, 180)
    seed: int = 0

    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        for kind, items in (("tables", self.tables), ("objects", self.objects)):
            names = [i.name for i in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{kind}: names must be unique, repeated {dup}")
        for obj in self.objects:
            self.support_height_m(obj)  # raises for an unknown or missing support
        return self

    def support_height_m(self, obj: ObjectConfig) -> float:
        """Height of the surface ``obj`` stands on, metres.

        Raises:
            ValueError: ``on`` names no table, or no table lies under the object.
        """
        if obj.on == "floor":
            return 0.0
        if obj.on == "table":
            under = [t for t in self.tables if t.contains(obj.x_m, obj.y_m)]
            if not under:
                raise ValueError(
                    f"object {obj.name!r}: on: table, but no table lies under ({obj.x_m}, {obj.y_m})"
                )
            return max(t.height_m for t in under)
        for t in self.tables:
            if t.name == obj.on:
                return t.height_m
        raise ValueError(
            f"object {obj.name!r}: on: {obj.on!r} is neither 'floor', 'table' nor a table name {[t.name for t in self.tables]}"
        )

    def object_index(self, name: str) -> int:
        """Index of the object called ``name`` (its value in rendered id images)."""
        for k, o in enumerate(self.objects):
            if o.name == name:
                return k
        raise KeyError(f"scene {self.name!r}: no object {name!r}")

    def object_centre_m(self, name: str) -> np.ndarray:
        """Centre (x, y, z) in the global frame of object ``name`` as placed in the file, metres."""
        obj = self.objects[self.object_index(name)]
        return np.array([obj.x_m, obj.y_m, self.support_height_m(obj) + obj.height_m / 2])

    def initial_states(self) -> list[ObjectState]:
        """One :class:`ObjectState` per object, in file order, none held."""
        return [
            ObjectState(o.name, o.x_m, o.y_m, float(self.object_centre_m(o.name)[2]), o.yaw_rad)
            for o in self.objects
        ]


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file.

    Raises:
        SceneError: unreadable file, YAML syntax, or a failing value; names the key and line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SceneError(str(path), "", f"cannot read scene file: {exc.strerror}") from None
    try:
        node = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark else ""
        raise SceneError(str(path), "", f"YAML syntax error: {getattr(exc, 'problem', exc)}{where}") from None
    if not isinstance(data, dict):
        raise SceneError(str(path), "", "expected a mapping with keys name, tables, objects, camera, robots")
    for obj in data.get("objects") or []:
        # YAML 1.1 reads a bare ``on`` key as the boolean True.
        if isinstance(obj, dict) and True in obj and "on" not in obj:
            obj["on"] = obj.pop(True)
    try:
        return Scene.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = list(err["loc"])
        line = _line_of(node, loc)
        where = f" (line {line})" if line else ""
        msg = err["msg"].removeprefix("Value error, ")
        raise SceneError(str(path), _key_name(data, loc), f"{msg}{where}") from None


def _key_name(data: dict, loc: list) -> str:
    """Dotted key path with list indices replaced by the item's name, e.g. objects.cup.shape."""
    parts, node = [], data
    for p in loc:
        if isinstance(p, int) and isinstance(node, list) and p < len(node):
            node = node[p]
            name = node.get("name") if isinstance(node, dict) else None
            parts.append(str(name) if name else f"[{p}]")
        else:
            parts.append(str(p))
            node = node.get(p) if isinstance(node, dict) else None
    return ".".join(parts)


def _line_of(node: yaml.Node | None, loc: list) -> int | None:
    """1-based line of the deepest node along ``loc`` that exists in the YAML."""
    line = None
    for key in loc:
        if isinstance(node, yaml.SequenceNode) and isinstance(key, int) and key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.value == str(key):
                    line, node = k.start_mark.line + 1, v
                    break
            else:
                break
        else:
            break
    return line
