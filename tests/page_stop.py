"""Stopping a `spotter run --sim` from its operator page, and reading the stop's stamps from the
record: shared by tests/test_view_sim_stop.py (what must hold) and benchmarks/view_stop_latency.py
(how long each step takes)."""

from __future__ import annotations

import json
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from tests.zenoh_processes import START_TIMEOUT_S, Proc, free_port


@dataclass
class StoppedRun:
    record: Path
    returncode: int | None  # None when the run ended by itself before a run id was seen
    log: str


def _get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.loads(r.read())


def stop_from_the_page(tmp: Path, *, delay_s: float = 0.0, rate_hz: float | None = None) -> StoppedRun:
    """Run the task tree in the simulation watched by operator alice's page, and POST the page's Stop
    ``delay_s`` after the run shows a RUNNING node."""
    record = tmp / "rec"
    rate = ["--rate", str(rate_hz)] if rate_hz is not None else []
    run = Proc(
        ["run", "trees/cooperative_pick_place.xml", "--sim", *rate, "--record", str(record)], tmp / "run.log"
    )
    view = None
    try:
        run.wait_for("spotter view --site", timeout_s=START_TIMEOUT_S)
        port = free_port()
        view = Proc(
            ["view", "--site", str(record / "sim-site.yaml"), "--operator", "alice", "--port", str(port)],
            tmp / "view.log",
        )
        view.wait_for("spotter view: serving", timeout_s=START_TIMEOUT_S)
        base = f"http://127.0.0.1:{port}/"
        deadline = time.monotonic() + 300  # the simulation starts on a loaded machine too
        run_id = None
        while run_id is None and time.monotonic() < deadline and run.p.poll() is None:
            runs = _get(base + "api/state")["runs"]
            run_id = next(
                (k for k, r in runs.items() if r.get("alive") and "RUNNING" in r.get("status", {}).values()),
                None,
            )
            time.sleep(0.05)
        if run_id is None:
            return StoppedRun(record, None, run.text())
        time.sleep(delay_s)
        req = urllib.request.Request(base + f"api/runs/{run_id}/stop", data=b"{}", method="POST")
        with urllib.request.urlopen(req, timeout=10) as r:
            assert json.loads(r.read())["ok"]
        return StoppedRun(record, run.wait(120), run.text())
    finally:
        for p in (view, run):
            if p is not None:
                p.close()


def stop_events(record: Path) -> tuple[dict | None, dict | None, list[dict]]:
    """The record's ``operator_stop`` and ``halt`` events (None when absent) and all its events."""
    events = [json.loads(line) for line in (record / "events.jsonl").read_text().splitlines()]
    stop = next((e for e in events if e["type"] == "operator_stop"), None)
    halt = next((e for e in events if e["type"] == "halt"), None)
    return stop, halt, events


def acted_at_the_first_tick(stop: dict, halt: dict, events: list[dict]) -> bool:
    """The halt came before the first tick after the request, and no tick ran from then on."""
    return (
        halt["before_tick"] == stop["before_tick"]
        and max(e["tick"] for e in events) == stop["before_tick"] - 1
    )
