"""checkpoint() / rollback(): running a sample again with the aiding that belongs to it gives exactly the
batch form's numbers with the aiding at that sample (what the live bridge does when VFR_HUD or
GLOBAL_POSITION_INT arrives after their IMU sample)."""

from __future__ import annotations

import numpy as np
import pytest

from gyrovert.estimator import ComplementaryFilter, FilterParams, estimate
from gyrovert.sim.vfc.virtual_fc import synthetic_source


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_rerun_with_late_aiding_equals_the_batch_with_aiding_at_its_sample(backend):
    src = synthetic_source("turns", duration_s=6.0, rate_hz=200.0, seed=3)
    n = len(src)
    measured = (np.arange(n) % 20) == 0
    airspeed = np.where(measured, src.airspeed_m_s, np.nan)
    vel = np.where(measured[:, None], src.vel_ned_m_s, np.nan)
    batch = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(), airspeed_m_s=airspeed, vel_ned_m_s=vel)
    f = ComplementaryFilter(FilterParams(), backend=backend)
    q = np.zeros((n, 4))
    for i in range(n):
        before = f.checkpoint()
        att = f.update(src.t_s[i], src.gyro_rad_s[i], src.accel_m_s2[i])  # the IMU sample first, no aiding
        if measured[i]:  # then its airspeed, then its velocity, each time the sample again
            f.rollback(before)
            f.update(src.t_s[i], src.gyro_rad_s[i], src.accel_m_s2[i], airspeed_m_s=float(airspeed[i]))
            f.rollback(before)
            att = f.update(src.t_s[i], src.gyro_rad_s[i], src.accel_m_s2[i], airspeed_m_s=float(airspeed[i]),
                           vel_ned_m_s=vel[i])
        q[i] = att.q
    np.testing.assert_allclose(q, batch.q, rtol=0, atol=1e-12)
    # and without the rerun (the aiding one sample late) it is not the same: the test can fail
    late = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(), airspeed_m_s=np.roll(airspeed, 1),
                    vel_ned_m_s=np.roll(vel, 1, axis=0))
    assert np.abs(late.q - batch.q).max() > 1e-6
