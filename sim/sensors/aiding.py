"""What a flight controller has besides the IMU: true airspeed and GPS velocity, with their noise and rates.

Both are sampled on their own (slower) clocks and appear in the IMU CSV only at the IMU sample that
follows each measurement; every other row holds NaN ("not measured at this sample", the CSV contract).

Defaults: a u-blox M8/M9-class receiver gives NED velocity at 5-10 Hz with about 0.05 m/s (static,
datasheet) to 0.1-0.2 m/s (in flight) of noise; a differential-pressure airspeed sensor (MS4525DO
class) gives true airspeed at 10-20 Hz with about 0.3-0.5 m/s of noise after the autopilot's
filtering. Latency is not modelled (the measurement is stamped at its true time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AidingModel", "Aiding", "simulate_aiding"]


@dataclass(frozen=True)
class AidingModel:
    gps_rate_hz: float = 5.0
    gps_vel_sigma_horizontal_m_s: float = 0.1
    gps_vel_sigma_vertical_m_s: float = 0.2
    airspeed_rate_hz: float = 10.0
    airspeed_sigma_m_s: float = 0.4

    def __post_init__(self) -> None:
        for name in ("gps_rate_hz", "airspeed_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v <= 100.0):
                raise ValueError(f"{name} must be a rate in Hz in (0, 100], got {v!r}")
        for name in ("gps_vel_sigma_horizontal_m_s", "gps_vel_sigma_vertical_m_s", "airspeed_sigma_m_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0.0):
                raise ValueError(f"{name} must be a noise sigma >= 0 in m/s, got {v!r}")


@dataclass(frozen=True)
class Aiding:
    airspeed_m_s: np.ndarray
    """(N,) true airspeed at the samples that carry a measurement, NaN elsewhere."""
    vel_ned_m_s: np.ndarray
    """(N, 3) GPS NED velocity at the samples with a fix, NaN elsewhere."""


def _sample_rows(t_s: np.ndarray, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """Indices of the first IMU sample at or after each tick of a clock at ``rate_hz`` (random phase)."""
    period = 1.0 / rate_hz
    ticks = np.arange(t_s[0] + rng.uniform(0.0, period), t_s[-1], period)
    rows = np.searchsorted(t_s, ticks)
    return np.unique(rows[rows < len(t_s)])


def simulate_aiding(t_s: np.ndarray, airspeed_true_m_s: np.ndarray, vel_ned_true_m_s: np.ndarray,
                    model: AidingModel, seed: int) -> Aiding:
    """Sparse, noisy airspeed and GPS velocity aligned with the IMU rows ``t_s``."""
    t = np.asarray(t_s, dtype=float)
    n = len(t)
    rng = np.random.default_rng(seed)
    airspeed = np.full(n, np.nan)
    vel = np.full((n, 3), np.nan)
    if n == 0:
        return Aiding(airspeed, vel)
    rows = _sample_rows(t, model.airspeed_rate_hz, rng)
    airspeed[rows] = np.asarray(airspeed_true_m_s)[rows] + rng.normal(0.0, model.airspeed_sigma_m_s, len(rows))
    rows = _sample_rows(t, model.gps_rate_hz, rng)
    sigma = np.array([model.gps_vel_sigma_horizontal_m_s] * 2 + [model.gps_vel_sigma_vertical_m_s])
    vel[rows] = np.asarray(vel_ned_true_m_s)[rows] + rng.normal(0.0, 1.0, (len(rows), 3)) * sigma
    return Aiding(airspeed, vel)
