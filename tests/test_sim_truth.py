"""The bench's truth is self-consistent: the simulated IMU's perfect gyro, integrated from the true start,
stays on the truth attitude; and it neither leads nor lags it (JSBSim's rates read after a step lead the
attitude it reports for that step by one step, which ``fly.interval_rates`` takes out)."""

from __future__ import annotations

import numpy as np
import pytest

from gyrovert.estimator import metrics, quaternion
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


def test_the_perfect_gyro_integrates_to_the_truth(rollrev):
    q = _strapdown(rollrev.t_s, rollrev.gyro_rad_s, rollrev.q[0])
    err_deg = np.degrees(metrics.inclination_error_rad(q, rollrev.q))
    assert err_deg.max() < 0.05  # 1.2 deg with JSBSim's own rates, which lead the attitude by one step


def test_the_perfect_gyro_is_not_early_or_late(rollrev):
    delay_s = metrics.gyro_delay_s(rollrev.t_s, rollrev.gyro_rad_s, rollrev.q)
    assert abs(delay_s) <= 0.01 / 16 + 1e-12  # within a sixteenth of a sample
