"""Synthetic IMU records with a known truth, for the theory tests (seeded, exact kinematics)."""

from __future__ import annotations

import numpy as np

from estimator import STANDARD_GRAVITY_M_S2, quaternion

G = STANDARD_GRAVITY_M_S2


def specific_force_frd(q: np.ndarray, accel_ned_m_s2=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Specific force in body FRD for attitudes q (N, 4): f = R^T (a - g_ned), g_ned = (0, 0, g)."""
    f_ned = np.asarray(accel_ned_m_s2, float) - np.array([0.0, 0.0, G])
    f_ned = np.broadcast_to(f_ned, q.shape[:-1] + (3,))
    return quaternion.rotate_array(quaternion.conjugate_array(q), f_ned)


def static_record(duration_s: float, rate_hz: float, *, accel_vrw: float = 0.0, gyro_arw: float = 0.0,
                  roll_rad: float = 0.0, pitch_rad: float = 0.0, gyro_bias=(0.0, 0.0, 0.0), seed: int = 0):
    """A still sensor with white noise: VRW in m/s/sqrt(s), ARW in rad/sqrt(s)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    q = np.tile(quaternion.from_euler(roll_rad, pitch_rad, 0.0), (n, 1))
    accel = specific_force_frd(q) + rng.standard_normal((n, 3)) * accel_vrw / np.sqrt(dt)
    gyro = np.asarray(gyro_bias, float) + rng.standard_normal((n, 3)) * gyro_arw / np.sqrt(dt)
    return t, gyro, accel, q


def piecewise_rate_motion(segments, rate_hz: float, *, jitter: float = 0.0, seed: int = 0,
                          q0=(1.0, 0.0, 0.0, 0.0)):
    """Body rates constant over each segment ``(duration_s, p, q, r)``; the gyro reads them exactly,
    the accelerometer reads exactly the rotated gravity, the truth is integrated exactly.

    Sample ``k`` carries the rate held over ``(t[k-1], t[k]]``. ``jitter`` is a fraction of the
    nominal period by which each period varies (irregular timestamps).
    """
    rng = np.random.default_rng(seed)
    nominal = 1.0 / rate_hz
    rates = []
    for duration, p, q, r in segments:
        rates += [(p, q, r)] * int(round(duration * rate_hz))
    n = len(rates) + 1
    periods = nominal * (1.0 + jitter * rng.uniform(-1.0, 1.0, n - 1))
    t = np.concatenate([[0.0], np.cumsum(periods)])
    gyro = np.vstack([[rates[0]], np.asarray(rates, float)])
    qs = np.empty((n, 4))
    qs[0] = q0
    for k in range(1, n):
        d = quaternion.rotation_vector_to_quat(*(gyro[k] * (t[k] - t[k - 1])))
        qs[k] = quaternion.normalize(*quaternion.multiply(*qs[k - 1], *d))
    return t, gyro, specific_force_frd(qs), qs
