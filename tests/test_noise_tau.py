"""The adaptive tau's floor is eq. (7) from the noise the filter sees at rest: tau* = V_VRW / (g N_ARW).

Seeded static records with known white noise; the filter measures the noise itself (no figures given)."""

import math

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, tuning
from gyrovert.estimator.complementary import state_memory
from tests.support.synth import G, static_record

ICM_ARW = tuning.arw_from_deg_s_per_sqrt_hz(2.8e-3)  # ICM-42688 class: 2.8 mdps/sqrt(Hz)
ICM_VRW = tuning.vrw_from_ug_per_sqrt_hz(70.0)  # 70 ug/sqrt(Hz)


@pytest.mark.parametrize("rate_hz,vrw_factor", [(400.0, 1.0), (100.0, 1.0), (400.0, 3.0)])
def test_floor_of_tau_is_eq7_from_the_noise_at_rest(rate_hz, vrw_factor):
    vrw = ICM_VRW * vrw_factor
    t, gyro, accel, _ = static_record(20.0, rate_hz, accel_vrw=vrw, gyro_arw=ICM_ARW, roll_rad=0.1, seed=5)
    params = FilterParams(tau_max_s=8.0)
    est = estimate(t, gyro, accel, params)
    expected = tuning.optimal_tau_s(vrw, ICM_ARW, G)
    assert expected > params.tau_min_s  # the test means something only when eq. (7) is above the fixed floor
    gyro_ms, accel_ms, rest_s = state_memory(est.final_state)["rest_noise"]
    assert rest_s > 15.0
    assert math.sqrt(accel_ms / gyro_ms) / G == pytest.approx(expected, rel=0.05)
    # at rest the adaptive law asks for less (no motion): tau sits on the floor
    assert est.tau_s[-1] == pytest.approx(expected, rel=0.05)


def test_no_rest_no_learnt_floor_and_given_figures_win():
    t, gyro, accel, _ = static_record(20.0, 400.0, accel_vrw=ICM_VRW, gyro_arw=ICM_ARW, seed=6)
    given = FilterParams(gyro_arw_rad_sqrt_s=ICM_ARW, accel_vrw_m_s_sqrt_s=3.0 * ICM_VRW)
    est = estimate(t, gyro, accel, given)
    assert est.tau_s[-1] == pytest.approx(given.effective_tau_min_s, rel=1e-9)  # the figures, not the data
    # a sensor never at rest (a rate the rest test refuses) keeps the fixed floor
    spinning = gyro + np.radians(30.0) * np.sin(2 * np.pi * 0.5 * t)[:, None]
    est = estimate(t, spinning, accel, FilterParams())
    assert state_memory(est.final_state)["rest_noise"][2] == 0.0
