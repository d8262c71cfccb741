"""Placement-spot occupancy and choice (paper §3.1).

A spot is vacant iff no object lies within ``radius_m`` of its centre (horizontal distance).
Among vacant spots the one farthest from surrounding objects is chosen; when none is vacant
the paper leaves the case open, and here it is a failure with a reason the tree can act on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from drivers.messages import ObservedObject, Vector3


class NoVacantSpot(Exception):
    """Every candidate spot is occupied; the message names them and what occupies them."""


@dataclass(frozen=True)
class SpotAssessment:
    """Occupancy of one spot.

    Attributes:
        name: spot name from the site file.
        vacant: True iff nothing is within the radius.
        nearest_m: horizontal distance to the nearest observed object, metres (inf if none).
        nearest_label: label of that object ('' if none).
    """

    name: str
    vacant: bool
    nearest_m: float
    nearest_label: str

    @property
    def occupancy(self) -> str:
        """'vacant' or 'occupied', as in the report."""
        return "vacant" if self.vacant else "occupied"


def assess_spot(
    name: str, centre: Vector3, objects: Sequence[ObservedObject], *, radius_m: float
) -> SpotAssessment:
    """Classify one spot from the objects observed around it (global frame)."""
    nearest, label = math.inf, ""
    for obj in objects:
        d = math.hypot(obj.position.x_m - centre.x_m, obj.position.y_m - centre.y_m)
        if d < nearest:
            nearest, label = d, obj.label
    return SpotAssessment(name=name, vacant=nearest > radius_m, nearest_m=nearest, nearest_label=label)


def choose_spot(assessments: Mapping[str, SpotAssessment]) -> SpotAssessment:
    """Pick the vacant spot farthest from its nearest object; ties go to the first listed.

    Raises:
        NoVacantSpot: when no spot is vacant.
    """
    vacant = [a for a in assessments.values() if a.vacant]
    if not vacant:
        detail = ", ".join(
            f"{a.name} ({a.nearest_label} at {a.nearest_m * 100:.0f} cm)" for a in assessments.values()
        )
        raise NoVacantSpot(
            f"no vacant placement spot: {detail}" if detail else "no placement spots to choose from"
        )
    return max(vacant, key=lambda a: a.nearest_m)  # max keeps the first of equals
