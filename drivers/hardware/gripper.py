"""Gripper model of the AMIR 740: gripper channel angle <-> finger opening.

**Assumption, verify on hardware.** The opening is taken as linear in the gripper channel
angle between the ends of :data:`drivers.hardware.arm_link.GRIPPER_LIMITS_RAD`: the upper limit
(0.262 rad) is fully open at ``max_opening_m`` (by default the AMIR 740's stated opening,
:data:`drivers.amir740_kinematics.GRIPPER_MAX_OPENING_M`) and the lower limit (-1.047 rad) is
closed (0 m). The real linkage is not linear; a measured table can replace this class without
changing its callers.
"""

from __future__ import annotations

import dataclasses

from drivers.amir740_kinematics import GRIPPER_MAX_OPENING_M
from drivers.hardware.arm_link import GRIPPER_LIMITS_RAD


@dataclasses.dataclass(frozen=True)
class LinearGripper:
    """Finger opening linear in the gripper channel angle.

    Attributes:
        open_rad: Channel angle of the widest opening, radians.
        closed_rad: Channel angle with the fingers touching, radians.
        max_opening_m: Finger opening at ``open_rad``, metres.
    """

    open_rad: float = GRIPPER_LIMITS_RAD[1]
    closed_rad: float = GRIPPER_LIMITS_RAD[0]
    max_opening_m: float = GRIPPER_MAX_OPENING_M

    def __post_init__(self) -> None:
        if self.max_opening_m <= 0.0:
            raise ValueError(f"max_opening_m must be > 0, got {self.max_opening_m}")
        if self.open_rad == self.closed_rad:
            raise ValueError("open_rad and closed_rad must differ")

    def opening_m(self, angle_rad: float) -> float:
        """Finger opening (metres) at a channel angle (radians), clipped to [0, max_opening_m]."""
        fraction = (angle_rad - self.closed_rad) / (self.open_rad - self.closed_rad)
        return self.max_opening_m * min(1.0, max(0.0, fraction))

    def angle_rad(self, opening_m: float) -> float:
        """Channel angle (radians) giving ``opening_m`` metres, clipped to the model's range."""
        fraction = min(1.0, max(0.0, opening_m / self.max_opening_m))
        return self.closed_rad + fraction * (self.open_rad - self.closed_rad)
