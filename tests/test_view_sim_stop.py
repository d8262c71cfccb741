"""Stop from the operator's page ends a `--sim` run: its robots are stopped at the first tick
after the page's request, and the record names the operator and says when each step happened
(the page's server got the request, the run got it, each robot's stop went out and was
acknowledged). The page's HTTP endpoint is driven directly (the browser's Stop button is
tests/test_view_page.py's); the run, its simulated world and agents, and the page are real
processes over real Zenoh. The figures (milliseconds from the request to the robots' stop, the
tick period) are benchmarks/view_stop_latency.py's."""

from __future__ import annotations

import json

from tests.page_stop import acted_at_the_first_tick, stop_events, stop_from_the_page


def test_an_operators_stop_from_the_page_stops_a_sim_runs_robots_at_the_first_tick_after_the_request(
    tmp_path,
):
    stopped = stop_from_the_page(tmp_path)
    assert stopped.returncode == 1, stopped.log[-3000:]
    record = stopped.record
    report = json.loads((record / "report.json").read_text())
    assert "stopped from the page by operator alice" in report["failure_reason"]
    stop, halt, events = stop_events(record)
    assert stop is not None and halt is not None
    assert stop["operator"] == "alice"
    assert halt["reason"] == "stopped from the page by operator alice"
    # The stop acted at the first tick after the request: that tick never ran, nor any after it.
    assert acted_at_the_first_tick(stop, halt, events)
    # Each step after the one before it: page's server, run, check, every robot's stop and its ack.
    assert set(halt["robots"]) == {"monitor", "manipulator"}
    assert stop["t_page_request_s"] <= stop["t_request_s"] <= halt["t_found_s"]
    for robot, s in halt["robots"].items():
        assert halt["t_found_s"] <= s["t_sent_s"] <= s["t_acked_s"], (robot, s)
