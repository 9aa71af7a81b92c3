"""The best any estimator can do after a start in flight.

The Cramer-Rao bound on the tilt some seconds after a start, from the GNSS velocity fixes, for an IMU that is
perfect but for its gyro bias, known to a prior.

Why: "under 1.5 deg within 10 s of any start" is a statement about the data as much as about the filter. In a
steady turn the gyro bias is barely observable from velocity, and the tilt with it; how well any estimator can
know the tilt there, on average over the bias's prior, is this bound. It is a lower bound: every other error
the sensors really have (scale factors, misalignments, accelerometer bias, an unknown latency) only adds.

Model, linearised about the truth (docs/theory.md sec. 6, eq. 10 without the sensor errors but the bias): the
attitude error at the start ``dtheta0`` (NED, ``R_true = (I + [dtheta x]) R``), the velocity error ``dv0`` and the
gyro bias ``db`` (body) are the unknowns. With the specific force ``f`` in NED, ``B(t) = int R dt``,
``F(t) = int f dt`` and ``G(t) = int [f x] B dt`` from the start:

* ``dtheta(t) = dtheta0 - B(t) db``,
* ``dv(t) = dv0 + [F(t) x] dtheta0 - G(t) db``.

Each fix measures the velocity at its time of validity with the drawn noise (vertical twice the horizontal). The
Fisher information ``J = sum H^T W H`` plus the priors (the bias's; and, so that what velocity cannot see stays
finite, 180 deg on the attitude and 100 m/s on the velocity), and the tilt's covariance at the end of the window
``T J^-1 T^T`` with ``T = [0, I, -B(t_end)]``: its horizontal 2 x 2 block's larger eigenvalue is the bound's
variance.
"""

from __future__ import annotations

import math

import numpy as np

from gyrovert.estimator.quaternion import rotate_array

__all__ = ["start_tilt_bound_deg", "skew_array", "running_integral", "rotation_matrices"]

_WEAK_ATTITUDE_RAD = math.pi
_WEAK_VELOCITY_M_S = 100.0


def skew_array(v: np.ndarray) -> np.ndarray:
    """(N, 3, 3) cross-product matrices ``[v x]`` of (N, 3) vectors."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], 1)


def rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) quaternions body FRD -> NED: column k is body axis k in NED."""
    return np.swapaxes(rotate_array(np.asarray(q, dtype=float)[:, None, :], np.eye(3)), 1, 2)


def running_integral(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The trapezoidal running integral of ``x`` (N, ...) over ``t`` from ``t[0]``."""
    d = np.diff(t).reshape((-1,) + (1,) * (x.ndim - 1))
    return np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(0.5 * (x[1:] + x[:-1]) * d, 0)])


def start_tilt_bound_deg(t_s: np.ndarray, q: np.ndarray, specific_force_m_s2: np.ndarray, fix_t_s: np.ndarray,
                         gnss_sigma_m_s: float, gyro_bias_sigma_rad_s: float, start_s: float,
                         window_s: float = 10.0) -> float:
    """The bound (deg, one sigma) on the tilt ``window_s`` after a start at ``start_s``.

    ``t_s`` (N,), ``q`` (N, 4) body FRD -> NED and ``specific_force_m_s2`` (N, 3, body) are the flight's truth;
    ``fix_t_s`` the times of validity of the GNSS fixes (the time a fix measured, not when it arrived);
    ``gnss_sigma_m_s`` their horizontal noise; ``gyro_bias_sigma_rad_s`` the bias's prior per axis (0: known).
    Only the fixes within the window count (a causal estimator at its end has no others)."""
    if not (gnss_sigma_m_s > 0.0 and gyro_bias_sigma_rad_s >= 0.0 and window_s > 0.0):
        raise ValueError(f"expected gnss_sigma_m_s > 0, gyro_bias_sigma_rad_s >= 0 and window_s > 0, got "
                         f"{gnss_sigma_m_s!r}, {gyro_bias_sigma_rad_s!r}, {window_s!r}")
    t = np.asarray(t_s, dtype=float)
    end = start_s + window_s
    i0, i1 = int(np.searchsorted(t, start_s)), int(np.searchsorted(t, end, side="right"))
    ts = t[i0:i1]
    if len(ts) < 2:
        raise ValueError(f"the truth has fewer than two samples in [{start_s}, {end}] s")
    qs = np.asarray(q, dtype=float)[i0:i1]
    rot = rotation_matrices(qs)
    f_ned = rotate_array(qs, np.asarray(specific_force_m_s2, dtype=float)[i0:i1])
    b = running_integral(ts, rot)
    big_f = running_integral(ts, f_ned)
    g = running_integral(ts, skew_array(f_ned) @ b)
    fixes = np.asarray(fix_t_s, dtype=float)
    fixes = fixes[(fixes >= ts[0]) & (fixes <= ts[-1])]
    j = np.searchsorted(ts, fixes).clip(0, len(ts) - 1)
    h = np.concatenate([np.broadcast_to(np.eye(3), (len(j), 3, 3)), skew_array(big_f[j]), -g[j]], 2)
    w = np.diag(np.array([1.0, 1.0, 0.25]) / gnss_sigma_m_s ** 2)
    info = np.einsum("nji,jk,nkl->il", h, w, h)
    info[:3, :3] += np.eye(3) / _WEAK_VELOCITY_M_S ** 2
    info[3:6, 3:6] += np.eye(3) / _WEAK_ATTITUDE_RAD ** 2
    if gyro_bias_sigma_rad_s > 0.0:
        info[6:, 6:] += np.eye(3) / gyro_bias_sigma_rad_s ** 2
        cov = np.linalg.inv(info)
        pick = np.concatenate([np.zeros((3, 3)), np.eye(3), -b[-1]], 1)
    else:  # a known bias: not an unknown
        cov = np.linalg.inv(info[:6, :6])
        pick = np.concatenate([np.zeros((3, 3)), np.eye(3)], 1)
    tilt = (pick @ cov @ pick.T)[:2, :2]
    return math.degrees(math.sqrt(max(float(np.linalg.eigvalsh(tilt).max()), 0.0)))
