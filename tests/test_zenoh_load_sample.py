"""A bounded sample of benchmarks/load_suite.py (issue 22), checking outcomes, never timings:
opposite-order claims have exactly one winner; a frozen, replaced and resumed agent steps down
and a later run finds one agent; under a flood of non-owners every owner command is accepted and
the agent's refusal log stays bounded; oversized and wrong-type messages are refused and the
robots kept. The full suite, with figures: `python benchmarks/load_suite.py`."""

from benchmarks.load_suite import bench_claims, bench_flood, bench_freeze, bench_limits
from drivers.messages import CommandState
from drivers.zenoh.agent import REFUSAL_LOG_PERIOD_S
from drivers.zenoh.wire import MAX_MESSAGE_BYTES


def test_opposite_order_claims_have_exactly_one_winner_by_canonical_order_alone(tmp_path):
    assert bench_claims(tmp_path, 3, attempts=1) == 3  # no retry: the order alone decides


def test_a_resumed_agent_replaced_meanwhile_steps_down_and_one_agent_serves(tmp_path):
    assert bench_freeze(tmp_path, 1) == (1, 1)


def test_under_a_flood_every_owner_command_is_accepted_and_refusals_are_logged_boundedly(tmp_path):
    flooders = 2
    # Flooders that bound their queries in flight (as Zenoh clients do): at Zenoh's default
    # priority, and at the owner's. An unbounded flood takes this machine's CPU from the router
    # (docs/protocol.md, Owner first); what the router caps is checked in test_zenoh_query_cap.py.
    cases = (("default", "bounded", 1), ("high", "bounded", 1))
    out = bench_flood(tmp_path, flooders, 40, cases)
    assert set(out) == set(cases)
    for accepted, lost, lines, _read_hz in out.values():
        assert (accepted, lost) == (40, 0)
        # Each flooder is one peer: at most one line per peer per period (plus the period's first).
        assert lines <= flooders * (2 + 60 / REFUSAL_LOG_PERIOD_S)


def test_oversized_and_wrong_type_messages_are_refused_and_the_robots_kept(tmp_path):
    out = bench_limits(tmp_path)
    limit_mb = MAX_MESSAGE_BYTES / 2**20
    for size in ("122 MB result", "10 MB result"):
        state, kept, rss_growth_mb = out[size]
        assert state is CommandState.RUNNING and kept  # dropped by Zenoh: the goal runs on
        assert rss_growth_mb < 4 * limit_mb
    assert out["50 MB request: agent RSS growth MB"] < 4 * limit_mb
    assert out["wrong type"] is CommandState.FAILED  # a ShapeSampleBatch where a Pose belongs
    assert out["detect after"] is CommandState.SUCCEEDED
