"""The velocity-aided observer: an error-state Kalman filter on attitude, NED velocity, gyro bias, the GNSS
latency, the accelerometer bias and the gyro scale factors, run beside the gated filter whenever GNSS velocity
arrives (theory sec. 6).

Why a second filter: with GNSS velocity, gravity in NED is known as ``dv/dt - f_ned``; fused as a velocity
measurement it makes the whole attitude observable (heading too, whenever the horizontal acceleration is not
zero) and the gyro bias an integral state, without any acceleration gate: the "acceleration" is measured,
not rejected. The gains follow from the noise (the covariance), not from time constants fitted on a trial.

Error state (16): ``dtheta`` (rad, NED, the attitude error on the left: ``R_true = (I + [dtheta x]) R``),
``dv`` (m/s, NED), ``db`` (rad/s, body FRD gyro bias), ``dL`` (s, GNSS latency), ``dba`` (m/s^2, body FRD
accelerometer bias), ``dk`` (the gyro's scale-factor errors, per axis; the rate is read as
``omega_i = (gyro_i - bias_i) / (1 + k_i)``). Continuous model (eq. 10):

* ``dtheta' = -R (db + diag(omega) dk) + w_g`` (gyro noise),
* ``dv' = -[(R f) x] dtheta - R dba + w_a`` (accelerometer noise; grows with ``imu_scale_error * (|f| - g)``:
  the scale error on the 1 g at rest is a constant offset, which no velocity can tell from tilt, not a noise),
* ``db' = w_b`` (bias random walk), ``dL' = 0``, ``dba' = w_ba`` (bias random walk), ``dk' = 0``.

Over the rotating Earth (``latitude_deg`` given; theory sec. 9, eq. 15) the propagation takes the NED frame's rate
``Omega + omega_en`` out of the gyro and adds the Coriolis and transport acceleration ``-(2 Omega + omega_en) x v``
to the velocity; the error model keeps the form above (the terms the Earth adds to it are below 1e-5 of those
kept). Without a latitude both are skipped: a flat, non-rotating Earth.

Why the accelerometer bias is a state (theory sec. 6): held at one attitude, a horizontal bias ``b``
and a tilt error ``b / g`` give the same velocities, so an observer without it leaves ``b / g`` in its tilt
(0.2-0.5 deg for a calibrated consumer MEMS part). Once the attitude changes (a turn, a roll reversal) the bias
turns with the body and the tilt error does not, and the fixes tell them apart; in level flight it keeps
its prior and the covariance says the tilt is not better than the bias. The estimate is kept when the
observer stops for lack of fixes and restarts (it is the sensor's, not the alignment's), and dropped when the
observer stops on rejected fixes (an inconsistent state).

Why the gyro scale factors are states: a scale error ``k`` is a rate error ``k omega`` that lasts as long as the
rate does. Treated as noise (as before), it let the attitude follow but not the bias, so a steady 60-deg turn
kept a rate error of 0.1-0.2 deg/s that the bias state, believing itself known to a few hundredths, learnt over
tens of seconds, with 0.5-0.7 deg of tilt error in the meantime. As states, the rate error is known to come
with the rate: each turn entry and roll reversal is a measurement of ``k``. The prior is ``gyro_scale_sigma``
(``imu_scale_error / sqrt(3)`` per axis with a raw receiver's velocity, none with the autopilot's own), kept and
dropped like the accelerometer bias's. The misalignments (the off-diagonal terms) are not states: with an
accelerometer bias beside them, S-turns do not tell them apart (a synthetic flight with a calibrated gyro went
from 0.06 to 0.21 deg of tilt error with them), while the three scale factors cost nothing there (0.06).

The covariance is propagated every ``O_COV_STEP_S`` (not per sample: the transition over the step is built
from the integrals of ``R dt`` and ``R f dt``, exact to first order, so the cost does not grow with the IMU
rate; the scale factors' block from ``int R[k, i] omega_i dt``). A fix ``z`` stamped ``t`` measures the
velocity at ``t - L``: the predicted value is read from a ring buffer of the velocity increments,
``v(t - L) = v(t) - (C(t) - C(t - L))``; the measurement model is
``z = v(t - L) + dv + [dV_f x] dtheta - a(t - L) dL`` with ``dV_f`` the specific force integrated since
``t - L`` and ``a`` the acceleration then (the latency error shifts the fix along the acceleration). So a
late fix is compared with the velocity it measured, and the latency itself is estimated (observable while
the acceleration changes; it stays at its prior in steady flight, where it does not matter).

A fix whose normalised innovation exceeds ``gnss_innovation_gate`` sigmas is rejected (a glitch); when no
fix has been accepted for ``aiding_timeout_s`` while fixes arrive, the observer is inconsistent with the
data (a wrong alignment) and stops: the gated filter then re-aligns the heading and the observer restarts
from it. That is its one recovery rule.

Everything here is scalar arithmetic on the flat state vector ``s`` from offset ``b`` (the observer's
block in :data:`gyrovert.estimator.kernel.STATE_LAYOUT`), so the numba path compiles the same text.
"""

from __future__ import annotations

import math

from .quaternion import multiply, renormalize, rotate_body_to_earth, rotation_vector_to_quat

N_ERR = 16
"""Error-state size: dtheta (3), dv (3), db (3), dL (1), dba (3), dk (3)."""
N_S = 13
"""Index of the gyro scale-factor errors ``dk`` (x, y, z)."""
O_ACTIVE = 0
O_QW = 1  # attitude body FRD -> NED (4)
O_VN = 5  # velocity NED (3), m/s
O_BX = 8  # gyro bias (3), rad/s
O_L = 11  # GNSS latency estimate, s
O_CN = 12  # cumulative velocity increment integral of (R f + g) dt (3), m/s
O_IT = 15  # covariance step accumulators: time, int R dt (9), int R f dt (3), int (|f| - g)^2 dt,
O_IR = 16
O_IF = 25
O_F2 = 28
O_IRW = 29  # int R[k, i] omega_i dt (9, index 3 k + i): the scale factors' block of the transition
O_ACC_END = O_IRW + 9
O_LAST_OK_T = 38  # time of the last accepted fix
O_NIS = 39  # normalised innovation squared of the last fix
O_N_FIX = 40  # fixes accepted since the start
O_N_REJ = 41  # fixes rejected since the start
O_RB_HEAD = 42  # ring buffer: index of the newest entry, entries held, time of the newest
O_RB_COUNT = 43
O_RB_T = 44
O_PW = 45  # the previous sample's body rate (3, rad/s) and specific force (3, m/s^2); the sample period (s)
O_PF = 48
O_PDT = 51
O_BA = 52  # accelerometer bias (3), m/s^2, body FRD; kept across a restart
O_SG = 55  # gyro scale-factor errors (3, fraction): measured rate_i = (1 + k_i) omega_i + bias_i; kept likewise
O_RK = 58  # GNSS velocity noise: the variance scale on gnss_vel_sigma_m_s^2 the innovations show (>= 1); kept
O_NISM = 59  # mean normalised innovation squared over the last NIS_FIXES fixes (3 when consistent); kept
O_LW = 60  # the body rate's exponential mean over GAP_SLOPE_TAU_S (3, rad/s): its slope before an IMU gap
O_P = 63  # covariance (16 x 16, row-major); left as it was when the observer stops (the sensor errors' variances
# carry over to the next start; zero: never estimated, the prior)
O_A = O_P + N_ERR * N_ERR  # scratch: Phi P (16 x 16), then P H^T (16 x 3) and the gain (16 x 3)
O_E = O_A + N_ERR * N_ERR  # scratch: the transition's blocks E_tb, E_vt, E_vb, E_tk, E_vk (3 x 3 each)
O_H = O_E + 45  # scratch: H's dtheta block (3 x 3) and its dL column (3)
O_RB = O_H + 12  # ring buffer: RB_N entries of (t, Cn, Ce, Cd)
RB_N = 48
ACC_HALF_WINDOW_S = 0.05
"""Half the window (s) over which the acceleration at a fix's time of validity is taken from the buffer."""
OBS_SIZE = O_RB + 4 * RB_N
NIS_FIXES = 20.0
"""Fixes over which the innovations' consistency is averaged (2-4 s at 5-10 Hz), and the time constant, in fixes,
with which the GNSS noise scale follows it."""
NOISE_SCALE_MAX = 4.0
"""The most the innovations may scale the declared GNSS velocity variance: a receiver up to twice as noisy as
``gnss_vel_sigma_m_s`` says. Beyond that the innovations are not the receiver's noise but the model's (the
2.9-Hz IMU of a telemetry log: unbounded, the scale fed on itself there, 3.80 -> 12.99 deg against the
autopilot; bounded at 4, 3.84), and a larger variance would only take the fixes' weight away."""
O_COV_STEP_S = 0.02
"""Covariance propagation step (s): short against the attitude dynamics, long against the IMU period."""
GAP_SLOPE_TAU_S = 0.02
"""Time constant (s) of the rate's exponential mean whose lag gives the rate's slope before an IMU gap,
``(omega - mean) / tau``: short against the manoeuvres' changes of rate (a quarter of a 2.5-Hz pitch oscillation is
0.1 s), long enough to average the gyro's noise (8 samples at 400 Hz: 14 deg/s^2 of slope noise for a BMI088,
0.2 deg of attitude sigma across a 0.3-s gap)."""
O_START_TILT_SIGMA_RAD = math.radians(2.0)
"""Roll and pitch uncertainty at the start (1 sigma): the gated filter's aided tilt is within a few degrees."""
O_START_YAW_SIGMA_RAD = math.radians(20.0)
"""Heading uncertainty at the start: a TRIAD alignment from two velocity windows, before any filtering."""
O_CORRELATION_S = 1.0
"""Correlation time (s) given to the scale-factor and misalignment errors when they are treated as noise."""


def obs_active(s, b: int) -> bool:
    return s[b + O_ACTIVE] > 0.5


def obs_stop(s, b: int) -> None:
    """Stop; the covariance stays, so the accelerometer bias's variances are there for the next start."""
    s[b + O_ACTIVE] = 0.0


def _forget_sensor_errors(s, b: int) -> None:
    """Back to the priors: zero accelerometer bias and gyro scale factors, and zero variances (the next
    start takes ``accel_bias_sigma_m_s2`` and ``gyro_scale_sigma``)."""
    for i in range(3):
        s[b + O_BA + i] = 0.0
        s[b + O_P + (10 + i) * (N_ERR + 1)] = 0.0
        s[b + O_SG + i] = 0.0
        s[b + O_P + (N_S + i) * (N_ERR + 1)] = 0.0


def _diagonal3(s, b: int, first: int):
    """The variances of the three error states from index ``first``."""
    d = b + O_P
    return (s[d + first * (N_ERR + 1)], s[d + (first + 1) * (N_ERR + 1)], s[d + (first + 2) * (N_ERR + 1)])


def _carry_sensor_error(s, b: int, first: int, slot: int, kept, sigma: float) -> None:
    """A sensor error's three states at a start: the estimate at ``slot`` goes on, known as well as when the
    observer stopped (``kept``, the variances then; never worse than the prior ``sigma``, which a first start
    takes); a prior of 0 keeps the state out (estimate 0)."""
    prior = sigma * sigma
    for i in range(3):
        s[b + O_P + (first + i) * (N_ERR + 1)] = min(kept[i], prior) if kept[i] > 0.0 else prior
        if prior <= 0.0:
            s[b + slot + i] = 0.0


def obs_start(s, b: int, c, t: float, qw: float, qx: float, qy: float, qz: float, bx: float, by: float,
              bz: float, vn: float, ve: float, vd: float, tilt_sigma_rad: float, latency_s: float, an: float,
              ae: float, ad: float, bias_sigma_rad_s: float) -> None:
    """Start from the given attitude and bias, a latency of ``latency_s`` (the prior: half
    ``gnss_max_latency_s``, sigma the same) and the fix's velocity carried forward by that latency with the
    acceleration ``a`` (NED, m/s^2; the fix measured ``latency_s`` ago), roll and pitch known to
    ``tilt_sigma_rad``, the gyro bias to ``bias_sigma_rad_s`` (per axis); the velocity's sigma is the fix's
    noise plus ``|a|`` times the latency's sigma. The accelerometer bias and the gyro scale factors go on
    from where they were (:func:`_carry_sensor_error`; the priors ``accel_bias_sigma_m_s2`` and
    ``gyro_scale_sigma`` at the first start)."""
    var_ba = _diagonal3(s, b, 10)
    var_sg = _diagonal3(s, b, N_S)
    s[b + O_L] = latency_s
    s[b + O_ACTIVE] = 1.0
    s[b + O_QW] = qw
    s[b + O_QW + 1] = qx
    s[b + O_QW + 2] = qy
    s[b + O_QW + 3] = qz
    s[b + O_VN] = vn + an * latency_s
    s[b + O_VN + 1] = ve + ae * latency_s
    s[b + O_VN + 2] = vd + ad * latency_s
    s[b + O_BX] = bx
    s[b + O_BX + 1] = by
    s[b + O_BX + 2] = bz
    for i in range(O_CN, O_BA):
        s[b + i] = 0.0
    s[b + O_LAST_OK_T] = t
    s[b + O_RB_T] = -math.inf
    s[b + O_PW] = math.nan  # no previous sample yet
    for i in range(N_ERR * N_ERR):
        s[b + O_P + i] = 0.0
    d = b + O_P
    for i in range(3):
        s[d + i * (N_ERR + 1)] = tilt_sigma_rad * tilt_sigma_rad
        s[d + (3 + i) * (N_ERR + 1)] = (c.gnss_vel_sigma_m_s ** 2 * obs_noise_scale(s, b)
                                        + (an * an + ae * ae + ad * ad) * (0.5 * c.gnss_max_latency_s) ** 2)
        s[d + (6 + i) * (N_ERR + 1)] = bias_sigma_rad_s * bias_sigma_rad_s
    _carry_sensor_error(s, b, 10, O_BA, var_ba, c.accel_bias_sigma_m_s2)
    _carry_sensor_error(s, b, N_S, O_SG, var_sg, c.gyro_scale_sigma)
    s[d + 2 * (N_ERR + 1)] = O_START_YAW_SIGMA_RAD * O_START_YAW_SIGMA_RAD
    s[d + 9 * (N_ERR + 1)] = (0.5 * c.gnss_max_latency_s) ** 2


def is_imu_gap(pdt: float, dt: float) -> bool:
    """A step longer than 1.5 tracked sample periods ``pdt`` (0: none tracked yet) is an IMU gap: samples were lost."""
    return pdt > 0.0 and dt > 1.5 * pdt


def gap_share(pdt: float, dt: float):
    """A step of ``dt`` after samples ``pdt`` apart (the tracked sample period; 0: none yet): the share ``k`` of
    the change from the previous sample's rate (and specific force) to this one's to take off this one's for
    the step, and the period tracked on. A sample carries its rate over its own period; a step longer than
    1.5 periods (an IMU gap) was not measured for the rest, where the rate is taken to go linearly from the
    previous sample's to this one's (``k = (1 - pdt / dt) / 2``): across a gap in a roll reversal that is the
    difference between a few degrees and twenty. A normal step keeps ``k = 0`` (the IMU's own convention). The
    period follows the steps (slowly across gaps, so a lasting change of rate is learnt)."""
    k = 0.5 * (1.0 - pdt / dt) if is_imu_gap(pdt, dt) else 0.0
    return k, (dt if pdt <= 0.0 else pdt + (0.1 if k == 0.0 else 0.01) * (dt - pdt))


def _rotation(qw: float, qx: float, qy: float, qz: float):
    """The rotation matrix of a unit quaternion, row-major."""
    return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
            2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
            2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


def obs_propagate(s, b: int, c, t: float, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float,
                  az: float) -> None:
    """One IMU sample: attitude by the gyro, velocity by the rotated specific force plus gravity; the
    covariance every ``O_COV_STEP_S``; the ring buffer every ``_rb_spacing``."""
    ux = gx - s[b + O_BX]
    uy = gy - s[b + O_BX + 1]
    uz = gz - s[b + O_BX + 2]
    wx = ux / (1.0 + s[b + O_SG])
    wy = uy / (1.0 + s[b + O_SG + 1])
    wz = uz / (1.0 + s[b + O_SG + 2])
    if c.inv_earth_radius_m > 0.0:  # the gyro measures against inertial space; the attitude is against NED
        wx, wy, wz = _less_navigation_rate(s, b, c, wx, wy, wz)
    ax -= s[b + O_BA]
    ay -= s[b + O_BA + 1]
    az -= s[b + O_BA + 2]
    if not math.isfinite(s[b + O_PW]):  # the first step after the start: no previous sample
        _set_previous(s, b, wx, wy, wz, ax, ay, az)
        s[b + O_LW] = wx
        s[b + O_LW + 1] = wy
        s[b + O_LW + 2] = wz
    k, s[b + O_PDT] = gap_share(s[b + O_PDT], dt)  # across an IMU gap, the rate and force go linearly
    ow, ox, oy, oz = s[b + O_QW], s[b + O_QW + 1], s[b + O_QW + 2], s[b + O_QW + 3]
    dw, dx, dy, dz = rotation_vector_to_quat((wx + k * (s[b + O_PW] - wx)) * dt, (wy + k * (s[b + O_PW + 1] - wy)) * dt,
                                             (wz + k * (s[b + O_PW + 2] - wz)) * dt)
    qw, qx, qy, qz = renormalize(*multiply(ow, ox, oy, oz, dw, dx, dy, dz))
    s[b + O_QW] = qw
    s[b + O_QW + 1] = qx
    s[b + O_QW + 2] = qy
    s[b + O_QW + 3] = qz
    pn, pe, pd = rotate_body_to_earth(ow, ox, oy, oz, s[b + O_PF], s[b + O_PF + 1], s[b + O_PF + 2])
    fn, fe, fd = rotate_body_to_earth(qw, qx, qy, qz, ax, ay, az)
    fn += k * (pn - fn)
    fe += k * (pe - fe)
    fd += k * (pd - fd)
    if c.inv_earth_radius_m > 0.0:  # a velocity over the rotating Earth: Coriolis and transport accelerations
        cn, ce, cd = _coriolis_m_s2(s, b, c)
        fn += cn
        fe += ce
        fd += cd
    dvn = fn * dt
    dve = fe * dt
    dvd = (fd + c.gravity_m_s2) * dt
    s[b + O_VN] += dvn
    s[b + O_VN + 1] += dve
    s[b + O_VN + 2] += dvd
    s[b + O_CN] += dvn
    s[b + O_CN + 1] += dve
    s[b + O_CN + 2] += dvd
    r = _rotation(qw, qx, qy, qz)
    s[b + O_IT] += dt
    for i in range(9):
        s[b + O_IR + i] += r[i] * dt
    s[b + O_IF] += fn * dt
    s[b + O_IF + 1] += fe * dt
    s[b + O_IF + 2] += fd * dt
    for k in range(3):  # int R[k, i] omega_i dt
        m = b + O_IRW + 3 * k
        s[m] += r[3 * k] * wx * dt
        s[m + 1] += r[3 * k + 1] * wy * dt
        s[m + 2] += r[3 * k + 2] * wz * dt
    f_dyn = math.sqrt(ax * ax + ay * ay + az * az) - c.gravity_m_s2
    s[b + O_F2] += f_dyn * f_dyn * dt
    _step_error(s, b, dt, k > 0.0, wx, wy, wz, ax, ay, az)
    if s[b + O_IT] >= O_COV_STEP_S:
        _propagate_covariance(s, b, c)
    if t - s[b + O_RB_T] >= _rb_spacing(c):
        _rb_push(s, b, t)


def _navigation_rate_ned(s, b: int, c):
    """The NED frame's rate against inertial space, ``Omega + omega_en`` (rad/s, NED; theory eq. 15): the Earth's rate
    plus the transport rate of a velocity over a sphere of radius ``R``, ``(v_e / R, -v_n / R, -v_e tan(lat) / R)``."""
    vn = s[b + O_VN]
    ve = s[b + O_VN + 1]
    k = c.inv_earth_radius_m
    return (c.earth_rate_n_rad_s + ve * k, -vn * k, c.earth_rate_d_rad_s - ve * c.tan_latitude * k)


def navigation_rate_body(s, b: int, c):
    """The NED frame's rate against inertial space in body axes (rad/s): what a gyro measures beyond the body's
    rate against NED (0 for a flat Earth)."""
    rn, re, rd = _navigation_rate_ned(s, b, c)
    r = _rotation(s[b + O_QW], s[b + O_QW + 1], s[b + O_QW + 2], s[b + O_QW + 3])
    return (r[0] * rn + r[3] * re + r[6] * rd, r[1] * rn + r[4] * re + r[7] * rd, r[2] * rn + r[5] * re + r[8] * rd)


def _less_navigation_rate(s, b: int, c, wx: float, wy: float, wz: float):
    """The body rate against NED: the inertial rate less the navigation rate in body axes."""
    nx, ny, nz = navigation_rate_body(s, b, c)
    return wx - nx, wy - ny, wz - nz


def _coriolis_m_s2(s, b: int, c):
    """``-(2 Omega + omega_en) x v`` (m/s^2, NED; theory eq. 15): what a velocity over the rotating Earth changes by
    besides the specific force and gravity (0.03 m/s^2 at 200 m/s and 47 deg)."""
    rn, re, rd = _navigation_rate_ned(s, b, c)
    wn = rn + c.earth_rate_n_rad_s
    we = re
    wd = rd + c.earth_rate_d_rad_s
    vn = s[b + O_VN]
    ve = s[b + O_VN + 1]
    vd = s[b + O_VN + 2]
    return -(we * vd - wd * ve), -(wd * vn - wn * vd), -(wn * ve - we * vn)


def _step_error(s, b: int, dt: float, gap: bool, wx: float, wy: float, wz: float, ax: float, ay: float,
                az: float) -> None:
    """A step is integrated with the rate and specific force of the sample that ends it; how they went in
    between is not known, so the step adds up to half their change times the step to the attitude and
    velocity errors (taken as one sigma). Negligible at the IMU rate; across a gap (a bus stall) it is what
    opens the covariance, so the next fixes correct what the gap cost instead of being read as tilt.

    Across a gap the rate may also have bent away from the line between its ends: a parabola through the last
    rate before the gap, with the slope it had there (``a0``, from the exponential mean), and the first after it
    leaves the line by ``(a0 - chord) dt^2 / 6`` of attitude (theory sec. 6, eq. 11a). The sigma is the larger of
    the two: both describe one unknown, how the rate went between the ends. Why: the end rates alone say nothing
    of a pitch oscillation whose trough falls inside the gap (c172x/loop/0, a 0.29-s gap at a loop's entry: 4.6 deg
    of error under 0.5 deg of sigma, which the observer then read as 0.15 deg/s of gyro bias for 20 s). On the
    suite's 157 gaps longer than 30 ms no error is beyond three sigmas with it (1.2-1.8 % without)."""
    dwx = wx - s[b + O_PW]
    dwy = wy - s[b + O_PW + 1]
    dwz = wz - s[b + O_PW + 2]
    dfx = ax - s[b + O_PF]
    dfy = ay - s[b + O_PF + 1]
    dfz = az - s[b + O_PF + 2]
    q_t = 0.25 * dt * dt * (dwx * dwx + dwy * dwy + dwz * dwz)
    q_v = 0.25 * dt * dt * (dfx * dfx + dfy * dfy + dfz * dfz)
    if gap:
        cx = (s[b + O_PW] - s[b + O_LW]) / GAP_SLOPE_TAU_S - dwx / dt
        cy = (s[b + O_PW + 1] - s[b + O_LW + 1]) / GAP_SLOPE_TAU_S - dwy / dt
        cz = (s[b + O_PW + 2] - s[b + O_LW + 2]) / GAP_SLOPE_TAU_S - dwz / dt
        q_t = max(q_t, (cx * cx + cy * cy + cz * cz) * (dt * dt / 6.0) ** 2)
    for i in range(3):
        s[b + O_P + i * (N_ERR + 1)] += q_t
        s[b + O_P + (3 + i) * (N_ERR + 1)] += q_v
    a = math.exp(-dt / GAP_SLOPE_TAU_S)
    s[b + O_LW] = wx + a * (s[b + O_LW] - wx)
    s[b + O_LW + 1] = wy + a * (s[b + O_LW + 1] - wy)
    s[b + O_LW + 2] = wz + a * (s[b + O_LW + 2] - wz)
    _set_previous(s, b, wx, wy, wz, ax, ay, az)


def _set_previous(s, b: int, wx: float, wy: float, wz: float, ax: float, ay: float, az: float) -> None:
    s[b + O_PW] = wx
    s[b + O_PW + 1] = wy
    s[b + O_PW + 2] = wz
    s[b + O_PF] = ax
    s[b + O_PF + 1] = ay
    s[b + O_PF + 2] = az


def _rb_spacing(c) -> float:
    """Ring-buffer spacing (s): the buffer spans 1.5 x ``gnss_max_latency_s`` plus the acceleration's window."""
    return (1.5 * c.gnss_max_latency_s + 0.1) / (RB_N - 2)


def _rb_push(s, b: int, t: float) -> None:
    head = int(s[b + O_RB_HEAD] + 1.0) % RB_N
    k = b + O_RB + 4 * head
    s[k] = t
    s[k + 1] = s[b + O_CN]
    s[k + 2] = s[b + O_CN + 1]
    s[k + 3] = s[b + O_CN + 2]
    s[b + O_RB_HEAD] = float(head)
    s[b + O_RB_COUNT] = min(s[b + O_RB_COUNT] + 1.0, float(RB_N))
    s[b + O_RB_T] = t


def _buffer_reaches(s, b: int, td: float) -> bool:
    """The ring buffer holds an entry at or before ``td`` (the velocity there is interpolated, not clipped)."""
    count = int(s[b + O_RB_COUNT])
    if count <= 0:
        return False
    oldest = b + O_RB + 4 * ((int(s[b + O_RB_HEAD]) - count + 1) % RB_N)
    return s[oldest] <= td


def _cumulative_at(s, b: int, t_now: float, td: float):
    """The velocity-increment integral ``C`` at time ``td`` (linear between buffer entries; the current value
    stands for ``t_now``; clipped to the oldest entry held)."""
    t1 = t_now
    c1n = s[b + O_CN]
    c1e = s[b + O_CN + 1]
    c1d = s[b + O_CN + 2]
    head = int(s[b + O_RB_HEAD])
    for j in range(int(s[b + O_RB_COUNT])):
        k = b + O_RB + 4 * ((head - j) % RB_N)
        t0 = s[k]
        if t0 <= td:
            f = (td - t0) / (t1 - t0) if t1 > t0 else 0.0
            return (s[k + 1] + f * (c1n - s[k + 1]), s[k + 2] + f * (c1e - s[k + 2]),
                    s[k + 3] + f * (c1d - s[k + 3]))
        t1 = t0
        c1n = s[k + 1]
        c1e = s[k + 2]
        c1d = s[k + 3]
    return c1n, c1e, c1d


def _propagate_covariance(s, b: int, c) -> None:
    """``P <- Phi P Phi^T + Q`` over the accumulated step, ``Phi = I + E`` with the blocks
    ``E_tb = -int R``, ``E_vt = -[int R f x]``, ``E_vb = [int R f x] int R / 2``, ``E_va = -int R`` (the same
    numbers as ``E_tb``), and the scale factors' ``E_tk``, ``E_vk`` like ``E_tb``, ``E_vb`` with
    ``int R diag(omega)`` for ``int R``; then the accumulators restart."""
    it = s[b + O_IT]
    if it <= 0.0:
        return
    fn = s[b + O_IF]
    fe = s[b + O_IF + 1]
    fd = s[b + O_IF + 2]
    sk = (0.0, -fd, fe, fd, 0.0, -fn, -fe, fn, 0.0)  # [int R f x]
    e = b + O_E
    for i in range(9):
        s[e + 9 + i] = -sk[i]
    _rate_error_blocks(s, e, e + 18, b + O_IR, sk)  # the gyro bias
    _rate_error_blocks(s, e + 27, e + 36, b + O_IRW, sk)  # the gyro scale factors
    _phi_p_phi(s, b)
    k2 = c.imu_scale_error * c.imu_scale_error * O_CORRELATION_S
    q_t = c.observer_gyro_noise_rad_sqrt_s ** 2 * it
    q_v = c.observer_accel_noise_m_s_sqrt_s ** 2 * it + k2 * s[b + O_F2]
    q_b = c.gyro_bias_walk_rad_s_sqrt_s ** 2 * it
    q_ba = c.accel_bias_walk_m_s2_sqrt_s ** 2 * it if c.accel_bias_sigma_m_s2 > 0.0 else 0.0
    for i in range(3):
        s[b + O_P + i * (N_ERR + 1)] += q_t
        s[b + O_P + (3 + i) * (N_ERR + 1)] += q_v
        s[b + O_P + (6 + i) * (N_ERR + 1)] += q_b
        s[b + O_P + (10 + i) * (N_ERR + 1)] += q_ba
    for i in range(O_IT, O_ACC_END):
        s[b + i] = 0.0


def _rate_error_blocks(s, et: int, ev: int, src: int, sk) -> None:
    """The transition's blocks of a rate error whose attitude block is ``-M`` (``M`` = the 3 x 3 integral at
    ``src``): ``E_t = -M`` at ``et`` and, through the attitude, ``E_v = [int R f x] M / 2`` at ``ev``."""
    for i in range(3):
        for k in range(3):
            s[et + 3 * i + k] = -s[src + 3 * i + k]
            acc = 0.0
            for m in range(3):
                acc += sk[3 * i + m] * s[src + 3 * m + k]
            s[ev + 3 * i + k] = 0.5 * acc


def _phi_p_phi(s, b: int) -> None:
    """``P <- (I + E) P (I + E)^T`` with E's blocks (rows dtheta and dv; ``E_va`` is ``E_tb``), in place."""
    p = b + O_P
    a = b + O_A
    e = b + O_E
    n = N_ERR
    for i in range(n * n):
        s[a + i] = s[p + i]
    for j in range(n):  # A = (I + E) P: rows 0-2 and 3-5 change
        for i in range(3):
            acc_t = 0.0
            acc_v = 0.0
            for k in range(3):
                acc_t += s[e + 3 * i + k] * s[p + (6 + k) * n + j]
                acc_v += (s[e + 9 + 3 * i + k] * s[p + k * n + j] + s[e + 18 + 3 * i + k] * s[p + (6 + k) * n + j]
                          + s[e + 3 * i + k] * s[p + (10 + k) * n + j])
                acc_t += s[e + 27 + 3 * i + k] * s[p + (N_S + k) * n + j]
                acc_v += s[e + 36 + 3 * i + k] * s[p + (N_S + k) * n + j]
            s[a + i * n + j] += acc_t
            s[a + (3 + i) * n + j] += acc_v
    for i in range(n):  # P = A (I + E)^T: columns 0-2 and 3-5 change
        for j in range(n):
            s[p + i * n + j] = s[a + i * n + j]
        for j in range(3):
            acc_t = 0.0
            acc_v = 0.0
            for k in range(3):
                acc_t += s[a + i * n + 6 + k] * s[e + 3 * j + k]
                acc_v += (s[a + i * n + k] * s[e + 9 + 3 * j + k] + s[a + i * n + 6 + k] * s[e + 18 + 3 * j + k]
                          + s[a + i * n + 10 + k] * s[e + 3 * j + k])
                acc_t += s[a + i * n + N_S + k] * s[e + 27 + 3 * j + k]
                acc_v += s[a + i * n + N_S + k] * s[e + 36 + 3 * j + k]
            s[p + i * n + j] += acc_t
            s[p + i * n + 3 + j] += acc_v
    for i in range(n):  # keep it symmetric
        for j in range(i + 1, n):
            m = 0.5 * (s[p + i * n + j] + s[p + j * n + i])
            s[p + i * n + j] = m
            s[p + j * n + i] = m


def obs_fix(s, b: int, c, t: float, zn: float, ze: float, zd: float, late_s: float = 0.0) -> bool:
    """Fuse one GNSS velocity fix (m/s NED, arrived at ``t``). Returns False when it was rejected by the
    innovation gate; stops the observer (its one recovery rule) when nothing was accepted for
    ``aiding_timeout_s``.

    ``late_s`` > 0: the fix came with the first sample after an IMU gap whose unmeasured part is ``late_s``;
    it arrived somewhere in it (uniformly, as far as anything tells), so it is taken as ``late_s / 2`` later
    than the latency says, with the acceleration times ``late_s / sqrt(12)`` added to its noise. Taken at the
    sample's time, the fix after a 0.47-s gap in A4/rollrev/1's roll reversal read as 2.6 deg of roll."""
    _propagate_covariance(s, b, c)
    g = c.gravity_m_s2
    lat = s[b + O_L] + 0.5 * late_s
    td = t - lat
    if not _buffer_reaches(s, b, td - ACC_HALF_WINDOW_S):
        # the fix measured the velocity before the observer's memory begins (just after a start): its
        # prediction would be the velocity at the start, not at the fix's time, and in an accelerating start
        # the difference reads as a shorter latency (a loop's start at 0.19 s of latency: 0.07 +- 0.02 s
        # within a second, then 1.7-2 deg of tilt for 20 s); it is left out, as a fix not yet comparable
        return True
    cn, ce, cd = _cumulative_at(s, b, t, td)
    dcn = s[b + O_CN] - cn
    dce = s[b + O_CN + 1] - ce
    dcd = s[b + O_CN + 2] - cd
    yn = zn - (s[b + O_VN] - dcn)
    ye = ze - (s[b + O_VN + 1] - dce)
    yd = zd - (s[b + O_VN + 2] - dcd)
    _measurement_rows(s, b, c, t, td, dcn, dce, dcd - g * lat)
    var_h = c.gnss_vel_sigma_m_s * c.gnss_vel_sigma_m_s * obs_noise_scale(s, b)
    s_mat = _innovation_covariance(s, b, var_h, 4.0 * var_h)
    if late_s > 0.0:  # the arrival time's uncertainty: the velocity moved along the acceleration (-H's dL column)
        s_mat = _plus_outer(s_mat, s[b + O_H + 9], s[b + O_H + 10], s[b + O_H + 11], late_s * late_s / 12.0)
    inv = _inverse3(s_mat)
    if inv[9] <= 0.0:
        return False
    nis = (yn * (inv[0] * yn + inv[1] * ye + inv[2] * yd) + ye * (inv[3] * yn + inv[4] * ye + inv[5] * yd)
           + yd * (inv[6] * yn + inv[7] * ye + inv[8] * yd))
    s[b + O_NIS] = nis
    _follow_noise(s, b, c, nis)
    if nis > c.gnss_innovation_gate * c.gnss_innovation_gate:
        s[b + O_N_REJ] += 1.0
        if t - s[b + O_LAST_OK_T] > c.aiding_timeout_s:
            obs_stop(s, b)
            _forget_sensor_errors(s, b)
        return False
    _apply_gain(s, b, c, inv, yn, ye, yd)
    s[b + O_LAST_OK_T] = t
    s[b + O_N_FIX] += 1.0
    return True


def obs_noise_scale(s, b: int) -> float:
    """The GNSS velocity variance's scale (>= 1; 1 before any fix)."""
    return max(s[b + O_RK], 1.0)


def _follow_noise(s, b: int, c, nis: float) -> None:
    """Innovation consistency (as in Mehra's adaptive filtering): with the right noise the normalised innovation
    squared averages 3 (three components). A receiver noisier than ``gnss_vel_sigma_m_s`` shows a larger mean;
    the variance's scale follows it up, never below 1 (the declared noise is a floor, not an estimate to lower)
    nor above :data:`NOISE_SCALE_MAX`. Each fix counts at most up to the innovation gate, so a glitch moves it
    by one fix's share only."""
    gate2 = c.gnss_innovation_gate * c.gnss_innovation_gate
    if s[b + O_NISM] <= 0.0:
        s[b + O_NISM] = 3.0
    s[b + O_NISM] += (min(nis, gate2) - s[b + O_NISM]) / NIS_FIXES
    k = obs_noise_scale(s, b)
    s[b + O_RK] = min(max(1.0, k * (1.0 + (s[b + O_NISM] / 3.0 - 1.0) / NIS_FIXES)), NOISE_SCALE_MAX)


def _measurement_rows(s, b: int, c, t: float, td: float, fn: float, fe: float, fd: float) -> None:
    """H's non-trivial parts into scratch: the dtheta block ``[dV_f x]`` (dV_f = (fn, fe, fd), the specific
    force integrated since ``td``) and the dL column ``-a(td)``, the acceleration around ``td`` from the
    buffer's increments over +-half the acceleration window."""
    h = b + O_H
    sk = (0.0, -fd, fe, fd, 0.0, -fn, -fe, fn, 0.0)
    for i in range(9):
        s[h + i] = sk[i]
    half = ACC_HALF_WINDOW_S
    t_hi = min(td + half, t)
    t_lo = td - half
    an, ae, ad = _cumulative_at(s, b, t, t_hi)
    bn, be, bd = _cumulative_at(s, b, t, t_lo)
    span = t_hi - t_lo
    s[h + 9] = -(an - bn) / span
    s[h + 10] = -(ae - be) / span
    s[h + 11] = -(ad - bd) / span


def _h_row(s, b: int, r: int, j: int) -> float:
    """Element (r, j) of the 3 x 13 measurement matrix (the accelerometer bias acts through the dynamics only)."""
    if j < 3:
        return s[b + O_H + 3 * r + j]
    if j == 3 + r:
        return 1.0
    if j == 9:
        return s[b + O_H + 9 + r]
    return 0.0


def _innovation_covariance(s, b: int, r_h: float, r_v: float):
    """``S = H P H^T + R``; ``P H^T`` is left in scratch (13 x 3 at O_A)."""
    p = b + O_P
    a = b + O_A
    n = N_ERR
    for i in range(n):
        for r in range(3):
            acc = 0.0
            for j in range(n):
                h = _h_row(s, b, r, j)
                if h != 0.0:
                    acc += s[p + i * n + j] * h
            s[a + 3 * i + r] = acc
    s00 = s01 = s02 = s11 = s12 = s22 = 0.0
    for j in range(n):
        h0 = _h_row(s, b, 0, j)
        h1 = _h_row(s, b, 1, j)
        h2 = _h_row(s, b, 2, j)
        p0 = s[a + 3 * j]
        p1 = s[a + 3 * j + 1]
        p2 = s[a + 3 * j + 2]
        s00 += h0 * p0
        s01 += h0 * p1
        s02 += h0 * p2
        s11 += h1 * p1
        s12 += h1 * p2
        s22 += h2 * p2
    return (s00 + r_h, s01, s02, s01, s11 + r_h, s12, s02, s12, s22 + r_v)


def _plus_outer(m, x: float, y: float, z: float, w: float):
    """The 3 x 3 ``m`` (row-major tuple) plus ``w (x, y, z) (x, y, z)^T``."""
    return (m[0] + w * x * x, m[1] + w * x * y, m[2] + w * x * z, m[3] + w * y * x, m[4] + w * y * y,
            m[5] + w * y * z, m[6] + w * z * x, m[7] + w * z * y, m[8] + w * z * z)


def _inverse3(m):
    """The inverse of a symmetric 3 x 3 matrix (row-major) and its determinant as a tenth element (<= 0:
    singular)."""
    a, b_, c_, _, e, f, _, _, i = m
    c00 = e * i - f * f
    c01 = c_ * f - b_ * i
    c02 = b_ * f - c_ * e
    det = a * c00 + b_ * c01 + c_ * c02
    if not det > 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    c11 = a * i - c_ * c_
    c12 = b_ * c_ - a * f
    c22 = a * e - b_ * b_
    k = 1.0 / det
    return (c00 * k, c01 * k, c02 * k, c01 * k, c11 * k, c12 * k, c02 * k, c12 * k, c22 * k, det)


def _gain_times(s, kk: int, i: int, yn: float, ye: float, yd: float) -> float:
    """Row ``i`` of the gain (at ``kk``) times the innovation."""
    return s[kk + 3 * i] * yn + s[kk + 3 * i + 1] * ye + s[kk + 3 * i + 2] * yd


def _o_clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _apply_gain(s, b: int, c, inv, yn: float, ye: float, yd: float) -> None:
    """``K = P H^T S^-1``, ``x += K y``, ``P <- P - K (P H^T)^T``; the error state folded into the nominal one."""
    p = b + O_P
    a = b + O_A
    n = N_ERR
    # the gain's rows, kept in scratch beside P H^T
    kk = a + 3 * n
    for i in range(n):
        p0 = s[a + 3 * i]
        p1 = s[a + 3 * i + 1]
        p2 = s[a + 3 * i + 2]
        s[kk + 3 * i] = p0 * inv[0] + p1 * inv[3] + p2 * inv[6]
        s[kk + 3 * i + 1] = p0 * inv[1] + p1 * inv[4] + p2 * inv[7]
        s[kk + 3 * i + 2] = p0 * inv[2] + p1 * inv[5] + p2 * inv[8]
    for i in range(n):
        for j in range(n):
            s[p + i * n + j] -= (s[kk + 3 * i] * s[a + 3 * j] + s[kk + 3 * i + 1] * s[a + 3 * j + 1]
                                 + s[kk + 3 * i + 2] * s[a + 3 * j + 2])
    for i in range(n):
        for j in range(i + 1, n):
            m = 0.5 * (s[p + i * n + j] + s[p + j * n + i])
            s[p + i * n + j] = m
            s[p + j * n + i] = m
    for i in range(3, n):
        d = s[kk + 3 * i] * yn + s[kk + 3 * i + 1] * ye + s[kk + 3 * i + 2] * yd
        if i < 6:
            s[b + O_VN + i - 3] += d
        elif i < 9:
            s[b + O_BX + i - 6] = _o_clip(s[b + O_BX + i - 6] + d, -c.bias_limit_rad_s, c.bias_limit_rad_s)
        elif i == 9:
            s[b + O_L] = _o_clip(s[b + O_L] + d, 0.0, 1.5 * c.gnss_max_latency_s)
        elif i < N_S:  # a bias beyond 4 sigma of its prior is not a bias
            lim = 4.0 * c.accel_bias_sigma_m_s2
            s[b + O_BA + i - 10] = _o_clip(s[b + O_BA + i - 10] + d, -lim, lim)
        else:  # nor a scale error
            lim = 4.0 * c.gyro_scale_sigma
            s[b + O_SG + i - N_S] = _o_clip(s[b + O_SG + i - N_S] + d, -lim, lim)
    dw, dx_, dy, dz = rotation_vector_to_quat(_gain_times(s, kk, 0, yn, ye, yd), _gain_times(s, kk, 1, yn, ye, yd),
                                              _gain_times(s, kk, 2, yn, ye, yd))
    qw, qx, qy, qz = renormalize(*multiply(dw, dx_, dy, dz, s[b + O_QW], s[b + O_QW + 1], s[b + O_QW + 2],
                                           s[b + O_QW + 3]))
    s[b + O_QW] = qw
    s[b + O_QW + 1] = qx
    s[b + O_QW + 2] = qy
    s[b + O_QW + 3] = qz
