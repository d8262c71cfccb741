"""`spotter` command line: validate, show and run task trees.

User mistakes (bad tree or site file, unknown robot...) print one line and exit 2, with no
traceback. A run exits 0 on SUCCESS, 1 on FAILURE, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import py_trees

from behaviours.context import RunReport
from behaviours.leaves import LEAVES
from orchestrator.errors import UserError
from orchestrator.runner import run_tree
from orchestrator.site import Site, load_site
from orchestrator.tree_loader import load_tree
from behaviours.context import LeafContext

REPO_ROOT = Path(__file__).resolve().parents[1]
SIM_LAB = REPO_ROOT / "sites" / "sim_lab.yaml"
EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `spotter` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"spotter: error: {exc}", file=sys.stderr)
        return exc.exit_code


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="spotter", description="Run cooperative-manipulation behaviour trees.")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check a tree file (and a site file) without running anything")
    v.add_argument("tree", type=Path)
    v.add_argument("--site", type=Path, default=SIM_LAB, help="site file (default: the bundled simulated lab)")
    v.set_defaults(func=_validate)

    s = sub.add_parser("show", help="print a tree file as a unicode tree")
    s.add_argument("tree", type=Path)
    s.add_argument("--site", type=Path, default=SIM_LAB)
    s.set_defaults(func=_show)

    r = sub.add_parser("run", help="tick a tree until it succeeds or fails")
    r.add_argument("tree", type=Path)
    r.add_argument("--site", type=Path, help="site file of real robots")
    world = r.add_mutually_exclusive_group()
    world.add_argument("--stub", action="store_true", help="scripted stub world (no robots, no perception)")
    world.add_argument("--sim", action="store_true", help="embedded simulation")
    r.add_argument("--record", type=Path, help="run record directory (default: runs/<timestamp>/)")
    r.add_argument("--rate", type=float, default=20.0, help="tick rate in Hz (0: as fast as possible; default 20)")
    r.add_argument("--timeout", type=float, help="give up after this many seconds")
    r.add_argument("--seed", type=int, default=0, help="seed of the stub or simulated world")
    r.add_argument("--quiet", action="store_true", help="print only the outcome")
    r.add_argument("--connect-timeout", type=float, default=15.0, help="seconds to wait for every robot's agent (Zenoh)")
    r.set_defaults(func=_run)

    pl = sub.add_parser("plot", help="draw the figures of a run record again")
    pl.add_argument("record", type=Path, help="run record directory (holds report.json)")
    pl.set_defaults(func=_plot)

    a = sub.add_parser("agent", help="serve robots' local drivers on Zenoh")
    a.add_argument("robots", nargs="+", help="robot names from the site file; robots served by one process share one world")
    a.add_argument("--site", type=Path, default=SIM_LAB)
    a.add_argument("--stub", action="store_true", help="serve the scripted stub world's drivers")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--stub-move-polls", type=int, default=2, help="polls (at 50 Hz) a stub motion takes")
    a.set_defaults(func=_agent)
    return p


def _validate(args: argparse.Namespace) -> int:
    site = load_site(args.site)
    load_tree(args.tree, site, _offline_context(site))
    print(f"{args.tree}: ok (site {site.name}: robots {', '.join(site.robots)})")
    return 0


def _show(args: argparse.Namespace) -> int:
    site = load_site(args.site)
    root = load_tree(args.tree, site, _offline_context(site))
    print(py_trees.display.unicode_tree(root))
    return 0


def _offline_context(site: Site) -> LeafContext:
    # Leaves only touch drivers in setup(), which validate and show never call.
    return LeafContext(drivers={}, roles=site.roles(), spots=site.spots(), arms=site.arms())


def _run(args: argparse.Namespace) -> int:
    if args.sim:
        raise UserError("--sim", "", "the embedded simulation is not built yet; use --stub for the scripted stub world")
    if args.site is None and not args.stub:
        raise UserError("--site", "", "give a site file of robots, or --stub for the scripted stub world")
    site = load_site(args.site or SIM_LAB)
    record = args.record or Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    # Check the tree before opening any session, so file mistakes exit 2 at once.
    load_tree(args.tree, site, _offline_context(site))
    kwargs = dict(site=site, record_dir=record, rate_hz=args.rate, timeout_s=args.timeout, on_tick=None if args.quiet else _Printer())
    if args.stub:
        if not args.quiet:
            print(f"spotter: running {args.tree} on the scripted STUB world (site {site.name}, seed {args.seed}); record in {record}/")
        result = run_tree(args.tree, drivers=_stub_drivers(site, args.seed), extra_report={"mode": "stub", "seed": args.seed}, **kwargs)
    else:
        result = _run_on_zenoh(args, site, kwargs)
    line = f"spotter: {result.outcome} after {result.ticks} ticks"
    print(line + (f": {result.failure_reason}" if result.failure_reason else ""))
    figures = _plots(result.report, result.record_dir)
    print(f"spotter: record written to {result.record_dir}/ (events.jsonl, report.json{''.join(', ' + f.name for f in figures)})")
    return result.exit_code


def _plots(report: dict, record_dir: Path) -> list[Path]:
    from orchestrator.plots import plot_run

    try:
        return plot_run(report, record_dir)
    except Exception as exc:  # a figure is never worth failing a finished run over
        print(f"spotter: warning: figures not written: {type(exc).__name__}: {exc}", file=sys.stderr)
        return []


def _plot(args: argparse.Namespace) -> int:
    import json

    path = args.record / "report.json"
    try:
        report = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(str(path), "", f"cannot read a run report: {exc}") from None
    for figure in _plots(report, args.record):
        print(figure)
    return 0


def _run_on_zenoh(args: argparse.Namespace, site: Site, kwargs: dict):
    from drivers.zenoh_client import RobotUnavailable
    from drivers.zenoh_fleet import ZenohFleet

    z = site.zenoh
    if not args.quiet:
        print(f"spotter: running {args.tree} on robots over Zenoh (router {z.router}, prefix {z.prefix}); record in {kwargs['record_dir']}/")
    with ZenohFleet(z, site.roles(), site.command_timeouts_s) as fleet:
        try:
            fleet.connect(args.connect_timeout)
        except RobotUnavailable as exc:
            raise UserError(str(args.site), "robots", f"{exc} (is `spotter agent` running and pointed at {z.router}?)") from None
        return run_tree(args.tree, drivers=fleet.clients, health_check=fleet.health, extra_report={"mode": "zenoh", "router": z.router}, **kwargs)


def _agent(args: argparse.Namespace) -> int:
    import logging
    import signal
    import threading

    import zenoh

    from drivers.zenoh_agent import RobotAgent
    from drivers.zenoh_config import client_config
    from sim_stubs.stub_world import StubDelays, StubWorld, paper_lab_scenario

    site = load_site(args.site)
    for name in args.robots:
        if name not in site.robots:
            raise UserError(str(args.site), "robots", f"no robot '{name}' (robots: {', '.join(sorted(site.robots))})")
    if not args.stub:
        raise UserError("--stub", "", "hardware and simulated local drivers are not wired to the agent yet; use --stub")
    z = site.zenoh
    creds = z.auth.robots.get(args.robots[0]) if z.auth else None
    world = StubWorld(paper_lab_scenario(seed=args.seed, delays=StubDelays(move=args.stub_move_polls)))
    local = {"monitor": world.monitor, "manipulator": world.manipulator}
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s %(message)s")
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    with zenoh.open(client_config(z, creds)) as session:
        agents = [
            RobotAgent(session, prefix=z.prefix, name=n, role=site.robots[n].role, driver=local[site.robots[n].role], state_rate_hz=z.state_rate_hz)
            for n in args.robots
        ]
        for agent in agents:
            agent.start()
        print(f"spotter agent: serving {', '.join(args.robots)} (stub world, seed {args.seed}) via {z.router}", flush=True)
        done.wait()
        for agent in agents:
            agent.close()
    return 0


def _stub_drivers(site: Site, seed: int) -> dict[str, object]:
    """Stub drivers under the site's robot names (first monitor, first manipulator)."""
    from sim_stubs.stub_world import StubWorld, paper_lab_scenario

    world = StubWorld(paper_lab_scenario(seed=seed))
    by_role = {"monitor": world.monitor, "manipulator": world.manipulator}
    drivers: dict[str, object] = {}
    for name, robot in site.robots.items():
        if robot.role in by_role:
            drivers[name] = by_role.pop(robot.role)
    return drivers


class _Printer:
    """Prints the tree when a status changes, and each view's D as it is measured."""

    def __init__(self) -> None:
        self.views_printed = 0

    def __call__(self, tick: int, root: py_trees.behaviour.Behaviour, changes: list[dict], report: RunReport) -> None:
        if changes:
            print(f"--- tick {tick} ---")
            print(py_trees.display.unicode_tree(root, show_status=True))
        views = report.get("viewpoints", [])
        for v in views[self.views_printed:]:
            mark = "above" if v["above_threshold"] else "below"
            print(f"view alpha={v['alpha_deg']:6.1f} deg  n={v['n_samples']:5d}  D={v['d_optimality']:.4g} cm^-6  (log10 {v['log10_d']:.2f}, {mark} threshold)")
        self.views_printed = len(views)


if __name__ == "__main__":
    sys.exit(main())
