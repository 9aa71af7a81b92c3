"""`gyrovert tune` on real records: a segment with motion is called not static, and what --write-config writes
does not make `replay --config` worse (it did: BROAD trial 21 1.49 -> 1.69 deg, PX4 sample 0.154 -> 0.175)."""

import json
from pathlib import Path

import pytest

from gyrovert.mavlink_bridge import cli

ROOT = Path(__file__).resolve().parent.parent
PX4 = ROOT / "flight_logs" / "px4" / "sample.ulg"
BROAD = ROOT / "flight_logs" / "broad" / "21_undisturbed_fast_combined"


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_segment_with_motion_is_not_static(capsys):
    code, out, err = run_cli(["tune", PX4, "--start", -5, "--end", 1e9, "--json"], capsys)
    assert code == 0, err
    r = json.loads(out)
    assert any(w.startswith("not static") for w in r["warnings"]), r["warnings"]
    assert r["gyro_arw_rad_sqrt_s"][0] > 1e-2  # what the motion makes of the ARW
    code, out, err = run_cli(["tune", PX4, "--start", 122, "--end", 150, "--json"], capsys)
    assert code == 0, err
    r = json.loads(out)
    assert not any(w.startswith("not static") for w in r["warnings"]), r["warnings"]
    assert r["gyro_arw_rad_sqrt_s"][0] < 1e-4


@pytest.fixture(scope="module")
def px4_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("tunecfg")
    assert cli.main(["convert", str(PX4), "-o", str(d / "px4.csv"), "--reference-out", str(d / "ref.csv")]) == 0
    return d / "px4.csv", d / "ref.csv"


@pytest.mark.parametrize("record", ["px4", "broad21"])
def test_what_tune_writes_does_not_make_replay_worse(record, px4_csv, tmp_path, capsys):
    imu, ref = px4_csv if record == "px4" else (Path(f"{BROAD}.imu.csv.gz"), Path(f"{BROAD}.reference.csv.gz"))
    config = tmp_path / "tuned.toml"
    code, _, err = run_cli(["tune", imu, "--write-config", config], capsys)
    assert code == 0, err

    def rmse(*extra):
        code, out, err = run_cli(["replay", imu, "--reference", ref, "--json", *extra], capsys)
        assert code == 0, err
        return json.loads(out)["score"]["gyrovert"]["inclination_rmse_deg"]

    without, with_config = rmse(), rmse("--config", config)
    assert with_config <= without * (1 + 1e-4), (without, with_config)  # equal within 1e-4 on a still start
    if record == "px4":  # the log starts moving: the measured turn-on bias helps
        assert with_config < 0.95 * without
