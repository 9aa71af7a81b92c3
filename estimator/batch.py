"""The batch form: the same kernel as the streaming filter, looped over numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as K
from .complementary import coefficients, initial_state_vector, state_from_vector, state_to_vector
from .params import FilterParams
from .quaternion import to_euler_array
from .types import FilterState

__all__ = ["Estimate", "estimate"]


@dataclass(frozen=True)
class Estimate:
    """Per-sample results of :func:`estimate`, one row per input sample."""

    t_s: np.ndarray
    q: np.ndarray
    """(N, 4) quaternions body FRD -> NED, ``[w, x, y, z]``."""
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray
    rates_rad_s: np.ndarray
    """(N, 3) body rates minus bias."""
    status: np.ndarray
    """(N,) :class:`~estimator.Status` bits."""
    accel_weight: np.ndarray
    tilt_error_rad: np.ndarray
    gyro_bias_rad_s: np.ndarray
    """(N, 3)."""
    predicted_tilt_sigma_rad: float
    final_state: FilterState

    def __len__(self) -> int:
        return len(self.t_s)


def _as_columns(name: str, values, n: int, width: int) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    expected = (n,) if width == 1 else (n, width)
    if a.shape != expected:
        raise ValueError(f"{name} must have shape {expected}, got {a.shape}")
    return a


def estimate(t_s, gyro_rad_s, accel_m_s2, params: FilterParams | None = None,
             initial_state: FilterState | None = None) -> Estimate:
    """Run the filter over a whole record; the same numbers as calling ``update`` per sample.

    ``t_s`` (N,) in s, ``gyro_rad_s`` (N, 3) in rad/s, ``accel_m_s2`` (N, 3) specific force in m/s^2,
    body FRD. ``initial_state`` resumes from a saved :class:`FilterState` (split-and-resume equals one run).
    """
    params = params if params is not None else FilterParams()
    t = np.asarray(t_s, dtype=float).reshape(-1)
    n = t.shape[0]
    gyro = _as_columns("gyro_rad_s", gyro_rad_s, n, 3)
    accel = _as_columns("accel_m_s2", accel_m_s2, n, 3)

    c = coefficients(params)
    s = state_to_vector(initial_state) if initial_state is not None else initial_state_vector(params)
    out = np.empty((n, K.N_STATE))
    step = K.step
    rows = np.column_stack([t, gyro, accel]).tolist()
    for i, (ti, gx, gy, gz, ax, ay, az) in enumerate(rows):
        step(s, c, ti, gx, gy, gz, ax, ay, az)
        out[i] = s

    q = out[:, K.S_QW:K.S_QZ + 1].copy()
    roll, pitch, yaw = to_euler_array(q)
    return Estimate(
        t_s=t.copy(),
        q=q,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        rates_rad_s=out[:, K.S_WX:K.S_WZ + 1].copy(),
        status=out[:, K.S_STATUS].astype(np.int64),
        accel_weight=out[:, K.S_WEIGHT].copy(),
        tilt_error_rad=out[:, K.S_TILT_ERR].copy(),
        gyro_bias_rad_s=out[:, K.S_BX:K.S_BZ + 1].copy(),
        predicted_tilt_sigma_rad=params.predicted_tilt_sigma_rad,
        final_state=state_from_vector(s),
    )
