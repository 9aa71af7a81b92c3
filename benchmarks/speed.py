"""Speed: microseconds per sample of gyrovert next to VQF (C++), x-io Fusion (C) and ahrs' Madgwick (numpy).

One run, one process, the same seeded synthetic record (400 Hz, rotations and accelerations, airspeed at
50 Hz and GPS velocity at 10 Hz for the aided rows) for every filter. gyrovert runs its default (gated)
filter with every feature on: adaptive tau, gate, gyro bias, and aiding where the columns are given.
Per-sample rows call the filter once per sample from a Python loop over the same numpy rows (what a
MAVLink loop does); "Python floats" rows feed tuples of floats instead. Ratios are to VQF in the same mode.

Measured for a shared, loaded machine: every case runs once per round, all cases interleaved in the same
process (the order rotated each round), for ``--rounds`` rounds (default 7); each run is timed by the
process's CPU time (what other jobs' load does not add to, unlike the wall clock) and by the wall clock.
The table gives the best run of each case and its ratio to VQF's best; "x VQF, median" is the median over
rounds of the ratio to VQF's run in the same round, and the wall-clock ratio is shown beside it. The
"floor" rows are what any per-sample call costs here: the Python loop alone, and an empty compiled
(numba) function with the streaming entry point's signature returning a record of the Attitude's size.

    make bench            # or: .venv/bin/python benchmarks/speed.py [N] [--rounds R]
Needs the bench extra (vqf, imufusion, ahrs) and, for the fast path, the fast extra (numba).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gyrovert import estimator  # noqa: E402
from gyrovert.estimator import ComplementaryFilter, estimate  # noqa: E402

RATE_HZ = 400.0
G = 9.80665


def synthetic(n: int, seed: int = 5):
    """Smoothly varying body rates and accelerations (body FRD, specific force level = (0, 0, -g))."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    k = np.arange(1, 6)
    phase = rng.uniform(0, 2 * np.pi, (3, 5))
    amp = rng.uniform(0.05, 0.4, (3, 5))
    freq = rng.uniform(0.05, 1.5, (3, 5))
    gyro = np.stack([(amp[i] / k * np.sin(2 * np.pi * freq[i] * t[:, None] + phase[i])).sum(1) for i in range(3)], 1)
    gyro += rng.normal(0, 0.005, gyro.shape)
    accel = np.array([0.0, 0.0, -G]) + 1.5 * np.sin(2 * np.pi * 0.2 * t)[:, None] * np.array([1.0, 0.3, 0.1])
    accel += rng.normal(0, 0.05, accel.shape)
    airspeed = np.full(n, np.nan)
    airspeed[:: int(RATE_HZ / 50)] = 25.0 + 2.0 * np.sin(2 * np.pi * 0.05 * t[:: int(RATE_HZ / 50)])
    vel = np.full((n, 3), np.nan)
    every = int(RATE_HZ / 10)
    vel[::every] = np.column_stack([25.0 * np.cos(0.01 * t[::every]), 25.0 * np.sin(0.01 * t[::every]),
                                    np.zeros_like(t[::every])])
    return t, np.ascontiguousarray(gyro), np.ascontiguousarray(accel), airspeed, vel


class Case(NamedTuple):
    name: str
    mode: str  # "per-sample", "batch" or "floor"
    n: int  # samples per run
    run: Callable[[], object]


def measure(cases: list[Case], rounds: int) -> dict[str, tuple[list[float], list[float]]]:
    """Microseconds per sample of every run, CPU time and wall clock: case name -> (cpu runs, wall runs).
    Every case once per round, interleaved, the order rotated each round so no case always follows another."""
    runs: dict[str, tuple[list[float], list[float]]] = {c.name: ([], []) for c in cases}
    for r in range(rounds):
        k = r % len(cases)
        for case in cases[k:] + cases[:k]:
            w0, c0 = time.perf_counter(), time.process_time()
            case.run()
            c1, w1 = time.process_time(), time.perf_counter()
            runs[case.name][0].append((c1 - c0) / case.n * 1e6)
            runs[case.name][1].append((w1 - w0) / case.n * 1e6)
    return runs


def empty_step_floor():
    """An empty compiled function with the streaming entry point's signature (buffer, t, gyro row, accel row,
    airspeed) returning a 22-value record: what one call from Python to numba costs before any filtering.
    None without numba."""
    try:
        import numba
    except ImportError:
        return None

    @numba.njit(cache=False)
    def empty(buf, t, gyro, accel, airspeed):
        x = buf[0]
        return (t, x, x, x, x, x, x, x, x, x, x, 1, x, x, x, x, x, x, 1, 1, 1, x)

    buf = np.zeros(200)
    row = np.zeros(6)[::2]
    empty(buf, 0.0, row, row, 0.0)
    (overload,) = empty.overloads.values()
    return overload.entry_point, buf


def gyrovert_per_sample(t, gyro, accel, backend=None, airspeed=None):
    f = ComplementaryFilter(backend=backend)
    update = f.update
    if airspeed is None:
        for ti, gi, ai in zip(t, gyro, accel, strict=True):
            update(ti, gi, ai)
    else:
        for ti, gi, ai, vi in zip(t, gyro, accel, airspeed.tolist(), strict=True):
            update(ti, gi, ai, airspeed_m_s=None if vi != vi else vi)


def gyrovert_tuples(tl, gl, al):
    update = ComplementaryFilter().update
    for ti, gi, ai in zip(tl, gl, al, strict=True):
        update(ti, gi, ai)


def vqf_per_sample(gyro, accel):
    import vqf

    v = vqf.VQF(1.0 / RATE_HZ)
    for gi, ai in zip(gyro, accel, strict=True):
        v.update(gi, ai)
        v.getQuat6D()


def vqf_update_alone(gyro, accel):
    import vqf

    v = vqf.VQF(1.0 / RATE_HZ)
    for gi, ai in zip(gyro, accel, strict=True):
        v.update(gi, ai)


def gyrovert_step_directly(t, gyro, accel):
    """What update() calls for a float64 row, called without it (private names: a floor, not an API): the
    compiled step and the Attitude record, without the method's argument checks."""
    from gyrovert.estimator.types import Attitude

    f = ComplementaryFilter()
    step, buf, nan, new = f._step_rows, f._buf, float("nan"), tuple.__new__
    for ti, gi, ai in zip(t, gyro, accel, strict=True):
        new(Attitude, step(buf, ti, gi, ai, nan))


def vqf_batch(gyro, accel, basic=False):
    import vqf

    v = (vqf.BasicVQF if basic else vqf.VQF)(1.0 / RATE_HZ)
    v.updateBatch(gyro, accel)


def fusion_per_sample(gyro, accel):
    import imufusion

    ahrs = imufusion.Ahrs()
    s = imufusion.AhrsSettings()
    s.convention = imufusion.CONVENTION_NED
    s.gain = 0.5
    s.acceleration_rejection = 10.0
    s.sample_rate = RATE_HZ
    ahrs.set_settings(s)
    gd = np.degrees(gyro)
    ag = -accel / G  # Fusion takes the accelerometer in g, positive up at rest
    for gi, ai in zip(gd, ag, strict=True):
        ahrs.update_no_magnetometer(gi, ai)
        ahrs.get_quaternion()


def madgwick_batch(gyro, accel):
    from ahrs.filters import Madgwick

    Madgwick(gyr=gyro, acc=-accel, frequency=RATE_HZ)


# The package as users import it. In the repository's root ``import estimator`` also works, but it is another module
# to numba (its Coefficients are another class), so it compiles a copy of its own: 26 s measured, not a load.
IMPORT = "from gyrovert import estimator"
LOAD = "from gyrovert import estimator; estimator.backend()"


def startup_seconds(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t0


def floor_cases(t, gyro, accel, n: int) -> list[Case]:
    def loop_alone():
        for _ti, _gi, _ai in zip(t, gyro, accel, strict=True):
            pass

    cases = [Case("Python loop over the numpy rows alone", "floor", n, loop_alone)]
    floor = empty_step_floor()
    if floor is not None:
        entry, buf = floor
        nan = float("nan")

        def empty_calls():
            for ti, gi, ai in zip(t, gyro, accel, strict=True):
                entry(buf, ti, gi, ai, nan)

        cases.append(Case("  + an empty numba call returning 22 values", "floor", n, empty_calls))
        if estimator.backend().startswith("numba"):
            cases.append(Case("  + gyrovert's compiled step, without update()", "floor", n,
                              lambda: gyrovert_step_directly(t, gyro, accel)))
    cases.append(Case("VQF 2 (C++), update alone (no getQuat6D)", "floor", n, lambda: vqf_update_alone(gyro, accel)))
    return cases


def all_cases(n: int, n_py: int, backend: str) -> list[Case]:
    t, gyro, accel, airspeed, vel = synthetic(n)
    tl, gl, al = t.tolist(), [tuple(r) for r in gyro.tolist()], [tuple(r) for r in accel.tolist()]
    tp, gp, ap = t[:n_py], gyro[:n_py], accel[:n_py]
    n_mw = min(n, 20_000)
    return [
        Case("VQF 2 (C++), update + getQuat6D", "per-sample", n, lambda: vqf_per_sample(gyro, accel)),
        Case("x-io Fusion (C), update + get_quaternion", "per-sample", n, lambda: fusion_per_sample(gyro, accel)),
        Case(f"gyrovert update() [{backend}], numpy rows", "per-sample", n,
             lambda: gyrovert_per_sample(t, gyro, accel)),
        Case(f"gyrovert update() [{backend}], Python floats", "per-sample", n, lambda: gyrovert_tuples(tl, gl, al)),
        Case(f"gyrovert update() [{backend}], + airspeed", "per-sample", n,
             lambda: gyrovert_per_sample(t, gyro, accel, airspeed=airspeed)),
        Case("gyrovert update() [python], numpy rows", "per-sample", n_py,
             lambda: gyrovert_per_sample(tp, gp, ap, backend="python")),
        Case("VQF 2 (C++) updateBatch", "batch", n, lambda: vqf_batch(gyro, accel)),
        Case("BasicVQF (C++) updateBatch", "batch", n, lambda: vqf_batch(gyro, accel, basic=True)),
        Case(f"gyrovert estimate() [{backend}]", "batch", n, lambda: estimate(t, gyro, accel)),
        Case(f"gyrovert estimate() [{backend}], + airspeed", "batch", n,
             lambda: estimate(t, gyro, accel, airspeed_m_s=airspeed)),
        Case(f"gyrovert estimate() [{backend}], + GPS velocity", "batch", n,
             lambda: estimate(t, gyro, accel, vel_ned_m_s=vel)),
        Case("gyrovert estimate() [python]", "batch", n_py, lambda: estimate(tp, gp, ap, backend="python")),
        Case("ahrs Madgwick (numpy)", "batch", n_mw, lambda: madgwick_batch(gyro[:n_mw], accel[:n_mw])),
        *floor_cases(t, gyro, accel, n),
    ]


def print_table(cases: list[Case], runs, rounds: int) -> None:
    ref = {"per-sample": cases[0].name, "floor": cases[0].name, "batch": cases[6].name}
    print(f"| {'estimator':<52} | {'mode':<10} | {'us/sample':>9} | {'x VQF':>6} | {'x VQF, median':>13} "
          f"| {'wall: x VQF':>11} |")
    print(f"|{'-' * 54}|{'-' * 12}|{'-' * 11}|{'-' * 8}|{'-' * 15}|{'-' * 13}|")
    for case in cases:
        cpu, wall = runs[case.name]
        ref_cpu, ref_wall = runs[ref[case.mode]]
        median = statistics.median(a / b for a, b in zip(cpu, ref_cpu, strict=True))
        print(f"| {case.name:<52} | {case.mode:<10} | {min(cpu):9.3f} | {min(cpu) / min(ref_cpu):6.2f} "
              f"| {median:13.2f} | {min(wall) / min(ref_wall):11.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("n", nargs="?", type=int, default=120_000, help="samples per run (default 120000)")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds, the best of which is shown (>= 5)")
    args = ap.parse_args()
    n = args.n
    n_py = min(n, 20_000)  # the pure-Python rows, on the first n_py samples (they take ~15 us per sample)
    backend = estimator.backend()  # loads (or compiles, the first time) the fast path before timing
    t, gyro, accel, _, _ = synthetic(200)
    estimate(t, gyro, accel)  # warm
    gyrovert_per_sample(t, gyro, accel)
    cases = all_cases(n, n_py, backend)
    load_before = os.getloadavg()
    runs = measure(cases, args.rounds)
    load_after = os.getloadavg()
    print(f"Speed, {n} synthetic samples at {RATE_HZ:.0f} Hz (pure-Python and Madgwick rows: first {n_py}), "
          f"default features on; gyrovert backend: {backend}; {args.rounds} interleaved rounds, best run by CPU "
          f"time; {os.cpu_count()} CPUs, load average {load_before[0]:.1f} before and {load_after[0]:.1f} after\n")
    print_table(cases, runs, args.rounds)
    env = dict(os.environ)
    print("\nStart-up, fresh processes:")
    print(f"  import estimator + load the compiled kernel: "
          f"{startup_seconds(LOAD):.2f} s")
    print(f"  import estimator (numba not imported):      {startup_seconds(IMPORT):.2f} s")
    t0 = time.perf_counter()
    subprocess.run([str(Path(sys.executable).parent / "gyrovert"), "replay", "--help"], check=True,
                   capture_output=True, env=env)
    print(f"  gyrovert replay --help:                     {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
