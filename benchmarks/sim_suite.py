"""Every sim scenario, every estimator, one table: tilt error against JSBSim's truth on the identical IMU stream.

    python benchmarks/sim_suite.py [--imu PRESET] [--seed N] [--quick] [--json FILE]

Each cell is "RMSE/max" of the tilt (inclination) error in degrees over the run (after a 5-s
warm-up); "floor" is the accelerometer-bias floor atan(b_a/g) of that run's drawn bias, which no
estimator without bias estimation can beat. VQF and Fusion need the bench extra
(pip install -e '.[bench]'); missing ones print "n/a". The aided column fills once
estimator.estimate accepts airspeed / GPS velocity. No sleeping: it runs faster than real time.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from gyrovert.sim.bench.run import ESTIMATORS, run_bench  # noqa: E402
from gyrovert.sim.flight.scenarios import SCENARIOS  # noqa: E402

LABELS = {"gyrovert": "gyrovert", "gyrovert_aided": "aided", "plain": "plain", "vqf": "VQF", "fusion": "Fusion",
          "accel_only": "accel", "gyrovert_9d": "9-axis"}


def cell(s: dict | None) -> str:
    if s is None or not math.isfinite(s["tilt_rmse_run_deg"]):
        return "n/a"
    return f"{s['tilt_rmse_run_deg']:.2f}/{s['tilt_max_run_deg']:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--imu", default="icm42688")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--quick", action="store_true", help="default aircraft only, 40-s versions")
    ap.add_argument("--json", type=Path, help="also write every report to this file")
    args = ap.parse_args()

    t_start = time.perf_counter()
    runs = [(name, ac) for name, sc in SCENARIOS.items() for ac in (sc.aircraft[:1] if args.quick else sc.aircraft)]
    reports = []
    unavailable: dict[str, str] = {}
    head = (f"{'scenario':<11}{'aircraft':<7}{'n [g]':>10}{'floor':>6} "
            + "".join(f"{LABELS[e]:>12}" for e in ESTIMATORS) + f"{'recover':>9}{'wall':>6}")
    print(f"tilt error RMSE/max [deg] over the run, IMU {args.imu} at {args.rate:g} Hz, seed {args.seed}; "
          f"recover: gyrovert's seconds back under 1 deg after the manoeuvre")
    print(head)
    print("-" * len(head))
    for name, ac in runs:
        t0 = time.perf_counter()
        duration = max(40.0, SCENARIOS[name].min_duration_s) if args.quick else None
        res = run_bench(name, aircraft=ac, imu_preset=args.imu, rate_hz=args.rate, seed=args.seed,
                        duration_s=duration)
        rep = res.report()
        reports.append(rep)
        unavailable.update(rep["unavailable"])
        g = rep["scores"].get("gyrovert_aided") or rep["scores"]["gyrovert"]
        rec = g["recovery_s"]
        print(f"{name:<11}{ac:<7}{rep['load_factor_min']:>5.1f}..{rep['load_factor_max']:<3.1f}"
              f"{rep['accel_bias_floor_deg']:>6.2f} "
              + "".join(f"{cell(rep['scores'].get(e)):>12}" for e in ESTIMATORS)
              + f"{'never' if rec is None else f'{rec:.1f}':>9}{time.perf_counter() - t0:>6.1f}", flush=True)
    total = time.perf_counter() - t_start

    print()
    for base in ("gyrovert", "gyrovert_aided"):
        for other in ("vqf", "fusion", "accel_only"):
            ratios = sorted(r["scores"][base]["tilt_rmse_run_deg"] / r["scores"][other]["tilt_rmse_run_deg"]
                            for r in reports if base in r["scores"] and other in r["scores"]
                            and r["scores"][other]["tilt_rmse_run_deg"] > 0)
            if ratios:
                print(f"{LABELS[base]:<8} / {LABELS[other]:<6} tilt RMSE ratio: median {ratios[len(ratios) // 2]:.2f}, "
                      f"best {ratios[0]:.2f}, worst {ratios[-1]:.2f} over {len(ratios)} runs")
    print("\nheading error RMSE/max [deg] over the run, and over the manoeuvre window (aided: GNSS velocity alone, "
          "heading aligned by the first window with a velocity change; 9-axis: with the magnetometer)")
    for r in reports:
        cells = []
        for e in ("gyrovert_aided", "gyrovert_9d"):
            sc = r["scores"].get(e)
            cells.append("n/a" if sc is None else f"{sc['heading_rmse_run_deg']:.2f}/{sc['heading_max_run_deg']:.1f}  "
                         f"man {sc['heading_rmse_manoeuvre_deg']:.2f}/{sc['heading_max_manoeuvre_deg']:.1f}")
        print(f"{r['scenario']:<11}{r['aircraft']:<7} aided {cells[0]:<24} 9-axis {cells[1]}")
    for e, why in unavailable.items():
        print(f"{LABELS.get(e, e)}: n/a ({why})")
    print(f"{len(runs)} runs in {total:.1f} s wall")
    if args.json:
        args.json.write_text(json.dumps(reports, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
