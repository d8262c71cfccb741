"""Process mains of `spotter router`, `spotter agent` and `spotter sim-world`: serve until
SIGINT, SIGTERM or SIGHUP (or, when started by another Spotter process, until that parent dies).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import threading
from contextlib import ExitStack
from pathlib import Path

import zenoh

from drivers.amir740_kinematics import GRIPPER_MAX_OPENING_M
from drivers.zenoh.agent import AlreadyServed, RobotAgent, check_unserved
from drivers.zenoh.config import Credentials, ZenohSettings, open_client, router_config
from orchestrator.errors import UserError
from orchestrator.site import Site, load_site

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PARENT_ENV = "SPOTTER_PARENT_PID"  # set by sim_launch: its children exit when it dies


def _until_signalled() -> threading.Event:
    """An event set by any stop signal, or when the Spotter process that started us is gone.

    Watching the parent is what leaves no orphans after a SIGKILL of `spotter run --sim`: the
    children cannot be told, so they notice they were re-parented.
    """
    done = threading.Event()
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: done.set())
    parent = os.environ.get(PARENT_ENV)
    if parent and parent.isdigit():

        def watch() -> None:
            while not done.wait(0.2):
                if os.getppid() != int(parent):
                    print("spotter: the process that started me is gone: stopping", flush=True)
                    done.set()

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return done


def _open(
    z: ZenohSettings, creds: Credentials | None, done: threading.Event, who: str
) -> zenoh.Session | None:
    """A client session of the router, waiting for it as long as needed but never deaf to signals."""
    return open_client(
        z,
        creds,
        interrupted=done.is_set,
        on_wait=lambda: print(f"{who}: waiting for the Zenoh router at {z.router}", flush=True),
    )


def serve_router(args: argparse.Namespace) -> int:
    """The site's standing Zenoh router: agents, orchestrators and viewers connect to it."""
    site = load_site(args.site)
    z = site.zenoh
    done = _until_signalled()
    try:
        session = zenoh.open(router_config(z))
    except zenoh.ZError as exc:
        raise UserError(str(args.site), "zenoh.router", f"cannot listen on {z.router}: {exc}") from None
    with session:
        access = "access control on" if z.access_control else "no access control"
        print(
            f"spotter router: serving site {site.name} on {z.router} (prefix {z.prefix}, {access})",
            flush=True,
        )
        done.wait()
    print("spotter router: stopped", flush=True)
    return 0


def _scene(path: Path):
    from sim_stubs.sim.scene import load_scene

    return load_scene(path)  # raises UserError


def serve_world(args: argparse.Namespace) -> int:
    """The simulated world: ground truth served over Zenoh to the agents' simulated hardware."""
    from sim_stubs.sim.inprocess_world import build_world
    from sim_stubs.sim.world_server import WorldServer

    site, scene = load_site(args.site), _scene(args.scene)
    world = build_world(scene)
    done = _until_signalled()
    z = site.zenoh
    if z.auth is not None and z.auth.world is None:
        raise UserError(
            str(args.site), "zenoh.auth.world", "the simulated world needs its own user on a site with auth"
        )
    session = _open(z, z.auth.world if z.auth else None, done, "spotter sim-world")
    if session is None:
        return 0
    with session:
        server = WorldServer(session, world, prefix=site.zenoh.prefix)
        print(
            f"spotter sim-world: serving scene {scene.name} ({len(scene.objects)} objects, seed {args.seed})",
            flush=True,
        )
        done.wait()
        server.close()
    return 0


def serve_agents(args: argparse.Namespace) -> int:
    """Robot agents for the named robots, over stub, simulated or hardware drivers."""
    site = load_site(args.site)
    for name in args.robots:
        if name not in site.robots:
            raise UserError(
                str(args.site), "robots", f"no robot '{name}' (robots: {', '.join(sorted(site.robots))})"
            )
    z = site.zenoh
    if z.auth is not None:
        for name in args.robots:
            if name not in z.auth.robots:
                raise UserError(
                    str(args.site), f"zenoh.auth.robots.{name}", "no credentials for this robot's agent"
                )
    faults = _faults(args)
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s %(message)s")
    done = _until_signalled()
    with ExitStack() as cleanup:
        # Hardware and stubs are set up before the session, so their errors show at once
        # rather than after the router appears; the simulation needs the session first.
        drivers = (
            _stub_drivers(site, args)
            if args.stub
            else None
            if args.sim
            else _hardware_drivers(site, args, cleanup)
        )
        # One session per robot, each with that robot's credentials: access control then
        # confines every robot to its own key space even when one process serves several.
        sessions: dict[str, zenoh.Session] = {}
        for n in args.robots:
            session = _open(z, z.auth.robots[n] if z.auth else None, done, "spotter agent")
            if session is None:
                return 0
            sessions[n] = cleanup.enter_context(session)
            try:
                check_unserved(sessions[n], z.prefix, n)
            except AlreadyServed as exc:
                raise UserError(str(args.site), f"robots.{n}", str(exc)) from None
        if drivers is None:
            drivers = _sim_drivers(site, args, sessions, cleanup)
        agents = [
            RobotAgent(
                sessions[n],
                prefix=z.prefix,
                name=n,
                role=site.robots[n].role,
                driver=drivers[n],
                state_rate_hz=z.state_rate_hz,
                faults=faults,
            )
            for n in args.robots
        ]
        for agent in agents:
            agent.start()
            cleanup.callback(agent.close)
        world = "stub world" if args.stub else f"simulation of {args.scene.name}" if args.sim else "hardware"
        print(
            f"spotter agent: serving {', '.join(args.robots)} ({world}, seed {args.seed}) via {z.router}",
            flush=True,
        )
        done.wait()
        print("spotter agent: stopping (goals cancelled, robots stopped)", flush=True)
    print("spotter agent: stopped", flush=True)
    return 0


def _faults(args: argparse.Namespace) -> dict[str, float]:
    """--fault-drop CMD / --fault-delay CMD=SECONDS: the fault suite's injected reply faults."""
    from drivers.zenoh.wire import COMMANDS

    faults: dict[str, float] = {c: math.inf for c in getattr(args, "fault_drop", None) or []}
    for item in getattr(args, "fault_delay", None) or []:
        command, _, seconds = item.partition("=")
        try:
            faults[command] = float(seconds)
        except ValueError:
            raise UserError("--fault-delay", item, "expected COMMAND=SECONDS") from None
    for command, value in faults.items():
        if command not in COMMANDS or not value >= 0:
            raise UserError(
                "--fault", command, f"expected a command ({', '.join(COMMANDS)}) and seconds >= 0"
            )
    return faults


def _stub_scenario(name: str, **kwargs):
    """The paper's lab, or a variant for the fault suite."""
    from sim_stubs.stub.world import StubObject, paper_lab_scenario

    scenario = paper_lab_scenario(**kwargs)
    if name == "both_spots_occupied":  # a cup on spot B as well (A already holds a bottle)
        scenario.objects = [*scenario.objects, StubObject("cup", 1.2, 0.8, 0.295, 0.08, 0.08, 0.09)]
    elif name == "target_absent":  # no bottle anywhere
        scenario.objects = [o for o in scenario.objects if o.label != "bottle"]
    elif name == "low_d":  # every view ten times worse than the paper's: none reaches 1e6 cm^-6
        scenario.d_profile = {angle: d / 10 for angle, d in scenario.d_profile.items()}
    elif name == "frozen_frames":  # the camera stream stops: one frame's estimate repeated
        scenario.frozen_frames = True
    elif name == "object_moved":  # bumped 15 cm along x after the sweep, as the grasp arrives
        scenario.moved_at_grasp_m = (0.15, 0.0)
    return scenario


def _stub_drivers(site: Site, args: argparse.Namespace) -> dict[str, object]:
    from sim_stubs.stub.world import StubDelays, StubWorld

    world = StubWorld(
        _stub_scenario(
            getattr(args, "stub_scenario", "paper_lab"),
            seed=args.seed,
            delays=StubDelays(
                move=args.stub_move_polls, grasp=args.stub_grasp_polls, place=args.stub_grasp_polls
            ),
        )
    )
    local = {"monitor": world.monitor, "manipulator": world.manipulator}
    return {n: local[site.robots[n].role] for n in args.robots}


def _sim_drivers(
    site: Site, args: argparse.Namespace, sessions: dict[str, zenoh.Session], cleanup: ExitStack
) -> dict[str, object]:
    from drivers.messages import Pose
    from sim_stubs.sim.manipulator import SimManipulator
    from sim_stubs.sim.monitor import SimMonitor
    from sim_stubs.sim.world_server import WorldClient

    scene = _scene(args.scene)
    drivers: dict[str, object] = {}
    for name in args.robots:
        world = WorldClient(sessions[name], prefix=site.zenoh.prefix)
        robot = site.robots[name]
        start = scene.robots.get(name) or robot.start_pose
        if start is None:
            raise UserError(
                str(args.scene), f"robots.{name}", "no start pose for this robot in the scene or the site"
            )
        start_pose = Pose(frame_id=site.frame_id, x_m=start.x_m, y_m=start.y_m, yaw_rad=start.yaw_rad)
        if robot.role == "monitor":
            p = robot.perception
            sim = SimMonitor(
                name=name,
                world=world,
                scene=scene,
                start=start_pose,
                camera_to_base=robot.camera_to_base.to_pose(f"{name}/base"),
                detector=p.detector,
                cuboid_method=p.cuboid_method,
                time_scale=args.time_scale,
                seed=args.seed,
            )
        else:
            mount = robot.arm.mount.to_pose(f"{name}/base") if robot.arm else Pose(frame_id=f"{name}/base")
            sim = SimManipulator(
                name=name,
                world=world,
                start=start_pose,
                arm_mount=mount,
                time_scale=args.time_scale,
                max_opening_m=robot.gripper_max_opening_m or GRIPPER_MAX_OPENING_M,
            )
        cleanup.callback(sim.close)
        drivers[name] = sim.driver
    return drivers


def _hardware_drivers(site: Site, args: argparse.Namespace, cleanup: ExitStack) -> dict[str, object]:
    """Production drivers over the serial links and the RealSense camera named in the site file."""
    from drivers.hardware import base_link as bl
    from drivers.hardware.arm_link import RosserialArmLink
    from drivers.local.base_motion import LinkBaseMotion
    from drivers.local.manipulator import LocalManipulatorDriver
    from drivers.messages import Pose

    drivers: dict[str, object] = {}
    for name in args.robots:
        robot = site.robots[name]
        hw = robot.hardware
        where = f"robots.{name}.hardware"
        if hw is None or hw.base_port is None:
            raise UserError(
                str(args.site),
                where,
                "base_port is needed to drive the robot (or run the agent with --stub or --sim)",
            )
        if robot.start_pose is None:
            raise UserError(
                str(args.site),
                f"robots.{name}.start_pose",
                "needed: the base's global pose when the agent starts",
            )
        start = Pose(
            frame_id=site.frame_id,
            x_m=robot.start_pose.x_m,
            y_m=robot.start_pose.y_m,
            yaw_rad=robot.start_pose.yaw_rad,
        )
        base_link = bl.SerialBaseLink(hw.base_port, baudrate=hw.baudrate)
        try:
            base_link.connect(timeout_s=5.0)
        except (bl.BaseLinkError, OSError) as exc:
            raise UserError(
                str(args.site),
                f"{where}.base_port",
                f"cannot open the base controller at {hw.base_port}: {exc}",
            ) from None
        cleanup.callback(base_link.close)
        base = LinkBaseMotion(link=base_link, start_pose=start)
        if robot.role == "manipulator":
            if hw.arm_port is None:
                raise UserError(
                    str(args.site), f"{where}.arm_port", "a manipulator needs the arm's serial device"
                )
            arm = RosserialArmLink(hw.arm_port, baudrate=hw.baudrate)
            try:
                arm.connect(timeout_s=5.0)
            except Exception as exc:  # noqa: BLE001 - any link failure is a setup problem to report
                raise UserError(
                    str(args.site),
                    f"{where}.arm_port",
                    f"cannot reach the arm firmware at {hw.arm_port}: {exc}",
                ) from None
            cleanup.callback(arm.close)
            mount = robot.arm.mount.to_pose(f"{name}/base") if robot.arm else Pose(frame_id=f"{name}/base")
            driver = LocalManipulatorDriver(
                name=name,
                base=base,
                arm=arm,
                arm_mount=mount,
                max_opening_m=robot.gripper_max_opening_m or GRIPPER_MAX_OPENING_M,
            )
            cleanup.callback(driver.close)
        else:
            driver = _hardware_monitor(site, str(args.site), name, base, cleanup)
        drivers[name] = driver
    return drivers


def _hardware_monitor(site: Site, site_path: str, name: str, base, cleanup: ExitStack):
    """A monitor over a RealSense camera, the site's detector and cuboid method."""
    from drivers import frames
    from drivers.hardware.realsense_camera import RealSenseCapture
    from drivers.local.monitor import LocalMonitorDriver
    from drivers.perception.cuboid_estimator import make_estimator
    from drivers.perception.cuboid_types import SupportPlane
    from drivers.perception.tabletop_detector import TabletopDetector
    from drivers.perception.yolo_onnx import YoloOnnxDetector

    robot = site.robots[name]
    hw, p = robot.hardware, robot.perception
    camera_to_base = robot.camera_to_base.to_pose(f"{name}/base")
    # The table plane in the camera frame follows from the calibration: the floor is flat.
    T_cb = frames.matrix_from_pose(camera_to_base)
    plane = SupportPlane(
        normal=T_cb[:3, :3].T @ [0.0, 0.0, 1.0], offset_m=float(T_cb[2, 3] - hw.support_height_m)
    )
    if p.detector == "labels":
        raise UserError(
            site_path,
            f"robots.{name}.perception.detector",
            "'labels' exists only in the simulation; use 'yolo' or 'tabletop'",
        )
    if p.detector == "yolo":
        detector = YoloOnnxDetector(str(p.model_path), class_names=p.class_names, frame_id=f"{name}/camera")
    else:
        detector = TabletopDetector(plane=plane)
    try:
        camera = RealSenseCapture(
            width_px=hw.camera_width_px,
            height_px=hw.camera_height_px,
            fps=hw.camera_fps,
            filters=hw.depth_filters,
            serial=hw.camera_serial,
        ).start()
    except Exception as exc:  # noqa: BLE001 - no camera, wrong serial, busy device
        raise UserError(
            site_path, f"robots.{name}.hardware.camera_serial", f"cannot start the RealSense camera: {exc}"
        ) from None
    cleanup.callback(camera.stop)
    estimator = make_estimator(p.cuboid_method, plane=plane, frame_id=f"{name}/camera")
    return LocalMonitorDriver(
        name=name,
        base=base,
        camera=camera,
        detector=detector,
        estimator=estimator,
        camera_to_base=camera_to_base,
    )
