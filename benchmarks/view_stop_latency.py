"""Latency of Stop from the operator's page on a `--sim` run: from the moment `spotter view`'s
server receives the page's request to the moment each robot's stop goes out and its agent
acknowledges it (the robot has stopped), as the run's record stamps them (``operator_stop`` and
``halt`` in events.jsonl), against the run's tick period.

Each of ``--runs`` runs is a whole `spotter run trees/cooperative_pick_place.xml --sim` with its
own router, world and agents, watched by a `spotter view --operator alice` page, stopped at a
random moment of its first seconds (so the request falls at any phase of a tick). Prints, per
run and over all, the milliseconds from the request to the last robot's stop sent and
acknowledged, their mean with its standard error and the maximum, and the maximum as a fraction
of the tick period; and whether every stop acted at the first tick after its request.

    .venv/bin/python -m benchmarks.view_stop_latency --runs 5
"""

from __future__ import annotations

import argparse
import random
import statistics
import tempfile
from pathlib import Path

from tests.page_stop import acted_at_the_first_tick, stop_events, stop_from_the_page


def one_run(tmp: Path, rate_hz: float, delay_s: float) -> dict:
    """Start a --sim run and its page, stop it ``delay_s`` after its tree runs; the record's stamps."""
    stopped = stop_from_the_page(tmp, delay_s=delay_s, rate_hz=rate_hz)
    if stopped.returncode is None:
        raise RuntimeError("the run never ran: " + stopped.log[-2000:])
    stop, halt, events = stop_events(stopped.record)
    if stop is None or halt is None:  # the run ended by itself before the request
        return {}
    t0 = stop["t_page_request_s"]
    robots = halt["robots"].values()
    return {
        "at_first_tick": acted_at_the_first_tick(stop, halt, events),
        "to_run_ms": (stop["t_request_s"] - t0) * 1e3,
        "to_check_ms": (halt["t_found_s"] - t0) * 1e3,
        "to_sent_ms": (max(r["t_sent_s"] for r in robots) - t0) * 1e3,
        "to_acked_ms": (max(r["t_acked_s"] for r in robots) - t0) * 1e3
        if all(r.get("t_acked_s") is not None for r in robots)
        else float("nan"),
        "tick": stop["before_tick"],
    }


def _summary(name: str, values: list[float], period_ms: float) -> str:
    mean = statistics.fmean(values)
    se = statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else float("nan")
    return (
        f"{name}: mean {mean:.1f} ms (standard error {se:.1f} ms), max {max(values):.1f} ms "
        f"= {max(values) / period_ms:.2f} tick periods"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--rate", type=float, default=20.0, help="tick rate of each run, Hz (the demo's: 20)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    period_ms = 1e3 / args.rate
    results = []
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as d:
            r = one_run(Path(d), args.rate, rng.uniform(0.0, 3.0))
        if not r:
            print(f"run {i + 1}: ended before the stop; not counted")
            continue
        results.append(r)
        print(
            f"run {i + 1}: stopped before tick {r['tick']}; request -> run {r['to_run_ms']:.1f} ms, "
            f"-> its check before the tick {r['to_check_ms']:.1f} ms, "
            f"-> robots' stops sent {r['to_sent_ms']:.1f} ms, -> acknowledged {r['to_acked_ms']:.1f} ms; "
            f"at the first tick after the request: {r['at_first_tick']}"
        )
    if not results:
        raise SystemExit("no run was stopped")
    print(f"tick period {period_ms:.1f} ms ({args.rate:g} Hz); {len(results)} stopped runs")
    print(
        _summary(
            "request -> the run's check before its next tick", [r["to_check_ms"] for r in results], period_ms
        )
    )
    print(_summary("request -> robots' stops sent", [r["to_sent_ms"] for r in results], period_ms))
    print(
        _summary("request -> robots stopped (acknowledged)", [r["to_acked_ms"] for r in results], period_ms)
    )
    print(f"every stop acted at the first tick after its request: {all(r['at_first_tick'] for r in results)}")


if __name__ == "__main__":
    main()
