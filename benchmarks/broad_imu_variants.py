"""BROAD with other IMUs: the ten trials' sensor data changed the way another part or set-up would change it,
gyrovert and VQF side by side on the same changed samples.

Accuracy has to carry over to IMUs the filter was not tuned on. Each variant applies one seeded change to the
recorded gyro / accelerometer (in body FRD; VQF gets the same samples in BROAD's z-up frames): scale errors
and misalignment of an uncalibrated part, offsets, more white noise, a lower sample rate (by averaging, as an
IMU's delta-angle / delta-velocity output does; and by picking every n-th sample, as a register polled without
a filter gives, which aliases a tap into a step), timestamp jitter. Printed per variant: the mean 6-axis
inclination RMSE over the ten trials (BROAD's ``movement`` samples against the optical reference), the ratio
to VQF's, and the worst trial's ratio.
Same default parameters everywhere, except the rows that say what they declare.

    .venv/bin/python benchmarks/broad_imu_variants.py [--only NAME ...]
Needs the bench extra (vqf): pip install -e '.[bench]'.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from broad import CHECK, DATA, TRIALS, TUNE, _raw  # benchmarks/ is on sys.path when run from there

from gyrovert.estimator import FilterParams, estimate, metrics
from gyrovert.mavlink_bridge.files.broad import load_broad_trial

FRD_FROM_ZUP = np.array([1.0, -1.0, -1.0])  # BROAD's sensor frame (x, y, z up) -> body FRD, and back
SEED = 7


def _scaled(kx: float, ky: float, kz: float):
    def change(t, gyro, accel, rng):
        return t, gyro * (1.0 + np.array([kx, ky, kz])), accel
    return change


def _misaligned_gyro(deg: float):
    m = np.eye(3) + math.radians(deg) * np.array([[0.0, 0.7, -0.7], [-0.7, 0.0, 0.7], [0.7, 0.7, 0.0]])

    def change(t, gyro, accel, rng):
        return t, gyro @ m.T, accel
    return change


def _gyro_offset(t, gyro, accel, rng):
    return t, gyro + np.radians([1.0, -0.7, 0.5]), accel


def _gyro_noise(t, gyro, accel, rng):  # 0.3 deg/s per sample at 285.7 Hz: 0.018 deg/s/sqrt(Hz)
    return t, gyro + rng.standard_normal(gyro.shape) * math.radians(0.3), accel


def _accel_offset(t, gyro, accel, rng):
    return t, gyro, accel + np.array([0.15, -0.1, 0.1])


def _accel_scale(t, gyro, accel, rng):
    return t, gyro, accel * np.array([1.02, 0.98, 1.01])


def _accel_noise(t, gyro, accel, rng):  # 0.3 m/s^2 per sample: 1.8 mg/sqrt(Hz)
    return t, gyro, accel + rng.standard_normal(accel.shape) * 0.3


def _averaged(k: int):
    def change(t, gyro, accel, rng):
        n = (len(t) // k) * k
        return (t[k - 1:n:k], gyro[:n].reshape(-1, k, 3).mean(1), accel[:n].reshape(-1, k, 3).mean(1))
    return change


def _picked(k: int):
    def change(t, gyro, accel, rng):  # every k-th sample, nothing averaged: a register polled without a filter
        return t[::k], gyro[::k], accel[::k]
    return change


def _jitter(t, gyro, accel, rng):  # each timestamp off by up to 30 % of the period
    return t + rng.uniform(-0.3, 0.3, len(t)) * np.median(np.diff(t)), gyro, accel


VARIANTS = {  # name -> (change, gyrovert parameters)
    "as recorded": (lambda t, g, a, rng: (t, g, a), FilterParams()),
    "gyro scale +1 %": (_scaled(0.01, 0.01, 0.01), FilterParams()),
    "gyro scale -1 %": (_scaled(-0.01, -0.01, -0.01), FilterParams()),
    "gyro scale +1/-1/+0.5 %": (_scaled(0.01, -0.01, 0.005), FilterParams()),
    "gyro scale +2 %": (_scaled(0.02, 0.02, 0.02), FilterParams()),
    "gyro scale +2 %, imu_scale_error=0.02": (_scaled(0.02, 0.02, 0.02), FilterParams(imu_scale_error=0.02)),
    "gyro misalignment 1 deg": (_misaligned_gyro(1.0), FilterParams()),
    "gyro offset 1 deg/s": (_gyro_offset, FilterParams()),
    "gyro noise 0.018 deg/s/rtHz": (_gyro_noise, FilterParams()),
    "accel offset 0.2 m/s^2": (_accel_offset, FilterParams()),
    "accel scale 2 %": (_accel_scale, FilterParams()),
    "accel noise 1.8 mg/rtHz": (_accel_noise, FilterParams()),
    "95 Hz (3 averaged)": (_averaged(3), FilterParams()),
    "48 Hz (6 averaged)": (_averaged(6), FilterParams()),
    "95 Hz (every 3rd, aliased)": (_picked(3), FilterParams()),
    "48 Hz (every 6th, aliased)": (_picked(6), FilterParams()),
    "timestamp jitter 30 %": (_jitter, FilterParams()),
}


def _score(q, q_ref, movement) -> float:
    return metrics.rmse(np.degrees(metrics.inclination_error_rad(q, q_ref)), movement)


def run_variant(change, params: FilterParams, trials) -> dict:
    """trial -> (gyrovert online, VQF online) inclination RMSE in deg on the changed samples."""
    import vqf

    out = {}
    for i, trial in enumerate(trials):
        tr = load_broad_trial(DATA / f"{trial}.mat")
        raw = _raw(DATA / f"{trial}.mat")
        rng = np.random.default_rng(SEED + i)
        n = len(tr.imu.t_s)
        t, gyro, accel = change(tr.imu.t_s, tr.imu.gyro_rad_s, tr.imu.accel_m_s2, rng)
        # the reference rows kept: all of them, or (decimated) those of the samples' own timestamps
        rows = np.arange(n) if len(t) == n else np.searchsorted(tr.imu.t_s, t)
        q = estimate(t, gyro, accel, params).q
        dt = float(np.median(np.diff(t)))
        qv = vqf.VQF(dt).updateBatch(np.ascontiguousarray(gyro * FRD_FROM_ZUP),
                                     np.ascontiguousarray(accel * FRD_FROM_ZUP))["quat6D"]
        moving = tr.movement[rows]
        out[trial] = (_score(q, tr.q_ref[rows], moving), _score(qv, raw["q_ref"][rows], moving))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", help="variant names (default: all)")
    args = ap.parse_args(argv)
    if not DATA.exists():
        print(f"BROAD data not found at {DATA} (it lives in ../shared/data on the project's machines)")
        return 1
    names = args.only or list(VARIANTS)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        print(f"unknown variant(s) {unknown}; choose from: {', '.join(VARIANTS)}")
        return 2
    print("| IMU variant | gyrovert online | VQF online | ratio | TUNE ratio | CHECK ratio | worst trial ratio |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        change, params = VARIANTS[name]
        res = run_variant(change, params, TRIALS)
        mean = {h: np.mean([res[t] for t in trials], axis=0) for h, trials in
                (("all", TRIALS), ("tune", TUNE), ("check", CHECK))}
        worst = max(TRIALS, key=lambda t: res[t][0] / res[t][1])
        print(f"| {name} | {mean['all'][0]:.3f} | {mean['all'][1]:.3f} | {mean['all'][0] / mean['all'][1]:.3f} | "
              f"{mean['tune'][0] / mean['tune'][1]:.3f} | {mean['check'][0] / mean['check'][1]:.3f} | "
              f"{res[worst][0] / res[worst][1]:.2f} ({worst[:2]}) |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
