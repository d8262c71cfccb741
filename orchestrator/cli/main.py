"""`spotter` command line: validate, show and run task trees.

User mistakes (bad tree or site file, unknown robot...) print one line and exit 2, with no
traceback. A run exits 0 on SUCCESS, 1 on FAILURE, 130 when interrupted (SIGINT, SIGTERM or
SIGHUP: the tree is halted, robots stopped, children stopped and the record written).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from pathlib import Path

from behaviours.viewpoint.view_record import ViewRecord
from orchestrator.bundled import sim_lab_site
from orchestrator.errors import UserError
from orchestrator.loading.tree_loader import LoadedTree, load_run_tree
from orchestrator.records.console import make_display
from orchestrator.runs import worlds
from orchestrator.runs.stop_signals import raise_on_stop_signals
from orchestrator.sites.site import Site, load_site

SIM_LAB = sim_lab_site()
EXIT_USAGE = 2


EXAMPLES = """examples:
  spotter init mysite && cd mysite          a site of your own, the example trees and a test
  spotter run trees/cooperative_pick_place.xml --sim     the paper's task in the simulation
  spotter validate trees/cooperative_pick_place.xml --site site.yaml
  spotter router --site site.yaml           the site's router; then on each robot:
  spotter agent NAME --site site.yaml       serve a robot's drivers on Zenoh
  spotter calibrate --site site.yaml        the threshold for your camera (docs/bringup.md)
"""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("spotter")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def _init(args: argparse.Namespace) -> int:
    from orchestrator.cli.init_site import init_site

    written = init_site(args.dir, from_sim=args.from_sim, force=args.force)
    site = "the simulated lab's site" if args.from_sim else "a commented site template"
    print(f"spotter init: wrote {len(written)} files to {args.dir} ({site}, example trees, tests/)")
    print(f"  cd {args.dir}")
    print("  spotter run trees/cooperative_pick_place.xml --sim     # the task in the simulation")
    print("  spotter validate trees/cooperative_pick_place.xml --site site.yaml")
    print("  python -m pytest tests/                                 # the TreeTest examples")
    return 0


def _user_path(text: str) -> Path:
    """A path from the command line, made absolute against the user's directory before anything
    starts: the simulation's processes and the router run elsewhere and must find the same file."""
    return Path(text).expanduser().resolve()


def _leaf_spec(text: str) -> str:
    """--leaves: a .py file is resolved like any path; a module name is kept. A relative file that
    is not in the user's directory is kept as given: the leaf registry then looks beside the tree."""
    if not text.endswith(".py") or (not Path(text).expanduser().is_absolute() and not Path(text).exists()):
        return text
    return str(_user_path(text))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `spotter` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"spotter: error: {exc}", file=sys.stderr)
        return exc.exit_code


def _signed(text: str) -> float:
    """An option's number: finite (argparse exits 2 naming the option)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _seed_list(text: str) -> list[int]:
    """'0-7' or '0,3,5' (or both: '0-3,9') as a list of seeds."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            first, _, last = part.strip().partition("-")
            seeds.extend(range(int(first), int(last or first) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0-7 or 0,3,5, got {text!r}") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"expected at least one seed, got {text!r}")
    return seeds


def _finite(text: str) -> float:
    """An option's number: finite and not negative."""
    value = _signed(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="spotter",
        description="Run cooperative-manipulation behaviour trees.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True)

    it = sub.add_parser("init", help="write a site of your own: site.yaml, example trees, a tests/ example")
    it.add_argument("dir", type=_user_path, help="directory to write into (created if missing)")
    it.add_argument(
        "--from-sim",
        action="store_true",
        help="write the simulated lab's site instead of the commented template",
    )
    it.add_argument("--force", action="store_true", help="overwrite files that are already there")
    it.set_defaults(func=_init)

    v = sub.add_parser("validate", help="check a tree file (and a site file) without running anything")
    v.add_argument("tree", type=_user_path, help="tree file (BT.CPP 4 XML or a Groot2 project)")
    _site_option(v, "site file")
    v.add_argument(
        "--main", help="ID of the tree to run (default: main_tree_to_execute, or the one no other includes)"
    )
    _leaves_option(v)
    v.set_defaults(func=_validate)

    s = sub.add_parser(
        "show", help="draw a tree file: kinds, short names, port values (or Graphviz, or Groot2's file form)"
    )
    s.add_argument("tree", type=_user_path, help="tree file (BT.CPP 4 XML or a Groot2 project)")
    _site_option(s, "site file")
    s.add_argument("--main", help="ID of the tree to show")
    form = s.add_mutually_exclusive_group()
    form.add_argument("--dot", action="store_true", help="a Graphviz file (dot -Tsvg) instead of text")
    form.add_argument(
        "--xml",
        action="store_true",
        help="the tree file as Groot2 saves it (ports, scripts, SubTrees, models)",
    )
    s.add_argument("-o", "--output", type=_user_path, help="file to write (default: standard output)")
    _leaves_option(s)
    s.set_defaults(func=_show)

    r = sub.add_parser("run", help="tick a tree until it succeeds or fails")
    r.add_argument("tree", type=_user_path, help="tree file to run (BT.CPP 4 XML or a Groot2 project)")
    r.add_argument("--site", type=_user_path, help="site file of real robots")
    world = r.add_mutually_exclusive_group()
    world.add_argument("--stub", action="store_true", help="scripted stub world (no robots, no perception)")
    world.add_argument(
        "--sim", action="store_true", help="embedded simulation: world and agents started as processes"
    )
    r.add_argument(
        "--main", help="ID of the tree to run (default: main_tree_to_execute, or the one no other includes)"
    )
    r.add_argument("--record", type=_user_path, help="run record directory (default: runs/<timestamp>/)")
    r.add_argument(
        "--rate", type=_finite, default=20.0, help="tick rate in Hz (0: as fast as possible; default 20)"
    )
    r.add_argument("--timeout", type=_finite, help="give up after this many seconds")
    r.add_argument("--seed", type=int, default=0, help="seed of the stub or simulated world")
    r.add_argument(
        "--scene", type=_user_path, default=None, help="--sim: scene file (default: the paper's lab)"
    )
    r.add_argument(
        "--time-scale", type=_finite, default=10.0, help="--sim: simulated seconds per wall second"
    )
    r.add_argument("--quiet", action="store_true", help="print only the outcome")
    r.add_argument(
        "--groot",
        type=int,
        nargs="?",
        const=1667,
        metavar="PORT",
        help="serve the running tree to Groot2 / btview over ZeroMQ on PORT and PORT+1 (default 1667)",
    )
    r.add_argument(
        "--connect-timeout",
        type=_finite,
        default=15.0,
        help="seconds to wait for every robot's agent (Zenoh)",
    )
    r.add_argument(
        "--bus",
        action="store_true",
        help="--stub: publish the run on the site's router for `spotter view` (Zenoh runs always do)",
    )
    _leaves_option(r)
    r.set_defaults(func=_run)

    vw = sub.add_parser("view", help="serve the operator's page: the site's runs and robots, live from Zenoh")
    vw.add_argument(
        "--site",
        type=_user_path,
        default=SIM_LAB,
        help="site file (a --sim run: its record's sim-site.yaml, which the run prints)",
    )
    vw.add_argument("--port", type=int, default=8470, help="HTTP port on 127.0.0.1 (0: any free port)")
    who = vw.add_mutually_exclusive_group()
    who.add_argument("--viewer", help="the site's viewer whose credentials to use (default: the first)")
    who.add_argument("--operator", help="the site's operator whose credentials to use: Stop and Approve")
    vw.add_argument(
        "--record",
        type=_user_path,
        help="replay this run record instead of watching Zenoh (from when the first page opens)",
    )
    vw.add_argument("--speed", type=_finite, default=1.0, help="--record: times real time (0: at once)")
    vw.set_defaults(func=_view)

    c = sub.add_parser(
        "calibrate", help="the paper's preliminary evaluation: D at a few views, and a suggested threshold"
    )
    c.add_argument("--site", type=_user_path, help="site file of robots (or --sim / --stub)")
    cworld = c.add_mutually_exclusive_group()
    cworld.add_argument("--stub", action="store_true", help="against the scripted stub world (no processes)")
    cworld.add_argument("--sim", action="store_true", help="in the embedded simulation (rendered frames)")
    c.add_argument("--label", default="bottle", help="the object to evaluate")
    c.add_argument("--start-deg", type=_signed, default=0.0, help="first view, degrees (default 0)")
    c.add_argument("--step-deg", type=_finite, default=30.0, help="between views, degrees (default 30)")
    c.add_argument(
        "--span-deg",
        type=_finite,
        default=90.0,
        help="views from start to start+span inclusive (paper: 0, 30, 60, 90)",
    )
    c.add_argument("--samples", type=int, default=1000, help="samples per view (paper: 1000)")
    c.add_argument(
        "--policy-tree",
        type=_user_path,
        default=None,
        help="tree whose SweepViewpoints node decides with the threshold: D is measured as it measures "
        "it (default: trees/cooperative_pick_place.xml)",
    )
    c.add_argument("--policy-node", default=None, help="name of that SweepViewpoints node (if several)")
    c.add_argument("--radius-m", type=_finite, default=1.0, help="view circle radius, metres (default 1)")
    c.add_argument(
        "--record", type=_user_path, help="record directory (default: runs/<timestamp>-calibrate/)"
    )
    c.add_argument("--seed", type=int, default=0, help="seed of the stub or simulated world")
    c.add_argument(
        "--seeds",
        type=_seed_list,
        default=None,
        help="--sim/--stub: one evaluation per seed (the object's placement comes from the seed), "
        "pooled into one threshold, e.g. 0-7 or 0,3,5",
    )
    c.add_argument(
        "--pool",
        type=_user_path,
        nargs="+",
        default=[],
        metavar="RECORD",
        help="also pool the views of earlier calibration records (one per placement of the object)",
    )
    c.add_argument(
        "--quantile",
        type=_finite,
        default=None,
        help="pooled: the share of certifiable views allowed below the threshold (default 0.1)",
    )
    c.add_argument(
        "--scene", type=_user_path, default=None, help="--sim: scene file (default: the paper's lab)"
    )
    c.add_argument(
        "--time-scale", type=_finite, default=10.0, help="--sim: simulated seconds per wall second"
    )
    c.add_argument(
        "--connect-timeout", type=_finite, default=15.0, help="seconds to wait for every robot's agent"
    )
    c.set_defaults(func=_calibrate, rate=0.0, timeout=None, quiet=True)

    t = sub.add_parser(
        "trace", help="tick a tree of BT.CPP standard nodes (no robots) and print its statuses"
    )
    t.add_argument("tree", type=_user_path, help="tree file of BT.CPP standard nodes")
    t.add_argument("--max-ticks", type=int, default=40, help="stop after this many ticks (default 40)")
    t.add_argument("--main", help="ID of the tree to run (default: main_tree_to_execute)")
    _leaves_option(t)
    t.set_defaults(func=_trace)

    nd = sub.add_parser("nodes", help="write the TreeNodesModel of every leaf, for Groot2's node palette")
    nd.add_argument("-o", "--output", type=_user_path, help="file to write (default: standard output)")
    nd.add_argument(
        "--builtin",
        action="store_true",
        help="with the models of BT.CPP's built-in nodes (as BT.CPP's include_builtin)",
    )
    _leaves_option(nd)
    nd.set_defaults(func=_nodes, tree=None)

    pl = sub.add_parser("plot", help="draw the figures of a run record again")
    pl.add_argument("record", type=_user_path, help="run record directory (holds report.json)")
    pl.set_defaults(func=_plot)

    sc = sub.add_parser("schema", help="write the JSON Schema of a file format (for editors and validators)")
    sc.add_argument(
        "format",
        choices=["site", "protocol", "scene"],
        help=(
            "site: the site file's JSON Schema; protocol: the wire messages' field tables (markdown); "
            "scene: the scene file's key tables (markdown)"
        ),
    )
    sc.add_argument("-o", "--output", type=_user_path, help="file to write (default: standard output)")
    sc.set_defaults(func=_schema)

    rp = sub.add_parser("replay", help="step through a run record's tree log (run.btlog) in the terminal")
    rp.add_argument(
        "record", type=_user_path, help="run record directory (holds run.btlog), or a .btlog file"
    )
    rp.add_argument("--speed", type=float, default=10.0, help="times real time (0: no waiting; default 10)")
    rp.add_argument("--step", action="store_true", help="one transition per Enter")
    rp.set_defaults(func=_replay)

    a = sub.add_parser("agent", help="serve robots' local drivers on Zenoh")
    a.add_argument(
        "robots",
        nargs="+",
        help="robot names from the site file; stub robots served by one process share one world",
    )
    _site_option(a, "site file naming the robots and the router")
    kind = a.add_mutually_exclusive_group()
    kind.add_argument("--stub", action="store_true", help="serve the scripted stub world's drivers")
    kind.add_argument(
        "--sim",
        action="store_true",
        help="serve production drivers over simulated hardware (needs `spotter sim-world`)",
    )
    _sim_options(a)
    a.add_argument("--stub-move-polls", type=int, default=2, help="polls (at 50 Hz) a stub motion takes")
    a.add_argument(
        "--stub-grasp-polls", type=int, default=2, help="polls (at 50 Hz) a stub grasp or place takes"
    )
    a.add_argument(
        "--stub-scenario",
        choices=(
            "paper_lab",
            "both_spots_occupied",
            "target_absent",
            "low_d",
            "frozen_frames",
            "object_moved",
        ),
        default="paper_lab",
        help="--stub: the scripted world (fault suite variants)",
    )
    a.add_argument(
        "--fault-drop", action="append", metavar="COMMAND", help="fault suite: never answer this command"
    )
    a.add_argument(
        "--fault-delay",
        action="append",
        metavar="COMMAND=SECONDS",
        help="fault suite: answer this command late",
    )
    a.set_defaults(func=lambda args: _lazy("serve_agents")(args))

    ro = sub.add_parser("router", help="run the site's Zenoh router (agents, orchestrators, viewers connect)")
    _site_option(ro, "site file whose zenoh.router to serve")
    ro.set_defaults(func=lambda args: _lazy("serve_router")(args))

    w = sub.add_parser("sim-world", help="serve the simulated world (started by `spotter sim`)")
    _site_option(w, "site file of the simulated robots")
    _sim_options(w)
    w.add_argument(
        "--true-paths",
        type=_user_path,
        default=None,
        help="log the robots' true poses to this JSON-lines file",
    )
    w.set_defaults(func=lambda args: _lazy("serve_world")(args))

    sm = sub.add_parser("sim", help="start the simulated world and an agent per robot, until Ctrl-C")
    _site_option(sm, "site file of the simulated robots")
    _sim_options(sm)
    sm.add_argument(
        "--logs", type=_user_path, default="runs/sim-logs", help="where the processes' output goes"
    )
    sm.set_defaults(func=_sim)
    return p


def _site_option(p: argparse.ArgumentParser, what: str) -> None:
    """--site, defaulting to the bundled simulated lab."""
    p.add_argument(
        "--site", type=_user_path, default=SIM_LAB, help=f"{what} (default: the bundled simulated lab)"
    )


def _leaves_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--leaves",
        action="append",
        default=[],
        metavar="MODULE",
        type=_leaf_spec,
        help="also use the leaves a module lists in LEAVES (a module name, or a .py file; repeatable)",
    )


def _leaves(args: argparse.Namespace) -> dict[str, type]:
    from orchestrator.loading.leaf_registry import available_leaves

    return available_leaves(args.leaves, args.tree)


def _sim_options(p: argparse.ArgumentParser) -> None:
    from orchestrator.runs.sim_launch import DEFAULT_SCENE

    p.add_argument(
        "--scene", type=_user_path, default=DEFAULT_SCENE, help="scene file (default: the paper's lab)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the world (render noise, localisation error)")
    p.add_argument(
        "--time-scale", type=_finite, default=10.0, help="simulated seconds per wall second (1: real time)"
    )


def _lazy(name: str):
    from orchestrator.cli import robot_processes

    return getattr(robot_processes, name)


def _sim(args: argparse.Namespace) -> int:
    from orchestrator.runs.sim_launch import SimProcesses, router_reachable

    site = load_site(args.site)
    raise_on_stop_signals()
    own_router = False
    try:
        own_router = not router_reachable(site)
        procs = SimProcesses(
            site=args.site,
            scene=args.scene,
            robots=list(site.robots),
            seed=args.seed,
            log_dir=args.logs,
            time_scale=args.time_scale,
            router=own_router,
        )
        with procs:
            procs.wait_ready(60.0)
            router = "a router of its own" if own_router else "the running router"
            print(
                f"spotter sim: world and agents ({', '.join(site.robots)}) serving on {router} "
                f"at {site.zenoh.router} (prefix {site.zenoh.prefix}); run trees with "
                f"`spotter run TREE --site {args.site}`. Logs in {args.logs}/. Ctrl-C stops.",
                flush=True,
            )
            while all(p.poll() is None for _, p, _ in procs.procs):
                time.sleep(0.2)
    except KeyboardInterrupt:
        stopped = "agents, world and router" if own_router else "agents and world; the router was not ours"
        print(f"spotter sim: stopped ({stopped})", flush=True)
        return 0
    dead = [name for name, p, _ in procs.procs if p.poll() is not None]
    print(f"spotter sim: {', '.join(dead)} exited; see {args.logs}/", file=sys.stderr)
    return 1


def _view(args: argparse.Namespace) -> int:
    from orchestrator.view.command import view

    return view(args)


def _new_record_dir(name: str) -> Path:
    """``runs/<name>``, or ``runs/<name>-2``... : two runs started in the same second (two
    `make demo` at once) each get a record of their own; mkdir is the atomic claim."""
    runs = Path("runs").resolve()
    runs.mkdir(exist_ok=True)
    for n in range(1, 1000):
        path = runs / (name if n == 1 else f"{name}-{n}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise UserError("runs", "", f"no free record directory for {name}")


def _validate(args: argparse.Namespace) -> int:
    site = load_site(args.site)
    load_run_tree(args.tree, site, args.main, _leaves(args))
    print(f"{args.tree}: ok (site {site.name}: robots {', '.join(site.robots)})")
    return 0


def _trace(args: argparse.Namespace) -> int:
    from orchestrator.loading.btcpp.blackboard import PyTreesStore
    from orchestrator.loading.btcpp.trace import trace_json
    from orchestrator.loading.tree_loader import robotless_leaf_kinds

    # every command sees the installed plugins, trace too
    kinds = robotless_leaf_kinds(args.tree, load_site(SIM_LAB), _leaves(args))
    print(trace_json(args.tree, args.max_ticks, args.main, kinds, PyTreesStore()))
    return 0


def _nodes(args: argparse.Namespace) -> int:
    from orchestrator.loading.groot.tree_xml import tree_nodes_model_xml

    _write_or_print(tree_nodes_model_xml(_leaves(args), builtin=args.builtin), args.output, "node models")
    if args.output is not None:
        print(f"spotter: node models written to {args.output} (Groot2: import them into the palette)")
    return 0


def _write_or_print(text: str, output: Path | None, what: str) -> None:
    """``text`` to ``output``, or to stdout without one.

    Raises:
        UserError: the file cannot be written.
    """
    if output is None:
        sys.stdout.write(text)
        return
    try:
        output.write_text(text)
    except OSError as exc:
        raise UserError(str(output), "", f"cannot write the {what}: {exc.strerror}") from None


def _show(args: argparse.Namespace) -> int:
    from orchestrator.loading.groot.tree_drawing import tree_dot, tree_text
    from orchestrator.loading.groot.tree_file import tree_file_xml
    from orchestrator.loading.groot.tree_xml import main_tree_id

    site = load_site(args.site)
    root = load_run_tree(args.tree, site, args.main, _leaves(args)).root
    tree_id = args.main or main_tree_id(args.tree, root)
    if args.dot:
        text, what = tree_dot(root, tree_id), "Graphviz file"
    elif args.xml:
        text, what = tree_file_xml(root, tree_id, source=args.tree), "tree file"
    else:
        text, what = tree_text(root), "tree"
    _write_or_print(text, args.output, what)
    return 0


def _run(args: argparse.Namespace) -> int:
    if args.site is None and not (args.stub or args.sim):
        raise UserError(
            "--site", "", "give a site file of robots, or --sim / --stub for the simulated or scripted world"
        )
    site = load_site(args.site or SIM_LAB)
    record = args.record or _new_record_dir(time.strftime("%Y%m%d-%H%M%S"))
    # Load (and check) the tree before opening any session, so file mistakes exit 2 at once.
    tree = load_run_tree(args.tree, site, args.main, _leaves(args))
    from orchestrator.runs.calibrate import check_threshold_method, uncalibrated_tails_warning

    check_threshold_method(site, args.site or SIM_LAB)
    if warning := uncalibrated_tails_warning(args.tree, site.calibration.tail_kappa):
        print(f"spotter: warning: {warning}", file=sys.stderr)
    raise_on_stop_signals()
    display = make_display(quiet=args.quiet, title=f"{args.tree.name} ({_mode(args)})")
    run_kwargs = dict(
        record_dir=record, rate_hz=args.rate, timeout_s=args.timeout, on_tick=display, groot_port=args.groot
    )
    try:
        if args.stub and not args.sim:
            if not args.quiet:
                print(
                    f"spotter: running {args.tree} on the scripted STUB world (site {site.name}, "
                    f"seed {args.seed}); record in {record}/"
                )
            with worlds.stub_bus(site, args.connect_timeout) if args.bus else _nothing() as bus:
                result = worlds.run_on_stub(tree, site, args.seed, bus=bus, **run_kwargs)
        else:
            result = _run_on_zenoh(args, tree, site, run_kwargs)
    finally:
        if display is not None:
            display.close()
    from orchestrator.records.summary import summary_lines

    for line in summary_lines(
        {
            **result.report,
            "outcome": result.outcome,
            "ticks": result.ticks,
            "failure_reason": result.failure_reason,
        }
    ):
        print(f"spotter: {line}")
    figures = _plots(result.report, result.record_dir) if result.ticks else []  # nothing ran: no figures
    names = "".join(", " + f.name for f in figures)
    print(f"spotter: record written to {result.record_dir}/ (events.jsonl, report.json{names})")
    return result.exit_code


@contextlib.contextmanager
def _nothing():
    yield None


def _mode(args: argparse.Namespace) -> str:
    return "stub" if args.stub else "sim" if args.sim else f"site {args.site}"


def _run_on_zenoh(args: argparse.Namespace, tree: LoadedTree, site: Site, run_kwargs: dict):
    from orchestrator.runs.sim_launch import DEFAULT_SCENE
    from sim_stubs.sim.scene import load_scene

    sim = (
        worlds.SimOptions(scene=args.scene or DEFAULT_SCENE, seed=args.seed, time_scale=args.time_scale)
        if args.sim
        else None
    )
    if sim is not None:
        load_scene(sim.scene)  # a scene mistake exits 2 here, not in the world's process
    if not args.quiet:
        where = (
            f"the SIMULATION of {sim.scene.name} (seed {sim.seed}, {sim.time_scale:g}x real time) "
            "over Zenoh (a router, port and key prefix of its own)"
            if sim is not None
            else f"robots over Zenoh (router {site.zenoh.router})"
        )
        print(f"spotter: running {args.tree} on {where}; record in {run_kwargs['record_dir']}/")
        watch = run_kwargs["record_dir"] / "sim-site.yaml" if sim is not None else args.site
        print(f"spotter: watch it in a browser: spotter view --site {watch}")
    return worlds.run_on_zenoh(
        tree, site, args.site or SIM_LAB, sim=sim, connect_timeout_s=args.connect_timeout, **run_kwargs
    )


def _calibrate(args: argparse.Namespace) -> int:
    from orchestrator.runs.calibrate import (
        DEFAULT_POLICY_TREE,
        POOLED_QUANTILE,
        describe_policy,
        judged_against,
        read_calibration,
        suggest_pooled_threshold,
        suggest_tail_kappa,
        suggest_threshold,
        table,
        threshold_in_shape_units,
        tree_policy,
        write_calibration,
    )

    if args.site is None and not (args.stub or args.sim):
        raise UserError("--site", "", "give a site file of robots, or --sim / --stub")
    if args.seeds is not None and not (args.stub or args.sim):
        raise UserError(
            "--seeds",
            "",
            "seeds place the object in the --sim or --stub world; with robots, "
            "calibrate once per placement and --pool the records",
        )
    quantile = args.quantile if args.quantile is not None else POOLED_QUANTILE
    if not 0.0 < quantile < 0.5:
        raise UserError("--quantile", "", f"expected a share in (0, 0.5), got {quantile:g}")
    site = load_site(args.site or SIM_LAB)
    monitors = [n for n, r in site.robots.items() if r.role == "monitor"]
    if not monitors:
        raise UserError(
            str(args.site or SIM_LAB), "robots", "no robot with role 'monitor' to evaluate views with"
        )
    policy, policy_source = tree_policy(args.policy_tree or DEFAULT_POLICY_TREE, args.policy_node)
    method = site.robots[monitors[0]].perception.cuboid_method
    pooled = {name: views for record in args.pool for name, views in read_calibration(record, method).items()}
    record = args.record or _new_record_dir(f"calibrate-{time.strftime('%Y%m%d-%H%M%S')}")
    record.mkdir(parents=True, exist_ok=True)
    seeds = args.seeds if args.seeds is not None else [args.seed]
    placements: dict[str, list[ViewRecord]] = {}
    records: dict[str, Path] = {}
    reports: dict[str, dict] = {}
    failed: list[str] = []
    for seed in seeds:
        several = len(seeds) > 1
        name = f"seed {seed}" if (args.stub or args.sim) else "this placement"
        records[name] = record / f"seed-{seed}" if several else record
        views, why_not, reports[name] = _evaluate_placement(
            args, site, monitors[0], policy, policy_source, records[name], seed, name if several else ""
        )
        if why_not:
            print(f"spotter calibrate: {name}: evaluation did not complete: {why_not}", file=sys.stderr)
            failed.append(name)
            continue
        placements[name] = views
        if several or pooled:
            print(f"{name}:")
        print(table(views))
    all_placements = {**pooled, **placements}
    if not placements or sum(not v.degenerate for vs in all_placements.values() for v in vs) < 2:
        return 1
    threshold, why = suggest_threshold([v for vs in all_placements.values() for v in vs])
    if len(all_placements) > 1:
        try:
            threshold, why = suggest_pooled_threshold(all_placements, quantile)
        except ValueError as exc:  # too few placements with views: one placement's rule, said so
            why = f"{why}; not pooled: {exc}"
        for name, views in pooled.items():
            print(f"{name} (pooled):")
            print(table(views))
    every = [v for vs in all_placements.values() for v in vs]
    kappa = suggest_tail_kappa(every)
    measured = describe_policy(policy)
    print(f"D measured with the policy of {policy_source}: {measured}")
    print(f"suggested threshold: D = {threshold:.3g} cm^-6 ({why}; each view's D as cm^-6)")
    if shaped := threshold_in_shape_units(every, threshold):
        print(f"  {shaped}")
    print(
        f"tail kappa: {kappa:.3g} (elliptical kurtosis of the estimates, 0 = Gaussian; "
        "the sequential rule's looks are too short to measure it)"
    )
    print(
        "put it in the site file:  calibration: "
        f"{{d_threshold_cm6: {threshold:.3g}, tail_kappa: {kappa:.3g}, cuboid_method: {method}}}"
        f"  # for {policy_source}: {measured}"
    )
    summary = write_calibration(
        record,
        all_placements,
        threshold_cm6=threshold,
        why=why,
        tail_kappa=kappa,
        policy=measured,
        cuboid_method=method,
    )
    for name in placements:  # each evaluation's figure, its views judged against the suggestion
        _plots(judged_against(reports[name], threshold), records[name])
    print(f"record: {record}/ ({summary.name}{', failed: ' + ', '.join(failed) if failed else ''})")
    return 0


def _evaluate_placement(args, site, monitor, policy, policy_source, record: Path, seed: int, placement: str):
    """One evaluation of the views at this placement: (views, '', its report) or ([], why it did not
    complete, its report)."""
    from orchestrator.runs.calibrate import ProgressLines, write_calibration_tree

    record.mkdir(parents=True, exist_ok=True)
    args.tree = write_calibration_tree(
        record / "calibrate.xml",
        monitor=monitor,
        label=args.label,
        start_deg=args.start_deg,
        step_deg=args.step_deg,
        span_deg=args.span_deg,
        n_samples=args.samples,
        radius_m=args.radius_m,
        policy=policy,
        policy_source=policy_source,
    )
    tree = load_run_tree(args.tree, site)
    n_views = int(math.floor(args.span_deg / args.step_deg + 1e-9)) + 1
    progress = ProgressLines(n_views, placement=placement)
    run_kwargs = dict(record_dir=record, rate_hz=0.0, timeout_s=None, on_tick=progress)
    args.seed = seed
    if args.stub:
        result = worlds.run_on_stub(tree, site, seed, **run_kwargs)
    else:
        result = _run_on_zenoh(args, tree, site, run_kwargs)
    views = [ViewRecord.from_json(v) for v in result.report.get("viewpoints", [])]
    if result.outcome != "SUCCESS" or sum(not v.degenerate for v in views) < 2:
        return [], result.failure_reason or "fewer than two views with a D", result.report
    return views, "", result.report


def _plots(report: dict, record_dir: Path) -> list[Path]:
    from orchestrator.records.figures import plot_run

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


def site_schema() -> dict:
    """The site file's JSON Schema (draft 2020-12), from the pydantic model that validates it."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **Site.model_json_schema()}


def _schema(args: argparse.Namespace) -> int:
    import json

    if args.format in ("protocol", "scene"):
        if args.format == "protocol":
            from orchestrator.cli.protocol_doc import BEGIN, END
            from orchestrator.cli.protocol_doc import field_tables as tables
        else:
            from orchestrator.cli.scene_doc import BEGIN, END
            from orchestrator.cli.scene_doc import scene_tables as tables

        text = tables() + "\n"
        old = args.output.read_text() if args.output is not None and args.output.exists() else ""
        if BEGIN in old and END in old:  # a document holding the tables: replace them in place
            text = old[: old.index(BEGIN)] + tables() + old[old.index(END) + len(END) :]
    else:
        text = json.dumps(site_schema(), indent=2) + "\n"
    _write_or_print(text, args.output, "schema")
    if args.output is not None:
        print(f"spotter: {args.format} schema written to {args.output}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from orchestrator.records.replay import open_record, play

    play(open_record(args.record), speed=args.speed, step=args.step)
    return 0


if __name__ == "__main__":
    sys.exit(main())
