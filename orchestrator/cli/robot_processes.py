"""`spotter router`, `spotter agent` and `spotter sim-world`: the site file read and checked here,
then the process served by ``drivers.agent`` (robots) or ``sim_stubs.agent_drivers`` (the world).
"""

from __future__ import annotations

import argparse
import math

from orchestrator.errors import UserError
from orchestrator.sites.site import load_site


def serve_router(args: argparse.Namespace) -> int:
    from drivers.agent.process import serve_router as serve

    site = load_site(args.site)
    return serve(site.zenoh, site_name=site.name, site_path=str(args.site), robots=list(site.robots))


def serve_world(args: argparse.Namespace) -> int:
    from sim_stubs.agent_drivers import serve_world as serve

    return serve(
        load_site(args.site),
        site_path=str(args.site),
        scene_path=args.scene,
        seed=args.seed,
        true_paths=getattr(args, "true_paths", None),
    )


def serve_agents(args: argparse.Namespace) -> int:
    """Robot agents for the named robots, over stub, simulated or hardware drivers."""
    from drivers.agent.process import serve_agents as serve

    site = load_site(args.site)
    where = str(args.site)
    for name in args.robots:
        if name not in site.robots:
            raise UserError(where, "robots", f"no robot '{name}' (robots: {', '.join(sorted(site.robots))})")
    z = site.zenoh
    if z.auth is not None:
        for name in args.robots:
            if name not in z.auth.robots:
                raise UserError(where, f"zenoh.auth.robots.{name}", "no credentials for this robot's agent")
    faults = fault_options(args)
    roles = {n: site.robots[n].role for n in args.robots}
    common = dict(site_path=where, roles=roles, faults=faults, seed=args.seed)
    if args.stub:
        from sim_stubs.agent_drivers import stub_drivers

        def before(_cleanup):
            return stub_drivers(
                site,
                list(args.robots),
                scenario=getattr(args, "stub_scenario", "paper_lab"),
                seed=args.seed,
                move_polls=args.stub_move_polls,
                grasp_polls=args.stub_grasp_polls,
            )

        return serve(z, drivers_before=before, world="stub world", **common)
    if args.sim:
        from sim_stubs.agent_drivers import sim_drivers

        def with_sessions(sessions, cleanup):
            return sim_drivers(
                site, sessions, cleanup, scene_path=args.scene, time_scale=args.time_scale, seed=args.seed
            )

        return serve(
            z, drivers_with_sessions=with_sessions, world=f"simulation of {args.scene.name}", **common
        )
    from drivers.agent.hardware import hardware_drivers

    return serve(
        z, drivers_before=lambda cleanup: hardware_drivers(site, where, list(args.robots), cleanup), **common
    )


def fault_options(args: argparse.Namespace) -> dict[str, float]:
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
