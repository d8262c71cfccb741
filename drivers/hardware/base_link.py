"""Serial link to a mecanum base controller, and mecanum wheel kinematics.

**Adapter point.** The line protocol below is this project's own design so the agent can
be built and tested without hardware; Vstone's real mecanum-base protocol may differ.
Only :class:`SerialBaseLink` knows the wire format: a driver for the real controller
implements :class:`BaseLink` and nothing else changes.

Protocol (ASCII lines, NMEA style, 115200 baud)::

    $<FIELD>,<FIELD>,...*HH\\n

``HH`` is the XOR of every character between ``$`` and ``*``, two upper-case hex digits.
Lines that fail the checksum are counted and dropped; anything before a ``$`` is garbage.

Host -> base:

* ``$TWIST,<vx m/s>,<vy m/s>,<wz rad/s>`` body twist (x forward, y left, z up). The base
  watchdog-stops (zero wheel speeds) after 1 s without a TWIST, so send at >= 2 Hz.
* ``$STOP`` zero wheel speeds now.

Base -> host, streamed at a fixed rate:

* ``$ODOM,<t s>,<x m>,<y m>,<yaw rad>,<vx m/s>,<vy m/s>,<wz rad/s>,<state>`` pose in the
  base's odometry frame, body twist, ``t`` on the base's own clock; ``state`` is ``RUN``,
  ``STOP`` (stopped on request / idle) or ``WDOG`` (watchdog stop).

Wheel order everywhere: front-left, front-right, rear-left, rear-right; wheel speeds in
rad/s, positive driving the base forward; ``lx_m``/``ly_m`` are the half wheelbase and
half track (centre to wheel contact along x and y).
"""

from __future__ import annotations

import abc
import dataclasses
import math
import time
from collections.abc import Sequence

import numpy as np
import serial

from drivers.messages import wrap_angle

MAX_LINE_BYTES = 128
"""Longest accepted line, bytes; longer runs without a newline are garbage."""
WATCHDOG_TIMEOUT_S = 1.0
"""The base stops after this long without a TWIST, seconds."""
STATES = ("RUN", "STOP", "WDOG")


# ---------------------------------------------------------------------------- kinematics
def _jacobian(wheel_radius_m: float, lx_m: float, ly_m: float) -> np.ndarray:
    if wheel_radius_m <= 0 or lx_m <= 0 or ly_m <= 0:
        raise ValueError(
            f"expected positive wheel_radius_m, lx_m, ly_m; got {wheel_radius_m}, {lx_m}, {ly_m}"
        )
    k = lx_m + ly_m
    # Rows: FL, FR, RL, RR; columns: vx, vy, wz. Rollers at 45° (X pattern seen from above).
    return np.array([[1.0, -1.0, -k], [1.0, 1.0, k], [1.0, 1.0, -k], [1.0, -1.0, k]]) / wheel_radius_m


def mecanum_wheel_speeds(
    *, vx_mps: float, vy_mps: float, wz_radps: float, wheel_radius_m: float, lx_m: float, ly_m: float
) -> np.ndarray:
    """Inverse kinematics: body twist -> (4,) wheel speeds FL, FR, RL, RR in rad/s."""
    return _jacobian(wheel_radius_m, lx_m, ly_m) @ np.array([vx_mps, vy_mps, wz_radps], dtype=float)


def mecanum_body_twist(
    wheel_speeds_radps: Sequence[float], *, wheel_radius_m: float, lx_m: float, ly_m: float
) -> tuple[float, float, float]:
    """Forward kinematics: (4,) wheel speeds (rad/s) -> body twist (vx m/s, vy m/s, wz rad/s).

    Least squares over the four wheels, so inconsistent (slipping) wheel speeds give the
    best-fitting rigid twist.
    """
    w = np.asarray(wheel_speeds_radps, dtype=float).reshape(-1)
    if w.shape != (4,):
        raise ValueError(f"expected 4 wheel speeds (FL, FR, RL, RR), got {w.shape[0]}")
    twist, *_ = np.linalg.lstsq(_jacobian(wheel_radius_m, lx_m, ly_m), w, rcond=None)
    return float(twist[0]), float(twist[1]), float(twist[2])


def integrate_twist(
    pose: tuple[float, float, float], *, vx_mps: float, vy_mps: float, wz_radps: float, dt_s: float
) -> tuple[float, float, float]:
    """Exact pose after holding a constant body twist for ``dt_s`` (SE(2) exponential).

    Args:
        pose: (x m, y m, yaw rad) in the odometry frame.

    Returns:
        (x m, y m, yaw rad), yaw wrapped to [-pi, pi).
    """
    x, y, yaw = pose
    dtheta = wz_radps * dt_s
    if abs(dtheta) < 1e-9:
        a, b = dt_s, 0.5 * wz_radps * dt_s**2  # series limits of sin(θ)/w and (1-cos θ)/w
    else:
        a = math.sin(dtheta) / wz_radps
        b = (1.0 - math.cos(dtheta)) / wz_radps
    dx_body = a * vx_mps - b * vy_mps
    dy_body = b * vx_mps + a * vy_mps
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * dx_body - s * dy_body, y + s * dx_body + c * dy_body, wrap_angle(yaw + dtheta)


# ---------------------------------------------------------------------------- line protocol
def line_checksum(body: str) -> str:
    """XOR of the characters of ``body`` as two upper-case hex digits."""
    value = 0
    for ch in body.encode("ascii"):
        value ^= ch
    return f"{value:02X}"


def encode_line(fields: Sequence[str]) -> bytes:
    """``$f1,f2,...*HH\\n`` as bytes."""
    body = ",".join(fields)
    return f"${body}*{line_checksum(body)}\n".encode("ascii")


def twist_line(*, vx_mps: float, vy_mps: float, wz_radps: float) -> bytes:
    """The TWIST command line."""
    return encode_line(["TWIST", f"{vx_mps:.4f}", f"{vy_mps:.4f}", f"{wz_radps:.4f}"])


def odom_line(
    *,
    stamp_s: float,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    vx_mps: float,
    vy_mps: float,
    wz_radps: float,
    state: str,
) -> bytes:
    """The ODOM report line (what a base controller sends)."""
    return encode_line(
        [
            "ODOM",
            f"{stamp_s:.4f}",
            f"{x_m:.6f}",
            f"{y_m:.6f}",
            f"{yaw_rad:.6f}",
            f"{vx_mps:.4f}",
            f"{vy_mps:.4f}",
            f"{wz_radps:.4f}",
            state,
        ]
    )


@dataclasses.dataclass
class LineStats:
    """What the line decoder accepted and dropped."""

    lines: int = 0
    garbage_bytes: int = 0
    bad_checksum: int = 0
    overlong: int = 0


class LineDecoder:
    """Incremental decoder of ``$...*HH`` lines; returns the comma-separated fields of good lines."""

    def __init__(self) -> None:
        self.stats = LineStats()
        self._buf = bytearray()

    def reset(self) -> None:
        """Forget any partial line."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[list[str]]:
        """Append ``data``; return the fields of every complete, valid line."""
        self._buf.extend(data)
        out: list[list[str]] = []
        buf = self._buf
        while True:
            start = buf.find(b"$")
            if start < 0:
                self.stats.garbage_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.stats.garbage_bytes += start
                del buf[:start]
            end = buf.find(b"\n")
            nxt = buf.find(b"$", 1)
            if nxt >= 0 and (end < 0 or nxt < end):  # a new line began before this one ended
                self.stats.garbage_bytes += nxt
                del buf[:nxt]
                continue
            if end < 0:
                if len(buf) > MAX_LINE_BYTES:
                    self.stats.overlong += 1
                    self.stats.garbage_bytes += len(buf)
                    buf.clear()
                break
            line = bytes(buf[1:end]).rstrip(b"\r")
            del buf[: end + 1]
            fields = self._check(line)
            if fields is not None:
                out.append(fields)
        return out

    def _check(self, line: bytes) -> list[str] | None:
        try:
            text = line.decode("ascii")
        except UnicodeDecodeError:
            self.stats.bad_checksum += 1
            return None
        body, star, checksum = text.rpartition("*")
        if not star or checksum.upper() != line_checksum(body):
            self.stats.bad_checksum += 1
            return None
        self.stats.lines += 1
        return body.split(",")


# ---------------------------------------------------------------------------- link
class BaseLinkError(RuntimeError):
    """Base of every base link failure."""


class BaseLinkTimeout(BaseLinkError):
    """No odometry within the timeout."""


class BaseLinkDisconnected(BaseLinkError):
    """The serial port went away."""


@dataclasses.dataclass(frozen=True)
class Odometry:
    """One odometry report.

    Attributes:
        x_m, y_m, yaw_rad: Pose in the base's odometry frame, metres / radians.
        vx_mps, vy_mps, wz_radps: Body twist, m/s and rad/s.
        device_stamp_s: Time on the base controller's clock, seconds.
        state: ``RUN``, ``STOP`` or ``WDOG``.
        received_s: Host ``time.monotonic()`` at receipt, seconds.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    wz_radps: float
    device_stamp_s: float
    state: str
    received_s: float


class BaseLink(abc.ABC):
    """What the agent needs from a mobile base controller."""

    @abc.abstractmethod
    def connect(self, *, timeout_s: float) -> None:
        """Open the link and wait for the first odometry; raises :class:`BaseLinkError`."""

    @abc.abstractmethod
    def send_twist(self, *, vx_mps: float, vy_mps: float, wz_radps: float) -> None:
        """Command a body twist; must be repeated faster than the 1 s watchdog."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop the wheels now (best effort, never raises)."""

    @abc.abstractmethod
    def read_odometry(self, *, timeout_s: float) -> Odometry:
        """Wait for an odometry report newer than this call; raises :class:`BaseLinkTimeout`."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the port; idempotent."""

    def __enter__(self) -> BaseLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialBaseLink(BaseLink):
    """:class:`BaseLink` speaking the line protocol of this module over pyserial.

    Args:
        port_name: Serial device.
        baudrate: Bits per second.
        read_poll_s: Longest single blocking read, seconds.
        write_timeout_s: Longest blocking write, seconds.
    """

    def __init__(
        self,
        port_name: str,
        *,
        baudrate: int = 115200,
        read_poll_s: float = 0.02,
        write_timeout_s: float = 0.2,
    ) -> None:
        self.port_name = port_name
        self.baudrate = baudrate
        self.read_poll_s = read_poll_s
        self.write_timeout_s = write_timeout_s
        self.decoder = LineDecoder()
        self.malformed_lines = 0
        self._serial: serial.Serial | None = None
        self._odom: Odometry | None = None
        self._seq = 0

    def connect(self, *, timeout_s: float = 1.0) -> None:
        """Open the port and wait for the first ODOM line within ``timeout_s``."""
        if self._serial is None:
            try:
                self._serial = serial.Serial(
                    port=self.port_name,
                    baudrate=self.baudrate,
                    timeout=self.read_poll_s,
                    write_timeout=self.write_timeout_s,
                )
            except (serial.SerialException, OSError) as exc:
                raise BaseLinkDisconnected(f"cannot open base port {self.port_name}: {exc}") from exc
        self.read_odometry(timeout_s=timeout_s)

    @property
    def last_odometry(self) -> Odometry | None:
        """Most recent report, or None before the first."""
        return self._odom

    def send_twist(self, *, vx_mps: float, vy_mps: float, wz_radps: float) -> None:
        """Write one TWIST line (m/s, m/s, rad/s)."""
        for name, value in (("vx_mps", vx_mps), ("vy_mps", vy_mps), ("wz_radps", wz_radps)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        self._write(twist_line(vx_mps=vx_mps, vy_mps=vy_mps, wz_radps=wz_radps))

    def stop(self) -> None:
        """Write STOP; swallows link errors (the watchdog stops the base anyway)."""
        try:
            self._write(encode_line(["STOP"]))
        except BaseLinkError:
            pass

    def read_odometry(self, *, timeout_s: float = 0.5) -> Odometry:
        """Wait up to ``timeout_s`` for an ODOM line that arrives after this call.

        Lines already buffered were sent before the call: they update
        :attr:`last_odometry` but do not satisfy the wait.
        """
        port = self._port()
        deadline = time.monotonic() + timeout_s
        try:
            waiting = port.in_waiting
            stale = port.read(waiting) if waiting else b""
        except (serial.SerialException, OSError) as exc:
            raise BaseLinkDisconnected(f"base port {self.port_name} lost: {exc}") from exc
        for fields in self.decoder.feed(stale):
            self._dispatch(fields)
        seq = self._seq
        while True:
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError) as exc:
                raise BaseLinkDisconnected(f"base port {self.port_name} lost: {exc}") from exc
            for fields in self.decoder.feed(data):
                self._dispatch(fields)
            if self._seq > seq and self._odom is not None:
                return self._odom
            if time.monotonic() >= deadline:
                # Late bytes from this wait must not be taken for the next one's answer.
                try:
                    port.reset_input_buffer()
                except (serial.SerialException, OSError) as exc:
                    raise BaseLinkDisconnected(f"base port {self.port_name} lost: {exc}") from exc
                self.decoder.reset()
                s = self.decoder.stats
                raise BaseLinkTimeout(
                    f"no valid ODOM line from {self.port_name} within {timeout_s:.2f} s "
                    f"({s.lines} lines, {s.garbage_bytes} garbage bytes, {s.bad_checksum} bad checksums)"
                )

    def close(self) -> None:
        """Close the port; idempotent."""
        if self._serial is not None:
            try:
                self._serial.close()
            finally:
                self._serial = None

    def _port(self) -> serial.Serial:
        if self._serial is None:
            raise BaseLinkError("base link is not open; call connect() first")
        return self._serial

    def _write(self, data: bytes) -> None:
        port = self._port()
        try:
            port.write(data)
        except serial.SerialTimeoutException as exc:
            raise BaseLinkTimeout(
                f"write to {self.port_name} blocked for {self.write_timeout_s:.2f} s"
            ) from exc
        except (serial.SerialException, OSError) as exc:
            raise BaseLinkDisconnected(f"base port {self.port_name} lost: {exc}") from exc

    def _dispatch(self, fields: list[str]) -> None:
        if fields[0] != "ODOM":
            return
        try:
            if len(fields) != 9 or fields[8] not in STATES:
                raise ValueError(f"expected 9 ODOM fields ending in one of {STATES}, got {fields}")
            t, x, y, yaw, vx, vy, wz = (float(f) for f in fields[1:8])
        except ValueError:
            self.malformed_lines += 1
            return
        self._odom = Odometry(
            x_m=x,
            y_m=y,
            yaw_rad=yaw,
            vx_mps=vx,
            vy_mps=vy,
            wz_radps=wz,
            device_stamp_s=t,
            state=fields[8],
            received_s=time.monotonic(),
        )
        self._seq += 1
