"""One bench run: fly a scenario, measure it with the IMU model, run every estimator, score them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gyrovert.estimator import Estimate, FilterParams
from gyrovert.sim.bench import references
from gyrovert.sim.bench.scoring import bias_floor_deg, score
from gyrovert.sim.flight.fly import Flight, fly
from gyrovert.sim.flight.scenarios import get_scenario
from gyrovert.sim.sensors.aiding import Aiding, AidingModel, simulate_aiding
from gyrovert.sim.sensors.imu_model import ImuRecord, preset, simulate_imu

__all__ = ["BenchResult", "run_bench", "ESTIMATORS"]

ESTIMATORS = ("gyrovert", "gyrovert_aided", "plain", "vqf", "fusion", "accel_only", "gyrovert_9d")
"""Columns of the report, in order: gyrovert unaided and aided by the bench's airspeed and GPS velocity,
the plain filter, the references, accelerometer-only tilt, and ``gyrovert_9d``: the aided filter with the
simulated magnetometer (:mod:`gyrovert.sim.sensors.mag_model`) and the heading stage."""


@dataclass
class BenchResult:
    flight: Flight
    imu_preset: str
    seed: int
    imu: ImuRecord
    aiding: Aiding
    q_true: np.ndarray
    """(M, 4) truth at the IMU samples that reached the estimator."""
    estimate: Estimate
    """gyrovert (aided when available), the one written to estimate.csv."""
    quaternions: dict[str, np.ndarray] = field(default_factory=dict)
    scores: dict[str, dict] = field(default_factory=dict)
    unavailable: dict[str, str] = field(default_factory=dict)
    bias_floor_deg: float = float("nan")
    mag_gauss: np.ndarray | None = None
    """(M, 3) the simulated magnetometer at the estimator's samples (NaN between its outputs), when it ran."""

    @property
    def window_s(self) -> tuple[float, float]:
        return self.flight.manoeuvre_window_s

    def report(self) -> dict:
        f = self.flight
        nf = np.linalg.norm(f.specific_force_m_s2, axis=1) / 9.80665
        return {
            "scenario": f.scenario, "aircraft": f.aircraft, "imu": self.imu_preset, "seed": self.seed,
            "rate_hz": f.rate_hz, "duration_s": float(f.t_s[-1]), "samples": int(len(self.imu.t_s)),
            "samples_dropped": int((~self.imu.kept).sum()), "samples_saturated": self.imu.saturated_samples,
            "manoeuvre_window_s": list(self.window_s),
            "phases": [{"name": n, "t_start_s": a, "t_end_s": b, "manoeuvre": m} for n, a, b, m in f.phases],
            "load_factor_max": float(nf.max()), "load_factor_min": float(nf.min()),
            "accel_bias_m_s2": self.imu.accel_bias_m_s2.tolist(), "gyro_bias_rad_s": self.imu.gyro_bias_rad_s.tolist(),
            "accel_bias_floor_deg": self.bias_floor_deg,
            "scores": self.scores, "unavailable": self.unavailable,
        }


def run_bench(scenario: str, *, aircraft: str | None = None, imu_preset: str = "icm42688", rate_hz: float = 400.0,
              seed: int = 1, duration_s: float | None = None, params: FilterParams | None = None,
              estimators: tuple[str, ...] = ESTIMATORS, aiding_model: AidingModel | None = None,
              imu_overrides: dict | None = None,
              progress: Callable[[float, float], None] | None = None, mag_model=None) -> BenchResult:
    """Fly, measure, estimate, score. Missing optional reference packages are recorded, not raised."""
    model = preset(imu_preset, **(imu_overrides or {}))  # bad presets fail before the flight
    flight = fly(get_scenario(scenario), aircraft, duration_s, rate_hz, progress=progress)
    imu = simulate_imu(flight.t_s, flight.gyro_rad_s, flight.specific_force_m_s2, model, seed)
    kept = imu.kept
    aiding = simulate_aiding(imu.t_s, flight.airspeed_m_s[kept], flight.vel_ned_m_s[kept],
                             aiding_model or AidingModel(), seed + 1)
    q_true = flight.q[kept]
    params = references.with_latitude(params, flight.latitude_deg)
    res = BenchResult(flight=flight, imu_preset=imu_preset, seed=seed, imu=imu, aiding=aiding, q_true=q_true,
                      estimate=None, bias_floor_deg=bias_floor_deg(imu.accel_bias_m_s2))  # type: ignore[arg-type]
    t, gyro, accel = imu.t_s, imu.gyro_rad_s, imu.accel_m_s2
    for name in estimators:
        try:
            if name == "gyrovert_9d":
                q, res.mag_gauss = _nine_axis(t, gyro, accel, q_true, aiding, params, mag_model, seed + 2)
            elif name in ("gyrovert", "gyrovert_aided"):
                est = references.gyrovert_estimate(t, gyro, accel, params=params, airspeed_m_s=aiding.airspeed_m_s,
                                                   vel_ned_m_s=aiding.vel_ned_m_s, aided=name == "gyrovert_aided")
                res.estimate = est  # the aided one, when it runs, comes last and wins
                q = est.q
            else:
                q = references.run_reference(name, t, gyro, accel)
        except references.UnavailableError as exc:
            res.unavailable[name] = str(exc)
            continue
        res.quaternions[name] = q
        res.scores[name] = score(t, q, q_true, res.window_s)
    return res


def _nine_axis(t, gyro, accel, q_true, aiding, params, mag_model, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The aided filter and the heading stage on a magnetometer simulated from the truth (declination from
    the model's own field: the heading is true heading)."""
    import math

    from gyrovert import estimator
    from gyrovert.estimator.heading import HeadingParams
    from gyrovert.sim.sensors.mag_model import MagnetometerModel, simulate_magnetometer

    model = mag_model or MagnetometerModel()
    mag = simulate_magnetometer(t, q_true, model, seed=seed)
    decl = math.atan2(model.field_ned_gauss[1], model.field_ned_gauss[0])
    return estimator.estimate(t, gyro, accel, params, airspeed_m_s=aiding.airspeed_m_s, vel_ned_m_s=aiding.vel_ned_m_s,
                              mag=mag, heading_params=HeadingParams(declination_rad=decl)).q, mag
