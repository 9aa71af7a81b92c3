"""Input in the wrong units or axes: found from the data, reported with the option that fixes it, and the
option gives the same estimate as the file in the contract's units. Real data: the shipped PX4 sample (as a
CSV) and the shipped BROAD trial 21."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from gyrovert.estimator.input_check import InputUnits, check_imu, rest_mask
from gyrovert.mavlink_bridge import cli
from gyrovert.mavlink_bridge.files.csvio import read_attitude_csv, read_imu_csv

ROOT = Path(__file__).resolve().parent.parent
PX4 = ROOT / "flight_logs" / "px4" / "sample.ulg"
BROAD = ROOT / "flight_logs" / "broad" / "21_undisturbed_fast_combined"
FLIP = np.array([1.0, -1.0, -1.0])

# case -> (how the file is spoilt: t, gyro, accel -> t, gyro, accel; the option that declares it)
CASES = {
    "gyro_deg_s": (lambda t, g, a: (t, np.degrees(g), a), ["--gyro-unit", "deg/s"]),
    "accel_g": (lambda t, g, a: (t, g, a / 9.80665), ["--accel-unit", "g"]),
    "time_ms": (lambda t, g, a: (t * 1e3, g, a), ["--time-unit", "ms"]),
    "time_us": (lambda t, g, a: (t * 1e6, g, a), ["--time-unit", "us"]),
    "z_up_flu": (lambda t, g, a: (t, g * FLIP, a * FLIP), ["--frame", "flu"]),
    "gravity_sign": (lambda t, g, a: (t, g, -a), ["--accel-sign", "gravity"]),
}


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _write(path: Path, t, g, a) -> None:
    with open(path, "w") as fh:
        fh.write("t,gx,gy,gz,ax,ay,az\n")
        np.savetxt(fh, np.column_stack([t, g, a]), fmt=["%.6f"] + ["%.12g"] * 6, delimiter=",")


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """name -> (imu csv, reference csv) of the two real records in the contract's units."""
    d = tmp_path_factory.mktemp("units")
    code = cli.main(["convert", str(PX4), "-o", str(d / "px4.csv"), "--reference-out", str(d / "px4_ref.csv")])
    assert code == 0
    return {"px4": (d / "px4.csv", d / "px4_ref.csv"),
            "broad21": (Path(f"{BROAD}.imu.csv.gz"), Path(f"{BROAD}.reference.csv.gz"))}


def _score(argv, capsys) -> dict:
    code, out, err = run_cli(["replay", *argv, "--json"], capsys)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("record", ["px4", "broad21"])
@pytest.mark.parametrize("case", list(CASES))
def test_wrong_unit_is_an_error_and_the_option_fixes_it(records, record, case, tmp_path, capsys):
    imu, ref = records[record]
    table, _ = read_imu_csv(imu)
    spoil, option = CASES[case]
    t, g, a = spoil(table.t_s, table.gyro_rad_s, table.accel_m_s2)
    wrong = tmp_path / f"{case}.csv"
    _write(wrong, t, g, a)
    ref_arg = ref
    if case.startswith("time"):  # the same export: the reference in the same time unit
        t_ref, q_ref, scored, _ = read_attitude_csv(ref)
        scored = np.ones(len(t_ref)) if scored is None else scored.astype(float)
        ref_arg = tmp_path / "ref.csv"
        with open(ref_arg, "w") as fh:
            fh.write("t,qw,qx,qy,qz,scored\n")
            np.savetxt(fh, np.column_stack([t_ref * (1e3 if case == "time_ms" else 1e6), q_ref, scored]),
                       fmt=["%.6f"] + ["%.12g"] * 4 + ["%d"], delimiter=",")
    code, out, err = run_cli(["replay", wrong, "--reference", ref_arg], capsys)
    assert code == 1 and "error" in err and " ".join(option) in err, err
    right = _score([imu, "--reference", ref], capsys)
    fixed = _score([wrong, "--reference", ref_arg, *option], capsys)
    assert fixed["score"]["samples_scored"] == right["score"]["samples_scored"] > 1000
    assert fixed["score"]["gyrovert"]["inclination_rmse_deg"] == pytest.approx(
        right["score"]["gyrovert"]["inclination_rmse_deg"], rel=1e-3, abs=1e-3)
    assert "input_findings" not in fixed


def _parts(records, record):
    """(rest, motion) slices of a record: the samples the unit check finds still, and the others."""
    table, _ = read_imu_csv(records[record][0])
    t, g, a = table.t_s, table.gyro_rad_s, table.accel_m_s2
    rest = rest_mask(t, g, a)
    assert rest.sum() > 2000 and (~rest).sum() > 2000
    return (t[rest], g[rest], a[rest]), (t[~rest], g[~rest], a[~rest])


@pytest.mark.parametrize("record", ["px4", "broad21"])
def test_each_case_is_found_at_rest_and_in_motion(records, record):
    for part_name, (t, g, a) in zip(("rest", "motion"), _parts(records, record), strict=True):
        assert check_imu(t, g, a) == [], part_name
        for case, (spoil, option) in CASES.items():
            findings = check_imu(*spoil(t, g, a))
            errors = [f for f in findings if f.severity == "error"]
            assert len(errors) == 1, (part_name, case, findings)
            field = option[0][2:].replace("-unit", "").replace("-", "_")
            assert {field: option[1]} in errors[0].fixes, (part_name, case, errors[0])


def test_a_gyro_in_other_axes_than_the_accelerometer_is_found_in_motion(records):
    _, (t, g, a) = _parts(records, "px4")
    findings = check_imu(t, g * FLIP, a)
    assert [f.concept for f in findings] == ["axes"] and findings[0].severity == "error"


def test_several_wrong_at_once_are_all_named(records, tmp_path, capsys):
    table, _ = read_imu_csv(records["px4"][0])
    wrong = tmp_path / "all.csv"
    _write(wrong, table.t_s * 1e3, np.degrees(table.gyro_rad_s), -table.accel_m_s2 / 9.80665)
    code, _, err = run_cli(["replay", wrong], capsys)
    assert code == 1
    for option in ("--time-unit ms", "--accel-unit g", "--accel-sign gravity", "--gyro-unit deg/s"):
        assert option in err, err
    code, _, err = run_cli(["replay", wrong, "--time-unit", "ms", "--gyro-unit", "deg/s", "--accel-unit", "g",
                            "--accel-sign", "gravity"], capsys)
    assert code == 0 and "warning" not in err, err


def test_a_declared_frame_turns_the_sign_finding_into_a_warning(records, capsys):
    # an upside-down sensor is possible: declaring the frame says so, and the command goes on
    table, _ = read_imu_csv(records["px4"][0])
    f = check_imu(table.t_s, table.gyro_rad_s, -table.accel_m_s2, InputUnits(), frozenset({"frame"}))
    assert [x.severity for x in f] == ["warning"]


def test_tune_says_deg_s_and_the_option_gives_the_same_tau(records, tmp_path, capsys):
    table, _ = read_imu_csv(records["px4"][0])
    wrong = tmp_path / "deg.csv"
    _write(wrong, table.t_s, np.degrees(table.gyro_rad_s), table.accel_m_s2)
    code, _, err = run_cli(["tune", wrong], capsys)
    assert code == 1 and "--gyro-unit deg/s" in err
    code, out, err = run_cli(["tune", records["px4"][0], "--json"], capsys)
    assert code == 0, err
    right = json.loads(out)["tau_s"]
    code, out, err = run_cli(["tune", wrong, "--json", "--gyro-unit", "deg/s"], capsys)
    assert code == 0, err
    assert json.loads(out)["tau_s"] == pytest.approx(right, rel=1e-4) and 1.0 < right < 3.0


def test_convert_writes_a_declared_file_in_the_contract(records, tmp_path, capsys):
    table, _ = read_imu_csv(records["px4"][0])
    wrong = tmp_path / "g.csv"
    _write(wrong, table.t_s, table.gyro_rad_s, table.accel_m_s2 / 9.80665)
    code, _, err = run_cli(["convert", wrong, "-o", tmp_path / "fixed.csv"], capsys)
    assert code == 1 and "--accel-unit g" in err
    code, _, err = run_cli(["convert", wrong, "-o", tmp_path / "fixed.csv", "--accel-unit", "g"], capsys)
    assert code == 0, err
    fixed, _ = read_imu_csv(tmp_path / "fixed.csv")
    np.testing.assert_allclose(fixed.accel_m_s2, table.accel_m_s2, rtol=1e-8, atol=1e-8)


def test_unit_options_on_a_flight_log_are_refused(capsys):
    code, _, err = run_cli(["replay", PX4, "--gyro-unit", "deg/s"], capsys)
    assert code == 1 and "CSV input only" in err


def test_the_time_unit_leaves_a_reference_in_seconds_alone(records, tmp_path, capsys):
    imu, ref = records["px4"]
    table, _ = read_imu_csv(imu)
    wrong = tmp_path / "ms.csv"
    _write(wrong, table.t_s * 1e3, table.gyro_rad_s, table.accel_m_s2)
    fixed = _score([wrong, "--reference", ref, "--time-unit", "ms"], capsys)
    right = _score([imu, "--reference", ref], capsys)
    assert fixed["score"]["samples_scored"] == right["score"]["samples_scored"]
    assert math.isclose(fixed["score"]["gyrovert"]["inclination_rmse_deg"],
                        right["score"]["gyrovert"]["inclination_rmse_deg"], rel_tol=1e-3)


@pytest.mark.parametrize("kind", ["zeros", "noise", "constant_time", "repeated_time", "short"])
def test_degenerate_records_give_findings_not_exceptions(kind):
    rng = np.random.default_rng(3)
    n = 5000
    t = np.arange(n) / 200.0
    level = np.tile([0.0, 0.0, -9.80665], (n, 1))
    t, g, a = {
        "zeros": (t, np.zeros((n, 3)), np.zeros((n, 3))),
        "noise": (t, rng.standard_normal((n, 3)) * 100, rng.standard_normal((n, 3)) * 100),
        "constant_time": (np.zeros(n), np.zeros((n, 3)), level),
        "repeated_time": (np.repeat(t[: n // 2], 2), np.zeros((n, 3)), level),
        "short": (t[:30], np.zeros((30, 3)), level[:30]),
    }[kind]
    findings = check_imu(t, g, a)
    assert all(f.severity in ("error", "warning") and f.found for f in findings)
    if kind in ("zeros", "noise"):
        assert any(f.concept == "accel" and f.severity == "error" for f in findings)


BROAD_TRIALS = ["01_undisturbed_slow_rotation_A", "04_undisturbed_slow_rotation_with_breaks_A",
                "06_undisturbed_fast_rotation_A", "10_undisturbed_slow_translation_A",
                "15_undisturbed_fast_translation_A", "21_undisturbed_fast_combined", "24_disturbed_tapping_A",
                "26_disturbed_phone_vibration_A", "28_disturbed_stationary_magnet_A",
                "32_disturbed_attached_magnet_1cm"]


@pytest.mark.parametrize("trial", BROAD_TRIALS)
def test_every_broad_trial_right_is_clean_and_each_wrong_unit_is_named(shared_data, trial):
    from gyrovert.mavlink_bridge.files.broad import load_broad_trial

    imu = load_broad_trial(shared_data(f"broad/{trial}.mat")).imu
    t, g, a = imu.t_s, imu.gyro_rad_s, imu.accel_m_s2
    assert check_imu(t, g, a) == []
    for case, (spoil, option) in CASES.items():
        errors = [f for f in check_imu(*spoil(t, g, a)) if f.severity == "error"]
        field = option[0][2:].replace("-unit", "").replace("-", "_")
        assert len(errors) == 1 and {field: option[1]} in errors[0].fixes, (case, errors)


def test_on_a_flight_log_findings_are_warnings_with_the_way_round(records):
    import argparse

    from gyrovert.mavlink_bridge.files.units import checked_table

    table, _ = read_imu_csv(records["px4"][0])
    from dataclasses import replace

    wrong = replace(table, gyro_rad_s=np.degrees(table.gyro_rad_s))
    _, warnings, findings = checked_table(wrong, "ulog", argparse.Namespace(), "x.ulg", gravity_m_s2=9.80665,
                                          max_gap_s=0.5)
    assert [f["severity"] for f in findings] == ["warning"] and "gyrovert convert" in warnings[0]
