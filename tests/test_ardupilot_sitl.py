"""gyrovert against the truth of ArduPilot's own simulator (../shared/data/ardupilot_sitl: SIM_STATE paired with
the HIGHRES_IMU of its burst, the last one before it), read and aided exactly as ``gyrovert replay`` reads the
tlog (GNSS velocity; VFR_HUD airspeed for the plane only). Thresholds are this session's measurements plus a
margin; ArduPilot's EKF3 on the same pairing: plane 0.75 / 7.96 deg (0.53 over its aligned part, the issue's
figure), copter 0.18 / 0.38."""

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, estimate_offline, metrics
from gyrovert.mavlink_bridge.logs import read_log
from tests.support.paths import shared_data_file


def _truth(path):
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    t_imu = None
    ts, qs = [], []
    while (msg := m.recv_match(type=["HIGHRES_IMU", "SIM_STATE"])) is not None:
        if msg.get_type() == "HIGHRES_IMU":
            t_imu = msg.time_usec * 1e-6
        elif t_imu is not None:
            ts.append(t_imu)
            qs.append([msg.q1, msg.q2, msg.q3, msg.q4])
    return np.array(ts), np.array(qs)


def _tilt_rmse_max(path, offline: bool):
    log = read_log(path)
    tt, qt = _truth(path)
    t = log.imu.t_s
    run = estimate_offline if offline else estimate
    est = run(t, log.imu.gyro_rad_s, log.imu.accel_m_s2, FilterParams(), airspeed_m_s=log.imu.airspeed_m_s,
              vel_ned_m_s=log.imu.vel_ned_m_s)
    ok = (tt >= t[0] + 5.0) & (tt <= t[-1])
    i = np.clip(np.searchsorted(t, tt[ok]), 0, len(t) - 1)
    err = np.degrees(metrics.inclination_error_rad(est.q[i], qt[ok]))
    return float(np.sqrt(np.mean(err ** 2))), float(err.max())


# (file, offline, RMSE limit, max limit); measured: plane 0.73 / 2.41 online, 0.57 / 1.76 offline; copter
# 0.48 / 2.81 online, 0.45 / 3.01 offline
CASES = [("arduplane_sitl_turns_short.tlog", False, 0.8, 2.8), ("arduplane_sitl_turns_short.tlog", True, 0.75, 2.3),
         ("arducopter_sitl_moderate.tlog", False, 0.6, 3.3), ("arducopter_sitl_moderate.tlog", True, 0.6, 3.5)]


@pytest.mark.parametrize("name,offline,rmse_limit,max_limit", CASES)
def test_sitl_tilt_against_the_simulators_truth(name, offline, rmse_limit, max_limit):
    rmse, mx = _tilt_rmse_max(shared_data_file(f"ardupilot_sitl/{name}"), offline)
    assert rmse < rmse_limit and mx < max_limit, f"{name} offline={offline}: {rmse:.2f} / {mx:.2f} deg"
