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
   averaged over ``gate_window_s``, the correction rate exceeds what the gyro's errors could need (a bounded,
   estimated bias, or at a hand's rates its scale error times the rate), or the filtered specific force's
   norm differs from ``g`` (rotation cannot change that norm, only a non-zero-mean acceleration can); while
   the filter converges (three windows after a start) only the norm of the measured specific force can close
   it. Reopens when the filtered vertical agrees with the gyro's again and the measured norm is near ``g``.
   One recovery rule: the closed gate reopens, the low-pass restarting from the current sample, when an
   estimate-free test says that sample is gravity: the measured specific force has stayed near ``g`` for a
   window (the acceleration is over), or a steady coordinated turn gives the vertical (its rotation axis, step
   2); and, unaided, on the low-pass's vertical when the gyro alone is predicted to have become the worse of
   the two (its error from the bias sigma and the scale error times the rate, the low-pass's from its norm
   error: :func:`_gate_reopen`). There is no forced reopening on a timer: an acceleration that lasts (a loop,
   a 60-degree turn) is flown on the gyro for as long as the gyro is the better estimate.
6. *Gyro bias*: at rest (gyro and accelerometer steady over a window) the bias follows the mean gyro; in
   motion an integral of the correction rate (eq. 5: otherwise a bias ``b`` costs ``tau * b``); bounded.
7. *Velocity observer* (``velocity_observer=True``, with GNSS velocity): once a heading is known (a course
   alignment for a vehicle with airspeed, :func:`_align_on_course`; a confirmed velocity alignment otherwise)
   the error-state filter of :mod:`estimator.velocity_observer` gives the attitude and bias, and the gated
   filter above runs slaved to it (:func:`_observer_step`), ready to go on alone when it stops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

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
from .velocity_observer import (
    O_BX,
    O_QW,
    O_START_TILT_SIGMA_RAD,
    OBS_SIZE,
    gap_share,
    is_imu_gap,
    navigation_rate_body,
    obs_active,
    obs_fix,
    obs_propagate,
    obs_start,
    obs_stop,
)
from .yaw_gsf import (
    G_AW,
    GSF_SIZE,
    GSF_TILT_SIGMA_RAD,
    GSF_YAW_SIGMA_OK_RAD,
    gsf_active,
    gsf_fix,
    gsf_shift_tilt,
    gsf_start,
    gsf_step_error,
    gsf_stop,
    gsf_tilt,
    gsf_yaw,
)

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
ST_OBSERVER = Status.VELOCITY_OBSERVER

SQRT2 = math.sqrt(2.0)
CHI3_999 = 4.03  # the 99.9 % point of the length of a 3-D standard Gaussian
RAYLEIGH_999 = 3.72  # and of a 2-D one
SKIP_NOISE_SIGMAS = 2.0  # heading unknown: a window's horizontal dv is an acceleration above this many sigmas
SQRT6 = math.sqrt(6.0)
COURSE_WINDOW_S = 1.0
"""The course alignment's window: long enough that the GNSS noise leaves about 2.5 deg of tilt at 1 g
(sqrt(2) x 0.3 m/s over 1 s), short against a manoeuvre."""
COURSE_TILT_SIGMA_RAD = math.radians(5.0)
"""Tilt sigma of the course alignment: the fixes' noise (2.5 deg at 1 g, ``COURSE_WINDOW_S``) plus what an
unknown latency does to a window in a 2-g turn (about as much again)."""
COURSE_MIN_SPEED_M_S = 5.0
"""Ground speed above which a vehicle with airspeed is taken to fly where it points (no sideslip) for its
first alignment: the velocity's direction is then known to a few degrees (0.3 m/s over 5 m/s), far inside the
observer's start sigma of 20 deg; ArduPilot's DCM takes the course of a forward-flying vehicle from about the
same speed. On the ground roll there is no crab; in the air a cross-wind crab beyond 20 deg (a slow aircraft in
a strong wind) makes the fixes inconsistent, and the observer's recovery rule restarts it. Below it the airspeed
does not aid the gated filter either (:func:`_compensated_force`)."""
NORM_MEAN_S = 0.1
"""The gate's norm test averages the specific force (in I) over this long first: many periods of any engine or
propeller vibration (20 Hz and up), short against the onset of a manoeuvre."""
FIX_TIMEOUT_PERIODS = 2.5
"""The course alignment's window is broken by a lost fix when the next one is later than ``aiding_timeout_s`` or
this many fix intervals, whichever is longer: the next fix is due one interval after the last, so a limit of one
interval (the 1-s default at a 1-Hz receiver) broke every window at its first late fix, and no course
alignment ever closed (the suite at 1 Hz: 0.94 deg aided mean, 0.54 with this); 2.5 intervals ride out the
jitter and one lost fix. The other GNSS timeouts (the observer's stop rule, the gated filter's velocity
interval after the heading is known) stay at ``aiding_timeout_s``: lengthened the same way, the 2.9-Hz
telemetry tlog went from 3.84 to 5.55 deg, while the 1-Hz suite gained only 0.54 -> 0.51."""
HEADING_CONFIRM_RAD = math.radians(30.0)
"""A heading window confirms the alignment when its horizontal velocity change is three times
``heading_min_dv_m_s`` and points within this of the attitude's prediction: the range over which the velocity
observer's linearisation about that heading holds (1.5 times its start sigma of 20 deg)."""

# ---- state layout -------------------------------------------------------------------------
# Declared once, here: (name, first slot, size, unit, meaning), numbered by _slots in the order written. The
# slots up to "t_last" are what FilterState holds by name; from "q_inertial" on they are FilterState.memory
# (see estimator.complementary.state_memory for a named view of it).
STATE_LAYOUT: list[tuple[str, int, int, str, str]] = []


def _slots(name: str, size: int, unit: str, meaning: str):
    """Append a group of ``size`` slots to :data:`STATE_LAYOUT`; its index (size 1) or indices."""
    first = STATE_LAYOUT[-1][1] + STATE_LAYOUT[-1][2] if STATE_LAYOUT else 0
    STATE_LAYOUT.append((name, first, size, unit, meaning))
    return first if size == 1 else range(first, first + size)


S_QW, S_QX, S_QY, S_QZ = _slots("q", 4, "1", "output attitude, body FRD -> NED")
S_BX, S_BY, S_BZ = _slots("gyro_bias", 3, "rad/s", "gyro bias, body FRD")
S_T = _slots("t_last", 1, "s", "timestamp of the last accepted sample")
S_INIT = _slots("initialised", 1, "bool", "1.0 once initialised")
S_WEIGHT = _slots("accel_weight", 1, "1", "accel weight of the last step (T0 / (tau + T0); 0 if unused)")
S_TILT_ERR = _slots("tilt_error", 1, "rad", "measured against predicted vertical before correction (NaN: none)")
S_STATUS = _slots("status", 1, "bits", "Status bits of the last step")
S_N_USED = _slots("samples_used", 1, "count", "samples used")
S_N_SKIPPED = _slots("samples_skipped", 1, "count", "samples skipped")
S_N_RESETS = _slots("resets", 1, "count", "(re-)initialisations")
S_WX, S_WY, S_WZ = _slots("rates", 3, "rad/s", "bias-corrected body rates of the last step")
# the gated filter's memory
S_IW, S_IX, S_IY, S_IZ = _slots("q_inertial", 4, "1", "q_I: gyro-integrated attitude, body -> almost-inertial I")
S_PDT = _slots("sample_period", 1, "s", "the IMU's sample period, tracked (velocity_observer.gap_share)")
S_AW, S_AX, S_AY, S_AZ = _slots("q_incline", 4, "1", "q_A: inclination (and heading) correction, I -> NED")
S_LX, S_LY, S_LZ = _slots("lp", 3, "m/s^2", "low-passed specific force in I")
S_VX, S_VY, S_VZ = _slots("lp_rate", 3, "m/s^3", "its derivative (2nd-order filter state)")
S_LP_INIT = _slots("lp_primed", 1, "bool", "1.0 once the low-pass holds a value")
S_RGX, S_RGY, S_RGZ = _slots("rest_gyro", 3, "rad/s", "rest detection: gyro mean")
S_RAX, S_RAY, S_RAZ = _slots("rest_accel", 3, "m/s^2", "rest detection: accelerometer mean")
S_RA0X, S_RA0Y, S_RA0Z = _slots("rest_accel0", 3, "m/s^2", "rest: accelerometer mean when the rest period began")
S_REST_T = _slots("rest_t", 1, "s", "time the rest criterion has held")
S_PLIN = _slots("lin_ms", 1, "(m/s^2)^2", "mean square linear acceleration")
S_PGYR = _slots("rate_ms", 1, "(rad/s)^2", "mean square body rate")
S_GGYR = _slots("gate_rate_ms", 1, "(rad/s)^2", "gate: mean square body rate over gate_window_s")
S_CRX, S_CRY = _slots("gate_rate", 2, "rad/s", "gate: mean correction rate (NED, horizontal)")
S_NERR = _slots("gate_norm_err", 1, "m/s^2", "gate: mean |norm of filtered specific force - g|")
S_RAWN = _slots("gate_raw_norm_err", 1, "m/s^2", "gate: mean |norm of the norm_mean vector - g|")
S_GATED = _slots("gated", 1, "bool", "1.0 while the gate is closed")
S_GATED_T = _slots("gated_t", 1, "s", "time closed")
S_GATED_ERR = _slots("gated_err", 1, "rad", "gate: the tilt error the gyro alone is predicted to make while closed")
S_MX, S_MY, S_MZ = _slots("norm_mean", 3, "m/s^2",
                          "gate: the (compensated) specific force in I averaged over NORM_MEAN_S")
S_ELAPSED = _slots("elapsed", 1, "s", "time since (re-)initialisation (or since the low-pass restarted)")
S_TAU = _slots("tau", 1, "s", "current tau of the low-pass")
S_AS = _slots("airspeed", 1, "m/s", "last airspeed")
S_AS_T = _slots("airspeed_t", 1, "s", "its time")
S_AS_DOT = _slots("airspeed_rate", 1, "m/s^2", "filtered dV/dt")
S_AS_N = _slots("airspeed_n", 1, "count", "airspeed samples seen since initialisation")
S_GVN, S_GVE, S_GVD = _slots("vel", 3, "m/s", "last GPS velocity, NED")
S_GV_T = _slots("vel_t", 1, "s", "its time")
S_PFX, S_PFY, S_PFZ = _slots("prev_accel", 3, "m/s^2", "the previous sample's specific force, body FRD")
S_FIX_LATE = _slots("fix_late", 1, "s", "the unmeasured part of the IMU gap before this sample (0: none), "
                    "in which a fix that comes with it arrived")
S_GAN, S_GAE, S_GAD = _slots("vel_accel", 3, "m/s^2", "the acceleration between the last two fixes, NED")
S_GV_N = _slots("vel_n", 1, "count", "velocity samples since initialisation (the interval is valid when >= 1)")
S_FIX_DT = _slots("vel_dt", 1, "s", "the GNSS fix interval, tracked (0 before two fixes)")
S_JX, S_JY, S_JZ = _slots("interval", 3, "m/s", "specific force integrated in I since the last velocity sample")
S_J_T = _slots("interval_t", 1, "s", "duration of that integral")
S_HEAD_KNOWN = _slots("heading_known", 1, "1",
                      "1.0 once velocity aiding has aligned the heading; -1.0 lost (the recovery rule)")
S_HEAD_CONF = _slots("heading_confirmed", 1, "count",
                      "heading windows since the alignment that confirmed it (the velocity observer's start condition)")
S_CWX, S_CWY, S_CWZ = _slots("course_window", 3, "m/s",
                             "course alignment: specific force integrated in I since its first fix")
S_CW_T = _slots("course_window_t", 1, "s", "course alignment: the window's duration")
S_CWN, S_CWE, S_CWD = _slots("course_window_v0", 3, "m/s", "course alignment: the window's first fix, NED")
S_CW_FIX_T = _slots("course_window_fix_t", 1, "s", "course alignment: time of the window's last fix")
S_CW_OPEN = _slots("course_window_open", 1, "bool", "course alignment: 1.0 while a window is open")
S_HWX, S_HWY, S_HWZ = _slots("heading_window", 3, "m/s", "heading window: specific force integrated in I")
S_HWN, S_HWE = _slots("heading_window_dv", 2, "m/s", "heading window: horizontal velocity change, NED")
S_HW_T = _slots("heading_window_t", 1, "s", "heading window: duration")
S_HWD = _slots("heading_window_dvd", 1, "m/s", "heading window: vertical velocity change, NED")
S_PMX, S_PMY, S_PMZ = _slots("prev_window", 3, "m/s", "previous heading window: specific force integrated in I")
S_PRN, S_PRE, S_PRD = _slots("prev_window_ned", 3, "m/s", "previous heading window: dv - g T, NED")
S_PW_T = _slots("prev_window_t", 1, "s", "previous heading window: duration (0: none)")
S_TDX, S_TDY, S_TDZ = _slots("turn_down", 3, "1", "steady-turn vertical (body frame, down)")
S_TURN_T = _slots("turn_t", 1, "s", "how long the steady-turn test has held")
S_NGYR, S_NACC, S_NOISE_T = _slots("rest_noise", 3, "(rad/s)^2, (m/s^2)^2, s",
                                   "at rest: mean square gyro and accel x, y deviation from their means; rest time")
S_REST_LAST_T = _slots("rest_last_t", 1, "s", "time of the last sample at rest (valid once rest_noise's time > 0)")
S_NOISE_DT = _slots("rest_noise_dt", 1, "s", "at rest: mean sample period")
S_GSF = _slots("gsf", GSF_SIZE, "mixed", "heading from GNSS velocity, no heading yet (estimator/yaw_gsf.py: G_*)").start
S_OBS = _slots("observer", OBS_SIZE, "mixed", "velocity observer (estimator/velocity_observer.py: O_* offsets)").start
N_STATE = STATE_LAYOUT[-1][1] + STATE_LAYOUT[-1][2]


class Coefficients(NamedTuple):
    """What the kernel reads of :class:`~estimator.FilterParams`, with its field names (derived once per
    filter, as VQF's *Coefficients*): the resolved ``tau_s`` and ``tau_min_s``, floats as floats and switches
    as booleans. A NamedTuple compiles under numba as a struct, so the source stays the same in both."""

    tau_s: float
    max_gap_s: float
    hold_gap_s: float
    min_accel_norm_m_s2: float
    plain: bool
    gravity_m_s2: float
    adaptive_tau: bool
    tau_min_s: float
    noise_known: bool
    tau_max_s: float
    adapt_gain_s: float
    adapt_rate_floor_rad_s: float
    stats_window_s: float
    bias_limit_rad_s: float
    rest_window_s: float
    rest_gyro_threshold_rad_s: float
    rest_accel_threshold_m_s2: float
    rest_min_duration_s: float
    rest_max_tilt_change_rad: float
    rest_max_speed_m_s: float
    bias_rest_tau_s: float
    bias_motion_tau_s: float
    gate_enabled: bool
    gate_window_s: float
    gate_rate_threshold_rad_s: float
    gate_norm_threshold_m_s2: float
    gate_resume_angle_rad: float
    startup_tau_s: float
    aiding_timeout_s: float
    aiding_accel_tau_s: float
    turn_vertical: bool
    turn_min_rate_rad_s: float
    turn_consistency: float
    turn_min_duration_s: float
    heading_window_s: float
    heading_min_dv_m_s: float
    heading_aiding_tau_s: float
    heading_aiding_ref_accel_m_s2: float
    gnss_max_latency_s: float
    velocity_observer: bool
    gnss_vel_sigma_m_s: float
    imu_scale_error: float
    gyro_bias_walk_rad_s_sqrt_s: float
    gyro_bias_sigma_rad_s: float
    accel_bias_sigma_m_s2: float
    gyro_scale_sigma: float
    accel_bias_walk_m_s2_sqrt_s: float
    gnss_innovation_gate: float
    observer_gyro_noise_rad_sqrt_s: float
    observer_accel_noise_m_s_sqrt_s: float
    imu_delay_s: float
    earth_rate_n_rad_s: float
    earth_rate_d_rad_s: float
    tan_latitude: float
    inv_earth_radius_m: float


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


def _set_q(s, i: int, w: float, x: float, y: float, z: float) -> None:
    s[i] = w
    s[i + 1] = x
    s[i + 2] = y
    s[i + 3] = z


def _set3(s, i: int, x: float, y: float, z: float) -> None:
    s[i] = x
    s[i + 1] = y
    s[i + 2] = z


def _reset(s, c, gx: float, gy: float, gz: float, ax: float, ay: float, az: float) -> None:
    """(Re-)initialise: tilt from the accelerometer (theory sec. 1), heading kept; filter memory cleared."""
    roll = math.atan2(-ay, -az)
    pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
    yaw = to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])[2] if s[S_INIT] > 0.5 else 0.0
    qw, qx, qy, qz = from_euler(roll, pitch, yaw)
    _set_q(s, S_QW, qw, qx, qy, qz)
    _set_q(s, S_IW, qw, qx, qy, qz)
    _set_q(s, S_AW, 1.0, 0.0, 0.0, 0.0)
    fx, fy, fz = rotate_body_to_earth(qw, qx, qy, qz, ax, ay, az)
    _prime_low_pass(s, fx, fy, fz)
    _set3(s, S_RGX, gx, gy, gz)
    _set3(s, S_RAX, ax, ay, az)
    for i in (S_REST_T, S_PLIN, S_PGYR, S_GGYR, S_CRX, S_CRY, S_NERR, S_RAWN, S_GATED, S_GATED_T, S_ELAPSED,
              S_HEAD_CONF, S_CW_OPEN, S_CW_T, S_AS_N, S_AS_DOT, S_GV_N, S_JX, S_JY, S_JZ, S_J_T):
        s[i] = 0.0
    s[S_TAU] = c.startup_tau_s if not c.plain else c.tau_s


def _finish(s, status: int) -> int:
    s[S_STATUS] = status
    return status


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
        return _finish(s, ST_SKIPPED_BAD_INPUT | (ST_INITIALISED if initialised else 0))

    accel_norm = math.sqrt(ax * ax + ay * ay + az * az)
    accel_ok = accel_norm > c.min_accel_norm_m_s2 and accel_norm > 0.0
    gap = t - s[S_T]
    # a fix that comes with the first sample after an IMU gap arrived somewhere in the gap's unmeasured part
    s[S_FIX_LATE] = gap - s[S_PDT] if initialised and is_imu_gap(s[S_PDT], gap) else 0.0
    if initialised and c.max_gap_s < gap <= c.hold_gap_s and accel_ok:
        if obs_active(s, S_OBS):
            # the velocity observer integrates the gap in one step (a constant rate is the best guess; the
            # covariance opens by the step's integration error) while the gated filter holds, slaved to it
            _hold_across_gap(s, c, t, gx, gy, gz, airspeed)
            obs_propagate(s, S_OBS, c, t, gap, gx, gy, gz, ax, ay, az)
            return _finish(s, _observer_output(s, ST_INITIALISED | ST_GAP_HELD))
        hold, ay, az = _gap_vertical(s, c, t, gap, gy, gz, ax, ay, az, airspeed)
        if hold:
            _hold_across_gap(s, c, t, gx, gy, gz, airspeed)
            return _finish(s, ST_INITIALISED | ST_GAP_HELD)
    if not initialised or gap > c.max_gap_s or gap < -c.max_gap_s:
        # First sample, a gap (not held), or time jumped back (reboot).
        if not accel_ok:
            s[S_N_SKIPPED] += 1.0
            return _finish(s, ST_ACCEL_UNUSABLE | (ST_INITIALISED if initialised else 0))
        _initialise(s, c, t, gx, gy, gz, ax, ay, az, airspeed, vn, ve, vd)
        return _finish(s, ST_INITIALISED | ST_RESET)
    if gap <= 0.0:
        s[S_N_SKIPPED] += 1.0
        return _finish(s, ST_INITIALISED | ST_SKIPPED_TIME)

    if c.plain:
        status = _plain_update(s, c, gap, gx, gy, gz, ax, ay, az, accel_norm, accel_ok)
    else:
        status = _gated_update(s, c, t, gap, gx, gy, gz, ax, ay, az, accel_ok, airspeed, vn, ve, vd)
        if c.velocity_observer:
            status = _observer_step(s, c, t, gap, gx, gy, gz, ax, ay, az, vn, ve, vd, status)
    s[S_T] = t
    s[S_N_USED] += 1.0
    return _finish(s, status)


def _gap_vertical(s, c, t: float, gap: float, gy: float, gz: float, ax: float, ay: float, az: float,
                  airspeed: float):
    """A gap too long to integrate. If the specific force (less the airspeed's omega x v, when known) is
    gravity alone by its norm, it gives the tilt as at start-up; if not (a turn, a pull-up), one sample points
    to the apparent vertical and the attitude before the gap is the better guess: hold it. Returns
    (hold, ay, az) with the compensated components when not held."""
    fy = ay
    fz = az
    v = airspeed
    if not math.isfinite(v) and s[S_AS_N] > 0.5 and 0.0 <= t - s[S_AS_T] <= c.aiding_timeout_s + gap:
        v = s[S_AS]
    if not c.plain and math.isfinite(v):
        fy = ay - (gz - s[S_BZ]) * v
        fz = az + (gy - s[S_BY]) * v
    if abs(math.sqrt(ax * ax + fy * fy + fz * fz) - c.gravity_m_s2) < c.gate_norm_threshold_m_s2:
        return False, fy, fz
    return True, ay, az


def _hold_across_gap(s, c, t: float, gx: float, gy: float, gz: float, airspeed: float) -> None:
    """Hold the attitude and the filter memory, and go on from this sample without integrating the gap; the
    velocity interval and heading window in progress are broken, so they start again at the next fix."""
    s[S_T] = t
    s[S_N_USED] += 1.0
    _set3(s, S_WX, gx - s[S_BX], gy - s[S_BY], gz - s[S_BZ])
    for i in (S_J_T, S_JX, S_JY, S_JZ, S_GV_N, S_HW_T, S_HWX, S_HWY, S_HWZ, S_HWN, S_HWE, S_HWD, S_PW_T):
        s[i] = 0.0
    _note_airspeed(s, c, t, airspeed)


def _initialise(s, c, t: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                airspeed: float, vn: float, ve: float, vd: float) -> None:
    _reset(s, c, gx, gy, gz, ax, ay, az)
    obs_stop(s, S_OBS)
    s[S_T] = t
    s[S_INIT] = 1.0
    s[S_N_USED] += 1.0
    s[S_N_RESETS] += 1.0
    _set3(s, S_WX, gx - s[S_BX], gy - s[S_BY], gz - s[S_BZ])
    _note_airspeed(s, c, t, airspeed)
    if math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd):
        _set3(s, S_GVN, vn, ve, vd)
        s[S_GV_T] = t
        s[S_GV_N] = 1.0
    _set3(s, S_GAN, 0.0, 0.0, 0.0)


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
        weight = dt / (c.tau_s + dt)  # 1 - k, eq. (8)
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


def _velocity_hold_s(s, c) -> float:
    """How long the gated filter's velocity interval runs on when fixes stop. Before the heading was ever known
    the gated filter is the only attitude there is, and a GNSS dropout is coasted through on the gyro, the
    interval's integral running on, for up to ``hold_gap_s`` (as the velocity observer does): the first fix
    after it closes one long interval, whose ``dv - g T`` is gravity as exactly as a short one's, where the
    raw accelerometer would take in whatever the vehicle was doing (a multicopter's dash: F450/dash/2 1.29 ->
    0.95 deg). Afterwards the observer coasts, and the gated filter's interval ends after ``aiding_timeout_s``
    (on a 2.9-Hz telemetry IMU, which the gyro cannot follow, the accelerometer holds the attitude better:
    the 40-min tlog 3.80 -> 5.84 deg with the coast there too)."""
    return c.hold_gap_s if s[S_HEAD_KNOWN] == 0.0 else c.aiding_timeout_s


def _note_airspeed(s, c, t: float, airspeed: float) -> None:
    """Take in a new airspeed sample: hold the value, low-pass its time derivative."""
    if math.isfinite(airspeed):
        if s[S_AS_N] > 0.5 and t - s[S_AS_T] > 0.0:
            dt_a = t - s[S_AS_T]
            if dt_a <= c.aiding_timeout_s:
                k = dt_a / (c.aiding_accel_tau_s + dt_a)
                s[S_AS_DOT] += k * ((airspeed - s[S_AS]) / dt_a - s[S_AS_DOT])
            else:
                s[S_AS_DOT] = 0.0
        s[S_AS] = airspeed
        s[S_AS_T] = t
        s[S_AS_N] += 1.0


def _bias_at_rest(s, c, dt: float, at_rest: bool) -> None:
    """6a. At rest the bias follows the mean gyro; every estimate is bounded by ``bias_limit_rad_s``."""
    if at_rest:
        kb = dt / (c.bias_rest_tau_s + dt)
        s[S_BX] += kb * (s[S_RGX] - s[S_BX])
        s[S_BY] += kb * (s[S_RGY] - s[S_BY])
        s[S_BZ] += kb * (s[S_RGZ] - s[S_BZ])
    blim = c.bias_limit_rad_s
    s[S_BX] = _clip(s[S_BX], -blim, blim)
    s[S_BY] = _clip(s[S_BY], -blim, blim)
    s[S_BZ] = _clip(s[S_BZ], -blim, blim)


def _heading_from_velocity(s, c, dt_j: float, dvn: float, dve: float, dvd: float) -> bool:
    """2b. Heading from velocity. Over any stretch of time the specific force integrated in NED must equal
    ``dv - g dt``; its horizontal part is a second vector besides gravity, so when the velocity has changed
    enough the heading of ``q_A`` can be measured. The intervals are summed into windows of
    ``heading_window_s``: the same physics holds over the window, and its velocity change stands far above the
    GPS noise (one 5 Hz interval does not). The first window with a horizontal change above
    ``heading_min_dv_m_s`` aligns the heading outright (the gyro's yaw starts at 0 whatever the vehicle's
    heading); later ones correct it with time constant ``heading_aiding_tau_s``. Without this, the heading
    error rotates the subtracted acceleration and leaves a tilt error of about ``(a / g) * heading error``.
    One recovery rule: a window the held attitude does not take onto ``dv - g T`` within three times
    ``heading_min_dv_m_s``, plus ``gnss_max_latency_s`` times the change of acceleration since the previous
    window (what a late fix can shift dv by), makes the heading unknown again (a wrong alignment, a start in a
    turn); the next pair of windows re-aligns the whole attitude by TRIAD."""
    if c.heading_min_dv_m_s <= 0.0:  # switched off: the gyro's heading is taken as it is
        s[S_HEAD_KNOWN] = 1.0
        return False
    s[S_HWX] += s[S_JX]
    s[S_HWY] += s[S_JY]
    s[S_HWZ] += s[S_JZ]
    s[S_HWN] += dvn
    s[S_HWE] += dve
    s[S_HWD] += dvd
    s[S_HW_T] += dt_j
    limit = c.heading_min_dv_m_s
    # Without airspeed (no course will align the heading soon: a hover may never) a horizontal change the GNSS
    # noise explains is none: the window's dv has sqrt(2) sigma_v of noise per axis, and twice that is the
    # test (a Rayleigh false alarm of 14 %: a skip costs gyro time, a missed acceleration tilts the filter;
    # three times missed the F450's dashes, 0.61 -> 0.99 deg). With airspeed the course aligns the heading
    # within a second of 5 m/s, and the floor only let a take-off's acceleration through (0.34 -> 0.47 deg).
    moved = limit / 3.0
    if s[S_AS_N] < 0.5:
        moved = max(moved, SKIP_NOISE_SIGMAS * SQRT2 * c.gnss_vel_sigma_m_s)
    skip = s[S_HEAD_KNOWN] < 0.5 and s[S_HWN] * s[S_HWN] + s[S_HWE] * s[S_HWE] > moved * moved
    if s[S_HW_T] < c.heading_window_s:
        return skip
    mx, my, mz = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[S_HWX], s[S_HWY], s[S_HWZ])
    ex = s[S_HWN]
    ey = s[S_HWE]
    ez = s[S_HWD] - c.gravity_m_s2 * s[S_HW_T]
    window = s[S_HW_T]
    # While the heading is unknown it is aligned from this window alone when the tilt is right (the window
    # then matches dv - g T once turned about the vertical), else from two windows by TRIAD, tilt and all
    big = ex * ex + ey * ey >= limit * limit and mx * mx + my * my >= limit * limit
    dpsi = math.atan2(mx * ey - my * ex, mx * ex + my * ey) if big else 0.0
    tol = 3.0 * limit
    if s[S_PW_T] > 0.0:  # a late fix shifts a window's dv by the latency times the change of acceleration
        dan = ex / window - s[S_PRN] / s[S_PW_T]
        dae = ey / window - s[S_PRE] / s[S_PW_T]
        dad = ez / window - s[S_PRD] / s[S_PW_T]
        tol += c.gnss_max_latency_s * math.sqrt(dan * dan + dae * dae + dad * dad)
    if s[S_HEAD_KNOWN] > 0.5 and not _consistent_after_yaw(mx, my, mz, ex, ey, ez, 0.0, tol):
        # the one recovery rule of the aided filter: the attitude held no longer takes this window's specific
        # force onto dv - g T (a wrong alignment, a start in a turn): the heading is unknown again, and the
        # next pair of windows aligns the whole attitude by TRIAD (-1: lost, not yet found)
        s[S_HEAD_KNOWN] = -1.0
    if s[S_HEAD_KNOWN] > 0.5 and ex * ex + ey * ey >= 9.0 * limit * limit and abs(dpsi) < HEADING_CONFIRM_RAD:
        s[S_HEAD_CONF] += 1.0
    if s[S_HEAD_KNOWN] < 0.5:
        s[S_HEAD_CONF] = 0.0
    unknown = s[S_HEAD_KNOWN] < 0.5
    # the Gaussian sum owns a never-aligned heading while the tilt is right; a window no yaw can match says the
    # tilt is wrong too, and the pair of windows aligns the whole attitude by TRIAD
    gsf_owns = _gsf_owns_heading(s, c) and _consistent_after_yaw(mx, my, mz, ex, ey, ez, dpsi,
                                                                   _window_tolerance(c))
    alone = big and _consistent_after_yaw(mx, my, mz, ex, ey, ez, dpsi, limit) and not gsf_owns
    found, dpsi_triad = _align_from_windows(s, c, not (unknown and alone) and not gsf_owns)  # moves window on
    if found and unknown:
        s[S_HEAD_KNOWN] = 1.0
        return False
    if found:
        dpsi = dpsi_triad
    elif not big or (unknown and not alone):
        return skip
    if s[S_HEAD_KNOWN] > 0.5 and not found:
        # the measurement's noise falls with the acceleration (information ~ a_h^2): the time constant is
        # heading_aiding_tau_s at heading_aiding_ref_accel_m_s2 and scales with (a_ref / a_h)^2
        a_h2 = max((ex * ex + ey * ey) / (window * window), 1e-6)
        tau_h = c.heading_aiding_tau_s * c.heading_aiding_ref_accel_m_s2 * c.heading_aiding_ref_accel_m_s2 / a_h2
        dpsi *= window / (tau_h + window)
    if s[S_HEAD_KNOWN] < -0.5:  # re-aligned from this window alone: the statistics forget the wrong attitude
        s[S_PLIN] = 0.0
    s[S_HEAD_KNOWN] = 1.0
    _turn_a_about_down(s, dpsi)
    return False


def _turn_a_about_down(s, dpsi: float) -> None:
    """``q_A`` turned by ``dpsi`` (rad) about NED z: a heading correction that leaves the tilt as it is."""
    half = 0.5 * dpsi
    _set_q(s, S_AW, *renormalize(*multiply(math.cos(half), 0.0, 0.0, math.sin(half),
                                           s[S_AW], s[S_AX], s[S_AY], s[S_AZ])))


def _consistent_after_yaw(mx: float, my: float, mz: float, ex: float, ey: float, ez: float, dpsi: float,
                          limit: float) -> bool:
    """Whether the window's specific force in NED, turned by ``dpsi`` about the vertical, matches ``dv - g T``
    within ``limit`` (m/s): only then is the tilt right and the heading alone to be aligned."""
    cp = math.cos(dpsi)
    sp = math.sin(dpsi)
    rx = cp * mx - sp * my - ex
    ry = sp * mx + cp * my - ey
    rz = mz - ez
    return rx * rx + ry * ry + rz * rz < limit * limit


def _unit_cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float):
    """``a x b`` and its norm."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz)


def _triad(r1x: float, r1y: float, r1z: float, r2x: float, r2y: float, r2z: float,
           m1x: float, m1y: float, m1z: float, m2x: float, m2y: float, m2z: float):
    """TRIAD: the rotation (a quaternion) taking the pair ``m1, m2`` onto ``r1, r2``, exact along ``r1``."""
    n1 = math.sqrt(r1x * r1x + r1y * r1y + r1z * r1z)
    k1 = math.sqrt(m1x * m1x + m1y * m1y + m1z * m1z)
    ax, ay, az = r1x / n1, r1y / n1, r1z / n1
    bx, by, bz = m1x / k1, m1y / k1, m1z / k1
    cx, cy, cz, cn = _unit_cross(ax, ay, az, r2x, r2y, r2z)
    dx, dy, dz, dn = _unit_cross(bx, by, bz, m2x, m2y, m2z)
    cx, cy, cz, dx, dy, dz = cx / cn, cy / cn, cz / cn, dx / dn, dy / dn, dz / dn
    ex, ey, ez, _ = _unit_cross(ax, ay, az, cx, cy, cz)
    fx, fy, fz, _ = _unit_cross(bx, by, bz, dx, dy, dz)
    # R = [a c e] [b d f]^T
    r00 = ax * bx + cx * dx + ex * fx
    r01 = ax * by + cx * dy + ex * fy
    r02 = ax * bz + cx * dz + ex * fz
    r10 = ay * bx + cy * dx + ey * fx
    r11 = ay * by + cy * dy + ey * fy
    r12 = ay * bz + cy * dz + ey * fz
    r20 = az * bx + cz * dx + ez * fx
    r21 = az * by + cz * dy + ez * fy
    r22 = az * bz + cz * dz + ez * fz
    return _matrix_to_quat(r00, r01, r02, r10, r11, r12, r20, r21, r22)


def _matrix_to_quat(r00: float, r01: float, r02: float, r10: float, r11: float, r12: float, r20: float,
                    r21: float, r22: float):
    """A rotation matrix as a unit quaternion (Shepperd's method: the largest of the four squares first)."""
    tr = r00 + r11 + r22
    if tr > r00 and tr > r11 and tr > r22:
        w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
        k = 0.25 / w
        return normalize(w, (r21 - r12) * k, (r02 - r20) * k, (r10 - r01) * k)
    if r00 >= r11 and r00 >= r22:
        x = 0.5 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        k = 0.25 / x
        return normalize((r21 - r12) * k, x, (r01 + r10) * k, (r02 + r20) * k)
    if r11 >= r22:
        y = 0.5 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        k = 0.25 / y
        return normalize((r02 - r20) * k, (r01 + r10) * k, y, (r12 + r21) * k)
    z = 0.5 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
    k = 0.25 / z
    return normalize((r10 - r01) * k, (r02 + r20) * k, (r12 + r21) * k, z)


def _restart_from(s, c, aw: float, ax: float, ay: float, az: float) -> None:
    """The gated filter restarts from the inclination ``q_A`` given (an alignment from velocity): the low-pass
    primed with gravity, the gate open, as at initialisation (tau ramps up again)."""
    _set_q(s, S_AW, aw, ax, ay, az)
    gx, gy, gz = rotate_body_to_earth(aw, -ax, -ay, -az, 0.0, 0.0, -c.gravity_m_s2)
    _prime_low_pass(s, gx, gy, gz)
    for i in (S_GATED, S_GATED_T, S_CRX, S_CRY, S_NERR):
        s[i] = 0.0


def _triad_dv_limit(s, c) -> float:
    """How much two heading windows' velocity changes must differ for a TRIAD: ``heading_min_dv_m_s``; and, for
    a heading never aligned (the Gaussian sum's case: there is no hurry, and one false alignment is the whole
    start), at least what the GNSS noise alone gives one time in a thousand. Consecutive windows differ by
    ``v2 - 2 v1 + v0``, ``sqrt(6) sigma_v`` of noise per horizontal axis; its length exceeds 3.72 of that with
    probability 1e-3 (Rayleigh). A heading lost in flight or being corrected keeps the plain limit: the floor
    there held the 2.9-Hz 40-min tlog off its autopilot (3.80 -> 4.61 deg)."""
    if abs(s[S_HEAD_KNOWN]) < 0.5:
        return max(c.heading_min_dv_m_s, RAYLEIGH_999 * SQRT6 * c.gnss_vel_sigma_m_s)
    return c.heading_min_dv_m_s


def _align_from_windows(s, c, allowed: bool):
    """2c. Attitude from two heading windows. Over each window ``q_A`` takes the specific force integrated in
    I onto ``dv - g T`` in NED, exactly; two windows whose accelerations differ give the whole of ``q_A``,
    tilt and heading, by TRIAD, whatever attitude the filter holds (a start in a turn takes the apparent
    vertical). The windows must differ by ``heading_min_dv_m_s`` over a window (the sine of their angle at
    least ``heading_min_dv_m_s / (heading_window_s g)``). While the heading is not known the solution is
    taken whole (the low-pass primed with gravity, the gate opened); afterwards its heading is the heading
    measurement, unaffected by the filter's own tilt error. Moves the current window to the previous one;
    solves only when ``allowed``. Returns (found, heading difference about NED z, rad)."""
    g = c.gravity_m_s2
    mx, my, mz = s[S_HWX], s[S_HWY], s[S_HWZ]
    rn, re, rd = s[S_HWN], s[S_HWE], s[S_HWD] - g * s[S_HW_T]
    found = False
    dpsi = 0.0
    if allowed and s[S_PW_T] > 0.0:
        pn, pe, pd = s[S_PRN], s[S_PRE], s[S_PRD]
        _cx, _cy, _cz, sin_ab = _unit_cross(pn, pe, pd, rn, re, rd)
        norms = math.sqrt((pn * pn + pe * pe + pd * pd) * (rn * rn + re * re + rd * rd))
        _dx, _dy, _dz, sin_m = _unit_cross(s[S_PMX], s[S_PMY], s[S_PMZ], mx, my, mz)
        # each direction is known to about heading_min_dv_m_s / |r| (rad): the angle between the two windows
        # must stand above that of the shorter one (a near-weightless window has almost no direction)
        r_min = min(math.sqrt(pn * pn + pe * pe + pd * pd), math.sqrt(rn * rn + re * re + rd * rd))
        limit = _triad_dv_limit(s, c)
        if r_min > limit and sin_ab > norms * limit / r_min and sin_m > 0.0:
            found = True
            aw, ax, ay, az = _triad(pn + rn, pe + re, pd + rd, rn, re, rd,
                                    s[S_PMX] + mx, s[S_PMY] + my, s[S_PMZ] + mz, mx, my, mz)
            if s[S_HEAD_KNOWN] < 0.5:
                if s[S_HEAD_KNOWN] < -0.5:  # re-aligned: the statistics forget the wrong attitude
                    s[S_PLIN] = 0.0
                _restart_from(s, c, aw, ax, ay, az)
            else:  # the twist about NED z of the rotation from the current q_A to the solution
                dw, _x, _y, dz = multiply(aw, ax, ay, az, s[S_AW], -s[S_AX], -s[S_AY], -s[S_AZ])
                dpsi = 2.0 * math.atan(dz / dw) if dw != 0.0 else math.pi
                # its information grows with the squared difference of the two windows' accelerations
                t_a = s[S_PW_T]
                t_b = s[S_HW_T]
                da2 = (pn / t_a - rn / t_b) ** 2 + (pe / t_a - re / t_b) ** 2
                a_ref = c.heading_aiding_ref_accel_m_s2
                tau_h = c.heading_aiding_tau_s * a_ref * a_ref / max(da2, 1e-6)
                dpsi *= t_b / (tau_h + t_b)
    _set3(s, S_PMX, mx, my, mz)
    _set3(s, S_PRN, rn, re, rd)
    s[S_PW_T] = s[S_HW_T]
    for i in (S_HWX, S_HWY, S_HWZ, S_HWN, S_HWE, S_HWD, S_HW_T):
        s[i] = 0.0
    return found, dpsi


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
    if w2 < c.turn_min_rate_rad_s * c.turn_min_rate_rad_s:
        s[S_TURN_T] = 0.0
        return False
    dgx = gx - s[S_RGX]
    dgy = gy - s[S_RGY]
    dgz = gz - s[S_RGZ]
    # not steady: the rate moves by more than 20 % of itself, beyond what the gyro noise measured at rest makes
    # of a sample (S_NGYR is the mean square over two axes; 5.4 times the mean square over three is chi-square's
    # 99.9 % point)
    if dgx * dgx + dgy * dgy + dgz * dgz > 0.04 * w2 + 8.1 * s[S_NGYR]:
        s[S_TURN_T] = 0.0
        return False
    ax = s[S_RAX]
    ay = s[S_RAY]
    az = s[S_RAZ]
    a = math.sqrt(ax * ax + ay * ay + az * az)
    if a < g * (1.0 + c.turn_consistency):  # about wings level: the accelerometer is right as it is
        s[S_TURN_T] = 0.0
        return False
    w = math.sqrt(w2)
    cos_axis = -(wx * ax + wy * ay + wz * az) / (w * a)  # cosine between the rate axis and the "down" of f
    sign = 1.0
    if cos_axis < 0.0:  # a left turn: the rate points up
        sign = -1.0
        cos_axis = -cos_axis
    if abs(cos_axis - g / a) > c.turn_consistency:
        s[S_TURN_T] = 0.0
        return False
    s[S_TURN_T] += dt
    if s[S_TURN_T] < c.turn_min_duration_s:  # a turn is steady for a while: a hand or a gust is not
        return False
    s[S_TDX] = sign * wx / w
    s[S_TDY] = sign * wy / w
    s[S_TDZ] = sign * wz / w
    return True


def _rest_detect(s, c, t: float, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                 accel_ok: bool) -> bool:
    """Rest: gyro and accelerometer steady around their means over ``rest_window_s``, the mean specific force
    gravity alone, aiding (when there is any) showing no motion, and the vertical not turning; for
    ``rest_min_duration_s``. Returns True at rest (the bias may then be learnt from the mean gyro)."""
    g = c.gravity_m_s2
    blim = c.bias_limit_rad_s
    kr = dt / (c.rest_window_s + dt)
    s[S_RGX] += kr * (gx - s[S_RGX])
    s[S_RGY] += kr * (gy - s[S_RGY])
    s[S_RGZ] += kr * (gz - s[S_RGZ])
    dgx = gx - s[S_RGX]
    dgy = gy - s[S_RGY]
    dgz = gz - s[S_RGZ]
    still = (dgx * dgx + dgy * dgy + dgz * dgz) < c.rest_gyro_threshold_rad_s * c.rest_gyro_threshold_rad_s
    still = still and abs(s[S_RGX]) < blim and abs(s[S_RGY]) < blim and abs(s[S_RGZ]) < blim
    dax = 0.0
    day = 0.0
    if accel_ok:
        s[S_RAX] += kr * (ax - s[S_RAX])
        s[S_RAY] += kr * (ay - s[S_RAY])
        s[S_RAZ] += kr * (az - s[S_RAZ])
        dax = ax - s[S_RAX]
        day = ay - s[S_RAY]
        daz = az - s[S_RAZ]
        still = still and (dax * dax + day * day + daz * daz) < c.rest_accel_threshold_m_s2 ** 2
        # a steady coordinated turn is steady too: at rest the mean specific force is gravity alone
        mean_norm = math.sqrt(s[S_RAX] * s[S_RAX] + s[S_RAY] * s[S_RAY] + s[S_RAZ] * s[S_RAZ])
        still = still and abs(mean_norm - g) < c.rest_accel_threshold_m_s2
    else:
        still = False
    still = still and not _aiding_shows_motion(s, c, t)
    if still:
        _rest_direction_steady(s, c)
    s[S_REST_T] = s[S_REST_T] + dt if still else 0.0
    at_rest = s[S_REST_T] >= c.rest_min_duration_s
    if at_rest:
        _learn_noise(s, dt, dgx * dgx + dgy * dgy, dax * dax + day * day)
        s[S_REST_LAST_T] = t
    return at_rest


def _learn_noise(s, dt: float, gyro_sq: float, accel_sq: float) -> None:
    """At rest the deviations from the rest means are the sensors' white noise: their mean squares over all
    rest time seen (x, y: the tilt axes) give eq. (7)'s ``tau*`` (see :func:`_noise_tau`)."""
    s[S_NOISE_T] += dt
    k = dt / s[S_NOISE_T]
    s[S_NGYR] += k * (gyro_sq - s[S_NGYR])
    s[S_NOISE_DT] += k * (dt - s[S_NOISE_DT])
    s[S_NACC] += k * (accel_sq - s[S_NACC])


def _noise_tau(s, c) -> float:
    """Eq. (7) from the noise measured at rest, ``tau* = V_VRW / (g N_ARW) = sigma_a / (g sigma_g)`` (the
    densities are the per-sample deviations times ``sqrt(T0)``, the same for both sensors, so the rate
    cancels); 0 before ``rest_min_duration_s`` of rest has been seen, or when the noise figures were given
    (then ``tau_min_s`` already holds eq. (7))."""
    if c.noise_known or s[S_NOISE_T] < c.rest_min_duration_s or s[S_NGYR] <= 0.0:
        return 0.0
    return math.sqrt(s[S_NACC] / s[S_NGYR]) / c.gravity_m_s2


def _aiding_shows_motion(s, c, t: float) -> bool:
    """A vehicle that airspeed or GPS shows moving is not at rest (a shallow turn keeps |f| near g)."""
    vmax = c.rest_max_speed_m_s
    if s[S_AS_N] > 0.5 and t - s[S_AS_T] <= c.aiding_timeout_s and abs(s[S_AS]) > vmax:
        return True
    return s[S_GV_N] > 0.5 and t - s[S_GV_T] <= c.aiding_timeout_s and (
        s[S_GVN] * s[S_GVN] + s[S_GVE] * s[S_GVE] + s[S_GVD] * s[S_GVD]) > vmax * vmax


def _rest_direction_steady(s, c) -> None:
    """The vertical must not turn while the gyro mean is learnt: a slow, smooth rotation (a vehicle settling
    on its gear, a hand tilting a board) passes the steadiness tests, but it turns the accelerometer mean too.
    Restarts the rest period when the mean has turned by more than ``rest_max_tilt_change_rad``."""
    if s[S_REST_T] <= 0.0:
        _set3(s, S_RA0X, s[S_RAX], s[S_RAY], s[S_RAZ])
        return
    cx = s[S_RAY] * s[S_RA0Z] - s[S_RAZ] * s[S_RA0Y]
    cy = s[S_RAZ] * s[S_RA0X] - s[S_RAX] * s[S_RA0Z]
    cz = s[S_RAX] * s[S_RA0Y] - s[S_RAY] * s[S_RA0X]
    dot = s[S_RAX] * s[S_RA0X] + s[S_RAY] * s[S_RA0Y] + s[S_RAZ] * s[S_RA0Z]
    if math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), dot) > c.rest_max_tilt_change_rad:
        _set3(s, S_RA0X, s[S_RAX], s[S_RAY], s[S_RAZ])
        s[S_REST_T] = 0.0


def _gyro_path(s, dt: float, gx: float, gy: float, gz: float):
    """1. ``q_I <- q_I * exp((omega - b) dt / 2)``; returns q_I and the bias-corrected rates. Across an IMU gap
    the rate goes linearly from the previous sample's (``gap_share``), as in the velocity observer."""
    wx = gx - s[S_BX]
    wy = gy - s[S_BY]
    wz = gz - s[S_BZ]
    k, s[S_PDT] = gap_share(s[S_PDT], dt)
    dw, dx, dy, dz = rotation_vector_to_quat((wx + k * (s[S_WX] - wx)) * dt, (wy + k * (s[S_WY] - wy)) * dt,
                                             (wz + k * (s[S_WZ] - wz)) * dt)
    iw, ix, iy, iz = renormalize(*multiply(s[S_IW], s[S_IX], s[S_IY], s[S_IZ], dw, dx, dy, dz))
    _set_q(s, S_IW, iw, ix, iy, iz)
    _set3(s, S_WX, wx, wy, wz)
    return iw, ix, iy, iz, wx, wy, wz


def _gyro_only(s, c, qw: float, qx: float, qy: float, qz: float, dt: float, at_rest: bool, status: int) -> int:
    """End a step without an accelerometer correction: the propagated attitude, the rest bias."""
    _set_q(s, S_QW, *normalize(qw, qx, qy, qz))
    _bias_at_rest(s, c, dt, at_rest)
    return status


def _velocity_interval(s, c, vn: float, ve: float, vd: float):
    """2a. Velocity (GPS) aiding without differentiation: between two velocity samples the specific force
    integrated in I equals ``q_A^-1 (dv - g dt)``; so the gravity part over the interval is known, and the
    low-pass takes one step per velocity sample with that interval's mean. Returns (skip, mean gravity part
    of the specific force in I)."""
    dt_j = s[S_J_T]
    dvn = vn - s[S_GVN]
    dve = ve - s[S_GVE]
    _gsf_heading(s, c, dt_j, vn, ve)
    skip = _heading_from_velocity(s, c, dt_j, dvn, dve, vd - s[S_GVD])
    if s[S_HEAD_KNOWN] < 0.5:
        # Heading not known yet: the horizontal velocity change cannot be placed in our frame, so only the
        # vertical part is compensated (a sustained horizontal acceleration keeps the interval out, above)
        dvn = 0.0
        dve = 0.0
    dvx, dvy, dvz = rotate_body_to_earth(s[S_AW], -s[S_AX], -s[S_AY], -s[S_AZ], dvn, dve, vd - s[S_GVD])
    return skip, (s[S_JX] - dvx) / dt_j, (s[S_JY] - dvy) / dt_j, (s[S_JZ] - dvz) / dt_j


def _gsf_owns_heading(s, c) -> bool:
    """Without airspeed (a multicopter: no course to start from) a heading never aligned comes from the
    Gaussian sum (estimator/yaw_gsf.py), not from one pair of heading windows."""
    return c.heading_min_dv_m_s > 0.0 and s[S_AS_N] < 0.5 and abs(s[S_HEAD_KNOWN]) < 0.5


def _gsf_heading(s, c, dt_j: float, vn: float, ve: float) -> None:
    """2b'. While the heading has never been aligned (and no airspeed gives a course), every fix goes into the
    Gaussian sum of yaw hypotheses, each with its own tilt error: before a heading the gated filter can only
    hold the accelerometer's vertical, a multicopter's thrust axis. Once the composite yaw is known to
    ``GSF_YAW_SIGMA_OK_RAD`` and the last two heading windows agree with it, ``q_A`` is turned by it and its
    tilt corrected, the gated filter restarts from that and the heading is known and confirmed (the velocity
    observer starts at the next fix)."""
    b = S_GSF
    if not _gsf_owns_heading(s, c):
        gsf_stop(s, b)
        return
    g = c.gravity_m_s2
    if not gsf_active(s, b):
        gsf_start(s, b, vn, ve, c.gnss_vel_sigma_m_s, g * math.sin(GSF_TILT_SIGMA_RAD))
        _set_q(s, b + G_AW, s[S_AW], s[S_AX], s[S_AY], s[S_AZ])
        return
    # the gated filter's corrections since the last fix (a rotation in NED) moved its horizontal specific force
    dw, dx, dy, _ = multiply(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[b + G_AW], -s[b + G_AW + 1], -s[b + G_AW + 2],
                             -s[b + G_AW + 3])
    sign = 2.0 if dw >= 0.0 else -2.0
    gsf_shift_tilt(s, b, -g * sign * dy, g * sign * dx)
    _set_q(s, b + G_AW, s[S_AW], s[S_AX], s[S_AY], s[S_AZ])
    mn, me, _md = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[S_JX], s[S_JY], s[S_JZ])
    gsf_fix(s, b, c, mn, me, dt_j, vn, ve)
    psi, var = gsf_yaw(s, b)
    if var >= GSF_YAW_SIGMA_OK_RAD * GSF_YAW_SIGMA_OK_RAD:
        return
    aw, ax, ay, az = _gsf_attitude(s, g, psi)
    if _windows_agree(s, c, aw, ax, ay, az):
        _restart_from(s, c, aw, ax, ay, az)
        s[S_HEAD_KNOWN] = 1.0
        s[S_HEAD_CONF] = 1.0
        gsf_stop(s, b)


def _gsf_attitude(s, g: float, psi: float):
    """``q_A`` as the Gaussian sum has it: turned by its yaw ``psi`` about NED z, then by the tilt its weighted
    tilt state leaves (``b = g (-e_E, e_N)``, so ``e = (b_E, -b_N) / g``)."""
    bn, be = gsf_tilt(s, S_GSF, psi)
    half = 0.5 * psi
    aw, ax, ay, az = multiply(math.cos(half), 0.0, 0.0, math.sin(half), s[S_AW], s[S_AX], s[S_AY], s[S_AZ])
    tw, tx, ty, tz = rotation_vector_to_quat(be / g, -bn / g, 0.0)
    return renormalize(*multiply(tw, tx, ty, tz, aw, ax, ay, az))


def _window_tolerance(c) -> float:
    """How far a heading window's specific force may miss its ``dv - g T`` and still agree: ``heading_min_dv_m_s``,
    and at least what the GNSS noise alone gives one time in a thousand (``dv`` has ``sqrt(2) sigma_v`` per axis;
    the 99.9 % point of a 3-D Gaussian's length is 4.03 sigma)."""
    return max(c.heading_min_dv_m_s, CHI3_999 * SQRT2 * c.gnss_vel_sigma_m_s)


def _windows_agree(s, c, aw: float, ax: float, ay: float, az: float) -> bool:
    """Whether each of the last two heading windows, its specific force seen through the attitude ``q_A``
    would take, matches its ``dv - g T`` within :func:`_window_tolerance`. A start in a manoeuvre (the
    accelerometer's vertical 20 deg off in a circle) can give the Gaussian sum a wrong tilt, and two windows
    whose accelerations differ show it (one alone does not: a rotation about its own vector)."""
    if s[S_PW_T] < c.heading_window_s or s[S_HW_T] < 0.5 * c.heading_window_s:
        return False
    limit = _window_tolerance(c)
    px, py, pz = rotate_body_to_earth(aw, ax, ay, az, s[S_PMX], s[S_PMY], s[S_PMZ])
    if not _consistent_after_yaw(px, py, pz, s[S_PRN], s[S_PRE], s[S_PRD], 0.0, limit):
        return False
    mx, my, mz = rotate_body_to_earth(aw, ax, ay, az, s[S_HWX], s[S_HWY], s[S_HWZ])
    return _consistent_after_yaw(mx, my, mz, s[S_HWN], s[S_HWE], s[S_HWD] - c.gravity_m_s2 * s[S_HW_T], 0.0,
                                 limit)


def _fix_timeout(s, c) -> float:
    """The longest interval between two fixes inside one course window (s): ``aiding_timeout_s``, or
    :data:`FIX_TIMEOUT_PERIODS` fix intervals when that is longer (a 1-Hz receiver)."""
    return max(c.aiding_timeout_s, FIX_TIMEOUT_PERIODS * s[S_FIX_DT])


def _take_fix(s, t: float, vn: float, ve: float, vd: float) -> None:
    """The fix becomes the interval's start; the acceleration since the previous one is kept for a start of
    the velocity observer (the fix is late by the latency, and in a dash that is what its velocity is off by)."""
    dt = t - s[S_GV_T]
    if s[S_GV_N] > 0.5 and dt > 0.0:
        _set3(s, S_GAN, (vn - s[S_GVN]) / dt, (ve - s[S_GVE]) / dt, (vd - s[S_GVD]) / dt)
        # the fix interval: a mean that a dropout's long interval moves by a quarter of one interval only
        if s[S_FIX_DT] <= 0.0:
            s[S_FIX_DT] = dt
        else:
            s[S_FIX_DT] += 0.25 * (min(dt, 2.0 * s[S_FIX_DT]) - s[S_FIX_DT])
    _set3(s, S_GVN, vn, ve, vd)
    s[S_GV_T] = t
    s[S_GV_N] += 1.0
    for i in (S_JX, S_JY, S_JZ, S_J_T):
        s[i] = 0.0


def _compensated_force(s, c, t: float, dt: float, gx: float, gy: float, gz: float, wx: float, wy: float,
                       wz: float, ax: float, ay: float, az: float, accel_ok: bool):
    """2b. Without velocity: the specific force less the airspeed's kinematic acceleration
    ``dV/dt x + omega x (V, 0, 0) = (dV/dt, r V, -q V)``, or, unaided in a steady turn, gravity along the
    rotation axis. Returns the vector (body frame) and the Status bits saying which. Below
    ``COURSE_MIN_SPEED_M_S`` the airspeed compensates nothing: the vehicle is not yet flying where it points, and
    a pitot's reading there is its noise (15 Pa of dynamic pressure at 5 m/s), whose derivative is several m/s^2
    (the c172x waiting on the runway: 2.4 deg of tilt error at rest with GNSS, 7.8 without; 0.3 with this rule)."""
    if s[S_AS_N] > 0.5 and t - s[S_AS_T] <= c.aiding_timeout_s and abs(s[S_AS]) >= COURSE_MIN_SPEED_M_S:
        v = s[S_AS]
        return ax - s[S_AS_DOT], ay - wz * v, az + wy * v, ST_AIDED_AIRSPEED
    g = c.gravity_m_s2
    if c.turn_vertical and accel_ok and _steady_turn_vertical(s, c, g, gx, gy, gz, dt):
        return s[S_TDX] * -g, s[S_TDY] * -g, s[S_TDZ] * -g, ST_TURN
    return ax, ay, az, 0


def _adapt_tau(s, c, dt: float, ex: float, ey: float, ez: float, wx: float, wy: float, wz: float) -> float:
    """4. Adaptive tau from the RMS linear acceleration and body rate over ``stats_window_s``."""
    g = c.gravity_m_s2
    kd = dt / (c.stats_window_s + dt)
    ezg = ez + g
    s[S_PLIN] += kd * (ex * ex + ey * ey + ezg * ezg - s[S_PLIN])
    s[S_PGYR] += kd * (wx * wx + wy * wy + wz * wz - s[S_PGYR])
    kg = dt / (c.gate_window_s + dt)
    s[S_GGYR] += kg * (wx * wx + wy * wy + wz * wz - s[S_GGYR])
    tau = c.tau_s
    if c.adaptive_tau:
        tau = math.sqrt(math.sqrt(s[S_PLIN]) * c.adapt_gain_s / (g * (math.sqrt(s[S_PGYR]) + c.adapt_rate_floor_rad_s)))
        tau = _clip(tau, min(max(c.tau_min_s, _noise_tau(s, c)), c.tau_max_s), c.tau_max_s)
    tau = min(tau, c.startup_tau_s + s[S_ELAPSED])  # fast convergence at start-up
    s[S_TAU] = tau
    return tau


def _prime_low_pass(s, lx: float, ly: float, lz: float) -> None:
    _set3(s, S_LX, lx, ly, lz)
    _set3(s, S_MX, lx, ly, lz)
    _set3(s, S_VX, 0.0, 0.0, 0.0)
    s[S_LP_INIT] = 1.0


def _low_pass(s, tau: float, dt: float, lx: float, ly: float, lz: float) -> None:
    """3. The specific force in I, low-passed by a 2nd-order Butterworth (cut-off sqrt(2) / tau), state-variable
    form, backward Euler."""
    if s[S_LP_INIT] < 0.5:  # a state set by hand: prime the low-pass with this sample
        _prime_low_pass(s, lx, ly, lz)
    om = SQRT2 / tau
    den = 1.0 + SQRT2 * om * dt + om * om * dt * dt
    k2 = dt * om * om
    s[S_VX] = (s[S_VX] + k2 * (lx - s[S_LX])) / den
    s[S_VY] = (s[S_VY] + k2 * (ly - s[S_LY])) / den
    s[S_VZ] = (s[S_VZ] + k2 * (lz - s[S_LZ])) / den
    s[S_LX] += dt * s[S_VX]
    s[S_LY] += dt * s[S_VY]
    s[S_LZ] += dt * s[S_VZ]


def _vertical_of(s, lx: float, ly: float, lz: float):
    """A vector in I seen in NED through q_A: its unit vector, norm, and the tilt ``phi`` from the plumb line."""
    ux, uy, uz = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], lx, ly, lz)
    un = math.sqrt(ux * ux + uy * uy + uz * uz)
    if un < 1e-9:
        return 0.0, 0.0, -1.0, un, 0.0
    ux /= un
    uy /= un
    uz /= un
    return ux, uy, uz, un, _tilt_angle(math.sqrt(ux * ux + uy * uy), -uz)


def _aided_norm_mean_s(c) -> float:
    """Velocity-aided, the norm test's mean runs over the interval means ``(J - dv) / T``: each carries the
    GNSS velocity noise differenced, ``sqrt(2) sigma_v / T`` (2 m/s^2 at 5 Hz and 0.3 m/s), which would hold the
    gate closed in a hover. Their mean over ``T_m`` telescopes to ``(v - mean v) / T_m``, noise about
    ``sigma_v / T_m``: ``T_m`` is chosen so that this is a quarter of ``gate_norm_threshold_m_s2`` (its mean
    absolute value, 0.8 of that, stays under the recovery rule's half of the threshold)."""
    return max(NORM_MEAN_S, 4.0 * c.gnss_vel_sigma_m_s / c.gate_norm_threshold_m_s2)


def _norm_test(s, c, dt: float, lx: float, ly: float, lz: float, mean_s: float = NORM_MEAN_S) -> None:
    """The gate's norm test: the mean over ``gate_window_s`` of ``| |m| - g |``, ``m`` the specific force ``l``
    in I averaged over ``mean_s`` (``NORM_MEAN_S``: vibration averages out of ``m``, a manoeuvre does not; in I,
    rotation does not shrink it; velocity-aided, :func:`_aided_norm_mean_s`)."""
    km = dt / (mean_s + dt)
    s[S_MX] += km * (lx - s[S_MX])
    s[S_MY] += km * (ly - s[S_MY])
    s[S_MZ] += km * (lz - s[S_MZ])
    m = math.sqrt(s[S_MX] * s[S_MX] + s[S_MY] * s[S_MY] + s[S_MZ] * s[S_MZ])
    kq = dt / (c.gate_window_s + dt)
    s[S_RAWN] += kq * (abs(m - c.gravity_m_s2) - s[S_RAWN])


def _gate(s, c, dt: float, un: float, phi: float, crx: float, cry: float, lx: float, ly: float,
          lz: float, turn: bool, aided: bool, gyro_err_rate: float):
    """5. Gate: prolonged acceleration -> gyro only, with the recovery rule (module docstring). Returns
    (gated, recovery, restarted): ``restarted`` when the low-pass was restarted from this sample. ``aided``
    (velocity-aided) picks the norm statistic (:func:`_norm_error`)."""
    kg = dt / (c.gate_window_s + dt)
    s[S_NERR] += kg * (abs(un - c.gravity_m_s2) - s[S_NERR])
    gated = s[S_GATED] > 0.5
    recovery = False
    restarted = False
    if not c.gate_enabled:
        gated = False
    elif turn:  # the steady turn's vertical is gravity by its own test, whatever the estimate says
        if gated:
            _restart_low_pass(s, lx, ly, lz)
            restarted = True
            recovery = True
        gated = False
    elif gated:
        gated, recovery, restarted = _gate_reopen(s, c, dt, phi, lx, ly, lz, aided, gyro_err_rate)
    else:
        s[S_CRX] += kg * (crx - s[S_CRX])
        s[S_CRY] += kg * (cry - s[S_CRY])
        if s[S_ELAPSED] <= 3.0 * c.gate_window_s:
            # converging (three windows after a start): the correction rate and the filtered norm are not yet
            # meaningful, the measured norm is. Once converged the low-pass averages zero-mean accelerations
            # (a hand's) out, and its norm is the test: the measured norm would close it on every shake.
            gated = s[S_RAWN] > c.gate_norm_threshold_m_s2
        else:
            gated = (math.sqrt(s[S_CRX] * s[S_CRX] + s[S_CRY] * s[S_CRY]) > _gate_rate_threshold(s, c)
                     or _norm_error(s, aided) > c.gate_norm_threshold_m_s2)
    if not gated:  # (so a gate that closes starts counting from 0)
        s[S_GATED_T] = 0.0
        s[S_GATED_ERR] = 0.0
        if s[S_GATED] > 0.5:
            s[S_CRX] = 0.0
            s[S_CRY] = 0.0
    s[S_GATED] = 1.0 if gated else 0.0
    return gated, recovery, restarted


def _gate_rate_threshold(s, c) -> float:
    """The most correction rate the gyro's own errors can need (rad/s): ``gate_rate_threshold_rad_s``, the bound
    of the bias estimate (a bias learnt at rest is known to 0.01 deg/s, so the bound also covers a scale error at
    an aircraft's rates), or, when larger, the scale error's ``imu_scale_error`` times the RMS body rate over
    ``gate_window_s`` (the correction rate's own window): 1 % of a hand's 400 deg/s is 4 deg/s. On the bias
    bound alone the gate closed there (BROAD's fast trials with the gyro 1 % off) and, the hand never still,
    stayed closed for 110 s while the tilt followed the gyro 88 deg away."""
    return max(c.gate_rate_threshold_rad_s, c.imu_scale_error * math.sqrt(s[S_GGYR]))


def _restart_low_pass(s, lx: float, ly: float, lz: float) -> None:
    """The low-pass restarts from this sample, as at start-up (tau ramping up again from ``startup_tau_s``)."""
    _prime_low_pass(s, lx, ly, lz)
    s[S_ELAPSED] = 0.0
    s[S_PLIN] = 0.0
    s[S_NERR] = 0.0


def _norm_error(s, aided: bool) -> float:
    """The gate's norm statistic once converged: unaided, the low-pass's norm (the measured one would close the
    gate on every shake of a hand, which the low-pass averages out). Velocity-aided, the smaller of that and the
    intervals' mean over :func:`_aided_norm_mean_s`: each alone fails somewhere. The low-pass takes each
    interval's ``sqrt(2) sigma_v / T`` of differenced-fix noise at a share that grows with the fix rate (at 10
    Hz its mean ``| |l| - g |`` alone closed the gate on the ground: the suite's F450/hover/2, 0.69 m/s^2 against
    0.16 at 5 Hz, threshold 0.5); the intervals' mean, before a heading, holds every horizontal acceleration
    (alone, it kept the gate closed 11 % of the 2.9-Hz 40-min tlog instead of 8 %: 3.80 -> 3.97 deg)."""
    return min(s[S_RAWN], s[S_NERR]) if aided else s[S_NERR]


def _gate_reopen(s, c, dt: float, phi: float, lx: float, ly: float, lz: float, aided: bool,
                 gyro_err_rate: float):
    """The closed gate reopens when the filtered vertical agrees with the gyro's again and the measured specific
    force is near g (unaided, the low-pass's norm too; aided, :func:`_norm_error` is at most the measured one,
    so that is all it asks). The recovery rule ends it otherwise, in two ways: the measured specific force has
    been near g for a window (the acceleration is over, but the low-pass still remembers it: it restarts from
    this sample); or, unaided, the gyro alone is predicted to have become the worse estimate. Its error grows by
    ``gyro_err_rate`` (the bias's sigma plus ``imu_scale_error`` times the rate); the low-pass's tilt error is at
    most ``sqrt(2 e / g)`` for its norm error ``e = | |l| - g |`` (a horizontal acceleration ``a`` makes
    ``e = a^2 / (2 g)`` and a tilt of ``a / g``; a vertical one, no tilt). Then the gate reopens on the low-pass's
    vertical as it is: a hand that never holds still, a gyro worse than ``imu_scale_error`` says (BROAD with
    the gyro 2 % off: the gate closed in the fast trials for 110 s). Velocity-aided the low-pass runs on the
    intervals' means, whose norm error carries the differenced fixes' noise: no bound on a tilt there."""
    s[S_GATED_T] += dt
    s[S_GATED_ERR] += dt * gyro_err_rate
    gated = True
    recovery = False
    restarted = False
    half = 0.5 * c.gate_norm_threshold_m_s2
    near_g = s[S_RAWN] < half
    if phi < c.gate_resume_angle_rad and near_g and (aided or s[S_NERR] < half):
        gated = False
    elif near_g and s[S_GATED_T] > c.gate_window_s:
        gated = False
        restarted = True
        recovery = True
        _restart_low_pass(s, lx, ly, lz)
    elif not aided and s[S_GATED_ERR] > math.sqrt(2.0 * s[S_NERR] / c.gravity_m_s2):
        gated = False
        recovery = True
    return gated, recovery, restarted


def _correct(s, c, dt: float, tau: float, ux: float, uy: float, uz: float, phi: float, crx: float, cry: float,
             at_rest: bool, qw: float, qx: float, qy: float, qz: float) -> None:
    """Rotate q_A so that the filtered vertical ``u`` lies on the plumb line, and (6b) integrate the
    correction rate into the gyro bias."""
    s[S_WEIGHT] = dt / (tau + dt)
    sxy = math.sqrt(ux * ux + uy * uy)
    if sxy <= 1e-12:
        return
    # the rotation by phi about (-uy, ux, 0) / sxy: with sxy = sin(phi) and -uz = cos(phi) its half-angle
    # terms are cos(phi/2) = sqrt((1 + cos(phi)) / 2) and sin(phi/2) / sin(phi) = 1 / (2 cos(phi/2))
    ch = math.sqrt(0.5 * (1.0 - uz))
    if ch > 0.1:
        sh = 0.5 / ch
    else:  # near a half turn: the direct form is the accurate one
        ch = math.cos(0.5 * phi)
        sh = math.sin(0.5 * phi) / sxy
    _set_q(s, S_AW, *renormalize(*multiply(ch, -uy * sh, ux * sh, 0.0, s[S_AW], s[S_AX], s[S_AY], s[S_AZ])))
    # 6b. bias in motion: integral of the correction rate, expressed in the body frame
    if not at_rest and c.bias_motion_tau_s > 0.0:
        rbx, rby, rbz = rotate_body_to_earth(qw, -qx, -qy, -qz, crx, cry, 0.0)
        kb = dt / (c.bias_motion_tau_s + dt)
        s[S_BX] -= kb * rbx
        s[S_BY] -= kb * rby
        s[S_BZ] -= kb * rbz


def _gated_update(s, c, t: float, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                  accel_ok: bool, airspeed: float, vn: float, ve: float, vd: float) -> int:
    """The default filter (see the module docstring, steps 1-6)."""
    status = ST_INITIALISED
    s[S_ELAPSED] += dt
    at_rest = _rest_detect(s, c, t, dt, gx, gy, gz, ax, ay, az, accel_ok)
    if at_rest:
        status |= ST_AT_REST
    pwx, pwy, pwz = s[S_WX], s[S_WY], s[S_WZ]
    iw, ix, iy, iz, wx, wy, wz = _gyro_path(s, dt, gx, gy, gz)
    qw, qx, qy, qz = multiply(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], iw, ix, iy, iz)
    if gsf_active(s, S_GSF):
        gsf_step_error(s, S_GSF, dt, (wx - pwx) ** 2 + (wy - pwy) ** 2 + (wz - pwz) ** 2,
                       (ax - s[S_PFX]) ** 2 + (ay - s[S_PFY]) ** 2 + (az - s[S_PFZ]) ** 2)
    _set3(s, S_PFX, ax, ay, az)

    # 2. aiding: remove the known kinematic acceleration from the specific force
    _note_airspeed(s, c, t, airspeed)
    new_fix = math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd)
    velocity_aided = s[S_GV_N] > 0.5 and t - s[S_GV_T] <= _velocity_hold_s(s, c)
    dt_lp = dt  # the step of the low-pass (and of everything after it)
    skip = False
    if velocity_aided:
        # every sample counts in the interval's integral, weightless ones too (the integral is dv - g T, and a
        # sample left out would shorten T: a zero-g push-over would read as a vertical acceleration)
        jx, jy, jz = rotate_body_to_earth(iw, ix, iy, iz, ax, ay, az)
        s[S_JX] += jx * dt
        s[S_JY] += jy * dt
        s[S_JZ] += jz * dt
        s[S_J_T] += dt
        status |= ST_AIDED_VELOCITY
        if not new_fix or s[S_J_T] <= 0.0:
            return _gyro_only(s, c, qw, qx, qy, qz, dt, at_rest, status)
        dt_lp = s[S_J_T]
        skip, lx, ly, lz = _velocity_interval(s, c, vn, ve, vd)
    else:
        fx, fy, fz, how = _compensated_force(s, c, t, dt, gx, gy, gz, wx, wy, wz, ax, ay, az, accel_ok)
        status |= how
        lx, ly, lz = rotate_body_to_earth(iw, ix, iy, iz, fx, fy, fz)
    if new_fix:
        _take_fix(s, t, vn, ve, vd)
    if skip:
        return _gyro_only(s, c, qw, qx, qy, qz, dt, at_rest, status)

    f_norm = math.sqrt(lx * lx + ly * ly + lz * lz)
    turn = (status & ST_TURN) != 0
    if accel_ok:  # the compensated specific force; in a steady turn the accelerometer itself (the turn's
        # vertical has the norm g by construction)
        if turn:
            _norm_test(s, c, dt_lp, *rotate_body_to_earth(iw, ix, iy, iz, ax, ay, az))
        elif velocity_aided:
            _norm_test(s, c, dt_lp, lx, ly, lz, _aided_norm_mean_s(c))
        else:
            _norm_test(s, c, dt_lp, lx, ly, lz)
    if not ((accel_ok or velocity_aided) and f_norm > c.min_accel_norm_m_s2):
        return _gyro_only(s, c, qw, qx, qy, qz, dt, at_rest, status | ST_ACCEL_UNUSABLE)

    # instantaneous disagreement between measured and predicted vertical (diagnostic)
    ex, ey, ez = rotate_body_to_earth(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], lx, ly, lz)
    s[S_TILT_ERR] = _tilt_angle(math.sqrt(ex * ex + ey * ey) / f_norm, -ez / f_norm)
    tau = _adapt_tau(s, c, dt_lp, ex, ey, ez, wx, wy, wz)
    _low_pass(s, tau, dt_lp, lx, ly, lz)
    ux, uy, uz, un, phi = _vertical_of(s, s[S_LX], s[S_LY], s[S_LZ])
    if un < 1e-9:
        return _gyro_only(s, c, qw, qx, qy, qz, dt, at_rest, status | ST_ACCEL_UNUSABLE)
    # correction rate vector (NED, horizontal): axis (-uy, ux, 0) / sxy, angle phi per step
    sxy = math.sqrt(ux * ux + uy * uy)
    crx = -phi * uy / sxy / dt_lp if sxy > 1e-12 else 0.0
    cry = phi * ux / sxy / dt_lp if sxy > 1e-12 else 0.0
    gyro_err_rate = 0.0  # what the closed gate's recovery rule needs, unaided (_gate_reopen)
    if s[S_GATED] > 0.5 and not velocity_aided:
        gyro_err_rate = _bias_sigma(s, c, t) + c.imu_scale_error * math.sqrt(wx * wx + wy * wy + wz * wz)
    gated, recovery, restarted = _gate(s, c, dt_lp, un, phi, crx, cry, lx, ly, lz, turn, velocity_aided,
                                       gyro_err_rate)
    if recovery:
        status |= ST_RECOVERY
    if gated:
        status |= ST_GATED
    else:
        status |= ST_ACCEL_USED
        if restarted:
            ux, uy, uz, un, phi = _vertical_of(s, lx, ly, lz)
        _correct(s, c, dt_lp, tau, ux, uy, uz, phi, crx, cry, at_rest, qw, qx, qy, qz)
    _bias_at_rest(s, c, dt, at_rest)
    _set_q(s, S_QW, *renormalize(*multiply(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], iw, ix, iy, iz)))
    return status


def _course_window(s, c, t: float, dt: float, ax: float, ay: float, az: float, vn: float, ve: float, vd: float,
                   fix: bool) -> None:
    """The course alignment's window (a wing-borne vehicle, observer not running): the specific force is
    integrated in I from one fix on; a fix at least ``COURSE_WINDOW_S`` later, faster than
    ``COURSE_MIN_SPEED_M_S``, closes it and :func:`_align_on_course` starts the observer; otherwise (or when the
    fixes stop for :func:`_fix_timeout`) a new window opens at the fix."""
    if s[S_CW_OPEN] > 0.5:
        jx, jy, jz = rotate_body_to_earth(s[S_IW], s[S_IX], s[S_IY], s[S_IZ], ax, ay, az)
        s[S_CWX] += jx * dt
        s[S_CWY] += jy * dt
        s[S_CWZ] += jz * dt
        s[S_CW_T] += dt
    if not fix or s[S_FIX_LATE] > 0.0:  # a fix that arrived in an IMU gap has no time good enough to align on
        return
    fresh = s[S_CW_OPEN] > 0.5 and t - s[S_CW_FIX_T] <= _fix_timeout(s, c)
    if (fresh and s[S_CW_T] >= COURSE_WINDOW_S and vn * vn + ve * ve > COURSE_MIN_SPEED_M_S * COURSE_MIN_SPEED_M_S
            and _align_on_course(s, c, t, vn, ve, vd)):
        s[S_CW_OPEN] = 0.0
        return
    if not fresh or s[S_CW_T] >= COURSE_WINDOW_S:
        _set3(s, S_CWX, 0.0, 0.0, 0.0)
        _set3(s, S_CWN, vn, ve, vd)
        s[S_CW_T] = 0.0
        s[S_CW_OPEN] = 1.0
    s[S_CW_FIX_T] = t


def _bias_sigma(s, c, t: float) -> float:
    """How well the gated filter knows the gyro bias (1 sigma per axis, rad/s), for the velocity observer's
    start and the closed gate's predicted gyro error. After a rest, the bias is the mean gyro over it: the
    sample noise measured there over the samples averaged (the rest time, at most the bias's averaging time
    ``bias_rest_tau_s``), plus the bias random walk ``gyro_bias_walk_rad_s_sqrt_s`` since the rest ended; never
    more than the prior ``gyro_bias_sigma_rad_s`` (at most a third of ``bias_limit_rad_s``), which is all it
    knows without a rest (a start in flight)."""
    prior = c.gyro_bias_sigma_rad_s  # coefficients() bounds it by a third of bias_limit_rad_s
    if s[S_NOISE_T] <= 0.0:
        return prior
    averaged = min(s[S_NOISE_T], c.bias_rest_tau_s)
    var = 0.5 * s[S_NGYR] * s[S_NOISE_DT] / averaged
    var += c.gyro_bias_walk_rad_s_sqrt_s * c.gyro_bias_walk_rad_s_sqrt_s * max(t - s[S_REST_LAST_T], 0.0)
    return min(math.sqrt(var), prior)


def _align_on_course(s, c, t: float, vn: float, ve: float, vd: float) -> bool:
    """Align ``q_A`` from the closed course window and start the observer. Over the window ``q_A`` takes the
    specific force integrated in I onto ``dv - g T`` (eq. 9): that fixes the attitude up to a turn about that
    vector, and the turn is chosen so that the vehicle flies without sideslip: the velocity lies in the body
    x-z plane, nose forward (a wing-borne vehicle in coordinated flight, whatever its angle of attack; see
    ``COURSE_MIN_SPEED_M_S`` for the wind). The gated filter's own vertical is the other estimate of the tilt:
    when the two agree within the window's sigma (a take-off from rest, level flight) the gated filter's, the
    longer average, is kept, known to about their difference, and only the heading is taken from the course
    (turned about the vertical, zero sideslip again); when they do not (a start in a turn, where it began from
    the apparent vertical) the window's is taken. False when no turn gives zero sideslip."""
    g = c.gravity_m_s2
    en, ee, ed = vn - s[S_CWN], ve - s[S_CWE], vd - s[S_CWD] - g * s[S_CW_T]
    e_norm = math.sqrt(en * en + ee * ee + ed * ed)
    speed = math.sqrt(vn * vn + ve * ve + vd * vd)
    if e_norm < 1e-9 or speed < 1e-9:
        return False
    un, ue, ud = en / e_norm, ee / e_norm, ed / e_norm
    # the velocity; the offline backward pass runs with airspeed and velocity negated, the nose against it
    sign = 1.0 if s[S_AS] >= 0.0 else -1.0
    wn, we, wd = sign * vn / speed, sign * ve / speed, sign * vd / speed
    aw, axq, ayq, azq = _onto(s[S_AW], s[S_AX], s[S_AY], s[S_AZ], s[S_CWX], s[S_CWY], s[S_CWZ], un, ue, ud)
    # the window's direction is known to two fixes' noise (the vertical's, twice the horizontal, dominating) over
    # its length: near weightlessness (a push-over) that is the larger term
    tilt_sigma = max(COURSE_TILT_SIGMA_RAD, 2.0 * SQRT2 * c.gnss_vel_sigma_m_s / e_norm)
    # the gated filter's vertical against the window's: the angle between the two attitudes' plumb lines
    _, px, py, _ = multiply(aw, axq, ayq, azq, s[S_AW], -s[S_AX], -s[S_AY], -s[S_AZ])  # NED: q_A,w q_A^-1
    tilt_diff = 2.0 * math.asin(min(1.0, math.sqrt(px * px + py * py)))
    gated_agrees = tilt_diff < tilt_sigma
    if gated_agrees:
        aw, axq, ayq, azq = s[S_AW], s[S_AX], s[S_AY], s[S_AZ]
        un, ue, ud = 0.0, 0.0, 1.0
    qa = _no_sideslip_turn(s, aw, axq, ayq, azq, un, ue, ud, wn, we, wd)
    if qa[0] > 1.5:
        return False
    _restart_from(s, c, qa[0], qa[1], qa[2], qa[3])  # the gated filter too, as after a TRIAD alignment
    s[S_PLIN] = 0.0
    qw, qx, qy, qz = renormalize(*multiply(qa[0], qa[1], qa[2], qa[3], s[S_IW], s[S_IX], s[S_IY], s[S_IZ]))
    _set_q(s, S_QW, qw, qx, qy, qz)
    wt = s[S_CW_T]
    # agreeing, the gated tilt is known to about the difference (never better than a confirmed alignment's)
    start_sigma = max(O_START_TILT_SIGMA_RAD, tilt_diff) if gated_agrees else min(tilt_sigma, 0.5)
    obs_start(s, S_OBS, c, t, qw, qx, qy, qz, s[S_BX], s[S_BY], s[S_BZ], vn, ve, vd, start_sigma,
              0.5 * c.gnss_max_latency_s, (vn - s[S_CWN]) / wt, (ve - s[S_CWE]) / wt, (vd - s[S_CWD]) / wt,
              _bias_sigma(s, c, t))
    s[S_HEAD_KNOWN] = 1.0
    return True


def _no_sideslip_turn(s, aw: float, axq: float, ayq: float, azq: float, un: float, ue: float, ud: float,
                      wn: float, we: float, wd: float):
    """``q_A`` turned about the unit vector ``u`` (NED) so that the velocity direction ``w`` lies in the body x-z
    plane with the nose forward; the first element is 2.0 when no turn does that."""
    bw, bx, by, bz = multiply(aw, axq, ayq, azq, s[S_IW], s[S_IX], s[S_IY], s[S_IZ])
    y0n, y0e, y0d = rotate_body_to_earth(bw, bx, by, bz, 0.0, 1.0, 0.0)
    x0n, x0e, x0d = rotate_body_to_earth(bw, bx, by, bz, 1.0, 0.0, 0.0)
    uw = un * wn + ue * we + ud * wd
    uy = un * y0n + ue * y0e + ud * y0d
    kn, ke, kd, _ = _unit_cross(un, ue, ud, y0n, y0e, y0d)  # u x y0
    # w . y(phi) = a cos(phi) + b sin(phi) + c, y(phi) = Rot(u, phi) y0 (Rodrigues)
    a_c = wn * y0n + we * y0e + wd * y0d - uy * uw
    b_c = wn * kn + we * ke + wd * kd
    c_c = uy * uw
    r_ab = math.sqrt(a_c * a_c + b_c * b_c)
    if r_ab < 0.2 or abs(c_c) > r_ab:
        return 2.0, 0.0, 0.0, 0.0
    base = math.atan2(b_c, a_c)
    spread = math.acos(-c_c / r_ab)
    jn, je, jd, _ = _unit_cross(un, ue, ud, x0n, x0e, x0d)  # u x x0
    ux = un * x0n + ue * x0e + ud * x0d
    phi = 0.0
    best = -2.0
    for cand in (base + spread, base - spread):  # of the two, the one with the nose forward
        co = math.cos(cand)
        si = math.sin(cand)
        along = (wn * (x0n * co + jn * si + un * ux * (1.0 - co)) + we * (x0e * co + je * si + ue * ux * (1.0 - co))
                 + wd * (x0d * co + jd * si + ud * ux * (1.0 - co)))
        if along > best:
            best = along
            phi = cand
    h = 0.5 * phi
    sh = math.sin(h)
    return renormalize(*multiply(math.cos(h), un * sh, ue * sh, ud * sh, aw, axq, ayq, azq))


def _onto(aw: float, ax: float, ay: float, az: float, mx: float, my: float, mz: float, un: float, ue: float,
          ud: float):
    """``q_A`` turned by the smallest rotation that takes ``q_A m`` onto the unit vector ``u``."""
    pn, pe, pd = rotate_body_to_earth(aw, ax, ay, az, mx, my, mz)
    cn, ce, cd, sin_n = _unit_cross(pn, pe, pd, un, ue, ud)
    cos_n = pn * un + pe * ue + pd * ud
    if sin_n < 1e-12:
        return aw, ax, ay, az
    h = 0.5 * math.atan2(sin_n, cos_n)
    sh = math.sin(h) / sin_n
    return renormalize(*multiply(math.cos(h), cn * sh, ce * sh, cd * sh, aw, ax, ay, az))


def _observer_step(s, c, t: float, dt: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                   vn: float, ve: float, vd: float, status: int) -> int:
    """The velocity observer beside the gated filter (estimator/velocity_observer.py). It starts at a fix once
    the gated filter has aligned the heading, from the gated filter's attitude and bias; while it runs, the
    output attitude and bias are its own and the gated filter is slaved to them (``q_A = q_obs q_I^-1``), so
    either can carry on when the other stops. Through a GNSS dropout it coasts on the gyro (far better than
    the accelerometer in a manoeuvre); it stops when no fix has arrived for ``hold_gap_s`` (the gated filter
    goes on alone) or when its fixes stay rejected (then the heading is marked lost, the gated
    filter re-aligns it by TRIAD and the observer restarts from that)."""
    b = S_OBS
    fix = math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd)
    if obs_active(s, b):
        obs_propagate(s, b, c, t, dt, gx, gy, gz, ax, ay, az)
        if fix:
            obs_fix(s, b, c, t, vn, ve, vd, s[S_FIX_LATE])
            if not obs_active(s, b):
                s[S_HEAD_KNOWN] = -1.0
                s[S_HEAD_CONF] = 0.0
        elif t - s[S_GV_T] > c.hold_gap_s:
            obs_stop(s, b)
    elif s[S_AS_N] > 0.5 and c.heading_min_dv_m_s > 0.0:  # wing-borne: the course is the better first heading
        _course_window(s, c, t, dt, ax, ay, az, vn, ve, vd, fix)
    elif fix and c.heading_min_dv_m_s > 0.0:
        if s[S_HEAD_KNOWN] > 0.5 and s[S_HEAD_CONF] > 0.5:
            obs_start(s, b, c, t, s[S_QW], s[S_QX], s[S_QY], s[S_QZ], s[S_BX], s[S_BY], s[S_BZ], vn, ve, vd,
                      O_START_TILT_SIGMA_RAD, 0.5 * c.gnss_max_latency_s, s[S_GAN], s[S_GAE], s[S_GAD],
                      _bias_sigma(s, c, t))
    return _observer_output(s, status)


def _observer_output(s, status: int) -> int:
    """While the observer runs, the output attitude and bias are its own and the gated filter's ``q_A`` is
    slaved to it."""
    b = S_OBS
    if not obs_active(s, b):
        return status
    qw, qx, qy, qz = s[b + O_QW], s[b + O_QW + 1], s[b + O_QW + 2], s[b + O_QW + 3]
    _set_q(s, S_QW, qw, qx, qy, qz)
    _set_q(s, S_AW, *renormalize(*multiply(qw, qx, qy, qz, s[S_IW], -s[S_IX], -s[S_IY], -s[S_IZ])))
    _set3(s, S_BX, s[b + O_BX], s[b + O_BX + 1], s[b + O_BX + 2])
    return status | ST_OBSERVER


def record(s, c, i: int, q_out, rates_out, bias_out, diag_out) -> None:
    """Row ``i`` of the batch outputs from the state after a step: attitude, body rates, bias and the
    diagnostics (status bits, accel weight, tilt error, tau). One function for both batch paths."""
    wx, wy, wz = output_rates(s, c)
    qw, qx, qy, qz = output_quat(s, c, wx, wy, wz)
    q_out[i, 0] = qw
    q_out[i, 1] = qx
    q_out[i, 2] = qy
    q_out[i, 3] = qz
    rates_out[i, 0] = wx
    rates_out[i, 1] = wy
    rates_out[i, 2] = wz
    bias_out[i, 0] = s[S_BX]
    bias_out[i, 1] = s[S_BY]
    bias_out[i, 2] = s[S_BZ]
    diag_out[i, 0] = s[S_STATUS]
    diag_out[i, 1] = s[S_WEIGHT]
    diag_out[i, 2] = s[S_TILT_ERR]
    diag_out[i, 3] = s[S_TAU]


def run_batch(s, c, t, gyro, accel, airspeed, vel, q_out, rates_out, bias_out, diag_out) -> None:
    """The batch loop of :func:`gyrovert.estimator.estimate` (compiled; Python runs the same steps in batch.py)."""
    for i in range(t.shape[0]):
        step(s, c, t[i], gyro[i, 0], gyro[i, 1], gyro[i, 2], accel[i, 0], accel[i, 1], accel[i, 2],
             airspeed[i], vel[i, 0], vel[i, 1], vel[i, 2])
        record(s, c, i, q_out, rates_out, bias_out, diag_out)


def output_rates(s, c):
    """The body rates a step returns (bias-corrected): what the returned attitude turns with. Over the rotating
    Earth (a latitude given, the observer running) that is the rate against NED, the gyro's less the NED frame's
    own (theory eq. 15), so that the heading stage and the output's prediction integrate what the attitude did."""
    wx, wy, wz = s[S_WX], s[S_WY], s[S_WZ]
    if c.inv_earth_radius_m > 0.0 and obs_active(s, S_OBS):
        nx, ny, nz = navigation_rate_body(s, S_OBS, c)
        return wx - nx, wy - ny, wz - nz
    return wx, wy, wz


def output_quat(s, c, wx: float, wy: float, wz: float):
    """The attitude a step returns: the state's, predicted forward over the IMU's declared output delay with
    the step's bias-corrected rate ``w`` (:func:`output_rates`), ``q exp(omega d / 2)`` (theory sec. 7), so that
    it is the attitude at the time of the motion the sample's time stamp stands for, not ``d`` before it. The
    state itself is not moved: every later step integrates from the sample's own attitude."""
    qw, qx, qy, qz = s[S_QW], s[S_QX], s[S_QY], s[S_QZ]
    d = c.imu_delay_s
    if d <= 0.0:
        return qw, qx, qy, qz
    dw, dx, dy, dz = rotation_vector_to_quat(wx * d, wy * d, wz * d)
    pw, px, py, pz = multiply(qw, qx, qy, qz, dw, dx, dy, dz)
    return renormalize(pw, px, py, pz)


def attitude_tuple(s, c, t: float, sigma: float):
    """What an :class:`~estimator.Attitude` holds after a step, in the layout of ``gyrovert.estimator.types`` (R_*)."""
    wx, wy, wz = output_rates(s, c)
    qw, qx, qy, qz = output_quat(s, c, wx, wy, wz)
    roll, pitch, yaw = to_euler(qw, qx, qy, qz)
    return (t if math.isfinite(t) else s[S_T], qw, qx, qy, qz, roll, pitch, yaw,
            wx, wy, wz, int(s[S_STATUS]), s[S_WEIGHT], s[S_TILT_ERR], s[S_BX], s[S_BY], s[S_BZ],
            sigma, int(s[S_N_USED]), int(s[S_N_SKIPPED]), int(s[S_N_RESETS]), s[S_TAU])


def step_attitude(s, c, t: float, gx: float, gy: float, gz: float, ax: float, ay: float, az: float,
                  airspeed: float, vn: float, ve: float, vd: float, sigma: float):
    """One streaming step and its :func:`attitude_tuple` (so the compiled path returns plain Python values)."""
    step(s, c, t, gx, gy, gz, ax, ay, az, airspeed, vn, ve, vd)
    return attitude_tuple(s, c, t, sigma)
