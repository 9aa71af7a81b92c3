"""Heading from GNSS velocity without a heading to start from: a Gaussian sum of small Kalman filters, one per
yaw hypothesis (theory sec. 6; the same idea as PX4's and ArduPilot's ``EKFGSF_yaw``, here at the GNSS rate).

Why: a vehicle with GNSS velocity but no magnetometer and no airspeed (a multicopter) must learn its heading
from how the measured velocity follows the integrated specific force. One large manoeuvre gives it at once,
but a hover in gusts gives only small accelerations, each well inside the GNSS noise; an alignment from one
pair of windows then turns on noise (50 deg off in the suite's F450 hover). Here every fix weighs every
hypothesis by how well it predicted the fix, so small accelerations add up, noise does not, and the heading
is taken only once the sum says it is known to ``GSF_YAW_SIGMA_OK_RAD``.

Each model ``i`` holds ``(vn, ve, psi, bn, be)``: the horizontal velocity (m/s, NED), the yaw (rad) by which the
gated filter's ``q_A`` must be turned about NED z, and the horizontal specific force (m/s^2) the gated tilt's
error leaves out, with its 5 x 5 covariance and a weight. Why the tilt: before any heading the gated filter can
only hold the accelerometer's vertical, and a multicopter's accelerometer points along its thrust, leant off
the vertical by what its position hold asks (up to 10 deg in the suite's F450 hovers, 1.7 m/s^2: more than the
accelerations the yaw is read from); a sum that takes the gated tilt as right then settles late, or on a wrong
yaw. Between two fixes the specific force integrated in I, seen in NED through ``q_A`` (``m``, m/s), turned by
``psi``, moves the velocity: ``v += Rz(psi) m_h + b T`` (gravity has no horizontal part); what the gated
filter corrected in between is taken off every ``b`` (:func:`gsf_shift_tilt`). Noise, all from the sensors' or
the gated filter's own numbers (theory sec. 6, eq. 12):

* the horizontal specific force is off by ``g sin(2 deg)`` (the velocity observer's start tilt sigma) beyond
  what ``b`` holds: ``(sigma_a T)^2``;
* the yaw and the tilt drift with the gyro's bias, known to ``gyro_bias_sigma_rad_s`` before any rest (at most
  a third of ``bias_limit_rad_s``, as for the velocity observer's start): ``(sigma_b T)^2`` and ``(g sigma_b T)^2``;
* a fix has ``gnss_vel_sigma_m_s`` of noise plus its latency's uncertainty (half ``gnss_max_latency_s``)
  times the acceleration.

Everything is scalar arithmetic on the flat state vector ``s`` from offset ``b`` (the block ``gsf`` in
:data:`gyrovert.estimator.kernel.STATE_LAYOUT`), so the numba path compiles the same text.
"""

from __future__ import annotations

import math

from .velocity_observer import O_START_TILT_SIGMA_RAD

GSF_MODELS = 5
"""Yaw hypotheses, spread evenly over the circle (PX4's and ArduPilot's choice: with a start sigma of half
their spacing, 36 deg, each model's linearisation holds over its share)."""
GSF_TILT_SIGMA_RAD = math.radians(10.0)
"""The gated tilt's error when the sum starts, as a horizontal specific-force error ``g sin`` of it (theory
sec. 6): before any heading the gated filter holds the accelerometer's vertical, which in a multicopter is its
thrust axis, leant off the vertical by what its position hold asks (the suite's F450 hovers lean 2-10 deg)."""
G_ACTIVE = 0
G_N = 1  # fixes fused since the start
G_AW = 2  # the gated filter's q_A at the last fix (4 slots): its corrections since then shift every tilt state
G_QT = 6  # attitude variance the interval's IMU steps added (rad^2): gsf_step_error
G_QF = 7  # velocity variance the interval's IMU steps added (m^2/s^2)
G_M = 8  # first model; each has G_STRIDE slots
G_X = 5  # states per model: vn, ve (m/s), psi (rad), bn, be (m/s^2)
G_VN, G_VE, G_PSI, G_BN, G_BE = range(G_X)
G_P = G_X  # the model's 5 x 5 covariance, row-major
G_W = G_P + G_X * G_X
G_STRIDE = G_W + 1
GSF_SIZE = G_M + GSF_MODELS * G_STRIDE
GSF_YAW_SIGMA_OK_RAD = math.radians(15.0)
"""The composite yaw sigma under which the heading is taken: the accuracy PX4's and ArduPilot's GSF require
before they reset an EKF's yaw from it (and inside the velocity observer's 20-deg start sigma). Half of it
was tried: the heading comes later and the suite's F450 is worse (hover 0.59 -> 0.79 deg)."""


def gsf_active(s, b: int) -> bool:
    return s[b + G_ACTIVE] > 0.5


def gsf_stop(s, b: int) -> None:
    s[b + G_ACTIVE] = 0.0


def gsf_start(s, b: int, vn: float, ve: float, sigma_v: float, sigma_b: float) -> None:
    """Every model at the fix's velocity, the yaws evenly spread, each known to half their spacing; the
    tilt error ``sigma_b`` (m/s^2 of horizontal specific force) alike in all."""
    spacing = 2.0 * math.pi / GSF_MODELS
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        s[m + G_VN] = vn
        s[m + G_VE] = ve
        s[m + G_PSI] = -math.pi + (i + 0.5) * spacing
        s[m + G_BN] = 0.0
        s[m + G_BE] = 0.0
        for k in range(G_X * G_X):
            s[m + G_P + k] = 0.0
        s[m + G_P + 0] = sigma_v * sigma_v
        s[m + G_P + G_X + 1] = sigma_v * sigma_v
        s[m + G_P + 2 * (G_X + 1)] = (0.5 * spacing) ** 2
        s[m + G_P + 3 * (G_X + 1)] = sigma_b * sigma_b
        s[m + G_P + 4 * (G_X + 1)] = sigma_b * sigma_b
        s[m + G_W] = 1.0 / GSF_MODELS
    s[b + G_N] = 0.0
    s[b + G_QT] = 0.0
    s[b + G_QF] = 0.0
    s[b + G_ACTIVE] = 1.0


def gsf_shift_tilt(s, b: int, dbn: float, dbe: float) -> None:
    """The gated filter turned its tilt since the last fix, which moved the horizontal specific force it
    gives by ``(dbn, dbe)`` (m/s^2, NED through ``q_A``): every model's tilt error takes that off, in its own
    yaw."""
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        cp = math.cos(s[m + G_PSI])
        sp = math.sin(s[m + G_PSI])
        s[m + G_BN] -= cp * dbn - sp * dbe
        s[m + G_BE] -= sp * dbn + cp * dbe


def gsf_step_error(s, b: int, dt: float, dw2: float, df2: float) -> None:
    """One IMU step of ``dt`` whose rate and specific force changed by ``sqrt(dw2)`` rad/s and ``sqrt(df2)`` m/s^2
    from the previous sample's: how they went in between is not known, so the step adds up to half their change
    times the step to the attitude and velocity errors (as in the velocity observer). Nothing at 200 Hz; at the
    2.6-Hz IMU of a telemetry log, a manoeuvre's steps are what the interval's specific force is worth. Called
    while the sum runs only (the caller checks, so a step without it costs nothing)."""
    s[b + G_QT] += 0.25 * dt * dt * dw2
    s[b + G_QF] += 0.25 * dt * dt * df2


def gsf_fix(s, b: int, c, mn: float, me: float, dt_j: float, zn: float, ze: float) -> None:
    """One interval: predict every model with the interval's horizontal specific force ``(mn, me)`` (m/s,
    NED through ``q_A``, over ``dt_j`` s), fuse the fix ``(zn, ze)``, and reweigh the models by the fix's
    likelihood under each."""
    a_h = math.sqrt(mn * mn + me * me) / dt_j
    g2 = c.gravity_m_s2 * c.gravity_m_s2
    # the steps' attitude error grows over the interval (its integral: a third of the end's variance times T^2)
    # and stays in the tilt and the yaw after it
    q_v = g2 * (math.sin(O_START_TILT_SIGMA_RAD) ** 2 + s[b + G_QT] / 3.0) * dt_j * dt_j + s[b + G_QF]
    q_psi = (c.gyro_bias_sigma_rad_s * dt_j) ** 2 + s[b + G_QT]
    q_b = g2 * ((c.gyro_bias_sigma_rad_s * dt_j) ** 2 + s[b + G_QT])
    s[b + G_QT] = 0.0
    s[b + G_QF] = 0.0
    r = c.gnss_vel_sigma_m_s ** 2 + (a_h * 0.5 * c.gnss_max_latency_s) ** 2
    total = 0.0
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        _predict(s, m, mn, me, dt_j, q_v, q_psi, q_b)
        total += _update(s, m, zn, ze, r)
    if total > 1e-300 and math.isfinite(total):
        for i in range(GSF_MODELS):
            s[b + G_M + i * G_STRIDE + G_W] /= total
    else:  # every model failed the fix (a glitch): keep the weights as they were, renormalised
        _renormalise(s, b)
    s[b + G_N] += 1.0


def _predict(s, m: int, mn: float, me: float, dt_j: float, q_v: float, q_psi: float, q_b: float) -> None:
    """``v += Rz(psi) m_h + b T``; ``P <- F P F^T + Q`` with ``F = I + [[0, 0, -re, T, 0], [0, 0, rn, 0, T], 0...]``
    (row and column operations on the two velocity rows and columns)."""
    cp = math.cos(s[m + G_PSI])
    sp = math.sin(s[m + G_PSI])
    rn = cp * mn - sp * me
    re = sp * mn + cp * me
    s[m + G_VN] += rn + s[m + G_BN] * dt_j
    s[m + G_VE] += re + s[m + G_BE] * dt_j
    p = m + G_P
    for j in range(G_X):  # rows: F P
        s[p + j] += -re * s[p + 2 * G_X + j] + dt_j * s[p + 3 * G_X + j]
        s[p + G_X + j] += rn * s[p + 2 * G_X + j] + dt_j * s[p + 4 * G_X + j]
    for i in range(G_X):  # columns: (F P) F^T
        s[p + i * G_X] += -re * s[p + i * G_X + 2] + dt_j * s[p + i * G_X + 3]
        s[p + i * G_X + 1] += rn * s[p + i * G_X + 2] + dt_j * s[p + i * G_X + 4]
    s[p] += q_v
    s[p + G_X + 1] += q_v
    s[p + 2 * (G_X + 1)] += q_psi
    s[p + 3 * (G_X + 1)] += q_b
    s[p + 4 * (G_X + 1)] += q_b


def _update(s, m: int, zn: float, ze: float, r: float) -> float:
    """Fuse the fix into model ``m``; returns its weight times the fix's likelihood (the Gaussian density of
    the innovation). ``H = [I2 0]``: ``K = P[:, :2] S^-1``, ``P <- P - K P[:2, :]``."""
    p = m + G_P
    yn = zn - s[m + G_VN]
    ye = ze - s[m + G_VE]
    s00 = s[p] + r
    s01 = s[p + 1]
    s11 = s[p + G_X + 1] + r
    det = s00 * s11 - s01 * s01
    if not (det > 0.0):
        return 0.0
    i00 = s11 / det
    i01 = -s01 / det
    i11 = s00 / det
    nis = yn * (i00 * yn + i01 * ye) + ye * (i01 * yn + i11 * ye)
    w = s[m + G_W] * math.exp(-0.5 * min(nis, 1400.0)) / (2.0 * math.pi * math.sqrt(det))
    for i in range(G_X - 1, -1, -1):  # rows 2-4 first: rows 0 and 1 are what every row's gain is made of
        k0 = s[p + i * G_X] * i00 + s[p + i * G_X + 1] * i01
        k1 = s[p + i * G_X] * i01 + s[p + i * G_X + 1] * i11
        s[m + i] += k0 * yn + k1 * ye
        if i > 1:
            for j in range(i, G_X):
                s[p + i * G_X + j] -= k0 * s[p + j] + k1 * s[p + G_X + j]
    k00 = s[p] * i00 + s[p + 1] * i01
    k01 = s[p] * i01 + s[p + 1] * i11
    k10 = s[p + 1] * i00 + s[p + G_X + 1] * i01
    k11 = s[p + 1] * i01 + s[p + G_X + 1] * i11
    for j in range(G_X - 1, -1, -1):
        r0 = s[p + j]
        r1 = s[p + G_X + j]
        s[p + j] = r0 - (k00 * r0 + k01 * r1)
        s[p + G_X + j] = r1 - (k10 * r0 + k11 * r1)
    for i in range(G_X):  # the lower triangle from the upper
        for j in range(i + 1, G_X):
            s[p + j * G_X + i] = s[p + i * G_X + j]
    s[m + G_PSI] = _wrap(s[m + G_PSI])
    s[m + G_W] = w
    return w


def _renormalise(s, b: int) -> None:
    total = 0.0
    for i in range(GSF_MODELS):
        total += s[b + G_M + i * G_STRIDE + G_W]
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        s[m + G_W] = s[m + G_W] / total if total > 1e-300 else 1.0 / GSF_MODELS


def _wrap(a: float) -> float:
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def gsf_yaw(s, b: int):
    """The composite yaw (rad, the circular weighted mean) and its variance (rad^2): the weighted spread of
    the models about it plus their own variances."""
    sn = 0.0
    cs = 0.0
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        sn += s[m + G_W] * math.sin(s[m + G_PSI])
        cs += s[m + G_W] * math.cos(s[m + G_PSI])
    psi = math.atan2(sn, cs)
    var = 0.0
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        d = _wrap(s[m + G_PSI] - psi)
        var += s[m + G_W] * (d * d + s[m + G_P + 2 * (G_X + 1)])
    return psi, var


def gsf_tilt(s, b: int, psi: float):
    """The weighted mean of the models' tilt errors (m/s^2 of horizontal specific force), each turned from its
    own yaw to the composite ``psi`` (the frame ``q_A`` is in once turned by ``psi``)."""
    bn = 0.0
    be = 0.0
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        d = psi - s[m + G_PSI]
        cd = math.cos(d)
        sd = math.sin(d)
        bn += s[m + G_W] * (cd * s[m + G_BN] - sd * s[m + G_BE])
        be += s[m + G_W] * (sd * s[m + G_BN] + cd * s[m + G_BE])
    return bn, be
