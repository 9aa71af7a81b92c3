"""The start bound (sim/bench/bounds.py): the Cramer-Rao bound on the tilt after a start in flight, against the
closed form of a straight-line fit in level flight, and what a gyro-bias prior costs in a steady turn."""

import math

import numpy as np
import pytest

from gyrovert.estimator.quaternion import from_euler_array
from gyrovert.sim.bench.bounds import start_tilt_bound_deg

G = 9.80665
RATE_HZ = 100.0


def _level(duration_s: float = 12.0):
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    f = np.tile([0.0, 0.0, -G], (len(t), 1))
    return t, q, f


def _steady_turn(bank_deg: float = 60.0, speed_m_s: float = 100.0, duration_s: float = 12.0):
    """A coordinated level turn: heading at the turn rate g tan(bank) / V, the specific force along body z."""
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    phi = math.radians(bank_deg)
    psi = G * math.tan(phi) / speed_m_s * t
    q = from_euler_array(np.full_like(t, phi), np.zeros_like(t), psi)
    f = np.tile([0.0, 0.0, -G / math.cos(phi)], (len(t), 1))
    return t, q, f


def test_level_flight_with_a_known_bias_is_a_straight_line_fit():
    """Level and unaccelerated, a tilt error makes the horizontal velocity error grow as ``g t dtheta``: the
    bound is the slope's sigma of a least-squares line through the fixes, over g."""
    t, q, f = _level()
    fixes = np.arange(1.0, 11.0 + 1e-9, 0.2)
    sigma = 0.1
    got = start_tilt_bound_deg(t, q, f, fixes, sigma, 0.0, start_s=1.0, window_s=10.0)
    expected = math.degrees(sigma / (G * math.sqrt(np.sum((fixes - fixes.mean()) ** 2))))
    assert got == pytest.approx(expected, rel=1e-3)


def test_a_bias_prior_costs_little_in_level_flight_and_most_in_a_steady_turn():
    """Level, the bias shows as a parabola in the velocity and the fixes fit it: the bound hardly depends on
    the prior (0.028 deg known, 0.107 and 0.109 with 0.1 and 0.3 deg/s). In a 60-deg turn the bias's effect
    turns with the heading and looks like a tilt, so the prior sets the bound, nearly in proportion (0.096, 0.67,
    1.83 deg: 10 s after a start in a steady turn no estimator is better than its gyro is known)."""
    fixes = np.arange(1.0, 11.0 + 1e-9, 0.2)
    bounds = {}
    for name, flight in (("level", _level()), ("turn", _steady_turn())):
        t, q, f = flight
        bounds[name] = [start_tilt_bound_deg(t, q, f, fixes, 0.1, math.radians(s), 1.0) for s in (0.0, 0.1, 0.3)]
        assert bounds[name][0] < bounds[name][1] < bounds[name][2], f"{name}: {bounds[name]}"
    level, turn = bounds["level"], bounds["turn"]
    assert level[2] < 1.1 * level[1], f"level flight: the fixes should determine the bias: {level}"
    assert turn[2] > 2.5 * turn[1], f"steady turn: the prior should set the bound: {turn}"
    assert turn[2] > 10.0 * level[2]


def test_bad_arguments_are_refused():
    t, q, f = _level()
    with pytest.raises(ValueError, match="gnss_sigma_m_s > 0"):
        start_tilt_bound_deg(t, q, f, np.arange(1.0, 11.0, 0.2), 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="fewer than two samples"):
        start_tilt_bound_deg(t, q, f, np.arange(1.0, 11.0, 0.2), 0.1, 0.0, 50.0)
