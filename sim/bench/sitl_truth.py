"""The truth in an ArduPilot SITL telemetry log: the simulator's own attitude (SIM_STATE), and ArduPilot's EKF3
estimate (ATTITUDE) beside it, each at the time of the IMU sample it belongs to.

ArduPilot sends its streams in bursts: ATTITUDE (stamped ``time_boot_ms``), then the IMU messages, SIM_STATE
(no time field) and HIGHRES_IMU (``time_usec``, the same millisecond as the ATTITUDE). A SIM_STATE is paired with
the HIGHRES_IMU that follows it in its burst (before the next ATTITUDE). Pairing it with the HIGHRES_IMU before
it, the previous burst's, puts the truth one IMU period (10 ms) late: at the 200 deg/s of a copter's dash that
is two degrees of "error" that no estimator made. The ATTITUDE of the same burst gets the same time, so EKF3 is
scored on exactly the samples and the pairing gyrovert is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gyrovert.estimator import quaternion

__all__ = ["SitlTruth", "read_sitl_truth"]


@dataclass(frozen=True)
class SitlTruth:
    t_s: np.ndarray
    """(N,) time of each pair: its burst's HIGHRES_IMU ``time_usec``, s (the clock of the IMU samples)."""
    q_true: np.ndarray
    """(N, 4) SIM_STATE attitude, body FRD -> NED."""
    q_ekf: np.ndarray
    """(N, 4) ArduPilot's EKF3 (ATTITUDE of the same burst), body FRD -> NED; NaN where the burst had none."""


def read_sitl_truth(path: str | Path) -> SitlTruth:
    """Every SIM_STATE of the tlog at ``path`` with its burst's HIGHRES_IMU time and ATTITUDE."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    ts: list[float] = []
    qs: list[list[float]] = []
    qe: list[tuple[float, float, float, float]] = []
    nan_q = (np.nan,) * 4
    burst_att = nan_q  # the current burst's ATTITUDE
    pending = None  # a SIM_STATE waiting for its burst's HIGHRES_IMU
    while (msg := m.recv_match(type=["ATTITUDE", "SIM_STATE", "HIGHRES_IMU"])) is not None:
        kind = msg.get_type()
        if kind == "ATTITUDE":  # a new burst: a SIM_STATE still pending had no HIGHRES_IMU in its own
            pending = None
            burst_att = quaternion.from_euler(msg.roll, msg.pitch, msg.yaw)
        elif kind == "SIM_STATE":
            pending = ([msg.q1, msg.q2, msg.q3, msg.q4], burst_att)
        elif pending is not None:
            ts.append(msg.time_usec * 1e-6)
            qs.append(pending[0])
            qe.append(pending[1])
            pending = None
    return SitlTruth(np.array(ts), np.array(qs, dtype=float).reshape(-1, 4), np.array(qe, dtype=float).reshape(-1, 4))
