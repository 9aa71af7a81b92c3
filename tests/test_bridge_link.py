"""The link to a real autopilot, live: the profile from the heartbeat, the IMU message that arrives, a
second sender after the first, the lost counter, the ready handshake. Separate processes, UDP on 127.0.0.1."""

from __future__ import annotations

import json
import math
import os
import subprocess

from gyrovert.mavlink_bridge.live import decode
from gyrovert.mavlink_bridge.live.mav import mavlink
from gyrovert.mavlink_bridge.live.timebase import SampleClock
from tests.support.bridge_harness import ENV, ROOT, BridgeProcess, gyrovert, run_vfc


def test_px4_heartbeat_without_a_flag_gets_the_px4_profile_and_attitude(tmp_path):
    """Issue 12: a PX4 (HEARTBEAT autopilot = MAV_AUTOPILOT_PX4, HIGHRES_IMU only) beside a bridge started
    with no --autopilot got 0 ATTITUDE: the bridge stayed on ArduPilot's RAW_IMU."""
    bridge = BridgeProcess(tmp_path, "--attitude-rate-hz", "0")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "4", "--speedup", "4",
                     "--autopilot", "px4")
    assert bridge.stop() == 0
    assert report["attitude_received"] > 0.9 * report["imu_sent"], (report["attitude_received"], report["imu_sent"])
    stats = bridge.stats()
    assert stats["profile"] == "px4" and stats["imu_message"] == "HIGHRES_IMU", json.dumps(stats, indent=1)
    assert "profile autopilot=px4 source=heartbeat" in bridge.log
    assert "imu_message_switched" not in bridge.log  # chosen from the heartbeat, not found by falling back
    assert report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0


def test_profile_names_for_heartbeat_autopilot_field():
    assert decode.profile_name_for_heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) == "ardupilot"
    assert decode.profile_name_for_heartbeat(mavlink.MAV_AUTOPILOT_PX4) == "px4"
    for other in (mavlink.MAV_AUTOPILOT_GENERIC, mavlink.MAV_AUTOPILOT_PPZ, 250):
        assert decode.profile_name_for_heartbeat(other) == "generic"
    assert decode.PROFILES["generic"].imu_message == "HIGHRES_IMU"  # SI floats: the one the spec fixes


def test_fallback_follows_what_arrives_even_when_the_request_was_acknowledged(tmp_path):
    """--autopilot ardupilot forced beside a PX4 that acknowledges the RAW_IMU request as accepted and goes on
    sending HIGHRES_IMU only: the bridge reads HIGHRES_IMU (before: it waited for RAW_IMU for ever)."""
    bridge = BridgeProcess(tmp_path, "--autopilot", "ardupilot")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "6", "--speedup", "1.5",
                     "--autopilot", "px4", "--accept-unknown-streams")
    assert bridge.stop() == 0
    assert [r[2] for r in report["requests"] if r[0] == "RAW_IMU"] == ["accepted"]  # acknowledged, never sent
    assert "imu_message_switched" in bridge.log and "now_reading=HIGHRES_IMU" in bridge.log and \
        "result=accepted" in bridge.log, bridge.log
    stats = bridge.stats()
    assert stats["imu_message"] == "HIGHRES_IMU" and stats["imu_rate_accepted_hz"] == 200.0
    assert report["attitude_received"] > 50 and report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0


def test_a_second_flight_right_after_the_first_is_taken_at_once(tmp_path):
    """Issue 12: a second flight (same ids, a new UDP port) right after the first lost its first seconds to the
    old sender's 3-s link timeout. Two virtual flight controllers, one after the other with only the first's
    0.5-s linger between them: the second is taken at its first message and every sample is answered."""
    from gyrovert.sim.vfc.virtual_fc import VirtualFlightController, score, synthetic_source

    bridge = BridgeProcess(tmp_path, "--attitude-rate-hz", "0")
    url = f"udpout:127.0.0.1:{bridge.port}"
    sources = [synthetic_source("wobble", duration_s=4.0, rate_hz=200.0, seed=seed) for seed in (1, 2)]
    fcs = [VirtualFlightController(src, url, speedup=2.0, seed=k) for k, src in enumerate(sources)]
    assert fcs[0].wait_for_gyrovert(60.0)
    reports = [fc.run() for fc in fcs]  # back to back: scored only after both have flown
    scores = [score(r, src) for r, src in zip(reports, sources, strict=True)]
    assert bridge.stop() == 0
    for sc in scores:
        assert sc["attitude_received"] > 0.95 * sc["imu_sent"], (sc["attitude_received"], sc["imu_sent"])
        assert sc["gyrovert_mavlink"]["inclination_max_deg"] < 3.0
    assert "autopilot_address_changed" in bridge.log and "requesting the streams again" in bridge.log
    assert bridge.stats()["counts"].get("foreign_imu", 0) == 0


def test_another_system_right_after_the_autopilot_went_silent_is_still_ignored(tmp_path):
    """The same silence does not let other ids in: a sender with system id 42 is counted and never answered."""
    bridge = BridgeProcess(tmp_path, "--attitude-rate-hz", "0")
    first = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "3", "--speedup", "3")
    other = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "3", "--speedup", "3",
                    "--sysid", "42")
    assert bridge.stop() == 0
    stats = bridge.stats()
    assert first["attitude_received"] > 0.9 * first["imu_sent"]
    assert other["attitude_received"] == 0 and other["sources_seen"] == {}  # not one message back
    assert stats["autopilot"] == [1, 1] and stats["counts"]["foreign_imu"] >= 0.9 * other["imu_sent"]
    assert "autopilot_address_changed" not in bridge.log


def test_lost_counts_nothing_at_the_rate_the_autopilot_really_sends(tmp_path):
    """Issue 12: asked for 160 Hz on a 200 Hz loop, ArduPilot keeps a 6-ms interval and sends 167 Hz on 5-ms
    ticks (a 10-ms step in every five); the old counter called 20 % of the samples lost."""
    bridge = BridgeProcess(tmp_path, "--imu-rate-hz", "160", "--attitude-rate-hz", "0")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "6", "--speedup", "2",
                     "--loop-rate-hz", "200")
    assert bridge.stop() == 0
    ts = bridge.stats()["timestamps"]
    assert ts["lost"] == 0, ts
    assert bridge.stats()["imu_rate_accepted_hz"] == 160.0
    assert 160 < ts["accepted"] / 6.0 < 172, ts  # about 167 Hz of flight time arrived
    assert report["counts"].get("fault_lost", 0) == 0


def test_lost_counts_the_samples_really_dropped(tmp_path):
    bridge = BridgeProcess(tmp_path, "--imu-rate-hz", "160", "--attitude-rate-hz", "0")
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "6", "--speedup", "2",
                     "--loop-rate-hz", "200", "--loss", "0.1", "--fault-window", "1", "5", "--seed", "4")
    assert bridge.stop() == 0
    lost = bridge.stats()["timestamps"]["lost"]
    dropped = report["counts"]["fault_lost_imu"]
    assert dropped > 30
    assert abs(lost - dropped) <= 0.2 * dropped, (lost, dropped)


def test_sample_clock_loss_from_sequence_gaps():
    c = SampleClock(max_gap_s=0.5)
    t = 1_000_000
    steps = [5000, 5000, 5000, 5000, 10000] * 20  # 167 Hz on 5-ms ticks, nothing missing
    c.classify(t, 0)
    for dt in steps:
        t += dt
        c.classify(t, 0)
    assert c.counts.lost == 0
    t += 10000
    c.classify(t, 1)  # one message missing across a 10-ms step: one sample
    t += 15000
    c.classify(t, 3)  # three messages missing (IMU and aiding) across 15 ms: 2 samples (mean step 6 ms)
    t += 10000
    c.classify(t, 0)  # a long step with nothing missing: none
    assert c.counts.lost == 1 + 2
    old = SampleClock(0.5)  # without sequence numbers (a file): from the median step
    for tt in (0, 5000, 10000, 15000, 30000):
        old.classify(1_000_000 + tt)
    assert old.counts.lost == 2


def test_demo_with_a_cold_kernel_cache_waits_for_the_bridge(tmp_path):
    """Issue 12: `make demo` on a fresh machine printed 0 ATTITUDE_QUATERNION and nan: the flight started
    while the bridge compiled its kernel. The bridge's first heartbeat now comes after its warm-up, and
    `vfc --run-bridge` waits for it."""
    cache = tmp_path / "empty-cache"
    cache.mkdir()
    env = {k: v for k, v in ENV.items() if k != "GYROVERT_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(cache)
    out = tmp_path / "demo.json"
    # the compiled kernel: the bridge compiles it into the empty cache before it is ready (the slowest start)
    res = subprocess.run(gyrovert("vfc", "--run-bridge", "--synthetic", "turns", "--duration-s", "12", "--speedup",
                                  "8", "--report-json", str(out), "--bridge-arg=--kernel=numba"),
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    doc = json.loads(out.read_text())
    assert any(cache.rglob("*.nbi")), "the kernel was not compiled into the empty cache: the test proves nothing"
    assert doc["attitude_received"] > 0.9 * doc["imu_sent"] / 4  # 50 Hz out of 200
    live, off = doc["gyrovert_mavlink"]["inclination_rmse_deg"], doc["gyrovert_offline"]["inclination_rmse_deg"]
    assert math.isfinite(live) and abs(live - off) <= 0.10 * off, (live, off)
    assert doc["bridge"]["profile"] == "ardupilot"  # from the virtual ArduPilot's heartbeat, no flag
    assert doc["bridge"]["kernel"] == "numba"
    assert "waiting up to" in res.stderr and os.path.exists(out)


def test_the_long_wait_for_a_started_bridge_ends_when_the_bridge_exits(tmp_path):
    """`vfc --run-bridge` waits up to 600 s for the bridge it started (a first run compiles the kernel, over two
    minutes on a loaded machine; 120 s once failed a fresh clone's `make demo`), but not for a bridge that is gone:
    one that exits at once on a bad option ends the wait at once, with a reason."""
    res = subprocess.run(gyrovert("vfc", "--run-bridge", "--synthetic", "turns", "--duration-s", "2",
                                  "--bridge-arg=--no-such-option"),
                         capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "waiting up to 600 s" in res.stderr
    assert "the bridge exited" in res.stderr, res.stderr
    assert "still waiting" not in res.stderr
