"""The optimal reference (sim/bench/kalman_reference.py, filterpy) against the complementary filter."""

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, tuning
from gyrovert.sim.bench.kalman_reference import TiltKalmanFilter, bias_random_walk_from_instability, kalman_tilt
from tests.support.synth import static_record


@pytest.mark.parametrize("arw, vrw, period_s", [(1e-3, 1e-2, 0.01), (5e-5, 1.5e-3, 0.0025), (2e-4, 4e-3, 0.02)])
def test_steady_state_gain_is_the_complementary_filters_at_tau_star(arw, vrw, period_s):
    """Eq. (7): white noise alone, bias known -> the Kalman gain is T / (tau* + T) (within 1 %)."""
    tau = tuning.optimal_tau_s(vrw, arw)
    gain = TiltKalmanFilter(arw, vrw).steady_state_tilt_gain(period_s)
    assert gain == pytest.approx(period_s / (tau + period_s), rel=0.01)


def test_kalman_and_complementary_filter_agree_on_white_noise():
    """200 s static at 100 Hz, white noise only: the two estimates differ by < 5 % of the tilt error,
    and both reach eq. (6)'s minimum within 10 %."""
    arw, vrw = 1e-3, 1e-2
    t, gyro, accel, _ = static_record(200.0, 100.0, accel_vrw=vrw, gyro_arw=arw, seed=31)
    tau = tuning.optimal_tau_s(vrw, arw)
    roll_kf, pitch_kf, _ = kalman_tilt(t, gyro, accel, arw, vrw)
    est = estimate(t, gyro, accel, FilterParams(gyro_arw_rad_sqrt_s=arw, accel_vrw_m_s_sqrt_s=vrw, plain=True))
    assert est.predicted_tilt_sigma_rad == pytest.approx(tuning.min_tilt_sigma_rad(vrw, arw))
    s = t > 10 * tau
    kf = np.concatenate([roll_kf[s], pitch_kf[s]])
    cf = np.concatenate([est.roll_rad[s], est.pitch_rad[s]])
    sigma = tuning.min_tilt_sigma_rad(vrw, arw)
    assert np.sqrt(np.mean((kf - cf) ** 2)) < 0.05 * sigma
    assert np.sqrt(np.mean(kf**2)) == pytest.approx(sigma, rel=0.10)
    assert np.sqrt(np.mean(cf**2)) == pytest.approx(sigma, rel=0.10)


def test_bias_state_removes_the_eq5_error():
    """A constant 0.01 rad/s gyro bias: the complementary filter sits at tau b (eq. 5); the Kalman
    filter with a bias state learns b and its tilt error falls back to the white-noise level."""
    arw, vrw, bias = 1e-3, 1e-2, 0.01
    t, gyro, accel, _ = static_record(200.0, 100.0, accel_vrw=vrw, gyro_arw=arw, gyro_bias=(bias, bias, 0), seed=8)
    tau = tuning.optimal_tau_s(vrw, arw)
    roll_kf, _, b = kalman_tilt(t, gyro, accel, arw, vrw, bias_random_walk_rad_s_sqrt_s=1e-5,
                                initial_bias_sigma_rad_s=0.05)
    est = estimate(t, gyro, accel, FilterParams(tau_s=tau, plain=True))
    late = t > 100
    assert np.mean(est.roll_rad[late]) == pytest.approx(tau * bias, rel=0.10)
    assert abs(np.mean(roll_kf[late])) < 0.1 * tau * bias
    assert np.mean(b[late, 0]) == pytest.approx(bias, rel=0.05)


def test_bias_random_walk_from_instability_reaches_the_floor():
    k = bias_random_walk_from_instability(1e-5, 100.0)
    assert k * np.sqrt(100.0 / 3.0) == pytest.approx(0.664 * 1e-5, rel=1e-3)
    with pytest.raises(ValueError):
        TiltKalmanFilter(0.0, 1e-2)
