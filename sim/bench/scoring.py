"""Scores against the simulator's truth: tilt, roll and pitch errors over the run and the manoeuvre,
and the time to get back under 1 degree after it."""

from __future__ import annotations

import math

import numpy as np

from gyrovert.estimator import metrics, quaternion
from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2

__all__ = ["WARMUP_S", "RECOVERY_THRESHOLD_DEG", "score", "bias_floor_deg", "accel_floor_deg"]

WARMUP_S = 5.0
"""The first seconds are not scored: every estimator initialises there (Fusion ramps its gain over 3 s)."""
RECOVERY_THRESHOLD_DEG = 1.0


def bias_floor_deg(accel_bias_m_s2: np.ndarray, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """``atan(b_a / g)`` with ``b_a`` the horizontal (x, y) accelerometer bias: the tilt error that an
    accelerometer bias nobody estimates costs every estimator in level flight."""
    b = np.asarray(accel_bias_m_s2, dtype=float)
    return math.degrees(math.atan2(math.hypot(b[0], b[1]), gravity_m_s2))


def accel_floor_deg(accel_bias_m_s2: np.ndarray, accel_matrix: np.ndarray | None = None,
                    gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """The tilt of the accelerometer's reading of level flight, ``accel_matrix (0, 0, -g) + b``, against the true
    vertical: the floor that its bias and its misalignment (the matrix's column for body z, a tilt of its frame
    against the body's) put under every estimator in level flight, where no velocity tells them from a tilt."""
    m = np.eye(3) if accel_matrix is None else np.asarray(accel_matrix, dtype=float)
    f = m @ np.array([0.0, 0.0, -gravity_m_s2]) + np.asarray(accel_bias_m_s2, dtype=float)
    return math.degrees(math.atan2(math.hypot(f[0], f[1]), -f[2]))


def _stats(err_deg: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    e = np.abs(err_deg[mask])
    e = e[np.isfinite(e)]
    return (metrics.rmse(e), float(e.max())) if e.size else (math.nan, math.nan)


def recovery_time_s(t_s: np.ndarray, tilt_err_deg: np.ndarray, t_end_s: float,
                    threshold_deg: float = RECOVERY_THRESHOLD_DEG) -> float | None:
    """Seconds after ``t_end_s`` until the tilt error stays below ``threshold_deg`` for the rest of the
    run (0 if it already does); None if it never does."""
    after = t_s >= t_end_s
    if not after.any():
        return None
    above = np.flatnonzero(after & ~(tilt_err_deg < threshold_deg))
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == len(t_s) - 1:
        return None
    return float(t_s[last + 1] - t_end_s)


def score(t_s: np.ndarray, q_est: np.ndarray, q_true: np.ndarray, window_s: tuple[float, float]) -> dict:
    """The metrics of one estimate (N, 4) against the truth (N, 4), both body FRD -> NED, in degrees."""
    t = np.asarray(t_s, dtype=float)
    tilt = np.degrees(metrics.inclination_error_rad(q_est, q_true))
    r_e, p_e, _ = quaternion.to_euler_array(q_est)
    r_t, p_t, _ = quaternion.to_euler_array(q_true)
    roll = np.degrees(metrics.wrap_angle_rad(r_e - r_t))
    pitch = np.degrees(p_e - p_t)
    run = t >= t[0] + WARMUP_S
    man = (t >= window_s[0]) & (t <= window_s[1])
    out: dict = {}
    for name, err in (("tilt", tilt), ("roll", roll), ("pitch", pitch)):
        for part, mask in (("run", run), ("manoeuvre", man)):
            rms, mx = _stats(err, mask)
            out[f"{name}_rmse_{part}_deg"] = rms
            out[f"{name}_max_{part}_deg"] = mx
    heading = np.degrees(metrics.heading_error_rad(q_est, q_true))
    for part, mask in (("run", run), ("manoeuvre", man)):
        out[f"heading_rmse_{part}_deg"], out[f"heading_max_{part}_deg"] = _stats(heading, mask)
    out["recovery_s"] = recovery_time_s(t, tilt, window_s[1])
    return out
