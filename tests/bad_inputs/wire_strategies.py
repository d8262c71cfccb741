"""Hypothesis strategies for agent requests: arbitrary JSON, and valid arguments with hostile
leaves (NaN, infinities, huge, negative, wrong types), so both the outer and inner checks of
every command are reached."""

from __future__ import annotations

import json
import math
import os
from typing import Any

from hypothesis import strategies as st

from drivers.messages import MAX_ANGLE_RAD, MAX_COORD_M, MAX_EXTENT_M, MAX_SAMPLES
from drivers.zenoh.wire import COMMANDS

# Examples sent to a real agent over Zenoh per profile (each is a round trip); see conftest.py.
AGENT_EXAMPLES = {"ci": 50, "fuzz": 500}[os.environ.get("HYPOTHESIS_PROFILE", "ci")]

VALID_ARGS: dict[str, dict[str, Any]] = {
    "move_base": {"target": {"frame_id": "map", "x_m": 0.5, "y_m": 2.2, "yaw_rad": -1.5}},
    "detect": {"label": "bottle"},
    "collect_shape_samples": {"label": "bottle", "n": 5},
    "observe_spot": {
        "spot": "A",
        "centre": {"frame_id": "map", "x_m": 1.2, "y_m": 0.0, "z_m": 0.25},
        "radius_m": 0.2,
    },
    "grasp": {
        "object_centre": {"frame_id": "manipulator/base", "x_m": 0.3, "y_m": 0.0, "z_m": 0.1},
        "approach_yaw_rad": 0.0,
        "closing_width_m": 0.06,
        "object_height_m": 0.2,
    },
    "place": {"target": {"frame_id": "manipulator/base", "x_m": 0.3, "y_m": 0.0, "z_m": 0.1}},
    "stop": {},
}
assert set(VALID_ARGS) == set(COMMANDS)


def _keys(d: Any) -> set[str]:
    out: set[str] = set()
    if isinstance(d, dict):
        for k, v in d.items():
            out |= {k} | _keys(v)
    return out


KEYS = sorted(set().union(*(_keys(a) for a in VALID_ARGS.values())))

hostile_numbers = st.sampled_from(
    [
        math.nan,
        math.inf,
        -math.inf,
        1e400,
        -1e400,
        1e308,
        -1e308,
        1e6,
        -1e6,
        2**64,
        -(2**63),
        0,
        -0.0,
        -1,
        1e-320,
    ]
) | st.floats(allow_nan=True, allow_infinity=True)
scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**80), max_value=2**80)
    | hostile_numbers
    | st.text(max_size=12)
    | st.sampled_from(["", "NaN", "Infinity", "1e400", "map", "bottle", "A", "x" * 300])
)
any_json = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=20,
)


def weighted(often: st.SearchStrategy, rarely: st.SearchStrategy, p_often: float = 0.8) -> st.SearchStrategy:
    """``often`` with probability ``p_often``, else ``rarely`` (``a | b`` flattens nested unions,
    which would give a single strategy a share of one in the many branches of ``any_json``)."""
    return st.floats(0.0, 1.0).flatmap(lambda u: often if u < p_often else rarely)


@st.composite
def near_valid(draw: st.DrawFn, command: str) -> dict[str, Any]:
    """The command's valid arguments with some leaves replaced, removed or added."""

    def mutate(node: Any) -> Any:
        if isinstance(node, dict):
            out = {}
            for k, v in node.items():
                roll = draw(st.integers(0, 19))  # each leaf: 5% dropped, 5% any JSON, 10% hostile
                if roll == 0:
                    continue
                out[k] = draw(any_json) if roll == 1 else draw(hostile_numbers) if roll <= 3 else mutate(v)
            if draw(st.integers(0, 19)) == 0:
                out[draw(st.sampled_from(KEYS))] = draw(any_json)
            return out
        return node

    return mutate(VALID_ARGS[command])


def requests(goal_ids: st.SearchStrategy[str]) -> st.SearchStrategy[tuple[str, str, bytes]]:
    """(robot, command, payload) for a query on <robot>/cmd/<command>.

    Mostly a goal envelope around near-valid arguments sent to a robot that serves the command
    (so that acceptance is reached); else arbitrary arguments, arbitrary JSON or bytes as the
    whole body, or a robot of the other role.
    """

    def dumps(body: Any) -> bytes:
        return json.dumps(body, allow_nan=True).encode()

    def for_command(c: str) -> st.SearchStrategy[tuple[str, str, bytes]]:
        serving = [r for r in ("monitor", "manipulator") if r in COMMANDS[c][2]]
        robot = st.sampled_from(serving) | st.sampled_from(["monitor", "manipulator"])
        envelope = st.fixed_dictionaries({"goal_id": goal_ids, "args": near_valid(c)}).map(dumps)
        other = (
            st.fixed_dictionaries({"goal_id": goal_ids, "args": any_json}).map(dumps)
            | any_json.map(dumps)
            | st.binary(max_size=64)
        )
        payload = weighted(envelope, other)
        return st.tuples(robot, st.just(c), payload)

    return st.sampled_from(sorted(COMMANDS)).flatmap(for_command)


def check_in_bounds(value: Any, key: str = "") -> None:
    """Every number of an accepted request is finite and within its physical bounds."""
    if isinstance(value, dict):
        for k, v in value.items():
            check_in_bounds(v, str(k))
    elif isinstance(value, (list, tuple)):
        for v in value:
            check_in_bounds(v, key)
    elif isinstance(value, float | int) and not isinstance(value, bool):
        assert math.isfinite(value), f"{key} = {value}"
        if key == "n":
            assert 1 <= value <= MAX_SAMPLES, f"n = {value}"
        elif key.endswith("_rad"):
            assert abs(value) <= MAX_ANGLE_RAD, f"{key} = {value}"
        elif key in ("closing_width_m", "object_height_m", "radius_m"):
            assert 0 <= value <= MAX_EXTENT_M, f"{key} = {value}"
        else:
            assert abs(value) <= MAX_COORD_M, f"{key} = {value}"
