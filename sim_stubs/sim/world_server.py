"""Serve the simulated world over Zenoh to the agents' simulated hardware.

Keys (under the site's prefix; simulation only, never used by real robots)::

    <prefix>/sim/world/snapshot         queryable: WorldSnapshot (JSON)
    <prefix>/sim/world/robot/<r>/pose   put by r's agent: its true base Pose
    <prefix>/sim/world/grip             queryable: GripRequest -> GripResult
    <prefix>/sim/world/release          queryable: ReleaseRequest -> {"object": name | null}
"""

from __future__ import annotations

import json
import time

import zenoh
from pydantic import BaseModel

from drivers.messages import Pose
from sim_stubs.sim.world import GripResult, WorldSnapshot, WorldState


class GripRequest(BaseModel):
    robot: str
    tool_m: tuple[float, float, float]
    closing_axis: tuple[float, float, float]
    opening_m: float


class ReleaseRequest(BaseModel):
    robot: str
    centre_m: tuple[float, float, float]
    support_z_m: float | None = None


def world_keys(prefix: str) -> dict[str, str]:
    root = f"{prefix}/sim/world"
    return {
        "snapshot": f"{root}/snapshot",
        "pose": f"{root}/robot/*/pose",
        "grip": f"{root}/grip",
        "release": f"{root}/release",
        "root": root,
    }


class WorldServer:
    """Declares the world's queryables and pose subscriber on an open session."""

    def __init__(self, session: zenoh.Session, world: WorldState, *, prefix: str) -> None:
        self.world = world
        k = world_keys(prefix)
        self._entities = [
            session.declare_queryable(k["snapshot"], self._on_snapshot),
            session.declare_queryable(k["grip"], self._on_grip),
            session.declare_queryable(k["release"], self._on_release),
            session.declare_subscriber(k["pose"], self._on_pose),
            session.liveliness().declare_token(f"{k['root']}/alive"),
        ]

    def close(self) -> None:
        for e in self._entities:
            e.undeclare()

    def _on_snapshot(self, query: zenoh.Query) -> None:
        with query:
            query.reply(query.key_expr, self.world.snapshot(time.time()).model_dump_json())

    def _on_grip(self, query: zenoh.Query) -> None:
        with query:
            try:
                req = GripRequest.model_validate_json(query.payload.to_bytes())
            except ValueError as exc:
                query.reply_err(json.dumps({"error": str(exc)}))
                return
            result = self.world.grip(
                req.robot, tool_m=req.tool_m, closing_axis=req.closing_axis, opening_m=req.opening_m
            )
            query.reply(query.key_expr, result.model_dump_json())

    def _on_release(self, query: zenoh.Query) -> None:
        with query:
            try:
                req = ReleaseRequest.model_validate_json(query.payload.to_bytes())
            except ValueError as exc:
                query.reply_err(json.dumps({"error": str(exc)}))
                return
            query.reply(
                query.key_expr,
                json.dumps(
                    {
                        "object": self.world.release(
                            req.robot, centre_m=req.centre_m, support_z_m=req.support_z_m
                        )
                    }
                ),
            )

    def _on_pose(self, sample: zenoh.Sample) -> None:
        robot = str(sample.key_expr).split("/")[-2]
        try:
            self.world.set_robot_pose(robot, Pose.model_validate_json(sample.payload.to_bytes()))
        except ValueError:
            pass


class WorldClient:
    """The agents' side: read the world, report true poses, grip and release."""

    def __init__(self, session: zenoh.Session, *, prefix: str, timeout_s: float = 2.0) -> None:
        self.session, self.timeout_s = session, timeout_s
        self.keys = world_keys(prefix)
        self._publishers: dict[str, zenoh.Publisher] = {}

    def snapshot(self) -> WorldSnapshot:
        return WorldSnapshot.model_validate_json(self._ask(self.keys["snapshot"], None))

    def report_pose(self, robot: str, pose: Pose) -> None:
        if robot not in self._publishers:
            self._publishers[robot] = self.session.declare_publisher(self.keys["pose"].replace("*", robot))
        self._publishers[robot].put(pose.model_dump_json())

    def grip(self, request: GripRequest) -> GripResult:
        return GripResult.model_validate_json(self._ask(self.keys["grip"], request.model_dump_json()))

    def release(self, request: ReleaseRequest) -> str | None:
        return json.loads(self._ask(self.keys["release"], request.model_dump_json()))["object"]

    def _ask(self, key: str, payload: str | None) -> bytes:
        for reply in self.session.get(key, payload=payload, timeout=self.timeout_s):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
            raise RuntimeError(f"simulated world refused {key}: {reply.err.payload.to_bytes().decode()}")
        raise TimeoutError(
            f"simulated world did not answer {key} within {self.timeout_s:g} s (is `spotter sim` running?)"
        )
