"""The per-sample filter step, written once in plain scalar arithmetic.

Both the streaming :class:`~estimator.ComplementaryFilter` and the batch
:func:`~estimator.estimate` run this same function, so they give the same numbers. The state is a
flat, fixed-size vector of floats (layout below) and the coefficients another; the function
touches nothing else, allocates nothing and uses only ``math``, so it can be compiled as it is.

The step (theory sec. 2 and 4, generalised to 3-D):

1. **Gyro path** (``K_HPF``): integrate the full attitude kinematics,
   ``q <- q * exp((omega - b) T0 / 2)``, exact for a constant body rate over the step.
2. **Accelerometer path** (``K_LPF``): rotate the measured specific-force direction into NED with
   the propagated attitude; the rotation that takes it onto the plumb line ``(0, 0, -1)`` is the
   tilt error ``e`` (its axis is horizontal, so heading is untouched). Rotate the attitude by the
   fraction ``1 - k`` of it, ``k = tau / (tau + T0)``. For small angles this is, per axis,
   ``beta[k+1] = k (beta[k] + omega T0) + (1 - k) beta_A`` -- eq. (8), with ``beta_A`` taken at the
   sample that ends the step (the newest one; this removes a one-sample lag and leaves the
   continuous-time filter, eq. 3, unchanged).
"""

from __future__ import annotations

import math

from .quaternion import (
    from_euler,
    multiply,
    normalize,
    rotate_body_to_earth,
    rotation_vector_to_quat,
    to_euler,
)
from .types import Status

# Status bits as module constants (plain ints, so a compiler sees them as constants).
ST_INITIALISED = Status.INITIALISED
ST_ACCEL_USED = Status.ACCEL_USED
ST_SKIPPED_BAD_INPUT = Status.SKIPPED_BAD_INPUT
ST_SKIPPED_TIME = Status.SKIPPED_TIME
ST_RESET = Status.RESET
ST_ACCEL_UNUSABLE = Status.ACCEL_UNUSABLE

# ---- state layout -------------------------------------------------------------------------
S_QW, S_QX, S_QY, S_QZ = 0, 1, 2, 3  # attitude, body FRD -> NED
S_BX, S_BY, S_BZ = 4, 5, 6  # gyro bias, rad/s
S_T = 7  # timestamp of the last accepted sample, s
S_INIT = 8  # 1.0 once initialised
S_WEIGHT = 9  # accel weight 1 - k of the last step
S_TILT_ERR = 10  # tilt error before correction, rad (NaN if not computed)
S_STATUS = 11  # Status bits of the last step
S_N_USED = 12
S_N_SKIPPED = 13
S_N_RESETS = 14
S_WX, S_WY, S_WZ = 15, 16, 17  # bias-corrected body rates of the last step, rad/s
N_STATE = 18

# ---- coefficient layout (derived once from FilterParams) -----------------------------------
C_TAU = 0
C_MAX_GAP = 1
C_MIN_ACCEL = 2
N_COEF = 3


def _reset_tilt_from_accel(s, ax: float, ay: float, az: float) -> None:
    """Tilt from the accelerometer (theory sec. 1), heading kept from the current attitude."""
    roll = math.atan2(-ay, -az)
    pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
    if s[S_INIT] > 0.5:
        yaw = to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])[2]
    else:
        yaw = 0.0
    qw, qx, qy, qz = from_euler(roll, pitch, yaw)
    s[S_QW] = qw
    s[S_QX] = qx
    s[S_QY] = qy
    s[S_QZ] = qz


def step(s, c, t: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float) -> int:
    """Advance state ``s`` by one sample; returns the :class:`Status` bits (also stored in ``s``)."""
    initialised = s[S_INIT] > 0.5
    s[S_TILT_ERR] = math.nan
    s[S_WEIGHT] = 0.0
    if not (math.isfinite(t) and math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)
            and math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
        s[S_N_SKIPPED] += 1.0
        status = ST_SKIPPED_BAD_INPUT | (ST_INITIALISED if initialised else 0)
        s[S_STATUS] = status
        return status

    accel_norm = math.sqrt(ax * ax + ay * ay + az * az)
    accel_ok = accel_norm > c[C_MIN_ACCEL] and accel_norm > 0.0

    if not initialised or t - s[S_T] > c[C_MAX_GAP] or t - s[S_T] < -c[C_MAX_GAP]:
        # First sample, a gap too long to integrate, or time jumped back (reboot).
        if not accel_ok:
            s[S_N_SKIPPED] += 1.0
            status = ST_ACCEL_UNUSABLE | (ST_INITIALISED if initialised else 0)
            s[S_STATUS] = status
            return status
        _reset_tilt_from_accel(s, ax, ay, az)
        s[S_T] = t
        s[S_INIT] = 1.0
        s[S_N_USED] += 1.0
        s[S_N_RESETS] += 1.0
        s[S_WX] = gx - s[S_BX]
        s[S_WY] = gy - s[S_BY]
        s[S_WZ] = gz - s[S_BZ]
        status = ST_INITIALISED | ST_RESET
        s[S_STATUS] = status
        return status

    dt = t - s[S_T]
    if dt <= 0.0:
        s[S_N_SKIPPED] += 1.0
        status = ST_INITIALISED | ST_SKIPPED_TIME
        s[S_STATUS] = status
        return status

    # 1. gyro path: q <- q * exp(omega dt / 2)
    wx = gx - s[S_BX]
    wy = gy - s[S_BY]
    wz = gz - s[S_BZ]
    dw, dx, dy, dz = rotation_vector_to_quat(wx * dt, wy * dt, wz * dt)
    qw, qx, qy, qz = multiply(s[S_QW], s[S_QX], s[S_QY], s[S_QZ], dw, dx, dy, dz)

    status = ST_INITIALISED
    if accel_ok:
        # 2. accelerometer path: measured specific-force direction in NED ...
        ex, ey, ez = rotate_body_to_earth(qw, qx, qy, qz, ax / accel_norm, ay / accel_norm, az / accel_norm)
        # ... and the rotation onto (0, 0, -1): axis e x (0,0,-1) = (-ey, ex, 0), angle atan2(|e x d|, e . d)
        sin_err = math.sqrt(ex * ex + ey * ey)
        err = math.atan2(sin_err, -ez)
        weight = dt / (c[C_TAU] + dt)  # 1 - k, eq. (8)
        if sin_err > 1e-15:
            half = 0.5 * weight * err
            sh = math.sin(half) / sin_err
            qw, qx, qy, qz = multiply(math.cos(half), -ey * sh, ex * sh, 0.0, qw, qx, qy, qz)
        s[S_TILT_ERR] = err
        s[S_WEIGHT] = weight
        status |= ST_ACCEL_USED
    else:
        status |= ST_ACCEL_UNUSABLE

    qw, qx, qy, qz = normalize(qw, qx, qy, qz)
    s[S_QW] = qw
    s[S_QX] = qx
    s[S_QY] = qy
    s[S_QZ] = qz
    s[S_T] = t
    s[S_WX] = wx
    s[S_WY] = wy
    s[S_WZ] = wz
    s[S_N_USED] += 1.0
    s[S_STATUS] = status
    return status
