"""Ground truth from a scene (also what `spotter sim-world` serves), and the WorldClient
methods over it in the caller's process, without Zenoh (for experiments that tick leaves in one
process)."""

from __future__ import annotations

import time

from drivers.messages import Pose
from sim_stubs.sim.scene import Scene
from sim_stubs.sim.world import GripResult, SimObject, WorldSnapshot, WorldState
from sim_stubs.sim.world_server import GripRequest, ReleaseRequest


def build_world(scene: Scene) -> WorldState:
    """Ground truth from the scene: its objects at their initial poses (the world server serves
    the same state over Zenoh)."""
    objects = [
        SimObject(
            name=c.name,
            label=c.label,
            shape=c.shape,
            length_m=c.length_m,
            width_m=c.width_m,
            height_m=c.height_m,
            x_m=s.x_m,
            y_m=s.y_m,
            z_m=s.z_m,
            yaw_rad=s.yaw_rad,
            colour_bgr=c.colour_bgr,
        )
        for c, s in zip(scene.objects, scene.initial_states())
    ]
    return WorldState(objects, {})


class InProcessWorld:
    """The WorldClient methods over a WorldState in this process (no Zenoh).

    Also keeps the last grip request and result, so a trial can say why the fingers missed.
    """

    def __init__(self, state: WorldState) -> None:
        self.state = state
        self.last_grip: tuple[GripRequest, GripResult] | None = None

    def snapshot(self) -> WorldSnapshot:
        return self.state.snapshot(stamp_s=time.time())

    def report_pose(self, robot: str, pose: Pose) -> None:
        self.state.set_robot_pose(robot, pose)

    def grip(self, request: GripRequest) -> GripResult:
        result = self.state.grip(
            request.robot,
            tool_m=request.tool_m,
            closing_axis=request.closing_axis,
            opening_m=request.opening_m,
        )
        self.last_grip = (request, result)
        return result

    def release(self, request: ReleaseRequest) -> str | None:
        return self.state.release(request.robot, centre_m=request.centre_m, support_z_m=request.support_z_m)
