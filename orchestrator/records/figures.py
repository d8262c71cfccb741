"""Figures of a run, from its report: D per view, shape and centre errors per view, and a map.

These reproduce the paper's figures 7, 11 and 14 from ``report.json`` alone, so any run
record can be plotted again later (``spotter plot DIR``). Every figure says how the decision
was made, what its whiskers are, and how many samples each view had.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on robots or CI
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from behaviours.viewpoint.view_record import is_degenerate_entry as is_degenerate  # noqa: E402
from orchestrator.sites.site import MAX_D_THRESHOLD_CM6  # noqa: E402

CM_PER_M = 100.0
DECISION_COLOURS = {"above": "tab:green", "below": "tab:red"}
UNDECIDED_COLOUR = "tab:orange"
WHISKERS = "box: quartiles, line: median, whiskers: min and max of the n samples"


def wrap_angles_deg(angles: list[float]) -> list[float]:
    """Angles in [0, 360) or [-180, 180), whichever keeps them closer together.

    Views either side of 0 deg (say 350 and 10) plot next to each other in [-180, 180);
    a sweep over more than half the circle stays in [0, 360).
    """
    a = [x % 360.0 for x in angles]
    b = [(x + 180.0) % 360.0 - 180.0 for x in angles]
    span = lambda xs: max(xs) - min(xs) if xs else 0.0  # noqa: E731
    # On a tie (a single view, or views a half-turn apart) prefer [-180, 180) unless they spread wide.
    return b if span(b) < span(a) or (span(b) == span(a) and span(a) < 180.0) else a


def decision_rule_text(search: dict) -> str:
    """How a view was judged 'above', in one line for a legend."""
    threshold = search.get("threshold")
    t = f"{threshold:.3g}" if isinstance(threshold, (int, float)) else "T"
    crit = search.get("criterion", "D")
    if search.get("decision_rule") == "sequential":
        x = search.get("indifference", 1.0) or 1.0
        a, b = search.get("false_above_rate"), search.get("false_below_rate")
        rates = f" (false above {a:g}, false below {b:g})" if a is not None and b is not None else ""
        zone = f"outside the indifference zone [{t}/{x:g}, {t}x{x:g}]" if x > 1 else f"at {t}"
        return f"rule: sequential test of {crit} vs {t}; error rates{rates} hold {zone}"
    return f"rule: point estimate, above when {crit} >= {t} (the paper)"


def _decision(v: dict) -> str:
    d = v.get("decision")
    if d in DECISION_COLOURS:
        return d
    return "above" if v.get("above_threshold") else d or "below"


def plot_d_by_view(report: dict, path: Path, *, title: str = "") -> Path:
    """D-optimality (cm^-6, log scale) per visited view with 95 % intervals and the threshold."""
    all_views = report.get("viewpoints") or []
    views = [v for v in all_views if not is_degenerate(v)]
    search = report.get("view_search") or {}
    threshold = search.get("threshold")
    fig, ax = plt.subplots(figsize=(8, 5.5))
    if views:
        alphas = wrap_angles_deg([v["alpha_deg"] for v in views])
        d = [v["d_optimality"] for v in views]
        if all("ci95" in v for v in views):
            lo = [v["d_optimality"] - v["ci95"][0] for v in views]
            hi = [v["ci95"][1] - v["d_optimality"] for v in views]
            ax.errorbar(
                alphas, d, yerr=[lo, hi], fmt="none", ecolor="grey", capsize=3, label="95% interval of D"
            )
        order = sorted(range(len(views)), key=lambda i: alphas[i])
        ax.plot([alphas[i] for i in order], [d[i] for i in order], color="tab:blue", alpha=0.3)
        for decision in ("above", "below", "undecided"):
            idx = [
                i
                for i, v in enumerate(views)
                if (_decision(v) if _decision(v) in DECISION_COLOURS else "undecided") == decision
            ]
            if idx:
                ax.scatter(
                    [alphas[i] for i in idx],
                    [d[i] for i in idx],
                    c=DECISION_COLOURS.get(decision, UNDECIDED_COLOUR),
                    zorder=3,
                    label=f"view decided {decision}",
                )
        for a, dv, v in zip(alphas, d, views):
            ax.annotate(f"n={v['n_samples']}", (a, dv), textcoords="offset points", xytext=(4, 4), fontsize=7)
        if len(views) <= 12:
            ax.set_xticks(sorted(set(round(a, 1) for a in alphas)))
        ax.set_xlim(min(alphas) - 10.0, max(alphas) + 10.0)
    degenerate = [v for v in all_views if is_degenerate(v)]
    for v in degenerate:
        ax.axvline(wrap_angles_deg([v["alpha_deg"]])[0], color="grey", linestyle=":", linewidth=1)
    # `spotter calibrate` sweeps with threshold 1e300 so that no view passes: no line to draw (and
    # matplotlib's log axis overflows on it). A site's threshold is at most MAX_D_THRESHOLD_CM6.
    if threshold and threshold <= MAX_D_THRESHOLD_CM6:
        ax.axhline(threshold, color="black", linestyle="--", label=f"threshold {threshold:.3g} cm$^{{-6}}$")
        x = search.get("indifference") or 1.0
        if search.get("decision_rule") == "sequential" and x > 1:
            ax.axhspan(threshold / x, threshold * x, color="grey", alpha=0.15, label="indifference zone")
    ax.set_yscale("log")
    ax.set_xlabel("view angle alpha (deg, from the first bearing)")
    ax.set_ylabel("D-optimality (cm$^{-6}$)")
    ax.set_title(title or "D-optimality per view")
    handles, labels = ax.get_legend_handles_labels()
    if degenerate:
        labels.append(f"{len(degenerate)} degenerate view(s) (no D)")
        handles.append(plt.Line2D([], [], color="grey", linestyle=":"))
    ax.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.15),
        ncol=3,
        fontsize=7,
        title=decision_rule_text(search),
        title_fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _box(p: list[float], label: str) -> dict:
    return {"whislo": p[0], "q1": p[1], "med": p[2], "q3": p[3], "whishi": p[4], "label": label, "fliers": []}


def plot_shape_errors(report: dict, path: Path, *, title: str = "") -> Path | None:
    """Box plots of (estimate - truth) per view: L1, L2, L3 and centre, in cm; None without truth."""
    truth = report.get("ground_truth") or {}
    dims = truth.get("dims_m")
    views = [v for v in report.get("viewpoints") or [] if "dims_percentiles_m" in v]
    if not dims or not views:
        return None
    alphas = wrap_angles_deg([v["alpha_deg"] for v in views])
    labels = [f"{a:.1f}°\nn={v['n_samples']}" for a, v in zip(alphas, views)]
    centre = truth.get("centre_m")
    with_centre = centre is not None and all("centre_global_percentiles_m" in v for v in views)
    panels = 4 if with_centre else 3
    fig, axes = plt.subplots(1, panels, figsize=(4 * panels, 4.5))
    for ax in axes[1:3]:
        ax.sharey(axes[0])  # the dimensions share a scale; the centre panel has its own
    for ax, (i, name) in zip(axes, enumerate(("L1", "L2", "L3"))):
        stats = [
            _box([(x - dims[i]) * CM_PER_M for x in v["dims_percentiles_m"][name]], lab)
            for v, lab in zip(views, labels)
        ]
        ax.bxp(stats, showfliers=False)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_title(f"{name} ({['length', 'width', 'height'][i]}) error")
        ax.set_xlabel("view angle alpha")
    if with_centre:
        ax = axes[3]
        for k, (axis, colour, shift) in enumerate((("x", "tab:blue", -0.18), ("y", "tab:purple", 0.18))):
            stats = [
                _box([(x - centre[k]) * CM_PER_M for x in v["centre_global_percentiles_m"][axis]], lab)
                for v, lab in zip(views, labels)
            ]
            ax.bxp(
                stats,
                positions=[j + 1 + shift for j in range(len(views))],
                widths=0.3,
                showfliers=False,
                boxprops={"color": colour},
                medianprops={"color": colour},
                manage_ticks=False,
            )
            ax.plot([], [], color=colour, label=f"centre {axis} (map frame)")
        ax.set_xticks(range(1, len(views) + 1), labels)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_title("centre error (what the grasp uses)")
        ax.set_xlabel("view angle alpha")
        ax.legend(fontsize=7, loc="best")
        ax.set_ylabel("estimate - truth (cm)")
    axes[0].set_ylabel("estimate - truth (cm)")
    fig.suptitle(
        (f"{title}: " if title else "")
        + f"Shape estimates of the {truth.get('label', 'object')} per view against the truth; {WHISKERS}",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _rectangle(x: float, y: float, length: float, width: float, yaw: float) -> list[tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [
        (length / 2, width / 2),
        (-length / 2, width / 2),
        (-length / 2, -width / 2),
        (length / 2, -width / 2),
    ]
    return [(x + c * u - s * v, y + s * u + c * v) for u, v in corners]


def _grown(corners: list[tuple[float, float]], d: float) -> list[tuple[float, float]]:
    """Outline of a convex polygon grown by ``d`` (rounded corners, 8 points each)."""
    from shapely.geometry import Polygon as Shape

    return list(Shape(corners).buffer(d, quad_segs=4).exterior.coords)


# Where a label may sit around its point, in points: right, left, above, below, the diagonals.
LABEL_OFFSETS_PT = [
    (6, -3),
    (-6, -3),
    (0, 7),
    (0, -12),
    (6, 6),
    (-6, 6),
    (6, -12),
    (-6, -12),
    (14, 14),
    (-14, -20),
]


def place_labels(ax, labels: list[tuple[str, tuple[float, float], dict]], fontsize: float = 7) -> None:
    """Annotate each (text, point, style) at the first offset where it overlaps no label placed
    before it (else where it overlaps least). Greedy on the rendered text boxes: written here
    because the few labels of a map need no optimiser (adjustText is not a dependency)."""
    renderer = ax.figure.canvas.get_renderer()
    placed: list = []
    for text, xy, style in labels:
        best, best_overlap = None, math.inf
        for dx, dy in LABEL_OFFSETS_PT:
            ann = ax.annotate(
                text,
                xy,
                textcoords="offset points",
                xytext=(dx, dy),
                ha="left" if dx > 0 else "right" if dx < 0 else "center",
                va="center",
                fontsize=fontsize,
                **style,
            )
            box = ann.get_window_extent(renderer).expanded(1.05, 1.1)
            overlap = sum(_overlap_area(box, other) for other in placed)
            if overlap < best_overlap:
                if best is not None:
                    best[0].remove()
                best, best_overlap = (ann, box), overlap
            else:
                ann.remove()
            if overlap == 0:
                break
        placed.append(best[1])


def labels_overlap(ax) -> int:
    """Pairs of the axes' text annotations whose rendered boxes overlap (a check of a figure)."""
    renderer = ax.figure.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
    return sum(_overlap_area(a, b) > 0 for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def _overlap_area(a, b) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w * h if w > 0 and h > 0 else 0.0


def view_positions(report: dict) -> list[tuple[dict, float, float]]:
    """Where the monitor stood for each measured view: (view, x_m, y_m) in the map frame.

    A view is the point of the monitor's recorded path whose bearing from the target is
    nearest the view's bearing (within 5 deg; else on its bearing at that point's distance);
    views without a target or a path are left out.
    """
    target = (report.get("target") or {}).get("centre_global_m")
    paths = report.get("paths") or {}
    monitor = next((p for name, p in paths.items() if name.startswith("monitor")), None)
    monitor = monitor or next(iter(paths.values()), None)
    if not target or not monitor:
        return []
    out = []
    for v in report.get("viewpoints") or []:
        if "bearing_deg" not in v:
            continue
        b = math.radians(v["bearing_deg"])

        def off(p: list[float], b: float = b) -> float:
            d = math.atan2(p[2] - target[1], p[1] - target[0]) - b
            return abs((d + math.pi) % (2 * math.pi) - math.pi)

        best = min(monitor, key=off)
        if off(best) <= math.radians(5.0):
            out.append((v, best[1], best[2]))
        else:  # the path was sampled too sparsely (a fast stub run): place it on its bearing
            r = math.hypot(best[1] - target[0], best[2] - target[1]) or 1.0
            out.append((v, target[0] + r * math.cos(b), target[1] + r * math.sin(b)))
    return out


def plot_map(report: dict, path: Path) -> Path:
    """Top-down map of the run: tables, objects, spots, each robot's path, the views with their D."""
    fig = map_figure(report)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def map_figure(report: dict):
    """The map of :func:`plot_map` as a matplotlib figure (the caller closes it)."""
    fig, ax = plt.subplots(figsize=(8, 7), dpi=100)
    truth = report.get("ground_truth") or {}
    labels: list[tuple[str, tuple[float, float], dict]] = []  # placed at the end, apart
    obstacles = report.get("obstacles") or truth.get("tables") or []
    grow_m = max((report.get("footprints_m") or {}).values(), default=0.0)
    for t in obstacles:
        corners = _rectangle(t["x_m"], t["y_m"], t["length_m"], t["width_m"], t["yaw_rad"])
        ax.add_patch(Polygon(corners, closed=True, facecolor="burlywood", edgecolor="saddlebrown", alpha=0.5))
        if grow_m > 0:
            ax.add_patch(
                Polygon(
                    _grown(corners, grow_m),
                    closed=True,
                    fill=False,
                    edgecolor="saddlebrown",
                    linestyle=":",
                    linewidth=0.8,
                )
            )
        labels.append((t["name"], (t["x_m"], t["y_m"] - t["width_m"] / 4), {"color": "saddlebrown"}))
    for o in truth.get("objects") or []:
        style = {"facecolor": "lightgrey", "edgecolor": "black"}
        if o["shape"] == "cylinder":
            ax.add_patch(Circle((o["x_m"], o["y_m"]), o["length_m"] / 2, **style))
        else:
            ax.add_patch(
                Polygon(
                    _rectangle(o["x_m"], o["y_m"], o["length_m"], o["width_m"], o["yaw_rad"]),
                    closed=True,
                    **style,
                )
            )
        labels.append((o["name"], (o["x_m"], o["y_m"]), {}))
    placement = report.get("placement") or {}
    for name, (x, y) in (report.get("spots") or {}).items():
        chosen = name == placement.get("spot")
        ax.add_patch(
            Circle(
                (x, y),
                0.05,
                fill=False,
                edgecolor="tab:green" if chosen else "tab:grey",
                linestyle="--",
                linewidth=2 if chosen else 1,
            )
        )
        occ = (placement.get("occupancy") or {}).get(name, "")
        labels.append(
            (f"spot {name}" + (f" ({occ})" if occ else "") + (" chosen" if chosen else ""), (x, y), {})
        )
    colours = {"monitor": "tab:blue", "manipulator": "tab:orange"}
    localised = report.get("paths") or {}
    true_paths = truth.get("paths") or {}
    if true_paths:  # the simulation knows where the robots really went: draw that
        for k, (robot, points) in enumerate(localised.items()):
            if points:
                ax.plot(
                    [p[1] for p in points],
                    [p[2] for p in points],
                    color=colours.get(robot, f"C{k + 2}"),
                    linewidth=0.8,
                    linestyle=":",
                )
    drawn = true_paths or localised
    what = "true path" if true_paths else "path"
    for k, (robot, points) in enumerate(drawn.items()):
        if not points:
            continue
        colour = colours.get(robot, f"C{k + 2}")
        xs, ys = [p[1] for p in points], [p[2] for p in points]
        ax.plot(xs, ys, color=colour, linewidth=1.2, label=f"{robot} {what} ({len(points)} poses)")
        ax.scatter(xs[:1], ys[:1], marker="o", color=colour, s=30)
        ax.scatter(xs[-1:], ys[-1:], marker="s", color=colour, s=30)
        x, y, yaw = points[-1][1:]
        ax.annotate(
            "",
            (x + 0.15 * math.cos(yaw), y + 0.15 * math.sin(yaw)),
            (x, y),
            arrowprops={"arrowstyle": "->", "color": colour},
        )
    target = report.get("target") or {}
    if target.get("centre_global_m"):
        tx, ty = target["centre_global_m"][:2]
        ax.scatter(
            [tx], [ty], marker="+", color="black", s=80, label=f"{target.get('label', 'target')} as detected"
        )
    est = ((report.get("object") or {}).get("global") or {}).get("centre_m")
    if est:
        ax.scatter(
            [est[0]], [est[1]], marker="x", color="tab:red", s=50, label="centre estimated from the view"
        )
    if truth.get("centre_m"):
        ax.scatter(
            [truth["centre_m"][0]],
            [truth["centre_m"][1]],
            marker="*",
            color="gold",
            edgecolor="black",
            s=120,
            zorder=4,
            label="true centre (simulation)",
        )
    views = [(v, x, y) for v, x, y in view_positions(report) if not is_degenerate(v)]
    if views:
        d = [v["d_optimality"] for v, _, _ in views]
        sc = ax.scatter(
            [x for _, x, _ in views],
            [y for _, _, y in views],
            c=d,
            cmap="viridis",
            norm=LogNorm(vmin=min(d), vmax=max(d)) if max(d) > min(d) else LogNorm(d[0] / 3, d[0] * 3),
            s=90,
            edgecolor="black",
            zorder=5,
            label="views visited (colour: D)",
        )
        for v, x, y in views:
            labels.append(
                (f"{wrap_angles_deg([v['alpha_deg']])[0]:.0f}°\nD={v['d_optimality']:.2g}", (x, y), {})
            )
        fig.colorbar(sc, ax=ax, label="D-optimality (cm$^{-6}$)", shrink=0.7)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.15)
    if true_paths:
        ax.plot([], [], color="grey", linewidth=0.8, linestyle=":", label="paths as localised")
    if grow_m > 0:
        ax.plot(
            [],
            [],
            color="saddlebrown",
            linewidth=0.8,
            linestyle=":",
            label=f"tables grown by {grow_m:.2f} m footprint",
        )
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m, map frame)")
    ax.grid(alpha=0.3)
    mode = report.get("mode", "")
    ax.set_title(
        f"Run map ({mode}): start o, end square" + ("" if truth.get("tables") else "; no scene truth"),
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    fig.tight_layout()
    place_labels(ax, labels)
    return fig


def search_title(search: dict) -> str:
    """'find_view, attempt 2, bottle at (0.00, 1.50) m': which search a figure is of."""
    node = str(search.get("node", "view search")).rsplit(".", 1)[-1]
    text = f"{node}, attempt {search.get('attempt', 1)}"
    target = search.get("target") or {}
    centre = target.get("centre_global_m")
    if target.get("label"):
        text += f", {target['label']}" + (f" at ({centre[0]:.2f}, {centre[1]:.2f}) m" if centre else "")
    if search.get("outcome") not in (None, "SUCCESS", "RUNNING"):
        text += f" ({search['outcome'].lower()})"
    return text


def searches(report: dict) -> list[dict]:
    """Every view search of the run (``view_searches``), or the report's single one of older records."""
    kept = report.get("view_searches") or []
    if kept:
        return kept
    return [{"viewpoints": report.get("viewpoints") or [], "view_search": report.get("view_search") or {}}]


def plot_run(report: dict, record_dir: Path) -> list[Path]:
    """Write every figure the report supports into ``record_dir``; return their paths.

    Each view search (each SweepViewpoints node, each attempt) gets its D and shape figures,
    titled with its node, attempt and target: ``d_by_view.png`` and ``shape_errors.png`` for a
    run with one search; ``d_by_view_<k>.png`` and ``shape_errors_<k>.png`` (k = 1, 2, ... in the
    order they started) for a run with several.
    """
    out = []
    all_searches = searches(report)
    # No figure without data: a tree with no view search (or a search that measured nothing) has none.
    all_searches = [s for s in all_searches if s.get("viewpoints")]
    for k, search in enumerate(all_searches, start=1):
        suffix = "" if len(all_searches) == 1 else f"_{k}"
        one = {**report, **{key: search[key] for key in ("viewpoints", "view_search") if key in search}}
        title = f"D-optimality per view: {search_title(search)}" if "node" in search else ""
        out.append(plot_d_by_view(one, record_dir / f"d_by_view{suffix}.png", title=title))
        errors = plot_shape_errors(
            one, record_dir / f"shape_errors{suffix}.png", title=title and search_title(search)
        )
        if errors is not None:
            out.append(errors)
    out.append(plot_map(report, record_dir / "map.png"))
    return out
