"""The paper's per-axis filter, eq. (8), kept as the small-angle reference of the quaternion filter."""

from __future__ import annotations

import math

__all__ = ["PerAxisComplementaryFilter"]


class PerAxisComplementaryFilter:
    """``beta[k+1] = k_c (beta[k] + omega_G T0) + (1 - k_c) beta_A``, ``k_c = tau / (tau + T0)`` (eq. 8).

    One tilt axis, angles in rad, rates in rad/s. As in the quaternion filter, ``omega_G`` and
    ``beta_A`` are those of the sample that ends the step, and ``T0`` is that sample's own period.
    The first sample initialises ``beta`` to ``beta_A``. Only valid for small, uncoupled angles: it is
    the reference :class:`~estimator.ComplementaryFilter` must reduce to, not an estimator to fly.
    """

    def __init__(self, tau_s: float) -> None:
        if not (isinstance(tau_s, int | float) and math.isfinite(tau_s) and tau_s > 0):
            raise ValueError(f"tau_s must be a finite time constant > 0 in seconds, got {tau_s!r}")
        self.tau_s = float(tau_s)
        self.reset()

    def reset(self) -> None:
        self.beta_rad: float | None = None
        self.t_last_s: float | None = None

    def update(self, t_s: float, omega_rad_s: float, beta_accel_rad: float) -> float:
        if self.beta_rad is None or self.t_last_s is None:
            self.beta_rad, self.t_last_s = float(beta_accel_rad), float(t_s)
            return self.beta_rad
        t0 = t_s - self.t_last_s
        if t0 <= 0:
            return self.beta_rad
        k_c = self.tau_s / (self.tau_s + t0)
        self.beta_rad = k_c * (self.beta_rad + omega_rad_s * t0) + (1.0 - k_c) * beta_accel_rad
        self.t_last_s = float(t_s)
        return self.beta_rad
