"""The log readers on the real logs the project ships (flight_logs/), against the logs' own reference.

Thresholds are what was measured here with a small margin (see the README's table): a reader with
a wrong sign, unit or frame shows up as tens of degrees, or as a gyro scale of -1 or 1000.
"""

from __future__ import annotations

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, accel_tilt_array, quaternion
from gyrovert.estimator.quaternion import conjugate_array, multiply_array
from gyrovert.mavlink_bridge.analysis.compare import difference_series, interpolate_quaternions, summarise_differences
from gyrovert.mavlink_bridge.analysis.report import replay_log
from gyrovert.mavlink_bridge.logs import LogFormatError, detect_format, open_with_pymavlink, read_log
from tests.support.paths import ROOT

LOGS = ROOT / "flight_logs"
ULG = LOGS / "px4" / "sample.ulg"
HEXA = LOGS / "ardupilot" / "arducopter_hexa_gentle.bin"
PLANE = LOGS / "ardupilot" / "arduplane_1s.BIN"
TLOG = LOGS / "tlog" / "apm_copter_40min.tlog"
ALL = [ULG, HEXA, PLANE, TLOG]

# measured inclination RMS difference from the autopilot (default FilterParams), and the limit
ACCURACY = {  # log: (format, limit_deg); measured with the gated filter of main at merge e0885d5
    ULG: ("ulog", 0.25),        # measured 0.15 deg vs vehicle_attitude (plain filter: 0.37)
    HEXA: ("dataflash", 1.25),  # measured 1.01 deg vs ATT, GPS velocity aiding (plain: 1.36); IMU logged at 25 Hz
    PLANE: ("dataflash", 1.8),  # measured 1.52 deg: 1 s from a standing start (plain: 1.24)
    TLOG: ("tlog", 6.5),        # measured 5.78 deg: RAW_IMU at 2.9 Hz (plain: 4.44)
}


@pytest.fixture(scope="module")
def logs():
    return {p: read_log(p) for p in ALL}


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_difference_from_the_autopilot_is_small(logs, path):
    fmt, limit = ACCURACY[path]
    log = logs[path]
    assert log.format == fmt and log.reference is not None
    r = replay_log(log, FilterParams())
    d = r.summary["difference"]
    assert r.summary["reference_samples_compared"] > 0.5 * len(log.reference)
    assert d["inclination_rms_deg"] < limit, d
    # and much better than the accelerometer alone, except on the 1-s log that starts standing still
    accel_only = r.summary["difference_accel_only"]["inclination_rms_deg"]
    if path in (ULG, HEXA):
        assert d["inclination_rms_deg"] < 0.6 * accel_only
    # the 2.9 Hz tlog: the gyro can add little, and the gated filter (5.8 deg) does worse there than the
    # accelerometer alone (4.8 deg); only the limit above is asserted


def _gyro_vs_reference_rate(log):
    """Per axis, (slope, correlation) of the reference's body rate (from consecutive reference
    quaternions) against the logged gyro: 1 and ~1 when the gyro's unit, sign and frame are right."""
    ref = log.reference
    dq = multiply_array(conjugate_array(ref.q[:-1]), ref.q[1:])
    dq[dq[:, 0] < 0] *= -1
    norm = np.linalg.norm(dq[:, 1:], axis=1)
    angle = 2 * np.arctan2(norm, dq[:, 0])
    dt = np.diff(ref.t_s)
    ok = (dt > 0) & (dt < 1.0)
    w_ref = dq[ok, 1:] / np.maximum(norm[ok, None], 1e-12) * (angle[ok] / dt[ok])[:, None]
    tm = 0.5 * (ref.t_s[:-1] + ref.t_s[1:])[ok]
    g = np.column_stack([np.interp(tm, log.imu.t_s, log.imu.gyro_rad_s[:, k]) for k in range(3)])
    return [(float(g[:, k] @ w_ref[:, k] / (g[:, k] @ g[:, k])), float(np.corrcoef(g[:, k], w_ref[:, k])[0, 1]))
            for k in range(3)]


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_units_and_frames_agree_with_the_logs_own_reference(logs, path):
    log = logs[path]
    # accelerometer: m/s^2 (not milli-g, not g), specific force (z ~ -g level at rest)
    norm = np.linalg.norm(log.imu.accel_m_s2, axis=1)
    assert 9.3 < np.median(norm) < 10.3
    assert np.median(log.imu.accel_m_s2[:, 2]) < -8.0
    # accelerometer tilt against the reference, where the vehicle is quiet (|a| ~ g): a flipped axis
    # or a frame mix-up is tens of degrees
    roll_a, pitch_a = accel_tilt_array(log.imu.accel_m_s2)
    q_acc = quaternion.from_euler_array(roll_a, pitch_a, np.zeros_like(roll_a))
    q_at, valid = interpolate_quaternions(log.imu.t_s, q_acc, log.reference.t_s, max_step_s=1.0)
    diff = difference_series(q_at[valid], log.reference.q[valid])
    assert np.median(diff["inclination_deg"]) < 6.0, summarise_differences(diff)
    # where the vehicle holds still (on the ground, in the hand) the accelerometer's tilt is the
    # reference's (in flight a multicopter's accelerometer does not see its tilt: rotor drag)
    still = (np.linalg.norm(log.imu.gyro_rad_s, axis=1) < 0.03) & (np.abs(norm - 9.81) < 0.3)
    q_still, v_still = interpolate_quaternions(log.imu.t_s[still], q_acc[still], log.reference.t_s, max_step_s=0.5)
    if v_still.sum() > 5:
        d_still = difference_series(q_still[v_still], log.reference.q[v_still])
        assert np.median(d_still["inclination_deg"]) < 1.5, summarise_differences(d_still)
    # gyro: rad/s, body FRD, the same sense as the reference's rotation
    for slope, corr in _gyro_vs_reference_rate(log):
        assert 0.6 < slope < 1.3 and corr > 0.75, _gyro_vs_reference_rate(log)


def test_ardupilot_trim_is_taken_out_of_the_reference(logs):
    """ATT is of the vehicle body (AHRS_TRIM applied); NKQ1 is the EKF's own quaternion of the IMU
    frame. With the trim taken out they agree to hundredths of a degree (1.2 deg apart without)."""
    for path in (HEXA, PLANE):
        log = logs[path]
        assert "AHRS_TRIM" in log.reference.source
        nkq = log.alternatives["NKQ1"]
        q_at, valid = interpolate_quaternions(nkq.t_s, nkq.q, log.reference.t_s)
        d = summarise_differences(difference_series(q_at[valid], log.reference.q[valid]))
        assert d["inclination_rms_deg"] < 0.05, d


def test_imu_instances_and_aiding(logs):
    hexa = logs[HEXA]
    assert hexa.imu_instances == [0, 1, 2] and hexa.autopilot == "ArduCopter V4.0.3"
    imu2 = read_log(HEXA, imu=1)
    assert imu2.imu_source.startswith("IMU2") and len(imu2.imu) == len(hexa.imu)
    assert not np.allclose(imu2.imu.gyro_rad_s, hexa.imu.gyro_rad_s)
    with pytest.raises(LogFormatError, match="instances in this log: \\[0, 1, 2\\]"):
        read_log(HEXA, imu=5)
    # GPS velocity as NED aiding, NaN between fixes; a copter's speeds are small
    v = hexa.imu.vel_ned_m_s
    fixes = np.isfinite(v[:, 0])
    assert 300 < fixes.sum() < len(v) and np.nanmax(np.abs(v)) < 20.0
    tlog = logs[TLOG]
    assert tlog.imu_instances == [0, 1]
    assert "5 boots" in " ".join(tlog.counts.notes)
    assert np.all(np.diff(tlog.imu.t_s) > 0)
    # a copter's VFR_HUD airspeed is an estimate, not airspeed aiding: dropped at the edge, with a note
    assert tlog.imu.airspeed_m_s is None and any("rotorcraft" in n for n in tlog.counts.notes)
    assert np.isfinite(tlog.imu.vel_ned_m_s[:, 2]).sum() > 1000
    first = read_log(TLOG, boot=0)
    assert first.imu.t_s[-1] < tlog.imu.t_s[-1] and first.reference.t_s.max() < 300
    assert tlog.vibration is not None and tlog.vibration.level_m_s2.shape[1] == 3


# ---- the numpy readers decode what pymavlink decodes ----------------------------------------
def _pymavlink_messages(path, types):
    conn, cleanup = open_with_pymavlink(path)
    try:
        out = {t: [] for t in types}
        while True:
            m = conn.recv_match(type=list(types))
            if m is None:
                return out
            out[m.get_type()].append(m.to_dict())
    finally:
        cleanup()


@pytest.mark.parametrize("path", [HEXA, PLANE], ids=lambda p: p.name)
def test_dataflash_reader_matches_pymavlink(path):
    from gyrovert.mavlink_bridge.logs.dataflash import DataFlash

    types = ("IMU", "IMU2", "ATT", "AHR2", "GPS", "NKQ1")
    ref = _pymavlink_messages(path, types)
    df = DataFlash(path.read_bytes())
    for t in types:
        recs = df.records(t)
        assert len(recs) == len(ref[t]), t
        for col in recs.dtype.names:
            if recs.dtype[col].kind in "fiu":
                ours = df.column(t, recs, col)
                theirs = np.array([m[col] for m in ref[t]], float)
                np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-9, err_msg=f"{t}.{col}")


def test_tlog_reader_matches_pymavlink():
    from gyrovert.mavlink_bridge.logs.tlog import MavlinkFrames

    types = ("RAW_IMU", "SCALED_IMU2", "ATTITUDE", "AHRS2", "VFR_HUD", "GLOBAL_POSITION_INT")
    ref = _pymavlink_messages(TLOG, types)
    frames = MavlinkFrames(TLOG.read_bytes(), names=types)
    for t in types:
        ours = frames.frames[t]
        assert len(ours) == len(ref[t]), t
        for col in ours.dtype.names:
            if col not in ref[t][0]:
                continue  # an extension field pymavlink leaves out of a MAVLink 1 frame
            theirs = np.array([m[col] for m in ref[t]], float)
            np.testing.assert_allclose(ours[col].astype(float), theirs, rtol=1e-6, err_msg=f"{t}.{col}")


def test_a_path_with_bin_in_it_is_read_not_executed(tmp_path):
    """pymavlink would execute it; our readers read it, and open_with_pymavlink goes around."""
    folder = tmp_path / "bin"
    folder.mkdir()
    log = folder / "arduplane_1s.BIN"
    log.write_bytes(PLANE.read_bytes())
    assert len(read_log(log).imu) == 45
    conn, cleanup = open_with_pymavlink(log)
    try:
        assert type(conn).__name__ == "DFReader_binary"
    finally:
        cleanup()
    tl = folder / "short.tlog"
    tl.write_bytes(TLOG.read_bytes()[:200_000])
    conn, cleanup = open_with_pymavlink(tl)
    try:
        assert type(conn).__name__ == "mavmmaplog" and conn.recv_match(type="ATTITUDE") is not None
    finally:
        cleanup()


def test_synthetic_dataflash_roundtrip(tmp_path):
    """The DataFlash writer (used for the one-hour benchmark log) writes what both readers read back."""
    from gyrovert.mavlink_bridge.logs.dataflash import write_dataflash

    rng = np.random.default_rng(7)
    n = 400
    t_us = 1_000_000 + np.arange(n) * 2500
    imu = {"TimeUS": t_us, **{c: rng.normal(size=n) for c in ("GyrX", "GyrY", "GyrZ", "AccX", "AccY")},
           "AccZ": -9.8 + rng.normal(size=n)}
    att = {"TimeUS": t_us[::10] + 100, "Roll": rng.uniform(-30, 30, n // 10),
           "Pitch": rng.uniform(-30, 30, n // 10), "Yaw": rng.uniform(0, 360, n // 10)}
    path = tmp_path / "synthetic.bin"
    write_dataflash(path, {"IMU": ("QffffffB", "TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,I",
                                   {**imu, "I": np.zeros(n, int)}),
                           "ATT": ("Qccc", "TimeUS,Roll,Pitch,Yaw", att)})
    log = read_log(path)
    np.testing.assert_allclose(log.imu.t_s, t_us * 1e-6)
    np.testing.assert_allclose(log.imu.gyro_rad_s[:, 1], imu["GyrY"].astype(np.float32))
    assert len(log.reference) == n // 10 and not log.counts.skipped
    ref = _pymavlink_messages(path, ("IMU", "ATT"))
    assert len(ref["IMU"]) == n and abs(ref["ATT"][3]["Roll"] - round(att["Roll"][3], 2)) < 1e-9


# ---- broken logs: no crash, a clear message -------------------------------------------------
def _damaged(data: bytes, rng: np.random.Generator, kind: str) -> bytes:
    b = bytearray(data)
    if kind == "cut":
        return bytes(b[: int(rng.integers(0, len(b)))])
    n_flips = int(rng.integers(1, 200))
    idx = rng.integers(0, len(b), n_flips)
    for i in idx:
        b[i] = int(rng.integers(0, 256))
    if kind == "flip+cut":
        return bytes(b[: int(rng.integers(len(b) // 2, len(b)))])
    return bytes(b)


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_fuzzed_and_truncated_logs_never_crash(path, tmp_path):
    rng = np.random.default_rng(20240607)
    data = path.read_bytes()
    if path == TLOG:
        data = data[:1_500_000]  # enough frames, keeps the test quick
    outcomes = {"read": 0, "refused": 0}
    for k in range(12):
        kind = ("cut", "flip", "flip+cut")[k % 3]
        damaged = tmp_path / f"damaged_{k}{path.suffix}"
        damaged.write_bytes(_damaged(data, rng, kind))
        try:
            log = read_log(damaged)
        except LogFormatError as exc:
            assert str(damaged) in str(exc) or "not a log" in str(exc)
            outcomes["refused"] += 1
            continue
        outcomes["read"] += 1
        assert np.all(np.diff(log.imu.t_s) > 0)
        if len(log.imu) > 1:
            r = replay_log(log, FilterParams())
            assert np.all(np.isfinite(r.estimate.q))
    assert outcomes["read"] > 0, outcomes


def test_not_a_log_is_a_clear_error(tmp_path):
    junk = tmp_path / "junk.bin"
    junk.write_bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(LogFormatError, match="no DataFlash FMT record"):
        read_log(junk)
    other = tmp_path / "notes.txt"
    other.write_bytes(b"\x00\x01\x02 hello")
    with pytest.raises(LogFormatError, match="not a log gyrovert reads"):
        detect_format(other)


def test_the_velocity_source_sets_the_latency_the_user_did_not(logs):
    """GLOBAL_POSITION_INT (a tlog) and vehicle_local_position (a ULog; the shipped one has none) are the
    autopilot's own velocity estimate, at most AUTOPILOT_VELOCITY_MAX_LATENCY_S late; a DataFlash GPS message
    is the raw receiver's (its latency unknown: the 0.2-s default stays); a value the user gave is never
    replaced."""
    from gyrovert.mavlink_bridge.live.decode import (
        AUTOPILOT_VELOCITY_MAX_LATENCY_S,
        VELOCITY_FROM_AUTOPILOT,
        VELOCITY_FROM_RECEIVER,
        with_velocity_source,
    )

    assert logs[TLOG].velocity_source == VELOCITY_FROM_AUTOPILOT and AUTOPILOT_VELOCITY_MAX_LATENCY_S == 0.02
    assert logs[ULG].imu.vel_ned_m_s is None and logs[ULG].velocity_source is None  # no velocity in it
    assert logs[HEXA].velocity_source == VELOCITY_FROM_RECEIVER  # the DataFlash GPS message: the receiver's
    assert with_velocity_source(FilterParams(), logs[TLOG].velocity_source).gnss_max_latency_s == 0.02
    assert with_velocity_source(FilterParams(gnss_max_latency_s=0.15),
                                VELOCITY_FROM_AUTOPILOT).gnss_max_latency_s == 0.15
    assert with_velocity_source(FilterParams(), VELOCITY_FROM_RECEIVER) == FilterParams()
    with pytest.raises(ValueError, match="velocity source"):
        with_velocity_source(FilterParams(), "ekf")
    assert with_velocity_source(FilterParams(), None).resolved_gnss_max_latency_s == 0.2
