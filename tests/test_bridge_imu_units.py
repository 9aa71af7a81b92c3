"""A running bridge fed RAW_IMU in raw sensor counts (an autopilot that is not ArduPilot) over UDP: it says
once, in its log, what it found and what to set, keeps running, and with the scales set says nothing."""

from __future__ import annotations

import json
import math
import re
import socket
import time

import numpy as np
import pytest

from gyrovert.mavlink_bridge.live.decode import PROFILES
from gyrovert.mavlink_bridge.live.imu_units_monitor import ImuUnitMonitor
from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser, pack
from tests.support.bridge_harness import BridgeProcess

G = 9.80665
RATE_HZ = 200.0
ACCEL_LSB_PER_G = 4096.0  # an ICM-20602 at +-8 g
GYRO_LSB_PER_DEG_S = 65.5  # at +-500 deg/s
ACCEL_SCALE = G / ACCEL_LSB_PER_G  # m/s^2 per count
GYRO_SCALE = math.radians(1.0 / GYRO_LSB_PER_DEG_S)  # rad/s per count


def _still_then_tilting(seconds_still: float = 12.0, seconds_moving: float = 16.0, seed: int = 5):
    """(t_s, gyro_rad_s, accel_m_s2): level at rest, then rolling and pitching (consistent gyro and accelerometer)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int((seconds_still + seconds_moving) * RATE_HZ)) / RATE_HZ
    tm = np.clip(t - seconds_still, 0.0, None)
    on = (t > seconds_still).astype(float)
    phi = on * 0.4 * np.sin(2 * np.pi * 0.4 * tm)
    theta = on * 0.3 * np.sin(2 * np.pi * 0.3 * tm)
    dphi = on * 0.4 * 2 * np.pi * 0.4 * np.cos(2 * np.pi * 0.4 * tm)
    dtheta = on * 0.3 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * tm)
    gyro = np.column_stack([dphi, dtheta * np.cos(phi), -dtheta * np.sin(phi)])
    accel = np.column_stack([G * np.sin(theta), -G * np.sin(phi) * np.cos(theta), -G * np.cos(phi) * np.cos(theta)])
    gyro += rng.standard_normal(gyro.shape) * 0.003
    accel += rng.standard_normal(accel.shape) * 0.03
    return t, gyro, accel


def _send_counts(port: int, accel_scale: float, gyro_scale: float) -> None:
    """Heartbeat (a generic autopilot) and the record as RAW_IMU in counts of the given size, paced in bursts."""
    t, gyro, accel = _still_then_tilting()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = new_parser(1, 1)
    dest = ("127.0.0.1", port)
    sock.sendto(pack(mav, mavlink.MAVLink_heartbeat_message(2, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3)), dest)
    time.sleep(0.2)
    a_counts = np.round(accel / accel_scale).astype(int)
    g_counts = np.round(gyro / gyro_scale).astype(int)
    for i in range(len(t)):
        msg = mavlink.MAVLink_raw_imu_message(int(1_000_000 + t[i] * 1e6), *a_counts[i], *g_counts[i], 0, 0, 0)
        sock.sendto(pack(mav, msg), dest)
        if i % 50 == 49:  # 2000 samples/s, 10x real time: a loaded 2-core machine's pure-Python bridge keeps up
            time.sleep(0.025)  # (at 5000/s, 3350 of 5600 arrived in one fresh-clone CI run: UDP drops, no fault)
            if i % 1000 == 999:
                sock.sendto(pack(mav, mavlink.MAVLink_heartbeat_message(2, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4,
                                                                        3)), dest)
    time.sleep(0.5)
    sock.close()


def _unit_events(bridge: BridgeProcess) -> list[dict]:
    """The bridge's ``imu_units`` log lines (text format: ``HH:MM:SS.mmm warning imu_units key=value ...``)."""
    events = []
    for line in bridge.log.splitlines():
        if " imu_units " not in line:
            continue
        fields = dict(re.findall(r'(\w+)=("(?:[^"\\]|\\.)*"|\S+)', line))
        events.append({k: json.loads(v) if v.startswith('"') else v for k, v in fields.items()})
    return events


def test_raw_counts_are_reported_once_with_the_scales_to_set(tmp_path):
    bridge = BridgeProcess(tmp_path, "--imu-message", "RAW_IMU")  # a generic autopilot sending RAW_IMU
    try:
        _send_counts(bridge.port, ACCEL_SCALE, GYRO_SCALE)
        assert bridge.alive
        stats = bridge.stats()
    finally:
        bridge.stop()
    events = _unit_events(bridge)
    assert [e["option"] for e in events] == ["--raw-accel-scale", "--raw-gyro-scale"], bridge.log
    assert float(events[0]["suggested_scale"]) == pytest.approx(ACCEL_SCALE, rel=0.02)
    assert float(events[1]["suggested_scale"]) == pytest.approx(GYRO_SCALE, rel=0.15)
    assert "raw sensor counts" in events[0]["detail"]
    assert stats["counts"]["imu_used"] > 4000  # it went on estimating


def test_with_the_scales_set_nothing_is_reported(tmp_path):
    bridge = BridgeProcess(tmp_path, "--raw-accel-scale", f"{ACCEL_SCALE:.6g}",
                           "--raw-gyro-scale", f"{GYRO_SCALE:.6g}")
    try:
        _send_counts(bridge.port, ACCEL_SCALE, GYRO_SCALE)
    finally:
        bridge.stop()
    assert _unit_events(bridge) == [], bridge.log
    assert "stop" in bridge.log


def test_ardupilot_milli_units_draw_no_report():
    # the monitor alone, on the same motion in ArduPilot's own RAW_IMU units (SI after the profile)
    t, gyro, accel = _still_then_tilting()
    mon = ImuUnitMonitor("RAW_IMU", PROFILES["ardupilot"])
    reports = [r for i in range(len(t)) if (r := mon.add(t[i], tuple(gyro[i]), tuple(accel[i])))]
    assert reports == [] and mon.done and mon.accel_ok and mon.gyro_decided
