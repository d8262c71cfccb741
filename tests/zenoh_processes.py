"""Start Spotter agents and orchestrators as real processes on loopback, bounded and cleaned up."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_site(tmp_path: Path, port: int, extra_zenoh: str = "", extra: str = "") -> Path:
    """The sim lab's robots and spots with a router on ``port``."""
    base = (REPO / "sites" / "sim_lab.yaml").read_text().split("zenoh:")[0]
    zen = textwrap.indent(textwrap.dedent(extra_zenoh), "  ")
    text = (
        base
        + f"zenoh:\n  prefix: spotter\n  router: tcp/127.0.0.1:{port}\n  lease_s: 1.0\n  request_timeout_s: 1.0\n{zen}\n{extra}"
    )
    path = tmp_path / "site.yaml"
    path.write_text(text)
    return path


class Proc:
    """A child process whose output goes to a file; killed at cleanup."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.log = log
        self._out = log.open("w")
        self.p = subprocess.Popen(
            [sys.executable, "-m", "orchestrator.cli", *args],
            cwd=REPO,
            stdout=self._out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def text(self) -> str:
        return self.log.read_text()

    def wait_for(self, needle: str, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if needle in self.text():
                return
            if self.p.poll() is not None:
                break
            time.sleep(0.02)
        raise AssertionError(f"'{needle}' not seen within {timeout_s} s; output:\n{self.text()}")

    def wait(self, timeout_s: float) -> int:
        return self.p.wait(timeout=timeout_s)

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.p.poll() is None:
            os.killpg(self.p.pid, sig)

    def close(self) -> None:
        self.kill()
        try:
            self.p.wait(timeout=10)
        finally:
            self._out.close()


def start_agent(tmp_path: Path, site: Path, *robots: str, extra: tuple[str, ...] = ()) -> Proc:
    proc = Proc(
        ["agent", *robots, "--site", str(site), "--stub", *extra], tmp_path / f"agent-{'-'.join(robots)}.log"
    )
    return proc
