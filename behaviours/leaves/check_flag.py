"""A condition: does a blackboard flag have the expected value? Lets a tree branch on a leaf's result."""

from __future__ import annotations

from py_trees.common import Status
from py_trees.ports import BehaviourWithPorts, NoDataAvailable

from behaviours.context import LeafContext
from behaviours.ports import input_port


class CheckFlag(BehaviourWithPorts):
    """SUCCESS iff ``value`` equals ``expected``, else FAILURE; never RUNNING.

    Example: branch on the sweep's ``threshold_met`` to treat a best-effort view differently.
    """

    INPUT_PORTS = {
        "value": input_port(bool, description="The flag, usually a blackboard key like {threshold_met}."),
        "expected": input_port(bool, True, "Value that means SUCCESS."),
    }
    OUTPUT_PORTS = {}

    def __init__(
        self, name: str, *, context: LeafContext | None = None, behaviour_class_name: str | None = None
    ) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        try:
            value, expected = self.get_input("value"), self.get_input("expected")
        except NoDataAvailable as exc:
            self.feedback_message = str(exc)
            return Status.FAILURE
        self.feedback_message = f"{value} (expected {expected})"
        return Status.SUCCESS if value == expected else Status.FAILURE
