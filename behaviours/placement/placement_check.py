"""Did the object land where it was put? Pure check on the monitor's observation."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from drivers.messages import ObservedObject, Vector3


@dataclass(frozen=True)
class PlacementVerdict:
    """Outcome of a placement check.

    Attributes:
        verified: True iff an object with the label is within tolerance of the target.
        error_m: horizontal distance from the target to the nearest such object, metres (inf if none).
        reason: human-readable explanation.
    """

    verified: bool
    error_m: float
    reason: str


def verify_placement(
    target: Vector3, label: str, objects: Sequence[ObservedObject], *, tolerance_m: float
) -> PlacementVerdict:
    """Check that an object labelled ``label`` lies within ``tolerance_m`` of ``target``."""
    same = [o for o in objects if o.label == label]
    if not same:
        seen = ", ".join(sorted({o.label for o in objects})) or "nothing"
        return PlacementVerdict(False, math.inf, f"no '{label}' seen at the spot (saw {seen})")
    error = min(math.hypot(o.position.x_m - target.x_m, o.position.y_m - target.y_m) for o in same)
    if error > tolerance_m:
        return PlacementVerdict(
            False,
            error,
            f"'{label}' is {error * 100:.1f} cm from the spot, tolerance {tolerance_m * 100:.1f} cm",
        )
    return PlacementVerdict(True, error, f"'{label}' at {error * 100:.1f} cm from the spot")
