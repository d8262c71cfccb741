"""benchmarks/task_success.py keeps the record of every run that did not succeed, so its cause
can be read after the benchmark (a run's record lives in a temporary directory otherwise)."""

import json
from pathlib import Path

from benchmarks import task_success


def _fake_run(outcome: str):
    def run(repo, scene, seed, timeout_s, tmp: Path) -> dict:
        (tmp / "rec").mkdir()
        (tmp / "rec" / "report.json").write_text(json.dumps({"outcome": outcome}))
        return {
            "scene": scene,
            "seed": seed,
            "outcome": outcome,
            "reason": "why",
            "wall_s": 1.0,
            "output": "out",
        }

    return run


def test_a_failed_runs_record_and_output_are_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(task_success, "_run_one", _fake_run("FAILURE"))
    row = task_success.run_one(tmp_path, "paper_lab", 7, 10.0, keep=tmp_path / "kept")
    kept = tmp_path / "kept" / "paper_lab-7"
    assert row["record"] == str(kept) and "output" not in row
    assert (kept / "report.json").read_text() == json.dumps({"outcome": "FAILURE"})
    assert (kept / "benchmark-output.txt").read_text() == "out"


def test_a_successful_runs_record_is_not_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(task_success, "_run_one", _fake_run("SUCCESS"))
    row = task_success.run_one(tmp_path, "paper_lab", 7, 10.0, keep=tmp_path / "kept")
    assert "record" not in row and not (tmp_path / "kept").exists()
