"""``gyrovert sim``: the listing, the five output files and their contracts, errors, missing references."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from gyrovert.mavlink_bridge.cli import main
from gyrovert.mavlink_bridge.files.csvio import read_attitude_csv, read_imu_csv
from gyrovert.sim.flight.scenarios import SCENARIOS


def test_list_prints_one_scenario_a_line_name_first(capsys):
    assert main(["sim", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(SCENARIOS)


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "turn30"
    import io
    from contextlib import redirect_stderr, redirect_stdout

    err, stdout = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(stdout):
        rc = main(["sim", "turn30", "-o", str(out), "--duration-s", "25", "--rate-hz", "100", "--seed", "3"])
    return out, rc, stdout.getvalue(), err.getvalue()


def test_sim_writes_the_five_files(sim_dir):
    out, rc, stdout, stderr = sim_dir
    assert rc == 0, stderr
    for name in ("imu.csv", "truth.csv", "estimate.csv", "report.json", "attitude.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "attitude.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "100%" in stderr  # the progress bar
    assert "accelerometer-bias floor" in stdout and "vqf" in stdout


def test_imu_csv_follows_the_replay_contract_with_sparse_aiding(sim_dir):
    out = sim_dir[0]
    assert (out / "imu.csv").read_text().splitlines()[0] == "t,gx,gy,gz,ax,ay,az,airspeed,vn,ve,vd"
    table, report = read_imu_csv(out / "imu.csv")
    assert report.rows_skipped == 0 and 2400 < len(table) <= 2500  # 25 s at 100 Hz, a few dropped
    assert np.all(np.diff(table.t_s) > 0)
    gps = np.isfinite(table.vel_ned_m_s[:, 0])
    assert 0.08 * len(table) * 0.5 < gps.sum() < 0.12 * len(table) * 0.5 + 2  # 5 Hz of 100 Hz
    airspeed = table.airspeed_m_s[np.isfinite(table.airspeed_m_s)]
    assert 200 < airspeed.size < 300 and 45 < airspeed.mean() < 65  # 10 Hz, c172x at 100 kt
    assert np.median(table.accel_m_s2[:200, 2]) == pytest.approx(-9.8, abs=0.2)


def test_truth_and_estimate_line_up_and_replay_scores_them(sim_dir, capsys):
    out = sim_dir[0]
    t_ref, q_ref, _, _ = read_attitude_csv(out / "truth.csv")
    t_est, q_est, _, _ = read_attitude_csv(out / "estimate.csv")
    np.testing.assert_allclose(t_ref, t_est)
    np.testing.assert_allclose(np.linalg.norm(q_ref, axis=1), 1.0, atol=1e-9)
    assert main(["replay", str(out / "imu.csv"), "--reference", str(out / "truth.csv"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["score"]["samples_scored"] == len(t_ref)
    report = json.loads((out / "report.json").read_text())
    assert report["scenario"] == "turn30" and report["aircraft"] == "c172x" and report["rate_hz"] == 100.0
    for est in ("gyrovert", "plain", "accel_only"):
        s = report["scores"][est]
        assert {"tilt_rmse_run_deg", "tilt_max_manoeuvre_deg", "roll_rmse_run_deg", "pitch_max_run_deg",
                "recovery_s"} <= set(s)
    assert 0 < report["accel_bias_floor_deg"] < 1


@pytest.mark.parametrize("argv,message", [
    (["sim", "nosuch", "-o", "x"], "unknown scenario 'nosuch'"),
    (["sim", "turn30", "-o", "x", "--imu-model", "nope"], "unknown IMU preset 'nope'"),
    (["sim", "turn30", "-o", "x", "--imu", "nope"], "unknown IMU preset 'nope'"),  # the old spelling still works
    (["sim", "takeoff", "-o", "x", "--aircraft", "f16"], "is flown with c172x"),
    (["sim", "turn30", "-o", "x", "--duration-s", "3"], "at least 20 s"),
    (["sim", "turn30"], "give a SCENARIO and -o DIR"),
    (["sim", "turn30", "-o", "x", "--vibration", "lots"], "bad option"),
])
def test_bad_arguments_exit_2_with_a_message(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_missing_reference_packages_are_reported_not_raised(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "vqf", None)
    monkeypatch.setitem(sys.modules, "imufusion", None)
    # the old option names (--duration, --rate) stay as hidden aliases of --duration-s, --rate-hz
    assert main(["sim", "turn15", "-o", str(tmp_path), "--duration", "20", "--rate", "50", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "vqf            unavailable: vqf is not installed" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert "fusion" in report["unavailable"] and "gyrovert" in report["scores"]
