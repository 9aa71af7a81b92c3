"""Start (or re-initialise) gyrovert at every second of every aided suite flight (issue 13's target: tilt
error under 1.5 deg within 10 s and for the rest of the flight).

For each run of ``gyrovert sim suite`` (the same flights, sensor streams and seeds) and each start second
``k``, the aided filter is run on the samples from ``t0 + k`` on, from scratch (a companion computer that
boots or re-initialises then), and scored against JSBSim's truth from ``t0 + k + 10 s`` to the end.

    python benchmarks/start_anywhere.py                  # all 140 runs, a start every second
    python benchmarks/start_anywhere.py --split check    # one half
    python benchmarks/start_anywhere.py --only F450/ --every 0.5

Prints one line per run (worst max over its starts, starts on target) and each half's totals. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from gyrovert.estimator import FilterParams, estimate, metrics
from gyrovert.sim.bench import references, suite

SETTLE_S = 10.0
LIMIT_DEG = 1.5


def starts_of_run(spec: suite.RunSpec, every_s: float) -> dict:
    """Every start of one run: the tilt max (deg) from 10 s after the start to the end, per start."""
    flight, streams = suite.fly_and_measure(spec, *suite.drawn_conditions(spec))
    imu = streams.imu
    t = imu.t_s
    q_true = flight.q[imu.kept]
    params = references.with_latitude(FilterParams(), flight.latitude_deg)  # as the suite runs gyrovert
    starts = np.arange(0.0, t[-1] - t[0] - SETTLE_S - 1.0, every_s)
    worst = []
    for k in starts:
        sel = t >= t[0] + k
        est = estimate(t[sel], imu.gyro_rad_s[sel], imu.accel_m_s2[sel], params,
                       airspeed_m_s=streams.airspeed_m_s[sel], vel_ned_m_s=streams.vel_ned_m_s[sel])
        scored = t[sel] >= t[0] + k + SETTLE_S
        err = np.degrees(metrics.inclination_error_rad(est.q[scored], q_true[sel][scored]))
        worst.append(float(np.max(err)))
    return {"id": spec.run_id, "split": spec.split, "starts_s": starts.tolist(), "max_deg": worst}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--split", choices=("tune", "check", "all"), default="all")
    p.add_argument("--only", metavar="TEXT", help="only runs whose id contains TEXT")
    p.add_argument("--every", type=float, default=1.0, metavar="S", help="seconds between starts (default 1)")
    p.add_argument("--jobs", type=int, default=2, metavar="N")
    args = p.parse_args(argv)
    specs = [s for s in suite.run_list("full", args.split) if not args.only or args.only in s.run_id]
    t_wall = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(starts_of_run, specs, [args.every] * len(specs)))
    print(f"start every {args.every:g} s; tilt max from {SETTLE_S:g} s after the start to the end; "
          f"target < {LIMIT_DEG} deg")
    print(f"{'run':<24}{'half':<7}{'starts':>7}{'on target':>11}{'worst max':>11}{'worst start':>13}")
    totals: dict[str, list[int]] = {}
    for r in results:
        mx = np.array(r["max_deg"])
        ok = int(np.sum(mx < LIMIT_DEG))
        i = int(np.argmax(mx))
        print(f"{r['id']:<24}{r['split']:<7}{len(mx):>7}{ok:>11}{mx[i]:>11.2f}{r['starts_s'][i]:>12.1f}s")
        for part in (r["split"], "all"):
            tot = totals.setdefault(part, [0, 0, 0, 0])
            tot[0] += len(mx)
            tot[1] += ok
            tot[2] += 1
            tot[3] += int(ok == len(mx))
    print()
    for part, (n, ok, runs, runs_ok) in totals.items():
        print(f"{part.upper():<6} {ok}/{n} starts on target ({100.0 * ok / max(n, 1):.1f} %); "
              f"{runs_ok}/{runs} runs on target at every start")
    print(f"{len(specs)} runs in {time.perf_counter() - t_wall:.0f} s wall ({args.jobs} workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
