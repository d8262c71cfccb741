"""Process mains of `spotter agent` and `spotter sim-world`: serve until SIGTERM or Ctrl-C."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from contextlib import ExitStack
from pathlib import Path

import zenoh

from drivers.zenoh_agent import RobotAgent
from drivers.zenoh_config import client_config
from orchestrator.errors import UserError
from orchestrator.site import Site, load_site


def _until_signalled() -> threading.Event:
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    return done


def _scene(path: Path):
    from sim_stubs.scene import SceneError, load_scene

    try:
        return load_scene(path)
    except SceneError as exc:
        raise UserError(exc.path, exc.key, exc.message) from None


def serve_world(args: argparse.Namespace) -> int:
    """The simulated world: ground truth served over Zenoh to the agents' simulated hardware."""
    from sim_stubs.sim_world import SimObject, WorldState
    from sim_stubs.world_server import WorldServer

    site, scene = load_site(args.site), _scene(args.scene)
    objects = [
        SimObject(name=c.name, label=c.label, shape=c.shape, length_m=c.length_m, width_m=c.width_m, height_m=c.height_m,
                  x_m=s.x_m, y_m=s.y_m, z_m=s.z_m, yaw_rad=s.yaw_rad, colour_bgr=c.colour_bgr)
        for c, s in zip(scene.objects, scene.initial_states())
    ]
    done = _until_signalled()
    with zenoh.open(client_config(site.zenoh)) as session:
        server = WorldServer(session, WorldState(objects, {}), prefix=site.zenoh.prefix)
        print(f"spotter sim-world: serving scene {scene.name} ({len(objects)} objects, seed {args.seed})", flush=True)
        done.wait()
        server.close()
    return 0


def serve_agents(args: argparse.Namespace) -> int:
    """Robot agents for the named robots, over stub, simulated or (later) hardware drivers."""
    site = load_site(args.site)
    for name in args.robots:
        if name not in site.robots:
            raise UserError(str(args.site), "robots", f"no robot '{name}' (robots: {', '.join(sorted(site.robots))})")
    if not (args.stub or args.sim):
        raise UserError("--stub/--sim", "", "hardware local drivers are not wired to the agent yet; use --stub or --sim")
    z = site.zenoh
    creds = z.auth.robots.get(args.robots[0]) if z.auth else None
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s %(message)s")
    done = _until_signalled()
    with zenoh.open(client_config(z, creds)) as session, ExitStack() as cleanup:
        drivers = _stub_drivers(site, args) if args.stub else _sim_drivers(site, args, session, cleanup)
        agents = [
            RobotAgent(session, prefix=z.prefix, name=n, role=site.robots[n].role, driver=drivers[n], state_rate_hz=z.state_rate_hz)
            for n in args.robots
        ]
        for agent in agents:
            agent.start()
            cleanup.callback(agent.close)
        world = "stub world" if args.stub else f"simulation of {args.scene.name}"
        print(f"spotter agent: serving {', '.join(args.robots)} ({world}, seed {args.seed}) via {z.router}", flush=True)
        done.wait()
    return 0


def _stub_drivers(site: Site, args: argparse.Namespace) -> dict[str, object]:
    from sim_stubs.stub_world import StubDelays, StubWorld, paper_lab_scenario

    world = StubWorld(paper_lab_scenario(seed=args.seed, delays=StubDelays(move=args.stub_move_polls)))
    local = {"monitor": world.monitor, "manipulator": world.manipulator}
    return {n: local[site.robots[n].role] for n in args.robots}


def _sim_drivers(site: Site, args: argparse.Namespace, session: zenoh.Session, cleanup: ExitStack) -> dict[str, object]:
    from drivers.messages import Pose
    from sim_stubs.sim_manipulator import SimManipulator
    from sim_stubs.sim_monitor import SimMonitor
    from sim_stubs.world_server import WorldClient

    scene = _scene(args.scene)
    world = WorldClient(session, prefix=site.zenoh.prefix)
    drivers: dict[str, object] = {}
    for name in args.robots:
        robot = site.robots[name]
        start = scene.robots.get(name) or robot.start_pose
        if start is None:
            raise UserError(str(args.scene), f"robots.{name}", "no start pose for this robot in the scene or the site")
        start_pose = Pose(frame_id=site.frame_id, x_m=start.x_m, y_m=start.y_m, yaw_rad=start.yaw_rad)
        if robot.role == "monitor":
            p = robot.perception
            sim = SimMonitor(name=name, world=world, scene=scene, start=start_pose, camera_to_base=robot.camera_to_base.to_pose(f"{name}/base"),
                             detector=p.detector, cuboid_method=p.cuboid_method, time_scale=args.time_scale, seed=args.seed)
        else:
            mount = robot.arm.mount.to_pose(f"{name}/base") if robot.arm else Pose(frame_id=f"{name}/base")
            sim = SimManipulator(name=name, world=world, start=start_pose, arm_mount=mount, time_scale=args.time_scale,
                                 max_opening_m=robot.gripper_max_opening_m or 0.09)
        cleanup.callback(sim.close)
        drivers[name] = sim.driver
    return drivers
