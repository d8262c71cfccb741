"""The monitor's simulated hardware: a rendered RGB-D camera on a simulated base.

Perception is production code: frames go through the RealSense software device into
:class:`drivers.local.monitor.LocalMonitorDriver`'s detector and cuboid estimator. Only the
camera's pixels and the base's motion are simulated here.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from drivers.base_paths import Obstacle
from drivers.local.monitor import LocalMonitorDriver
from drivers.messages import Pose
from drivers.perception.cuboid_estimator import make_estimator
from drivers.perception.tabletop_detector import TabletopDetector
from sim_stubs.sim.base import SimBase
from sim_stubs.sim.camera import SimCamera, SimLabelDetector, camera_in_world, support_plane
from sim_stubs.sim.scene import ObjectState, Scene
from sim_stubs.sim.world_server import WorldClient

DETECTORS = ("labels", "tabletop")


class SimMonitor:
    """Simulated base and camera, and the production monitor driver over them.

    Args:
        name: robot name.
        world: client of the simulated world.
        scene: the scene (geometry, camera model).
        start: true start pose, global frame.
        camera_to_base: camera calibration T_cm (the site file's).
        detector: 'labels' (simulated detector reading the render's object ids) or
            'tabletop' (the class-agnostic production detector; labels every object 'object').
        cuboid_method: 'depth' or 'monocular' (production estimators).
        support_height_m: height of the table tops, metres (the support plane).
        time_scale: simulated seconds per wall second for the base.
        localisation_sigma_m: localisation error per axis, metres.
        seed: seeds the render noise and the localisation error.
        obstacles: the world's static obstacles (tables), global frame.
        footprint_radius_m: the base's footprint radius, metres.
    """

    def __init__(
        self,
        *,
        name: str,
        world: WorldClient,
        scene: Scene,
        start: Pose,
        camera_to_base: Pose,
        detector: str = "labels",
        cuboid_method: str = "depth",
        support_height_m: float = 0.25,
        time_scale: float = 10.0,
        localisation_sigma_m: float = 0.005,
        seed: int = 0,
        obstacles: Sequence[Obstacle] = (),
        footprint_radius_m: float = 0.0,
    ) -> None:
        if detector not in DETECTORS:
            raise ValueError(
                f"perception.detector '{detector}' cannot run in the simulation; expected one of "
                f"{', '.join(DETECTORS)}"
            )
        self.name, self.world, self.scene, self.camera_to_base = name, world, scene, camera_to_base
        self.base = SimBase(
            start=start,
            time_scale=time_scale,
            localisation_sigma_m=localisation_sigma_m,
            localisation_sigma_rad=localisation_sigma_m,
            seed=seed,
            on_true_pose=lambda p: world.report_pose(name, p),
            obstacles=obstacles,
            footprint_radius_m=footprint_radius_m,
        )
        self._drawn = {o.name for o in scene.objects}
        self.camera = SimCamera(scene, self._snapshot, noise=True, seed=seed)
        # The camera is fixed on the base and the floor is flat: the table plane is the same in
        # the camera frame at every pose.
        plane = support_plane(camera_in_world(start, camera_to_base), support_height_m)
        frame_id = f"{name}/camera"
        det = (
            SimLabelDetector(self.camera, frame_id=frame_id)
            if detector == "labels"
            else TabletopDetector(plane=plane)
        )
        self.detector_kind = detector
        self.driver = LocalMonitorDriver(
            name=name,
            base=self.base,
            camera=self.camera,
            detector=det,
            estimator=make_estimator(cuboid_method, plane=plane, frame_id=frame_id),
            camera_to_base=camera_to_base,
        )

    def _snapshot(self):
        snap = self.world.snapshot()
        # Held objects are not drawn: the gripper and robot bodies are not rendered either. Nor
        # are objects outside this monitor's scene: a world may hold several labs (cells) and give
        # each agent its own cell's scene (benchmarks/load_suite.py, sim-pairs).
        states = [
            ObjectState(name=o.name, x_m=o.x_m, y_m=o.y_m, z_m=o.z_m, yaw_rad=o.yaw_rad, held_by=o.held_by)
            for o in snap.objects
            if o.held_by is None and o.name in self._drawn
        ]
        return states, camera_in_world(self.base.true_pose(), self.camera_to_base), time.time()

    def close(self) -> None:
        self.driver.stop()
        self.camera.close()
