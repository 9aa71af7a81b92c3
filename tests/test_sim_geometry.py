"""The flights against physics: JSBSim's truth as the adapter converts it must obey the kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import accel_tilt_array, quaternion
from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2 as G0
from gyrovert.sim.flight.fly import fly
from gyrovert.sim.flight.scenarios import SCENARIOS


@pytest.fixture(scope="module", params=["c172x", "f16"])
def turn60(request):
    return fly(SCENARIOS["turn60"], request.param, duration_s=40.0, rate_hz=200.0)


def _steady_turn(flight):
    """Samples in the middle of the turn phase (roll-in and roll-out excluded)."""
    _, a, b, _ = next(p for p in flight.phases if p[3])
    return (flight.t_s > a + 6.0) & (flight.t_s < b - 1.0)


def test_steady_coordinated_turn_load_factor_is_g_over_cos_phi(turn60):
    m = _steady_turn(turn60)
    phi = turn60.euler_rad[m, 0]
    assert np.degrees(phi).mean() == pytest.approx(60.0, abs=1.5)
    f_norm = np.linalg.norm(turn60.specific_force_m_s2[m], axis=1)
    # |f| = g / cos(phi) while the altitude is held (climb-rate changes are what is left)
    np.testing.assert_allclose(f_norm.mean(), (G0 / np.cos(phi)).mean(), rtol=0.02)
    # coordinated: the accelerometer's apparent vertical is the body z axis, so it reads wings level
    roll_acc, _ = accel_tilt_array(turn60.specific_force_m_s2[m])
    assert np.abs(np.degrees(roll_acc)).mean() < 1.5
    assert np.ptp(turn60.altitude_m[m]) < 30.0


def test_level_flight_reads_one_g_down(turn60):
    m = turn60.t_s < 5.0
    f = turn60.specific_force_m_s2[m].mean(axis=0)
    assert f[2] == pytest.approx(-G0, rel=0.01)
    assert np.hypot(f[0], f[1]) < 0.1 * G0


def test_specific_force_is_the_velocity_derivative_minus_gravity_in_body_axes(turn60):
    """f_body = C_bn (dv/dt - g_ned): the adapter's Nx/Ny/-Nz convention, checked from the velocity."""
    t, v = turn60.t_s, turn60.vel_ned_m_s
    a_ned = np.gradient(v, t, axis=0)
    q = turn60.q
    f_pred = quaternion.rotate_array(q * np.array([1, -1, -1, -1]), a_ned - np.array([0.0, 0.0, G0]))
    m = _steady_turn(turn60)
    err = np.linalg.norm(f_pred[m] - turn60.specific_force_m_s2[m], axis=1)
    assert np.median(err) < 0.1  # m/s^2; earth rate, gravity model and the g0 scaling are below this


def test_body_rates_integrate_to_the_attitude(turn60):
    """Integrating the true body rates over 2 s reproduces the true attitude change (rates are body FRD)."""
    t, w, q = turn60.t_s, turn60.gyro_rad_s, turn60.q
    i0 = int(np.searchsorted(t, turn60.manoeuvre_window_s[0] - 1.0))  # across the roll-in
    i1 = i0 + int(2.0 * turn60.rate_hz)
    qi = tuple(q[i0])
    for k in range(i0 + 1, i1 + 1):
        dt = t[k] - t[k - 1]
        wm = 0.5 * (w[k] + w[k - 1])
        qi = quaternion.normalize(*quaternion.multiply(*qi, *quaternion.rotation_vector_to_quat(*(wm * dt))))
    err = math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(qi, q[i1]))))))
    assert err < 0.1
    # and the roll-in is really there
    roll_change = math.degrees(turn60.euler_rad[i1, 0] - turn60.euler_rad[i0, 0])
    assert roll_change > 20.0
