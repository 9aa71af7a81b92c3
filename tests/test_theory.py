"""The paper's theory (docs/theory.md), checked on seeded simulations with known truth.

These run the plain filter (``FilterParams(plain=True)``): the paper's properties must hold exactly when
the gate, bias estimation and aiding are switched off."""

import math

import numpy as np
import pytest

from gyrovert.estimator import (
    FilterParams,
    FilterState,
    PerAxisComplementaryFilter,
    accel_tilt_array,
    accel_tilt_sigma_rad,
    estimate,
    metrics,
    quaternion,
    tuning,
)
from tests.support.synth import SWING, G, piecewise_rate_motion, specific_force_frd, static_record


def tilt_error(est_q, true_q):
    return metrics.inclination_error_rad(est_q, true_q)


def test_sec1_accelerometer_tilt_noise():
    """Sec. 1: RMS accelerometer tilt error = V_VRW / (g sqrt(T)) within 5 %."""
    vrw, rate = 9.81e-4, 100.0  # the paper's example: 100 ug/sqrt(Hz) at T = 10 ms
    t, gyro, accel, q = static_record(200.0, rate, accel_vrw=vrw, seed=1)
    roll, pitch = accel_tilt_array(accel)
    predicted = accel_tilt_sigma_rad(vrw, 1.0 / rate)
    assert math.degrees(predicted) == pytest.approx(0.057, abs=0.0005)  # the paper's number
    for axis in (roll, pitch):
        assert np.sqrt(np.mean(axis**2)) == pytest.approx(predicted, rel=0.05)


ARW = 1e-3  # rad/sqrt(s)
VRW = 1e-2  # m/s/sqrt(s)
TAU_STAR = tuning.optimal_tau_s(VRW, ARW)


@pytest.fixture(scope="module")
def static_noise_errors():
    """RMS tilt error (both axes pooled) of the filter at tau*/4, tau*, 4 tau* on one static record."""
    rate = 100.0
    t, gyro, accel, q = static_record(2000.0, rate, accel_vrw=VRW, gyro_arw=ARW, seed=2)
    out = {}
    for factor in (0.25, 1.0, 4.0):
        tau = factor * TAU_STAR
        est = estimate(t, gyro, accel, FilterParams(tau_s=tau, plain=True))
        settle = t > 10 * tau
        err = np.concatenate([est.roll_rad[settle], est.pitch_rad[settle]])
        out[factor] = (float(np.sqrt(np.mean(err**2))), tuning.tilt_sigma_rad(tau, VRW, ARW))
    return out


@pytest.mark.parametrize("factor", [0.25, 1.0, 4.0])
def test_eq6_static_white_noise_error(static_noise_errors, factor):
    measured, predicted = static_noise_errors[factor]
    assert measured == pytest.approx(predicted, rel=0.05)


def test_eq7_tau_star_is_the_best_of_three(static_noise_errors):
    errors = {f: m for f, (m, _) in static_noise_errors.items()}
    assert errors[1.0] < errors[0.25] and errors[1.0] < errors[4.0]
    assert tuning.tilt_sigma_rad(TAU_STAR, VRW, ARW) == pytest.approx(tuning.min_tilt_sigma_rad(VRW, ARW))


def test_eq14_offline_zero_phase_is_best_at_tau_star():
    """Sec. 8: the offline (zero-phase, second-order, cut-off 1/tau) estimate's error is least at tau* too, and
    below the online filter's there: eq. 14's least variance, 2 x 3 pi / (8 sqrt 2) sigma N, is 0.53 of the causal
    first-order filter's pi sigma N, 0.73 of its error (measured here: 0.060 against 0.080 deg, 0.75)."""
    from gyrovert.estimator import estimate_offline

    rate = 100.0
    t, gyro, accel, q = static_record(600.0, rate, accel_vrw=VRW, gyro_arw=ARW, seed=3)
    inner = (t > 10 * TAU_STAR) & (t < t[-1] - 10 * TAU_STAR)

    def rms(q_est):
        return float(np.sqrt(np.mean(metrics.inclination_error_rad(q_est, q)[inner] ** 2)))

    errors = {f: rms(estimate_offline(t, gyro, accel, FilterParams(tau_s=f * TAU_STAR, plain=True)).q)
              for f in (0.25, 1.0, 4.0)}
    assert errors[1.0] < errors[0.25] and errors[1.0] < errors[4.0]
    assert errors[1.0] < 0.9 * rms(estimate(t, gyro, accel, FilterParams(tau_s=TAU_STAR, plain=True)).q)




@pytest.mark.parametrize("tau_s", [0.05, 0.5, 5.0])
def test_eq1_no_distortion_with_consistent_sensors(tau_s):
    """Eq. (1): K_LPF + K_HPF = 1, so exact sensors give the exact tilt for any tau, through +-60 degrees."""
    segments = SWING * 8 + [(20.0, 0.0, 0.0, 0.1)]
    t, gyro, accel, q_true = piecewise_rate_motion(segments, 200.0, jitter=0.3, seed=3)
    assert np.degrees(np.max(np.abs(quaternion.to_euler_array(q_true)[0]))) > 55
    # start 10 degrees off in roll and pitch: after the transient the truth must come back exactly
    wrong = FilterState(q=quaternion.from_euler(math.radians(10), math.radians(-10), 0.3),
                        gyro_bias_rad_s=(0.0, 0.0, 0.0), t_last_s=t[0], initialised=True)
    est = estimate(t[1:], gyro[1:], accel[1:], FilterParams(tau_s=tau_s, plain=True), initial_state=wrong)
    err = tilt_error(est.q, q_true[1:])
    assert err[0] > math.radians(9)
    settled = t[1:] > 15 * tau_s
    assert settled.sum() > 1000
    assert err[settled].max() < 1e-6


def test_eq5_constant_gyro_bias_leaves_tau_times_b():
    tau, b = 1.5, math.radians(0.5)
    t, gyro, accel, _ = static_record(30.0, 200.0, gyro_bias=(b, -b, 0.0))
    est = estimate(t, gyro, accel, FilterParams(tau_s=tau, plain=True))
    late = t > 10 * tau
    expected = tuning.bias_tilt_error_rad(tau, b)
    assert np.mean(est.roll_rad[late]) == pytest.approx(expected, rel=0.05)
    assert np.mean(est.pitch_rad[late]) == pytest.approx(-expected, rel=0.05)


def test_small_angles_reduce_to_eq8():
    """For small angles the quaternion filter is eq. (8) per axis (within 1e-4 rad)."""
    rate, tau = 100.0, 0.8
    n = 6000
    rng = np.random.default_rng(4)
    t = np.arange(n) / rate + rng.uniform(-0.2, 0.2, n) / rate  # irregular timestamps
    t[0] = 0.0
    roll_true = 0.004 * np.sin(2 * np.pi * 0.3 * t)
    pitch_true = 0.003 * np.cos(2 * np.pi * 0.17 * t)
    q_true = quaternion.from_euler_array(roll_true, pitch_true, np.zeros(n))
    accel = specific_force_frd(q_true) + rng.standard_normal((n, 3)) * 0.02
    gyro = np.column_stack([np.gradient(roll_true, t), np.gradient(pitch_true, t), np.zeros(n)])
    gyro += rng.standard_normal((n, 3)) * 0.002
    est = estimate(t, gyro, accel, FilterParams(tau_s=tau, plain=True))
    roll_a, pitch_a = accel_tilt_array(accel)
    ref_roll, ref_pitch = PerAxisComplementaryFilter(tau), PerAxisComplementaryFilter(tau)
    r8 = np.array([ref_roll.update(t[i], gyro[i, 0], roll_a[i]) for i in range(n)])
    p8 = np.array([ref_pitch.update(t[i], gyro[i, 1], pitch_a[i]) for i in range(n)])
    assert np.max(np.abs(est.roll_rad - r8)) < 1e-4
    assert np.max(np.abs(est.pitch_rad - p8)) < 1e-4
    assert np.max(np.abs(est.roll_rad - roll_true)) > 1e-3  # the noise is real: this is not trivial


def test_sustained_horizontal_acceleration_pulls_toward_45_degrees():
    """The paper's example: 1 g forward makes the accelerometer read 45 degrees of pitch, and the
    plain filter follows the apparent vertical, settling within about 3 tau."""
    tau, rate = 2.0, 100.0
    n = int(10 * tau * rate)
    t = np.arange(n) / rate
    q_level = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    accel = specific_force_frd(q_level, accel_ned_m_s2=(G, 0.0, 0.0))
    accel[0] = (0.0, 0.0, -G)  # level and at rest at t = 0, then full acceleration
    _, pitch_a = accel_tilt_array(accel[1:])
    assert np.degrees(pitch_a) == pytest.approx(45.0, abs=1e-9)
    est = estimate(t, np.zeros((n, 3)), accel, FilterParams(tau_s=tau, plain=True))
    pitch = np.degrees(est.pitch_rad)
    at = lambda seconds: pitch[int(seconds * rate)]  # noqa: E731
    assert at(tau) == pytest.approx(45.0 * (1 - math.exp(-1)), rel=0.03)
    assert at(3 * tau) == pytest.approx(45.0 * (1 - math.exp(-3)), rel=0.03)
    assert at(3 * tau) > 0.94 * 45.0
