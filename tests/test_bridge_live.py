"""The live bridge against the virtual flight controller: separate processes, real UDP on 127.0.0.1.

Each test starts ``gyrovert bridge`` and flies ``gyrovert vfc`` to it; nothing is mocked.
"""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from gyrovert.mavlink_bridge.files.csvio import write_imu_csv
from gyrovert.mavlink_bridge.live.decode import AUTOPILOT_VELOCITY_MAX_LATENCY_S
from gyrovert.mavlink_bridge.samples import ImuTable
from gyrovert.sim.vfc.virtual_fc import synthetic_source
from tests.support.bridge_harness import ENV, ROOT, BridgeProcess, gyrovert, run_vfc


def _attitude_log(report: dict) -> np.ndarray:
    data = np.loadtxt(report["_attitude_log"], delimiter=",", skiprows=1, ndmin=2)
    return data  # t, qw, qx, qy, qz, inclination_error_deg, latency_ms


def _write_truth(path, t, q) -> None:
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", fmt="%.9g", header="t,qw,qx,qy,qz", comments="")


def test_demo_loop_scores_within_10_percent_of_offline_replay(tmp_path):
    """The turns flight through MAVLink (ArduPilot RAW_IMU milli-units, every sample answered) scores
    within 10 % of `gyrovert replay` on the same flight's CSV. Issue 12: it was flaky (15.6 %) because the
    bridge applied each aiding value one IMU sample late (+7 % on this flight) and the flight started
    before the streams were set (the samples lost at the start changed the score by up to 45 %)."""
    src = synthetic_source("turns", duration_s=24.0, rate_hz=200.0, seed=3)
    imu, truth = tmp_path / "imu.csv", tmp_path / "truth.csv"
    # airspeed and GPS velocity measured at 10 Hz (NaN between), as an autopilot streams them
    measured = (np.arange(len(src)) % 20) == 0
    airspeed = np.where(measured, src.airspeed_m_s, np.nan)
    vel = np.where(measured[:, None], src.vel_ned_m_s, np.nan)
    write_imu_csv(imu, ImuTable(src.t_s, src.gyro_rad_s, src.accel_m_s2, airspeed_m_s=airspeed, vel_ned_m_s=vel))
    _write_truth(truth, src.t_s, src.q_true)

    bridge = BridgeProcess(tmp_path, "--attitude-rate-hz", "0")
    # the flight starts once the bridge has answered (its heartbeat) and the streams are set: every sample is
    # sent, as replay reads every row (which samples miss the start moves this flight's RMSE by up to 45 %)
    report = run_vfc(bridge.port, tmp_path, "--imu-csv", str(imu), "--truth", str(truth), "--speedup", "8",
                     "--wait-bridge-s", "60")
    assert bridge.alive
    assert bridge.stop(__import__("signal").SIGINT) == 0  # clean shutdown on Ctrl-C

    # the bridge got the velocity as GLOBAL_POSITION_INT, the autopilot's own estimate (at most 0.02 s late, no
    # accelerometer-bias state); a CSV does not say where its velocity came from: the replay is told the same
    replay = subprocess.run(gyrovert("replay", str(imu), "--reference", str(truth), "--json",
                                     "--gnss-max-latency-s", str(AUTOPILOT_VELOCITY_MAX_LATENCY_S),
                                     "--accel-bias-sigma-m-s2", "0"),
                            capture_output=True, text=True, env=ENV, cwd=ROOT, check=True)
    offline = json.loads(replay.stdout)["score"]["gyrovert"]["inclination_rmse_deg"]
    live = report["gyrovert_mavlink"]["inclination_rmse_deg"]
    assert report["attitude_received"] > 0.95 * report["imu_sent"]
    assert report["attitude_nonfinite"] == 0
    assert abs(live - offline) <= 0.10 * offline, (live, offline)
    # the accelerometer alone is fooled by the turns: the comparison in the demo table means something
    assert report["accel_only"]["inclination_rmse_deg"] > 1.3 * live
    stats = bridge.stats()
    assert stats["imu_rate_accepted_hz"] == 200.0 and stats["counts"].get("internal_errors", 0) == 0
    c = report["counts"]
    assert c.get("rx_gyrovert_heartbeat", 0) >= 2 and c.get("rx_named_value_float", 0) > 0  # 1 Hz each
    assert report["sources_seen"].get("1/191", 0) > 0 and set(report["sources_seen"]) == {"1/191"}


def test_ardupilot_denies_fast_rates_and_bridge_steps_down(tmp_path):
    bridge = BridgeProcess(tmp_path, "--imu-rate-hz", "50")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "4", "--speedup", "4",
                     "--loop-rate-hz", "50")
    assert bridge.stop() == 0
    asked = [(r, res) for name, r, res in report["requests"] if name == "RAW_IMU"]
    assert asked[0] == (50.0, "denied") and asked[1] == (40.0, "accepted")
    stats = bridge.stats()
    assert stats["imu_rate_accepted_hz"] == 40.0 and stats["imu_rates_denied_hz"] == [50.0]
    assert 30 < stats["timestamps"]["accepted"] / 4.0 < 50  # about 40 Hz of flight time actually received


FLIGHT_S = 8.0
FAULT_END_S = 5.0
FAULTS = {
    "loss": ["--loss", "0.3", "--fault-window", "3", str(FAULT_END_S)],
    "duplicates": ["--duplicate", "0.3", "--fault-window", "3", str(FAULT_END_S)],
    "reordering": ["--reorder", "0.3", "--fault-window", "3", str(FAULT_END_S)],
    "garbage": ["--garbage", "0.5", "--fault-window", "3", str(FAULT_END_S)],
    "bad_crc": ["--bad-crc", "0.3", "--fault-window", "3", str(FAULT_END_S)],
    "reboot": ["--reboot-at", str(FAULT_END_S - 0.3)],  # silent 0.3 s, then time_usec restarts at 0
    "outage": ["--outage", "3", str(FAULT_END_S)],
}


def _fault_evidence(name: str, stats: dict) -> bool:
    ts, c = stats["timestamps"], stats["counts"]
    return {
        "loss": ts["lost"] > 0,
        "duplicates": ts["duplicates"] > 0,
        "reordering": ts["out_of_order"] > 0,
        "garbage": c.get("garbage_bytes", 0) + c.get("bad_frames", 0) + c.get("bad_crc", 0) > 0,
        "bad_crc": c.get("bad_crc", 0) > 0,
        "reboot": ts["reboots"] == 1 and stats["stream_requests_sent"] > 3,
        "outage": ts["gaps"] >= 1,
    }[name]


@pytest.mark.parametrize("fault", list(FAULTS))
def test_fault_leaves_bridge_running_finite_and_recovered_within_1s(tmp_path, fault):
    bridge = BridgeProcess(tmp_path)
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", str(FLIGHT_S),
                     "--speedup", "2", "--seed", "5", *FAULTS[fault])
    alive = bridge.alive
    rc = bridge.stop()
    log = bridge.log
    assert alive and rc == 0, log
    stats = bridge.stats()
    assert _fault_evidence(fault, stats), json.dumps(stats, indent=1)
    assert stats["counts"].get("internal_errors", 0) == 0, log
    assert report["attitude_nonfinite"] == 0
    att = _attitude_log(report)
    t, err = att[:, 0], att[:, 5]
    assert np.all(np.isfinite(att[:, 1:6]))
    after = t >= FAULT_END_S
    assert after.any(), "no attitude after the fault"
    first_after = t[after].min()
    assert first_after <= FAULT_END_S + 1.0, f"first attitude {first_after - FAULT_END_S:.2f} s after the fault"
    settled = t >= FAULT_END_S + 1.0
    assert settled.sum() > 0.8 * 200 * (FLIGHT_S - FAULT_END_S - 1.0) / 4  # 50 Hz output, most of it arrives
    assert err[settled].max() < 3.0, f"error {err[settled].max():.2f} deg a second after the {fault}"
    if fault == "reboot":
        assert "reboot" in log and "re-initialised" in log
    if fault == "outage":
        assert "gap" in log and "re-initialises the tilt" in log


def test_unix_time_px4_highres_imu(tmp_path):
    bridge = BridgeProcess(tmp_path, "--autopilot", "px4", "--attitude-rate-hz", "0")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "4", "--speedup", "4",
                     "--autopilot", "px4", "--unix-time")
    assert bridge.stop() == 0
    stats = bridge.stats()
    assert stats["timestamps"]["unix_time"] and stats["imu_message"] == "HIGHRES_IMU"
    # attitude stamped with the autopilot's boot time (from SYSTEM_TIME), matched to the right samples
    assert report["attitude_received"] > 0.9 * report["imu_sent"]
    assert report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0
    assert not math.isnan(report["gyrovert_mavlink"]["inclination_rmse_deg"])


def test_gyrovert_sim_scenario_over_mavlink(tmp_path):
    """The JSBSim bench flown through the virtual flight controller: `gyrovert sim SCENARIO --mavlink URL`."""
    pytest.importorskip("jsbsim")
    bridge = BridgeProcess(tmp_path)
    res = subprocess.run(gyrovert("sim", "turn30", "--duration-s", "20", "--mavlink", f"udpout:127.0.0.1:{bridge.port}",
                                  "--speedup", "10"), capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=180)
    assert bridge.stop() == 0
    assert res.returncode == 0, res.stdout + res.stderr
    rows = {line[:28].strip(): line[28:].split() for line in res.stdout.splitlines() if line.startswith("  ")}
    live, offline = float(rows["gyrovert via MAVLink"][0]), float(rows["gyrovert offline replay"][0])
    accel = float(rows["accelerometer only"][0])
    assert abs(live - offline) <= 0.10 * offline + 0.02, res.stdout
    assert accel > 5 * live  # a 30 degree coordinated turn: the accelerometer alone is fooled
    assert bridge.stats()["imu_rate_accepted_hz"] == 200.0


def test_profile_mismatch_switches_to_the_imu_message_that_arrives(tmp_path):
    """A bridge set up for PX4 (HIGHRES_IMU) beside an ArduPilot (RAW_IMU only): the request is refused,
    RAW_IMU keeps coming at 1 Hz, so the bridge reads that instead, says so, and asks for it."""
    bridge = BridgeProcess(tmp_path, "--autopilot", "px4")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "6", "--speedup", "1.5")
    assert bridge.stop() == 0
    assert "imu_message_switched" in bridge.log and "now_reading=RAW_IMU" in bridge.log
    assert bridge.stats()["imu_message"] == "RAW_IMU" and bridge.stats()["imu_rate_accepted_hz"] == 200.0
    assert report["attitude_received"] > 50 and report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0


def test_recorded_log_played_through_the_virtual_flight_controller(tmp_path):
    """A real ArduPilot DataFlash log shipped in flight_logs/, played over MAVLink 40x faster than it was flown."""
    log = ROOT / "flight_logs" / "ardupilot" / "arducopter_hexa_gentle.bin"
    bridge = BridgeProcess(tmp_path)
    report = run_vfc(bridge.port, tmp_path, "--log", str(log), "--speedup", "40")
    assert bridge.stop() == 0
    live, off = report["gyrovert_mavlink"], report["gyrovert_offline"]
    assert live["samples"] > 1500  # scored against the log's own EKF attitude
    assert abs(live["inclination_rmse_deg"] - off["inclination_rmse_deg"]) <= 0.10 * off["inclination_rmse_deg"]
    assert live["inclination_rmse_deg"] < 0.5 * report["accel_only"]["inclination_rmse_deg"]


def test_gyrovert_sim_from_log_restreams_a_recorded_flight(tmp_path):
    """Issue 7's interface: ``gyrovert sim --log LOG --mavlink URL`` plays a real log to a running bridge."""
    log = ROOT / "flight_logs" / "ardupilot" / "arducopter_hexa_gentle.bin"
    bridge = BridgeProcess(tmp_path)
    p = subprocess.run(gyrovert("sim", "--log", str(log), "--mavlink", f"udpout:127.0.0.1:{bridge.port}",
                                "--speedup", "40"), capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)
    assert bridge.stop() == 0
    assert p.returncode == 0, p.stdout + p.stderr
    assert "gyrovert via MAVLink" in p.stdout and "component 191" in p.stdout
