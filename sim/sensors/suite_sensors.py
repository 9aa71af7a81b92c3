"""The suite's sensor streams: the IMU with timestamp jitter and gaps, GNSS velocity late and with dropouts,
airspeed lagged and noisy. Everything is drawn from one seed.

What a real flight controller hands a companion estimator, beyond :mod:`gyrovert.sim.sensors.aiding`'s clean version:

* IMU: the preset's errors (drawn per run by :func:`gyrovert.sim.sensors.imu_model.simulate_imu`), timestamp jitter as a
  fraction of the period (the sensor's clock against the autopilot's), and gaps: spans of samples that
  never arrive (a bus stall, a logging hiccup); the next sample comes after a long ``dt``.
* GNSS velocity at 5 or 10 Hz: each fix is the true velocity at its measurement instant plus noise,
  delivered ``latency_s`` later (at the first IMU sample at or after arrival: the estimator sees the fix
  late and is not told by how much); no fixes during dropouts.
* Airspeed (planes only; the multicopter has none): true airspeed through a first-order lag (the
  pneumatic line and the autopilot's filter), plus noise, at 10-20 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gyrovert.sim.sensors.imu_model import ImuErrorModel, ImuRecord, simulate_imu

__all__ = ["SensorSpec", "Streams", "make_streams"]


@dataclass(frozen=True)
class SensorSpec:
    """The sensor conditions of one run (drawn by :func:`gyrovert.sim.bench.suite.draw_spec`)."""

    imu_jitter_frac: float
    """1-sigma timestamp jitter as a fraction of the IMU period (clipped to +-0.4 period)."""
    imu_gaps: tuple[tuple[float, float], ...]
    """(start, length) in s of spans with no IMU sample."""
    gnss_rate_hz: float
    gnss_latency_s: float
    gnss_sigma_m_s: float
    """Horizontal velocity noise, 1 sigma; vertical is twice that."""
    gnss_dropouts: tuple[tuple[float, float], ...]
    """(start, length) in s of spans with no fix."""
    airspeed_rate_hz: float
    airspeed_lag_s: float
    airspeed_sigma_m_s: float
    has_airspeed: bool = True

    def as_dict(self) -> dict:
        return {k: (list(map(list, v)) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Streams:
    imu: ImuRecord
    """The IMU as streamed; ``kept`` marks the truth samples that arrived."""
    vel_ned_m_s: np.ndarray
    """(M, 3) GNSS velocity at the IMU rows where a fix arrives, NaN elsewhere."""
    airspeed_m_s: np.ndarray
    """(M,) airspeed at the rows where a reading arrives, NaN elsewhere."""
    gnss_fixes: int
    airspeed_readings: int
    gnss_valid_t_s: np.ndarray
    """(M,) the time of validity of the fix at each row of ``vel_ned_m_s`` (what it measured), NaN elsewhere."""


def _in_spans(t: np.ndarray, spans) -> np.ndarray:
    out = np.zeros(t.shape, dtype=bool)
    for a, length in spans:
        out |= (t >= a) & (t < a + length)
    return out


def _lag(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """First-order lag ``tau dy/dt = x - y`` on an even grid, exact discretisation, starting settled."""
    if tau_s <= 0.0 or len(x) < 2:
        return x.copy()
    a = float(np.exp(-(t[1] - t[0]) / tau_s))
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, len(x)):
        y[k] = a * y[k - 1] + (1.0 - a) * x[k]
    return y


def _deliver(t_rows: np.ndarray, t_arrive: np.ndarray) -> np.ndarray:
    """Row index of the first IMU sample at or after each arrival; -1 when after the end."""
    rows = np.searchsorted(t_rows, t_arrive)
    return np.where(rows < len(t_rows), rows, -1)


def make_streams(t_true_s: np.ndarray, gyro_rad_s: np.ndarray, specific_force_m_s2: np.ndarray,
                 vel_ned_true_m_s: np.ndarray, airspeed_true_m_s: np.ndarray, model: ImuErrorModel,
                 spec: SensorSpec, seed: int) -> Streams:
    """The streams of one run from the truth sampled on the IMU's clock ``t_true_s`` (even spacing)."""
    t = np.asarray(t_true_s, dtype=float)
    dt = float(np.median(np.diff(t)))
    model = replace(model, timestamp_jitter_s=spec.imu_jitter_frac * dt)
    imu = simulate_imu(t, gyro_rad_s, specific_force_m_s2, model, seed)
    gap = _in_spans(t, spec.imu_gaps)
    gap[0] = False
    keep_rows = ~gap[imu.kept]
    imu = replace(imu, t_s=imu.t_s[keep_rows], gyro_rad_s=imu.gyro_rad_s[keep_rows],
                  accel_m_s2=imu.accel_m_s2[keep_rows], kept=imu.kept & ~gap)
    rows_t = imu.t_s
    m = len(rows_t)
    rng = np.random.default_rng([seed, 2])

    vel = np.full((m, 3), np.nan)
    period = 1.0 / spec.gnss_rate_hz
    ticks = np.arange(t[0] + rng.uniform(0.0, period), t[-1], period)
    ticks = ticks[~_in_spans(ticks, spec.gnss_dropouts)]
    truth = np.column_stack([np.interp(ticks, t, vel_ned_true_m_s[:, j]) for j in range(3)])
    sigma = np.array([1.0, 1.0, 2.0]) * spec.gnss_sigma_m_s
    fixes = truth + rng.normal(0.0, 1.0, truth.shape) * sigma
    rows = _deliver(rows_t, ticks + spec.gnss_latency_s)
    ok = rows >= 0
    vel[rows[ok]] = fixes[ok]  # two fixes on one row (after a gap): the later one wins, as on a real link
    valid_t = np.full(m, np.nan)
    valid_t[rows[ok]] = ticks[ok]

    airspeed = np.full(m, np.nan)
    n_air = 0
    if spec.has_airspeed:
        lagged = _lag(t, np.asarray(airspeed_true_m_s, dtype=float), spec.airspeed_lag_s)
        period = 1.0 / spec.airspeed_rate_hz
        ticks = np.arange(t[0] + rng.uniform(0.0, period), t[-1], period)
        values = np.interp(ticks, t, lagged) + rng.normal(0.0, spec.airspeed_sigma_m_s, len(ticks))
        rows = _deliver(rows_t, ticks)
        ok = rows >= 0
        airspeed[rows[ok]] = values[ok]
        n_air = int(np.isfinite(airspeed).sum())
    return Streams(imu=imu, vel_ned_m_s=vel, airspeed_m_s=airspeed, gnss_fixes=int(np.isfinite(vel[:, 0]).sum()),
                   airspeed_readings=n_air, gnss_valid_t_s=valid_t)
