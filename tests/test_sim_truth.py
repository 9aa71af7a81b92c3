"""The bench's truth is self-consistent: the simulated IMU's perfect gyro, integrated from the true start,
stays on the truth attitude; and it neither leads nor lags it (JSBSim's rates read after a step lead the
attitude it reports for that step by one step, which ``fly.interval_rates`` takes out)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.estimator import metrics, quaternion
from gyrovert.estimator.complementary import EARTH_RADIUS_M, EARTH_RATE_RAD_S
from gyrovert.sim.flight.airframes import get_airframe
from gyrovert.sim.flight.suite_flight import fly_manoeuvre


@pytest.fixture(scope="module")
def rollrev():
    # the f16's roll reversal at 100 Hz: the largest rate changes per sample of the suite's planes
    return fly_manoeuvre(get_airframe("f16"), "rollrev", 20.0, rate_hz=100.0)


def _strapdown(t_s, gyro_rad_s, q0):
    q = np.empty((len(t_s), 4))
    q[0] = q0
    for k in range(1, len(t_s)):
        q[k] = quaternion.advance_array(q[k - 1:k], gyro_rad_s[k:k + 1], t_s[k] - t_s[k - 1])[0]
    return q


def _navigation_rate_body(flight):
    """The NED frame's rate against inertial space (the Earth's plus the transport rate), in body axes."""
    lat = math.radians(flight.latitude_deg)
    v = flight.vel_ned_m_s
    nav = np.column_stack([EARTH_RATE_RAD_S * math.cos(lat) + v[:, 1] / EARTH_RADIUS_M, -v[:, 0] / EARTH_RADIUS_M,
                           -EARTH_RATE_RAD_S * math.sin(lat) - v[:, 1] * math.tan(lat) / EARTH_RADIUS_M])
    return quaternion.rotate_array(quaternion.conjugate_array(flight.q), nav)


def test_the_perfect_gyro_integrates_to_the_truth(rollrev):
    # the gyro measures against inertial space; the truth attitude is against the local NED frame
    q = _strapdown(rollrev.t_s, rollrev.gyro_rad_s - _navigation_rate_body(rollrev), rollrev.q[0])
    err_deg = np.degrees(metrics.inclination_error_rad(q, rollrev.q))
    assert err_deg.max() < 0.05  # 1.2 deg with JSBSim's own rates, which lead the attitude by one step


def test_the_gyro_sees_the_earth_turn(rollrev):
    # 15 deg/h at 47 deg: the NED frame's rate is in the gyro, and nothing else is (its mean over the flight,
    # in NED, is the Earth's rate plus the transport rate: the gyro's difference from the truth's own rotation)
    extra_ned = quaternion.rotate_array(rollrev.q[1:], rollrev.gyro_rad_s[1:]
                                        - metrics.reference_rates_rad_s(rollrev.t_s, rollrev.q))
    lat = math.radians(rollrev.latitude_deg)
    assert extra_ned.mean(axis=0)[0] == pytest.approx(EARTH_RATE_RAD_S * math.cos(lat), rel=0.2)


def test_the_perfect_gyro_is_not_early_or_late(rollrev):
    delay_s = metrics.gyro_delay_s(rollrev.t_s, rollrev.gyro_rad_s, rollrev.q)
    assert abs(delay_s) <= 0.01 / 16 + 1e-12  # within a sixteenth of a sample
