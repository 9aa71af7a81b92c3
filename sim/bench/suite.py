"""``gyrovert sim suite``: a seeded Monte-Carlo bench over airframes x manoeuvres x sensor conditions.

Each run flies one manoeuvre on one JSBSim airframe (:mod:`gyrovert.sim.flight.airframes`,
:mod:`gyrovert.sim.flight.manoeuvres`), draws
its sensor conditions from its own seed (an IMU preset and the preset's random errors, IMU jitter and
gaps, GNSS velocity at 5 or 10 Hz, 50-200 ms late, with dropouts, lagged noisy airspeed), and runs every
estimator on the identical stream: gyrovert aided (GNSS velocity and airspeed), gyrovert unaided, VQF and
x-io Fusion. Scores are tilt (inclination) errors against JSBSim's truth after a 5-s warm-up
(:mod:`gyrovert.sim.bench.scoring`).

The run list is fixed (:func:`run_list`): every manoeuvre an airframe flies, two seeds each (``full``;
the quadcopter, in both halves, four), or three short runs (``small``, for the test suite). Seeds come
from the master seed and the run's id, so a run's numbers do not depend on which other runs are
selected, on ``--jobs`` or on the order.

Split (fixed): a run's half is its airframe's (``tune``: c172x, f16, c172p, A4, p51d; ``check``: J3Cub,
c182, t6texan2, T38, pc7, pa28); the F450 quadcopter's runs with an even seed index k are TUNE, odd CHECK.

Regression rule (``--baseline``): a run regresses when, for gyrovert aided or unaided, its tilt RMSE
exceeds ``baseline * (1 + rel) + abs_rmse`` or its tilt max exceeds ``baseline * (1 + rel) + abs_max``
(defaults: rel 10 %, abs 0.05 deg RMSE, 0.2 deg max), when it gives more non-finite attitudes than the
baseline, when the estimator raises, or when the run fails to fly where the baseline's did not. Runs
absent from the baseline are reported, not failed.
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass, replace

import numpy as np

from gyrovert.estimator import FilterParams
from gyrovert.sim.bench import references
from gyrovert.sim.bench.scoring import accel_floor_deg, bias_floor_deg, score
from gyrovert.sim.flight.airframes import AIRFRAMES, Airframe
from gyrovert.sim.flight.suite_flight import fly_manoeuvre, load_factor_range
from gyrovert.sim.sensors.imu_model import preset
from gyrovert.sim.sensors.suite_sensors import SensorSpec, make_streams

__all__ = ["RunSpec", "run_list", "draw_spec", "drawn_conditions", "fly_and_measure",
           "run_one", "compare", "Margins", "ESTIMATORS", "TARGET_RMSE_DEG",
           "TARGET_MAX_DEG", "summarise"]

ESTIMATORS = ("gyrovert_aided", "gyrovert", "vqf", "fusion")
GATED = ("gyrovert_aided", "gyrovert")
"""The columns ``--baseline`` checks (the references do not change with gyrovert's code)."""
TARGET_RMSE_DEG = 0.5
TARGET_MAX_DEG = 1.5
"""Issue 13's target for gyrovert aided on every run: tilt RMSE < 0.5 deg and max < 1.5 deg."""
IMU_PRESETS = ("icm42688", "bmi088", "adis16470")
FULL_DURATION_S = 40.0
SMALL_DURATION_S = 25.0
SMALL_RUNS = (("c172x", "turn60", 0), ("T38", "rollrev", 0), ("F450", "dash", 0))


@dataclass(frozen=True)
class RunSpec:
    airframe: str
    manoeuvre: str
    k: int
    """Seed index of this (airframe, manoeuvre): 0, 1, ..."""
    duration_s: float
    rate_hz: float
    master_seed: int

    @property
    def run_id(self) -> str:
        return f"{self.airframe}/{self.manoeuvre}/{self.k}"

    @property
    def seed(self) -> int:
        return zlib.crc32(f"{self.master_seed}:{self.run_id}".encode()) & 0x7FFFFFFF

    @property
    def split(self) -> str:
        s = AIRFRAMES[self.airframe].split
        return s if s != "both" else ("tune" if self.k % 2 == 0 else "check")


def run_list(size: str = "full", split: str = "all", master_seed: int = 1, rate_hz: float | None = None,
             seeds: int = 2) -> list[RunSpec]:
    """The fixed run list of a suite size (``full`` or ``small``), restricted to a half (``tune``, ``check``)."""
    if size not in ("full", "small"):
        raise ValueError(f"size must be 'full' or 'small', got {size!r}")
    if split not in ("tune", "check", "all"):
        raise ValueError(f"split must be tune, check or all, got {split!r}")
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    if size == "small":
        runs = [RunSpec(a, m, k, SMALL_DURATION_S, rate_hz or 100.0, master_seed) for a, m, k in SMALL_RUNS]
    else:
        runs = [RunSpec(a.name, m, k, FULL_DURATION_S, rate_hz or 400.0, master_seed)
                for a in AIRFRAMES.values() for m in a.manoeuvres
                for k in range(seeds * (2 if a.split == "both" else 1))]
    return [r for r in runs if split == "all" or r.split == split]


def _spans(rng: np.random.Generator, count: int, lo_len: float, hi_len: float, duration: float) -> tuple:
    """Spans (start, length) inside the scored part of the flight (after 8 s, ending 5 s before the end)."""
    out = []
    for _ in range(count):
        length = float(rng.uniform(lo_len, hi_len))
        out.append((float(rng.uniform(8.0, max(duration - 5.0 - length, 8.5))), length))
    return tuple(sorted(out))


def draw_spec(rng: np.random.Generator, airframe: Airframe, duration_s: float) -> tuple[str, dict, SensorSpec]:
    """The run's IMU preset, its overrides (vibration on the multicopter) and its sensor conditions."""
    imu = str(rng.choice(IMU_PRESETS))
    quad = airframe.kind == "multicopter"
    overrides = {}
    if quad:  # propeller vibration left after the autopilot's low-pass filter
        overrides = {"vibration_m_s2": float(rng.uniform(0.2, 1.0)), "vibration_hz": float(rng.uniform(60, 150))}
    spec = SensorSpec(
        imu_jitter_frac=float(rng.uniform(0.01, 0.10)),
        imu_gaps=_spans(rng, int(rng.integers(0, 3)), 0.05, 0.5, duration_s),
        gnss_rate_hz=float(rng.choice([5.0, 10.0])),
        gnss_latency_s=float(rng.uniform(0.05, 0.20)),
        gnss_sigma_m_s=float(rng.uniform(0.05, 0.20)),
        gnss_dropouts=_spans(rng, int(rng.integers(0, 2)), 1.0, 3.0, duration_s),
        airspeed_rate_hz=float(rng.choice([10.0, 20.0])),
        airspeed_lag_s=float(rng.uniform(0.05, 0.30)),
        airspeed_sigma_m_s=float(rng.uniform(0.2, 0.5)),
        has_airspeed=not quad,
    )
    return imu, overrides, spec


def _estimate(name: str, t, gyro, accel, streams, params: FilterParams | None = None) -> np.ndarray:
    if name in GATED:
        return references.gyrovert_estimate(t, gyro, accel, params=params, airspeed_m_s=streams.airspeed_m_s,
                                            vel_ned_m_s=streams.vel_ned_m_s, aided=name == "gyrovert_aided").q
    return references.run_reference(name, t, gyro, accel)


def parse_sensor_overrides(items: list[str]) -> dict:
    """``["gnss_latency_s=0", "imu_gaps="]`` -> ``{"gnss_latency_s": 0.0, "imu_gaps": ()}`` (an ablation:
    every run keeps its other drawn conditions). Spans are ``start:length`` separated by ``;``."""
    fields = {f for f in SensorSpec.__dataclass_fields__}
    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set expects FIELD=VALUE with FIELD one of {', '.join(sorted(fields))}, got {item!r}")
        if key in ("imu_gaps", "gnss_dropouts"):
            out[key] = tuple(tuple(float(x) for x in span.split(":")) for span in value.split(";") if span)
        elif key == "has_airspeed":
            out[key] = value.lower() in ("1", "true", "yes")
        else:
            out[key] = float(value)
    return out


def drawn_conditions(spec: RunSpec, sensor_overrides: dict | None = None) -> tuple[str, dict, SensorSpec]:
    """The run's IMU preset, its overrides and sensor conditions, drawn from its seed; ``sensor_overrides``
    replace fields of the drawn :class:`SensorSpec` after the draw, so nothing else of the run changes."""
    imu_name, overrides, sensors = draw_spec(np.random.default_rng(spec.seed), AIRFRAMES[spec.airframe],
                                             spec.duration_s)
    return imu_name, overrides, replace(sensors, **sensor_overrides) if sensor_overrides else sensors


def fly_and_measure(spec: RunSpec, imu_name: str, overrides: dict, sensors: SensorSpec):
    """Fly the run's manoeuvre and make its sensor streams: ``(flight, streams)``."""
    flight = fly_manoeuvre(AIRFRAMES[spec.airframe], spec.manoeuvre, spec.duration_s, spec.rate_hz)
    streams = make_streams(flight.t_s, flight.gyro_rad_s, flight.specific_force_m_s2, flight.vel_ned_m_s,
                           flight.airspeed_m_s, preset(imu_name, **overrides), sensors, spec.seed)
    return flight, streams


def run_one(spec: RunSpec, sensor_overrides: dict | None = None, params: FilterParams | None = None) -> dict:
    """Fly, measure, estimate, score one run; a failure is recorded in the result (``error``), never raised.

    ``sensor_overrides`` replaces fields of the drawn :class:`SensorSpec` (after the draw, so nothing else
    of the run changes): what-if runs, e.g. GNSS without latency. ``params``: gyrovert's parameters, aided and
    unaided (default :class:`FilterParams`); the references run as they always do."""
    t_start = time.perf_counter()
    imu_name, overrides, sensors = drawn_conditions(spec, sensor_overrides)
    out: dict = {"id": spec.run_id, "split": spec.split, "airframe": spec.airframe, "manoeuvre": spec.manoeuvre,
                 "k": spec.k, "seed": spec.seed, "duration_s": spec.duration_s, "rate_hz": spec.rate_hz,
                 "imu": imu_name, "imu_overrides": overrides, "sensors": sensors.as_dict(), "scores": {},
                 "unavailable": {}, "error": None}
    try:
        flight, streams = fly_and_measure(spec, imu_name, overrides, sensors)
    except Exception as exc:  # a flight that cannot be flown is a result of the suite, not a crash of it
        out["error"] = f"{type(exc).__name__}: {exc}"
        out["wall_s"] = time.perf_counter() - t_start
        return out
    imu = streams.imu
    q_true = flight.q[imu.kept]
    window = flight.manoeuvre_window_s
    n_lo, n_hi = load_factor_range(flight)
    out.update({"samples": int(len(imu.t_s)), "samples_missing": int((~imu.kept).sum()),
                "gnss_fixes": streams.gnss_fixes, "airspeed_readings": streams.airspeed_readings,
                "load_factor_min": n_lo, "load_factor_max": n_hi, "manoeuvre_window_s": list(window),
                "accel_bias_floor_deg": bias_floor_deg(imu.accel_bias_m_s2),
                "accel_floor_deg": accel_floor_deg(imu.accel_bias_m_s2, imu.accel_matrix)})
    out["estimator_errors"] = {}
    params = references.with_latitude(params, flight.latitude_deg)
    for name in ESTIMATORS:
        try:
            q = _estimate(name, imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, streams, params)
        except references.UnavailableError as exc:
            out["unavailable"][name] = str(exc)
            continue
        except Exception as exc:  # an estimator that raises has no score: --baseline counts it a regression
            out["estimator_errors"][name] = f"{type(exc).__name__}: {exc}"
            continue
        s = score(imu.t_s, q, q_true, window)
        out["scores"][name] = {"tilt_rmse_deg": s["tilt_rmse_run_deg"], "tilt_max_deg": s["tilt_max_run_deg"],
                               "tilt_rmse_manoeuvre_deg": s["tilt_rmse_manoeuvre_deg"],
                               "tilt_max_manoeuvre_deg": s["tilt_max_manoeuvre_deg"], "recovery_s": s["recovery_s"],
                               # the scores skip non-finite samples; these are counted, and fail --baseline
                               "nonfinite_samples": int((~np.isfinite(q).all(axis=1)).sum())}
    out["wall_s"] = time.perf_counter() - t_start
    return out


def meets_target(result: dict) -> bool | None:
    """Issue 13's per-run target for gyrovert aided; None when it did not run."""
    s = result["scores"].get("gyrovert_aided")
    if s is None:
        return None
    return bool(s["tilt_rmse_deg"] < TARGET_RMSE_DEG and s["tilt_max_deg"] < TARGET_MAX_DEG
                and not s.get("nonfinite_samples"))


# ---- baseline ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Margins:
    """How much worse than the baseline a run may get before ``--baseline`` fails it."""

    rel: float = 0.10
    abs_rmse_deg: float = 0.05
    abs_max_deg: float = 0.2

    def __post_init__(self) -> None:
        for name in ("rel", "abs_rmse_deg", "abs_max_deg"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"margin {name} must be a finite number >= 0, got {v!r}")


def _worse(new: float, base: float, rel: float, absolute: float) -> bool:
    if not math.isfinite(base):
        return False
    return not (math.isfinite(new) and new <= base * (1.0 + rel) + absolute)


def compare(results: list[dict], baseline: list[dict], margins: Margins = Margins()) -> dict[str, list[str]]:
    """Regressions per run id (a list of reasons; empty: none), plus ``_new`` / ``_missing`` run ids."""
    base = {r["id"]: r for r in baseline}
    out: dict[str, list[str]] = {"_new": [], "_missing": sorted(set(base) - {r["id"] for r in results})}
    for r in results:
        b = base.get(r["id"])
        if b is None:
            out["_new"].append(r["id"])
            continue
        reasons = []
        if r.get("error") and not b.get("error"):
            reasons.append(f"failed: {r['error']}")
        for est in GATED:
            new, old = r["scores"].get(est), b["scores"].get(est)
            if old is None:
                continue
            if new is None:
                why = r.get("estimator_errors", {}).get(est) or r.get("unavailable", {}).get(est, "")
                reasons.append(f"{est} did not run{f' ({why})' if why else ''}")
                continue
            if new.get("nonfinite_samples", 0) > old.get("nonfinite_samples", 0):
                reasons.append(f"{est} gave {new['nonfinite_samples']} non-finite attitudes "
                               f"(baseline {old.get('nonfinite_samples', 0)})")
            for key, absolute in (("tilt_rmse_deg", margins.abs_rmse_deg), ("tilt_max_deg", margins.abs_max_deg)):
                if _worse(new[key], old[key], margins.rel, absolute):
                    reasons.append(f"{est} {key} {new[key]:.3f} > baseline {old[key]:.3f} "
                                   f"* {1 + margins.rel:g} + {absolute:g}")
        out[r["id"]] = reasons
    return out


def summarise(results: list[dict]) -> dict:
    """Per half and overall: mean tilt RMSE and worst max per estimator, target misses, unaided/VQF ratio."""
    out = {}
    for part in ("tune", "check", "all"):
        rs = [r for r in results if (part == "all" or r["split"] == part) and not r.get("error")]
        if not rs:
            continue
        row: dict = {"runs": len(rs)}
        for est in ESTIMATORS:
            vals = [r["scores"][est] for r in rs if est in r["scores"]]
            if vals:
                row[est] = {"mean_rmse_deg": float(np.mean([v["tilt_rmse_deg"] for v in vals])),
                            "worst_max_deg": float(np.max([v["tilt_max_deg"] for v in vals]))}
        row["aided_target_met"] = sum(1 for r in rs if meets_target(r))
        if "gyrovert" in row and "vqf" in row:
            row["unaided_over_vqf"] = row["gyrovert"]["mean_rmse_deg"] / row["vqf"]["mean_rmse_deg"]
        out[part] = row
    out["failed"] = [r["id"] for r in results if r.get("error")]
    return out


def with_rate(specs: list[RunSpec], rate_hz: float) -> list[RunSpec]:
    return [replace(s, rate_hz=rate_hz) for s in specs]
