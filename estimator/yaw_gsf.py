"""Heading from GNSS velocity without a heading to start from: a Gaussian sum of small Kalman filters, one per
yaw hypothesis (theory sec. 6; the same idea as PX4's and ArduPilot's ``EKFGSF_yaw``, here at the GNSS rate).

Why: a vehicle with GNSS velocity but no magnetometer and no airspeed (a multicopter) must learn its heading
from how the measured velocity follows the integrated specific force. One large manoeuvre gives it at once,
but a hover in gusts gives only small accelerations, each well inside the GNSS noise; an alignment from one
pair of windows then turns on noise (50 deg off in the suite's F450 hover). Here every fix weighs every
hypothesis by how well it predicted the fix, so small accelerations add up, noise does not, and the heading
is taken only once the sum says it is known to ``GSF_YAW_SIGMA_OK_RAD``.

Each model ``i`` holds ``(vn, ve, psi)``: the horizontal velocity (m/s, NED) and the yaw (rad) by which the
gated filter's ``q_A`` must be turned about NED z, with its 3 x 3 covariance and a weight. Between two fixes
the specific force integrated in I, seen in NED through ``q_A`` (``m``, m/s), turned by ``psi``, moves the
velocity: ``v += Rz(psi) m_h`` (gravity has no horizontal part). Noise, all from the sensors' or the gated
filter's own numbers:

* the horizontal specific force is off by the gated tilt's error: ``g sin(2 deg)`` (the velocity observer's start
  tilt sigma) after an alignment, and up to the apparent horizontal acceleration ``|m_h| / T`` itself while
  it is not compensated (no heading yet), held over the interval: ``(sigma_a T)^2``;
* the yaw drifts with the gyro's bias, known to ``gyro_bias_sigma_rad_s`` before any rest (at most a third of
  ``bias_limit_rad_s``, as for the velocity observer's start): ``(sigma_b T)^2``;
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
G_ACTIVE = 0
G_N = 1  # fixes fused since the start
G_M = 2  # first model; each has G_STRIDE slots
G_VN, G_VE, G_PSI, G_P00, G_P01, G_P02, G_P11, G_P12, G_P22, G_W = range(10)
G_STRIDE = 10
GSF_SIZE = G_M + GSF_MODELS * G_STRIDE
GSF_YAW_SIGMA_OK_RAD = math.radians(15.0)
"""The composite yaw sigma under which the heading is taken: the accuracy PX4's and ArduPilot's GSF require
before they reset an EKF's yaw from it (and inside the velocity observer's 20-deg start sigma). Half of it
was tried: the heading comes later and the suite's F450 is worse (hover 0.59 -> 0.79 deg)."""


def gsf_active(s, b: int) -> bool:
    return s[b + G_ACTIVE] > 0.5


def gsf_stop(s, b: int) -> None:
    s[b + G_ACTIVE] = 0.0


def gsf_start(s, b: int, vn: float, ve: float, sigma_v: float) -> None:
    """Every model at the fix's velocity, the yaws evenly spread, each known to half their spacing."""
    spacing = 2.0 * math.pi / GSF_MODELS
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        s[m + G_VN] = vn
        s[m + G_VE] = ve
        s[m + G_PSI] = -math.pi + (i + 0.5) * spacing
        s[m + G_P00] = sigma_v * sigma_v
        s[m + G_P01] = 0.0
        s[m + G_P02] = 0.0
        s[m + G_P11] = sigma_v * sigma_v
        s[m + G_P12] = 0.0
        s[m + G_P22] = (0.5 * spacing) ** 2
        s[m + G_W] = 1.0 / GSF_MODELS
    s[b + G_N] = 0.0
    s[b + G_ACTIVE] = 1.0


def gsf_fix(s, b: int, c, mn: float, me: float, dt_j: float, zn: float, ze: float) -> None:
    """One interval: predict every model with the interval's horizontal specific force ``(mn, me)`` (m/s,
    NED through ``q_A``, over ``dt_j`` s), fuse the fix ``(zn, ze)``, and reweigh the models by the fix's
    likelihood under each."""
    a_h = math.sqrt(mn * mn + me * me) / dt_j
    sig_a2 = (c.gravity_m_s2 * math.sin(O_START_TILT_SIGMA_RAD)) ** 2 + a_h * a_h
    q_v = sig_a2 * dt_j * dt_j
    q_psi = (c.gyro_bias_sigma_rad_s * dt_j) ** 2
    r = c.gnss_vel_sigma_m_s ** 2 + (a_h * 0.5 * c.gnss_max_latency_s) ** 2
    total = 0.0
    for i in range(GSF_MODELS):
        m = b + G_M + i * G_STRIDE
        _predict(s, m, mn, me, q_v, q_psi)
        total += _update(s, m, zn, ze, r)
    if total > 1e-300 and math.isfinite(total):
        for i in range(GSF_MODELS):
            s[b + G_M + i * G_STRIDE + G_W] /= total
    else:  # every model failed the fix (a glitch): keep the weights as they were, renormalised
        _renormalise(s, b)
    s[b + G_N] += 1.0


def _predict(s, m: int, mn: float, me: float, q_v: float, q_psi: float) -> None:
    cp = math.cos(s[m + G_PSI])
    sp = math.sin(s[m + G_PSI])
    rn = cp * mn - sp * me
    re = sp * mn + cp * me
    s[m + G_VN] += rn
    s[m + G_VE] += re
    # F = [[1, 0, -re], [0, 1, rn], [0, 0, 1]]: P <- F P F^T + Q
    p00, p01, p02 = s[m + G_P00], s[m + G_P01], s[m + G_P02]
    p11, p12, p22 = s[m + G_P11], s[m + G_P12], s[m + G_P22]
    s[m + G_P00] = p00 - 2.0 * re * p02 + re * re * p22 + q_v
    s[m + G_P01] = p01 + rn * p02 - re * p12 - re * rn * p22
    s[m + G_P02] = p02 - re * p22
    s[m + G_P11] = p11 + 2.0 * rn * p12 + rn * rn * p22 + q_v
    s[m + G_P12] = p12 + rn * p22
    s[m + G_P22] = p22 + q_psi


def _update(s, m: int, zn: float, ze: float, r: float) -> float:
    """Fuse the fix into model ``m``; returns its weight times the fix's likelihood (the Gaussian density of
    the innovation)."""
    yn = zn - s[m + G_VN]
    ye = ze - s[m + G_VE]
    s00 = s[m + G_P00] + r
    s01 = s[m + G_P01]
    s11 = s[m + G_P11] + r
    det = s00 * s11 - s01 * s01
    if not (det > 0.0):
        return 0.0
    i00 = s11 / det
    i01 = -s01 / det
    i11 = s00 / det
    nis = yn * (i00 * yn + i01 * ye) + ye * (i01 * yn + i11 * ye)
    w = s[m + G_W] * math.exp(-0.5 * min(nis, 1400.0)) / (2.0 * math.pi * math.sqrt(det))
    # K = P H^T S^-1, H = [I2 0]; rows of P H^T are (p00, p01), (p01, p11), (p02, p12)
    p00, p01, p02 = s[m + G_P00], s[m + G_P01], s[m + G_P02]
    p11, p12, p22 = s[m + G_P11], s[m + G_P12], s[m + G_P22]
    k00 = p00 * i00 + p01 * i01
    k01 = p00 * i01 + p01 * i11
    k10 = p01 * i00 + p11 * i01
    k11 = p01 * i01 + p11 * i11
    k20 = p02 * i00 + p12 * i01
    k21 = p02 * i01 + p12 * i11
    s[m + G_VN] += k00 * yn + k01 * ye
    s[m + G_VE] += k10 * yn + k11 * ye
    s[m + G_PSI] = _wrap(s[m + G_PSI] + k20 * yn + k21 * ye)
    # P <- (I - K H) P
    s[m + G_P00] = p00 - (k00 * p00 + k01 * p01)
    s[m + G_P01] = p01 - (k00 * p01 + k01 * p11)
    s[m + G_P02] = p02 - (k00 * p02 + k01 * p12)
    s[m + G_P11] = p11 - (k10 * p01 + k11 * p11)
    s[m + G_P12] = p12 - (k10 * p02 + k11 * p12)
    s[m + G_P22] = p22 - (k20 * p02 + k21 * p12)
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
        var += s[m + G_W] * (d * d + s[m + G_P22])
    return psi, var
