"""Serial link to the AMIR 740 arm controller: the :class:`ArmLink` interface and its rosserial
implementation.

The link is used from the robot agent's worker thread, never from the tick loop, so its
calls may block, but every blocking call takes a timeout and returns or raises within it.
Angles are radians and speeds rad/s on this API; the firmware's mrad and mrad/s appear
only inside :class:`RosserialArmLink`.

Channels are the firmware's six: J1..J5 (see :mod:`drivers.amir740_kinematics` for their
conventions) and the gripper.

Safety rules the implementation follows:

* Only idempotent exchanges are retried: topic negotiation and waiting for joint state.
  Motion commands are sent once; a lost one shows up as a :meth:`ArmLink.move_to` timeout.
* After a timeout the input buffer is flushed (``reset_input_buffer``) so late bytes from
  the previous exchange are not read as the answer to the next.
* On any error during a move, and on :meth:`ArmLink.emergency_stop`, the arm is commanded
  to zero speed at its last known angles and the link is marked stopped; motion commands
  are refused until :meth:`ArmLink.clear_stop`.
* DTR/RTS are never touched (they fail on ptys and some USB adapters reset on them).
"""

from __future__ import annotations

import abc
import dataclasses
import math
import time
from collections.abc import Sequence

import numpy as np
import serial

from drivers import amir740_kinematics as kin
from drivers.hardware import rosserial as rs

NUM_CHANNELS = rs.JOINT_COUNT
CHANNEL_NAMES = (*kin.JOINT_NAMES, "gripper")
GRIPPER_LIMITS_RAD = (-1.047198, 0.261799)
"""Gripper channel limits, radians (URDF ``Gripper`` joint)."""
CHANNEL_LIMITS_RAD = np.vstack([kin.JOINT_LIMITS_RAD, np.array([GRIPPER_LIMITS_RAD])])
CHANNEL_MAX_SPEED_RADPS = np.append(kin.JOINT_MAX_SPEED_RADPS, 2.0)
"""Speed limit per channel, rad/s."""

MRAD_PER_RAD = 1000.0


class ArmLinkError(RuntimeError):
    """Base of every arm link failure."""


class ArmLinkTimeout(ArmLinkError):
    """The controller did not answer in time."""


class ArmLinkDisconnected(ArmLinkError):
    """The serial port went away (cable, power, USB reset)."""


class ArmLinkStopped(ArmLinkError):
    """A motion command was refused because the link is emergency-stopped."""


class NegotiationError(ArmLinkError):
    """The controller does not offer the topics (or message versions) this driver speaks."""


@dataclasses.dataclass(frozen=True)
class JointState:
    """One joint state report.

    Attributes:
        angles_rad: (6,) J1..J5 and gripper, radians.
        velocities_radps: (6,) rad/s.
        stamp_s: Host ``time.monotonic()`` when the report arrived, seconds.
    """

    angles_rad: np.ndarray
    velocities_radps: np.ndarray
    stamp_s: float


@dataclasses.dataclass
class LinkStats:
    """Link-level counters (the decoder keeps its own in ``decoder_stats``)."""

    retries: int = 0
    timeouts: int = 0
    sensor_frames: int = 0
    commands_sent: int = 0
    heartbeats_sent: int = 0
    time_requests_answered: int = 0
    unknown_topic_frames: int = 0
    undecodable_frames: int = 0


def check_channel_targets(angles_rad: Sequence[float]) -> np.ndarray:
    """Validate six channel targets against the limits.

    Raises:
        kin.UnreachableError: naming the violations.
    """
    q = np.asarray(angles_rad, dtype=float).reshape(-1)
    if q.shape != (NUM_CHANNELS,):
        raise ValueError(f"expected {NUM_CHANNELS} targets (J1..J5, gripper) in radians, got {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"targets must be finite, got {q.tolist()}")
    problems = kin.joint_limit_violations(q[:5])
    lo, hi = GRIPPER_LIMITS_RAD
    if not lo - 1e-9 <= q[5] <= hi + 1e-9:
        problems.append(
            f"gripper = {math.degrees(q[5]):.1f}° outside [{math.degrees(lo):.1f}°, {math.degrees(hi):.1f}°]"
        )
    if problems:
        raise kin.UnreachableError("joint limits exceeded: " + "; ".join(problems))
    return q


class ArmLink(abc.ABC):
    """What the manipulator agent needs from its arm controller."""

    @abc.abstractmethod
    def connect(self, *, timeout_s: float) -> None:
        """Open the port and negotiate; raises :class:`ArmLinkError` within ``timeout_s``."""

    @abc.abstractmethod
    def negotiate(self, *, timeout_s: float) -> None:
        """(Re)learn the controller's topics; retried, bounded by ``timeout_s``."""

    @abc.abstractmethod
    def send_joint_targets(self, *, angles_rad: Sequence[float], velocities_radps: Sequence[float]) -> None:
        """Command six channel targets (radians) approached at the given speeds (rad/s, >= 0; 0 holds)."""

    @abc.abstractmethod
    def read_joint_state(self, *, timeout_s: float) -> JointState:
        """Wait for a joint state report newer than this call; raises :class:`ArmLinkTimeout`."""

    @abc.abstractmethod
    def heartbeat(self) -> None:
        """Tell the controller the host is alive (cheap; call at least every few hundred ms)."""

    @abc.abstractmethod
    def emergency_stop(self) -> bool:
        """Command zero speed at the last known angles and mark the link stopped.

        Never raises and never blocks for long. Returns True if the stop command was written.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Release the port; idempotent."""

    @property
    @abc.abstractmethod
    def stopped(self) -> bool:
        """True after an emergency stop or a lost connection, until :meth:`clear_stop`."""

    @abc.abstractmethod
    def clear_stop(self) -> None:
        """Allow motion again after an emergency stop (an operator decision)."""

    def move_to(
        self,
        joints_rad: Sequence[float],
        *,
        timeout_s: float,
        tolerance_rad: float = 0.01,
        speed_fraction: float = 1.0,
        state_timeout_s: float = 0.5,
    ) -> JointState:
        """Move all six channels to ``joints_rad`` and wait until they are there.

        Speeds are scaled so every channel arrives together, the slowest at
        ``speed_fraction`` of its limit. On timeout or any link error the arm is
        emergency-stopped before the exception propagates.

        Args:
            joints_rad: Six targets (J1..J5, gripper), radians.
            timeout_s: Upper bound on the whole call, seconds.
            tolerance_rad: Largest per-channel error that counts as arrived, radians.
            speed_fraction: 0 < f <= 1 of each channel's speed limit.
            state_timeout_s: Longest wait for one joint state report, seconds.

        Returns:
            The first joint state within tolerance.

        Raises:
            ArmLinkStopped: the link was stopped before the call.
            kin.UnreachableError: a target is outside the joint limits (nothing was sent).
            ArmLinkTimeout: not arrived within ``timeout_s`` or the controller fell silent.
            ArmLinkDisconnected: the port went away.
        """
        if not 0.0 < speed_fraction <= 1.0:
            raise ValueError(f"speed_fraction must be in (0, 1], got {speed_fraction}")
        if self.stopped:
            raise ArmLinkStopped("arm link is emergency-stopped; call clear_stop() before moving")
        target = check_channel_targets(joints_rad)
        deadline = time.monotonic() + timeout_s
        try:
            state = self.read_joint_state(
                timeout_s=max(0.0, min(state_timeout_s, deadline - time.monotonic()))
            )
            error = np.abs(target - state.angles_rad)
            if float(error.max()) <= tolerance_rad:
                return state
            # Synchronised motion: every channel takes as long as the slowest one.
            duration_s = float(np.max(error / (CHANNEL_MAX_SPEED_RADPS * speed_fraction)))
            self.send_joint_targets(angles_rad=target, velocities_radps=error / duration_s)
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    worst = int(np.argmax(error))
                    raise ArmLinkTimeout(
                        f"move_to did not arrive within {timeout_s:.2f} s: {CHANNEL_NAMES[worst]} is "
                        f"{math.degrees(float(error[worst])):.2f}° from its target (tolerance "
                        f"{math.degrees(tolerance_rad):.2f}°)"
                    )
                state = self.read_joint_state(timeout_s=min(state_timeout_s, remaining))
                error = np.abs(target - state.angles_rad)
                if float(error.max()) <= tolerance_rad:
                    return state
        except Exception:
            self.emergency_stop()
            raise

    def __enter__(self) -> ArmLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RosserialArmLink(ArmLink):
    """:class:`ArmLink` over the AMIR 740 controller's rosserial firmware (115200 baud).

    The host plays the part of ``rosserial_python``: it requests the device's topics,
    answers its time-sync requests, and sends a time message as heartbeat whenever it has
    been quiet for ``heartbeat_period_s`` (the firmware drops a host it has not heard from).
    Heartbeats go out from inside every blocking call; between calls the owner calls
    :meth:`heartbeat` or :meth:`spin` at least that often.

    Args:
        port_name: Serial device, e.g. ``/dev/ttyUSB0``.
        baudrate: Bits per second.
        read_poll_s: Longest single blocking read, seconds; bounds how far any call can
            overrun its own timeout.
        write_timeout_s: Longest blocking write, seconds.
        heartbeat_period_s: Quiet time after which the host sends a time sync, seconds.
        attempts: Tries for each idempotent exchange (negotiation, state wait).
    """

    def __init__(
        self,
        port_name: str,
        *,
        baudrate: int = 115200,
        read_poll_s: float = 0.02,
        write_timeout_s: float = 0.2,
        heartbeat_period_s: float = 0.2,
        attempts: int = 3,
    ) -> None:
        if attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {attempts}")
        self.port_name = port_name
        self.baudrate = baudrate
        self.read_poll_s = read_poll_s
        self.write_timeout_s = write_timeout_s
        self.heartbeat_period_s = heartbeat_period_s
        self.attempts = attempts
        self.decoder = rs.FrameDecoder()
        self.stats = LinkStats()
        self.device_publishers: dict[int, rs.TopicInfo] = {}
        self.device_subscribers: dict[int, rs.TopicInfo] = {}
        self.last_log: str = ""
        self._serial: serial.Serial | None = None
        self._sensor_id: int | None = None
        self._cmd_info: rs.TopicInfo | None = None
        self._state: JointState | None = None
        self._state_seq = 0
        self._msg_ctr = 0
        self._last_tx_s = 0.0
        self._stopped = False
        self._disconnected = False

    # ------------------------------------------------------------------ lifecycle
    def connect(self, *, timeout_s: float = 2.0) -> None:
        """Open the port and negotiate topics; raises :class:`ArmLinkError` within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        if self._serial is None:
            try:
                self._serial = serial.Serial(
                    port=self.port_name,
                    baudrate=self.baudrate,
                    timeout=self.read_poll_s,
                    write_timeout=self.write_timeout_s,
                )
            except (serial.SerialException, OSError) as exc:
                raise ArmLinkDisconnected(f"cannot open arm port {self.port_name}: {exc}") from exc
            self._disconnected = False
        self.negotiate(timeout_s=max(0.0, deadline - time.monotonic()))

    def negotiate(self, *, timeout_s: float = 2.0) -> None:
        """Ask for the device's topics until jointSensor and jointCmd are both announced.

        Retried up to ``attempts`` times within ``timeout_s`` (a topic request is idempotent).

        Raises:
            NegotiationError: a topic is announced with the wrong type or md5sum.
            ArmLinkTimeout: the device never announced both topics.
        """
        self._port()  # fail fast when not open
        deadline = time.monotonic() + timeout_s
        per_attempt = timeout_s / self.attempts
        self.device_publishers.clear()
        self.device_subscribers.clear()
        self._sensor_id = None
        self._cmd_info = None
        for attempt in range(self.attempts):
            if attempt:
                self.stats.retries += 1
                self._flush_input()
            self._write(rs.TOPIC_REQUEST)
            attempt_deadline = min(deadline, time.monotonic() + per_attempt)
            while time.monotonic() < attempt_deadline:
                self._pump(attempt_deadline)
                if self._sensor_id is not None and self._cmd_info is not None:
                    return
        self.stats.timeouts += 1
        missing = [
            name
            for name, found in (
                (rs.JOINT_SENSOR_TOPIC, self._sensor_id),
                (rs.JOINT_CMD_TOPIC, self._cmd_info),
            )
            if found is None
        ]
        raise ArmLinkTimeout(
            f"arm controller on {self.port_name} did not announce {', '.join(missing)} "
            f"within {timeout_s:.2f} s "
            f"({self.attempts} topic requests; {self._decoder_summary()})"
        )

    def close(self) -> None:
        """Tell the device the host is leaving (TX stop) and close the port; idempotent."""
        if self._serial is None:
            return
        try:
            if not self._disconnected:
                self._serial.write(rs.encode_frame(topic_id=rs.ID_TX_STOP))
                self._serial.flush()
        except (serial.SerialException, OSError):
            pass  # the port is going away anyway
        finally:
            try:
                self._serial.close()
            finally:
                self._serial = None

    # ------------------------------------------------------------------ commands
    @property
    def stopped(self) -> bool:
        """True after an emergency stop or a lost connection, until :meth:`clear_stop`."""
        return self._stopped

    def clear_stop(self) -> None:
        """Allow motion again (does not reconnect a lost port)."""
        self._stopped = False

    @property
    def last_state(self) -> JointState | None:
        """Most recent joint state report, or None before the first."""
        return self._state

    def send_joint_targets(self, *, angles_rad: Sequence[float], velocities_radps: Sequence[float]) -> None:
        """Send one jointCmd (never retried: it is not idempotent, the counter advances)."""
        if self._stopped:
            raise ArmLinkStopped("arm link is emergency-stopped; call clear_stop() before moving")
        target = check_channel_targets(angles_rad)
        speed = np.asarray(velocities_radps, dtype=float).reshape(-1)
        if speed.shape != (NUM_CHANNELS,) or np.any(speed < 0) or not np.all(np.isfinite(speed)):
            raise ValueError(f"expected {NUM_CHANNELS} finite speeds >= 0 in rad/s, got {speed.tolist()}")
        speed = np.minimum(speed, CHANNEL_MAX_SPEED_RADPS)
        self._send_cmd(angles_rad=target, velocities_radps=speed)

    def emergency_stop(self) -> bool:
        """Zero speed at the last known angles; marks the link stopped even if the write fails.

        Assumes the firmware's jointCmd semantics "speed 0 holds the joint" (as in Vstone's
        ros_control interface, which sends speed and target together); verify on hardware.
        """
        self._stopped = True
        if self._serial is None or self._disconnected or self._cmd_info is None:
            return False
        angles = self._state.angles_rad if self._state is not None else np.zeros(NUM_CHANNELS)
        try:
            self._send_cmd(angles_rad=angles, velocities_radps=np.zeros(NUM_CHANNELS))
        except ArmLinkError:
            return False
        return True

    def heartbeat(self) -> None:
        """Send a time sync message (the device treats it as proof the host is alive)."""
        self._write(rs.encode_frame(topic_id=rs.ID_TIME, payload=rs.time_payload(time.time())))
        self.stats.heartbeats_sent += 1

    def spin(self, *, duration_s: float) -> None:
        """Service the link for ``duration_s`` while idle: answer time requests, heartbeat, take state."""
        deadline = time.monotonic() + duration_s
        while True:
            self._pump(deadline)
            if time.monotonic() >= deadline:
                return

    def read_joint_state(self, *, timeout_s: float = 0.5) -> JointState:
        """Wait for a jointSensor report that arrives after this call starts.

        Reports already waiting in the input buffer are older than the call; they update
        :attr:`last_state` but do not satisfy the wait.

        Waiting is idempotent, so a silent attempt is retried after flushing the input and
        re-sending the topic request, up to ``attempts`` times, all within ``timeout_s``.
        """
        if self._sensor_id is None:
            raise ArmLinkError("arm link not negotiated; call connect() first")
        deadline = time.monotonic() + timeout_s
        per_attempt = timeout_s / self.attempts
        self._drain()  # reports already buffered were sent before this call: take them, but do not count them
        seq = self._state_seq
        for attempt in range(self.attempts):
            if attempt:
                # Re-requesting topics is idempotent and re-configures a device that dropped
                # us (rosserial devices stop publishing when they lose their host).
                self.stats.retries += 1
                self._flush_input()
                self._write(rs.TOPIC_REQUEST)
            attempt_deadline = min(deadline, time.monotonic() + per_attempt)
            while True:
                self._pump(attempt_deadline)
                if self._state_seq > seq and self._state is not None:
                    return self._state
                if time.monotonic() >= attempt_deadline:
                    break
        self.stats.timeouts += 1
        raise ArmLinkTimeout(
            f"no valid jointSensor report from {self.port_name} within {timeout_s:.2f} s "
            f"({self.attempts} attempts; {self._decoder_summary()})"
        )

    # ------------------------------------------------------------------ internals
    def _port(self) -> serial.Serial:
        if self._serial is None:
            raise ArmLinkError("arm link is not open; call connect() first")
        if self._disconnected:
            raise ArmLinkDisconnected(f"arm port {self.port_name} was lost; reconnect")
        return self._serial

    def _decoder_summary(self) -> str:
        d = self.decoder.stats
        return (
            f"decoder: {d.frames} frames, {d.garbage_bytes} garbage bytes, "
            f"{d.bad_length_checksum} bad length checksums, {d.bad_message_checksum} bad message checksums"
        )

    def _lost(self, exc: Exception) -> ArmLinkDisconnected:
        self._disconnected = True
        self._stopped = True  # the firmware's own watchdog halts the arm; we must not assume motion continues
        return ArmLinkDisconnected(f"arm port {self.port_name} lost: {exc}")

    def _write(self, data: bytes) -> None:
        port = self._port()
        try:
            port.write(data)
        except serial.SerialTimeoutException as exc:
            self.stats.timeouts += 1
            raise ArmLinkTimeout(
                f"write to {self.port_name} blocked for {self.write_timeout_s:.2f} s"
            ) from exc
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc
        self._last_tx_s = time.monotonic()

    def _flush_input(self) -> None:
        try:
            self._port().reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc
        self.decoder.reset()

    def _send_cmd(self, *, angles_rad: np.ndarray, velocities_radps: np.ndarray) -> None:
        if self._cmd_info is None:
            raise ArmLinkError("arm link not negotiated; call connect() first")
        self._msg_ctr = (self._msg_ctr + 1) & 0xFFFFFFFF
        cmd = rs.JointCmd(
            vel_mradps=tuple(velocities_radps * MRAD_PER_RAD),
            angle_mrad=tuple(angles_rad * MRAD_PER_RAD),
            msg_ctr=self._msg_ctr,
        )
        self._write(rs.encode_frame(topic_id=self._cmd_info.topic_id, payload=cmd.serialize()))
        self.stats.commands_sent += 1

    def _drain(self) -> None:
        """Decode and dispatch whatever is already buffered, without waiting."""
        port = self._port()
        try:
            waiting = port.in_waiting
            data = port.read(waiting) if waiting else b""
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc
        for frame in self.decoder.feed(data):
            self._dispatch(frame)

    def _pump(self, deadline: float) -> None:
        """Read what arrives before ``deadline`` (at most one poll), decode and dispatch it."""
        port = self._port()
        if time.monotonic() - self._last_tx_s >= self.heartbeat_period_s:
            self.heartbeat()
        try:
            waiting = port.in_waiting
            if time.monotonic() >= deadline and not waiting:
                return
            data = port.read(max(1, waiting))
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc
        for frame in self.decoder.feed(data):
            self._dispatch(frame)

    def _dispatch(self, frame: rs.Frame) -> None:
        try:
            if frame.topic_id in (rs.ID_PUBLISHER, rs.ID_SUBSCRIBER):
                self._on_topic_info(frame.topic_id, rs.TopicInfo.deserialize(frame.payload))
            elif frame.topic_id == rs.ID_TIME:
                # The device asks for the time; answering also keeps it configured.
                self._write(rs.encode_frame(topic_id=rs.ID_TIME, payload=rs.time_payload(time.time())))
                self.stats.time_requests_answered += 1
            elif frame.topic_id == rs.ID_LOG:
                self.last_log = frame.payload[5:].decode("utf-8", errors="replace")
            elif self._sensor_id is not None and frame.topic_id == self._sensor_id:
                msg = rs.JointSensor.deserialize(frame.payload)
                self._state = JointState(
                    angles_rad=np.asarray(msg.angle_mrad, dtype=float) / MRAD_PER_RAD,
                    velocities_radps=np.asarray(msg.vel_mradps, dtype=float) / MRAD_PER_RAD,
                    stamp_s=time.monotonic(),
                )
                self._state_seq += 1
                self.stats.sensor_frames += 1
            else:
                self.stats.unknown_topic_frames += 1
        except rs.RosserialError:
            self.stats.undecodable_frames += 1

    def _on_topic_info(self, direction: int, info: rs.TopicInfo) -> None:
        table = self.device_publishers if direction == rs.ID_PUBLISHER else self.device_subscribers
        table[info.topic_id] = info
        if direction == rs.ID_PUBLISHER and info.topic_name == rs.JOINT_SENSOR_TOPIC:
            self._check_info(info, rs.JOINT_SENSOR_TYPE, rs.JOINT_SENSOR_MD5)
            self._sensor_id = info.topic_id
        elif direction == rs.ID_SUBSCRIBER and info.topic_name == rs.JOINT_CMD_TOPIC:
            self._check_info(info, rs.JOINT_CMD_TYPE, rs.JOINT_CMD_MD5)
            if info.buffer_size < rs.HEADER_SIZE + rs.JOINT_CMD_SIZE + rs.TRAILER_SIZE:
                raise NegotiationError(
                    f"{info.topic_name}: device buffer of {info.buffer_size} bytes cannot hold a jointCmd"
                )
            self._cmd_info = info

    @staticmethod
    def _check_info(info: rs.TopicInfo, expected_type: str, expected_md5: str) -> None:
        if info.message_type != expected_type or info.md5sum != expected_md5:
            raise NegotiationError(
                f"{info.topic_name}: device offers {info.message_type} (md5 {info.md5sum}), "
                f"expected {expected_type} (md5 {expected_md5}); "
                "firmware and driver message definitions differ"
            )
