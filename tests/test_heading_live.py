"""The bridge's yaw follows the magnetometer: a shipped ArduPilot log played through the virtual flight
controller (RAW_IMU with x/y/zmag in milligauss) to ``gyrovert bridge`` over UDP on 127.0.0.1."""

from __future__ import annotations

import math

import numpy as np

from gyrovert.mavlink_bridge.live import decode
from gyrovert.mavlink_bridge.live.mav import mavlink
from gyrovert.mavlink_bridge.logs import read_log
from tests.support.bridge_harness import ROOT, BridgeProcess, run_vfc

HEXA = ROOT / "flight_logs" / "ardupilot" / "arducopter_hexa_gentle.bin"


def test_bridge_yaw_follows_the_magnetometer_of_a_shipped_log(tmp_path):
    """Scored against the log's own EKF heading (ATT.Yaw, true north): with the magnetometer and the log's
    COMPASS_DEC the heading difference is a few degrees (3.6 measured); without it, the heading is the gyro's,
    aligned only from the GPS velocity where the flight accelerates (29.6 deg measured with the TRIAD alignment of
    the velocity-aided kernel, 59 before it)."""
    decl_deg = math.degrees(read_log(HEXA).params["COMPASS_DEC"])
    with_mag = BridgeProcess(tmp_path, "--declination", f"{decl_deg:.3f}")
    report = run_vfc(with_mag.port, tmp_path, "--log", str(HEXA), "--speedup", "40")
    assert with_mag.stop() == 0
    assert report["gyrovert_mavlink"]["samples"] > 1500
    assert report["gyrovert_mavlink_heading_rmse_deg"] < 6.0
    without = BridgeProcess(tmp_path, "--mag", "off")
    report_off = run_vfc(without.port, tmp_path, "--log", str(HEXA), "--speedup", "40")
    assert without.stop() == 0
    assert report_off["gyrovert_mavlink_heading_rmse_deg"] > max(15.0, 3 * report["gyrovert_mavlink_heading_rmse_deg"])


def test_imu_messages_decode_the_magnetometer_in_gauss():
    p = decode.PROFILES["ardupilot"]
    raw = mavlink.MAVLink_raw_imu_message(1000, 0, 0, -1000, 1, 2, 3, 200, -50, 400, 0, 0)
    assert decode.decode_imu(raw, p).mag == (0.2, -0.05, 0.4)
    no_mag = mavlink.MAVLink_raw_imu_message(1000, 0, 0, -1000, 1, 2, 3, 0, 0, 0, 0, 0)
    assert decode.decode_imu(no_mag, p).mag is None
    hr = mavlink.MAVLink_highres_imu_message(5, 0.0, 0.0, -9.8, 0.0, 0.0, 0.0, 0.21, 0.0, 0.43, 1013.0, 0.0, 0.0,
                                             20.0, 0b000111111, 0)
    assert decode.decode_imu(hr, decode.PROFILES["px4"]).mag is None  # mag bits not set: not updated
    hr.fields_updated = 0b111111111
    assert decode.decode_imu(hr, decode.PROFILES["px4"]).mag == (0.21, 0.0, 0.43)


def test_replay_of_a_broad_csv_uses_its_magnetometer(tmp_path, shared_data):
    """The CSV contract's mx,my,mz through ``gyrovert replay``: BROAD 32 (attached magnet) gives the same
    heading RMSE as the benchmark (2.14 deg measured; VQF 9D 7.65); with --mag off the heading is the gyro's."""
    import json
    import subprocess

    from gyrovert.mavlink_bridge.files.broad import load_broad_trial, write_trial_csv
    from tests.support.bridge_harness import ENV, gyrovert

    imu, ref = write_trial_csv(load_broad_trial(shared_data("broad/32_disturbed_attached_magnet_1cm.mat")),
                               tmp_path / "b32")
    assert open(imu, "rb").read(2) == b"\x1f\x8b"

    def replay(*extra):
        p = subprocess.run(gyrovert("replay", str(imu), "--reference", str(ref), "--json", *extra),
                           capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=300)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    on = replay()
    assert on["heading"]["source"] == "magnetometer" and on["score"]["gyrovert"]["heading_rmse_deg"] < 3.0
    off = replay("--mag", "off")
    assert off["score"]["gyrovert"]["heading_rmse_deg"] > 10.0


def test_bridge_heading_named_values_and_modes():
    from collections import Counter

    from gyrovert.estimator import ComplementaryFilter
    from gyrovert.mavlink_bridge.live.heading import BridgeHeading

    f = ComplementaryFilter()
    on, off, counts = BridgeHeading("on", "3.5", 0.5), BridgeHeading("off", "wmm", 0.5), Counter()
    rng = np.random.default_rng(0)
    for i in range(1000):  # 5 s at 200 Hz with a field pointing 3.5 deg east of north: true heading 0
        att = f.update(i * 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
        noise = rng.normal(0.0, 1e-4, 3)  # a real sensor never repeats a sample exactly for long
        out = on.update(att, (0.0, 0.0, 0.0), (0.2 * math.cos(math.radians(3.5)) + noise[0],
                                               0.2 * math.sin(math.radians(3.5)) + noise[1], 0.4 + noise[2]), counts)
        assert off.update(att, (0.0, 0.0, 0.0), (0.2, 0.0, 0.4), counts) is att
    assert abs(math.degrees(out.yaw_rad)) < 0.1 and counts["mag_samples"] == 1000
    assert on.diagnostic_values() == {"gv_magdist": 0.0, "gv_hdgsrc": 1.0} and off.diagnostic_values() == {}
    with_none = BridgeHeading("on", "0", 0.5)
    for i in range(1200):
        with_none.update(f.update(5.0 + i * 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81)), (0.0, 0.0, 0.0), None, counts)
    assert with_none.missing_warning
