"""Start Spotter agents and orchestrators as real processes on loopback, bounded and cleaned up."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

# How long a test waits for a process or a robot to come up. Generous: it bounds only a failing
# test (a dead process fails at once), and with `make test` on two workers a loaded machine
# starts a Zenoh process slowly (20 s, then 15 s, were missed in CI at load ~10).
START_TIMEOUT_S = 120.0

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def new_prefix() -> str:
    """A key prefix of the test's own, so tests never hear each other even on one router."""
    return f"t{uuid.uuid4().hex[:10]}"


def write_site(
    tmp_path: Path,
    port: int,
    extra_zenoh: str = "",
    extra: str = "",
    *,
    prefix: str | None = None,
    lease_s: float = 1.0,
) -> Path:
    """The sim lab's robots and spots with a router on ``port`` and a prefix of the test's own."""
    base = (REPO / "sites" / "sim_lab.yaml").read_text().split("zenoh:")[0]
    # A top-level key in ``extra`` replaces the lab's one-line entry (a YAML key twice is an error).
    for key in re.findall(r"^(\w+):", extra, flags=re.M):
        base = re.sub(rf"^{key}:.*\n", "", base, flags=re.M)
    zen = textwrap.indent(textwrap.dedent(extra_zenoh), "  ")
    text = base + (
        f"zenoh:\n  prefix: {prefix or new_prefix()}\n  router: tcp/127.0.0.1:{port}\n"
        f"  lease_s: {lease_s}\n  request_timeout_s: 1.0\n{zen}\n{extra}"
    )
    path = tmp_path / "site.yaml"
    path.write_text(text)
    return path


ACL_USERS = ("orchestrator", "monitor", "manipulator", "viewer", "world")


def acl_zenoh_block(operators: tuple[str, ...] = ()) -> str:
    """The site's ``zenoh:`` keys for authentication and access control with the lab's users."""
    ops = "".join(f"    {u}: {{user: {u}, password_file: {u}.pw}}\n" for u in operators)
    return (
        "access_control: true\n"
        "auth:\n"
        "  dictionary_file: users.txt\n"
        "  orchestrator: {user: orchestrator, password_file: orchestrator.pw}\n"
        "  robots:\n"
        "    monitor: {user: monitor, password_file: monitor.pw}\n"
        "    manipulator: {user: manipulator, password_file: manipulator.pw}\n"
        "  viewers:\n"
        "    viewer: {user: viewer, password_file: viewer.pw}\n"
        + (f"  operators:\n{ops}" if operators else "")
        + "  world: {user: world, password_file: world.pw}\n"
    )


def write_acl_site(
    tmp_path: Path, port: int, *, operators: tuple[str, ...] = (), extra_zenoh: str = ""
) -> Path:
    """An access-controlled lab site, its dictionary and one password file per user (``<user>-secret``),
    plus ``intruder.pw`` holding a wrong password."""
    users = (*ACL_USERS, *operators)
    (tmp_path / "users.txt").write_text("".join(f"{u}:{u}-secret\n" for u in users))
    for u in users:
        (tmp_path / f"{u}.pw").write_text(f"{u}-secret\n")
    (tmp_path / "intruder.pw").write_text("guess\n")
    return write_site(tmp_path, port, extra_zenoh=acl_zenoh_block(operators) + extra_zenoh)


def prefix_of(site: Path) -> str:
    from orchestrator.sites.site import load_site

    return load_site(site).zenoh.prefix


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

    def wait_for(self, needle: str, timeout_s: float = START_TIMEOUT_S) -> None:
        # Generous: it bounds only a failing test (a dead process fails at once), and a loaded
        # machine starts a Zenoh process slowly (20 s was missed in CI at load ~10).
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


def start_router(tmp_path: Path, site: Path, name: str = "router") -> Proc:
    """`spotter router --site SITE`, returned once it listens."""
    proc = Proc(["router", "--site", str(site)], tmp_path / f"{name}.log")
    try:
        proc.wait_for("spotter router: serving", timeout_s=20)
    except BaseException:
        proc.close()
        raise
    return proc
