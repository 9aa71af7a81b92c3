"""Accelerometer-only tilt (the pendulum, theory sec. 1) and its predicted noise.

The specific force ``f`` measured in body FRD reads ``(0, 0, -g)`` at rest and level: the
accelerometer points along the plumb line, so its direction alone gives roll and pitch, never
heading, and only while the vehicle is not accelerating (it follows the *apparent* vertical).
"""

from __future__ import annotations

import math

import numpy as np

from .quaternion import from_euler_array

__all__ = ["accel_tilt", "accel_tilt_array", "accel_tilt_quaternion_array", "accel_tilt_sigma_rad"]


def accel_tilt(fx: float, fy: float, fz: float) -> tuple[float, float]:
    """Roll and pitch in rad from one specific-force sample (theory sec. 1).

    ``roll = atan2(-f_y, -f_z)``, ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``; the 3-D form of
    ``beta = arcsin(n / g)``, independent of the norm of ``f``.
    """
    return math.atan2(-fy, -fz), math.atan2(fx, math.sqrt(fy * fy + fz * fz))


def accel_tilt_array(accel_m_s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`accel_tilt` for ``accel_m_s2`` of shape (N, 3)."""
    f = np.asarray(accel_m_s2, dtype=float)
    return (
        np.arctan2(-f[..., 1], -f[..., 2]),
        np.arctan2(f[..., 0], np.hypot(f[..., 1], f[..., 2])),
    )


def accel_tilt_quaternion_array(accel_m_s2: np.ndarray) -> np.ndarray:
    """(N, 4) attitude body FRD -> NED of the pendulum: each sample's :func:`accel_tilt`, heading 0.

    The accelerometer-only reference every score is shown beside (it cannot see heading, so yaw is 0)."""
    roll, pitch = accel_tilt_array(accel_m_s2)
    return from_euler_array(roll, pitch, np.zeros_like(roll))


def accel_tilt_sigma_rad(accel_vrw_m_s_sqrt_s: float, sample_period_s: float, gravity_m_s2: float = 9.80665
                         ) -> float:
    """RMS tilt error of one accelerometer sample, ``V_VRW / (g sqrt(T))`` (theory sec. 1).

    The paper's example: 100 ug/sqrt(Hz) (9.81e-4 m/s^(3/2)) at T = 10 ms gives 0.057 degrees.
    """
    if not (accel_vrw_m_s_sqrt_s >= 0.0 and sample_period_s > 0.0 and gravity_m_s2 > 0.0):
        raise ValueError(
            "accel_tilt_sigma_rad expects accel_vrw_m_s_sqrt_s >= 0, sample_period_s > 0 and "
            f"gravity_m_s2 > 0; got {accel_vrw_m_s_sqrt_s!r}, {sample_period_s!r}, {gravity_m_s2!r}"
        )
    return accel_vrw_m_s_sqrt_s / (gravity_m_s2 * math.sqrt(sample_period_s))
