"""The one port declaration (behaviours.ports): what py_trees, the validator and the leaf read."""

import pytest
from py_trees.ports import PortInformation

from behaviours.leaves import LEAVES
from behaviours.ports import Port, input_port


def test_a_port_without_a_default_is_required_and_one_with_a_default_is_not():
    assert input_port(str, description="x").required
    assert not input_port(float, 1.0, "x").required


def test_a_value_outside_the_bounds_is_a_problem_naming_them():
    port = input_port(float, 1.0, "Radius, metres.", bounds=(0.05, 10.0))
    assert port.problem(10.0) is None and port.problem(0.05) is None
    assert port.problem(10.5) == "expected a value in [0.05, 10]"


def test_a_value_outside_the_choices_is_a_problem_naming_them():
    port = input_port(str, "sweep", "Plan.", choices=("sweep", "symmetric"))
    assert port.problem("symmetric") is None
    assert port.problem("spiral") == "expected one of sweep, symmetric"


def test_a_default_that_breaks_its_own_rule_is_refused_where_it_is_declared():
    with pytest.raises(ValueError, match="breaks its own rule"):
        input_port(float, 20.0, "Radius, metres.", bounds=(0.05, 10.0))


def test_every_leaf_port_is_a_port_declaration_py_trees_reads():
    for cls in LEAVES.values():
        for info in [*cls.input_ports().values(), *cls.output_ports().values()]:
            assert isinstance(info, Port) and isinstance(info, PortInformation), cls.__name__


def test_every_robot_port_refers_to_a_robot():
    for cls in LEAVES.values():
        if "robot" in cls.input_ports():
            assert cls.input_ports()["robot"].refers_to == "robot", cls.__name__
