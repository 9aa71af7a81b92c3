"""The ideal aided filter of one suite run: what the data allow, run by run.

A linear Kalman filter on the error state of a strapdown integration, linearised about the simulator's truth,
that knows the IMU's error model exactly (the preset's 1-sigma values for the biases, the scale factors and the
misalignments, its noise densities and bias instability), the GNSS noise, and each fix's time of validity (no
latency to estimate, no delay). It is fed the run's own drawn sensor errors: the attitude and velocity errors
that the measured IMU samples put into an uncorrected integration, and the fixes' own noise. Its tilt error is
what an estimator that is perfect in every choice it can make would still have on that run: what the errors left
unobservable (or barely) cost. Where it misses the suite's target too, no estimator that is good on average over
the preset can promise it there; where it meets it, the rest is the estimator's.

Model (docs/theory.md sec. 6, eq. 10; the attitude error on the left, ``R_est = (I + [e x]) R``, NED):

* ``e' = R dw``, ``dw = Eg w + bg`` (body; ``Eg`` the gyro's scale and misalignment matrix minus I),
* ``dv' = -[(R f) x] e + R df``, ``df = Ea f + ba``.

State ``[dv (3), e (3), bg (3), Eg (9, row-major), ba (3), Ea (9), dL]``; the parameters are constants but for the
biases' instability (a random walk of the same long-run variance); the angle and velocity random walks are the
process noise. ``dL``, the GNSS latency's error, is a state only when the caller says the filter does not know the
latency (a fix then measures ``dv + a dL``). The transition between fixes is exact to first order, from running
integrals of the truth. Optimistic on purpose: the linearisation point is the truth, no timestamp jitter, a fix
is used at the time it is taken for (no delay); by default also no IMU gaps (the caller can leave a gap's line in
the errors and give its variance) and no latency to estimate. So its numbers are a floor for an estimator, not
a target.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2
from gyrovert.sim.bench.bounds import rotation_matrices, running_integral, skew_array
from gyrovert.sim.sensors.imu_model import ImuErrorModel

__all__ = ["GROUPS", "ideal_tilt_error_deg", "true_errors", "interp_rows"]

GROUPS = ("gyro_bias", "gyro_scale", "gyro_misalignment", "accel_bias", "accel_scale", "accel_misalignment")
"""The error groups the ideal filter can estimate (each is always in the data)."""

_N = 31
_L = 30  # the latency error's index
_START_VELOCITY_M_S = 0.5
_START_TILT_RAD = math.radians(2.0)
_START_HEADING_RAD = math.radians(3.0)


def interp_rows(t_query: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(K, 3) rows of ``x`` (N, 3), sampled at ``t`` (N,), linearly interpolated at ``t_query`` (K,)."""
    return np.column_stack([np.interp(t_query, t, x[:, j]) for j in range(3)])


def _sensitivity(rot: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(N, 3, 12) ``R [I, e_i x_j]``: how a bias and a matrix error (row-major) of a sensor reading ``x`` (N, 3,
    body) enter NED."""
    n = len(x)
    g = np.zeros((n, 3, 12))
    g[:, :, :3] = np.eye(3)
    for i in range(3):
        for j in range(3):
            g[:, i, 3 + 3 * i + j] = x[:, j]
    return rot @ g


def _group_states(group: str) -> list[int]:
    """The state indices of one of :data:`GROUPS`."""
    sensor, kind = group.split("_", 1)
    base = 6 if sensor == "gyro" else 18
    if kind == "bias":
        return [base, base + 1, base + 2]
    diagonal = kind == "scale"
    return [base + 3 + 3 * i + j for i in range(3) for j in range(3) if (i == j) == diagonal]


def _prior(model: ImuErrorModel, groups: set[str], latency_sigma_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Initial variances (31,) and which states are estimated (31,) bool; the latency's only with a sigma > 0."""
    def block(bias: float, scale: float, mis: float) -> list[float]:
        m = np.full((3, 3), mis)
        np.fill_diagonal(m, scale)
        return [bias] * 3 + list(m.ravel())
    sig = np.array([_START_VELOCITY_M_S] * 3 + [_START_TILT_RAD] * 2 + [_START_HEADING_RAD]
                   + block(model.gyro_bias_rad_s, model.gyro_scale_error, model.gyro_misalignment_rad)
                   + block(model.accel_bias_m_s2, model.accel_scale_error, model.accel_misalignment_rad))
    sig = np.append(sig, latency_sigma_s)
    use = np.ones(_N, dtype=bool)
    use[_L] = latency_sigma_s > 0.0
    for g in set(GROUPS) - groups:
        use[_group_states(g)] = False
    return sig ** 2, use


def true_errors(t: np.ndarray, rot: np.ndarray, f_ned: np.ndarray, dw: np.ndarray, df: np.ndarray):
    """The attitude (N, 3) and velocity (N, 3) errors of an uncorrected integration of the measured samples."""
    e = running_integral(t, np.einsum("nij,nj->ni", rot, dw))
    dv = running_integral(t, -np.cross(f_ned, e) + np.einsum("nij,nj->ni", rot, df))
    return e, dv


def ideal_tilt_error_deg(t_s: np.ndarray, q: np.ndarray, gyro_true_rad_s: np.ndarray,
                         specific_force_m_s2: np.ndarray, gyro_error_rad_s: np.ndarray,
                         accel_error_m_s2: np.ndarray, fix_t_s: np.ndarray, fix_error_m_s: np.ndarray,
                         gnss_sigma_m_s: float, model: ImuErrorModel, groups: Iterable[str] = GROUPS,
                         impulses: Iterable[tuple[int, np.ndarray]] = (), fix_assumed_t_s: np.ndarray | None = None,
                         latency_sigma_s: float = 0.0) -> np.ndarray:
    """The ideal filter's tilt error (N,) in degrees at every truth sample.

    ``t_s`` (N,), ``q`` (N, 4) body FRD -> NED, ``gyro_true_rad_s`` and ``specific_force_m_s2`` (N, 3, body) are the
    truth; ``gyro_error_rad_s`` and ``accel_error_m_s2`` (N, 3) the measured minus the true samples; ``fix_t_s``
    (K,) the fixes' times of validity and ``fix_error_m_s`` (K, 3) their NED errors; ``gnss_sigma_m_s`` the
    horizontal noise (vertical twice); ``model`` the preset the errors were drawn from; ``groups`` the error
    groups the filter estimates (:data:`GROUPS`; the others stay in the data and are not modelled); ``impulses``
    (truth index, (6,) variances of the velocity and attitude errors) what the filter adds to its covariance
    there: an IMU gap's, whose errors the caller leaves in ``gyro_error_rad_s`` and ``accel_error_m_s2``.
    ``fix_assumed_t_s`` (K,): the times the filter takes the fixes for (their arrival minus its latency prior's
    mean; default their true times) and ``latency_sigma_s`` that prior's sigma: the latency's error is then a
    state, a fix measuring ``dv + a dL`` with ``a`` the acceleration (a late fix is shifted along it)."""
    groups = set(groups)
    if not groups <= set(GROUPS):
        raise ValueError(f"expected groups among {', '.join(GROUPS)}, got {sorted(groups - set(GROUPS))}")
    if not gnss_sigma_m_s > 0.0:
        raise ValueError(f"expected gnss_sigma_m_s > 0, got {gnss_sigma_m_s!r}")
    t = np.asarray(t_s, dtype=float)
    rot = rotation_matrices(q)
    f_body = np.asarray(specific_force_m_s2, dtype=float)
    f_ned = np.einsum("nij,nj->ni", rot, f_body)
    e_true, dv_true = true_errors(t, rot, f_ned, np.asarray(gyro_error_rad_s, float), np.asarray(accel_error_m_s2,
                                                                                                     float))
    cg = running_integral(t, _sensitivity(rot, np.asarray(gyro_true_rad_s, dtype=float)))
    ca = running_integral(t, _sensitivity(rot, f_body))
    big_f = running_integral(t, f_ned)
    k_int = running_integral(t, skew_array(f_ned) @ cg)

    var0, use = _prior(model, groups, latency_sigma_s)
    p = np.diag(var0)
    p[~use, :] = 0.0
    p[:, ~use] = 0.0
    x = np.zeros(_N)
    q_rate = np.zeros(_N)
    q_rate[:3] = model.accel_vrw_m_s_sqrt_s ** 2
    q_rate[3:6] = model.gyro_arw_rad_sqrt_s ** 2
    q_rate[6:9] = 2.0 * model.gyro_bias_instability_rad_s ** 2 / model.bias_tau_s
    q_rate[18:21] = 2.0 * model.accel_bias_instability_m_s2 ** 2 / model.bias_tau_s
    q_rate[~use] = 0.0
    r = np.diag(np.array([1.0, 1.0, 4.0]) * gnss_sigma_m_s ** 2)
    fixes = np.asarray(fix_t_s, dtype=float)
    assumed = fixes if fix_assumed_t_s is None else np.asarray(fix_assumed_t_s, dtype=float)
    # the velocity (truth) the filter compares a fix with, against the one it measured: V = int (R f + g) dt
    vel_int = big_f + np.outer(t, [0.0, 0.0, STANDARD_GRAVITY_M_S2])
    accel_ned = f_ned + np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])
    y_all = (interp_rows(assumed, t, dv_true) + interp_rows(assumed, t, vel_int) - interp_rows(fixes, t, vel_int)
             - np.asarray(fix_error_m_s))
    a_all = interp_rows(assumed, t, accel_ned)
    events = sorted([(int(i), 1, (y, acc)) for i, y, acc in zip(np.searchsorted(t, assumed).clip(1, len(t) - 1),
                                                                y_all, a_all, strict=True)]
                    + [(int(i), 0, np.asarray(v, dtype=float)) for i, v in impulses] + [(len(t) - 1, 2, None)],
                    key=lambda ev: (ev[0], ev[1]))
    err = np.empty((len(t), 3))
    a = 0
    for b, kind, payload in events:
        # the estimate up to the event: the attitude carried by the estimated gyro errors
        seg = slice(a, b + 1)
        err[seg] = e_true[seg] - (x[3:6] + (cg[seg] - cg[a]) @ x[6:18])
        if kind == 2:
            break
        if b > a:
            phi = np.eye(_N)
            dfx = skew_array((big_f[b] - big_f[a])[None])[0]
            phi[:3, 3:6] = -dfx
            phi[:3, 6:18] = -(k_int[b] - k_int[a] - dfx @ cg[a])
            phi[:3, 18:30] = ca[b] - ca[a]
            phi[3:6, 6:18] = cg[b] - cg[a]
            phi[:, ~use] = 0.0
            x = phi @ x
            p = phi @ p @ phi.T + np.diag(q_rate * (t[b] - t[a]))
            a = b
        if kind == 0:  # an IMU gap's variance: velocity (3) then attitude (3)
            p[:6, :6] += np.diag(payload)
            continue
        y, acc = payload
        h = np.zeros((3, _N))
        h[:, :3] = np.eye(3)
        h[:, _L] = acc  # the latency's variance is 0 when it is not a state
        ph = p @ h.T
        gain = np.linalg.solve(h @ ph + r, ph.T).T
        x = x + gain @ (y - h @ x)
        p = p - gain @ ph.T
        p = 0.5 * (p + p.T)
    return np.degrees(np.hypot(err[:, 0], err[:, 1]))
