"""10 000 random and mutated frames at a running bridge (seeded): nothing crashes, nothing non-finite comes out."""

from __future__ import annotations

import math
import socket
import struct
import time

import numpy as np
import pytest

from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser, pack
from tests.support.bridge_harness import BridgeProcess

N_FRAMES = 10_000


def _frame(msg_id: int, payload: bytes, seq: int, sysid: int = 1, compid: int = 1, crc_ok: bool = True) -> bytes:
    """A MAVLink 2 frame with any payload and (unless ``crc_ok`` is False) a correct CRC."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, sysid, compid, msg_id & 0xFFFF,
                         msg_id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    extra = mavlink.mavlink_map[msg_id].crc_extra if msg_id in mavlink.mavlink_map else 0
    crc.accumulate(bytes([extra]))
    return header + payload + struct.pack("<H", crc.crc if crc_ok else crc.crc ^ 0x5A5A)


def _mutations(rng: np.random.Generator, valid: bytes):
    kind = int(rng.integers(0, 8))
    b = bytearray(valid)
    if kind == 0:  # bit flips
        for _ in range(int(rng.integers(1, 6))):
            i = int(rng.integers(0, len(b)))
            b[i] ^= 1 << int(rng.integers(0, 8))
        return bytes(b)
    if kind == 1:  # truncated
        return bytes(b[: int(rng.integers(1, len(b)))])
    if kind == 2:  # trailing junk
        return bytes(b) + bytes(rng.integers(0, 256, int(rng.integers(1, 60)), dtype=np.uint8))
    if kind == 3:  # wrong length byte
        b[1] = int(rng.integers(0, 256))
        return bytes(b)
    if kind == 4:  # signed flag set without a signature, or unknown incompat flags
        b[2] = int(rng.choice([1, 2, 0x80, 0xFF]))
        return bytes(b)
    if kind == 5:  # several frames and a half in one datagram
        return bytes(b) * int(rng.integers(2, 5)) + bytes(b[: len(b) // 2])
    if kind == 6:  # MAVLink 1 marker
        b[0] = 0xFE
        return bytes(b)
    return bytes(b[: len(b) // 2]) + bytes(b)  # a half frame then a whole one


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])  # RAW_IMU int16 milli-units / HIGHRES_IMU floats
def test_fuzzed_frames_crash_nothing_and_output_stays_finite(tmp_path, autopilot):
    rng = np.random.default_rng(20240611)
    bridge = BridgeProcess(tmp_path, "--attitude-rate-hz", "0", "--diagnostics-rate-hz", "20",
                           "--autopilot", autopilot)
    dest = ("127.0.0.1", bridge.port)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    mav = new_parser(1, 1)
    rx = new_parser(255, 0)
    out = {"ATTITUDE": 0, "ATTITUDE_QUATERNION": 0, "NAMED_VALUE_FLOAT": 0, "nonfinite": 0}
    last = {}

    def drain():
        while True:
            try:
                data = sock.recv(65535)
            except BlockingIOError:
                return
            for m in rx.parse_buffer(data) or []:
                kind = m.get_type()
                if kind in out:
                    out[kind] += 1
                    fields = {"ATTITUDE": ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"),
                              "ATTITUDE_QUATERNION": ("q1", "q2", "q3", "q4"), "NAMED_VALUE_FLOAT": ("value",)}[kind]
                    values = [getattr(m, f) for f in fields]
                    if not all(math.isfinite(v) for v in values):
                        out["nonfinite"] += 1
                    last[kind] = m

    t_us = [5_000_000]

    def valid_imu() -> bytes:
        t_us[0] += 5000
        if autopilot == "px4":
            return pack(mav, mavlink.MAVLink_highres_imu_message(t_us[0], 0.0, 0.0, -9.81, *([0.0] * 10), 0x3F, 0))
        return pack(mav, mavlink.MAVLink_raw_imu_message(t_us[0], 0, 0, -1000, 0, 0, 0, 0, 0, 0, 0, 0))

    sock.sendto(pack(mav, mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)), dest)
    for _ in range(200):
        sock.sendto(valid_imu(), dest)
    deadline = time.monotonic() + 10.0  # the answers come as fast as the (shared, loaded) machine allows
    while out["ATTITUDE"] <= 100 and time.monotonic() < deadline:
        time.sleep(0.05)
        drain()
    assert out["ATTITUDE"] > 100, "the bridge did not start estimating before the fuzzing"

    ids = sorted(mavlink.mavlink_map)
    imu_ids = [mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, mavlink.MAVLINK_MSG_ID_SCALED_IMU,
               mavlink.MAVLINK_MSG_ID_COMMAND_ACK, mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_VFR_HUD,
               mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME]
    specials = [float("nan"), float("inf"), -float("inf"), 3.4e38, -3.4e38, 1e-45, 0.0]
    for k in range(N_FRAMES):
        kind = k % 5
        if kind == 0:  # random bytes
            data = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
        elif kind == 1:  # a known message with a random payload and a good CRC, from the autopilot's ids
            mid = int(rng.choice(imu_ids)) if rng.random() < 0.7 else int(rng.choice(ids))
            size = mavlink.mavlink_map[mid].unpacker.size
            data = _frame(mid, bytes(rng.integers(0, 256, int(rng.integers(1, size + 1)), dtype=np.uint8)), k)
        elif kind == 2:  # HIGHRES_IMU full of NaN, infinities and extremes, good CRC
            vals = [float(rng.choice(specials)) if rng.random() < 0.5 else float(rng.normal(0, 50)) for _ in range(13)]
            msg = mavlink.MAVLink_highres_imu_message(int(rng.integers(0, 2**63)), *vals, int(rng.integers(0, 65536)),
                                                      int(rng.integers(0, 256)))
            data = msg.pack(mav)
        elif kind == 3:  # a valid IMU frame, mutated
            data = _mutations(rng, valid_imu())
        else:  # the real stream goes on between the junk
            data = valid_imu()
        sock.sendto(data, dest)
        if k % 100 == 99:
            time.sleep(0.004)
            drain()
    # then clean data again: 3 s of sensor time, level
    t_us[0] += 10_000_000  # a gap: the estimator re-initialises from the accelerometer
    for _ in range(600):
        sock.sendto(valid_imu(), dest)
    # wait until the bridge has answered all of the clean data (no new ATTITUDE for half a second), as fast as
    # the loaded machine allows: during the fuzzing the estimate may be anywhere (random velocities and
    # airspeeds pass the decoder), so the last answer must be one to the clean samples
    n_before = out["ATTITUDE"]
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        n = out["ATTITUDE"]
        time.sleep(0.5)
        drain()
        if out["ATTITUDE"] == n and n > n_before + 50:  # (a burst of 600 datagrams overflows the socket buffer)
            break
    alive = bridge.alive
    assert bridge.stop() == 0 and alive, bridge.log
    stats = bridge.stats()
    c = stats["counts"]
    assert c.get("internal_errors", 0) == 0 and c.get("parser_errors", 0) == 0, bridge.log
    assert out["nonfinite"] == 0
    assert out["ATTITUDE"] > 1000 and out["ATTITUDE_QUATERNION"] > 1000 and out["NAMED_VALUE_FLOAT"] > 0
    rejected = sum(c.get(k, 0) for k in ("bad_crc", "garbage_bytes", "bad_frames", "implausible_samples"))
    assert rejected > 1000
    final = last["ATTITUDE"]
    assert abs(final.roll) < math.radians(3) and abs(final.pitch) < math.radians(3)
