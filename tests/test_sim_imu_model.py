"""The IMU error model's statistics against its own parameters (no JSBSim needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import tuning
from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2 as G0
from gyrovert.sim.bench.scoring import bias_floor_deg
from gyrovert.sim.sensors.imu_model import PRESETS, ImuErrorModel, preset, simulate_imu

RATE = 400.0


def _static(seconds: float, rate: float = RATE):
    n = int(seconds * rate)
    t = np.arange(1, n + 1) / rate
    return t, np.zeros((n, 3)), np.tile([0.0, 0.0, -G0], (n, 1))


def _only(**terms) -> ImuErrorModel:
    return ImuErrorModel(timestamp_jitter_s=0.0, drop_probability=0.0, **terms)


def test_presets_keep_the_datasheet_numbers():
    icm = preset("icm42688")
    assert icm.gyro_arw_rad_sqrt_s == pytest.approx(math.radians(2.8e-3))  # 2.8 mdps/sqrt(Hz)
    assert icm.accel_vrw_m_s_sqrt_s == pytest.approx(70e-6 * G0)  # 70 ug/sqrt(Hz)
    assert icm.gyro_lsb_rad_s == pytest.approx(math.radians(1 / 16.4))
    assert icm.accel_range_m_s2 == pytest.approx(16 * G0)
    adis = preset("adis16470")
    # 0.34 deg/sqrt(h) is 5.7 mdps/sqrt(Hz): the preset's figure must be the datasheet's ARW
    assert tuning.arw_to_deg_per_sqrt_h(adis.gyro_arw_rad_sqrt_s) == pytest.approx(0.34, rel=0.01)
    # 0.037 m/s/sqrt(h)
    assert adis.accel_vrw_m_s_sqrt_s == pytest.approx(tuning.vrw_from_m_s_per_sqrt_h(0.037), rel=0.02)
    assert set(PRESETS) >= {"icm42688", "bmi088", "adis16470", "uncalibrated"}
    assert preset("uncalibrated").accel_bias_m_s2 > 3 * icm.accel_bias_m_s2
    with pytest.raises(ValueError, match="unknown IMU preset 'nope'"):
        preset("nope")


@pytest.mark.parametrize("name", ["icm42688", "adis16470"])
def test_white_noise_density_matches_the_parameters(name):
    p = preset(name)
    model = _only(gyro_arw_rad_sqrt_s=p.gyro_arw_rad_sqrt_s, accel_vrw_m_s_sqrt_s=p.accel_vrw_m_s_sqrt_s)
    t, w, f = _static(200.0)
    rec = simulate_imu(t, w, f, model, seed=3)
    dt = 1.0 / RATE
    gyro_density = rec.gyro_rad_s.std(axis=0) * math.sqrt(dt)
    accel_density = (rec.accel_m_s2 - f).std(axis=0) * math.sqrt(dt)
    np.testing.assert_allclose(gyro_density, p.gyro_arw_rad_sqrt_s, rtol=0.02)
    np.testing.assert_allclose(accel_density, p.accel_vrw_m_s_sqrt_s, rtol=0.02)
    # white: 1-s averages shrink by sqrt(rate) (no hidden correlation)
    one_s = rec.gyro_rad_s.reshape(-1, int(RATE), 3).mean(axis=1)
    np.testing.assert_allclose(one_s.std(axis=0), p.gyro_arw_rad_sqrt_s, rtol=0.15)


def test_constant_bias_is_drawn_with_its_sigma_and_shows_in_the_mean():
    sigma_a, sigma_g = tuning.accel_from_mg(3.0), math.radians(0.05)
    model = _only(accel_bias_m_s2=sigma_a, gyro_bias_rad_s=sigma_g, accel_vrw_m_s_sqrt_s=1e-3)
    t, w, f = _static(10.0)
    rec = simulate_imu(t, w, f, model, seed=11)
    np.testing.assert_allclose((rec.accel_m_s2 - f).mean(axis=0), rec.accel_bias_m_s2, atol=5e-4)
    np.testing.assert_allclose(rec.gyro_rad_s.mean(axis=0), rec.gyro_bias_rad_s, atol=1e-9)
    draws = np.array([simulate_imu(t[:10], w[:10], f[:10], model, seed=s).accel_bias_m_s2 for s in range(300)])
    assert draws.std() == pytest.approx(sigma_a, rel=0.1)
    assert abs(draws.mean()) < 4 * sigma_a / math.sqrt(draws.size)


def test_bias_instability_wanders_with_its_sigma():
    sigma = tuning.rate_from_deg_per_h(50.0)
    model = _only(gyro_bias_instability_rad_s=sigma, bias_tau_s=5.0)
    t, w, f = _static(2000.0, rate=50.0)
    rec = simulate_imu(t, w, f, model, seed=5)
    assert rec.gyro_rad_s.std() == pytest.approx(sigma, rel=0.15)


def test_quantisation_saturation_and_scale_factor():
    model = _only(gyro_lsb_rad_s=1e-3, accel_lsb_m_s2=0.01, accel_range_m_s2=2 * G0, accel_scale_error=0.01)
    n = 1000
    t = np.arange(1, n + 1) / RATE
    f = np.tile([0.0, 0.0, -G0], (n, 1))
    f[500:] *= 3.0  # 3 g: beyond the 2 g range
    w = np.tile([0.0123, 0.0, 0.0], (n, 1))
    rec = simulate_imu(t, w, f, model, seed=2)
    np.testing.assert_allclose(rec.gyro_rad_s / 1e-3, np.round(rec.gyro_rad_s / 1e-3), atol=1e-9)
    np.testing.assert_allclose(rec.accel_m_s2 / 0.01, np.round(rec.accel_m_s2 / 0.01), atol=1e-6)
    assert np.abs(rec.accel_m_s2).max() <= 2 * G0 + 0.005
    assert rec.saturated_samples == 500
    ratio = rec.accel_m_s2[:500, 2].mean() / -G0
    assert ratio != pytest.approx(1.0, abs=1e-4) and ratio == pytest.approx(1.0, abs=0.05)


def test_timing_jitter_and_dropped_samples():
    model = ImuErrorModel(timestamp_jitter_s=100e-6, drop_probability=0.01)
    t, w, f = _static(250.0)
    rec = simulate_imu(t, w, f, model, seed=9)
    n = len(t)
    dropped = n - len(rec.t_s)
    assert abs(dropped - 0.01 * n) < 4 * math.sqrt(0.01 * n)
    assert np.all(np.diff(rec.t_s) > 0)
    jitter = rec.t_s - t[rec.kept]
    assert jitter.std() == pytest.approx(100e-6, rel=0.05)
    assert np.abs(jitter).max() <= 0.4 / RATE + 1e-12


def test_same_seed_same_stream():
    t, w, f = _static(5.0)
    a = simulate_imu(t, w, f, preset("icm42688"), seed=4)
    b = simulate_imu(t, w, f, preset("icm42688"), seed=4)
    c = simulate_imu(t, w, f, preset("icm42688"), seed=5)
    np.testing.assert_array_equal(a.accel_m_s2, b.accel_m_s2)
    np.testing.assert_array_equal(a.t_s, b.t_s)
    assert not np.array_equal(a.accel_bias_m_s2, c.accel_bias_m_s2)


def test_bias_floor_is_atan_of_horizontal_bias():
    # the figure: 30 mg nobody estimates costs 1.7 degrees of tilt
    assert bias_floor_deg(np.array([tuning.accel_from_mg(30.0), 0.0, 0.5])) == pytest.approx(1.72, abs=0.01)


def test_bad_parameters_raise_with_a_message():
    with pytest.raises(ValueError, match="gyro_arw_rad_sqrt_s must be a finite number >= 0"):
        ImuErrorModel(gyro_arw_rad_sqrt_s=-1.0)
    with pytest.raises(ValueError, match="drop_probability"):
        ImuErrorModel(drop_probability=0.9)


def test_vibration_is_a_sinusoid_at_its_frequency():
    model = _only(vibration_m_s2=0.5 * G0, vibration_hz=80.0)
    t, w, f = _static(4.0, rate=1000.0)
    rec = simulate_imu(t, w, f, model, seed=1)
    z = rec.accel_m_s2[:, 2] - f[:, 2]
    spectrum = np.abs(np.fft.rfft(z))
    freq = np.fft.rfftfreq(len(z), 1 / 1000.0)
    assert freq[np.argmax(spectrum)] == pytest.approx(80.0, abs=0.5)
    assert z.std() == pytest.approx(0.5 * G0 / math.sqrt(2), rel=0.02)


def test_accelerometer_floor_adds_the_misalignment_to_the_bias():
    from gyrovert.sim.bench.scoring import accel_floor_deg

    b = np.array([tuning.accel_from_mg(30.0), 0.0, 0.0])
    assert accel_floor_deg(b) == pytest.approx(bias_floor_deg(b), abs=1e-9)  # no matrix: the bias alone
    tilt = np.eye(3)
    tilt[0, 2] = 0.01  # body z leaks 1 % into x: the accelerometer's frame pitched by 0.57 deg
    assert accel_floor_deg(np.zeros(3), tilt) == pytest.approx(math.degrees(0.01), abs=1e-3)


def test_the_drawn_accelerometer_matrix_is_recorded():
    t = np.arange(0.0, 1.0, 0.01)
    rec = simulate_imu(t, np.zeros((len(t), 3)), np.tile([0.0, 0.0, -9.81], (len(t), 1)), preset("bmi088"), 3)
    level = np.median(rec.accel_m_s2, axis=0)
    expected = rec.accel_matrix @ np.array([0.0, 0.0, -9.81]) + rec.accel_bias_m_s2
    np.testing.assert_allclose(level, expected, atol=0.02)  # noise and quantisation aside
