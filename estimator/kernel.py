"""The per-sample filter step, written once in plain scalar arithmetic.

Both the streaming :class:`~estimator.ComplementaryFilter` and the batch :func:`~estimator.estimate`
run :func:`step`, so they give the same numbers. The state is a flat, fixed-size vector of floats
(layout below) and the coefficients another; the code touches nothing else, allocates nothing and uses
only ``math``, so it can be compiled as it is.

:func:`step` first deals with time and bad input (the same for both filters), then runs one of two
filters on the step ``T0``:

**The plain filter** (``plain=True``; theory sec. 2 and 4, generalised to 3-D):

1. *Gyro path* (``K_HPF``): ``q <- q * exp((omega - b) T0 / 2)``, exact for a constant body rate.
2. *Accelerometer path* (``K_LPF``): rotate the measured specific-force direction into NED with the
   propagated attitude; the rotation taking it onto the plumb line ``(0, 0, -1)`` is the tilt error (its
   axis is horizontal, so heading is untouched). Rotate by the fraction ``1 - k``, ``k = tau / (tau + T0)``.
   For small angles this is eq. (8) per axis, with ``beta_A`` taken at the sample that ends the step.

**The gated filter** (the default): the same complementary pair, with the low-pass moved to where it works
(after Laidig and Seel, "VQF", Information Fusion 2023):

1. *Gyro path*: ``q_I <- q_I * exp((omega - b) T0 / 2)`` integrates into an almost-inertial frame ``I``.
2. *Aiding*: the kinematic acceleration known from airspeed (``omega x v_body + dV/dt x_body``) or from
   GPS velocity (``dv_ned/dt`` rotated into the body) is removed from the specific force, so what is left
   is gravity alone even in a sustained turn.
3. *Accelerometer path* (``K_LPF``): the specific force, rotated into ``I``, is low-passed there by a
   2nd-order Butterworth (cut-off ``sqrt(2) / tau``; a state-variable form, backward-Euler discretised, stable
   at any rate and for a ``tau`` that changes per sample). Rotating first means rotation does not smear the
   filter and zero-mean accelerations average out. The inclination quaternion ``q_A`` (``I`` -> NED) is
   rotated so that the filtered vector points along the plumb line; ``q = q_A * q_I``. The
   complement is still eq. (1): the gyro path carries everything the low-pass removes.
4. *Adaptive tau*: eq. (7) generalised from white noise to motion. The accelerometer error after the
   low-pass is about ``A T_m / (g tau)`` for a linear acceleration of RMS ``A``, the gyro error about
   ``s Omega tau`` for a rate of RMS ``Omega`` and scale error ``s``; their sum is smallest at
   ``tau = sqrt(A K / (g (Omega + Omega_0)))``, ``K = T_m / s``; bounded to ``[tau_min, tau_max]``.
5. *Gate*: during prolonged acceleration the correction is switched off and the gyro runs alone. Closed when,
   averaged over ``gate_window_s``, the correction rate exceeds what a (bounded, estimated) gyro bias could
   need, or the filtered specific force's norm differs from ``g`` (rotation cannot change that norm, only a
   non-zero-mean acceleration can). Reopens when the filtered vertical agrees with the gyro's again, or when
   the measured specific force has stayed near ``g`` for a window (the acceleration is over; the low-pass,
   which still remembers it, restarts from the current sample as at start-up); after
   ``gate_recovery_s`` closed it is forced open for ``gate_recovery_on_s`` (never gyro-only for ever, as in
   x-io Fusion).
6. *Gyro bias*: at rest (gyro and accelerometer steady over a window) the bias follows the mean gyro; in
   motion an integral of the correction rate (eq. 5: otherwise a bias ``b`` costs ``tau * b``); bounded.
"""

from __future__ import annotations

import math

from .quaternion import (
    from_euler,
    multiply,
    normalize,
    renormalize,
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
ST_GATED = Status.GATED
ST_AT_REST = Status.AT_REST
ST_RECOVERY = Status.RECOVERY
ST_AIDED_AIRSPEED = Status.AIDED_AIRSPEED
ST_AIDED_VELOCITY = Status.AIDED_VELOCITY
ST_GAP_HELD = Status.GAP_HELD
ST_TURN = Status.STEADY_TURN

SQRT2 = math.sqrt(2.0)

# ---- state layout -------------------------------------------------------------------------
S_QW, S_QX, S_QY, S_QZ = 0, 1, 2, 3  # output attitude, body FRD -> NED
S_BX, S_BY, S_BZ = 4, 5, 6  # gyro bias, rad/s
S_T = 7  # timestamp of the last accepted sample, s
S_INIT = 8  # 1.0 once initialised
S_WEIGHT = 9  # accel weight of the last step (first-order equivalent T0 / (tau + T0); 0 if unused)
S_TILT_ERR = 10  # angle between measured and predicted vertical before correction, rad (NaN if not computed)
S_STATUS = 11  # Status bits of the last step
S_N_USED = 12
S_N_SKIPPED = 13
S_N_RESETS = 14
S_J_T = 62  # duration of that integral, s
S_WX, S_WY, S_WZ = 15, 16, 17  # bias-corrected body rates of the last step, rad/s
# gated filter memory
S_IW, S_IX, S_IY, S_IZ = 18, 19, 20, 21  # q_I: gyro-integrated attitude (body -> almost-inertial frame I)
S_AW, S_AX, S_AY, S_AZ = 22, 23, 24, 25  # q_A: inclination correction, I -> NED
S_LX, S_LY, S_LZ = 26, 27, 28  # low-passed specific force in I
S_VX, S_VY, S_VZ = 29, 30, 31  # its derivative (2nd-order filter state)
S_LP_INIT = 32  # 1.0 once the low-pass holds a value
S_RGX, S_RGY, S_RGZ = 33, 34, 35  # rest detection: gyro mean
S_RAX, S_RAY, S_RAZ = 36, 37, 38  # rest detection: accelerometer mean
S_REST_T = 39  # time the rest criterion has held, s
S_PLIN = 40  # mean square linear acceleration, (m/s^2)^2
S_PGYR = 41  # mean square body rate, (rad/s)^2
S_CRX, S_CRY = 42, 43  # gate: mean correction rate (NED, horizontal), rad/s
S_NERR = 44  # gate: mean |norm of filtered specific force - g|, m/s^2
S_GATED = 45  # 1.0 while the gate is closed
S_GATED_T = 46  # time closed, s
S_FORCE_T = 47  # remaining forced-open (recovery) time, s
S_ELAPSED = 48  # time since (re-)initialisation, s
S_TAU = 49  # current tau of the low-pass, s
S_AS = 50  # last airspeed, m/s
S_AS_T = 51  # its time, s
S_AS_DOT = 52  # filtered dV/dt, m/s^2
S_AS_N = 53  # airspeed samples seen since initialisation
S_GVN, S_GVE, S_GVD = 54, 55, 56  # last GPS velocity, m/s NED
S_GV_T = 57  # its time, s
S_JX, S_JY, S_JZ = 58, 59, 60  # integral of the specific force in I since the last velocity sample, m/s
S_GV_N = 61  # velocity samples seen since initialisation (their interval integral is valid when >= 1)
S_RAWN = 63  # gate: mean |norm of the (compensated) specific force - g| over the gate window, m/s^2
S_RA0X, S_RA0Y, S_RA0Z = 64, 65, 66  # rest: accelerometer mean direction when the rest period began
S_HEAD_KNOWN = 67  # 1.0 once velocity aiding has aligned the heading
S_HWX, S_HWY, S_HWZ = 68, 69, 70  # heading window: specific force integrated in I, m/s
S_HWN, S_HWE = 71, 72  # heading window: horizontal velocity change, m/s NED
S_HW_T = 73  # heading window: duration, s
S_TDX, S_TDY, S_TDZ = 74, 75, 76  # steady-turn vertical (body frame, down)
S_STATUS_PREV_TURN = 77  # 1.0 when the previous step used the steady-turn vertical
S_TURN_T = 78  # how long the steady-turn test has held, s
N_STATE = 79

# ---- coefficient layout (derived once from FilterParams) -----------------------------------
C_TAU = 0  # plain filter: tau; gated filter: fixed tau if C_ADAPT == 0
C_MAX_GAP = 1
C_MIN_ACCEL = 2
C_PLAIN = 3
C_G = 4
C_ADAPT = 5  # 1.0: adaptive tau
C_TAU_MIN = 6
C_TAU_MAX = 7
C_ADAPT_K = 8
C_RATE_FLOOR = 9
C_STATS_WINDOW = 10
C_BIAS_LIMIT = 11
C_REST_WINDOW = 12
C_REST_GYRO = 13
C_REST_ACCEL = 14
C_REST_MIN = 15
C_BIAS_REST_TAU = 16
C_BIAS_MOTION_TAU = 17
C_GATE_ON = 18
C_GATE_WINDOW = 19
C_GATE_RATE = 20
C_GATE_NORM = 21
C_GATE_RESUME = 22
C_GATE_RECOVERY = 23
C_GATE_RECOVERY_ON = 24
C_STARTUP_TAU = 25
C_AID_TIMEOUT = 26
C_AID_TAU = 27
C_REST_SPEED = 28
C_HEADING_MIN_DV = 29
C_HEADING_TAU = 30
C_HEADING_WINDOW = 31
C_REST_TURN = 32
C_HEADING_REF_ACCEL = 33
C_HOLD_GAP = 34
C_TURN_ON = 35
C_TURN_RATE = 36
C_TURN_CONSISTENCY = 37
C_TURN_MIN_T = 38
N_COEF = 39


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _tilt_angle(sin_a: float, cos_a: float) -> float:
    """``atan2(sin_a, cos_a)`` for a unit vector's components. After each step's full correction the angle
    is small; there the series ``asin(x) = x + x^3/6 + 3 x^5/40 + 5 x^7/112 + 35 x^9/1152 + 63 x^11/2816`` is
    exact to machine precision for ``x < 0.05`` (the next term is below 3e-19) and far cheaper than ``atan2``."""
    if sin_a < 0.05 and cos_a > 0.0:
        x2 = sin_a * sin_a
        return sin_a * (1.0 + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0 + x2 * (5.0 / 112.0 + x2 * (
            35.0 / 1152.0 + x2 * (63.0 / 2816.0))))))
    return math.atan2(sin_a, cos_a)


def _reset(s, c, gx: float, gy: float, gz: float, ax: float, ay: float, az: float) -> None:
    """(Re-)initialise: tilt from the accelerometer (theory sec. 1), heading kept; filter memory cleared."""
    roll = math.atan2(-ay, -az)
    pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
    yaw = to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])[2] if s[S_INIT] > 0.5 else 0.0
    qw, qx, qy, qz = from_euler(roll, pitch, yaw)
    s[S_QW] = qw
    s[S_QX] = qx
    s[S_QY] = qy
    s[S_QZ] = qz
    s[S_IW] = qw
    s[S_IX] = qx
    s[S_IY] = qy
    s[S_IZ] = qz
    s[S_AW] = 1.0
    s[S_AX] = 0.0
    s[S_AY] = 0.0
    s[S_AZ] = 0.0
    fx, fy, fz = rotate_body_to_earth(qw, qx, qy, qz, ax, ay, az)
    s[S_LX] = fx
    s[S_LY] = fy
    s[S_LZ] = fz
    s[S_VX] = 0.0
    s[S_VY] = 0.0
    s[S_VZ] = 0.0
    s[S_LP_INIT] = 1.0
    s[S_RGX] = gx
    s[S_RGY] = gy
    s[S_RGZ] = gz
    s[S_RAX] = ax
    s[S_RAY] = ay
    s[S_RAZ] = az
    s[S_REST_T] = 0.0
    s[S_PLIN] = 0.0
    s[S_PGYR] = 0.0
    s[S_CRX] = 0.0
    s[S_CRY] = 0.0
    s[S_NERR] = 0.0
    s[S_RAWN] = 0.0
    s[S_GATED] = 0.0
    s[S_GATED_T] = 0.0
    s[S_FORCE_T] = 0.0
    s[S_ELAPSED] = 0.0
    s[S_TAU] = c[C_STARTUP_TAU] if c[C_PLAIN] < 0.5 else c[C_TAU]
    s[S_AS_N] = 0.0
    s[S_AS_DOT] = 0.0
    s[S_GV_N] = 0.0
    s[S_JX] = 0.0
    s[S_JY] = 0.0
    s[S_JZ] = 0.0
    s[S_J_T] = 0.0


def step(s, c, t: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
         airspeed: float, vn: float, ve: float, vd: float) -> int:
    """Advance state ``s`` by one sample; returns the :class:`Status` bits (also stored in ``s``).

    Aiding values are NaN when not measured at this sample (airspeed in m/s along body x, velocity in m/s NED).
    """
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

    gap = t - s[S_T]
    hold = False
    if initialised and c[C_MAX_GAP] < gap <= c[C_HOLD_GAP] and accel_ok:
        # A gap too long to integrate. If the specific force (less the airspeed's omega x v, when known) is
        # gravity alone by its norm, it gives the tilt as at start-up; if not (a turn, a pull-up), one sample
        # points to the apparent vertical and the attitude before the gap is the better guess: hold it.
        fy = ay
        fz = az
        v = airspeed
        if not math.isfinite(v) and s[S_AS_N] > 0.5 and 0.0 <= t - s[S_AS_T] <= c[C_AID_TIMEOUT] + gap:
            v = s[S_AS]
        if c[C_PLAIN] < 0.5 and math.isfinite(v):
            fy = ay - (gz - s[S_BZ]) * v
            fz = az + (gy - s[S_BY]) * v
        if abs(math.sqrt(ax * ax + fy * fy + fz * fz) - c[C_G]) < c[C_GATE_NORM]:
            ay = fy
            az = fz
        else:
            hold = True
    if hold:
        # hold the attitude and the filter memory, and go on from this sample without integrating the gap
        s[S_T] = t
        s[S_N_USED] += 1.0
        s[S_WX] = gx - s[S_BX]
        s[S_WY] = gy - s[S_BY]
        s[S_WZ] = gz - s[S_BZ]
        s[S_J_T] = 0.0  # the velocity interval in progress is broken: start it again at the next fix
        s[S_JX] = 0.0
        s[S_JY] = 0.0
        s[S_JZ] = 0.0
        s[S_GV_N] = 0.0
        s[S_HW_T] = 0.0
        s[S_HWX] = 0.0
        s[S_HWY] = 0.0
        s[S_HWZ] = 0.0
        s[S_HWN] = 0.0
        s[S_HWE] = 0.0
        _note_airspeed(s, c, t, airspeed)
        status = ST_INITIALISED | ST_GAP_HELD
        s[S_STATUS] = status
        return status
    if not initialised or gap > c[C_MAX_GAP] or gap < -c[C_MAX_GAP]:
        # First sample, a gap (not held), or time jumped back (reboot).
        if not accel_ok:
            s[S_N_SKIPPED] += 1.0
            status = ST_ACCEL_UNUSABLE | (ST_INITIALISED if initialised else 0)
            s[S_STATUS] = status
            return status
        _reset(s, c, gx, gy, gz, ax, ay, az)
        s[S_T] = t
        s[S_INIT] = 1.0
        s[S_N_USED] += 1.0
        s[S_N_RESETS] += 1.0
        s[S_WX] = gx - s[S_BX]
        s[S_WY] = gy - s[S_BY]
        s[S_WZ] = gz - s[S_BZ]
        _note_airspeed(s, c, t, airspeed)
        if math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd):
            s[S_GVN] = vn
            s[S_GVE] = ve
            s[S_GVD] = vd
            s[S_GV_T] = t
            s[S_GV_N] = 1.0
        status = ST_INITIALISED | ST_RESET
        s[S_STATUS] = status
        return status

    dt = t - s[S_T]
    if dt <= 0.0:
        s[S_N_SKIPPED] += 1.0
        status = ST_INITIALISED | ST_SKIPPED_TIME
        s[S_STATUS] = status
        return status

    if c[C_PLAIN] > 0.5:
        status = _plain_update(s, c, dt, gx, gy, gz, ax, ay, az, accel_norm, accel_ok)
    else:
        status = _gated_update(s, c, t, dt, gx, gy, gz, ax, ay, az, accel_ok, airspeed, vn, ve, vd)
    s[S_T] = t
    s[S_N_USED] += 1.0
    s[S_STATUS] = status
    return status


def _plain_update(s, c, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                  accel_norm: float, accel_ok: bool) -> int:
    """The paper's filter, eq. (8) in quaternions (see the module docstring)."""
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
    s[S_WX] = wx
    s[S_WY] = wy
    s[S_WZ] = wz
    return status


def _note_airspeed(s, c, t: float, airspeed: float) -> None:
    """Take in a new airspeed sample: hold the value, low-pass its time derivative."""
    if math.isfinite(airspeed):
        if s[S_AS_N] > 0.5 and t - s[S_AS_T] > 0.0:
            dt_a = t - s[S_AS_T]
            if dt_a <= c[C_AID_TIMEOUT]:
                k = dt_a / (c[C_AID_TAU] + dt_a)
                s[S_AS_DOT] += k * ((airspeed - s[S_AS]) / dt_a - s[S_AS_DOT])
            else:
                s[S_AS_DOT] = 0.0
        s[S_AS] = airspeed
        s[S_AS_T] = t
        s[S_AS_N] += 1.0


def _bias_at_rest(s, c, dt: float, at_rest: bool) -> None:
    """6a. At rest the bias follows the mean gyro; every estimate is bounded by ``bias_limit_rad_s``."""
    if at_rest:
        kb = dt / (c[C_BIAS_REST_TAU] + dt)
        s[S_BX] += kb * (s[S_RGX] - s[S_BX])
        s[S_BY] += kb * (s[S_RGY] - s[S_BY])
        s[S_BZ] += kb * (s[S_RGZ] - s[S_BZ])
    blim = c[C_BIAS_LIMIT]
    s[S_BX] = _clip(s[S_BX], -blim, blim)
    s[S_BY] = _clip(s[S_BY], -blim, blim)
    s[S_BZ] = _clip(s[S_BZ], -blim, blim)


def _heading_from_velocity(s, c, dt_j: float, dvn: float, dve: float) -> bool:
    """2b. Heading from velocity. Over any stretch of time the specific force integrated in NED must equal
    ``dv - g dt``; its horizontal part is a second vector besides gravity, so when the velocity has changed
    enough the heading of ``q_A`` can be measured. The intervals are summed into windows of
    ``heading_window_s``: the same physics holds over the window, and its velocity change stands far above the
    GPS noise (one 5 Hz interval does not). The first window with a horizontal change above
    ``heading_min_dv_m_s`` aligns the heading outright (the gyro's yaw starts at 0 whatever the vehicle's
    heading); later ones correct it with time constant ``heading_aiding_tau_s``. Without this, the heading
    error rotates the subtracted acceleration and leaves a tilt error of about ``(a / g) * heading error``."""
    if c[C_HEADING_MIN_DV] <= 0.0:  # switched off: the gyro's heading is taken as it is
        s[S_HEAD_KNOWN] = 1.0
        return
    s[S_HWX] += s[S_JX]
    s[S_HWY] += s[S_JY]
    s[S_HWZ] += s[S_JZ]
    s[S_HWN] += dvn
    s[S_HWE] += dve
    s[S_HW_T] += dt_j
    limit = c[C_HEADING_MIN_DV]
    skip = s[S_HEAD_KNOWN] < 0.5 and s[S_HWN] * s[S_HWN] + s[S_HWE] * s[S_HWE] > limit * limit / 9.0
    if s[S_HW_T] < c[C_HEADING_WINDOW]:
        return skip
    mx, my, _mz = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[S_HWX], s[S_HWY], s[S_HWZ])
    ex = s[S_HWN]
    ey = s[S_HWE]
    window = s[S_HW_T]
    s[S_HWX] = 0.0
    s[S_HWY] = 0.0
    s[S_HWZ] = 0.0
    s[S_HWN] = 0.0
    s[S_HWE] = 0.0
    s[S_HW_T] = 0.0
    if ex * ex + ey * ey < limit * limit or mx * mx + my * my < limit * limit:
        return skip
    # rotation about NED z (down) taking m_h onto e_h
    dpsi = math.atan2(mx * ey - my * ex, mx * ex + my * ey)
    if s[S_HEAD_KNOWN] > 0.5:
        # the measurement's noise falls with the acceleration (information ~ a_h^2): the time constant is
        # heading_aiding_tau_s at heading_aiding_ref_accel_m_s2 and scales with (a_ref / a_h)^2
        a_h2 = (ex * ex + ey * ey) / (window * window)
        tau_h = c[C_HEADING_TAU] * c[C_HEADING_REF_ACCEL] * c[C_HEADING_REF_ACCEL] / a_h2
        dpsi *= window / (tau_h + window)
    s[S_HEAD_KNOWN] = 1.0
    half = 0.5 * dpsi
    aw, axq, ayq, azq = renormalize(*multiply(math.cos(half), 0.0, 0.0, math.sin(half),
                                              s[S_AW], s[S_AX], s[S_AY], s[S_AZ]))
    s[S_AW] = aw
    s[S_AX] = axq
    s[S_AY] = ayq
    s[S_AZ] = azq
    return False


def _steady_turn_vertical(s, c, g: float, gx: float, gy: float, gz: float, dt: float) -> bool:
    """2c. Unaided, a steady coordinated level turn is the one acceleration the gyro can see through. The
    aircraft turns about the vertical, so the mean body rate points along the vertical, and the accelerometer,
    which reads only lift, is tilted from it by the bank: ``|f| = g / cos(phi)``. When the mean rate is steady
    and large enough (``turn_min_rate_rad_s``) and those two agree (the angle between the rate axis and the
    mean specific force has the cosine ``g / |f|`` within ``turn_consistency``), the rate axis is the vertical;
    it is stored in ``S_TD*`` (body frame, pointing down) and returns True. Rolls, pull-ups, spins on the
    ground and turbulence fail the test (the angle and the norm disagree, or the rate is not steady)."""
    wx = s[S_RGX] - s[S_BX]
    wy = s[S_RGY] - s[S_BY]
    wz = s[S_RGZ] - s[S_BZ]
    w2 = wx * wx + wy * wy + wz * wz
    if w2 < c[C_TURN_RATE] * c[C_TURN_RATE]:
        s[S_TURN_T] = 0.0
        return False
    dgx = gx - s[S_RGX]
    dgy = gy - s[S_RGY]
    dgz = gz - s[S_RGZ]
    if dgx * dgx + dgy * dgy + dgz * dgz > 0.04 * w2:  # not steady: the rate moves by more than 20 % of itself
        s[S_TURN_T] = 0.0
        return False
    ax = s[S_RAX]
    ay = s[S_RAY]
    az = s[S_RAZ]
    a = math.sqrt(ax * ax + ay * ay + az * az)
    if a < g * (1.0 + c[C_TURN_CONSISTENCY]):  # about wings level: the accelerometer is right as it is
        s[S_TURN_T] = 0.0
        return False
    w = math.sqrt(w2)
    cos_axis = -(wx * ax + wy * ay + wz * az) / (w * a)  # cosine between the rate axis and the "down" of f
    sign = 1.0
    if cos_axis < 0.0:  # a left turn: the rate points up
        sign = -1.0
        cos_axis = -cos_axis
    if abs(cos_axis - g / a) > c[C_TURN_CONSISTENCY]:
        s[S_TURN_T] = 0.0
        return False
    s[S_TURN_T] += dt
    if s[S_TURN_T] < c[C_TURN_MIN_T]:  # a turn is steady for a while: a hand or a gust is not
        return False
    s[S_TDX] = sign * wx / w
    s[S_TDY] = sign * wy / w
    s[S_TDZ] = sign * wz / w
    return True


def _gated_update(s, c, t: float, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                  accel_ok: bool, airspeed: float, vn: float, ve: float, vd: float) -> int:
    """The default filter (see the module docstring, steps 1-6)."""
    g = c[C_G]
    blim = c[C_BIAS_LIMIT]
    status = ST_INITIALISED
    s[S_ELAPSED] += dt
    dt_sample = dt

    # rest detection: gyro and accelerometer steady around their means over rest_window_s
    kr = dt / (c[C_REST_WINDOW] + dt)
    s[S_RGX] += kr * (gx - s[S_RGX])
    s[S_RGY] += kr * (gy - s[S_RGY])
    s[S_RGZ] += kr * (gz - s[S_RGZ])
    dgx = gx - s[S_RGX]
    dgy = gy - s[S_RGY]
    dgz = gz - s[S_RGZ]
    still = (dgx * dgx + dgy * dgy + dgz * dgz) < c[C_REST_GYRO] * c[C_REST_GYRO]
    still = still and abs(s[S_RGX]) < blim and abs(s[S_RGY]) < blim and abs(s[S_RGZ]) < blim
    if accel_ok:
        s[S_RAX] += kr * (ax - s[S_RAX])
        s[S_RAY] += kr * (ay - s[S_RAY])
        s[S_RAZ] += kr * (az - s[S_RAZ])
        dax = ax - s[S_RAX]
        day = ay - s[S_RAY]
        daz = az - s[S_RAZ]
        still = still and (dax * dax + day * day + daz * daz) < c[C_REST_ACCEL] * c[C_REST_ACCEL]
        # a steady coordinated turn is steady too: at rest the mean specific force is gravity alone
        mean_norm = math.sqrt(s[S_RAX] * s[S_RAX] + s[S_RAY] * s[S_RAY] + s[S_RAZ] * s[S_RAZ])
        still = still and abs(mean_norm - g) < c[C_REST_ACCEL]
    else:
        still = False
    # and a vehicle that aiding shows moving is not at rest (a shallow turn keeps |f| near g)
    if s[S_AS_N] > 0.5 and t - s[S_AS_T] <= c[C_AID_TIMEOUT] and abs(s[S_AS]) > c[C_REST_SPEED]:
        still = False
    if s[S_GV_N] > 0.5 and t - s[S_GV_T] <= c[C_AID_TIMEOUT] and (
            s[S_GVN] * s[S_GVN] + s[S_GVE] * s[S_GVE] + s[S_GVD] * s[S_GVD]) > c[C_REST_SPEED] * c[C_REST_SPEED]:
        still = False
    # and the vertical must not turn while the gyro mean is learnt: a slow, smooth rotation (a vehicle settling
    # on its gear, a hand tilting a board) passes the steadiness tests, but it turns the accelerometer mean too
    if still:
        if s[S_REST_T] <= 0.0:
            s[S_RA0X] = s[S_RAX]
            s[S_RA0Y] = s[S_RAY]
            s[S_RA0Z] = s[S_RAZ]
        else:
            cx = s[S_RAY] * s[S_RA0Z] - s[S_RAZ] * s[S_RA0Y]
            cy = s[S_RAZ] * s[S_RA0X] - s[S_RAX] * s[S_RA0Z]
            cz = s[S_RAX] * s[S_RA0Y] - s[S_RAY] * s[S_RA0X]
            dot = s[S_RAX] * s[S_RA0X] + s[S_RAY] * s[S_RA0Y] + s[S_RAZ] * s[S_RA0Z]
            if math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), dot) > c[C_REST_TURN]:
                s[S_RA0X] = s[S_RAX]
                s[S_RA0Y] = s[S_RAY]
                s[S_RA0Z] = s[S_RAZ]
                s[S_REST_T] = 0.0
    s[S_REST_T] = s[S_REST_T] + dt if still else 0.0
    at_rest = s[S_REST_T] >= c[C_REST_MIN]
    if at_rest:
        status |= ST_AT_REST

    # 1. gyro path into the almost-inertial frame I
    wx = gx - s[S_BX]
    wy = gy - s[S_BY]
    wz = gz - s[S_BZ]
    dw, dx, dy, dz = rotation_vector_to_quat(wx * dt, wy * dt, wz * dt)
    iw, ix, iy, iz = renormalize(*multiply(s[S_IW], s[S_IX], s[S_IY], s[S_IZ], dw, dx, dy, dz))
    s[S_IW] = iw
    s[S_IX] = ix
    s[S_IY] = iy
    s[S_IZ] = iz
    s[S_WX] = wx
    s[S_WY] = wy
    s[S_WZ] = wz
    qw, qx, qy, qz = multiply(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], iw, ix, iy, iz)

    # 2. aiding: remove the known kinematic acceleration from the specific force
    _note_airspeed(s, c, t, airspeed)
    new_fix = math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd)
    velocity_aided = s[S_GV_N] > 0.5 and t - s[S_GV_T] <= c[C_AID_TIMEOUT]
    fx, fy, fz = ax, ay, az
    dt_lp = dt  # the step of the low-pass (and of everything after it)
    skip_interval = False
    if velocity_aided:
        # Velocity (GPS) aiding without differentiation: between two velocity samples the specific force
        # integrated in I equals q_A^-1 (dv) plus the gravity part; so the gravity part over the interval is
        # known exactly, and the low-pass takes one step per velocity sample with that interval's mean.
        if accel_ok:
            jx, jy, jz = rotate_body_to_earth(iw, ix, iy, iz, ax, ay, az)
            s[S_JX] += jx * dt
            s[S_JY] += jy * dt
            s[S_JZ] += jz * dt
            s[S_J_T] += dt
        if not new_fix or s[S_J_T] <= 0.0:
            s[S_QW], s[S_QX], s[S_QY], s[S_QZ] = normalize(qw, qx, qy, qz)
            _bias_at_rest(s, c, dt, at_rest)
            return status | ST_AIDED_VELOCITY
        dt_lp = s[S_J_T]
        skip_interval = _heading_from_velocity(s, c, dt_lp, vn - s[S_GVN], ve - s[S_GVE])
        dvn = vn - s[S_GVN]
        dve = ve - s[S_GVE]
        if s[S_HEAD_KNOWN] < 0.5:
            # Heading not known yet: the horizontal velocity change cannot be placed in our frame, so only the
            # vertical part is compensated (a sustained horizontal acceleration keeps the interval out, above)
            dvn = 0.0
            dve = 0.0
        dvx, dvy, dvz = rotate_body_to_earth(s[S_AW], -s[S_AX], -s[S_AY], -s[S_AZ], dvn, dve, vd - s[S_GVD])
        lx = (s[S_JX] - dvx) / dt_lp
        ly = (s[S_JY] - dvy) / dt_lp
        lz = (s[S_JZ] - dvz) / dt_lp
        status |= ST_AIDED_VELOCITY
    else:
        if s[S_AS_N] > 0.5 and t - s[S_AS_T] <= c[C_AID_TIMEOUT]:
            v = s[S_AS]
            # a_body = dV/dt x + omega x (V, 0, 0) = (dV/dt, r V, -q V)
            fx -= s[S_AS_DOT]
            fy -= wz * v
            fz += wy * v
            status |= ST_AIDED_AIRSPEED
        elif c[C_TURN_ON] > 0.5 and accel_ok and _steady_turn_vertical(s, c, g, gx, gy, gz, dt_sample):
            # unaided, in a steady level turn: the vertical is the rotation axis (see _steady_turn_vertical)
            fx = s[S_TDX] * -g
            fy = s[S_TDY] * -g
            fz = s[S_TDZ] * -g
            status |= ST_TURN
            s[S_STATUS_PREV_TURN] = 1.0
        else:
            s[S_STATUS_PREV_TURN] = 0.0
        lx, ly, lz = rotate_body_to_earth(iw, ix, iy, iz, fx, fy, fz)
    if new_fix:
        s[S_GVN] = vn
        s[S_GVE] = ve
        s[S_GVD] = vd
        s[S_GV_T] = t
        s[S_GV_N] += 1.0
        s[S_JX] = 0.0
        s[S_JY] = 0.0
        s[S_JZ] = 0.0
        s[S_J_T] = 0.0
    if skip_interval:
        s[S_QW], s[S_QX], s[S_QY], s[S_QZ] = normalize(qw, qx, qy, qz)
        _bias_at_rest(s, c, dt_sample, at_rest)
        return status

    f_norm = math.sqrt(lx * lx + ly * ly + lz * lz)
    if accel_ok:  # the gate's mean |norm - g| of the compensated specific force, over this step (or interval)
        kq = dt_lp / (c[C_GATE_WINDOW] + dt_lp)
        s[S_RAWN] += kq * (abs(f_norm - g) - s[S_RAWN])
    if not ((accel_ok or velocity_aided) and f_norm > c[C_MIN_ACCEL]):
        s[S_QW], s[S_QX], s[S_QY], s[S_QZ] = normalize(qw, qx, qy, qz)
        _bias_at_rest(s, c, dt, at_rest)
        return status | ST_ACCEL_UNUSABLE

    # instantaneous disagreement between measured and predicted vertical (diagnostic)
    ex, ey, ez = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], lx, ly, lz)
    s[S_TILT_ERR] = _tilt_angle(math.sqrt(ex * ex + ey * ey) / f_norm, -ez / f_norm)

    # 4. adaptive tau from the RMS linear acceleration and body rate over stats_window_s
    kd = dt_lp / (c[C_STATS_WINDOW] + dt_lp)
    ezg = ez + g
    s[S_PLIN] += kd * (ex * ex + ey * ey + ezg * ezg - s[S_PLIN])
    s[S_PGYR] += kd * (wx * wx + wy * wy + wz * wz - s[S_PGYR])
    tau = c[C_TAU]
    if c[C_ADAPT] > 0.5:
        tau = math.sqrt(math.sqrt(s[S_PLIN]) * c[C_ADAPT_K] / (g * (math.sqrt(s[S_PGYR]) + c[C_RATE_FLOOR])))
        tau = _clip(tau, c[C_TAU_MIN], c[C_TAU_MAX])
    tau = min(tau, c[C_STARTUP_TAU] + s[S_ELAPSED])  # fast convergence at start-up
    s[S_TAU] = tau

    # 3. low-pass of the specific force in I: 2nd-order Butterworth, state-variable form, backward Euler
    if s[S_LP_INIT] < 0.5:  # a state set by hand: prime the low-pass with this sample
        s[S_LX] = lx
        s[S_LY] = ly
        s[S_LZ] = lz
        s[S_VX] = 0.0
        s[S_VY] = 0.0
        s[S_VZ] = 0.0
        s[S_LP_INIT] = 1.0
    dt = dt_lp
    om = SQRT2 / tau
    den = 1.0 + SQRT2 * om * dt + om * om * dt * dt
    k2 = dt * om * om
    s[S_VX] = (s[S_VX] + k2 * (lx - s[S_LX])) / den
    s[S_VY] = (s[S_VY] + k2 * (ly - s[S_LY])) / den
    s[S_VZ] = (s[S_VZ] + k2 * (lz - s[S_LZ])) / den
    s[S_LX] += dt * s[S_VX]
    s[S_LY] += dt * s[S_VY]
    s[S_LZ] += dt * s[S_VZ]

    # the filtered vector in NED through q_A, and the rotation taking it onto (0, 0, -1)
    ux, uy, uz = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[S_LX], s[S_LY], s[S_LZ])
    un = math.sqrt(ux * ux + uy * uy + uz * uz)
    if un < 1e-9:
        s[S_QW], s[S_QX], s[S_QY], s[S_QZ] = normalize(qw, qx, qy, qz)
        _bias_at_rest(s, c, dt, at_rest)
        return status | ST_ACCEL_UNUSABLE
    ux /= un
    uy /= un
    uz /= un
    sxy = math.sqrt(ux * ux + uy * uy)
    phi = _tilt_angle(sxy, -uz)
    # correction rate vector (NED, horizontal): axis (-uy, ux, 0) / sxy, angle phi per step
    if sxy > 1e-12:
        crx = -phi * uy / sxy / dt
        cry = phi * ux / sxy / dt
    else:
        crx = 0.0
        cry = 0.0

    # 5. gate: prolonged acceleration -> gyro only; with a recovery rule
    kg = dt / (c[C_GATE_WINDOW] + dt)
    s[S_NERR] += kg * (abs(un - g) - s[S_NERR])
    gated = s[S_GATED] > 0.5
    if c[C_GATE_ON] > 0.5 and s[S_ELAPSED] > 3.0 * c[C_GATE_WINDOW]:
        if s[S_FORCE_T] > 0.0:
            s[S_FORCE_T] -= dt
            gated = False
            status |= ST_RECOVERY
        elif not gated:
            s[S_CRX] += kg * (crx - s[S_CRX])
            s[S_CRY] += kg * (cry - s[S_CRY])
            if (math.sqrt(s[S_CRX] * s[S_CRX] + s[S_CRY] * s[S_CRY]) > c[C_GATE_RATE]
                    or s[S_NERR] > c[C_GATE_NORM]):
                gated = True
                s[S_GATED_T] = 0.0
        else:
            s[S_GATED_T] += dt
            if phi < c[C_GATE_RESUME] and s[S_NERR] < 0.5 * c[C_GATE_NORM]:
                gated = False  # the filtered vertical agrees with the gyro's again
            elif s[S_RAWN] < 0.25 * c[C_GATE_NORM] and s[S_GATED_T] > c[C_GATE_WINDOW]:
                # The measured specific force has been steady at g for a window: the acceleration is over,
                # but the low-pass still remembers it. Restart the accelerometer path as at start-up: prime
                # the low-pass with this sample and let tau ramp up again from startup_tau_s.
                gated = False
                s[S_LX] = lx
                s[S_LY] = ly
                s[S_LZ] = lz
                s[S_VX] = 0.0
                s[S_VY] = 0.0
                s[S_VZ] = 0.0
                s[S_ELAPSED] = 0.0
                s[S_PLIN] = 0.0
                s[S_NERR] = 0.0
                ux, uy, uz = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], lx, ly, lz)
                un = math.sqrt(ux * ux + uy * uy + uz * uz)
                ux /= un
                uy /= un
                uz /= un
                sxy = math.sqrt(ux * ux + uy * uy)
                phi = _tilt_angle(sxy, -uz)
            elif s[S_GATED_T] > c[C_GATE_RECOVERY]:
                s[S_FORCE_T] = c[C_GATE_RECOVERY_ON]
                gated = False
                status |= ST_RECOVERY
            if not gated:
                s[S_CRX] = 0.0
                s[S_CRY] = 0.0
                s[S_GATED_T] = 0.0
    else:
        s[S_CRX] += kg * (crx - s[S_CRX])
        s[S_CRY] += kg * (cry - s[S_CRY])
        gated = False
    s[S_GATED] = 1.0 if gated else 0.0

    if gated:
        status |= ST_GATED
    else:
        status |= ST_ACCEL_USED
        s[S_WEIGHT] = dt / (tau + dt)
        if sxy > 1e-12:
            # the rotation by phi about (-uy, ux, 0) / sxy: with sxy = sin(phi) and -uz = cos(phi) its half-angle
            # terms are cos(phi/2) = sqrt((1 + cos(phi)) / 2) and sin(phi/2) / sin(phi) = 1 / (2 cos(phi/2))
            ch = math.sqrt(0.5 * (1.0 - uz))
            if ch > 0.1:
                sh = 0.5 / ch
            else:  # near a half turn: the direct form is the accurate one
                ch = math.cos(0.5 * phi)
                sh = math.sin(0.5 * phi) / sxy
            aw, axq, ayq, azq = renormalize(*multiply(ch, -uy * sh, ux * sh, 0.0,
                                                    s[S_AW], s[S_AX], s[S_AY], s[S_AZ]))
            s[S_AW] = aw
            s[S_AX] = axq
            s[S_AY] = ayq
            s[S_AZ] = azq
            # 6b. bias in motion: integral of the correction rate, expressed in the body frame
            if not at_rest and c[C_BIAS_MOTION_TAU] > 0.0:
                rbx, rby, rbz = rotate_body_to_earth(qw, -qx, -qy, -qz, crx, cry, 0.0)
                kb = dt / (c[C_BIAS_MOTION_TAU] + dt)
                s[S_BX] -= kb * rbx
                s[S_BY] -= kb * rby
                s[S_BZ] -= kb * rbz
    _bias_at_rest(s, c, dt_sample, at_rest)

    qw, qx, qy, qz = renormalize(*multiply(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], iw, ix, iy, iz))
    s[S_QW] = qw
    s[S_QX] = qx
    s[S_QY] = qy
    s[S_QZ] = qz
    return status


def record(s, i: int, q_out, rates_out, bias_out, diag_out) -> None:
    """Row ``i`` of the batch outputs from the state after a step: attitude, body rates, bias and the
    diagnostics (status bits, accel weight, tilt error, tau). One function for both batch paths."""
    q_out[i, 0] = s[S_QW]
    q_out[i, 1] = s[S_QX]
    q_out[i, 2] = s[S_QY]
    q_out[i, 3] = s[S_QZ]
    rates_out[i, 0] = s[S_WX]
    rates_out[i, 1] = s[S_WY]
    rates_out[i, 2] = s[S_WZ]
    bias_out[i, 0] = s[S_BX]
    bias_out[i, 1] = s[S_BY]
    bias_out[i, 2] = s[S_BZ]
    diag_out[i, 0] = s[S_STATUS]
    diag_out[i, 1] = s[S_WEIGHT]
    diag_out[i, 2] = s[S_TILT_ERR]
    diag_out[i, 3] = s[S_TAU]
