"""The magnetometer heading stage: yaw only, batch equals per-sample, disturbance rejection, calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import estimate, metrics, quaternion
from gyrovert.estimator.heading import (
    HeadingFilter,
    HeadingParams,
    HeadingSource,
    HeadingState,
    MagCalibration,
    estimate_heading,
)
from gyrovert.estimator.nine_axis import NineAxisFilter
from tests.support.synth import piecewise_rate_motion

# The earth's field in NED at a mid-latitude site, gauss: 0.2 G horizontal towards magnetic north, dip 65 deg
B_NED = np.array([0.2, 0.0, 0.2 * math.tan(math.radians(65.0))])
RATE_HZ = 100.0


def _motion(seed: int = 0):
    """30 s still, then turns about every axis (yaw through several full turns), then still; starts facing
    60 deg east so that the gyro's yaw (which starts at 0) is wrong by 60 deg."""
    segments = [(5.0, 0.0, 0.0, 0.0), (8.0, 0.0, 0.0, 0.6), (4.0, 0.3, -0.2, 0.0), (6.0, 0.0, 0.0, -0.9),
                (4.0, -0.3, 0.2, 0.2), (8.0, 0.1, 0.0, 0.5), (20.0, 0.0, 0.0, 0.0)]
    q0 = quaternion.from_euler(0.0, 0.0, math.radians(60.0))
    return piecewise_rate_motion(segments, RATE_HZ, seed=seed, jitter=0.1, q0=q0)


def _field_body(q_true: np.ndarray, b_ned=B_NED) -> np.ndarray:
    return quaternion.rotate_array(quaternion.conjugate_array(q_true), np.broadcast_to(b_ned, q_true.shape[:-1] + (3,)))


def _heading_err_deg(q, q_ref):
    return np.degrees(metrics.heading_error_rad(q, q_ref))


def test_roll_and_pitch_are_the_tilt_filters_to_1e9():
    t, gyro, accel, q_true = _motion()
    mag = _field_body(q_true)
    tilt = estimate(t, gyro, accel)
    nine = estimate(t, gyro, accel, mag=mag)
    assert np.max(np.abs(nine.roll_rad - tilt.roll_rad)) < 1e-9
    assert np.max(np.abs(nine.pitch_rad - tilt.pitch_rad)) < 1e-9
    # the vertical seen in the body (what tilt is) is the same vector to rounding (arccos in the BROAD
    # inclination metric cannot resolve below ~1e-8 rad, so compare the vectors)
    down = np.broadcast_to([0.0, 0.0, 1.0], (len(t), 3))
    up_nine = quaternion.rotate_array(quaternion.conjugate_array(nine.q), down)
    up_tilt = quaternion.rotate_array(quaternion.conjugate_array(tilt.q), down)
    assert np.max(np.abs(up_nine - up_tilt)) < 1e-12
    # ... while the heading has moved from the gyro's 0 to the true 60 deg
    assert np.mean(_heading_err_deg(tilt.q[-100:], q_true[-100:])) > 50.0
    assert np.max(_heading_err_deg(nine.q[-100:], q_true[-100:])) < 0.5
    assert nine.heading is not None and not nine.heading.disturbed.any()


def test_batch_equals_per_sample_and_split_resume():
    t, gyro, accel, q_true = _motion(seed=3)
    mag = _field_body(q_true) * 1000.0  # milligauss: the unit does not matter
    mag[::7] = np.nan  # a magnetometer slower than the IMU
    batch = estimate(t, gyro, accel, mag=mag)
    f = NineAxisFilter()
    q = np.array([f.update(t[i], gyro[i], accel[i], mag=mag[i]).q for i in range(len(t))])
    assert np.array_equal(q, batch.q)
    assert f.heading_filter.state == batch.heading.final_state
    # the heading stage alone, split in two with its state saved and restored, equals one run
    h = estimate_heading(t, batch.q, gyro, mag)
    k = len(t) // 2
    a = estimate_heading(t[:k], batch.q[:k], gyro[:k], mag[:k])
    b = estimate_heading(t[k:], batch.q[k:], gyro[k:], mag[k:], initial_state=a.final_state)
    assert np.array_equal(np.vstack([a.q, b.q]), h.q)


def test_a_passing_magnet_moves_the_heading_under_1_deg_where_an_ungated_stage_moves_tens():
    t, gyro, accel, q_true = _motion(seed=1)
    mag = _field_body(q_true)
    # a magnet passing the vehicle during the last, still 20 s: up to 0.5 G more, mostly east, for 8 s
    tm = t - (t[-1] - 14.0)
    bump = np.clip(1.0 - np.abs(tm) / 4.0, 0.0, None)[:, None] * np.array([0.1, 0.5, 0.1])
    mag_dist = mag + quaternion.rotate_array(quaternion.conjugate_array(q_true), bump)
    tilt = estimate(t, gyro, accel).q
    clean = estimate_heading(t, tilt, gyro, mag).q
    gated = estimate_heading(t, tilt, gyro, mag_dist)
    ungated = estimate_heading(t, tilt, gyro, mag_dist, HeadingParams(
        norm_threshold=100.0, dip_threshold_rad=math.pi, heading_tau_s=2.0, innovation_sigmas=0.0))
    moved = _heading_err_deg(gated.q, clean)
    assert gated.disturbed.any() and np.max(moved) < 1.0
    assert np.max(_heading_err_deg(ungated.q, clean)) > 20.0
    during = np.abs(tm) < 3.0
    assert np.all(gated.source[during] != HeadingSource.MAGNETOMETER)


def test_a_field_that_changed_for_good_is_learnt_again():
    t, gyro, accel, q_true = _motion(seed=2)
    # long enough turning after the change: 20 s of rotation in the new field (new_field_s)
    seg = [(5.0, 0.0, 0.0, 0.0)] + [(6.0, 0.0, 0.0, 0.6), (6.0, 0.2, -0.2, -0.6)] * 5
    t, gyro, accel, q_true = piecewise_rate_motion(seg, RATE_HZ, seed=2)
    b_new = np.array([0.25, 0.0, 0.25 * math.tan(math.radians(50.0))])  # stronger and shallower: indoors
    mag = np.where((t > 12.0)[:, None], _field_body(q_true, b_new), _field_body(q_true))
    h = estimate_heading(t, estimate(t, gyro, accel).q, gyro, mag)
    assert h.disturbed[(t > 12.5) & (t < 20.0)].all()
    assert not h.disturbed[t > 45.0].any()
    assert h.ref_norm[-1] == pytest.approx(np.linalg.norm(b_new), rel=0.02)
    assert h.ref_dip_rad[-1] == pytest.approx(math.radians(50.0), abs=math.radians(1.0))
    assert (h.source[t > 45.0] == HeadingSource.MAGNETOMETER).all()


def test_declination_gives_true_heading():
    t, gyro, accel, q_true = _motion()
    decl = math.radians(12.0)
    # the field points 12 deg east of true north
    b = np.array([0.2 * math.cos(decl), 0.2 * math.sin(decl), B_NED[2]])
    tilt = estimate(t, gyro, accel).q
    h = estimate_heading(t, tilt, gyro, _field_body(q_true, b), HeadingParams(declination_rad=decl))
    assert np.max(_heading_err_deg(h.q[-200:], q_true[-200:])) < 0.3


def test_ardupilot_calibration_undoes_hard_and_soft_iron():
    rng = np.random.default_rng(0)
    params = {"COMPASS_OFS_X": 120.0, "COMPASS_OFS_Y": -45.0, "COMPASS_OFS_Z": 30.0, "COMPASS_DIA_X": 1.05,
              "COMPASS_DIA_Y": 0.97, "COMPASS_DIA_Z": 1.02, "COMPASS_ODI_X": 0.02, "COMPASS_ODI_Y": -0.01,
              "COMPASS_ODI_Z": 0.015}
    cal = MagCalibration.from_ardupilot(params, unit_per_mgauss=1.0)
    true = rng.normal(size=(50, 3)) * 300.0
    # ArduPilot: true = M (raw + OFS), so raw = M^-1 true - OFS
    m = np.array(cal.matrix)
    raw = true @ np.linalg.inv(m).T - np.array([120.0, -45.0, 30.0])
    assert np.allclose(cal.apply_array(raw), true, atol=1e-9)
    assert np.allclose(cal.apply(*raw[0]), true[0], atol=1e-9)
    gauss = MagCalibration.from_ardupilot(params)
    assert gauss.offset == pytest.approx((-0.12, 0.045, -0.03))


def test_calibrated_hard_and_soft_iron_give_the_same_heading():
    t, gyro, accel, q_true = _motion(seed=4)
    true = _field_body(q_true)
    cal = MagCalibration(offset=(0.3, -0.1, 0.2), matrix=((1.1, 0.05, 0.0), (0.05, 0.9, 0.02), (0.0, 0.02, 1.05)))
    raw = true @ np.linalg.inv(np.array(cal.matrix)).T + np.array(cal.offset)
    tilt = estimate(t, gyro, accel).q
    ref = estimate_heading(t, tilt, gyro, true).q
    got = estimate_heading(t, tilt, gyro, raw, HeadingParams(calibration=cal)).q
    uncal = estimate_heading(t, tilt, gyro, raw).q
    assert np.max(_heading_err_deg(got, ref)) < 1e-6
    assert np.max(_heading_err_deg(uncal, ref)) > 10.0


def test_bad_input_is_skipped_never_nan():
    f = HeadingFilter()
    q0 = quaternion.from_euler(0.1, -0.2, 0.3)
    for t, q, m in [(0.0, q0, (0.2, 0.0, 0.4)), (0.01, (math.nan, 0, 0, 0), (0.2, 0.0, 0.4)),
                    (0.02, q0, (math.nan, 1.0, 2.0)), (0.03, q0, "garbage"), (0.02, q0, (0.2, 0.0, 0.4)),
                    (0.04, q0, (0.0, 0.0, 0.0)), (0.05, q0, None), (-100.0, q0, (0.2, 0.01, 0.4)),
                    (-99.99, q0, (0.2, 0.02, 0.4))]:
        q, d = f.update(t, q, (0.0, 0.0, 0.0), m)
        assert all(math.isfinite(v) for v in q) and abs(sum(v * v for v in q) - 1.0) < 1e-12
    st = f.state
    assert st.samples_skipped == 2  # the NaN attitude and the time that went back by less than max_gap_s
    assert st.mag_skipped == 4
    assert st.t_last_s == -99.99  # the clock reset was followed, not skipped for ever


def test_without_a_magnetometer_the_heading_is_the_gyros_and_says_so():
    t, gyro, accel, _ = _motion()
    tilt = estimate(t, gyro, accel)
    h = estimate_heading(t, tilt.q, gyro, None)
    assert np.array_equal(h.q, np.where(tilt.q[:, :1] < 0, -tilt.q, tilt.q))
    assert (h.source == HeadingSource.GYRO).all()
    gnss = estimate_heading(t, tilt.q, gyro, None, gnss_heading=np.ones(len(t), bool))
    assert (gnss.source == HeadingSource.GNSS).all()


@pytest.mark.parametrize("bad, message", [
    ({"heading_tau_s": 0.0}, "heading_tau_s must be a finite number > 0"),
    ({"norm_threshold": math.nan}, "norm_threshold must be"),
    ({"declination_rad": 4.0}, "declination_rad must be a finite angle"),
    ({"rejection_factor": 0.5}, "rejection_factor must be a finite number >= 1"),
    ({"calibration": (0, 0, 0)}, "calibration must be a MagCalibration"),
])
def test_bad_params_raise_value_error_saying_what_was_expected(bad, message):
    with pytest.raises(ValueError, match=message):
        HeadingParams(**bad)


def test_bad_calibration_raises_value_error():
    with pytest.raises(ValueError, match="offset must be 3 finite numbers"):
        MagCalibration(offset=(1.0, 2.0))
    with pytest.raises(ValueError, match="must be invertible"):
        MagCalibration(matrix=((1, 0, 0), (0, 0, 0), (0, 0, 1)))
    with pytest.raises(ValueError, match="state must be a HeadingState"):
        HeadingFilter(state=HeadingParams())  # type: ignore[arg-type]
    assert HeadingFilter(state=HeadingState(yaw_offset_rad=0.5)).state.yaw_offset_rad == 0.5


def test_broad_attached_magnet_heading_beats_vqf_9d(shared_data):
    """BROAD trial 32 (a magnet attached 1 cm from the sensor): VQF 9D's heading RMSE is 7.65 deg here; ours,
    measured at 2.31 deg, must stay below half of that. Trial 04 (undisturbed): VQF 0.73, ours 1.26 (0.96 with
    the tilt kernel before its noise-derived tau floor: the tilt error enters heading about 2x here)."""
    from gyrovert.mavlink_bridge.files.broad import load_broad_trial

    for name, limit in (("32_disturbed_attached_magnet_1cm", 3.8),
                        ("04_undisturbed_slow_rotation_with_breaks_A", 1.35)):
        tr = load_broad_trial(shared_data(f"broad/{name}.mat"))
        est = estimate(tr.imu.t_s, tr.imu.gyro_rad_s, tr.imu.accel_m_s2, mag=tr.imu.mag_gauss)
        assert metrics.rmse(_heading_err_deg(est.q, tr.q_ref), tr.movement) < limit, name


def test_world_magnetic_model_declination_and_the_cli_options(tmp_path):
    """WMM2025 via pygeomag: Canberra about 12.7 deg east, near Tokyo about 7.9 deg west (NOAA's calculator
    gives 12.6 E and 7.7 W for 2026); a parameter file gives the calibration."""
    import argparse

    pytest.importorskip("pygeomag", reason="pygeomag (the World Magnetic Model) is in the test extra")
    from gyrovert.mavlink_bridge.files.heading_setup import heading_params_for, wmm_declination_deg

    assert wmm_declination_deg(-35.363, 149.165, 584.0) == pytest.approx(12.7, abs=0.3)
    assert wmm_declination_deg(35.67, 140.08, 0.0) == pytest.approx(-7.9, abs=0.3)
    pfile = tmp_path / "compass.param"
    pfile.write_text("COMPASS_OFS_X 100\nCOMPASS_OFS_Y,-20\n# comment\nCOMPASS_OFS_Z\t5\nCOMPASS_DIA_X 1.1\n")
    args = argparse.Namespace(mag="auto", declination_deg=None, mag_calibration=str(pfile), mag_tau_s=None)
    hp, notes = heading_params_for(args, True, {}, (-35.363, 149.165, 584.0))
    assert hp.declination_rad == pytest.approx(math.radians(12.7), abs=math.radians(0.3))
    assert hp.calibration.offset == pytest.approx((-0.1, 0.02, -0.005)) and hp.calibration.matrix[0][0] == 1.1
    assert any("World Magnetic Model" in n for n in notes)
    off, _ = heading_params_for(argparse.Namespace(mag="auto"), False)
    assert off is None
    with pytest.raises(ValueError, match="--mag on, but the input has no magnetometer"):
        heading_params_for(argparse.Namespace(mag="on"), False)


def test_a_heading_step_of_the_tilt_filter_is_absorbed_while_the_magnetometer_holds():
    """The tilt filter's outright heading alignment from GNSS velocity steps its yaw (6-7 deg on the bench's
    takeoff): with a good magnetometer the output does not jump; with the rule off it does."""
    t, gyro, accel, q_true = _motion(seed=5)
    tilt = estimate(t, gyro, accel)
    k = np.searchsorted(t, 40.0)
    q_step = tilt.q.copy()
    q_step[k:] = quaternion.multiply_array(np.array(quaternion.from_euler(0.0, 0.0, math.radians(7.0))), q_step[k:])
    mag = _field_body(q_true)
    ref = estimate_heading(t, tilt.q, tilt.rates_rad_s, mag)
    kept = estimate_heading(t, q_step, tilt.rates_rad_s, mag)
    passed = estimate_heading(t, q_step, tilt.rates_rad_s, mag, HeadingParams(max_heading_step_rad=0.0))
    assert np.max(_heading_err_deg(kept.q, ref.q)) < 0.05 and kept.final_state.steps_absorbed == 1
    assert _heading_err_deg(passed.q[k:k + 1], ref.q[k:k + 1])[0] > 6.5
