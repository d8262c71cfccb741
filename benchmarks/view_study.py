"""Does a view's D predict the grasp made from it? A study that could say no (issue 20).

Run: ``python -m benchmarks.view_study [--seeds 0,1] [--alphas 0:360:45] [--samples 40]
[--scenes clutter,clear] [--targets box,bottle] [--out rows.json]``; ``--from rows.json``
re-analyses recorded rows.

For every target (the paper's §5.2 box, and its §5.3 bottle), every scene ("clutter":
paper_lab.yaml with the run's seed moving its objects, so the other objects and the carton
hide part of the target from some views; "clear": the same table with the target alone),
every seed (object poses, render noise) and every view angle alpha (from the
bearing of the monitor's start, as SweepViewpoints measures it), one visit of the production
chain (benchmarks/grasp_by_view.py: rendered frames -> RealSense software device -> simulated
detector -> depth cuboid estimator -> SweepViewpoints' summary -> SharePose's chain -> the
GraspShortEdge leaf on the simulated manipulator; the world checks the grip on the TRUE box),
and per view:

* the paper's D: 1 / det of the sample covariance (ddof 1) of the shape's parameters in cm,
  computed by the production ``criteria_from_samples``: the canonical (L1, L2, L3) of a box
  (cm^-6), the (diameter, height) of an upright cylinder (cm^-4, as SweepViewpoints takes it);
* the confident rule's decision (the tree's policy, sequential, robust covariance, at the
  site's threshold mapped to the shape's parameters) on the same samples;
* a criterion built on what the grasp uses: G = 1 / det of the covariance of the production
  grasp parameters (SweepViewpoints' criterion 'G': horizontal centre, short edge and, for a
  box, the yaw times half the long edge; all in cm: cm^-8 for a box, cm^-6 for a cylinder),
  with a visibility check (the target fitted in >= 90 % of the frames, else G = 0);
* grasp success, centre error (horizontal, cm, and its global x / y), yaw error (deg; none for
  a cylinder), short-edge error (cm).

Reported per target and criterion with 95 % bootstrap intervals (views resampled): Spearman
rank correlations with the errors, the ROC AUC of the criterion for grasp success, and the
precision of "D above the threshold" (Wilson interval); and, as the paper chose its two views,
the lowest- and the highest-D view of every sweep (scene and seed) side by side. Beside the paper's figures
(§5.2: 0/10 vs 8/10 grasps, centre errors 1.48/5.49 cm vs 0.16/0.14 cm, D = 8,203 vs
392,462; §5.3: D = 1,085,623 at alpha 70).

Units: SI in code; cm, deg and cm^-6 in printed output only.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu, spearmanr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from behaviours.viewpoint.assessment import ViewPolicy, assess_view  # noqa: E402
from behaviours.viewpoint.circle_geometry import view_estimate  # noqa: E402
from behaviours.viewpoint.optimality import criteria_from_samples, threshold_for  # noqa: E402
from behaviours.viewpoint.shape_samples import (  # noqa: E402
    PARAMETERS,
    canonicalise,
    grasp_parameters,
    shape_parameters,
    view_primitive,
)
from behaviours.viewpoint.sweep import SweepSettings  # noqa: E402
from drivers import frames  # noqa: E402
from drivers.messages import CommandState  # noqa: E402

# SweepViewpoints' refusals (behaviours.viewpoint.sweep.SweepSettings' defaults).
MAX_OCCLUDED_FRACTION, MAX_TARGET_OFFSET_M = (
    SweepSettings().max_occluded_fraction,
    SweepSettings().max_target_offset_m,
)
VISIBLE = 0.90  # G's visibility check: the box fitted in at least this share of the frames
PAPER = {
    "grasps": "0/10 (D = 8,203) vs 8/10 (D = 392,462)",
    "centre_err_cm": "X/Y 1.48/5.49 (low D) vs 0.16/0.14 (high D)",
    "d_at_alpha70": 1_085_623.0,
}


@dataclass
class Row:
    """One view of one scene and seed (SI units; D in cm^-2k for k shape parameters, G likewise)."""

    scene: str
    seed: int
    alpha_deg: float
    n: int
    detected_fraction: float
    samples_m: list[list[float]]  # canonical (L1, L2, L3) samples, the paper's D is computed from them
    d_paper: float
    confident: str  # the tree's rule: 'above', 'below', 'undecided' (or 'none': no samples)
    g_grasp: float
    success: bool
    centre_err_m: float
    yaw_err_rad: float  # NaN for a cylinder (no yaw)
    short_edge_err_m: float
    target: str = "box"
    primitive: str = "box"  # the view's fitted shape (D's parameters: PARAMETERS[primitive])
    centre_err_xy_m: list[float] | None = None  # estimate - truth, global x and y
    yaws_rad: list[float] | None = None  # canonical yaw of each sample (G is computed from them)
    centres_xy_m: list[list[float]] | None = None  # each sample's footprint centre, global frame
    occluded_fraction: float | None = None  # share of the frames flagged occluded or truncated
    target_offset_m: float | None = None  # the samples' median centre from the true target centre
    # The confident tree's grasp: from its own verdict's estimate (view_estimate: the samples its
    # robust covariance kept), which differs from the paper's mean of every sample when the rule
    # left outliers out. None: the rule was undecided (the tree would have collected more).
    success_confident: bool | None = None
    centre_err_confident_m: float | None = None


def paper_d(samples_m: np.ndarray, primitive: str) -> float:
    """The paper's D of canonical samples over the shape's parameters (cm^-6 for a box, cm^-4
    for a cylinder's diameter and height)."""
    return criteria_from_samples(shape_parameters(samples_m, primitive), "sample").d_optimality


def d_unit(primitive: str) -> str:
    return f"cm^-{2 * len(PARAMETERS[primitive])}"


def grasp_criterion(
    samples_m: np.ndarray,
    yaws_rad: np.ndarray,
    centres_m: np.ndarray,
    visible: bool,
    primitive: str = "box",
) -> float:
    """G: 1/det of the sample covariance of the production grasp parameters in cm
    (:func:`behaviours.viewpoint.shape_samples.grasp_parameters`: centre x, centre y, yaw arc and
    short edge of a box, cm^-8; centre and diameter of a cylinder, cm^-6); 0 when the visibility
    check fails. Centres in any horizontal frame (det is rotation-free)."""
    if not visible or len(samples_m) < 6:
        return 0.0
    params = grasp_parameters(samples_m, yaws_rad, np.asarray(centres_m)[:, :2], primitive)
    d = criteria_from_samples(params, "sample").d_optimality
    return d if math.isfinite(d) else 0.0


def _lab_for(gbv, scene, target: str):
    """grasp_by_view's Lab for ``target`` with ``scene`` instead of the file's."""
    lab = gbv.Lab.load(target=target)
    truth = gbv.build_world(scene).object(target)
    centre = gbv.Vector3(frame_id=lab.site.frame_id, x_m=truth.x_m, y_m=truth.y_m, z_m=truth.z_m)
    return gbv.Lab(
        scene=scene,
        site=lab.site,
        camera_to_base=lab.camera_to_base,
        monitor_start=lab.monitor_start,
        manipulator_start=lab.manipulator_start,
        arm_mount=lab.arm_mount,
        truth=truth,
        bearing0_rad=gbv.bearing_rad(centre, lab.monitor_start),
        target=target,
    )


def visit(
    gbv,
    lab,
    alpha_deg: float,
    paper: ViewPolicy,
    confident: ViewPolicy,
    seed: int,
    scene: str,
    method: str = "depth",
) -> Row:
    """One visit: sample, judge, grasp from the estimate (a fresh world per view)."""
    world = gbv.InProcessWorld(gbv.build_world(lab.scene))
    monitor = lab.monitor(world, seed, 20.0, 0.0, cuboid_method=method)
    nan = float("nan")
    try:
        moved = gbv._wait(monitor.driver.move_base(lab.view_pose(alpha_deg)), gbv.MOVE_TIMEOUT_S, "move")
        result = None
        if moved.state is CommandState.SUCCEEDED:
            handle = monitor.driver.collect_shape_samples(lab.target, paper.n_samples)
            result = gbv._wait(handle, gbv.SAMPLE_TIMEOUT_S, "sampling")
        if result is None or result.state is not CommandState.SUCCEEDED or result.value is None:
            return Row(scene, seed, alpha_deg, 0, 0.0, [], 0.0, "none", 0.0, False, nan, nan, nan, lab.target)
        batch = result.value
        n = len(batch.samples_m)
        detected = n / (n + gbv._misses(handle.feedback()))
        raw, yaws = batch.array_m(), np.asarray(batch.yaws_rad)
        primitive = view_primitive(batch.primitives)
        samples, cyaws = canonicalise(raw, yaws)
        d = paper_d(samples, primitive)
        verdict_c = assess_view(confident, raw, yaws, primitive)
        verdict = assess_view(paper, raw, yaws, primitive)
        cuboid = view_estimate(batch, verdict)
        T_cG = frames.matrix_from_pose(batch.observer_pose) @ frames.matrix_from_pose(
            monitor.driver.camera_to_base()
        )
        estimate = frames.cuboid_from_camera(cuboid, T_cG, batch.observer_pose.frame_id)
        estimate_c = None
        if verdict_c is not None and not verdict_c.kept.all():
            estimate_c = frames.cuboid_from_camera(
                view_estimate(batch, verdict_c), T_cG, batch.observer_pose.frame_id
            )
        centres_g = np.array([frames.apply(T_cG, np.asarray(c)) for c in batch.centres_m])
        # Global yaws of the samples: the camera's heading plus each sample's yaw is close
        # enough for a spread (the cuboid's yaw is about the support normal).
        g = grasp_criterion(samples, cyaws, centres_g, detected >= VISIBLE, primitive)
        flags = batch.occluded[:n]
        occluded = float(np.mean(flags)) if flags else 0.0
        mx, my = np.median(centres_g[:, :2], axis=0)
    finally:
        monitor.close()
    grasp = _grasp(gbv, lab, world, estimate)
    t = lab.truth
    short = min(t.length_m, t.width_m)
    dx, dy = estimate.centre.x_m - t.x_m, estimate.centre.y_m - t.y_m
    success_c, err_c = None, None
    if verdict_c is not None:
        if estimate_c is None:  # the rule kept every sample: the paper's estimate, the same grasp
            success_c, err_c = bool(grasp.success), float(math.hypot(dx, dy))
        else:  # a fresh world: the first grasp moved the object
            world_c = gbv.InProcessWorld(gbv.build_world(lab.scene))
            success_c = bool(_grasp(gbv, lab, world_c, estimate_c).success)
            err_c = float(math.hypot(estimate_c.centre.x_m - t.x_m, estimate_c.centre.y_m - t.y_m))
    return Row(
        scene,
        seed,
        alpha_deg,
        n,
        detected,
        samples.tolist(),
        float(d),
        verdict_c.decision if verdict_c is not None else "undecided",
        float(g),
        bool(grasp.success),
        float(math.hypot(dx, dy)),
        float(gbv.yaw_error_rad(estimate, t)) if primitive == "box" else nan,
        float(estimate.width_m - short),
        lab.target,
        primitive,
        [float(dx), float(dy)],
        [float(y) for y in cyaws],
        centres_g[:, :2].tolist(),
        occluded,
        float(math.hypot(mx - lab.truth.x_m, my - lab.truth.y_m)),
        success_c,
        err_c,
    )


def _grasp(gbv, lab, world, estimate):
    manipulator = lab.manipulator(world, 20.0)
    try:
        return gbv.grasp_from(lab, world, manipulator, estimate)
    finally:
        manipulator.close()


# --------------------------------------------------------------------------- analysis (pure)
def auc(score: np.ndarray, success: np.ndarray) -> float:
    """ROC AUC of ``score`` for ``success`` (Mann-Whitney U / (n1 n0)); NaN without both classes."""
    s, y = np.asarray(score, float), np.asarray(success, bool)
    if y.all() or not y.any():
        return float("nan")
    return float(mannwhitneyu(s[y], s[~y]).statistic / (y.sum() * (~y).sum()))


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson 95 % interval of a proportion k/n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (c - h, c + h)


def bootstrap(stat, rows: list[dict], reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Point value and 95 % percentile interval of ``stat(rows)`` over views resampled."""
    rng = np.random.default_rng(seed)
    point = stat(rows)
    vals = []
    for _ in range(reps):
        v = stat([rows[i] for i in rng.integers(0, len(rows), len(rows))])
        if np.isfinite(v):
            vals.append(v)
    if not vals or not np.isfinite(point):  # no figure, no interval (resamples can repeat views)
        return point, float("nan"), float("nan")
    lo, hi = np.percentile(vals, [2.5, 97.5])
    return point, float(lo), float(hi)


def _finite_pairs(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    keep = np.isfinite(a) & np.isfinite(b)
    return a[keep], b[keep]


# A rank correlation over fewer views says nothing (the bottle's yaw error exists only at the
# few views that fitted it as a box: 4 gave a "Spearman" of +1.00 [+1.00, +1.00]).
MIN_RANK_PAIRS = 10


def analyse(
    rows: list[dict], threshold: float, d_of=None, reps: int = 2000, g_threshold: float | None = None
) -> dict:
    """The study's figures for one target's views. ``threshold`` is in the unit of their D
    (the site's cm^-6 threshold mapped to the shape's parameters); ``g_threshold`` likewise for
    G (None: not judged). ``d_of(row)`` recomputes the paper's D from the row's samples
    (default: the recorded value)."""
    rows = [r for r in rows if r["n"] > 0]
    d_of = d_of or (lambda r: r["d_paper"])
    for r in rows:
        r["_d"] = d_of(r)
    out: dict = {"views": len(rows), "successes": sum(r["success"] for r in rows)}
    logd = lambda rs: np.log10(np.maximum([r["_d"] for r in rs], 1e-300))  # noqa: E731
    logg = lambda rs: np.log10(np.maximum([r["g_grasp"] for r in rs], 1e-300))  # noqa: E731
    succ = lambda rs: np.array([r["success"] for r in rs])  # noqa: E731
    for name, score in (("D (paper)", logd), ("G (grasp)", logg)):
        fig = {"auc": bootstrap(lambda rs, s=score: auc(s(rs), succ(rs)), rows, reps)}
        for err in ("centre_err_m", "yaw_err_rad", "short_edge_err_m"):

            def rho(rs, s=score, e=err):
                a, b = _finite_pairs(s(rs), np.abs([r[e] for r in rs]))
                if len(a) < MIN_RANK_PAIRS or len(set(a)) < 2 or len(set(b)) < 2:
                    return float("nan")
                return float(spearmanr(a, b).statistic)

            fig[f"spearman_{err}"] = bootstrap(rho, rows, reps)
        out[name] = fig

    def held(subset: list[dict], key: str = "success") -> dict:
        k = sum(_outcome(r, key) for r in subset)
        return {"n": len(subset), "successes": k, "rate": wilson(k, len(subset))}

    out["D above threshold"] = held([r for r in rows if r["_d"] >= threshold])
    out["D below threshold"] = held([r for r in rows if r["_d"] < threshold])
    # The confident rule's rows count the grasps from its own estimate.
    sc = "success_confident"
    out["confident above"] = held([r for r in rows if r["confident"] == "above"], sc)
    out["confident not above"] = held([r for r in rows if r["confident"] != "above"], sc)
    if all(r.get("occluded_fraction") is not None for r in rows):
        out["confident certified"] = held([r for r in rows if certified(r)], sc)
        out["confident not certified"] = held([r for r in rows if not certified(r)], sc)
    if g_threshold is not None:
        out["G above threshold"] = held([r for r in rows if r["g_grasp"] >= g_threshold])
        out["G below threshold"] = held([r for r in rows if r["g_grasp"] < g_threshold])
    out["paired"] = paired_views(rows)
    if all(r.get("target_offset_m") is not None for r in rows):
        # As the paper's two views were: both of the target (the sweep refuses the others).
        out["paired on target"] = paired_views(
            [r for r in rows if r["target_offset_m"] <= MAX_TARGET_OFFSET_M]
        )
    return out


def _outcome(row: dict, key: str) -> bool:
    """The row's grasp by ``key``; rows recorded before the confident grasp, or where its rule was
    undecided, have only the paper's."""
    value = row.get(key)
    return bool(row["success"] if value is None else value)


def certified(row: dict) -> bool:
    """The confident tree's verdict on the view: its rule decided above, and SweepViewpoints would
    not refuse it (occluded or truncated in more than half the frames, or the samples' median
    centre more than 10 cm from the target; the study takes the true centre for the detected one,
    and does not drop the odd off-target sample first as the sweep does)."""
    return (
        row["confident"] == "above"
        and row["occluded_fraction"] <= MAX_OCCLUDED_FRACTION
        and row["target_offset_m"] <= MAX_TARGET_OFFSET_M
    )


def paired_views(rows: list[dict]) -> dict:
    """As the paper chose its two views: in every sweep (scene, seed) the lowest- and the
    highest-D view; per side, grasps held, mean |centre error| in global x and y, median D."""
    sweeps: dict = {}
    for r in rows:  # a row's seed is its visit's: the sweep's seed x 1000 + alpha
        sweeps.setdefault((r["scene"], r["seed"] // 1000), []).append(r)
    sides = {"low": [], "high": []}
    for views in sweeps.values():
        if len(views) >= 2:
            ordered = sorted(views, key=lambda r: r["_d"])
            sides["low"].append(ordered[0])
            sides["high"].append(ordered[-1])
    out = {}
    for side, vs in sides.items():
        xy = np.array([r.get("centre_err_xy_m") or [np.nan, np.nan] for r in vs], float).reshape(-1, 2)
        out[side] = {
            "n": len(vs),
            "successes": sum(r["success"] for r in vs),
            "mean_abs_err_xy_m": [float(v) for v in np.nanmean(np.abs(xy), axis=0)] if len(vs) else [],
            "median_d": float(np.median([r["_d"] for r in vs])) if vs else float("nan"),
            "d_range": [float(min(r["_d"] for r in vs)), float(max(r["_d"] for r in vs))] if vs else [],
        }
    return out


def print_analysis(a: dict, threshold: float, unit: str = "cm^-6", title: str = "") -> None:
    print(
        f"{title}{a['views']} views, {a['successes']} grasps held; threshold D = {threshold:.3g} {unit} "
        "(the site's, mapped to the shape's parameters)"
    )
    for name in ("D (paper)", "G (grasp)"):
        f = a[name]
        cells = "  ".join(
            f"{k.removeprefix('spearman_').removesuffix('_m').removesuffix('_rad')} "
            f"{v[0]:+.2f} [{v[1]:+.2f}, {v[2]:+.2f}]"
            for k, v in f.items()
            if k.startswith("spearman")
        )
        au = f["auc"]
        print(f"  {name:10s} AUC {au[0]:.2f} [{au[1]:.2f}, {au[2]:.2f}]  Spearman with |error|: {cells}")
    for key in (
        "D above threshold",
        "D below threshold",
        "confident above",
        "confident not above",
        "confident certified",
        "confident not certified",
        "G above threshold",
        "G below threshold",
    ):
        if key in a:
            f = a[key]
            lo, hi = f["rate"]
            print(f"  {key}: {f['successes']}/{f['n']} grasps held (95% [{lo:.2f}, {hi:.2f}])")
    for key, which in (("paired", "each sweep"), ("paired on target", "each sweep's views of the target")):
        for side in ("low", "high"):
            p = a.get(key, {}).get(side) or {"n": 0}
            if p["n"]:
                ex, ey = (100 * v for v in p["mean_abs_err_xy_m"])
                print(
                    f"  {side}est-D view of {which}: {p['successes']}/{p['n']} held, mean |centre error| "
                    f"X/Y {ex:.2f}/{ey:.2f} cm, median D {p['median_d']:.3g} {unit}"
                )
    print(f"  paper: grasps {PAPER['grasps']}; centre errors {PAPER['centre_err_cm']} cm; "
          f"D = {PAPER['d_at_alpha70']:,.0f} at alpha 70")  # fmt: skip


def groups(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """The rows by (target, cuboid method): D's unit and meaning differ between them."""
    out: dict = {}
    for r in rows:
        out.setdefault((r.get("target", "box"), r.get("method", "depth")), []).append(r)
    return out


def thresholds(threshold_cm6: float, rows: list[dict]) -> tuple[float, float, str]:
    """The site's threshold for these rows' D and G, and D's unit (the shape of most views)."""
    prims = [r.get("primitive", "box") for r in rows if r["n"]]
    primitive = max(set(prims), key=prims.count) if prims else "box"
    k = len(PARAMETERS[primitive])
    k_g = k + (2 if primitive == "cylinder" else 1)  # GRASP_PARAMETERS: 3 for a cylinder, 4 for a box
    return threshold_for("D", threshold_cm6, k), threshold_for("G", threshold_cm6, k_g), d_unit(primitive)


def report(rows: list[dict], threshold_cm6: float) -> None:
    for (target, method), rs in groups(rows).items():
        t_d, t_g, unit = thresholds(threshold_cm6, rs)
        print()
        print_analysis(analyse(rs, t_d, g_threshold=t_g), t_d, unit, f"{target}, {method} method: ")


def main(argv: list[str] | None = None) -> int:
    from benchmarks import grasp_by_view as gbv
    from orchestrator.runs.calibrate import DEFAULT_POLICY_TREE, tree_policy
    from orchestrator.sites.site import load_site
    from sim_stubs.sim.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--alphas", default="0:360:45")
    ap.add_argument("--samples", type=int, default=40)
    ap.add_argument("--scenes", default="clutter,clear")
    ap.add_argument("--targets", default="box", help="scene objects to study (box, bottle)")
    ap.add_argument("--methods", default="depth", help="cuboid estimators (depth, monocular)")
    ap.add_argument("--out", type=Path, default=None, help="write the rows (JSON) here")
    ap.add_argument("--from", dest="source", type=Path, default=None, help="analyse recorded rows")
    a = ap.parse_args(argv)
    site = load_site(ROOT / "sites" / "sim_lab.yaml")
    threshold = float(site.calibration.d_threshold_cm6)
    if a.source:
        recorded = json.loads(a.source.read_text())
        report(recorded["rows"], float(recorded.get("threshold_cm6", threshold)))
        return 0
    base = load_scene(ROOT / "sim_stubs" / "scenes" / "paper_lab.yaml")
    policy, _ = tree_policy(DEFAULT_POLICY_TREE)
    kappa = site.calibration.tail_kappa or 0.0
    confident = ViewPolicy(
        **{**asdict(policy), "n_samples": a.samples, "threshold": threshold, "tail_kappa": kappa}
    )
    paper = ViewPolicy(n_samples=a.samples, threshold=threshold)
    rows = []
    sweeps = itertools.product(
        a.methods.split(","), a.targets.split(","), a.scenes.split(","), (int(s) for s in a.seeds.split(","))
    )
    for method, target, scene_name, seed in sweeps:
        sc = base.placed(seed)
        if scene_name == "clear":
            sc = sc.model_copy(update={"objects": [o for o in sc.objects if o.name == target]})
        lab = _lab_for(gbv, sc, target)
        for alpha in gbv.parse_views(a.alphas):
            r = visit(gbv, lab, alpha, paper, confident, seed * 1000 + int(alpha), scene_name, method)
            rows.append({**asdict(r), "method": method})
            print(
                f"{target:6s} {method:9s} {scene_name:7s} seed {seed} alpha {alpha:5.0f}: n {r.n:3d} "
                f"D {r.d_paper:9.3g} {d_unit(r.primitive)} G {r.g_grasp:9.3g} {r.confident:9s} "
                f"grasp {'held' if r.success else 'MISSED'} "
                f"centre {100 * r.centre_err_m:5.2f} cm yaw {math.degrees(r.yaw_err_rad):6.1f} deg "
                f"short edge {100 * r.short_edge_err_m:+5.2f} cm"
                + (
                    f"; confident's own estimate: {'held' if r.success_confident else 'MISSED'}, "
                    f"centre {100 * r.centre_err_confident_m:5.2f} cm"
                    if r.centre_err_confident_m is not None and r.centre_err_confident_m != r.centre_err_m
                    else ""
                ),
                flush=True,
            )
        if a.out:  # as it goes: an interrupted study keeps the views it measured
            a.out.write_text(json.dumps({"threshold_cm6": threshold, "rows": rows}))
    if a.out:
        a.out.write_text(json.dumps({"threshold_cm6": threshold, "rows": rows}))
    report(rows, threshold)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
