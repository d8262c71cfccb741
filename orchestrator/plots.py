"""Figures of a run, from its report: D against view angle, and shape-estimate errors per view.

These reproduce the paper's figures 7, 11 and 14 from ``report.json`` alone, so any run
record can be plotted again later (``spotter plot DIR``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on robots or CI
import matplotlib.pyplot as plt  # noqa: E402

from behaviours.viewpoint.view_record import ViewRecord  # noqa: E402

CM_PER_M = 100.0


def plot_d_by_view(report: dict, path: Path, *, title: str = "") -> Path:
    """D-optimality (cm^-6, log scale) per visited view with 95 % intervals and the threshold."""
    views = [v for v in _views(report) if not v.degenerate]
    fig, ax = plt.subplots(figsize=(7, 4))
    if views:
        alphas = [v.alpha_deg for v in views]
        d = [v.d_optimality for v in views]
        lo = [v.d_optimality - v.stats.ci95[0] for v in views]
        hi = [v.stats.ci95[1] - v.d_optimality for v in views]
        colours = ["tab:green" if v.above else "tab:red" for v in views]
        ax.errorbar(alphas, d, yerr=[lo, hi], fmt="none", ecolor="grey", capsize=3, label="95% interval")
        ax.scatter(alphas, d, c=colours, zorder=3, label="D at view (green: above)")
        ax.plot(alphas, d, color="tab:blue", alpha=0.4)
    threshold = (report.get("view_search") or {}).get("threshold")
    if threshold:
        ax.axhline(threshold, color="black", linestyle="--", label=f"threshold {threshold:.3g}")
    ax.set_yscale("log")
    ax.set_xlabel("view angle alpha (deg)")
    ax.set_ylabel("D-optimality (cm$^{-6}$)")
    ax.set_title(title or "D-optimality per view")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_shape_errors(report: dict, path: Path) -> Path | None:
    """Box plots of (estimate - truth) per view for length, width, height, in cm; None without truth."""
    truth = (report.get("ground_truth") or {}).get("dims_m")
    views = [v for v in _views(report) if v.stats is not None and v.stats.dims_percentiles_m]
    if not truth or not views:
        return None
    fig, axes = plt.subplots(1, 3, figsize=(12, 4), sharey=True)
    for ax, (i, name) in zip(axes, enumerate(("L1", "L2", "L3"))):
        stats = []
        for v in views:
            p = [(x - truth[i]) * CM_PER_M for x in v.stats.dims_percentiles_m[name]]
            stats.append(
                {
                    "whislo": p[0],
                    "q1": p[1],
                    "med": p[2],
                    "q3": p[3],
                    "whishi": p[4],
                    "label": f"{v.alpha_deg:g}",
                    "fliers": [],
                }
            )
        ax.bxp(stats, showfliers=False)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_title(f"{name} ({['length', 'width', 'height'][i]}) error")
        ax.set_xlabel("view angle alpha (deg)")
    axes[0].set_ylabel("estimate - truth (cm)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _views(report: dict) -> list[ViewRecord]:
    return [ViewRecord.from_json(v) for v in report.get("viewpoints") or []]


def plot_run(report: dict, record_dir: Path) -> list[Path]:
    """Write every figure the report supports into ``record_dir``; return their paths."""
    out = [plot_d_by_view(report, record_dir / "d_by_view.png")]
    errors = plot_shape_errors(report, record_dir / "shape_errors.png")
    if errors is not None:
        out.append(errors)
    return out
