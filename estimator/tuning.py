"""Choosing the time constant from the sensor noise (theory sec. 3), and datasheet unit conversions.

Datasheets quote noise in many units; the filter wants two numbers in SI:

* the gyro **angle random walk** ``N_ARW`` in rad/sqrt(s) (white rate noise density), and
* the accelerometer **velocity random walk** ``V_VRW`` in m/s/sqrt(s) = m/s^(3/2).

With those, eq. (7) gives the optimal ``tau`` and eq. (6) the tilt error it leaves.
"""

from __future__ import annotations

import math

from .constants import STANDARD_GRAVITY_M_S2

__all__ = [
    "optimal_tau_s",
    "tilt_sigma_rad",
    "min_tilt_sigma_rad",
    "bias_tilt_error_rad",
    "vrw_from_ug_per_sqrt_hz",
    "vrw_from_m_s_per_sqrt_h",
    "arw_from_deg_per_sqrt_h",
    "arw_from_deg_s_per_sqrt_hz",
    "arw_to_deg_per_sqrt_h",
    "vrw_to_ug_per_sqrt_hz",
    "rate_from_deg_per_h",
    "accel_from_mg",
]


def _require_positive(**values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def optimal_tau_s(accel_vrw_m_s_sqrt_s: float, gyro_arw_rad_sqrt_s: float,
                  gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """Eq. (7): ``tau* = V_VRW / (g N_ARW)``, the time constant that minimises eq. (6)."""
    _require_positive(accel_vrw_m_s_sqrt_s=accel_vrw_m_s_sqrt_s, gyro_arw_rad_sqrt_s=gyro_arw_rad_sqrt_s,
                      gravity_m_s2=gravity_m_s2)
    return accel_vrw_m_s_sqrt_s / (gravity_m_s2 * gyro_arw_rad_sqrt_s)


def tilt_sigma_rad(tau_s: float, accel_vrw_m_s_sqrt_s: float, gyro_arw_rad_sqrt_s: float,
                   gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """Eq. (6): RMS tilt error of the first-order filter with white noise only.

    ``sigma^2 = tau N_ARW^2 / 2 + V_VRW^2 / (2 g^2 tau)``: the gyro's random walk, high-passed,
    plus the accelerometer's white noise, low-passed (``sigma_A = V_VRW / (g sqrt(2 tau))``).
    """
    _require_positive(tau_s=tau_s, gravity_m_s2=gravity_m_s2)
    if not (accel_vrw_m_s_sqrt_s >= 0.0 and gyro_arw_rad_sqrt_s >= 0.0):
        raise ValueError("noise figures must be >= 0, got "
                         f"accel_vrw_m_s_sqrt_s={accel_vrw_m_s_sqrt_s!r}, gyro_arw_rad_sqrt_s={gyro_arw_rad_sqrt_s!r}")
    return math.sqrt(tau_s * gyro_arw_rad_sqrt_s**2 / 2.0
                     + accel_vrw_m_s_sqrt_s**2 / (2.0 * gravity_m_s2**2 * tau_s))


def min_tilt_sigma_rad(accel_vrw_m_s_sqrt_s: float, gyro_arw_rad_sqrt_s: float,
                       gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """Eq. (6) at eq. (7): ``sigma_min = sqrt(V_VRW N_ARW / g)``."""
    _require_positive(accel_vrw_m_s_sqrt_s=accel_vrw_m_s_sqrt_s, gyro_arw_rad_sqrt_s=gyro_arw_rad_sqrt_s,
                      gravity_m_s2=gravity_m_s2)
    return math.sqrt(accel_vrw_m_s_sqrt_s * gyro_arw_rad_sqrt_s / gravity_m_s2)


def bias_tilt_error_rad(tau_s: float, gyro_bias_rad_s: float) -> float:
    """Eq. (5): a constant gyro bias ``b`` leaves a steady tilt error ``tau * b``."""
    _require_positive(tau_s=tau_s)
    return tau_s * gyro_bias_rad_s


# ---- datasheet units -> SI ------------------------------------------------------------------
# (deg/s)/sqrt(Hz) is deg/sqrt(s); deg/sqrt(h) is deg/(60 sqrt(s)); ug/sqrt(Hz) is 1e-6 g sqrt(s)/s.


def vrw_from_ug_per_sqrt_hz(ug_per_sqrt_hz: float, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """Accelerometer noise density in ug/sqrt(Hz) -> VRW in m/s/sqrt(s)."""
    return ug_per_sqrt_hz * 1e-6 * gravity_m_s2


def vrw_to_ug_per_sqrt_hz(accel_vrw_m_s_sqrt_s: float, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """VRW in m/s/sqrt(s) -> ug/sqrt(Hz) (inverse of :func:`vrw_from_ug_per_sqrt_hz`)."""
    return accel_vrw_m_s_sqrt_s / (1e-6 * gravity_m_s2)


def vrw_from_m_s_per_sqrt_h(m_s_per_sqrt_h: float) -> float:
    """VRW in m/s/sqrt(h) (tactical datasheets) -> m/s/sqrt(s)."""
    return m_s_per_sqrt_h / 60.0


def arw_from_deg_per_sqrt_h(deg_per_sqrt_h: float) -> float:
    """Gyro ARW in deg/sqrt(h) -> rad/sqrt(s)."""
    return math.radians(deg_per_sqrt_h) / 60.0


def arw_to_deg_per_sqrt_h(gyro_arw_rad_sqrt_s: float) -> float:
    """Gyro ARW in rad/sqrt(s) -> deg/sqrt(h) (inverse of :func:`arw_from_deg_per_sqrt_h`)."""
    return math.degrees(gyro_arw_rad_sqrt_s) * 60.0


def arw_from_deg_s_per_sqrt_hz(deg_s_per_sqrt_hz: float) -> float:
    """Gyro rate noise density in (deg/s)/sqrt(Hz) -> ARW in rad/sqrt(s).

    Consumer datasheets give this in mdps/sqrt(Hz): divide by 1000 first (ICM-42688: 2.8 mdps/sqrt(Hz)).
    """
    return math.radians(deg_s_per_sqrt_hz)


def rate_from_deg_per_h(deg_per_h: float) -> float:
    """A rate such as bias instability in deg/h -> rad/s."""
    return math.radians(deg_per_h) / 3600.0


def accel_from_mg(mg: float, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> float:
    """An acceleration such as a bias in mg -> m/s^2."""
    return mg * 1e-3 * gravity_m_s2
