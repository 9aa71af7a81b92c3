"""gyrovert against the truth of ArduPilot's own simulator (../shared/data/ardupilot_sitl: SIM_STATE paired with
the HIGHRES_IMU of its burst, :mod:`gyrovert.sim.bench.sitl_truth`), read and aided exactly as ``gyrovert
replay`` reads the tlog (GNSS velocity; VFR_HUD airspeed for the plane only). Thresholds are this session's
measurements plus a margin; ArduPilot's EKF3 on the same pairing from 10 s on (after its own initialisation):
plane 0.42 / 0.74 deg, copter 0.18 / 0.38 (``benchmarks/ardupilot_sitl.py`` prints both side by side)."""

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, estimate_offline, metrics
from gyrovert.mavlink_bridge.live.decode import with_velocity_source
from gyrovert.mavlink_bridge.logs import read_log
from gyrovert.sim.bench.sitl_truth import read_sitl_truth
from tests.support.paths import shared_data_file


def _replayed(path, offline: bool):
    """(IMU times, gyrovert's estimate, the truth) of a SITL tlog, estimated as ``gyrovert replay`` does."""
    log = read_log(path)
    t = log.imu.t_s
    run = estimate_offline if offline else estimate
    params = with_velocity_source(FilterParams(), log.velocity_source)  # as gyrovert replay does
    est = run(t, log.imu.gyro_rad_s, log.imu.accel_m_s2, params, airspeed_m_s=log.imu.airspeed_m_s,
              vel_ned_m_s=log.imu.vel_ned_m_s)
    return t, est, read_sitl_truth(path)


def _tilt_rmse_max(path, offline: bool):
    t, est, truth = _replayed(path, offline)
    ok = (truth.t_s >= t[0] + 5.0) & (truth.t_s <= t[-1])
    i = np.clip(np.searchsorted(t, truth.t_s[ok]), 0, len(t) - 1)
    assert np.allclose(t[i], truth.t_s[ok]), "every truth pair should fall on an IMU sample of its burst"
    err = np.degrees(metrics.inclination_error_rad(est.q[i], truth.q_true[ok]))
    return float(np.sqrt(np.mean(err ** 2))), float(err.max())


# (file, offline, RMSE limit, max limit); measured from 5 s: plane 0.41 / 1.24 online, 0.31 / 0.77 offline;
# copter 0.31 / 1.29 online, 0.24 / 1.29 offline
CASES = [("arduplane_sitl_turns_short.tlog", False, 0.5, 1.6), ("arduplane_sitl_turns_short.tlog", True, 0.4, 1.0),
         ("arducopter_sitl_moderate.tlog", False, 0.4, 1.7), ("arducopter_sitl_moderate.tlog", True, 0.3, 1.7)]


@pytest.mark.parametrize("name,offline,rmse_limit,max_limit", CASES)
def test_sitl_tilt_against_the_simulators_truth(name, offline, rmse_limit, max_limit):
    rmse, mx = _tilt_rmse_max(shared_data_file(f"ardupilot_sitl/{name}"), offline)
    assert rmse < rmse_limit and mx < max_limit, f"{name} offline={offline}: {rmse:.2f} / {mx:.2f} deg"


def test_arduplane_online_at_or_below_ekf3_on_the_same_samples():
    """Issue 13's SITL target: online, from 10 s (after EKF3's own initialisation), gyrovert's tilt RMSE against
    SIM_STATE at or below EKF3's on the same pairs. Measured 0.397 against 0.423 deg."""
    t, est, truth = _replayed(shared_data_file("ardupilot_sitl/arduplane_sitl_turns_short.tlog"), offline=False)
    ok = (truth.t_s >= t[0] + 10.0) & np.isfinite(truth.q_ekf[:, 0])
    i = np.searchsorted(t, truth.t_s[ok])
    ours = metrics.rmse(np.degrees(metrics.inclination_error_rad(est.q[i], truth.q_true[ok])))
    ekf3 = metrics.rmse(np.degrees(metrics.inclination_error_rad(truth.q_ekf[ok], truth.q_true[ok])))
    assert ours <= ekf3, f"gyrovert {ours:.3f} deg, EKF3 {ekf3:.3f} deg"
