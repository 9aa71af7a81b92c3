"""The noise of a whole IMU from a static record, and the time constant it calls for (eqs. 5-7).

Six Allan analyses (:mod:`gyrovert.estimator.allan`), one per gyro and accelerometer axis, then the paper's
tuning. The tilt of a level vehicle is seen by the horizontal axes: roll by gyro x and
accelerometer y, pitch by gyro y and accelerometer x. The vertical axes hardly enter eq. (6), so
the tuning uses the RMS of the x and y figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .allan import ONE_SIGMA_CONFIDENCE, AxisNoise, identify_axis_noise
from .constants import STANDARD_GRAVITY_M_S2
from .tuning import bias_tilt_error_rad, optimal_tau_s, tilt_sigma_rad

__all__ = ["ImuNoise", "TiltTuning", "identify_imu_noise", "tilt_tuning"]


@dataclass(frozen=True)
class ImuNoise:
    """Per-axis noise of the gyro (rad/s) and the accelerometer (m/s^2), body FRD x, y, z."""

    gyro: tuple[AxisNoise, AxisNoise, AxisNoise]
    accel: tuple[AxisNoise, AxisNoise, AxisNoise]
    sample_period_s: float
    n_samples: int

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.sample_period_s

    def figures(self, sensor: str, term: str) -> np.ndarray:
        """(3,) values of ``term`` ('white', 'bias_instability', 'random_walk') for 'gyro' or 'accel'."""
        axes = getattr(self, sensor)
        return np.array([getattr(a, term).value for a in axes])


@dataclass(frozen=True)
class TiltTuning:
    """What the measured noise means for the complementary filter (theory sec. 3)."""

    gyro_arw_rad_sqrt_s: float
    """RMS of the gyro x, y angle random walk, rad/sqrt(s)."""
    accel_vrw_m_s_sqrt_s: float
    """RMS of the accelerometer x, y velocity random walk, m/s/sqrt(s)."""
    tau_s: float
    """Eq. (7): ``tau* = V_VRW / (g N_ARW)``, s."""
    roll_tau_s: float
    pitch_tau_s: float
    """Eq. (7) per tilt axis: roll from accel y and gyro x, pitch from accel x and gyro y."""
    sigma_tilt_rad: float
    """Eq. (6) at ``tau*``: ``sqrt(V_VRW N_ARW / g)``, the white-noise RMS tilt error."""
    gyro_bias_instability_rad_s: float
    """RMS of the gyro x, y bias instability, rad/s (an upper bound when the record is too short)."""
    bias_instability_tilt_error_rad: float
    """Eq. (5): ``tau* B``, the tilt error the wandering bias adds on top of eq. (6)."""
    gyro_bias_rad_s: tuple[float, float, float]
    """The mean gyro rate of the still record: the turn-on bias of this power-up."""
    constant_bias_tilt_error_rad: float
    """Eq. (5) for that bias if it is not removed: ``tau* |b_xy|``."""


def identify_imu_noise(gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, sample_period_s: float, *,
                       confidence: float = ONE_SIGMA_CONFIDENCE,
                       progress: Callable[[float], None] | None = None) -> ImuNoise:
    """Allan analysis of the six axes of a static, uniformly sampled record (N, 3) each."""
    gyro = np.asarray(gyro_rad_s, dtype=float)
    accel = np.asarray(accel_m_s2, dtype=float)
    if gyro.ndim != 2 or gyro.shape[1] != 3 or accel.shape != gyro.shape:
        raise ValueError(f"gyro_rad_s and accel_m_s2 must both have shape (N, 3), got {gyro.shape} and {accel.shape}")
    columns = [gyro[:, i] for i in range(3)] + [accel[:, i] for i in range(3)]
    results = []
    for k, col in enumerate(columns):
        sub = None if progress is None else (lambda f, k=k: progress((k + f) / len(columns)))
        results.append(identify_axis_noise(col, sample_period_s, confidence=confidence, progress=sub))
    return ImuNoise(gyro=tuple(results[:3]), accel=tuple(results[3:]), sample_period_s=float(sample_period_s),
                    n_samples=int(gyro.shape[0]))


def _rms(a: float, b: float) -> float:
    return math.sqrt((a * a + b * b) / 2.0)


def tilt_tuning(noise: ImuNoise, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> TiltTuning:
    """Eqs. (5)-(7) from the measured noise; raises ValueError when ARW or VRW could not be read."""
    arw = noise.figures("gyro", "white")
    vrw = noise.figures("accel", "white")
    if not (np.all(np.isfinite(arw[:2])) and np.all(np.isfinite(vrw[:2])) and np.all(arw[:2] > 0)
            and np.all(vrw[:2] > 0)):
        raise ValueError(f"the x and y ARW and VRW are needed for eq. (7), got ARW {arw[:2]} and VRW {vrw[:2]}")
    n_arw = _rms(arw[0], arw[1])
    v_vrw = _rms(vrw[0], vrw[1])
    tau = optimal_tau_s(v_vrw, n_arw, gravity_m_s2)
    bi = noise.figures("gyro", "bias_instability")
    b_xy = _rms(bi[0], bi[1]) if np.all(np.isfinite(bi[:2])) else math.nan
    bias = tuple(float(a.mean) for a in noise.gyro)
    return TiltTuning(
        gyro_arw_rad_sqrt_s=n_arw,
        accel_vrw_m_s_sqrt_s=v_vrw,
        tau_s=tau,
        roll_tau_s=optimal_tau_s(vrw[1], arw[0], gravity_m_s2),
        pitch_tau_s=optimal_tau_s(vrw[0], arw[1], gravity_m_s2),
        sigma_tilt_rad=tilt_sigma_rad(tau, v_vrw, n_arw, gravity_m_s2),
        gyro_bias_instability_rad_s=b_xy,
        bias_instability_tilt_error_rad=bias_tilt_error_rad(tau, b_xy) if math.isfinite(b_xy) else math.nan,
        gyro_bias_rad_s=bias,  # type: ignore[arg-type]
        constant_bias_tilt_error_rad=bias_tilt_error_rad(tau, math.hypot(bias[0], bias[1])),
    )
