"""Simulated arm and base controller firmware on a pseudo-terminal, for tests without hardware.

Each stand-in owns a pty pair: a thread serves the master fd while the driver under test
opens :attr:`PtyFirmware.port_name` (the slave) with pyserial, exactly as it would open
``/dev/ttyUSB0``. The firmware speaks the same protocols as the drivers
(:mod:`drivers.hardware.rosserial` for the arm, :mod:`drivers.hardware.base_link` lines for the base).

Time: each stand-in has a :class:`SimClock` running ``time_scale`` times faster than the
wall clock; motion, publish rates and watchdogs all use it, so tests can cover seconds of
firmware time in a fraction of a second and measure timing on the firmware's own clock.

Fault injection (set from the test thread at any time):

* ``garbage_per_frame``: random bytes (0xFF included, to fake headers) before every frame.
* ``corrupt_every``: corrupt the checksum of every n-th outgoing frame (0 = off).
* ``silent``: transmit nothing (the firmware still listens and acts on commands).
* :meth:`PtyFirmware.disconnect`: close the master fd, as if the cable were pulled; the
  firmware halts its motion like a controller that lost its host.

Gripper contact (arm only): ``gripper_obstacle_m`` is an optional callback given the six
current channel angles (J1..J5, gripper; radians) that returns the width (metres) of an object
straddled by the fingers at that pose, or None. While the gripper closes onto such an object
the channel stops at the angle whose opening (:class:`drivers.hardware.gripper.LinearGripper`) equals
that width, so jointSensor reports the held opening. The stand-in knows nothing of the world:
the simulation wires the callback (tool pose = FK of J1..J5, the arm mount and the base pose
-> is an object between the fingers, and how wide is it across the closing axis?).

Threads stop cleanly: :meth:`PtyFirmware.stop` sets an event and joins with a timeout
(raising if the thread will not stop); use the stand-ins as context managers.
"""

from __future__ import annotations

import dataclasses
import os
import select
import threading
import time
import tty
from collections.abc import Callable

import numpy as np

from drivers.hardware import arm_link
from drivers.hardware import base_link as bl
from drivers.hardware import rosserial as rs
from drivers.hardware.gripper import LinearGripper

ARM_HOME_RAD = (0.0, 1.4, -2.6, 1.0, 0.0, 0.0)
"""A folded, in-limit start pose for the simulated arm (J1..J5, gripper), radians."""


class SimClock:
    """Firmware time: ``time_scale`` x wall time since construction, seconds."""

    def __init__(self, *, time_scale: float = 1.0) -> None:
        if time_scale <= 0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        self.time_scale = time_scale
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        """Current firmware time, seconds."""
        return (time.monotonic() - self._t0) * self.time_scale


class PtyFirmware:
    """A device thread on a pty master; subclasses implement the protocol.

    Args:
        time_scale: Firmware seconds per wall second.
        poll_s: Longest wait for input per loop, wall seconds (the simulation step bound).
        seed: Seed of the garbage generator.
    """

    def __init__(self, *, time_scale: float = 1.0, poll_s: float = 0.002, seed: int = 0) -> None:
        self.clock = SimClock(time_scale=time_scale)
        self.poll_s = poll_s
        self.garbage_per_frame = 0
        self.corrupt_every = 0
        self.silent = False
        self.frames_sent = 0
        self.bytes_dropped = 0
        self._rng = np.random.default_rng(seed)
        self._lock = threading.RLock()
        self._master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)  # binary-clean before pyserial opens it (no echo, no CR/LF mapping)
        os.set_blocking(self._master_fd, False)  # a full pty must never block the firmware
        self.port_name = os.ttyname(self._slave_fd)
        self._stop = threading.Event()
        self._disconnect = threading.Event()
        self.disconnected = threading.Event()
        self._thread = threading.Thread(
            target=self._run, name=f"{type(self).__name__}({self.port_name})", daemon=True
        )

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> PtyFirmware:
        """Start the device thread; returns self."""
        self._thread.start()
        return self

    def stop(self, *, timeout_s: float = 2.0) -> None:
        """Stop the thread (join with timeout) and close both fds; idempotent."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                raise RuntimeError(f"{self._thread.name} did not stop within {timeout_s} s")
        for name in ("_master_fd", "_slave_fd"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)

    def disconnect(self) -> None:
        """Pull the cable: the thread closes the master fd and halts the device."""
        self._disconnect.set()

    def __enter__(self) -> PtyFirmware:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        """True while the device thread is alive."""
        return self._thread.is_alive()

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        now = self.clock.now_s()
        with self._lock:
            self._on_start(now)
        while not self._stop.is_set():
            if self._disconnect.is_set():
                self._close_master()
                with self._lock:
                    self._on_disconnect(self.clock.now_s())
                self.disconnected.set()
                return
            try:
                ready, _, _ = select.select([self._master_fd], [], [], self.poll_s)
                data = os.read(self._master_fd, 4096) if ready else b""
            except BlockingIOError:
                data = b""
            except OSError:  # EIO: nobody has the slave open any more; keep serving
                data = b""
                self._stop.wait(self.poll_s)
            now = self.clock.now_s()
            with self._lock:
                if data:
                    self._on_bytes(data, now)
                self._step(now)

    def _close_master(self) -> None:
        fd, self._master_fd = self._master_fd, None
        if fd is not None:
            os.close(fd)

    def _send(self, data: bytes) -> None:
        """Transmit one frame/line, applying the fault switches."""
        if self.silent or self._master_fd is None:
            return
        self.frames_sent += 1
        if self.corrupt_every and self.frames_sent % self.corrupt_every == 0:
            # Flip bits in the checksum: the last byte of a frame, the last hex digit of a line.
            i = len(data) - (2 if data.endswith(b"\n") else 1)
            data = data[:i] + bytes((data[i] ^ 0x5A,)) + data[i + 1 :]
        if self.garbage_per_frame:
            garbage = self._rng.integers(0, 256, size=self.garbage_per_frame, dtype=np.uint8).tobytes()
            data = b"\xff" + garbage + data  # the leading 0xFF fakes a frame start
        try:
            os.write(self._master_fd, data)
        except BlockingIOError:
            self.bytes_dropped += len(data)  # like a UART overrun: the host was not reading

    # ------------------------------------------------------------------ protocol hooks
    def _on_start(self, now_s: float) -> None:
        """Called once in the thread before the loop."""

    def _on_bytes(self, data: bytes, now_s: float) -> None:
        raise NotImplementedError

    def _step(self, now_s: float) -> None:
        raise NotImplementedError

    def _on_disconnect(self, now_s: float) -> None:
        """Called once after the master fd was closed."""


@dataclasses.dataclass(frozen=True)
class ArmSnapshot:
    """What the simulated arm is doing (firmware units converted to radians)."""

    angles_rad: np.ndarray
    velocities_radps: np.ndarray
    configured: bool
    host_lost: bool
    commands_received: int
    missed_commands: int
    last_command: rs.JointCmd | None
    time_s: float
    gripper_contact_m: float | None = None
    """Width of the object the closing fingers last stopped on, metres; None before any contact."""

    @property
    def moving(self) -> bool:
        """True when any channel moves faster than 1 mrad/s."""
        return bool(np.any(np.abs(self.velocities_radps) > 1e-3))


class ArmFirmware(PtyFirmware):
    """The AMIR 740 controller's rosserial firmware, simulated.

    Publishes jointSensor (topic id 100) every ``publish_period_s`` once a host has
    requested topics, accepts jointCmd (subscriber id 100), asks for time every
    ``sync_period_s``, and halts the arm if it hears nothing valid from the host for
    ``host_timeout_s`` (all firmware seconds). Each channel moves toward its commanded
    angle at its commanded speed (capped at the channel's limit); speed 0 holds.

    Args:
        gripper_obstacle_m: Optional contact callback (see the module docstring): six channel
            angles (radians) -> width in metres of the object between the fingers, or None.
        gripper: Opening model used to turn that width into the channel angle where the
            fingers stop.
    """

    SENSOR_ID = rs.FIRST_USER_TOPIC_ID
    CMD_ID = rs.FIRST_USER_TOPIC_ID
    BUFFER_SIZE = 512

    def __init__(
        self,
        *,
        initial_angles_rad: tuple[float, ...] = ARM_HOME_RAD,
        publish_period_s: float = 0.05,
        sync_period_s: float = 1.0,
        host_timeout_s: float = 2.0,
        time_scale: float = 1.0,
        poll_s: float = 0.002,
        seed: int = 0,
        gripper_obstacle_m: Callable[[np.ndarray], float | None] | None = None,
        gripper: LinearGripper | None = None,
    ) -> None:
        super().__init__(time_scale=time_scale, poll_s=poll_s, seed=seed)
        self.gripper_obstacle_m = gripper_obstacle_m
        self.gripper = gripper or LinearGripper()
        self._contact_m: float | None = None
        self.publish_period_s = publish_period_s
        self.sync_period_s = sync_period_s
        self.host_timeout_s = host_timeout_s
        self.decoder = rs.FrameDecoder()
        self._angles = np.array(initial_angles_rad, dtype=float)
        self._target = self._angles.copy()
        self._speed = np.zeros(rs.JOINT_COUNT)
        self._velocity = np.zeros(rs.JOINT_COUNT)
        self._configured = False
        self._host_lost = False
        self._last_host_s = 0.0
        self._last_step_s = 0.0
        self._next_publish_s = 0.0
        self._next_sync_s = 0.0
        self._commands = 0
        self._missed = 0
        self._last_cmd: rs.JointCmd | None = None

    def snapshot(self) -> ArmSnapshot:
        """Thread-safe copy of the simulated state."""
        with self._lock:
            return ArmSnapshot(
                angles_rad=self._angles.copy(),
                velocities_radps=self._velocity.copy(),
                configured=self._configured,
                host_lost=self._host_lost,
                commands_received=self._commands,
                missed_commands=self._missed,
                last_command=self._last_cmd,
                time_s=self.clock.now_s(),
                gripper_contact_m=self._contact_m,
            )

    def _on_start(self, now_s: float) -> None:
        self._last_step_s = now_s

    def _on_bytes(self, data: bytes, now_s: float) -> None:
        for frame in self.decoder.feed(data):
            self._last_host_s = now_s
            self._host_lost = False
            if frame.topic_id == rs.ID_PUBLISHER:  # topic request
                self._announce(now_s)
            elif frame.topic_id == rs.ID_TX_STOP:
                self._configured = False
                self._hold()
            elif frame.topic_id == self.CMD_ID and self._configured:
                try:
                    cmd = rs.JointCmd.deserialize(frame.payload)
                except rs.RosserialError:
                    continue
                if self._last_cmd is not None:
                    self._missed += max(0, (cmd.msg_ctr - self._last_cmd.msg_ctr - 1) & 0xFFFFFFFF)
                self._last_cmd = cmd
                self._commands += 1
                lo, hi = arm_link.CHANNEL_LIMITS_RAD[:, 0], arm_link.CHANNEL_LIMITS_RAD[:, 1]
                self._target = np.clip(np.asarray(cmd.angle_mrad) / arm_link.MRAD_PER_RAD, lo, hi)
                self._speed = np.minimum(
                    np.abs(np.asarray(cmd.vel_mradps)) / arm_link.MRAD_PER_RAD,
                    arm_link.CHANNEL_MAX_SPEED_RADPS,
                )
            # ID_TIME and anything else only prove the host is alive.

    def _announce(self, now_s: float) -> None:
        pub = rs.TopicInfo(
            topic_id=self.SENSOR_ID,
            topic_name=rs.JOINT_SENSOR_TOPIC,
            message_type=rs.JOINT_SENSOR_TYPE,
            md5sum=rs.JOINT_SENSOR_MD5,
            buffer_size=self.BUFFER_SIZE,
        )
        sub = rs.TopicInfo(
            topic_id=self.CMD_ID,
            topic_name=rs.JOINT_CMD_TOPIC,
            message_type=rs.JOINT_CMD_TYPE,
            md5sum=rs.JOINT_CMD_MD5,
            buffer_size=self.BUFFER_SIZE,
        )
        self._send(rs.encode_frame(topic_id=rs.ID_PUBLISHER, payload=pub.serialize()))
        self._send(rs.encode_frame(topic_id=rs.ID_SUBSCRIBER, payload=sub.serialize()))
        self._send(rs.encode_frame(topic_id=rs.ID_TIME, payload=rs.serialize_time(secs=0, nsecs=0)))
        self._configured = True
        self._next_publish_s = now_s
        self._next_sync_s = now_s + self.sync_period_s

    def _hold(self) -> None:
        self._speed = np.zeros(rs.JOINT_COUNT)
        self._target = self._angles.copy()

    def _step(self, now_s: float) -> None:
        dt = now_s - self._last_step_s
        self._last_step_s = now_s
        if self._configured and now_s - self._last_host_s > self.host_timeout_s:
            self._configured = False  # rosserial devices drop a silent host and stop
            self._host_lost = True
            self._hold()
        if dt > 0:
            error = self._target - self._angles
            move = np.clip(error, -self._speed * dt, self._speed * dt)
            move[5] = self._gripper_contact_limit(move[5])
            self._angles = self._angles + move
            self._velocity = move / dt
        if not self._configured:
            return
        if now_s >= self._next_publish_s:
            self._next_publish_s = now_s + self.publish_period_s
            msg = rs.JointSensor(
                angle_mrad=tuple(self._angles * arm_link.MRAD_PER_RAD),
                vel_mradps=tuple(self._velocity * arm_link.MRAD_PER_RAD),
            )
            self._send(rs.encode_frame(topic_id=self.SENSOR_ID, payload=msg.serialize()))
        if now_s >= self._next_sync_s:
            self._next_sync_s = now_s + self.sync_period_s
            self._send(rs.encode_frame(topic_id=rs.ID_TIME, payload=rs.serialize_time(secs=0, nsecs=0)))

    def _gripper_contact_limit(self, gripper_move_rad: float) -> float:
        """Shorten a closing gripper step so the fingers stop on a straddled object."""
        closing = (gripper_move_rad != 0.0) and (gripper_move_rad > 0.0) == (
            self.gripper.closed_rad > self.gripper.open_rad
        )
        if self.gripper_obstacle_m is None or not closing:
            return gripper_move_rad
        width_m = self.gripper_obstacle_m(self._angles.copy())
        if width_m is None:
            return gripper_move_rad
        now = float(self._angles[5])
        stop_at = self.gripper.angle_rad(width_m)
        if self.gripper.opening_m(now) < width_m - 1e-9:
            return gripper_move_rad  # already narrower than the object: it is not between the fingers
        # Fingers may close up to the contact angle and no further (they press; the servo stalls).
        if abs(now + gripper_move_rad - self.gripper.open_rad) > abs(stop_at - self.gripper.open_rad):
            self._contact_m = float(width_m)
            return stop_at - now
        return gripper_move_rad

    def _on_disconnect(self, now_s: float) -> None:
        self._configured = False
        self._host_lost = True
        self._hold()
        self._velocity = np.zeros(rs.JOINT_COUNT)


@dataclasses.dataclass(frozen=True)
class BaseSnapshot:
    """What the simulated base is doing."""

    pose: tuple[float, float, float]
    wheel_speeds_radps: np.ndarray
    state: str
    last_twist_s: float | None
    watchdog_stop_s: float | None
    time_s: float


class BaseFirmware(PtyFirmware):
    """A mecanum base controller speaking :mod:`drivers.hardware.base_link`'s line protocol, simulated.

    TWIST sets wheel speeds through the inverse kinematics; the pose integrates the
    forward kinematics of those wheel speeds exactly. ODOM is streamed every
    ``publish_period_s``; ``watchdog_s`` without a TWIST zeroes the wheels (all firmware
    seconds). The geometry is illustrative, not a Vstone datasheet value.
    """

    def __init__(
        self,
        *,
        wheel_radius_m: float = 0.05,
        lx_m: float = 0.15,
        ly_m: float = 0.15,
        publish_period_s: float = 0.05,
        watchdog_s: float = bl.WATCHDOG_TIMEOUT_S,
        time_scale: float = 1.0,
        poll_s: float = 0.002,
        seed: int = 0,
    ) -> None:
        super().__init__(time_scale=time_scale, poll_s=poll_s, seed=seed)
        self.geometry = {"wheel_radius_m": wheel_radius_m, "lx_m": lx_m, "ly_m": ly_m}
        self.publish_period_s = publish_period_s
        self.watchdog_s = watchdog_s
        self.decoder = bl.LineDecoder()
        self._pose = (0.0, 0.0, 0.0)
        self._wheels = np.zeros(4)
        self._state = "STOP"
        self._last_twist_s: float | None = None
        self._watchdog_stop_s: float | None = None
        self._last_step_s = 0.0
        self._next_publish_s = 0.0

    def snapshot(self) -> BaseSnapshot:
        """Thread-safe copy of the simulated state."""
        with self._lock:
            return BaseSnapshot(
                pose=self._pose,
                wheel_speeds_radps=self._wheels.copy(),
                state=self._state,
                last_twist_s=self._last_twist_s,
                watchdog_stop_s=self._watchdog_stop_s,
                time_s=self.clock.now_s(),
            )

    def _on_start(self, now_s: float) -> None:
        self._last_step_s = now_s
        self._next_publish_s = now_s

    def _on_bytes(self, data: bytes, now_s: float) -> None:
        # Integrate up to the arrival so the new twist applies from now on.
        self._step(now_s, publish=False)
        for fields in self.decoder.feed(data):
            if fields[0] == "TWIST" and len(fields) == 4:
                try:
                    vx, vy, wz = (float(f) for f in fields[1:])
                except ValueError:
                    continue
                self._wheels = bl.mecanum_wheel_speeds(vx_mps=vx, vy_mps=vy, wz_radps=wz, **self.geometry)
                self._state = "RUN"
                self._last_twist_s = now_s
            elif fields[0] == "STOP":
                self._wheels = np.zeros(4)
                self._state = "STOP"

    def _step(self, now_s: float, *, publish: bool = True) -> None:
        t0 = self._last_step_s
        if (
            self._state == "RUN"
            and self._last_twist_s is not None
            and now_s - self._last_twist_s >= self.watchdog_s
        ):
            # Move only until the watchdog deadline, then stop: as the real controller would.
            self._integrate(t0, max(t0, self._last_twist_s + self.watchdog_s))
            self._wheels = np.zeros(4)
            self._state = "WDOG"
            self._watchdog_stop_s = now_s
        else:
            self._integrate(t0, now_s)
        self._last_step_s = now_s
        if publish and now_s >= self._next_publish_s:
            self._next_publish_s = now_s + self.publish_period_s
            vx, vy, wz = bl.mecanum_body_twist(self._wheels, **self.geometry)
            x, y, yaw = self._pose
            self._send(
                bl.odom_line(
                    stamp_s=now_s,
                    x_m=x,
                    y_m=y,
                    yaw_rad=yaw,
                    vx_mps=vx,
                    vy_mps=vy,
                    wz_radps=wz,
                    state=self._state,
                )
            )

    def _integrate(self, t0: float, t1: float) -> None:
        if t1 <= t0 or not np.any(self._wheels):
            return
        vx, vy, wz = bl.mecanum_body_twist(self._wheels, **self.geometry)
        self._pose = bl.integrate_twist(self._pose, vx_mps=vx, vy_mps=vy, wz_radps=wz, dt_s=t1 - t0)

    def _on_disconnect(self, now_s: float) -> None:
        self._wheels = np.zeros(4)
        self._state = "STOP"
