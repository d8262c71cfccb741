"""The three worlds a tree can run in: the scripted stub world in this process, the embedded
simulation (world and agents as processes over Zenoh), and real robots over Zenoh.

Each function takes the tree already loaded (so a file mistake exits 2 before anything starts)
and returns the :class:`~orchestrator.runner.RunResult`.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.errors import UserError
from orchestrator.run_record import write_report
from orchestrator.runner import RunResult, run_tree
from orchestrator.site import Site
from orchestrator.tree_loader import LoadedTree


@dataclass(frozen=True)
class SimOptions:
    """How to start the embedded simulation.

    Attributes:
        scene: scene file.
        seed: seed of the world (render noise, localisation error).
        time_scale: simulated seconds per wall second.
    """

    scene: Path
    seed: int = 0
    time_scale: float = 10.0


def stub_drivers(site: Site, seed: int) -> dict[str, object]:
    """Stub drivers under the site's robot names (first monitor, first manipulator)."""
    from sim_stubs.stub.world import StubWorld, paper_lab_scenario

    world = StubWorld(paper_lab_scenario(seed=seed))
    by_role = {"monitor": world.monitor, "manipulator": world.manipulator}
    drivers: dict[str, object] = {}
    for name, robot in site.robots.items():
        if robot.role in by_role:
            drivers[name] = by_role.pop(robot.role)
    return drivers


def run_on_stub(tree: LoadedTree, site: Site, seed: int, **run_kwargs: Any) -> RunResult:
    """Tick ``tree`` against the scripted stub world."""
    return run_tree(
        tree,
        site=site,
        drivers=stub_drivers(site, seed),
        extra_report={"mode": "stub", "seed": seed},
        **run_kwargs,
    )


def zenoh_report_extra(site: Site, sim: SimOptions | None) -> dict[str, Any]:
    """report.json keys that say which world a Zenoh run talked to."""
    extra: dict[str, Any] = {"mode": "zenoh", "router": site.zenoh.router}
    if sim is not None:
        extra.update(
            mode="sim",
            seed=sim.seed,
            scene=str(sim.scene),
            time_scale=sim.time_scale,
            detectors={n: r.perception.detector for n, r in site.robots.items() if r.role == "monitor"},
        )
    return extra


def run_on_zenoh(
    tree: LoadedTree,
    site: Site,
    site_path: Path,
    *,
    sim: SimOptions | None,
    connect_timeout_s: float,
    **run_kwargs: Any,
) -> RunResult:
    """Tick ``tree`` against robot agents over Zenoh; with ``sim``, start the simulated world and
    an agent per robot first, and stop them after the run."""
    from drivers.zenoh.client import RobotUnavailable
    from drivers.zenoh.fleet import ZenohFleet
    from orchestrator.sim_launch import SimProcesses

    z = site.zenoh
    with ZenohFleet(z, site.roles(), site.command_timeouts_s) as fleet:
        processes = (
            SimProcesses(
                site=site_path,
                scene=sim.scene,
                robots=list(site.robots),
                seed=sim.seed,
                log_dir=run_kwargs["record_dir"],
                time_scale=sim.time_scale,
            )
            if sim is not None
            else nullcontext()
        )
        with processes:
            if sim is not None:
                processes.wait_ready(connect_timeout_s)
            try:
                fleet.connect(connect_timeout_s)
            except RobotUnavailable as exc:
                raise UserError(
                    str(site_path), "robots", f"{exc} (is `spotter agent` running and pointed at {z.router}?)"
                ) from None
            result = run_tree(
                tree,
                site=site,
                drivers=fleet.clients,
                health_check=fleet.health,
                extra_report=zenoh_report_extra(site, sim),
                **run_kwargs,
            )
    if sim is not None:
        add_ground_truth(result, sim.scene)
    return result


def estimate_error(estimate: dict, truth: dict, shape: str, length_along_x: bool) -> dict[str, Any]:
    """The shared estimate's error against the truth (estimate - truth): centre (x, y, z) and its
    horizontal distance, dimensions (length, width, height), metres; yaw of the length edge
    (radians, wrapped to the edge's symmetry; None for a cylinder, which has no yaw)."""
    d = [float(e) - float(t) for e, t in zip(estimate["centre_m"], truth["centre_m"])]
    out: dict[str, Any] = {
        "centre_m": d,
        "centre_horizontal_m": math.hypot(d[0], d[1]),
        "dims_m": [float(e) - float(t) for e, t in zip(estimate["dims_m"], truth["dims_m"])],
        "yaw_rad": None,
    }
    if shape == "box" and estimate.get("yaw_rad") is not None:
        true_yaw = truth["yaw_rad"] + (0.0 if length_along_x else math.pi / 2)
        period = math.pi / 2 if math.isclose(truth["dims_m"][0], truth["dims_m"][1]) else math.pi
        out["yaw_rad"] = (float(estimate["yaw_rad"]) - true_yaw + period / 2) % period - period / 2
    return out


def add_ground_truth(result: RunResult, scene_path: Path) -> None:
    """The simulated target's true dimensions and centre, for the error plots and the note."""
    from sim_stubs.sim.scene import load_scene

    target = result.report.get("target")
    if not target:
        return
    scene = load_scene(scene_path)
    cx, cy = target["centre_global_m"][:2]
    same = [(c, s) for c, s in zip(scene.objects, scene.initial_states()) if c.label == target["label"]]
    if not same:
        return
    c, s = min(same, key=lambda cs: math.hypot(cs[1].x_m - cx, cs[1].y_m - cy))
    dims = [max(c.length_m, c.width_m), min(c.length_m, c.width_m), c.height_m]
    truth = {
        "object": c.name,
        "label": c.label,
        "dims_m": dims,
        "centre_m": [s.x_m, s.y_m, s.z_m],
        "yaw_rad": s.yaw_rad,
    }
    estimate = (result.report.get("object") or {}).get("global")
    if estimate and estimate.get("centre_m") and estimate.get("dims_m"):
        truth["error"] = estimate_error(estimate, truth, c.shape, c.length_m >= c.width_m)
    result.report["ground_truth"] = truth
    write_report(result.record_dir / "report.json", result.report)
