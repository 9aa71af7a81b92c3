"""Starting (or re-initialising) in the middle of an aided flight: whatever the moment, the tilt error is under
1.5 deg from 10 s on (issue 13). The synthetic S-turns of the demo, GNSS velocity at 10 Hz, started at every
second of the flight; before the velocity-window alignment a start in a turn took the apparent vertical and
kept up to 38 deg of error."""

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, metrics
from gyrovert.sim.vfc.virtual_fc import synthetic_source

RATE_HZ = 200.0


@pytest.fixture(scope="module")
def turns():
    s = synthetic_source("turns", seed=0, rate_hz=RATE_HZ)
    vel = np.full(s.vel_ned_m_s.shape, np.nan)
    vel[::20] = s.vel_ned_m_s[::20]  # 10 Hz
    return s, vel


def _error_after(s, vel, start_s: float, settle_s: float = 10.0) -> np.ndarray:
    i0 = int(round(start_s * RATE_HZ))
    est = estimate(s.t_s[i0:], s.gyro_rad_s[i0:], s.accel_m_s2[i0:], FilterParams(), vel_ned_m_s=vel[i0:])
    err = np.degrees(metrics.inclination_error_rad(est.q, s.q_true[i0:]))
    return err[s.t_s[i0:] - s.t_s[i0] >= settle_s]


@pytest.mark.parametrize("start_s", np.arange(0.0, 28.0, 0.5))
def test_every_start_half_second_converges_within_10_s(turns, start_s):
    s, vel = turns
    # measured 0.29-1.26 deg on all 56 starts since the recovery rule (an attitude that no longer takes a
    # velocity window's specific force onto dv - g T is re-aligned by TRIAD) and the one-window alignment
    # within heading_min_dv_m_s; before, 22 s kept 21.9 deg, and 4.5, 8.5, 12.5, 16.5, 20.5 s 8-10 deg
    assert _error_after(s, vel, start_s).max() < 1.5


@pytest.mark.parametrize("start_s", [2.35, 6.6, 14.15])
def test_start_mid_turn_at_a_fraction_of_a_second(turns, start_s):
    s, vel = turns  # not on a GNSS sample, in the middle of a banked turn; measured 2.35 s 0.82, 14.15 s 0.86 deg
    # (19.6 and 11.0 before the recovery rule)
    assert _error_after(s, vel, start_s).max() < 1.5
