"""The paper's preliminary evaluation (§5.3): D at a few views, and a threshold to use.

The evaluation is itself a tree (detect, then visit every view of a sweep with a threshold
no view can reach), written into the run record so the record says exactly what ran.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TextIO

import numpy as np

from behaviours.viewpoint.assessment import POLICY_PORTS, ViewPolicy
from behaviours.viewpoint.view_record import ViewRecord, is_degenerate_entry
from orchestrator.bundled import example_tree
from orchestrator.errors import UserError
from orchestrator.records.run_record import leaf_progress
from orchestrator.sites.site import Site

DEFAULT_POLICY_TREE = example_tree("cooperative_pick_place.xml")
# The attributes that decide how D is measured; the calibration tree copies them from the tree.
MEASURE_PORTS = ("covariance", "canonical", "effective_n", "tails")

TEMPLATE = """<?xml version="1.0"?>
<!-- Written by `spotter calibrate`: D at views {start:g}..{end:g} deg every {step:g} deg, {n} samples each,
     measured with the policy of {policy_source}. -->
<root BTCPP_format="4" main_tree_to_execute="Calibrate">
  <BehaviorTree ID="Calibrate">
    <Sequence name="calibrate">
      <DetectTarget name="find_object" robot="{monitor}" label="{label}" target="{{target}}"/>
      <SweepViewpoints name="views" robot="{monitor}" target="{{target}}" radius_m="{radius}"
                       strategy="sweep" start_deg="{start:g}" step_deg="{step:g}" span_deg="{span:g}"
                       n_samples="{n}" decision_rule="point"
                       {measure}
                       threshold="1e300" on_no_view="best_view" observation="{{observation}}"
                       alpha_deg="{{alpha_deg}}"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def write_calibration_tree(
    path: Path,
    *,
    monitor: str,
    label: str,
    start_deg: float,
    step_deg: float,
    span_deg: float,
    n_samples: int,
    radius_m: float,
    policy: ViewPolicy | None = None,
    policy_source: str = "the defaults",
) -> Path:
    """The evaluation tree for these views (``span_deg`` includes its end: 0..90 by 30 is 4 views).

    D is measured as ``policy`` measures it (covariance, canonical order, correlation and
    tail corrections: :data:`MEASURE_PORTS`), so the suggested threshold means what the tree
    that uses ``policy`` will test.
    """
    policy = policy or ViewPolicy()
    path.write_text(
        TEMPLATE.format(
            monitor=monitor,
            label=label,
            start=start_deg,
            end=start_deg + span_deg,
            step=step_deg,
            span=span_deg,
            n=n_samples,
            radius=radius_m,
            measure=" ".join(
                f'{p}="{_xml_value(getattr(policy, POLICY_PORTS[p]))}"' for p in _leaf_ports(MEASURE_PORTS)
            ),
            policy_source=policy_source.replace("--", "- -"),
        )
    )
    return path


def _leaf_ports(ports) -> list[str]:
    # A port the leaf does not declare cannot be set in a tree either: the leaf then builds its
    # policy with ViewPolicy's default for it, which is what calibration uses too.
    from behaviours.leaves import LEAVES

    declared = LEAVES["SweepViewpoints"].INPUT_PORTS
    return [p for p in ports if p in declared]


def _xml_value(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def _parse_value(field: dataclasses.Field, text: str, where: str):
    kind = type(field.default)
    if kind is bool:
        if text.lower() not in ("true", "false"):
            raise UserError(where, "", f"expected true or false, got {text!r}")
        return text.lower() == "true"
    try:
        return kind(text)
    except ValueError:
        raise UserError(where, "", f"expected a {kind.__name__}, got {text!r}") from None


def tree_policy(tree_path: str | Path, node: str | None = None) -> tuple[ViewPolicy, str]:
    """The ViewPolicy a tree's SweepViewpoints node decides with, and a line naming it.

    Attributes the node does not set take ViewPolicy's defaults (the leaf's port defaults
    are the same). A threshold given as a blackboard reference ("{d_threshold_cm6}") is what
    calibration sets, so it is left at the default.

    Args:
        tree_path: BT.CPP XML tree file.
        node: ``name`` of the SweepViewpoints node; None: the tree's only one, or, when it has
            several, the first, provided they all measure D the same way (:data:`MEASURE_PORTS`:
            one threshold then means the same for each).

    Raises:
        UserError: unreadable tree, no such node, several that measure D differently, or a bad
            attribute.
    """
    path = Path(tree_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise UserError(str(path), "", f"cannot read the tree: {exc}") from None
    nodes = [e for e in root.iter("SweepViewpoints") if node is None or e.get("name") == node]
    names = [e.get("name", "?") for e in nodes]
    if not nodes or (node is not None and len(nodes) > 1):
        every = [e.get("name", "?") for e in root.iter("SweepViewpoints")]
        want = f"a SweepViewpoints node named {node!r}" if node else "a SweepViewpoints node"
        raise UserError(str(path), "SweepViewpoints", f"expected {want}; found {every or 'none'}")
    policies = [_node_policy(e, path) for e in nodes]
    measured = {describe_policy(p) for p in policies}
    if len(measured) > 1:
        raise UserError(
            str(path),
            "SweepViewpoints",
            f"nodes {names} measure D differently ({' | '.join(sorted(measured))}); "
            "name the one the threshold is for with --policy-node",
        )
    source = f"{path.name} node '{names[0]}'"
    if len(names) > 1:
        source += f" (and {', '.join(repr(n) for n in names[1:])}, which measure D the same way)"
    return policies[0], source


def _node_policy(element: ET.Element, path: Path) -> ViewPolicy:
    fields = {f.name: f for f in dataclasses.fields(ViewPolicy)}
    kwargs = {}
    for port, field_name in POLICY_PORTS.items():
        text = element.get(port)
        if text is None or field_name not in fields or (text.startswith("{") and text.endswith("}")):
            continue
        kwargs[field_name] = _parse_value(fields[field_name], text, f"{path}: SweepViewpoints {port}")
    policy = ViewPolicy(**kwargs)
    if policy.problems():
        raise UserError(str(path), "SweepViewpoints", "; ".join(policy.problems()))
    return policy


def uncalibrated_tails_warning(tree_path: str | Path, tail_kappa: float | None) -> str:
    """A warning when a sequential sweep of the tree will take its tail kappa from a site that
    has none calibrated ('' otherwise): the rule then assumes Gaussian camera tails, and a
    heavy-tailed camera is wrongly accepted more often than the stated rate."""
    if tail_kappa is not None:
        return ""
    try:
        root = ET.parse(Path(tree_path)).getroot()
    except (OSError, ET.ParseError):
        return ""  # the tree loader reports unreadable trees
    for e in root.iter("SweepViewpoints"):
        takes_site = e.get("tail_kappa", "{tail_kappa}") == "{tail_kappa}"
        if e.get("decision_rule") == "sequential" and e.get("tails", "true") == "true" and takes_site:
            return (
                f"SweepViewpoints '{e.get('name', '?')}' decides sequentially with tails=true, but the site "
                "has no calibration.tail_kappa, so Gaussian camera tails are assumed; on heavy-tailed "
                "estimates (t, 5 dof) the wrong-side rate is then up to 10 % instead of 5 %. Run "
                "`spotter calibrate` and put its tail_kappa in the site file."
            )
    return ""


def check_threshold_method(site: Site, site_path: str | Path) -> None:
    """Refuse a site whose threshold was calibrated with another cuboid method than its monitor
    uses: on the simulated D435 the depth method's D at clear views is 1e5-1e7 cm^-6 and the
    monocular method's 1e9-1e12 (issue 20's view study), so the threshold would decide nothing.

    Raises:
        UserError: naming the monitor's ``perception.cuboid_method`` key.
    """
    calibrated = site.calibration.cuboid_method
    if calibrated is None:
        return
    for name, robot in site.robots.items():
        method = robot.perception.cuboid_method
        if robot.role == "monitor" and method != calibrated:
            raise UserError(
                str(site_path),
                f"robots.{name}.perception.cuboid_method",
                f"is '{method}', but calibration.cuboid_method says the threshold was measured with "
                f"'{calibrated}'; run `spotter calibrate` with this method and put its figures in the "
                "site file",
            )


def describe_policy(policy: ViewPolicy) -> str:
    """How D is measured, as attributes (the part of the policy a threshold depends on)."""
    return " ".join(f"{p}={_xml_value(getattr(policy, POLICY_PORTS[p]))}" for p in MEASURE_PORTS)


def suggest_threshold(views: list[ViewRecord]) -> tuple[float, str]:
    """A threshold between the typical view and the best one, and why.

    The geometric mean of the median view's D and the best view's lower 95 % bound: a view as
    good as the best passes with confidence, a typical one does not. The paper set its
    threshold by eye from the same kind of evaluation ("considering exploration costs").
    """
    views = [v for v in views if not v.degenerate]
    if len(views) < 2:
        raise ValueError("need at least two views with a D to suggest a threshold")
    # The site's threshold is in cm^-6: a cylinder's D (over its 2 parameters, cm^-4) is mapped
    # to the paper's three at the same geometric-mean spread before it is compared or averaged.
    # A refused view (occluded, truncated, off target) is never certified: it does not set the bar.
    best = max(certifiable(views) or views, key=lambda v: _cm6(v, v.d_lower))
    median = statistics.median(v.d_three_parameter_equivalent for v in views)
    low = _cm6(best, best.d_lower)
    threshold = math.sqrt(median * low) if low > median else low
    why = (
        (
            f"geometric mean of the median view's D ({median:.3g}) and the best view's lower 95% bound "
            f"({low:.3g}, at {best.alpha_deg:g} deg)"
        )
        if low > median
        else (
            f"the best view's lower 95% bound ({low:.3g}, at {best.alpha_deg:g} deg): "
            "views are not clearly different"
        )
    )
    return threshold, why


POOLED_QUANTILE = 0.10


def certifiable(views: list[ViewRecord]) -> list[ViewRecord]:
    """The views a sweep could certify: with a D, and not refused (occluded, truncated, off target)."""
    return [v for v in views if not v.degenerate and not v.refused]


def suggest_pooled_threshold(
    placements: dict[str, list[ViewRecord]], quantile: float = POOLED_QUANTILE
) -> tuple[float, str]:
    """A threshold from evaluations at several placements of the object, and why.

    Each placement's own suggestion (:func:`suggest_threshold`) sits just below its best view:
    the best view passes it, but at one placement only, and barely (about 1.4x, inside the
    sequential test's indifference band, where a view takes hundreds of samples and goes either
    way). Where the object lies (its yaw, position and neighbours) moves the best view's D more
    than the views at one placement differ, so one placement's threshold can be out of reach at
    another. The ``quantile`` of the placements' own suggestions is one that the best view
    clears at all but that share of placements, and with margin at most of them.

    Raises:
        ValueError: fewer than two placements with two views with a D, or a quantile outside
            (0, 0.5).
    """
    if not 0.0 < quantile < 0.5:
        raise ValueError(f"quantile must be in (0, 0.5), got {quantile}")
    own = {}
    for name, views in placements.items():
        if sum(not v.degenerate for v in views) >= 2:
            own[name] = suggest_threshold(views)[0]
    if len(own) < 2:
        raise ValueError(f"{len(own)} placement(s) have two views with a D: at least two are needed to pool")
    values = sorted(own.values())
    threshold = float(np.quantile(values, quantile))  # linear interpolation between order statistics
    lowest = min(own, key=own.get)
    why = (
        f"the {quantile:.0%} quantile of {len(own)} placements' own thresholds (from {values[0]:.3g} at "
        f"{lowest} to {values[-1]:.3g}, median {statistics.median(values):.3g})"
    )
    if left_out := len(placements) - len(own):
        why += f"; {left_out} placement(s) with fewer than two views with a D left out"
    return threshold, why


def _cm6(view: ViewRecord, d: float) -> float:
    """A value of ``view``'s D (or one of its bounds) in cm^-6, as ``d_three_parameter_equivalent``."""
    return d**view.cm6_exponent


CALIBRATION_FILE = "calibration.json"


def write_calibration(
    record: Path,
    placements: dict[str, list[ViewRecord]],
    *,
    threshold_cm6: float,
    why: str,
    tail_kappa: float,
    policy: str,
    cuboid_method: str = "depth",
) -> Path:
    """The evaluation's outcome beside its run records: every placement's views and the
    suggestion, so a later calibration can pool them (``--pool``)."""
    path = record / CALIBRATION_FILE
    path.write_text(
        json.dumps(
            {
                "suggested_threshold_cm6": threshold_cm6,
                "why": why,
                "tail_kappa": tail_kappa,
                "policy": policy,
                "cuboid_method": cuboid_method,
                "placements": {name: [v.to_json() for v in views] for name, views in placements.items()},
            },
            indent=1,
        )
    )
    return path


def read_calibration(record: Path, cuboid_method: str | None = None) -> dict[str, list[ViewRecord]]:
    """The views of an earlier calibration record, by placement (named after the record).

    Reads its ``calibration.json`` or, for a record of one evaluation only, its
    ``report.json``'s viewpoints.

    Raises:
        UserError: no such record, a file that is not a calibration's, or one whose views were
            measured with another cuboid method than ``cuboid_method`` (their D cannot be pooled).
    """
    summary, report = record / CALIBRATION_FILE, record / "report.json"
    path = summary if summary.exists() else report
    try:
        data = json.loads(path.read_text())
        recorded = data.get("cuboid_method") if path == summary else None  # older records: unknown
        if cuboid_method is not None and recorded is not None and recorded != cuboid_method:
            raise UserError(
                str(path),
                "cuboid_method",
                f"views measured with the '{recorded}' method cannot be pooled with the monitor's "
                f"'{cuboid_method}' (their D differ by orders of magnitude)",
            )
        if path == summary:
            placements = {f"{record.name} {name}": views for name, views in data["placements"].items()}
        else:
            placements = {record.name: data["viewpoints"]}
        return {name: [ViewRecord.from_json(v) for v in views] for name, views in placements.items()}
    except OSError as exc:
        raise UserError(str(path), "", f"not a calibration record ({exc.strerror})") from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        key = "placements" if path == summary else "viewpoints"
        raise UserError(
            str(path), key, f"expected a calibration's views: {type(exc).__name__}: {exc}"
        ) from None


def suggest_tail_kappa(views: list[ViewRecord]) -> float:
    """The camera's elliptical kurtosis parameter: the sample-weighted mean over the views of
    each view's point estimate (the views share the camera, not the covariance, so the estimate
    is per view, see :func:`behaviours.viewpoint.look_statistic.calibrated_kappa`)."""
    pairs = [
        (v.n_samples, float((v.stats.decision_details or {}).get("kurtosis_kappa_point", 0.0)))
        for v in views
        if not v.degenerate
    ]
    total = sum(n for n, _ in pairs)
    return sum(n * k for n, k in pairs) / total if total else 0.0


def judged_against(report: dict, threshold: float) -> dict:
    """The report with each view judged against ``threshold`` by the point rule, for the figure.

    The evaluation tree's own threshold is unreachable on purpose (every view is visited), so
    its decisions are all 'below'; the figure's colours must match the suggested line.
    """
    views = []
    for v in report.get("viewpoints") or []:
        if not is_degenerate_entry(v):
            above = v["d_optimality"] >= threshold
            v = {**v, "above_threshold": above, "decision": "above" if above else "below"}
        views.append(v)
    search = {**(report.get("view_search") or {}), "decision_rule": "point", "threshold": threshold}
    return {**report, "viewpoints": views, "view_search": search}


def d_unit(view: ViewRecord) -> str:
    """The unit of ``view``'s D: cm^-2k for a shape of k parameters (a box's three edges:
    cm^-6, the paper's; a cylinder's diameter and height: cm^-4)."""
    return f"cm^-{round(6 / view.cm6_exponent)}"


def table(views: list[ViewRecord]) -> str:
    """The evaluation as printed lines: D in the unit of the shape's own parameters, and the
    same spread stated for the paper's three (what the site's d_threshold_cm6 compares with)."""
    lines = [
        f"{'alpha deg':>9s} {'n':>5s} {'D':>11s} {'unit':>6s} {'95% interval':>25s} {'log10 D':>8s} "
        f"{'as cm^-6':>11s}"
    ]
    for v in views:
        if v.degenerate:
            lines.append(f"{v.alpha_deg:9.1f} {v.n_samples:5d} degenerate: {v.reason}")
            continue
        lo, hi = v.stats.ci95
        interval = f"[{lo:.3g}, {hi:.3g}]"
        lines.append(
            f"{v.alpha_deg:9.1f} {v.n_samples:5d} {v.d_optimality:11.4g} {d_unit(v):>6s} {interval:>25s} "
            f"{v.stats.log10_d:8.2f} {v.d_three_parameter_equivalent:11.4g}"
            + (f"  refused: {v.refused}" if v.refused else "")
        )
    return "\n".join(lines)


def threshold_in_shape_units(views: list[ViewRecord], threshold_cm6: float) -> str:
    """What a threshold stated in cm^-6 (the site's) is for the evaluated shape, as a sentence
    ('' for a box, whose D is in cm^-6 already). The sweep maps it as
    :func:`behaviours.viewpoint.optimality.threshold_for` does: T^(k/3), the same geometric-mean
    spread over k parameters."""
    shaped = [v for v in views if not v.degenerate and v.cm6_exponent != 1.0]
    if not shaped:
        return ""
    v = shaped[0]
    k = round(3 / v.cm6_exponent)
    names = ", ".join((v.stats.decision_details or {}).get("parameters") or ())
    return (
        f"the {v.stats.decision_details.get('primitive', 'shape')}'s D is over its {k} parameters ({names}), "
        f"in {d_unit(v)}: a sweep compares its views with {threshold_cm6:.3g}^({k}/3) = "
        f"{threshold_cm6 ** (k / 3):.3g} {d_unit(v)}"
    )


class ProgressLines:
    """``on_tick`` for the evaluation: a line per finished view (its D) and, while a view is
    sampled, a line every ``period_s`` with the samples so far, so a run of many minutes is
    never silent.

    Args:
        n_views: views the evaluation visits.
        stream: where the lines go (stderr by default: stdout carries the results).
        period_s: seconds between progress lines of one view.
        placement: which evaluation of several this is (e.g. "seed 3"), said on every line.
    """

    def __init__(
        self, n_views: int, stream: TextIO | None = None, period_s: float = 10.0, placement: str = ""
    ) -> None:
        self.n_views = int(n_views)
        self.placement = f"{placement}: " if placement else ""
        self.stream = stream or sys.stderr
        self.period_s = float(period_s)
        self.started = time.monotonic()
        self._views_done = 0
        self._last = -math.inf
        self._last_text = ""

    def _line(self, text: str) -> None:
        print(
            f"spotter calibrate: [{time.monotonic() - self.started:6.0f} s] {self.placement}{text}",
            file=self.stream,
            flush=True,
        )

    def __call__(self, tick: int, root, changes: list[dict], report: dict) -> None:
        views = report.get("viewpoints") or []
        for v in views[self._views_done :]:
            self._views_done += 1
            unit = v.get("d_unit", "cm^-6")
            d = "degenerate" if is_degenerate_entry(v) else f"D = {v['d_optimality']:.3g} {unit}"
            self._line(
                f"view {self._views_done}/{self.n_views} (alpha {v['alpha_deg']:.0f} deg) done: "
                f"{v['n_samples']} samples, {d}"
            )
        now = time.monotonic()
        if now - self._last < self.period_s:
            return
        for node in root.iterate():
            if node.children or node.status.name != "RUNNING":
                continue
            progress = leaf_progress(node)
            text = node.feedback_message or node.name
            if progress is not None:
                done = f"{progress.done:.0f}/{progress.total:.0f} {progress.unit}"
                text = f"{text} [{progress.fraction:4.0%}: {done}]"
            text = f"view {min(self._views_done + 1, self.n_views)}/{self.n_views}: {text}"
            if text != self._last_text or progress is not None:
                self._last, self._last_text = now, text
                self._line(text)
