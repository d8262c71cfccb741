"""One declaration per port: type, default, description with units, and the values it accepts.

py_trees reads a leaf's ``INPUT_PORTS`` / ``OUTPUT_PORTS`` as :class:`PortInformation`; a
:class:`Port` is one, plus the rules on its values: numeric ``bounds``, text ``choices``, and
what a name ``refers_to`` (a robot or a placement spot of the site). The tree validator checks
constants in the tree file against these rules, with the file's line; the leaf checks the value
it reads at run time (a blackboard key can hold anything) with the same :meth:`Port.problem`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from py_trees.ports import PortInformation

RefersTo = Literal["robot", "spot"]


@dataclass(frozen=True)
class Port(PortInformation):
    """A py_trees port declaration with the rules on its values.

    Attributes:
        bounds: (low, high), inclusive, for numeric ports; None: any number.
        choices: the accepted values of a text port; empty: any text.
        refers_to: 'robot' (a robot of the site, of the leaf's ``ROLE``) or 'spot' (a placement
            spot, or each of a list of them); checked against the site by the validator.
    """

    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    refers_to: RefersTo | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.has_default and (problem := self.problem(self.default_value)):
            raise ValueError(f"default {self.default_value!r} breaks its own rule: {problem}")

    def problem(self, value: Any) -> str | None:
        """What is wrong with ``value`` for this port (bounds, choices), or None.

        Names are checked against the site by the validator, not here: the leaf gets a
        one-line error from its context for an unknown robot or spot.
        """
        if self.bounds is not None and not self.bounds[0] <= value <= self.bounds[1]:
            return f"expected a value in [{self.bounds[0]:g}, {self.bounds[1]:g}]"
        if self.choices and value not in self.choices:
            return f"expected one of {', '.join(self.choices)}"
        return None


def input_port(
    data_type: Any,
    default: Any = None,
    description: str = "",
    *,
    bounds: tuple[float, float] | None = None,
    choices: Sequence[str] = (),
    refers_to: RefersTo | None = None,
) -> Port:
    """An input port; required exactly when it has no default."""
    return Port(
        data_type=data_type,
        required=default is None,
        description=description,
        default_value=default,
        bounds=bounds,
        choices=tuple(choices),
        refers_to=refers_to,
    )


def output_port(data_type: Any, description: str) -> Port:
    """An output port (unwired outputs are fine: py_trees gives them a private key)."""
    return Port(data_type=data_type, required=True, description=description)


def robot_port(role: str) -> Port:
    """The ``robot`` input port of a leaf that commands a robot of ``role``."""
    return input_port(str, description=f"Name of the {role} robot in the site file.", refers_to="robot")
