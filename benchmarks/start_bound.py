"""What physics leaves of the start-anywhere target: for each start of ``benchmarks/start_anywhere.py`` (every second
of every aided suite flight), the Cramer-Rao bound on the tilt 10 s after the start (sim/bench/bounds.py), from the
run's own GNSS fixes and noise, for an IMU that is perfect but for its gyro bias, known to a prior.

    python benchmarks/start_bound.py                          # the filter's prior and 0.3 deg/s, all 140 runs
    python benchmarks/start_bound.py --bias-sigma-deg-s 0.05 0.1 0.3 --only turn60

The bound is one sigma over the bias's prior: a start above 1.5 deg there is one no estimator can promise to meet
for a gyro known that well (it may still meet it when the drawn bias happens to be small). Prints per run the
starts above 1.5 deg and the worst bound per prior, then each half's totals. Not a test.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from start_anywhere import LIMIT_DEG, SETTLE_S

from gyrovert.estimator import FilterParams
from gyrovert.sim.bench import suite
from gyrovert.sim.bench.bounds import start_tilt_bound_deg


def bounds_of_run(spec: suite.RunSpec, sigmas_rad_s: tuple[float, ...], every_s: float) -> dict:
    """The bound (deg) at every start of one run, per prior; the fixes at their times of validity."""
    imu_name, overrides, sensors = suite.drawn_conditions(spec)
    flight, streams = suite.fly_and_measure(spec, imu_name, overrides, sensors)
    t = streams.imu.t_s
    fix_t = t[np.isfinite(streams.vel_ned_m_s[:, 0])] - sensors.gnss_latency_s
    starts = np.arange(0.0, t[-1] - t[0] - SETTLE_S - 1.0, every_s)
    out = {s: [start_tilt_bound_deg(flight.t_s, flight.q, flight.specific_force_m_s2, fix_t, sensors.gnss_sigma_m_s,
                                    s, t[0] + k, SETTLE_S) for k in starts] for s in sigmas_rad_s}
    return {"id": spec.run_id, "split": spec.split, "bounds_deg": out}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bias-sigma-deg-s", type=float, nargs="+", metavar="DEG/S",
                   help="gyro-bias priors (default: the filter's, and 0.3)")
    p.add_argument("--split", choices=("tune", "check", "all"), default="all")
    p.add_argument("--only", metavar="TEXT", help="only runs whose id contains TEXT")
    p.add_argument("--every", type=float, default=1.0, metavar="S", help="seconds between starts (default 1)")
    p.add_argument("--jobs", type=int, default=2, metavar="N")
    args = p.parse_args(argv)
    own = FilterParams().resolved_gyro_bias_sigma_rad_s
    given = args.bias_sigma_deg_s
    sigmas = tuple(math.radians(s) for s in given) if given else (own, math.radians(0.3))
    specs = [s for s in suite.run_list("full", args.split) if not args.only or args.only in s.run_id]
    t_wall = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(bounds_of_run, specs, [sigmas] * len(specs), [args.every] * len(specs)))
    heads = "".join(f"{f'>={LIMIT_DEG} @{math.degrees(s):.2f}':>13}{'worst':>7}" for s in sigmas)
    print(f"tilt bound {SETTLE_S:g} s after a start (deg, 1 sigma), per gyro-bias prior (deg/s)")
    print(f"{'run':<24}{'half':<7}{'starts':>7}{heads}")
    totals: dict[str, list[int]] = {}
    for r in results:
        cells = ""
        for i, s in enumerate(sigmas):
            b = np.array(r["bounds_deg"][s])
            cells += f"{int(np.sum(b >= LIMIT_DEG)):>13}{b.max():>7.2f}"
            for part in (r["split"], "all"):
                tot = totals.setdefault(part, [0] * (len(sigmas) + 1))
                tot[i + 1] += int(np.sum(b >= LIMIT_DEG))
        for part in (r["split"], "all"):
            totals[part][0] += len(r["bounds_deg"][sigmas[0]])
        print(f"{r['id']:<24}{r['split']:<7}{len(r['bounds_deg'][sigmas[0]]):>7}{cells}")
    print()
    for part, (n, *above) in totals.items():
        cells = ", ".join(f"{a} above {LIMIT_DEG} deg with {math.degrees(s):.2f} deg/s"
                          for a, s in zip(above, sigmas, strict=True))
        print(f"{part.upper():<6} {n} starts: {cells}")
    print(f"{len(specs)} runs in {time.perf_counter() - t_wall:.0f} s wall ({args.jobs} workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
