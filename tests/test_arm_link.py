"""rosserial framing and the AMIR 740 arm link, against the simulated firmware over a real pty.

Every blocking call takes a timeout, and every wait on the firmware thread is bounded, so a
regression fails the test instead of hanging it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from drivers import amir740_kinematics as kin
from drivers.hardware import rosserial as rs
from drivers.hardware.arm_link import (
    ArmLinkDisconnected,
    ArmLinkStopped,
    ArmLinkTimeout,
    RosserialArmLink,
)
from sim_stubs.sim.firmware import ARM_HOME_RAD, ArmFirmware

TIME_SCALE = 4.0  # firmware seconds per wall second: arm moves at 4 rad/s wall time
FAR_TARGET = (1.2, 0.3, -0.5, -0.5, 1.0, 0.0)  # a long move (several firmware seconds at 10% speed)


def wait_for(predicate: Callable[[], bool], *, timeout_s: float) -> bool:
    """Poll ``predicate`` until true or ``timeout_s`` passed; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


# ------------------------------------------------------------------------------ framing
def test_frame_encoding_follows_rosserial_layout():
    frame = rs.encode_frame(topic_id=100, payload=b"\x01\x02\x03")
    assert frame[:5] == bytes([0xFF, 0xFE, 3, 0, 255 - 3])
    assert frame[5:7] == bytes([100, 0])
    assert frame[-1] == 255 - ((100 + 0 + 1 + 2 + 3) % 256)
    assert rs.TOPIC_REQUEST == b"\xff\xfe\x00\x00\xff\x00\x00\xff"


def test_frames_round_trip_through_decoder_fed_byte_by_byte():
    payloads = [(100, b""), (101, bytes(range(256)) * 2), (rs.ID_TIME, rs.time_payload(12.5))]
    stream = b"".join(rs.encode_frame(topic_id=t, payload=p) for t, p in payloads)
    decoder = rs.FrameDecoder(max_payload=1024)
    frames = []
    for i in range(len(stream)):
        frames += decoder.feed(stream[i : i + 1])
    assert [(f.topic_id, f.payload) for f in frames] == payloads
    assert decoder.stats.garbage_bytes == 0


def test_decoder_resynchronises_over_garbage_with_false_headers():
    good = rs.encode_frame(topic_id=100, payload=b"hello")
    # A false header with a valid length checksum (len 4) that swallows the real frame's start.
    false_header = bytes([0xFF, 0xFE, 4, 0, 251])
    garbage = b"\x00\x13\xff\x42" + false_header
    decoder = rs.FrameDecoder()
    frames = decoder.feed(garbage + good + b"\xff\xfe" + good)
    assert [f.payload for f in frames] == [b"hello", b"hello"]
    assert decoder.stats.garbage_bytes >= len(garbage) + 2
    assert decoder.stats.bad_message_checksum == 1  # the false frame


def test_bad_checksums_are_counted_and_skipped():
    good = rs.encode_frame(topic_id=100, payload=b"ok")
    bad_msg = bytearray(rs.encode_frame(topic_id=100, payload=b"xx"))
    bad_msg[-1] ^= 0x01
    bad_len = bytearray(rs.encode_frame(topic_id=100, payload=b"yy"))
    bad_len[4] ^= 0x01
    decoder = rs.FrameDecoder()
    frames = decoder.feed(bytes(bad_msg) + bytes(bad_len) + good)
    assert [f.payload for f in frames] == [b"ok"]
    assert decoder.stats.bad_message_checksum == 1
    assert decoder.stats.bad_length_checksum == 1


def test_oversize_length_is_rejected_without_waiting_for_its_bytes():
    decoder = rs.FrameDecoder(max_payload=64)
    huge = bytes([0xFF, 0xFE, 0x00, 0x10, 255 - 0x10])  # claims 4096 bytes
    good = rs.encode_frame(topic_id=100, payload=b"ok")
    assert [f.payload for f in decoder.feed(huge + good)] == [b"ok"]
    assert decoder.stats.oversize == 1


def test_messages_serialise_as_ros1_fixed_arrays():
    cmd = rs.JointCmd(vel_mradps=(1, 2, 3, 4, 5, 6), angle_mrad=(-1, -2, -3, -4, -5, -6), msg_ctr=7)
    raw = cmd.serialize()
    assert len(raw) == 6 * 4 + 6 * 4 + 4  # no uint32 length prefix on float32[6]
    assert rs.JointCmd.deserialize(raw) == cmd
    sensor = rs.JointSensor(angle_mrad=(0.5,) * 6, vel_mradps=(-0.25,) * 6)
    assert len(sensor.serialize()) == 48
    assert rs.JointSensor.deserialize(sensor.serialize()) == sensor
    info = rs.TopicInfo(
        topic_id=100,
        topic_name="/amir/jointCmd",
        message_type="amir_control/jointCmd",
        md5sum="ab" * 16,
        buffer_size=512,
    )
    assert rs.TopicInfo.deserialize(info.serialize()) == info
    with pytest.raises(rs.RosserialError, match="jointCmd expected 52 bytes, got 51"):
        rs.JointCmd.deserialize(raw[:-1])


def test_md5_ignores_comments_and_spacing_like_genmsg():
    with_comments = (
        "float32[6] vel # [mrad/s]\n\nfloat32[6]   angle # [mrad]\nuint32 msg_ctr # for "
        "detecting missed messages\n"
    )
    assert rs.ros_md5(with_comments) == rs.JOINT_CMD_MD5
    assert rs.ros_md5("float32[6] angle\nfloat32[6] vel") != rs.ros_md5("float32[6] vel\nfloat32[6] angle")


# ------------------------------------------------------------------------------ over a pty
@pytest.fixture
def firmware() -> Iterator[ArmFirmware]:
    fw = ArmFirmware(time_scale=TIME_SCALE)
    fw.start()
    try:
        yield fw
    finally:
        fw.stop(timeout_s=2.0)
        assert not fw.running


@pytest.fixture
def link(firmware: ArmFirmware) -> Iterator[RosserialArmLink]:
    arm = RosserialArmLink(firmware.port_name, attempts=3)
    arm.connect(timeout_s=2.0)
    try:
        yield arm
    finally:
        arm.close()


def start_long_move(link: RosserialArmLink, firmware: ArmFirmware) -> None:
    """Start a slow move and wait (bounded) until the simulated arm is moving."""
    link.send_joint_targets(angles_rad=FAR_TARGET, velocities_radps=[0.1] * 6)
    assert wait_for(lambda: firmware.snapshot().moving, timeout_s=1.0), "arm never started moving"


def assert_arm_halted(firmware: ArmFirmware) -> None:
    """The simulated arm stands still, short of FAR_TARGET."""
    assert wait_for(lambda: not firmware.snapshot().moving, timeout_s=0.5), "arm still moving"
    before = firmware.snapshot().angles_rad
    time.sleep(0.05)
    after = firmware.snapshot().angles_rad
    np.testing.assert_allclose(after, before, atol=1e-9)
    assert np.max(np.abs(after - np.array(FAR_TARGET))) > 0.1


def test_negotiation_learns_topics_over_pty(link: RosserialArmLink):
    assert link.device_publishers[100].topic_name == rs.JOINT_SENSOR_TOPIC
    assert link.device_subscribers[100].topic_name == rs.JOINT_CMD_TOPIC
    assert link.device_subscribers[100].md5sum == rs.JOINT_CMD_MD5
    state = link.read_joint_state(timeout_s=0.5)
    np.testing.assert_allclose(state.angles_rad, ARM_HOME_RAD, atol=1e-6)  # mrad -> rad at the edge


def test_grasp_sequence_of_move_to_targets_completes(link: RosserialArmLink, firmware: ArmFirmware):
    obj = np.array([0.0, 0.45, 0.12])
    down = np.array([0.0, 0.0, -1.0])
    home = np.array(ARM_HOME_RAD)
    q_pre = kin.solve_nearest(obj + [0, 0, 0.10], down, current_rad=home[:5])
    q_grasp = kin.solve_nearest(obj, down, current_rad=q_pre)
    q_lift = kin.solve_nearest(obj + [0, 0, 0.15], down, current_rad=q_grasp)
    open_rad, closed_rad = 0.2, -0.6
    sequence = [(q_pre, open_rad), (q_grasp, open_rad), (q_grasp, closed_rad), (q_lift, closed_rad)]
    for q, gripper in sequence:
        state = link.move_to([*q, gripper], timeout_s=3.0, tolerance_rad=0.005)
        np.testing.assert_allclose(state.angles_rad, [*q, gripper], atol=0.005)
    p, _ = kin.tool_position_and_approach(firmware.snapshot().angles_rad[:5])
    np.testing.assert_allclose(p, obj + [0, 0, 0.15], atol=0.005)
    snap = firmware.snapshot()
    assert snap.commands_received == len(sequence)
    assert snap.missed_commands == 0
    assert not link.stopped


def test_garbage_is_resynchronised_and_motion_completes(firmware: ArmFirmware):
    firmware.garbage_per_frame = 16
    arm = RosserialArmLink(firmware.port_name, attempts=3)
    try:
        arm.connect(timeout_s=2.0)
        target = (0.2, 1.2, -2.2, 0.8, 0.0, 0.0)
        state = arm.move_to(target, timeout_s=3.0)
        np.testing.assert_allclose(state.angles_rad, target, atol=0.01)
        assert arm.decoder.stats.garbage_bytes > 0
        assert wait_for(lambda: not firmware.snapshot().moving, timeout_s=0.5)
    finally:
        arm.close()


def test_occasional_bad_checksums_are_skipped_and_motion_completes(
    link: RosserialArmLink, firmware: ArmFirmware
):
    firmware.corrupt_every = 3
    target = (-0.2, 1.3, -2.4, 0.9, 0.3, 0.0)
    state = link.move_to(target, timeout_s=3.0)
    np.testing.assert_allclose(state.angles_rad, target, atol=0.01)
    assert link.decoder.stats.bad_message_checksum > 0


def test_persistent_bad_checksums_raise_clear_error_and_stop_the_arm(
    link: RosserialArmLink, firmware: ArmFirmware
):
    start_long_move(link, firmware)
    firmware.corrupt_every = 1
    t0 = time.monotonic()
    with pytest.raises(
        ArmLinkTimeout, match=r"no valid jointSensor report .* [1-9]\d* bad message checksums"
    ):
        link.move_to(FAR_TARGET, timeout_s=2.0, state_timeout_s=0.3)
    assert time.monotonic() - t0 < 0.3 + 0.2
    assert link.stopped
    assert wait_for(lambda: firmware.snapshot().last_command.vel_mradps == (0.0,) * 6, timeout_s=0.5), (
        "the emergency stop (zero speed) never reached the firmware"
    )
    assert_arm_halted(firmware)


def test_silence_is_retried_then_raises_and_stops_the_arm(link: RosserialArmLink, firmware: ArmFirmware):
    start_long_move(link, firmware)
    firmware.silent = True
    retries_before = link.stats.retries
    t0 = time.monotonic()
    with pytest.raises(ArmLinkTimeout, match="no valid jointSensor report"):
        link.move_to(FAR_TARGET, timeout_s=2.0, state_timeout_s=0.3)
    assert time.monotonic() - t0 < 0.3 + 0.2
    assert link.stats.retries - retries_before == link.attempts - 1
    assert link.stopped
    assert wait_for(lambda: firmware.snapshot().last_command.vel_mradps == (0.0,) * 6, timeout_s=0.5), (
        "the emergency stop (zero speed) never reached the firmware"
    )
    assert_arm_halted(firmware)


def test_disconnect_raises_and_the_arm_halts(link: RosserialArmLink, firmware: ArmFirmware):
    start_long_move(link, firmware)
    firmware.disconnect()
    assert firmware.disconnected.wait(timeout=1.0)
    t0 = time.monotonic()
    with pytest.raises(ArmLinkDisconnected, match="lost"):
        link.move_to(FAR_TARGET, timeout_s=2.0, state_timeout_s=0.3)
    assert time.monotonic() - t0 < 0.5
    assert link.stopped
    assert link.emergency_stop() is False  # nothing can be written any more, but it does not raise
    assert_arm_halted(firmware)


def test_state_read_renegotiates_after_firmware_dropped_a_silent_host(
    link: RosserialArmLink, firmware: ArmFirmware
):
    # Host says nothing for longer than the firmware's host timeout (2 s firmware time).
    time.sleep(firmware.host_timeout_s / TIME_SCALE + 0.1)
    assert not firmware.snapshot().configured
    state = link.read_joint_state(timeout_s=0.6)
    np.testing.assert_allclose(state.angles_rad, ARM_HOME_RAD, atol=1e-6)
    assert link.stats.retries >= 1
    assert firmware.snapshot().configured


def test_heartbeat_keeps_firmware_listening_while_idle(link: RosserialArmLink, firmware: ArmFirmware):
    link.spin(duration_s=firmware.host_timeout_s / TIME_SCALE + 0.1)
    snap = firmware.snapshot()
    assert snap.configured and not snap.host_lost


def test_move_to_refuses_out_of_limit_target_without_sending(link: RosserialArmLink, firmware: ArmFirmware):
    with pytest.raises(kin.UnreachableError, match=r"J2 = 150\.0°"):
        link.move_to((0.0, math.radians(150.0), -1.0, 0.0, 0.0, 0.0), timeout_s=1.0)
    assert firmware.snapshot().commands_received == 0


def test_stopped_link_refuses_motion_until_cleared(link: RosserialArmLink, firmware: ArmFirmware):
    assert link.emergency_stop() is True
    with pytest.raises(ArmLinkStopped):
        link.move_to(ARM_HOME_RAD, timeout_s=1.0)
    link.clear_stop()
    target = (0.1, 1.4, -2.6, 1.0, 0.0, 0.0)
    state = link.move_to(target, timeout_s=2.0)
    np.testing.assert_allclose(state.angles_rad, target, atol=0.01)
