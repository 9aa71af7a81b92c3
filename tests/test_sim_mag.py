"""The bench's magnetometer model, and the heading stage on a simulated flight with a magnet passing by."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import estimate, metrics
from gyrovert.estimator.heading import HeadingParams
from gyrovert.sim.sensors.mag_model import DEFAULT_FIELD_NED_GAUSS, MagnetometerModel, MagnetPass, simulate_magnetometer
from gyrovert.sim.vfc.virtual_fc import synthetic_source

DECL = math.atan2(DEFAULT_FIELD_NED_GAUSS[1], DEFAULT_FIELD_NED_GAUSS[0])


def _heading_deg(a, b):
    return np.degrees(metrics.heading_error_rad(a, b))


def _run(src, mag, hp, gnss: bool = True):
    """The tilt filter with the flight's airspeed and (``gnss``) GNSS velocity, then the heading stage."""
    return estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, airspeed_m_s=src.airspeed_m_s,
                    vel_ned_m_s=src.vel_ned_m_s if gnss else None, mag=mag, heading_params=hp)


def _flight():
    return synthetic_source("turns", duration_s=60.0, rate_hz=200.0, seed=3)


def test_the_model_sees_the_earths_field_through_hard_and_soft_iron_and_throttle():
    src = _flight()
    throttle = np.full(len(src), 0.5)
    model = MagnetometerModel(noise_gauss_sqrt_hz=0.0, hard_iron_gauss=(0.1, -0.05, 0.02), throttle_gauss=(0.0, 0.0,
                              0.1), soft_iron=((1.1, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    m = simulate_magnetometer(src.t_s, src.q_true, model, throttle=throttle)
    ok = np.all(np.isfinite(m), axis=1)
    assert 0.45 < ok.mean() < 0.55  # 100 Hz of a 200 Hz IMU
    ideal = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(noise_gauss_sqrt_hz=0.0))
    assert np.allclose(np.linalg.norm(ideal[ok], axis=1), np.linalg.norm(DEFAULT_FIELD_NED_GAUSS))
    expected = ideal[ok] * [1.1, 1.0, 1.0] + [0.1, -0.05, 0.02 + 0.05]
    assert np.allclose(m[ok], expected)
    noisy = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(), seed=5)
    assert np.std(noisy[ok] - ideal[ok]) == pytest.approx(0.0003 * 10.0, rel=0.05)
    again = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(), seed=5)
    assert np.array_equal(noisy, again, equal_nan=True)
    with pytest.raises(ValueError, match="soft_iron must be an invertible 3x3 matrix"):
        MagnetometerModel(soft_iron=((0, 0, 0), (0, 1, 0), (0, 0, 1)))


def test_heading_follows_the_simulated_magnetometer_within_2_deg():
    src = _flight()
    mag = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(), seed=1)
    est = _run(src, mag, HeadingParams(declination_rad=DECL))
    no_gnss = _run(src, mag, HeadingParams(declination_rad=DECL), gnss=False)
    gyro_only = _run(src, None, None, gnss=False)
    # The flight starts in a banked turn: for its first seconds the tilt filter is still 1-2 deg off (measured
    # 1.9 deg at 3 s), which the tilt compensation turns into up to tan(dip) = 2x that of heading (2.15 deg
    # measured at 5 s). From 8 s on the heading holds within 2 deg (0.03-1.0 deg measured).
    after = src.t_s > 8.0
    assert np.max(_heading_deg(est.q[after], src.q_true[after])) < 2.0
    # without GNSS velocity too: the stage is what holds the heading; the gyro alone does not
    assert np.max(_heading_deg(no_gnss.q[after], src.q_true[after])) < 2.0
    assert np.max(_heading_deg(gyro_only.q[after], src.q_true[after])) > 2.0


def test_a_magnet_passing_the_aircraft_moves_heading_under_1_deg_where_an_ungated_filter_moves_tens():
    src = _flight()
    magnet = MagnetPass(t_s=40.0, closest_s=0.5, peak_ned_gauss=(-0.2, 1.0, 0.2))
    clean = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(), seed=2)
    dist = simulate_magnetometer(src.t_s, src.q_true, MagnetometerModel(magnets=(magnet,)), seed=2)
    run = lambda m, hp: _run(src, m, hp)  # noqa: E731
    gated_p = HeadingParams(declination_rad=DECL)
    ungated_p = HeadingParams(declination_rad=DECL, norm_threshold=100.0, dip_threshold_rad=math.pi, heading_tau_s=2.0,
                              innovation_sigmas=0.0)
    ref = run(clean, gated_p).q
    gated = run(dist, gated_p)
    moved = _heading_deg(gated.q, ref)
    ungated = _heading_deg(run(dist, ungated_p).q, run(clean, ungated_p).q)
    assert np.max(moved) < 1.0 and gated.heading.disturbed[np.abs(src.t_s - 40.0) < 0.5].all()
    assert np.max(ungated) > 20.0
