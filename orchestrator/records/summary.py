"""The lines `spotter run` ends with: outcome, duration, the view chosen, the spot, and in the
simulation the estimate's error against the truth. Pure: a run report in, text out."""

from __future__ import annotations

import math


def angle_deg(value: float, *, wrap: float = 360.0) -> str:
    """An angle for people: wrapped to [0, 360) (or (-180, 180] with ``wrap=180``), rounded to
    0.1 degree, never '-0.0' nor '360.0'."""
    rounded = round(value, 1)
    if wrap == 360.0:
        rounded = round(rounded % 360.0, 1) % 360.0
    else:
        rounded = round((rounded + 180.0) % 360.0 - 180.0, 1)
        if rounded == -180.0:
            rounded = 180.0
    return f"{rounded + 0.0:.1f}°"  # + 0.0 turns -0.0 into 0.0


def _views(report: dict) -> str | None:
    views = [v for v in report.get("viewpoints") or [] if "alpha_deg" in v]
    if not views:
        return None
    chosen = report.get("chosen_viewpoint")
    rejected = sum(1 for v in views if v.get("above_threshold") is False or v.get("degenerate"))
    line = f"{len(views)} view(s) measured, {rejected} rejected"
    if chosen and chosen.get("alpha_deg") is not None:
        d = chosen.get("d_optimality")
        same = [v for v in views if v.get("alpha_deg") == chosen["alpha_deg"]]
        unit = (same[-1].get("d_unit") if same else None) or "cm^-6"  # a cylinder's D is in cm^-4
        d_text = f", D = {d:.3g} {unit}" if isinstance(d, int | float) and math.isfinite(d) else ""
        met = "" if chosen.get("threshold_met", True) else " (best view; threshold not met)"
        line += f"; chose {angle_deg(chosen['alpha_deg'])}{d_text}{met}"
    return line


def _truth(report: dict) -> str | None:
    error = (report.get("ground_truth") or {}).get("error")
    if not error:
        return None
    parts = [f"centre {100 * error['centre_horizontal_m']:.1f} cm off (horizontal)"]
    dims = error.get("dims_m")
    if dims:
        parts.append("size " + " / ".join(f"{1000 * d:+.0f}" for d in dims) + " mm (l / w / h)")
    if error.get("yaw_rad") is not None:
        parts.append(f"yaw {angle_deg(math.degrees(error['yaw_rad']), wrap=180.0)}")
    return "estimate vs truth: " + ", ".join(parts)


def summary_lines(report: dict) -> list[str]:
    """What a person reads last: one fact a line, only the facts the report has."""
    outcome = report.get("outcome", "?")
    head = f"{outcome}"
    duration = report.get("duration_s")
    if isinstance(duration, int | float):
        head += f" in {duration:.1f} s"
    if report.get("ticks") is not None:
        head += f" ({report['ticks']} ticks)"
    if report.get("failure_reason"):
        head += f": {report['failure_reason']}"
    lines = [head]
    views = _views(report)
    if views:
        lines.append(views)
    placement = report.get("placement") or {}
    if placement.get("spot") and report.get("placed_at_m") is None:
        lines.append(f"chose spot {placement['spot']}; the object was not placed")
    elif placement.get("spot"):
        line = f"placed on spot {placement['spot']}"
        verification = report.get("verification") or {}
        if verification.get("error_m") is not None:
            verdict = "verified" if report.get("verified") else "NOT verified"
            line += f", {verdict} {100 * verification['error_m']:.1f} cm from it"
        lines.append(line)
    truth = _truth(report)
    if truth:
        lines.append(truth)
    return lines
