"""The velocity observer over the rotating Earth (``FilterParams.latitude_deg``, theory sec. 9, eq. 15): JSBSim
flies over a rotating Earth (its NED velocity changes by the Coriolis and transport accelerations, and the bench's
gyro measures against inertial space), so an f16 accelerating at 200+ m/s is estimated better with its latitude
than on a flat Earth, online and offline; the compiled kernel gives the Python kernel's numbers; the default is
the flat Earth; bad latitudes are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, estimate_offline, metrics
from gyrovert.estimator._compiled import compiled
from gyrovert.estimator.complementary import EARTH_RATE_RAD_S, coefficients, earth_terms
from gyrovert.sim.flight.airframes import get_airframe
from gyrovert.sim.flight.suite_flight import fly_manoeuvre


@pytest.fixture(scope="module")
def f16_accel():
    """A perfect IMU at 100 Hz and GNSS velocity at 10 Hz (no noise, no latency): what is left is the model."""
    flight = fly_manoeuvre(get_airframe("f16"), "accel", 30.0, rate_hz=100.0)
    vel = np.full_like(flight.vel_ned_m_s, np.nan)
    vel[::10] = flight.vel_ned_m_s[::10]
    return flight, vel


def _tilt_rmse_deg(flight, q) -> float:
    e = np.degrees(metrics.inclination_error_rad(q, flight.q))[flight.t_s > 10.0]
    return float(np.sqrt(np.mean(e ** 2)))


@pytest.mark.parametrize("offline", [False, True], ids=["online", "offline"])
def test_the_latitude_takes_the_earths_rotation_out(f16_accel, offline):
    flight, vel = f16_accel
    run = estimate_offline if offline else estimate
    flat = _tilt_rmse_deg(flight, run(flight.t_s, flight.gyro_rad_s, flight.specific_force_m_s2, FilterParams(),
                                      vel_ned_m_s=vel).q)
    earth = _tilt_rmse_deg(flight, run(flight.t_s, flight.gyro_rad_s, flight.specific_force_m_s2,
                                       FilterParams(latitude_deg=flight.latitude_deg), vel_ned_m_s=vel).q)
    # measured: online 0.176 -> 0.108 deg, offline 0.153 -> 0.082 (the backward pass with the Earth's rate
    # negated; left as it is, the backward pass alone was 0.241 against 0.100)
    assert earth < 0.75 * flat


def test_compiled_equals_python_with_the_earth_model(f16_accel):
    if compiled("auto") is None:
        pytest.skip("numba is not installed: no compiled kernel to compare (pip install .[fast])")
    flight, vel = f16_accel
    p = FilterParams(latitude_deg=flight.latitude_deg)
    n = 1500
    args = (flight.t_s[:n], flight.gyro_rad_s[:n], flight.specific_force_m_s2[:n], p)
    a = estimate(*args, vel_ned_m_s=vel[:n], backend="python").q
    b = estimate(*args, vel_ned_m_s=vel[:n], backend="numba").q
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_the_default_is_a_flat_non_rotating_earth():
    c = coefficients(FilterParams())
    assert (c.earth_rate_n_rad_s, c.earth_rate_d_rad_s, c.tan_latitude, c.inv_earth_radius_m) == (0.0, 0.0, 0.0, 0.0)
    c = coefficients(FilterParams(latitude_deg=47.0))
    assert math.hypot(c.earth_rate_n_rad_s, c.earth_rate_d_rad_s) == pytest.approx(EARTH_RATE_RAD_S)
    assert c.earth_rate_d_rad_s < 0.0  # north of the equator the Earth's rate points up, out of NED's down


def test_the_backward_pass_negates_the_earths_rate_only():
    fwd, bwd = earth_terms(-33.9), earth_terms(-33.9, time_reversed=True)
    assert bwd["earth_rate_n_rad_s"] == -fwd["earth_rate_n_rad_s"]
    assert bwd["earth_rate_d_rad_s"] == -fwd["earth_rate_d_rad_s"]
    assert (bwd["tan_latitude"], bwd["inv_earth_radius_m"]) == (fwd["tan_latitude"], fwd["inv_earth_radius_m"])


@pytest.mark.parametrize("bad", [90.0, -95.0, math.nan, math.inf, True])
def test_a_latitude_off_the_earth_is_refused(bad):
    with pytest.raises(ValueError, match="latitude_deg must be"):
        FilterParams(latitude_deg=bad)


def test_the_output_rates_are_what_the_attitude_turns_with(f16_accel):
    # over the rotating Earth the attitude turns with the body's rate against NED: the rates returned (which the
    # heading stage and the output's prediction integrate) are that, not the gyro's (15 deg/h and more apart)
    flight, vel = f16_accel
    est = estimate(flight.t_s, flight.gyro_rad_s, flight.specific_force_m_s2,
                   FilterParams(latitude_deg=flight.latitude_deg), vel_ned_m_s=vel)
    implied = metrics.reference_rates_rad_s(est.t_s, est.q)
    late = est.t_s[1:] > 10.0
    gap_deg_h = np.degrees(np.median(implied[late] - est.rates_rad_s[1:][late], axis=0)) * 3600.0
    assert np.all(np.abs(gap_deg_h) < 2.0), gap_deg_h
