"""What the data allow, run by run: gyrovert (aided) beside the ideal filter of sim/bench/ideal.py on the same
runs and the same drawn sensor errors, for the suite's target (tilt RMSE < 0.5 deg and max < 1.5 deg after the
5-s warm-up).

    python benchmarks/ideal_filter.py --jobs 2                   # all 140 runs
    python benchmarks/ideal_filter.py --only turn60 --split tune

The ideal filter knows the IMU's error model (every bias, scale factor and misalignment as a state with the
preset's own sigma) and each fix's time of validity, and has no IMU gaps; a second column gives it only the
errors gyrovert's observer estimates (gyro bias and scale factors, accelerometer bias), the rest left in the
data unmodelled. A run the full ideal filter misses is one where the drawn errors are not observable enough for
any estimator good on average over the preset; a run it meets and gyrovert misses is gyrovert's to win.
Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from gyrovert.estimator import FilterParams
from gyrovert.sim.bench import ideal, references, suite
from gyrovert.sim.bench.bounds import rotation_matrices
from gyrovert.sim.bench.ideal import GROUPS, ideal_tilt_error_deg, interp_rows
from gyrovert.sim.bench.scoring import WARMUP_S, score
from gyrovert.sim.sensors.imu_model import preset

OBSERVER_GROUPS = ("gyro_bias", "gyro_scale", "accel_bias")
"""The errors gyrovert's velocity observer has states for (estimator/velocity_observer.py)."""
VARIANTS = {"ideal": (GROUPS, False, False), "ideal_own": (OBSERVER_GROUPS, False, False),
            "own_gaps": (OBSERVER_GROUPS, True, False), "own_gaps_late": (OBSERVER_GROUPS, True, True)}
"""Name: (the error groups the ideal filter estimates, whether it meets the run's IMU gaps, whether it estimates
the GNSS latency from gyrovert's own prior instead of knowing it)."""


def _sample_errors(flight, imu, through_gaps: bool) -> tuple[np.ndarray, np.ndarray]:
    """Measured minus true IMU samples (N, 3) on the truth's grid. Across the missing samples, either the errors
    are interpolated (no gap: ``through_gaps`` False) or the measurements are (a line across the gap, as an
    estimator bridges it; its error against the truth stays in)."""
    kept = np.flatnonzero(imu.kept)
    grid = np.arange(len(flight.t_s))
    if through_gaps:
        return (interp_rows(grid, kept, imu.gyro_rad_s) - flight.gyro_rad_s,
                interp_rows(grid, kept, imu.accel_m_s2) - flight.specific_force_m_s2)
    return (interp_rows(grid, kept, imu.gyro_rad_s - flight.gyro_rad_s[kept]),
            interp_rows(grid, kept, imu.accel_m_s2 - flight.specific_force_m_s2[kept]))


def _gap_impulses(flight, imu, with_gaps: tuple, without: tuple) -> list[tuple[int, np.ndarray]]:
    """At the end of each run of missing samples, the variance its line adds: the squares of the velocity and
    attitude errors the line made across it (what the gap really cost; a calibrated oracle for its size)."""
    rot = rotation_matrices(flight.q)
    f_ned = np.einsum("nij,nj->ni", rot, flight.specific_force_m_s2)
    e1, v1 = ideal.true_errors(flight.t_s, rot, f_ned, *with_gaps)
    e0, v0 = ideal.true_errors(flight.t_s, rot, f_ned, *without)
    missing = ~imu.kept
    ends = np.flatnonzero(missing[:-1] & ~missing[1:]) + 1
    starts = np.flatnonzero(~missing[:-1] & missing[1:])
    out = []
    for a, b in zip(starts, ends, strict=True):
        dv = (v1[b] - v1[a]) - (v0[b] - v0[a])
        de = (e1[b] - e1[a]) - (e0[b] - e0[a])
        out.append((int(b), np.concatenate([dv, de]) ** 2))
    return out


def _rmse_max(t: np.ndarray, err_deg: np.ndarray) -> tuple[float, float]:
    e = err_deg[t >= t[0] + WARMUP_S]
    return float(np.sqrt(np.mean(e ** 2))), float(e.max())


def compare_run(spec: suite.RunSpec, variants: dict[str, tuple[tuple[str, ...], bool, bool]] | None = None) -> dict:
    """gyrovert aided and the ideal filter's ``variants`` (as :data:`VARIANTS`) on one run: RMSE and max (deg)
    after the warm-up."""
    imu_name, overrides, sensors = suite.drawn_conditions(spec)
    flight, streams = suite.fly_and_measure(spec, imu_name, overrides, sensors)
    imu = streams.imu
    params = references.with_latitude(FilterParams(), flight.latitude_deg)
    q = references.gyrovert_estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, params=params,
                                     airspeed_m_s=streams.airspeed_m_s, vel_ned_m_s=streams.vel_ned_m_s,
                                     aided=True).q
    s = score(imu.t_s, q, flight.q[imu.kept], flight.manoeuvre_window_s)
    out = {"id": spec.run_id, "split": spec.split, "imu": imu_name,
           "gyrovert": (s["tilt_rmse_run_deg"], s["tilt_max_run_deg"])}
    no_gaps = _sample_errors(flight, imu, through_gaps=False)
    gaps = _sample_errors(flight, imu, through_gaps=True)
    impulses = _gap_impulses(flight, imu, gaps, no_gaps)
    rows = np.isfinite(streams.gnss_valid_t_s)
    fix_t = streams.gnss_valid_t_s[rows]
    truth = interp_rows(fix_t, flight.t_s, flight.vel_ned_m_s)
    model = preset(imu_name, **overrides)
    latency_prior_s = 0.5 * params.resolved_gnss_max_latency_s  # the observer's prior: mean and sigma
    assumed_t = fix_t + sensors.gnss_latency_s - latency_prior_s
    for name, (groups, with_gaps, late) in (VARIANTS if variants is None else variants).items():
        dw, df = gaps if with_gaps else no_gaps
        err = ideal_tilt_error_deg(flight.t_s, flight.q, flight.gyro_rad_s, flight.specific_force_m_s2, dw, df,
                                   fix_t, streams.vel_ned_m_s[rows] - truth, sensors.gnss_sigma_m_s, model, groups,
                                   impulses if with_gaps else (), assumed_t if late else None,
                                   latency_prior_s if late else 0.0)
        out[name] = _rmse_max(flight.t_s, err)
    return out


def _met(rmse_max: tuple[float, float]) -> bool:
    return rmse_max[0] < suite.TARGET_RMSE_DEG and rmse_max[1] < suite.TARGET_MAX_DEG


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--split", choices=("tune", "check", "all"), default="all")
    p.add_argument("--only", metavar="TEXT", help="only runs whose id contains TEXT")
    p.add_argument("--jobs", type=int, default=2, metavar="N")
    args = p.parse_args(argv)
    specs = [s for s in suite.run_list("full", args.split) if not args.only or args.only in s.run_id]
    t_wall = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(compare_run, specs))
    names = ["gyrovert", *VARIANTS]
    print("tilt RMSE / max after the warm-up (deg); '*' misses the target (RMSE < "
          f"{suite.TARGET_RMSE_DEG} and max < {suite.TARGET_MAX_DEG})")
    print(f"{'run':<24}{'half':<7}{'imu':<11}" + "".join(f"{n:>16}" for n in names))
    totals: dict[str, dict[str, list[float]]] = {}
    for r in results:
        cells = "".join(f"{r[n][0]:>8.2f}/{r[n][1]:<5.1f}{' ' if _met(r[n]) else '*':<2}" for n in names)
        print(f"{r['id']:<24}{r['split']:<7}{r['imu']:<11}{cells}")
        for part in (r["split"], "all"):
            for n in names:
                totals.setdefault(part, {}).setdefault(n, []).append(r[n][0] if _met(r[n]) else -r[n][0])
    print()
    both = {part: sum(1 for r in results if (part == "all" or r["split"] == part) and not _met(r["gyrovert"])
                      and not _met(r["ideal"])) for part in ("tune", "check", "all")}
    for part, per in totals.items():
        cells = "; ".join(f"{n} {sum(v > 0 for v in vals)}/{len(vals)} on target, mean RMSE "
                          f"{np.mean(np.abs(vals)):.3f}" for n, vals in per.items())
        print(f"{part.upper():<6} {cells}; missed by both gyrovert and the ideal filter: {both[part]}")
    print(f"{len(specs)} runs in {time.perf_counter() - t_wall:.0f} s wall ({args.jobs} workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
