"""The batch forms: the same kernel as the streaming filter, looped over numpy arrays, and the acausal
(offline) estimate built from a forward and a backward pass of it."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from . import kernel as K
from ._compiled import compiled
from .complementary import (
    _DEFAULT_COEF,
    coefficients,
    earth_terms,
    initial_state_vector,
    state_from_vector,
    state_to_vector,
)
from .heading import HeadingEstimate, HeadingParams, estimate_heading
from .params import FilterParams
from .quaternion import advance_array, conjugate_array, rotate_array, to_euler_array
from .types import FilterState
from .velocity_observer import O_L, obs_stop
from .yaw_gsf import G_ACTIVE

__all__ = ["Estimate", "estimate", "estimate_offline"]

_DEFAULT_PARAMS = FilterParams()  # frozen: one instance serves every call without parameters


@dataclass(frozen=True)
class Estimate:
    """Per-sample results of :func:`estimate`, one row per input sample."""

    t_s: np.ndarray
    q: np.ndarray
    """(N, 4) quaternions body FRD -> NED, ``[w, x, y, z]``."""
    rates_rad_s: np.ndarray
    """(N, 3) body rates minus bias."""
    status: np.ndarray
    """(N,) :class:`~estimator.Status` bits."""
    accel_weight: np.ndarray
    tilt_error_rad: np.ndarray
    gyro_bias_rad_s: np.ndarray
    """(N, 3)."""
    tau_s: np.ndarray
    """(N,) time constant of the accelerometer low-pass at each sample."""
    predicted_tilt_sigma_rad: float
    final_state: FilterState
    heading: HeadingEstimate | None = None
    """The magnetometer heading stage's results when ``mag`` was given (``q`` then has its heading)."""

    def __len__(self) -> int:
        return len(self.t_s)

    @cached_property
    def _euler(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return to_euler_array(self.q)

    @property
    def roll_rad(self) -> np.ndarray:
        """(N,) ZYX roll, computed from ``q`` when first asked for (a batch need not pay for angles)."""
        return self._euler[0]

    @property
    def pitch_rad(self) -> np.ndarray:
        """(N,) ZYX pitch."""
        return self._euler[1]

    @property
    def yaw_rad(self) -> np.ndarray:
        """(N,) ZYX yaw (gyro-integrated; heading from velocity aiding when it sees acceleration)."""
        return self._euler[2]

    @property
    def gated(self) -> np.ndarray:
        """(N,) bool: the gate was closed (gyro only)."""
        from .types import Status

        return (self.status & Status.GATED) > 0


def _as_columns(name: str, values, n: int, width: int) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    expected = (n,) if width == 1 else (n, width)
    if a.shape != expected:
        raise ValueError(f"{name} must have shape {expected}, got {a.shape}")
    return a


def estimate(t_s, gyro_rad_s, accel_m_s2, params: FilterParams | None = None,
             initial_state: FilterState | None = None, *, airspeed_m_s=None, vel_ned_m_s=None,
             backend: str | None = None, mag=None, heading_params: HeadingParams | None = None,
             _time_reversed: bool = False) -> Estimate:
    """Run the filter over a whole record; the same numbers as calling ``update`` per sample.

    ``t_s`` (N,) in s, ``gyro_rad_s`` (N, 3) in rad/s, ``accel_m_s2`` (N, 3) specific force in m/s^2,
    body FRD. Optional aiding: ``airspeed_m_s`` (N,) and ``vel_ned_m_s`` (N, 3), NaN at samples where not
    measured. ``initial_state`` resumes from a saved :class:`FilterState` (split-and-resume equals one run).
    ``backend``: None / "auto" (compiled when numba is installed), "python" or "numba"; the same numbers.
    ``mag`` (N, 3), body FRD, any unit, NaN where not measured: the heading stage
    (:mod:`gyrovert.estimator.heading`, ``heading_params``) then corrects the yaw of ``q``; roll and pitch
    are unchanged. ``_time_reversed`` (private): the record is the offline estimate's backward pass, whose
    Earth's rate is negated with its gyro (:func:`~estimator.complementary.earth_terms`).
    """
    params = params if params is not None else _DEFAULT_PARAMS
    t = np.asarray(t_s, dtype=float).reshape(-1)
    n = t.shape[0]
    gyro = _as_columns("gyro_rad_s", gyro_rad_s, n, 3)
    accel = _as_columns("accel_m_s2", accel_m_s2, n, 3)
    airspeed = None if airspeed_m_s is None else _as_columns("airspeed_m_s", airspeed_m_s, n, 1)
    vel = None if vel_ned_m_s is None else _as_columns("vel_ned_m_s", vel_ned_m_s, n, 3)

    c = coefficients(params) if params is not _DEFAULT_PARAMS else _DEFAULT_COEF
    if _time_reversed and params.latitude_deg is not None:
        c = c._replace(**earth_terms(params.latitude_deg, time_reversed=True))
    s = state_to_vector(initial_state, c) if initial_state is not None else initial_state_vector(params)
    q_out = np.empty((n, 4))
    rates = np.empty((n, 3))
    bias = np.empty((n, 3))
    diag = np.empty((n, 4))  # status, accel weight, tilt error, tau
    status = None  # the status bits as integers, when the loop wrote them so
    fast = compiled(backend)
    if fast is not None:
        s = np.array(s, dtype=np.float64)
        f64 = np.float64
        t_c, gyro_c, accel_c = (np.ascontiguousarray(a, dtype=f64) for a in (t, gyro, accel))
        if airspeed is None and vel is None:  # nothing to allocate for absent aiding
            status = np.empty(n, dtype=np.int64)
            fast.run_batch_unaided(s, c, t_c, gyro_c, accel_c, q_out, rates, bias, diag, status)
        else:
            airspeed = np.full(n, np.nan) if airspeed is None else np.ascontiguousarray(airspeed, dtype=f64)
            vel = np.full((n, 3), np.nan) if vel is None else np.ascontiguousarray(vel, dtype=f64)
            fast.run_batch(s, c, t_c, gyro_c, accel_c, airspeed, vel, q_out, rates, bias, diag)
    else:
        airspeed = np.full(n, np.nan) if airspeed is None else airspeed
        vel = np.full((n, 3), np.nan) if vel is None else vel
        step, record = K.step, K.record
        rows = np.column_stack([t, gyro, accel, airspeed, vel]).tolist()
        for i, row in enumerate(rows):
            step(s, c, *row)
            record(s, c, i, q_out, rates, bias, diag)

    if status is None:  # the loops that do not write the integer status keep it in diag
        status = diag[:, 0].astype(np.int64)
    heading = None
    if mag is not None:
        from .types import Status

        heading = estimate_heading(t, q_out, rates, mag, heading_params,
                                   gnss_heading=(status & Status.AIDED_VELOCITY) > 0)
        q_out = heading.q
    return Estimate(
        t_s=t.copy(),
        q=q_out,
        rates_rad_s=rates,
        status=status,
        accel_weight=diag[:, 1],
        tilt_error_rad=diag[:, 2],
        gyro_bias_rad_s=bias,
        tau_s=diag[:, 3],
        predicted_tilt_sigma_rad=params.predicted_tilt_sigma_rad,
        final_state=state_from_vector(s),
        heading=heading,
    )


def _up_in_body(q: np.ndarray) -> np.ndarray:
    """The NED up direction (0, 0, -1) expressed in body axes, for each q (N, 4)."""
    return rotate_array(conjugate_array(q), np.broadcast_to([0.0, 0.0, -1.0], q.shape[:-1] + (3,)))


def _time_reversed(state: FilterState, t_start_s: float) -> FilterState | None:
    """The forward pass's final state as the backward pass's initial one: the same attitude, frames, bias
    estimate, heading alignment and filter memory, with every rate and velocity negated (time runs the other
    way) and the integrals over the current velocity interval and heading window emptied. The backward pass
    then starts where the forward one ended instead of from scratch (unknown bias, unknown heading)."""
    if not state.initialised or state.memory is None:
        return None
    s = [0.0] * K.N_STATE
    s[K.S_IW:] = list(state.memory)
    m = K.S_IW
    for i in (K.S_VX, K.S_VY, K.S_VZ, K.S_RGX, K.S_RGY, K.S_RGZ, K.S_AS, K.S_GVN, K.S_GVE, K.S_GVD,
              K.S_CRX, K.S_CRY):
        s[i] = -s[i]
    for i in (K.S_JX, K.S_JY, K.S_JZ, K.S_J_T, K.S_HWX, K.S_HWY, K.S_HWZ, K.S_HWN, K.S_HWE, K.S_HW_T):
        s[i] = 0.0
    s[K.S_AS_T] = s[K.S_GV_T] = t_start_s  # the last aiding samples are those of the first backward sample
    s[K.S_GSF + G_ACTIVE] = 0.0  # and the Gaussian sum of yaws (its velocities run forwards)
    obs_stop(s, K.S_OBS)  # the observer restarts (its velocity and buffer run forwards); its latency and the
    # accelerometer bias (the sensor's, the same backwards) are kept
    return FilterState(q=state.q, gyro_bias_rad_s=tuple(-b for b in state.gyro_bias_rad_s), t_last_s=t_start_s,
                       initialised=True, memory=tuple(s[m:]))


def _latency_s(state: FilterState) -> float:
    """The GNSS latency the forward pass's velocity observer estimated (0 when it never ran)."""
    if state.memory is None:
        return 0.0
    return float(state.memory[K.S_OBS + O_L - K.S_IW])


def _late_again(t_back: np.ndarray, vel_back: np.ndarray, latency_s: float) -> np.ndarray:
    """Reversed in time, a fix that arrived ``latency_s`` after its measurement would come that much *before*
    it, which no causal filter can use: each fix is moved ``2 latency_s`` later (to the first sample at or
    after), so the backward pass sees it as late as the forward one did."""
    if latency_s <= 0.0:
        return vel_back
    rows = np.flatnonzero(np.isfinite(vel_back).all(axis=1))
    dest = np.searchsorted(t_back, t_back[rows] + 2.0 * latency_s)
    ok = dest < len(t_back)
    out = np.full_like(vel_back, np.nan)
    out[dest[ok]] = vel_back[rows[ok]]
    return out


def estimate_offline(t_s, gyro_rad_s, accel_m_s2, params: FilterParams | None = None, *, airspeed_m_s=None,
                     vel_ned_m_s=None, backend: str | None = None) -> Estimate:
    """Acausal estimate for log analysis: uses the future as well as the past.

    A forward pass and a backward pass (time reversed) of the same filter, then the inclination: without aiding,
    the complementary filter's zero-phase form (the gyro alone with the passes' mean bias, the specific force
    low-passed forwards and backwards in its frame where neither pass gated; theory sec. 8); with airspeed or
    velocity, the mean of the two passes' body-frame vertical. The heading is the forward pass's. Running backwards,
    sample ``i`` is reached from ``i + 1``: the rate over that step is ``-gyro[i + 1]`` (sample ``k``
    carries the rate over ``(t[k-1], t[k]]``), and velocity and airspeed are negated so that their time
    derivative and ``omega x v`` keep their physical sign. The backward pass starts from the forward pass's
    final state, time-reversed. Diagnostics are the forward pass's. Both passes run at the samples' own times;
    ``imu_delay_s`` moves the combined attitude forward, as the streaming output is.
    """
    params = params if params is not None else FilterParams()
    delay_s = params.imu_delay_s
    params = replace(params, imu_delay_s=0.0)  # both passes at the samples' times; the delay is applied last
    t = np.asarray(t_s, dtype=float).reshape(-1)
    n = t.shape[0]
    gyro = _as_columns("gyro_rad_s", gyro_rad_s, n, 3)
    accel = _as_columns("accel_m_s2", accel_m_s2, n, 3)
    fwd = estimate(t, gyro, accel, params, airspeed_m_s=airspeed_m_s, vel_ned_m_s=vel_ned_m_s, backend=backend)
    if n < 2:
        return replace(fwd, q=advance_array(fwd.q, fwd.rates_rad_s, delay_s))
    t_back = t[-1] - t[::-1]
    gyro_back = -np.concatenate([gyro[-1:], gyro[:0:-1]], axis=0)
    as_back = None if airspeed_m_s is None else -np.asarray(airspeed_m_s, float)[::-1]
    vel_back = None if vel_ned_m_s is None else _late_again(t_back, -np.asarray(vel_ned_m_s, float)[::-1],
                                                             _latency_s(fwd.final_state))
    bwd = estimate(t_back, gyro_back, accel[::-1], params, initial_state=_time_reversed(fwd.final_state, t_back[0]),
                   airspeed_m_s=as_back, vel_ned_m_s=vel_back, backend=backend, _time_reversed=True)
    u_f = _up_in_body(fwd.q)
    if airspeed_m_s is None and vel_ned_m_s is None:
        u = _zero_phase_up(t, gyro, accel, fwd, bwd, u_f, params, backend)
    else:
        u = _mean_up(u_f, bwd)
    q = _tilted(fwd.q, u_f, u)
    return replace(fwd, q=advance_array(q, fwd.rates_rad_s, delay_s))


def _mean_up(u_f: np.ndarray, bwd: Estimate) -> np.ndarray:
    """The aided offline vertical: the mean of the two passes' body-frame up (``u_f`` the forward pass's; each
    pass removed the kinematic acceleration its aiding measured), the forward pass's where the backward one had
    not initialised."""
    from .types import Status

    ok_b = (bwd.status[::-1] & Status.INITIALISED) > 0
    u = u_f + np.where(ok_b[:, None], _up_in_body(bwd.q[::-1]), u_f)
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _zero_phase_up(t, gyro, accel, fwd: Estimate, bwd: Estimate, u_f: np.ndarray, params: FilterParams,
                   backend) -> np.ndarray:
    """The unaided offline vertical (theory sec. 8): the complementary filter in its zero-phase form. The gyro
    alone (bias: the mean of the two passes' estimates) carries the attitude; the specific force, turned into
    that attitude's earth frame, is low-passed forwards and backwards (a second-order Butterworth with cut-off
    ``1 / tau`` at the passes' own ``tau``: no phase, and the least error of eq. 14), and where it points is the
    vertical. A sample where either pass did not use its accelerometer (gated, a steady turn's vertical, a bad
    or too small specific force) has no weight: the low-pass runs on the weighted force and on the weights, and
    their ratio bridges it on the gyro from both sides. Near such samples, and within about ``tau`` of the
    record's ends and of its long gaps (the low-pass starts from nothing), the low-passed weight is below 1 and
    the two passes' mean takes that share (in a long gated stretch or a steady turn it is all of it: their
    vertical has what the zero-phase form left out)."""
    from . import _entry
    from .types import Status

    fast = compiled(backend)
    run = fast if fast is not None else _entry
    n = t.shape[0]
    bias = 0.5 * (fwd.gyro_bias_rad_s - bwd.gyro_bias_rad_s[::-1])  # the backward pass's gyro is negated
    q3 = np.empty((n, 4))
    q0 = fwd.q[0]
    run.strapdown(t, np.ascontiguousarray(gyro), np.ascontiguousarray(bias), float(q0[0]), float(q0[1]),
                  float(q0[2]), float(q0[3]), params.max_gap_s, q3)
    f_earth = rotate_array(q3, accel)
    both = fwd.status & bwd.status[::-1]
    either = fwd.status | bwd.status[::-1]
    trusted = ((both & Status.ACCEL_USED) > 0) & ((either & (Status.GATED | Status.STEADY_TURN)) == 0)
    w = (np.isfinite(f_earth).all(axis=1) & trusted).astype(float)
    x = np.column_stack([np.where(w[:, None] > 0, f_earth, 0.0), w])
    tau = 0.5 * (fwd.tau_s + bwd.tau_s[::-1])
    tau = np.where(np.isfinite(tau) & (tau > 0), tau, params.resolved_tau_s)
    y1 = np.empty_like(x)
    y2 = np.empty_like(x)
    scratch = np.empty(4)
    run.lowpass2_pass(t, x, tau, params.max_gap_s, False, y1, scratch)
    run.lowpass2_pass(t, y1, tau, params.max_gap_s, True, y2, scratch)
    up_earth = y2[:, :3]
    length = np.linalg.norm(up_earth, axis=1)
    share = np.clip(y2[:, 3], 0.0, 1.0)  # the low-passed weight: 1 far from any sample without weight
    share[~(length > 1e-9)] = 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        u_zp = rotate_array(conjugate_array(q3), up_earth / length[:, None])
    u = share[:, None] * np.where(share[:, None] > 0, u_zp, 0.0) + (1.0 - share[:, None]) * _mean_up(u_f, bwd)
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _tilted(q: np.ndarray, u_from: np.ndarray, u_to: np.ndarray) -> np.ndarray:
    """``q`` tilted (a body-frame rotation) so that its body-frame up ``u_from`` becomes ``u_to``: the
    heading stays the forward pass's."""
    axis = np.cross(u_to, u_from)
    sin_a = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin_a, np.clip(np.sum(u_to * u_from, axis=1), -1.0, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(sin_a[:, None] > 1e-15, axis / sin_a[:, None], 0.0)
    return advance_array(q, unit * angle[:, None], 1.0)  # q exp(r / 2) for the rotation vector r
