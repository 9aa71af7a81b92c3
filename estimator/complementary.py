"""The streaming complementary filter: value in, value out, state readable and settable."""

from __future__ import annotations

import math

from . import kernel as K
from .params import FilterParams
from .quaternion import to_euler
from .types import Attitude, Diagnostics, FilterState, ImuSample

__all__ = ["ComplementaryFilter", "coefficients", "initial_state_vector", "state_from_vector",
           "state_to_vector"]


def coefficients(params: FilterParams) -> list[float]:
    """The kernel's coefficient vector, derived once from the parameters (VQF's *Coefficients*)."""
    c = [0.0] * K.N_COEF
    c[K.C_TAU] = params.resolved_tau_s
    c[K.C_MAX_GAP] = params.max_gap_s
    c[K.C_MIN_ACCEL] = params.min_accel_norm_m_s2
    return c


def initial_state_vector(params: FilterParams) -> list[float]:
    """The state of a filter that has seen no sample yet."""
    s = [0.0] * K.N_STATE
    s[K.S_QW] = 1.0
    s[K.S_BX], s[K.S_BY], s[K.S_BZ] = params.initial_gyro_bias_rad_s
    s[K.S_TILT_ERR] = math.nan
    return s


def state_to_vector(state: FilterState) -> list[float]:
    s = [0.0] * K.N_STATE
    s[K.S_QW], s[K.S_QX], s[K.S_QY], s[K.S_QZ] = (float(v) for v in state.q)
    s[K.S_BX], s[K.S_BY], s[K.S_BZ] = (float(v) for v in state.gyro_bias_rad_s)
    s[K.S_T] = float(state.t_last_s)
    s[K.S_INIT] = 1.0 if state.initialised else 0.0
    s[K.S_TILT_ERR] = math.nan
    s[K.S_N_USED] = float(state.samples_used)
    s[K.S_N_SKIPPED] = float(state.samples_skipped)
    s[K.S_N_RESETS] = float(state.resets)
    return s


def state_from_vector(s) -> FilterState:
    return FilterState(
        q=(float(s[K.S_QW]), float(s[K.S_QX]), float(s[K.S_QY]), float(s[K.S_QZ])),
        gyro_bias_rad_s=(float(s[K.S_BX]), float(s[K.S_BY]), float(s[K.S_BZ])),
        t_last_s=float(s[K.S_T]),
        initialised=s[K.S_INIT] > 0.5,
        samples_used=int(s[K.S_N_USED]),
        samples_skipped=int(s[K.S_N_SKIPPED]),
        resets=int(s[K.S_N_RESETS]),
    )


class ComplementaryFilter:
    """Attitude from gyro and accelerometer: the paper's complementary filter in quaternions.

    >>> f = ComplementaryFilter(FilterParams(tau_s=1.0))
    >>> att = f.update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    >>> round(att.roll_rad, 12), round(att.pitch_rad, 12)
    (0.0, 0.0)

    Bad samples (non-finite values, timestamps that do not increase) never raise and never give a
    NaN attitude: they are skipped, counted in the diagnostics, and the previous attitude is returned.
    """

    def __init__(self, params: FilterParams | None = None, **overrides: object) -> None:
        if params is None:
            params = FilterParams(**overrides)
        elif overrides:
            raise ValueError("give either a FilterParams or keyword overrides, not both")
        if not isinstance(params, FilterParams):
            raise ValueError(f"params must be a FilterParams, got {type(params).__name__}")
        self._params = params
        self._coef = coefficients(params)
        self._sigma = params.predicted_tilt_sigma_rad
        self._s = initial_state_vector(params)

    @property
    def params(self) -> FilterParams:
        return self._params

    @property
    def tau_s(self) -> float:
        """The time constant in use (s), resolved from the parameters."""
        return self._coef[K.C_TAU]

    def reset(self) -> None:
        """Forget everything: the next sample initialises the attitude again."""
        self._s = initial_state_vector(self._params)

    @property
    def state(self) -> FilterState:
        return state_from_vector(self._s)

    @state.setter
    def state(self, value: FilterState) -> None:
        if not isinstance(value, FilterState):
            raise ValueError(f"state must be a FilterState, got {type(value).__name__}")
        self._s = state_to_vector(value)

    def update(self, t_s: float, gyro_rad_s, accel_m_s2) -> Attitude:
        """One sample: time in s (sensor clock), gyro in rad/s and specific force in m/s^2, body FRD."""
        try:
            gx, gy, gz = (float(v) for v in gyro_rad_s)
            ax, ay, az = (float(v) for v in accel_m_s2)
            t = float(t_s)
        except (TypeError, ValueError):
            gx = gy = gz = ax = ay = az = t = math.nan  # counted as bad input by the kernel
        K.step(self._s, self._coef, t, gx, gy, gz, ax, ay, az)
        return self._attitude(t)

    def update_sample(self, sample: ImuSample) -> Attitude:
        """:meth:`update` for an :class:`ImuSample`."""
        return self.update(sample.t_s, sample.gyro_rad_s, sample.accel_m_s2)

    def _attitude(self, t: float) -> Attitude:
        s = self._s
        q = (s[K.S_QW], s[K.S_QX], s[K.S_QY], s[K.S_QZ])
        roll, pitch, yaw = to_euler(*q)
        diag = Diagnostics(
            status=int(s[K.S_STATUS]),
            accel_weight=s[K.S_WEIGHT],
            tilt_error_rad=s[K.S_TILT_ERR],
            gyro_bias_rad_s=(s[K.S_BX], s[K.S_BY], s[K.S_BZ]),
            predicted_tilt_sigma_rad=self._sigma,
            samples_used=int(s[K.S_N_USED]),
            samples_skipped=int(s[K.S_N_SKIPPED]),
            resets=int(s[K.S_N_RESETS]),
        )
        return Attitude(t_s=t if math.isfinite(t) else s[K.S_T], q=q, roll_rad=roll, pitch_rad=pitch,
                        yaw_rad=yaw, rates_rad_s=(s[K.S_WX], s[K.S_WY], s[K.S_WZ]), diagnostics=diag)
