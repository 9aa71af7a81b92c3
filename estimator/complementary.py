"""The streaming complementary filter: value in, value out, state readable and settable."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _entry
from . import kernel as K
from ._compiled import compiled
from .params import FilterParams
from .types import Attitude, FilterState, ImuSample
from .velocity_observer import O_BA, obs_noise_scale

_tuple_new = tuple.__new__

__all__ = ["ComplementaryFilter", "coefficients", "initial_state_vector", "replace_memory", "state_from_vector",
           "state_memory", "state_to_vector"]


EARTH_RATE_RAD_S = 7.292115e-5
"""The Earth's rotation rate against inertial space (rad/s), WGS 84."""
EARTH_RADIUS_M = 6_371_000.0
"""The Earth's mean radius (m), for the transport rate: the meridian and prime-vertical radii differ from it by
under 0.7 %, which changes an acceleration of a few hundredths of m/s^2 by a few ten-thousandths."""


def earth_terms(latitude_deg: float | None, time_reversed: bool = False) -> dict[str, float]:
    """The kernel's Earth coefficients (theory sec. 9, eq. 15): the Earth's rate in NED (its north and down components),
    ``tan(latitude)`` and ``1 / R`` for the transport rate; all zero for a flat, non-rotating Earth
    (``latitude_deg`` None). ``time_reversed`` (the offline estimate's backward pass, whose gyro and velocity are
    negated) negates the Earth's rate, so that its Coriolis acceleration and gyro term keep their physical sign;
    the transport rate, linear in the velocity, needs nothing."""
    if latitude_deg is None:
        return {"earth_rate_n_rad_s": 0.0, "earth_rate_d_rad_s": 0.0, "tan_latitude": 0.0, "inv_earth_radius_m": 0.0}
    lat = math.radians(latitude_deg)
    w = -EARTH_RATE_RAD_S if time_reversed else EARTH_RATE_RAD_S
    return {"earth_rate_n_rad_s": w * math.cos(lat), "earth_rate_d_rad_s": -w * math.sin(lat),
            "tan_latitude": math.tan(lat), "inv_earth_radius_m": 1.0 / EARTH_RADIUS_M}


def navigation_rate_ned_array(vel_ned_m_s: np.ndarray, latitude_deg: float) -> np.ndarray:
    """(N, 3) the NED frame's rate against inertial space (rad/s, NED) for velocities (N, 3) at ``latitude_deg``:
    the array form of the velocity observer's ``_navigation_rate_ned`` from the same :func:`earth_terms`."""
    e = earth_terms(latitude_deg)
    v = np.asarray(vel_ned_m_s, dtype=float)
    k = e["inv_earth_radius_m"]
    return np.column_stack([e["earth_rate_n_rad_s"] + v[:, 1] * k, -v[:, 0] * k,
                            e["earth_rate_d_rad_s"] - v[:, 1] * e["tan_latitude"] * k])


def coefficients(params: FilterParams) -> K.Coefficients:
    """The kernel's coefficients, derived once from the parameters (VQF's *Coefficients*): the fields of
    :class:`~estimator.kernel.Coefficients` taken from ``params`` by name, ``tau_s`` and ``tau_min_s``
    resolved, floats as floats (one compiled signature) and switches as booleans."""
    derived = {"tau_s": params.resolved_tau_s, "tau_min_s": params.effective_tau_min_s,
               "adaptive_tau": params.adaptive_tau, "noise_known": params.noise_known,
               "observer_gyro_noise_rad_sqrt_s": params.observer_gyro_noise_rad_sqrt_s,
               "observer_accel_noise_m_s_sqrt_s": params.observer_accel_noise_m_s_sqrt_s,
               "gnss_max_latency_s": params.resolved_gnss_max_latency_s,
               "accel_bias_sigma_m_s2": params.resolved_accel_bias_sigma_m_s2,
               "gyro_scale_sigma": params.resolved_gyro_scale_sigma,
               "gyro_bias_sigma_rad_s": params.resolved_gyro_bias_sigma_rad_s, **earth_terms(params.latitude_deg)}
    values = {}
    for name in K.Coefficients._fields:
        value = derived[name] if name in derived else getattr(params, name)
        values[name] = value if isinstance(value, bool) else float(value)
    return K.Coefficients(**values)


def initial_state_vector(params: FilterParams) -> list[float]:
    """The state of a filter that has seen no sample yet."""
    s = [0.0] * K.N_STATE
    s[K.S_QW] = 1.0
    s[K.S_BX], s[K.S_BY], s[K.S_BZ] = params.initial_gyro_bias_rad_s
    s[K.S_TILT_ERR] = math.nan
    return s


_MEMORY = slice(K.S_IW, K.N_STATE)
_DEFAULT_COEF = coefficients(FilterParams())
_NAN = math.nan
_ndarray = np.ndarray
_F64 = np.dtype(np.float64)


def state_to_vector(state: FilterState, coef: K.Coefficients) -> list[float]:
    """The kernel vector of a :class:`FilterState`. Without ``memory`` the gated filter's memory starts
    afresh from ``q`` (all of the attitude in the gyro path, the low-pass primed at the next sample)."""
    s = [0.0] * K.N_STATE
    if state.memory is not None:
        if len(state.memory) != K.N_STATE - K.S_IW:
            raise ValueError(f"FilterState.memory must hold {K.N_STATE - K.S_IW} values, got {len(state.memory)}")
        s[_MEMORY] = [float(v) for v in state.memory]
    s[K.S_QW], s[K.S_QX], s[K.S_QY], s[K.S_QZ] = (float(v) for v in state.q)
    if state.memory is None:
        s[K.S_IW], s[K.S_IX], s[K.S_IY], s[K.S_IZ] = s[K.S_QW], s[K.S_QX], s[K.S_QY], s[K.S_QZ]
        s[K.S_AW] = 1.0
        s[K.S_TAU] = coef.tau_s if coef.plain else coef.startup_tau_s
    s[K.S_BX], s[K.S_BY], s[K.S_BZ] = (float(v) for v in state.gyro_bias_rad_s)
    s[K.S_T] = float(state.t_last_s)
    s[K.S_INIT] = 1.0 if state.initialised else 0.0
    s[K.S_TILT_ERR] = math.nan
    s[K.S_N_USED] = float(state.samples_used)
    s[K.S_N_SKIPPED] = float(state.samples_skipped)
    s[K.S_N_RESETS] = float(state.resets)
    return s


def state_memory(state: FilterState) -> dict[str, tuple[float, ...]]:
    """A named view of ``state.memory``: slot group name (see ``gyrovert.estimator.kernel.STATE_LAYOUT``) -> values."""
    if state.memory is None:
        return {}
    return {name: tuple(state.memory[first - K.S_IW:first - K.S_IW + size])
            for name, first, size, _unit, _meaning in K.STATE_LAYOUT if first >= K.S_IW}


def observer_accel_bias_m_s2(state: FilterState) -> tuple[float, float, float] | None:
    """The velocity observer's accelerometer-bias estimate (m/s^2, body FRD) held in ``state``, or None when the
    state has no memory yet. Zeros until the observer has run with the bias state on (a raw receiver's
    velocity, ``accel_bias_sigma_m_s2`` > 0)."""
    observer = state_memory(state).get("observer")
    return None if observer is None else tuple(float(v) for v in observer[O_BA:O_BA + 3])


def observer_gnss_noise_scale(state: FilterState) -> float | None:
    """The scale on the declared GNSS velocity variance that the velocity observer's innovations have shown (1:
    consistent with ``gnss_vel_sigma_m_s``; at most ``velocity_observer.NOISE_SCALE_MAX``), or None when the
    state has no memory yet."""
    observer = state_memory(state).get("observer")
    return None if observer is None else float(obs_noise_scale(observer, 0))


def replace_memory(state: FilterState, **groups) -> FilterState:
    """``state`` with the named groups of its memory replaced (names as in :func:`state_memory`)."""
    memory = list(state.memory if state.memory is not None else state_to_vector(state, _DEFAULT_COEF)[_MEMORY])
    layout = {name: (first, size) for name, first, size, _unit, _meaning in K.STATE_LAYOUT if first >= K.S_IW}
    for name, values in groups.items():
        if name not in layout:
            raise ValueError(f"no memory group named {name!r}; expected one of {', '.join(layout)}")
        first, size = layout[name]
        values = [float(v) for v in (values if size > 1 else [values])]
        if len(values) != size:
            raise ValueError(f"memory group {name!r} holds {size} values, got {len(values)}")
        memory[first - K.S_IW:first - K.S_IW + size] = values
    return dataclasses.replace(state, memory=tuple(memory))


def state_from_vector(s) -> FilterState:
    return FilterState(
        q=(float(s[K.S_QW]), float(s[K.S_QX]), float(s[K.S_QY]), float(s[K.S_QZ])),
        gyro_bias_rad_s=(float(s[K.S_BX]), float(s[K.S_BY]), float(s[K.S_BZ])),
        t_last_s=float(s[K.S_T]),
        initialised=s[K.S_INIT] > 0.5,
        samples_used=int(s[K.S_N_USED]),
        samples_skipped=int(s[K.S_N_SKIPPED]),
        resets=int(s[K.S_N_RESETS]),
        memory=tuple(float(v) for v in s[_MEMORY]),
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

    def __init__(self, params: FilterParams | None = None, *, backend: str | None = None,
                 **overrides: object) -> None:
        """``backend``: None / "auto" (the compiled kernel when numba is installed, unless
        GYROVERT_PURE_PYTHON=1), "python" or "numba" (see :func:`gyrovert.estimator.backend`); same numbers."""
        if params is None:
            params = FilterParams(**overrides)
        elif overrides:
            raise ValueError("give either a FilterParams or keyword overrides, not both")
        if not isinstance(params, FilterParams):
            raise ValueError(f"params must be a FilterParams, got {type(params).__name__}")
        self._params = params
        self._coef = coefficients(params)
        self._sigma = params.predicted_tilt_sigma_rad
        fast = compiled(backend)
        if fast is None:
            self._buf = None
            self._step = self._step_rows = None
        else:
            # state, coefficients and sigma in one buffer (see estimator._entry); self._s is its state part
            self._buf = np.array(_entry.pack(initial_state_vector(params), self._coef, self._sigma))
            self._step, self._step_rows = fast.step_buffer_entry, fast.step_rows_entry
        self._set_state_vector(initial_state_vector(params))

    def _set_state_vector(self, s: list[float]) -> None:
        if self._buf is None:
            self._s = s
        else:
            self._buf[:K.N_STATE] = s
            self._s = self._buf[:K.N_STATE]

    @property
    def backend(self) -> str:
        """The kernel this filter runs: "numba" or "python"."""
        return "python" if self._buf is None else "numba"

    @property
    def params(self) -> FilterParams:
        return self._params

    @property
    def tau_s(self) -> float:
        """The time constant in use (s), resolved from the parameters."""
        return self._coef.tau_s

    def reset(self) -> None:
        """Forget everything: the next sample initialises the attitude again."""
        self._set_state_vector(initial_state_vector(self._params))

    @property
    def state(self) -> FilterState:
        return state_from_vector(self._s)

    @state.setter
    def state(self, value: FilterState) -> None:
        if not isinstance(value, FilterState):
            raise ValueError(f"state must be a FilterState, got {type(value).__name__}")
        self._set_state_vector(state_to_vector(value, self._coef))

    def checkpoint(self) -> object:
        """A copy of the whole state (one small array copy) for :meth:`rollback`.

        Why: a live caller that learns only after a sample that an aiding value belonged to it (the
        autopilot sends the IMU sample first) rolls back and runs that sample again with the aiding,
        so the state is the one the batch form gives with the aiding at that sample."""
        return list(self._s)

    def rollback(self, checkpoint: object) -> None:
        """Return to the state saved by :meth:`checkpoint` (of this filter)."""
        self._set_state_vector(list(checkpoint))

    def update(self, t_s: float, gyro_rad_s, accel_m_s2, *, airspeed_m_s: float | None = None,
               vel_ned_m_s=None) -> Attitude:
        """One sample: time in s (sensor clock), gyro in rad/s and specific force in m/s^2, body FRD.

        Aiding, when the vehicle has it at this sample (None otherwise): true airspeed in m/s (forward
        flight along body x), or velocity in m/s NED (GPS). The gated filter removes the kinematic
        acceleration they imply from the specific force; the plain filter ignores them.
        """
        rows = self._step_rows
        if (rows is not None and type(gyro_rad_s) is _ndarray and type(accel_m_s2) is _ndarray
                and gyro_rad_s.dtype is _F64 and accel_m_s2.dtype is _F64 and gyro_rad_s.ndim == accel_m_s2.ndim == 1
                and vel_ned_m_s is None):
            # The common case, a MAVLink loop's float64 numpy rows, with as little Python as possible (every
            # operation here costs a visible share of the call): they go to the compiled step as they are. The
            # entry point takes exactly that type (checked above: it would not refuse another dtype or rank).
            try:
                return _tuple_new(Attitude, rows(self._buf, t_s, gyro_rad_s, accel_m_s2,
                                                 _NAN if airspeed_m_s is None else airspeed_m_s))
            except (TypeError, ValueError):
                pass  # the general path gives these the same treatment as the Python kernel
        step = self._step
        if step is not None:
            # Floats (or sequences of them): the compiled entry point converts them itself (and raises
            # TypeError before touching the state when it cannot).
            try:
                gx, gy, gz = gyro_rad_s.tolist() if type(gyro_rad_s) is _ndarray else gyro_rad_s
                ax, ay, az = accel_m_s2.tolist() if type(accel_m_s2) is _ndarray else accel_m_s2
                if vel_ned_m_s is None:
                    vn = ve = vd = _NAN
                else:
                    vn, ve, vd = vel_ned_m_s.tolist() if type(vel_ned_m_s) is _ndarray else vel_ned_m_s
                return _tuple_new(Attitude, step(self._buf, t_s, gx, gy, gz, ax, ay, az,
                                                 _NAN if airspeed_m_s is None else airspeed_m_s, vn, ve, vd))
            except (TypeError, ValueError):
                pass  # the general path gives these the same treatment as the Python kernel
        return self._update_converted(t_s, gyro_rad_s, accel_m_s2, airspeed_m_s, vel_ned_m_s)

    def _update_converted(self, t_s, gyro_rad_s, accel_m_s2, airspeed_m_s, vel_ned_m_s) -> Attitude:
        """The general path (and the pure-Python kernel's only one): every value through ``float()``; what
        cannot be converted is NaN (a bad sample, counted by the kernel) or, for aiding, not used."""
        try:
            gx, gy, gz = gyro_rad_s.tolist() if type(gyro_rad_s) is _ndarray else gyro_rad_s
            ax, ay, az = accel_m_s2.tolist() if type(accel_m_s2) is _ndarray else accel_m_s2
            gx = float(gx)
            gy = float(gy)
            gz = float(gz)
            ax = float(ax)
            ay = float(ay)
            az = float(az)
            t = float(t_s)
        except (TypeError, ValueError):
            gx = gy = gz = ax = ay = az = t = math.nan  # counted as bad input by the kernel
        airspeed = math.nan
        vn = ve = vd = math.nan
        try:
            if airspeed_m_s is not None:
                airspeed = float(airspeed_m_s)
            if vel_ned_m_s is not None:
                vn, ve, vd = vel_ned_m_s.tolist() if type(vel_ned_m_s) is _ndarray else vel_ned_m_s
                vn = float(vn)
                ve = float(ve)
                vd = float(vd)
        except (TypeError, ValueError):
            airspeed = vn = ve = vd = math.nan  # unusable aiding is simply not used
        if self._step is not None:
            return _tuple_new(Attitude, self._step(self._buf, t, gx, gy, gz, ax, ay, az, airspeed, vn, ve, vd))
        K.step(self._s, self._coef, t, gx, gy, gz, ax, ay, az, airspeed, vn, ve, vd)
        return self._attitude(t)

    def update_sample(self, sample: ImuSample) -> Attitude:
        """:meth:`update` for an :class:`ImuSample`."""
        return self.update(sample.t_s, sample.gyro_rad_s, sample.accel_m_s2, airspeed_m_s=sample.airspeed_m_s,
                           vel_ned_m_s=sample.vel_ned_m_s)

    def _attitude(self, t: float) -> Attitude:
        """The record the compiled path's ``step_attitude`` returns, built from the Python kernel's state."""
        return _tuple_new(Attitude, K.attitude_tuple(self._s, self._coef, t, self._sigma))
