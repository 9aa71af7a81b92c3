"""The estimators gyrovert is scored against, each behind one function on the identical IMU stream.

Every adapter takes gyrovert's frames (body FRD, rad/s; specific force in m/s^2, level reads
``(0, 0, -g)``) and returns quaternions body FRD -> NED. VQF and x-io Fusion work z-up: body
FLU, earth "up" along +z, the accelerometer reads ``+g`` upward at rest. FRD -> FLU is the
rotation by 180 degrees about x (``(x, y, z) -> (x, -y, -z)``), and so is NED -> NWU; a quaternion
``q_up`` (FLU -> z-up earth) becomes ``q = r q_up r*`` with ``r = [0, 1, 0, 0]``, i.e.
``[w, x, -y, -z]``. The z-up earth frame's heading is arbitrary, which the tilt metric ignores.

``vqf`` and ``imufusion`` are optional (the ``bench`` extra); a missing one is reported as
unavailable with the reason, never raised.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from gyrovert import estimator
from gyrovert.estimator import FilterParams, accel_tilt_quaternion_array

__all__ = ["REFERENCES", "UnavailableError", "frd_to_flu", "q_up_to_ned", "run_reference", "gyrovert_estimate"]


class UnavailableError(RuntimeError):
    """A reference estimator cannot run here (its package is not installed)."""


def frd_to_flu(v: np.ndarray) -> np.ndarray:
    """Body FRD vectors (..., 3) -> FLU (the 180-degree rotation about x)."""
    return np.asarray(v, dtype=float) * np.array([1.0, -1.0, -1.0])


def q_up_to_ned(q_up: np.ndarray) -> np.ndarray:
    """Quaternions FLU -> z-up earth (..., 4) -> FRD -> NED (``r q r*``, ``r`` = 180 deg about x)."""
    q = np.asarray(q_up, dtype=float) * np.array([1.0, 1.0, -1.0, -1.0])
    return np.where(q[..., :1] < 0, -q, q)


def _uniform_period(t_s: np.ndarray) -> float:
    return float(np.median(np.diff(t_s))) if len(t_s) > 1 else 0.01


def vqf_quaternions(t_s, gyro_rad_s, accel_m_s2, **_) -> np.ndarray:
    """VQF (Laidig & Seel 2023), 6-D, its default parameters, at the stream's median period."""
    try:
        from vqf import VQF
    except ImportError as exc:
        raise UnavailableError(f"vqf is not installed ({exc}); pip install 'gyrovert[bench]'") from exc
    v = VQF(_uniform_period(t_s))
    out = v.updateBatch(np.ascontiguousarray(frd_to_flu(gyro_rad_s)), np.ascontiguousarray(frd_to_flu(accel_m_s2)))
    return q_up_to_ned(out["quat6D"])


def fusion_quaternions(t_s, gyro_rad_s, accel_m_s2, **_) -> np.ndarray:
    """x-io Fusion (Madgwick's AHRS, revised), NWU, gain 0.5, acceleration rejection 10 deg, 5-s timeout."""
    try:
        import imufusion
    except ImportError as exc:
        raise UnavailableError(f"imufusion is not installed ({exc}); pip install 'gyrovert[bench]'") from exc
    t = np.asarray(t_s, dtype=float)
    period = _uniform_period(t)
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion.AhrsSettings(
        sample_rate=1.0 / period, convention=imufusion.CONVENTION_NWU, gain=0.5, gyroscope_range=2000.0,
        acceleration_rejection=10.0, magnetic_rejection=0.0, rejection_timeout=5.0))
    gyro_dps = np.degrees(frd_to_flu(gyro_rad_s))
    accel_g = frd_to_flu(accel_m_s2) / estimator.STANDARD_GRAVITY_M_S2
    dts = np.diff(t, prepend=t[0] - period)
    q = np.empty((len(t), 4))
    set_period, update, get_q = ahrs.set_sample_period, ahrs.update_no_magnetometer, ahrs.get_quaternion
    for i in range(len(t)):
        set_period(float(dts[i]))
        update(gyro_dps[i], accel_g[i])
        q[i] = get_q()
    return q_up_to_ned(q)


def with_latitude(params: FilterParams | None, latitude_deg: float) -> FilterParams:
    """gyrovert's parameters with the flight's latitude, unless they give one: an estimator aided by GNSS knows
    where it is, and the bench flies over JSBSim's rotating Earth (it matters only to the velocity observer)."""
    params = params if params is not None else FilterParams()
    return params if params.latitude_deg is not None else replace(params, latitude_deg=latitude_deg)


def gyrovert_estimate(t_s, gyro_rad_s, accel_m_s2, *, params: FilterParams | None = None, airspeed_m_s=None,
                      vel_ned_m_s=None, aided: bool = False):
    """gyrovert's batch estimate; with ``aided``, the airspeed and GPS velocity are passed to it."""
    kw = {"airspeed_m_s": airspeed_m_s, "vel_ned_m_s": vel_ned_m_s} if aided else {}
    return estimator.estimate(t_s, gyro_rad_s, accel_m_s2, params if params is not None else FilterParams(), **kw)


def plain_quaternions(t_s, gyro_rad_s, accel_m_s2, **_) -> np.ndarray:
    return estimator.estimate(t_s, gyro_rad_s, accel_m_s2, FilterParams(plain=True)).q


def accel_only_quaternions(t_s, gyro_rad_s, accel_m_s2, **_) -> np.ndarray:
    """The pendulum: tilt from each accelerometer sample alone (heading 0)."""
    return accel_tilt_quaternion_array(accel_m_s2)


REFERENCES: dict[str, Callable[..., np.ndarray]] = {
    "vqf": vqf_quaternions,
    "fusion": fusion_quaternions,
    "plain": plain_quaternions,
    "accel_only": accel_only_quaternions,
}


def run_reference(name: str, t_s, gyro_rad_s, accel_m_s2) -> np.ndarray:
    """(N, 4) quaternions body FRD -> NED of reference ``name``; raises :class:`UnavailableError`."""
    return REFERENCES[name](t_s, gyro_rad_s, accel_m_s2)

