"""`gyrovert replay LOG --report`, many logs at once, and `gyrovert convert`, as the installed command."""

from __future__ import annotations

import json

import numpy as np

from tests.support.cli import run
from tests.support.paths import ROOT

LOGS = ROOT / "flight_logs"
HEXA = LOGS / "ardupilot" / "arducopter_hexa_gentle.bin"
PLANE = LOGS / "ardupilot" / "arduplane_1s.BIN"
ULG = LOGS / "px4" / "sample.ulg"


def test_replay_a_log_writes_the_estimate_and_a_report(tmp_path):
    out, rep = tmp_path / "hexa.csv", tmp_path / "report"
    p = run("replay", HEXA, "-o", out, "--report", rep)
    assert "Difference from the autopilot's attitude" in p.stdout and "| gyrovert |" in p.stdout
    summary = json.loads((rep / "summary.json").read_text())
    assert summary["autopilot"] == "ArduCopter V4.0.3" and summary["samples"] == 2055
    assert 0 < summary["difference"]["inclination_rms_deg"] < 1.25
    # the VIBE clip counter rises from 0 to 135 over the flight (ArduPilot's own count, read from the log)
    assert summary["autopilot_clip_events"] == 135 and len(summary["vibration_rms_m_s2"]) == 3
    assert (rep / "attitude.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "# gyrovert replay" in (rep / "summary.md").read_text()
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape[0] == 2055 and abs(data[0, 0] - 65.032125) < 1e-6  # t: the log's time since boot


def test_many_logs_give_one_row_each(tmp_path):
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"ULog\x01\x12\x35" + bytes(100))
    p = run("replay", ULG, PLANE, junk, "--jobs", "2", "--report", tmp_path / "rep", check=False)
    assert p.returncode == 1  # one log could not be read: said in its row, the others are reported
    rows = [line for line in p.stdout.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == 4 and "sample.ulg" in rows[1] and "arduplane_1s.BIN" in rows[2] and "junk.ulg" in rows[3]
    assert "4/4" not in p.stdout and "3/3" in p.stderr  # the progress bar goes to stderr
    assert (tmp_path / "rep" / "sample.ulg" / "attitude.png").exists()
    assert "Traceback" not in p.stderr


def test_convert_then_replay_the_csv_gives_the_same_score(tmp_path):
    imu, ref = tmp_path / "imu.csv", tmp_path / "ref.csv"
    p = run("convert", HEXA, "-o", imu, "--reference-out", ref)
    assert "wrote 2055 samples" in p.stdout
    header = imu.read_text().splitlines()[0]
    assert header == "t,gx,gy,gz,ax,ay,az,mx,my,mz,vn,ve,vd"  # the log's MAG, in gauss
    via_csv = json.loads(run("replay", imu, "--reference", ref, "--json").stdout)
    direct = json.loads(run("replay", HEXA, "--json").stdout)
    assert abs(via_csv["score"]["gyrovert"]["inclination_rmse_deg"]
               - direct["difference"]["inclination_rms_deg"]) < 0.02


def test_a_damaged_log_is_a_message_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(PLANE.read_bytes()[:300])
    p = run("replay", bad, check=False)
    assert p.returncode == 1 and "gyrovert replay:" in p.stderr and "Traceback" not in p.stderr
    p = run("convert", bad, "-o", tmp_path / "x.csv", check=False)
    assert p.returncode == 1 and "gyrovert convert:" in p.stderr and "Traceback" not in p.stderr
