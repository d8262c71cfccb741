"""Start and stop the simulation's processes: the world and one agent per robot.

Each runs ``python -m orchestrator.cli`` in its own process (started fresh, never forked
from a process holding a Zenoh session), logs to the run record, and is stopped with
SIGTERM, then SIGKILL if it does not exit.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from orchestrator.errors import UserError

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENE = REPO_ROOT / "sim_stubs" / "scenes" / "paper_lab.yaml"
READY = {"world": "spotter sim-world: serving", "agent": "spotter agent: serving"}


class SimProcesses:
    """The world process and an agent process per robot, as a context manager.

    Args:
        site: site file path.
        scene: scene file path.
        robots: robot names to start agents for.
        seed: world seed (render noise, localisation error).
        log_dir: where each process's output goes.
        time_scale: simulated seconds per wall second.
    """

    def __init__(
        self,
        *,
        site: Path,
        scene: Path,
        robots: list[str],
        seed: int,
        log_dir: Path,
        time_scale: float = 10.0,
    ) -> None:
        self.site, self.scene, self.robots, self.seed, self.log_dir, self.time_scale = (
            site,
            scene,
            robots,
            seed,
            log_dir,
            time_scale,
        )
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []

    def __enter__(self) -> SimProcesses:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        common = [
            "--site",
            str(self.site),
            "--scene",
            str(self.scene),
            "--seed",
            str(self.seed),
            "--time-scale",
            str(self.time_scale),
        ]
        self._spawn("world", ["sim-world", *common])
        for robot in self.robots:
            self._spawn(robot, ["agent", robot, "--sim", *common])
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _spawn(self, name: str, args: list[str]) -> None:
        log = self.log_dir / f"sim-{name}.log"
        with log.open("w") as out:
            p = subprocess.Popen(
                [sys.executable, "-m", "orchestrator.cli", *args],
                cwd=REPO_ROOT,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.procs.append((name, p, log))

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until every process says it is serving (they connect once the router is up).

        Raises:
            UserError: a process exited or stayed silent; names it and its log.
        """
        deadline = time.monotonic() + timeout_s
        for name, p, log in self.procs:
            needle = READY["world" if name == "world" else "agent"]
            while needle not in log.read_text():
                if p.poll() is not None:
                    raise UserError(
                        str(log), "", f"simulated {name} exited with code {p.returncode}: {_tail(log)}"
                    )
                if time.monotonic() > deadline:
                    raise UserError(
                        str(log), "", f"simulated {name} not ready after {timeout_s:g} s: {_tail(log)}"
                    )
                time.sleep(0.05)

    def stop(self) -> None:
        for _, p, _ in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        for _, p, _ in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5.0)


def _tail(log: Path, lines: int = 3) -> str:
    text = log.read_text().strip().splitlines()
    return " | ".join(text[-lines:]) or "(no output)"
