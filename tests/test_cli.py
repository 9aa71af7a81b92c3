"""`gyrovert replay` end to end, as a subprocess of the installed console script."""

import csv
import math

import numpy as np
import pytest

from gyrovert.mavlink_bridge.files.csvio import OUTPUT_COLUMNS
from tests.support.cli import run
from tests.support.synth import piecewise_rate_motion


@pytest.fixture
def imu_csv(tmp_path):
    t, gyro, accel, q = piecewise_rate_motion([(1.0, 0.0, 0.0, 0.0), (1.0, 0.5, 0.2, 0.1)], 100.0)
    path = tmp_path / "imu.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "gx", "gy", "gz", "ax", "ay", "az", "airspeed", "vn", "ve", "vd"])
        for i in range(len(t)):
            w.writerow([f"{t[i]:.6f}", *gyro[i], *accel[i], "", "", "", ""])  # aiding columns present, empty
    ref = tmp_path / "ref.csv"
    with open(ref, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "qw", "qx", "qy", "qz"])
        for i in range(len(t)):
            w.writerow([f"{t[i]:.6f}", *q[i]])
    return path, ref, len(t)


def test_replay_writes_the_contract(imu_csv, tmp_path):
    path, ref, n = imu_csv
    out = tmp_path / "out.csv"
    p = run("replay", path, "-o", out, "--tau", "0.5", "--reference", ref)
    assert "skipped: none" in p.stdout and "| gyrovert |" in p.stdout
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0][:8]) == OUTPUT_COLUMNS and "status" in rows[0]
    assert len(rows) == n + 1
    data = np.array(rows[1:], float)
    assert np.all(np.isfinite(data[:, :8]))
    # exact sensors: the estimate is the truth, and the score says so
    assert float(p.stdout.split("| gyrovert |")[-1].split("|")[0]) < 0.01


def test_bad_rows_are_skipped_and_counted(imu_csv, tmp_path):
    path, _, n = imu_csv
    lines = path.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[2], "abc", 1)  # non-numeric gyro
    lines[9] = lines[9].replace(lines[9].split(",")[4], "nan", 1)  # NaN accel
    lines.insert(12, lines[11])  # duplicate time
    lines.insert(20, "0.001000" + lines[20][lines[20].index(","):])  # time going back
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    p = run("replay", path, "-o", out, "--json")
    import json

    summary = json.loads(p.stdout)
    assert summary["skipped_total"] == 4
    assert summary["skipped"] == {"non-numeric or non-finite required value": 2, "t not increasing": 2}
    assert summary["samples"] == n - 2
    assert len(out.read_text().splitlines()) == n - 2 + 1


def test_missing_column_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,gx,gy,gz,ax,ay\n0,0,0,0,0,0\n")
    p = run("replay", path, check=False)
    assert p.returncode == 1  # the input's content cannot be used (2 is for a wrong command line)
    assert "missing required column 'az'" in p.stderr


def test_noise_figures_set_tau_and_bad_values_are_refused(imu_csv):
    path, _, _ = imu_csv
    import json

    s = json.loads(run("replay", path, "--arw", "1e-3", "--vrw", "1e-2", "--plain", "--json").stdout)
    assert s["tau_s"] == pytest.approx(1e-2 / (9.80665 * 1e-3))
    assert math.isfinite(s["predicted_tilt_sigma_deg"])
    p = run("replay", path, "--tau", "-1", check=False)
    assert p.returncode == 2 and "tau_s" in p.stderr


def test_help_answers(tmp_path):
    p = run("replay", "--help")
    assert "--tau" in p.stdout and "--reference" in p.stdout


def test_config_file_and_override(imu_csv, tmp_path):
    import json

    path, _, _ = imu_csv
    cfg = tmp_path / "gyrovert.toml"
    cfg.write_text("[filter]\ntau_s = 0.75\nmax_gap_s = 0.2\n")
    assert json.loads(run("replay", path, "--config", cfg, "--json").stdout)["tau_s"] == 0.75  # fixed tau
    assert json.loads(run("replay", path, "--config", cfg, "--tau", "3", "--json").stdout)["tau_s"] == 3.0
    cfg.write_text("[filter]\ntau = 0.75\n")
    p = run("replay", path, "--config", cfg, check=False)
    assert p.returncode == 2 and "unknown [filter] key(s) tau" in p.stderr


def test_readme_parameter_table_is_the_declaration():
    from gyrovert.mavlink_bridge.cli.filter_options import parameters_markdown
    from tests.support.paths import ROOT

    assert parameters_markdown() in (ROOT / "README.md").read_text(), \
        "README's parameter table is stale: paste the output of python -m gyrovert.mavlink_bridge.cli.filter_options"


def test_replay_against_a_reference_measures_the_imu_delay():
    """The shipped BROAD trial: the gyro lags the optical reference by 0.6875 samples (2.41 ms); the report says
    so and names the option, and declaring it takes the lag out (measured 1.66 -> 1.18 deg)."""
    import json

    from tests.support.paths import ROOT

    imu = ROOT / "flight_logs/broad/21_undisturbed_fast_combined.imu.csv.gz"
    ref = ROOT / "flight_logs/broad/21_undisturbed_fast_combined.reference.csv.gz"
    text = run("replay", imu, "--reference", ref).stdout
    assert "The gyro lags this reference by 2.41 ms" in text and "--imu-delay-s 0.00240625" in text
    plain = json.loads(run("replay", imu, "--reference", ref, "--json").stdout)
    declared = json.loads(run("replay", imu, "--reference", ref, "--json", "--imu-delay-s", "0.00240625").stdout)
    assert plain["score"]["gyro_delay_s"] == pytest.approx(0.0024062, abs=2e-7)
    assert declared["imu_delay_s"] == 0.00240625 and plain["imu_delay_s"] == 0.0
    rmse = [s["score"]["gyrovert"]["inclination_rmse_deg"] for s in (plain, declared)]
    assert rmse[1] < 0.75 * rmse[0]


def test_replay_records_the_latitude_it_was_given_and_refuses_one_off_the_earth():
    import json

    from tests.support.paths import ROOT

    log = ROOT / "flight_logs/ardupilot/arduplane_1s.BIN"
    assert json.loads(run("replay", log, "--json").stdout)["latitude_deg"] is None  # a flat Earth unless given
    assert json.loads(run("replay", log, "--json", "--latitude-deg", "-35.36").stdout)["latitude_deg"] == -35.36
    p = run("replay", log, "--latitude-deg", "95", check=False)
    assert p.returncode == 2 and "latitude_deg must be the flight's latitude" in p.stderr
    assert "Traceback" not in p.stderr
