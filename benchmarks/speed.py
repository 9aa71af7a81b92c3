"""Speed: microseconds per sample of gyrovert next to VQF (C++), x-io Fusion (C) and ahrs' Madgwick (numpy).

One run, one process, the same seeded synthetic record (400 Hz, rotations and accelerations, airspeed at
50 Hz and GPS velocity at 10 Hz for the aided rows) for every filter. gyrovert runs its default (gated)
filter with every feature on: adaptive tau, gate, gyro bias, and aiding where the columns are given.
Per-sample rows call the filter once per sample from a Python loop over the same numpy rows (what a
MAVLink loop does); "tuples" rows feed Python floats instead. Ratios are to VQF in the same mode.

    make bench            # or: .venv/bin/python benchmarks/speed.py [N]
Needs the bench extra (vqf, imufusion, ahrs) and, for the fast path, the fast extra (numba).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import estimator  # noqa: E402
from estimator import ComplementaryFilter, estimate  # noqa: E402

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


def timed(fn, n: int, repeat: int = 3) -> float:
    """Microseconds per sample, the best of ``repeat`` runs (the machine is shared: the best run is the one
    least disturbed; every filter gets the same treatment)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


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


def startup_seconds(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 120_000
    n_py = min(n, 20_000)  # the pure-Python rows, on the first n_py samples (they take ~15 us per sample)
    t, gyro, accel, airspeed, vel = synthetic(n)
    backend = estimator.backend()  # loads (or compiles, the first time) the fast path before timing
    estimate(t[:100], gyro[:100], accel[:100])  # warm
    tl, gl, al = t.tolist(), [tuple(r) for r in gyro.tolist()], [tuple(r) for r in accel.tolist()]

    rows: list[tuple[str, str, float]] = []  # (name, mode, us per sample)
    rows.append(("VQF 2 (C++), update + getQuat6D", "per-sample", timed(lambda: vqf_per_sample(gyro, accel), n)))
    rows.append(("x-io Fusion (C), update + get_quaternion", "per-sample",
                 timed(lambda: fusion_per_sample(gyro, accel), n)))
    rows.append((f"gyrovert update() [{backend}], numpy rows", "per-sample",
                 timed(lambda: gyrovert_per_sample(t, gyro, accel), n)))
    rows.append((f"gyrovert update() [{backend}], Python floats", "per-sample",
                 timed(lambda: gyrovert_tuples(tl, gl, al), n)))
    rows.append((f"gyrovert update() [{backend}], + airspeed", "per-sample",
                 timed(lambda: gyrovert_per_sample(t, gyro, accel, airspeed=airspeed), n)))
    rows.append(("gyrovert update() [python], numpy rows", "per-sample",
                 timed(lambda: gyrovert_per_sample(t[:n_py], gyro[:n_py], accel[:n_py], backend="python"), n_py, 1)))
    rows.append(("VQF 2 (C++) updateBatch", "batch", timed(lambda: vqf_batch(gyro, accel), n)))
    rows.append(("BasicVQF (C++) updateBatch", "batch", timed(lambda: vqf_batch(gyro, accel, basic=True), n)))
    rows.append((f"gyrovert estimate() [{backend}]", "batch", timed(lambda: estimate(t, gyro, accel), n)))
    rows.append((f"gyrovert estimate() [{backend}], + airspeed", "batch",
                 timed(lambda: estimate(t, gyro, accel, airspeed_m_s=airspeed), n)))
    rows.append((f"gyrovert estimate() [{backend}], + GPS velocity", "batch",
                 timed(lambda: estimate(t, gyro, accel, vel_ned_m_s=vel), n)))
    rows.append(("gyrovert estimate() [python]", "batch",
                 timed(lambda: estimate(t[:n_py], gyro[:n_py], accel[:n_py], backend="python"), n_py, 1)))
    n_mw = min(n, 20_000)
    rows.append(("ahrs Madgwick (numpy)", "batch", timed(lambda: madgwick_batch(gyro[:n_mw], accel[:n_mw]), n_mw, 1)))

    ref = {"per-sample": rows[0][2], "batch": rows[6][2]}
    print(f"Speed, {n} synthetic samples at {RATE_HZ:.0f} Hz (pure-Python and Madgwick rows: first {n_py}), "
          f"default features on, one run (best of 3 for the fast rows); gyrovert backend: {backend}\n")
    print(f"| {'estimator':<52} | {'mode':<10} | {'us/sample':>9} | {'x VQF':>6} |")
    print(f"|{'-' * 54}|{'-' * 12}|{'-' * 11}|{'-' * 8}|")
    for name, mode, us in rows:
        print(f"| {name:<52} | {mode:<10} | {us:9.3f} | {us / ref[mode]:6.2f} |")
    env = dict(os.environ)
    print("\nStart-up, fresh processes:")
    print(f"  import estimator + load the compiled kernel: "
          f"{startup_seconds('import estimator; estimator.backend()'):.2f} s")
    print(f"  import estimator (numba not imported):      {startup_seconds('import estimator'):.2f} s")
    t0 = time.perf_counter()
    subprocess.run([str(Path(sys.executable).parent / "gyrovert"), "replay", "--help"], check=True,
                   capture_output=True, env=env)
    print(f"  gyrovert replay --help:                     {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
