"""Mecanum kinematics and the base line protocol, against the simulated base over a real pty."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from drivers.hardware import base_link as bl
from drivers.messages import wrap_angle
from sim_stubs.sim.firmware import BaseFirmware

GEOMETRY = {"wheel_radius_m": 0.05, "lx_m": 0.2, "ly_m": 0.15}
TIME_SCALE = 5.0  # firmware seconds per wall second


def test_mecanum_inverse_then_forward_kinematics_round_trip():
    rng = np.random.default_rng(seed=11)
    for vx, vy, wz in rng.uniform(-1.0, 1.0, size=(200, 3)):
        wheels = bl.mecanum_wheel_speeds(vx_mps=vx, vy_mps=vy, wz_radps=wz, **GEOMETRY)
        np.testing.assert_allclose(bl.mecanum_body_twist(wheels, **GEOMETRY), (vx, vy, wz), atol=1e-12)


def test_mecanum_wheel_patterns_for_pure_motions():
    r, k = GEOMETRY["wheel_radius_m"], GEOMETRY["lx_m"] + GEOMETRY["ly_m"]
    np.testing.assert_allclose(
        bl.mecanum_wheel_speeds(vx_mps=0.5, vy_mps=0, wz_radps=0, **GEOMETRY), [10.0] * 4
    )
    # Strafing left: front-left and rear-right turn backwards.
    np.testing.assert_allclose(
        bl.mecanum_wheel_speeds(vx_mps=0, vy_mps=0.5, wz_radps=0, **GEOMETRY), [-10.0, 10.0, 10.0, -10.0]
    )
    # Turning left: the left side runs backwards.
    w = bl.mecanum_wheel_speeds(vx_mps=0, vy_mps=0, wz_radps=1.0, **GEOMETRY)
    np.testing.assert_allclose(w, np.array([-k, k, -k, k]) / r)


def test_integrate_twist_matches_numerical_integration():
    pose0, twist, duration = (0.3, -0.2, 2.5), (0.4, 0.1, 0.7), 3.0
    n = 20000
    t = (np.arange(n) + 0.5) * duration / n  # midpoint rule
    yaw = pose0[2] + twist[2] * t
    vx_w = np.cos(yaw) * twist[0] - np.sin(yaw) * twist[1]
    vy_w = np.sin(yaw) * twist[0] + np.cos(yaw) * twist[1]
    expected = (pose0[0] + vx_w.sum() * duration / n, pose0[1] + vy_w.sum() * duration / n)
    x, y, yaw_end = bl.integrate_twist(
        pose0, vx_mps=twist[0], vy_mps=twist[1], wz_radps=twist[2], dt_s=duration
    )
    np.testing.assert_allclose((x, y), expected, atol=1e-8)
    assert yaw_end == pytest.approx(wrap_angle(pose0[2] + twist[2] * duration))


def test_line_decoder_resyncs_over_garbage_and_counts_bad_checksums():
    good = bl.encode_line(["ODOM", "1.0", "0", "0", "0", "0", "0", "0", "RUN"])
    bad = bytearray(bl.twist_line(vx_mps=0.1, vy_mps=0.0, wz_radps=0.0))
    bad[-2] = ord("Z")
    decoder = bl.LineDecoder()
    fields = decoder.feed(b"\x00\xffjunk$TWI" + bytes(bad) + good[:10])
    fields += decoder.feed(good[10:])
    assert fields == [["ODOM", "1.0", "0", "0", "0", "0", "0", "0", "RUN"]]
    assert decoder.stats.bad_checksum == 1
    assert decoder.stats.garbage_bytes >= len(b"\x00\xffjunk$TWI")


@pytest.fixture
def base() -> Iterator[tuple[BaseFirmware, bl.SerialBaseLink]]:
    fw = BaseFirmware(time_scale=TIME_SCALE, **GEOMETRY)
    fw.start()
    link = bl.SerialBaseLink(fw.port_name)
    try:
        link.connect(timeout_s=1.0)
        yield fw, link
    finally:
        link.close()
        fw.stop(timeout_s=2.0)
        assert not fw.running


def drive(link: bl.SerialBaseLink, *, twist: tuple[float, float, float], wall_s: float) -> None:
    """Keep sending ``twist`` every 20 ms of wall time for ``wall_s``."""
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        link.send_twist(vx_mps=twist[0], vy_mps=twist[1], wz_radps=twist[2])
        time.sleep(0.02)


def test_twist_drives_odometry_over_pty(base):
    fw, link = base
    twist = (0.2, 0.1, 0.3)
    drive(link, twist=twist, wall_s=0.05)
    a = link.read_odometry(timeout_s=0.5)
    drive(link, twist=twist, wall_s=0.2)
    b = link.read_odometry(timeout_s=0.5)
    assert (a.state, b.state) == ("RUN", "RUN")
    np.testing.assert_allclose((b.vx_mps, b.vy_mps, b.wz_radps), twist, atol=1e-4)  # through wheel IK and FK
    dt = b.device_stamp_s - a.device_stamp_s
    assert dt > 0.5  # firmware seconds
    # Independent expectation: constant twist from a to b, integrated numerically.
    n = 5000
    t = (np.arange(n) + 0.5) * dt / n
    yaw = a.yaw_rad + twist[2] * t
    dx = np.sum(np.cos(yaw) * twist[0] - np.sin(yaw) * twist[1]) * dt / n
    dy = np.sum(np.sin(yaw) * twist[0] + np.cos(yaw) * twist[1]) * dt / n
    np.testing.assert_allclose((b.x_m - a.x_m, b.y_m - a.y_m), (dx, dy), atol=1e-4)
    assert wrap_angle(b.yaw_rad - a.yaw_rad) == pytest.approx(twist[2] * dt, abs=1e-4)


def test_watchdog_stops_base_after_one_second_without_commands(base):
    fw, link = base
    drive(link, twist=(0.3, 0.0, 0.0), wall_s=0.05)
    assert link.read_odometry(timeout_s=0.5).state == "RUN"
    deadline = time.monotonic() + 3.0 * bl.WATCHDOG_TIMEOUT_S / TIME_SCALE
    while fw.snapshot().state != "WDOG" and time.monotonic() < deadline:
        time.sleep(0.005)
    snap = fw.snapshot()
    assert snap.state == "WDOG"
    # Measured on the firmware's clock: stopped 1 s after the last TWIST (plus one loop step).
    assert 1.0 <= snap.watchdog_stop_s - snap.last_twist_s < 1.0 + 0.1
    odom = link.read_odometry(timeout_s=0.5)
    later = link.read_odometry(timeout_s=0.5)
    assert odom.state == "WDOG"
    assert (odom.vx_mps, odom.vy_mps, odom.wz_radps) == (0.0, 0.0, 0.0)
    assert (later.x_m, later.y_m) == (odom.x_m, odom.y_m)


def test_stop_command_zeroes_wheels_immediately(base):
    fw, link = base
    drive(link, twist=(0.0, 0.2, 0.0), wall_s=0.05)
    link.stop()
    odom = None
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        odom = link.read_odometry(timeout_s=0.5)
        if odom.state == "STOP":
            break
    assert odom is not None and odom.state == "STOP"
    assert not np.any(fw.snapshot().wheel_speeds_radps)


def test_read_odometry_times_out_when_base_is_silent(base):
    fw, link = base
    fw.silent = True
    time.sleep(0.02)  # lines sent before the switch are in the buffer now, and count as stale
    t0 = time.monotonic()
    with pytest.raises(bl.BaseLinkTimeout, match="no valid ODOM line"):
        link.read_odometry(timeout_s=0.2)
    assert time.monotonic() - t0 < 0.2 + 0.1
