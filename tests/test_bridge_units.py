"""The bridge's pieces in process: unit decoding, timestamps, stream requests, encoding, options."""

from __future__ import annotations

import argparse
import math

import pytest

from gyrovert.estimator import STANDARD_GRAVITY_M_S2, ComplementaryFilter
from gyrovert.mavlink_bridge.cli.bridge import add_arguments, bridge_params_from_args, options_from_args
from gyrovert.mavlink_bridge.live import decode, encode
from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser, pack
from gyrovert.mavlink_bridge.live.stream_request import MAX_TRIES, StreamRequester
from gyrovert.mavlink_bridge.live.timebase import UNIX_THRESHOLD_US, ClockVerdict, SampleClock

TX = new_parser(1, 1)


def _roundtrip(msg):
    """Through the wire and back, as the bridge sees it (MAVLink 2, extension fields included)."""
    return new_parser(1, 191).parse_buffer(pack(TX, msg))[0]


def test_ardupilot_raw_imu_milli_units_to_si_and_clipping():
    m = _roundtrip(mavlink.MAVLink_raw_imu_message(123456, 1000, -500, -1000, 1000, 0, -250, 0, 0, 0, 2, 0))
    assert m.id == 2 and decode.imu_instance(m) == 2  # the MAVLink 2 extension field survived
    r = decode.decode_imu(m, decode.PROFILES["ardupilot"])
    assert r.time_us == 123456
    assert r.accel_m_s2 == pytest.approx((STANDARD_GRAVITY_M_S2, -STANDARD_GRAVITY_M_S2 / 2, -STANDARD_GRAVITY_M_S2))
    assert r.gyro_rad_s == pytest.approx((1.0, 0.0, -0.25))
    assert not r.accel_clipped and not r.gyro_clipped
    clipped = decode.decode_imu(_roundtrip(mavlink.MAVLink_raw_imu_message(1, 32767, 0, -1000, 0, -32768, 0,
                                                                           0, 0, 0, 0, 0)),
                                decode.PROFILES["ardupilot"])
    assert clipped.accel_clipped and clipped.gyro_clipped


def test_scaled_imu_instances_and_highres_flags():
    m2 = _roundtrip(mavlink.MAVLink_scaled_imu2_message(2500, 0, 0, -1000, 0, 0, 0, 0, 0, 0, 0))
    assert decode.imu_instance(m2) == 1
    r = decode.decode_imu(m2, decode.PROFILES["px4"])
    assert r.time_us == 2_500_000 and r.accel_m_s2[2] == pytest.approx(-STANDARD_GRAVITY_M_S2)
    hr = _roundtrip(mavlink.MAVLink_highres_imu_message(10, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0,
                                                        0b111000, 0))
    r = decode.decode_imu(hr, decode.PROFILES["px4"])
    assert r.gyro_valid and not r.accel_valid  # only the gyro fields were updated
    assert r.gyro_rad_s == pytest.approx((0.01, 0.02, 0.03))
    legacy = _roundtrip(mavlink.MAVLink_highres_imu_message(10, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert decode.decode_imu(legacy, decode.PROFILES["px4"]).accel_valid  # 0: a sender that never fills the mask
    with pytest.raises(ValueError, match="raw_gyro_rad_s_per_lsb"):
        decode.UnitProfile("x", 1.0, 0.0, 1.0, "RAW_IMU")


def test_sample_clock_classifies_duplicates_order_loss_gaps_and_reboots():
    c = SampleClock(max_gap_s=0.5)
    seq = [1_000_000, 1_005_000, 1_005_000, 1_010_000, 1_007_000, 1_030_000, 2_000_000, 2_005_000, 1000]
    got = [c.classify(t) for t in seq]
    assert got == [ClockVerdict.ACCEPT, ClockVerdict.ACCEPT, ClockVerdict.DUPLICATE, ClockVerdict.ACCEPT,
                   ClockVerdict.OUT_OF_ORDER, ClockVerdict.ACCEPT, ClockVerdict.GAP, ClockVerdict.ACCEPT,
                   ClockVerdict.REBOOT]
    k = c.counts
    assert (k.duplicates, k.out_of_order, k.gaps, k.reboots, k.lost) == (1, 1, 1, 1, 3)  # 1.010 -> 1.030: 3 lost
    assert c.seconds(1000) == pytest.approx(0.001) and not k.unix_time
    u = SampleClock(0.5)
    u.classify(UNIX_THRESHOLD_US * 2)
    assert u.counts.unix_time and u.seconds(UNIX_THRESHOLD_US * 2 + 5000) == pytest.approx(0.005)
    with pytest.raises(ValueError, match="max_gap_s"):
        SampleClock(0.0)


def test_stream_request_steps_down_on_denied_and_retries_unanswered():
    r = StreamRequester()
    r.request("RAW_IMU", 50.0)
    assert r.due(0.0) == (mavlink.MAVLINK_MSG_ID_RAW_IMU, 50.0)
    assert r.due(0.1) is None  # one in flight, waiting for its ack
    assert r.on_ack(mavlink.MAV_CMD_REQUEST_MESSAGE, 0) is None  # another command's ack
    st = r.on_ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_DENIED)
    assert st.result == "pending" and st.asking_hz == 40.0
    assert r.due(0.11) == (mavlink.MAVLINK_MSG_ID_RAW_IMU, 40.0)
    st = r.on_ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED)
    assert st.result == "accepted" and st.accepted_hz == 40.0 and st.denied == [50.0] and r.idle
    r.request("VFR_HUD", 10.0)
    now = 1.0
    for _ in range(MAX_TRIES):
        assert r.due(now) is not None
        now += 1.0
    assert r.due(now) is None and r.streams[mavlink.MAVLINK_MSG_ID_VFR_HUD].result == "unanswered"


def test_encoders_never_send_non_finite_numbers():
    att = ComplementaryFilter().update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    mav = new_parser(1, 191)
    assert encode.encode_attitude(mav, att, 5) is not None
    bad = type(att)(att.t_s, (math.nan, 0.0, 0.0, 0.0), math.nan, 0.0, 0.0, att.rates_rad_s, att.diagnostics)
    assert encode.encode_attitude(mav, bad, 5) is None and encode.encode_attitude_quaternion(mav, bad, 5) is None
    bufs = encode.encode_named_floats(mav, {"a": 1.0, "b": math.nan, "c": math.inf}, 5)
    assert len(bufs) == 1
    out = new_parser(1, 1).parse_buffer(bufs[0])[0]
    assert out.get_srcComponent() == 191 and out.name == "a" and out.value == 1.0


def _parse(argv):
    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(argv)


def test_config_file_sets_options_and_filter_table_command_line_wins(tmp_path):
    cfg = tmp_path / "bridge.toml"
    cfg.write_text('connect = "udpin:0.0.0.0:14550"\nimu_rate_hz = 100\nautopilot = "px4"\n'
                   "require_signing = false\n[filter]\ntau_s = 1.5\n")
    args = _parse(["--config", str(cfg), "--imu-rate-hz", "250"])
    opts = options_from_args(args)
    assert opts.connect == "udpin:0.0.0.0:14550" and opts.autopilot == "px4" and opts.imu_rate_hz == 250.0
    assert opts.imu_message_name == "HIGHRES_IMU"
    assert bridge_params_from_args(args).tau_s == 1.5
    cfg.write_text('connect = "udpin:0.0.0.0:1"\nimu_rate = 100\n')
    with pytest.raises(ValueError, match="unknown key 'imu_rate'"):
        options_from_args(_parse(["--config", str(cfg)]))
    with pytest.raises(ValueError, match="--connect URL is required"):
        options_from_args(_parse([]))
    with pytest.raises(ValueError, match="autopilot must be one of"):
        options_from_args(_parse(["--connect", "udpin:0.0.0.0:1", "--autopilot", "inav"]))
    cfg.write_text('connect = "udpin:0.0.0.0:1"\nimu_rate_hz = "fast"\n')
    with pytest.raises(ValueError, match="imu_rate_hz must be a float"):
        options_from_args(_parse(["--config", str(cfg)]))


def test_bad_urls_are_refused_with_the_expected_form():
    from gyrovert.mavlink_bridge.live.connection import LinkError, open_link

    for url in ("udpin:localhost", "carrier-pigeon:1", "udpout:host:99999"):
        with pytest.raises(LinkError, match="expected"):
            open_link(url)


def test_bridge_command_rejects_bad_options_without_starting(tmp_path, capsys):
    from gyrovert.mavlink_bridge.cli import main

    assert main(["bridge", "--connect", "udpin:nohost"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    key = tmp_path / "k"
    key.write_text("")
    assert main(["bridge", "--connect", "udpin:127.0.0.1:0", "--signing-key-file", str(key)]) == 2
    assert "empty" in capsys.readouterr().err
    assert main(["bridge", "--connect", "udpin:127.0.0.1:0", "--require-signing"]) == 2
    assert "needs a key" in capsys.readouterr().err


def test_json_log_lines_and_clean_exit_after_duration(tmp_path):
    import json
    import subprocess
    import sys

    from tests.support.bridge_harness import ENV, ROOT, free_udp_port

    res = subprocess.run([sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "bridge", "--connect",
                          f"udpin:127.0.0.1:{free_udp_port()}", "--duration-s", "1.2", "--status-interval-s", "0.5",
                          "--log-format", "json"], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=30)
    assert res.returncode == 0
    events = [json.loads(line) for line in res.stderr.splitlines()]
    names = [e["event"] for e in events]
    assert names[0] == "start" and names[-1] == "stop" and "status" in names
    status = next(e for e in events if e["event"] == "status")
    assert status["waiting"] == "for the autopilot's heartbeat" and status["imu_hz"] == 0
