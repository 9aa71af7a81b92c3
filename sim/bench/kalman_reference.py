"""The optimal reference: a per-axis Kalman filter for tilt and gyro bias (filterpy).

The complementary filter is the steady-state optimum only for white noise (eq. 7). This filter is
the optimum for the noise ``gyrovert tune`` measures, so the complementary filter's cost against it
can be put on the table. One tilt axis, small angles, like the paper's eq. (8)
(:class:`estimator.PerAxisComplementaryFilter`); roll and pitch each get one.

State ``x = [beta, b]``: the tilt angle (rad) and the gyro bias (rad/s). Per step of length ``T``:

    beta[k+1] = beta[k] + T (omega[k] - b[k]) + w_beta,   var(w_beta) = N_ARW^2 T   (gyro white noise)
    b[k+1]    = b[k] + w_b,                               var(w_b)    = K_b^2 T     (bias random walk)
    z[k]      = beta_A[k] + v,                            var(v)      = (V_VRW / g)^2 / T   (theory sec. 1)

With ``K_b = 0`` and the bias known, the steady-state gain is ``sqrt(Q/R) ~ T N g / V = T / tau*``:
the complementary filter's ``1 - k_c = T / (tau* + T)`` at eq. (7)'s ``tau*`` (tested).
The bias instability ``B`` is flicker, not a random walk; :func:`bias_random_walk_from_instability`
gives the random walk that reaches the same Allan floor ``0.664 B`` at the floor's cluster time.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter

from gyrovert.estimator import STANDARD_GRAVITY_M_S2, accel_tilt_array
from gyrovert.estimator.allan import BIAS_INSTABILITY_FACTOR

_INITIAL_TILT_SIGMA_RAD = 0.1
"""The first accelerometer tilt initialises the state, trusted to 0.1 rad (the gain then settles in
a few ``tau*``, whatever this is)."""

__all__ = ["TiltKalmanFilter", "bias_random_walk_from_instability", "kalman_tilt"]


def bias_random_walk_from_instability(gyro_bias_instability_rad_s: float, floor_tau_s: float) -> float:
    """The random-walk density ``K_b`` (rad/s/sqrt(s)) whose Allan deviation ``K_b sqrt(tau/3)``
    equals the flicker floor ``0.664 B`` at ``floor_tau_s``: a Markov stand-in for flicker noise."""
    if not (gyro_bias_instability_rad_s >= 0 and floor_tau_s > 0):
        raise ValueError("expected a bias instability >= 0 rad/s and a floor cluster time > 0 s, got "
                         f"{gyro_bias_instability_rad_s!r}, {floor_tau_s!r}")
    return BIAS_INSTABILITY_FACTOR * gyro_bias_instability_rad_s * math.sqrt(3.0 / floor_tau_s)


class TiltKalmanFilter:
    """One tilt axis: ``update(t_s, omega_rad_s, beta_accel_rad) -> beta_rad`` (see the module doc).

    ``gyro_arw_rad_sqrt_s`` N, ``accel_vrw_m_s_sqrt_s`` V, ``bias_random_walk_rad_s_sqrt_s`` K_b
    (0: the bias is a constant), ``initial_bias_rad_s`` and its standard deviation
    ``initial_bias_sigma_rad_s`` (0: known exactly). The first sample initialises the tilt to the
    accelerometer's.
    """

    def __init__(self, gyro_arw_rad_sqrt_s: float, accel_vrw_m_s_sqrt_s: float, *,
                 bias_random_walk_rad_s_sqrt_s: float = 0.0, initial_bias_rad_s: float = 0.0,
                 initial_bias_sigma_rad_s: float = 0.0, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        for name, value in (("gyro_arw_rad_sqrt_s", gyro_arw_rad_sqrt_s),
                            ("accel_vrw_m_s_sqrt_s", accel_vrw_m_s_sqrt_s), ("gravity_m_s2", gravity_m_s2)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name, value in (("bias_random_walk_rad_s_sqrt_s", bias_random_walk_rad_s_sqrt_s),
                            ("initial_bias_sigma_rad_s", initial_bias_sigma_rad_s)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.gyro_arw_rad_sqrt_s = float(gyro_arw_rad_sqrt_s)
        self.accel_tilt_density_rad_sqrt_s = float(accel_vrw_m_s_sqrt_s) / float(gravity_m_s2)
        self.bias_random_walk_rad_s_sqrt_s = float(bias_random_walk_rad_s_sqrt_s)
        self.initial_bias_rad_s = float(initial_bias_rad_s)
        self.initial_bias_sigma_rad_s = float(initial_bias_sigma_rad_s)
        self.reset()

    def reset(self) -> None:
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.H = np.array([[1.0, 0.0]])
        kf.x = np.array([[0.0], [self.initial_bias_rad_s]])
        self.kf = kf
        self.t_last_s: float | None = None

    def _set_step(self, t0: float) -> None:
        kf = self.kf
        kf.F = np.array([[1.0, -t0], [0.0, 1.0]])      # beta += T (omega - b)
        kf.B = np.array([[t0], [0.0]])
        kf.Q = np.diag([self.gyro_arw_rad_sqrt_s**2 * t0,   # ARW: var N^2 T per step
                        self.bias_random_walk_rad_s_sqrt_s**2 * t0])
        kf.R = np.array([[self.accel_tilt_density_rad_sqrt_s**2 / t0]])  # sec. 1: (V/g)^2 / T

    @property
    def tilt_gain(self) -> float:
        """The gain of the last update on the tilt (the complementary filter's ``1 - k_c``)."""
        return float(self.kf.K[0, 0])

    @property
    def bias_rad_s(self) -> float:
        return float(self.kf.x[1, 0])

    def update(self, t_s: float, omega_rad_s: float, beta_accel_rad: float) -> float:
        kf = self.kf
        if self.t_last_s is None:
            self.t_last_s = float(t_s)
            kf.x[0, 0] = float(beta_accel_rad)
            kf.P = np.diag([_INITIAL_TILT_SIGMA_RAD**2, self.initial_bias_sigma_rad_s**2])
            return float(kf.x[0, 0])
        t0 = float(t_s) - self.t_last_s
        if t0 <= 0:
            return float(kf.x[0, 0])
        self._set_step(t0)
        kf.predict(u=np.array([[float(omega_rad_s)]]))
        kf.update(np.array([[float(beta_accel_rad)]]))
        self.t_last_s = float(t_s)
        return float(kf.x[0, 0])

    def steady_state_tilt_gain(self, sample_period_s: float, max_steps: int = 1_000_000, rtol: float = 1e-10) -> float:
        """The tilt gain the filter converges to at a fixed period (filterpy's own recursion,
        iterated on the covariance until it stops changing)."""
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.H = np.array([[1.0, 0.0]])
        kf.P = np.diag([_INITIAL_TILT_SIGMA_RAD**2, self.initial_bias_sigma_rad_s**2])
        saved, self.kf = self.kf, kf
        try:
            self._set_step(sample_period_s)
            last = math.inf
            for _ in range(max_steps):
                kf.predict()
                kf.update(np.array([[0.0]]))
                gain = float(kf.K[0, 0])
                if abs(gain - last) <= rtol * abs(gain):
                    return gain
                last = gain
            return last
        finally:
            self.kf = saved


def kalman_tilt(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, gyro_arw_rad_sqrt_s: float,
                accel_vrw_m_s_sqrt_s: float, *, bias_random_walk_rad_s_sqrt_s: float = 0.0,
                initial_bias_sigma_rad_s: float = 0.0, gravity_m_s2: float = STANDARD_GRAVITY_M_S2
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll and pitch (rad) of a record by two :class:`TiltKalmanFilter` (roll: gyro x with the
    accelerometer roll, pitch: gyro y with the accelerometer pitch), and their (N, 2) bias estimates.
    Small-angle per-axis model: a reference for near-level records, not a 3-D estimator."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    gyro = np.asarray(gyro_rad_s, dtype=float).reshape(-1, 3)
    roll_a, pitch_a = accel_tilt_array(np.asarray(accel_m_s2, dtype=float).reshape(-1, 3))
    out = np.empty((len(t), 2))
    bias = np.empty((len(t), 2))
    for axis, beta_a in enumerate((roll_a, pitch_a)):
        f = TiltKalmanFilter(gyro_arw_rad_sqrt_s, accel_vrw_m_s_sqrt_s,
                             bias_random_walk_rad_s_sqrt_s=bias_random_walk_rad_s_sqrt_s,
                             initial_bias_sigma_rad_s=initial_bias_sigma_rad_s, gravity_m_s2=gravity_m_s2)
        for k in range(len(t)):
            out[k, axis] = f.update(t[k], gyro[k, axis], beta_a[k])
            bias[k, axis] = f.bias_rad_s
    return out[:, 0], out[:, 1], bias
