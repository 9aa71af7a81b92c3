"""Filter parameters: what the user sets, declared once, validated at construction.

Each field documents its unit, default and the equation it comes from. Bad values raise
``ValueError`` saying what was expected. Derived numbers (the resolved ``tau``) are computed here,
not stored twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from .constants import STANDARD_GRAVITY_M_S2
from .tuning import optimal_tau_s, tilt_sigma_rad

__all__ = ["FilterParams", "DEFAULT_TAU_S"]

DEFAULT_TAU_S = 2.0
"""Time constant used when neither ``tau_s`` nor both noise figures are given (s)."""


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class FilterParams:
    """Parameters of :class:`~estimator.ComplementaryFilter`.

    ``tau_s`` wins when given; otherwise, when both noise figures are given, ``tau`` is the
    optimum of eq. (7); otherwise :data:`DEFAULT_TAU_S`.
    """

    tau_s: float | None = None
    """Complementary-filter time constant ``tau`` in s (eq. 2): the accelerometer tilt is
    low-passed with ``1 / (1 + p tau)``, the gyro path high-passed with ``p tau / (1 + p tau)``.
    Per sample the gain is ``k = tau / (tau + T0)`` with that sample's own ``T0`` (eq. 8).
    Default: from the noise figures by eq. (7), else 2.0 s."""

    gyro_arw_rad_sqrt_s: float | None = None
    """Gyro angle random walk ``N_ARW`` in rad/sqrt(s) (white rate-noise density). With
    ``accel_vrw_m_s_sqrt_s`` it sets ``tau`` by eq. (7) and the predicted error by eq. (6).
    Default: unknown (None). Convert datasheet units with :mod:`estimator.tuning`."""

    accel_vrw_m_s_sqrt_s: float | None = None
    """Accelerometer velocity random walk ``V_VRW`` in m/s/sqrt(s) (theory sec. 1). Default: None."""

    max_gap_s: float = 0.5
    """Longest step in s that is still integrated. A longer gap between timestamps (a lost link,
    a paused log), or a timestamp that jumps back by more than this (an autopilot reboot),
    re-initialises the tilt from the accelerometer and keeps the heading. Default 0.5 s."""

    min_accel_norm_m_s2: float = 0.5
    """Below this specific-force norm in m/s^2 (free fall, a dead sensor) the accelerometer has
    no usable direction: the step is gyro-only. Default 0.5 m/s^2 (0.05 g)."""

    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    """Local gravity ``g`` in m/s^2, used by eqs. (6), (7) and sec. 1. Default 9.80665."""

    initial_gyro_bias_rad_s: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))
    """Gyro bias in rad/s (body FRD) subtracted from every gyro sample; without it a bias ``b``
    costs ``tau * b`` of tilt (eq. 5). Default zero."""

    def __post_init__(self) -> None:
        if self.tau_s is not None and not (_finite(self.tau_s) and self.tau_s > 0.0):
            raise ValueError(f"tau_s must be a finite time constant > 0 in seconds (or None), got {self.tau_s!r}")
        for name in ("gyro_arw_rad_sqrt_s", "accel_vrw_m_s_sqrt_s"):
            value = getattr(self, name)
            if value is not None and not (_finite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite noise figure > 0 (or None), got {value!r}")
        if (self.gyro_arw_rad_sqrt_s is None) != (self.accel_vrw_m_s_sqrt_s is None):
            raise ValueError(
                "give both gyro_arw_rad_sqrt_s and accel_vrw_m_s_sqrt_s (eq. 7 needs the two), or neither"
            )
        for name in ("max_gap_s", "gravity_m_s2"):
            value = getattr(self, name)
            if not (_finite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (_finite(self.min_accel_norm_m_s2) and self.min_accel_norm_m_s2 >= 0.0):
            raise ValueError(f"min_accel_norm_m_s2 must be a finite number >= 0, got {self.min_accel_norm_m_s2!r}")
        bias = self.initial_gyro_bias_rad_s
        if not (isinstance(bias, tuple | list) and len(bias) == 3 and all(_finite(b) for b in bias)):
            raise ValueError(f"initial_gyro_bias_rad_s must be three finite rates in rad/s, got {bias!r}")
        object.__setattr__(self, "initial_gyro_bias_rad_s", tuple(float(b) for b in bias))

    @property
    def noise_known(self) -> bool:
        """True when both noise figures are given, so eqs. (6) and (7) apply."""
        return self.gyro_arw_rad_sqrt_s is not None and self.accel_vrw_m_s_sqrt_s is not None

    @property
    def resolved_tau_s(self) -> float:
        """The ``tau`` the filter runs with, in s (see the class docstring for the rule)."""
        if self.tau_s is not None:
            return float(self.tau_s)
        if self.noise_known:
            return optimal_tau_s(self.accel_vrw_m_s_sqrt_s, self.gyro_arw_rad_sqrt_s, self.gravity_m_s2)
        return DEFAULT_TAU_S

    @property
    def predicted_tilt_sigma_rad(self) -> float:
        """Eq. (6) at the resolved ``tau`` (white noise, static): NaN when the noise is not given."""
        if not self.noise_known:
            return math.nan
        return tilt_sigma_rad(self.resolved_tau_s, self.accel_vrw_m_s_sqrt_s, self.gyro_arw_rad_sqrt_s,
                              self.gravity_m_s2)

    @classmethod
    def field_docs(cls) -> dict[str, str]:
        """Field name -> its documentation, for the CLI help and the README table."""
        import inspect

        source = inspect.getsource(cls)
        docs: dict[str, str] = {}
        for f in fields(cls):
            marker = f"    {f.name}:"
            start = source.find(marker)
            quote = source.find('"""', start)
            end = source.find('"""', quote + 3)
            docs[f.name] = " ".join(source[quote + 3:end].split())
        return docs
