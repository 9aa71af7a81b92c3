"""`gyrovert tune`: JSON, config for replay, plot, warnings, and the shipped BROAD demo trial's still start."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gyrovert.estimator import tuning
from gyrovert.mavlink_bridge import cli
from gyrovert.mavlink_bridge.files.csvio import write_imu_csv
from gyrovert.mavlink_bridge.samples import ImuTable
from tests.support.synth import G, noisy_static_imu

ROOT = Path(__file__).resolve().parent.parent
DEMO_IMU = ROOT / "flight_logs" / "broad" / "21_undisturbed_fast_combined.imu.csv.gz"
ARW = tuning.arw_from_deg_s_per_sqrt_hz(5e-3)
VRW = tuning.vrw_from_ug_per_sqrt_hz(200.0)


def run_cli(*argv, capsys):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def static_csv(tmp_path_factory):
    """A 300 s still record at 200 Hz, then 10 s of shaking (which auto-detection must leave out)."""
    t, gyro, accel, _ = noisy_static_imu(300.0, 200.0, gyro=dict(white=ARW, bias=0.002), accel=dict(white=VRW), seed=12)
    rng = np.random.default_rng(1)
    shake_n = 2000
    gyro = np.vstack([gyro, rng.standard_normal((shake_n, 3)) * 0.5])
    accel = np.vstack([accel, np.array([0, 0, -G]) + rng.standard_normal((shake_n, 3)) * 3.0])
    t = np.arange(len(gyro)) / 200.0
    path = tmp_path_factory.mktemp("tune") / "still.csv"
    write_imu_csv(path, ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel))
    return path


def test_json_config_plot(static_csv, tmp_path, capsys):
    config, plot = tmp_path / "tuned.toml", tmp_path / "allan.png"
    code, out, err = run_cli("tune", static_csv, "--json", "--write-config", config, "--plot", plot, capsys=capsys)
    assert code == 0, err
    r = json.loads(out)
    for key in ("gyro_arw_rad_sqrt_s", "accel_vrw_m_s_sqrt_s", "gyro_bias_instability_rad_s"):
        assert len(r[key]) == 3
    np.testing.assert_allclose(r["gyro_arw_rad_sqrt_s"], ARW, rtol=0.10)
    np.testing.assert_allclose(r["accel_vrw_m_s_sqrt_s"], VRW, rtol=0.10)
    assert r["tau_s"] == pytest.approx(tuning.optimal_tau_s(VRW, ARW), rel=0.10)
    assert r["sigma_tilt_rad"] == pytest.approx(tuning.min_tilt_sigma_rad(VRW, ARW), rel=0.10)
    assert r["segment"]["auto_detected"] and r["segment"]["end_s"] < 300.0
    assert r["segment"]["duration_s"] > 290.0
    np.testing.assert_allclose(r["gyro_bias_rad_s"], 0.002, atol=1e-4)
    # 300 s of white noise: no floor, the bias instability is an upper bound, and a warning says so
    assert all(r["gyro_bias_instability_upper_bound"])
    assert any("too short for the gyro bias instability" in w for w in r["warnings"])
    assert not any("ARW" in w for w in r["warnings"])
    assert "too short for the gyro bias instability" in err
    # the config is what replay accepts: the turn-on bias active, the noise figures commented out (they would
    # raise the gated filter's tau floor to tau*); uncommented as it says, the plain filter runs at tau* (eq. 7)
    from gyrovert.mavlink_bridge.cli.filter_options import load_filter_config

    assert load_filter_config(config) == {"initial_gyro_bias_rad_s": pytest.approx(r["gyro_bias_rad_s"], rel=1e-5)}
    code, out, err = run_cli("replay", static_csv, "--config", config, "--json", capsys=capsys)
    assert code == 0, err
    plain = tmp_path / "plain.toml"
    plain.write_text(config.read_text().replace("# gyro_arw", "gyro_arw").replace("# accel_vrw", "accel_vrw")
                     .replace("# plain = true", "plain = true"))
    code, out, err = run_cli("replay", static_csv, "--config", plain, "--json", capsys=capsys)
    assert code == 0, err
    assert json.loads(out)["tau_s"] == pytest.approx(r["tau_s"], rel=1e-5)
    import matplotlib.image

    image = matplotlib.image.imread(plot)
    assert image.shape[0] > 300 and image.shape[1] > 600


def test_human_table(static_csv, capsys):
    code, out, _ = run_cli("tune", static_csv, "--start", 10, "--end", 250, capsys=capsys)
    assert code == 0
    assert "gyro ARW (N)" in out and "tau* =" in out and "eq. 6" in out and "eq. 5" in out
    assert "--start/--end" in out


def test_warns_when_not_static(static_csv, capsys):
    code, out, err = run_cli("tune", static_csv, "--start", 280, "--json", capsys=capsys)
    assert code == 0
    assert any(w.startswith("not static") for w in json.loads(out)["warnings"])


def test_warns_when_short_and_when_clipping(tmp_path, capsys):
    """12 s at 100 Hz with samples pinned at -2 g: enough for the ARW (it needs far less than the
    bias instability), not for the bias instability; and the clipping is reported."""
    t, gyro, accel, _ = noisy_static_imu(12.0, 100.0, gyro=dict(white=ARW), accel=dict(white=VRW), seed=2)
    accel[::50, 2] = -2 * G  # a few samples pinned at the range limit
    path = tmp_path / "short.csv"
    write_imu_csv(path, ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel))
    code, out, _ = run_cli("tune", path, "--json", "--start", 0, capsys=capsys)
    assert code == 0
    r = json.loads(out)
    assert any(w.startswith("accelerometer clipping") and "z: 24" in w for w in r["warnings"])
    assert any(w.startswith("record too short for the gyro bias instability") for w in r["warnings"])
    assert not any("gyro ARW" in w for w in r["warnings"])
    np.testing.assert_allclose(r["gyro_arw_rad_sqrt_s"], ARW, rtol=0.10)


def test_warns_when_no_white_noise_shows(tmp_path, capsys):
    """A gyro whose rate wanders (random walk) far above its white noise: no -1/2 slope to read."""
    t, gyro, accel, _ = noisy_static_imu(60.0, 100.0, gyro=dict(white=1e-6, random_walk=1e-2),
                                         accel=dict(white=VRW), seed=4)
    path = tmp_path / "wander.csv"
    write_imu_csv(path, ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel))
    code, out, _ = run_cli("tune", path, "--json", "--start", 0, capsys=capsys)
    assert code == 0
    assert any(w.startswith("gyro ARW: no -1/2 slope") for w in json.loads(out)["warnings"])


def test_errors_are_reported_not_raised(tmp_path, capsys):
    code, _, err = run_cli("tune", tmp_path / "missing.csv", capsys=capsys)
    assert code == 2 and "missing.csv" in err
    path = tmp_path / "moving.csv"
    rng = np.random.default_rng(0)
    n = 4000
    t = np.arange(n) / 100.0
    gyro = np.column_stack([np.sin(t * k) * (1 + t) for k in (1.0, 1.7, 2.3)]) + rng.standard_normal((n, 3))
    write_imu_csv(path, ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=np.tile([0, 0, -G], (n, 1)) * (1 + t[:, None])))
    code, _, err = run_cli("tune", path, "--start", 20, "--end", 10, capsys=capsys)
    assert code == 2 and "--end" in err  # a wrong command line (exit 1 is for input that cannot be used)


def test_progress_bar(static_csv, capsys):
    code, _, err = run_cli("tune", static_csv, "--progress", "--json", capsys=capsys)
    assert code == 0 and "Allan deviation, 6 axes [" in err and "100%" in err


def test_help_does_not_import_matplotlib():
    code = ("import sys; from mavlink_bridge import cli; cli.build_parser(); "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_broad_demo_still_start(capsys):
    """The shipped BROAD trial 21 rests for its first ~36 s (its `movement` mask starts at 36.3 s):
    figures plausible for a consumer MEMS IMU, and the record is too short for bias instability."""
    code, out, err = run_cli("tune", DEMO_IMU, "--json", capsys=capsys)
    assert code == 0, err
    r = json.loads(out)
    assert r["segment"]["start_s"] == pytest.approx(0.0) and 30.0 < r["segment"]["end_s"] < 36.3
    arw_deg_h = np.array(r["gyro_arw_deg_sqrt_h"])
    vrw_ug = np.array(r["accel_vrw_ug_sqrt_hz"])
    assert np.all((arw_deg_h > 0.1) & (arw_deg_h < 1.5))  # 0.1-1.5 deg/sqrt(h): consumer MEMS gyros
    assert np.all((vrw_ug > 50) & (vrw_ug < 1000))       # 50-1000 ug/sqrt(Hz): consumer accelerometers
    assert 0.5 < r["tau_s"] < 20.0
    assert math.degrees(r["sigma_tilt_rad"]) < 0.1
    assert all(r["gyro_bias_instability_upper_bound"])
    assert any("too short for the gyro bias instability" in w for w in r["warnings"])
