"""BROAD benchmark, 9 axes: heading and total RMSE (deg) of gyrovert's heading stage next to VQF 9D.

Both run in this one process on the same ten real trials (../shared/data/broad, CC-BY-4.0, Laidig et al.,
Data 6(7):72, 2021) and are scored with the BROAD metric over the ``movement`` samples: error quaternion
``q_err = q_est * inv(q_ref)`` in the earth frame, heading error ``2 atan(|z / w|)``, total error
``2 acos(|w|)``. BROAD's reference frame has its north at the local magnetic north, so no declination.
gyrovert runs in body FRD / NED (the tilt filter :func:`gyrovert.estimator.estimate`, then
:func:`gyrovert.estimator.heading.estimate_heading`); VQF in BROAD's z-up frames, as it expects.

TUNE = trials 01, 06, 15, 21, 24 (the parameters were chosen on these); CHECK = 04, 10, 26, 28, 32.

    .venv/bin/python benchmarks/broad_heading.py [--tau S]
Needs the bench extra (vqf) and scipy.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gyrovert.estimator import estimate, metrics, quaternion  # noqa: E402
from gyrovert.estimator.heading import HeadingParams, estimate_heading  # noqa: E402
from gyrovert.mavlink_bridge.files.broad import load_broad_trial  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "broad"
TUNE = ["01_undisturbed_slow_rotation_A", "06_undisturbed_fast_rotation_A", "15_undisturbed_fast_translation_A",
        "21_undisturbed_fast_combined", "24_disturbed_tapping_A"]
CHECK = ["04_undisturbed_slow_rotation_with_breaks_A", "10_undisturbed_slow_translation_A",
         "26_disturbed_phone_vibration_A", "28_disturbed_stationary_magnet_A", "32_disturbed_attached_magnet_1cm"]
_FLU_TO_FRD = np.array([1.0, -1.0, -1.0])


def _raw(path: Path) -> dict:
    from scipy.io import loadmat

    m = loadmat(path)
    fs = float(np.asarray(m["sampling_rate"]).ravel()[0])
    return {k: np.ascontiguousarray(m[f"imu_{k}"], float) for k in ("gyr", "acc", "mag")} | {
        "q_ref": np.asarray(m["opt_quat"], float), "fs": fs}


def _scores(q: np.ndarray, q_ref: np.ndarray, movement: np.ndarray) -> tuple[float, float]:
    """(heading RMSE, total RMSE) in degrees."""
    e = quaternion.multiply_array(q, quaternion.conjugate_array(q_ref))
    heading = np.degrees(metrics.heading_error_rad(q, q_ref))
    total = np.degrees(2.0 * np.arccos(np.clip(np.abs(e[:, 0]), 0.0, 1.0)))
    return metrics.rmse(heading, movement), metrics.rmse(total, movement)


def vqf_9d(d: dict) -> np.ndarray:
    import vqf

    return vqf.VQF(1.0 / d["fs"]).updateBatch(d["gyr"], d["acc"], d["mag"])["quat9D"]


def gyrovert_9d(tr, mag_frd: np.ndarray, params: HeadingParams) -> tuple[np.ndarray, np.ndarray]:
    imu = tr.imu
    tilt = estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2)
    h = estimate_heading(imu.t_s, tilt.q, tilt.rates_rad_s, mag_frd, params)
    return h.q, h.disturbed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tau", type=float, default=None, help="heading_tau_s (default: HeadingParams')")
    ap.add_argument("--trials", default="all", choices=["all", "tune", "check"])
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a HeadingParams field (a number, or true/false), e.g. --set soft_gate=false")
    args = ap.parse_args(argv)
    if not DATA.exists():
        print(f"BROAD data not found at {DATA} (it lives in ../shared/data on the project's machines)")
        return 1
    over = {} if args.tau is None else {"heading_tau_s": args.tau}
    for item in args.set:
        name, _, value = item.partition("=")
        over[name] = {"true": True, "false": False}.get(value.lower(), None)
        if over[name] is None:
            over[name] = float(value)
    params = HeadingParams(**over)
    halves = {"TUNE": TUNE, "CHECK": CHECK}
    if args.trials != "all":
        halves = {args.trials.upper(): halves[args.trials.upper()]}
    rows: dict[str, dict[str, float]] = {}
    seconds = {"gyrovert": 0.0, "VQF 9D": 0.0}
    for trial in [t for ts in halves.values() for t in ts]:
        tr = load_broad_trial(DATA / f"{trial}.mat")
        d = _raw(DATA / f"{trial}.mat")
        t0 = time.perf_counter()
        q, disturbed = gyrovert_9d(tr, d["mag"] * _FLU_TO_FRD, params)
        seconds["gyrovert"] += time.perf_counter() - t0
        gh, gt = _scores(q, tr.q_ref, tr.movement)
        t0 = time.perf_counter()
        vh, vt = _scores(vqf_9d(d), d["q_ref"], tr.movement)
        seconds["VQF 9D"] += time.perf_counter() - t0
        rows[trial] = {"gh": gh, "gt": gt, "vh": vh, "vt": vt, "dist": 100.0 * float(np.mean(disturbed))}
        print(f"  {trial} done", file=sys.stderr)

    print(f"\n9-axis RMSE [deg] over the BROAD movement samples, heading_tau_s = {params.heading_tau_s:g} s "
          f"(same parameters on every trial{'; ' + ', '.join(args.set) if args.set else ''})\n")
    print("| half | trial | gyrovert heading | VQF 9D heading | ratio | gyrovert total | VQF 9D total | "
          "gyrovert disturbed [%] |")
    print("|---|---|---|---|---|---|---|---|")
    for half, trials in halves.items():
        for t in trials:
            r = rows[t]
            print(f"| {half} | {t[:2]} | {r['gh']:.2f} | {r['vh']:.2f} | {r['gh'] / r['vh']:.2f} | {r['gt']:.2f} | "
                  f"{r['vt']:.2f} | {r['dist']:.1f} |")
        m = {k: float(np.mean([rows[t][k] for t in trials])) for k in ("gh", "vh", "gt", "vt")}
        print(f"| {half} | **mean** | **{m['gh']:.2f}** | **{m['vh']:.2f}** | **{m['gh'] / m['vh']:.2f}** | "
              f"**{m['gt']:.2f}** | **{m['vt']:.2f}** | |")
    if len(halves) == 2:
        m = {k: float(np.mean([rows[t][k] for t in rows])) for k in ("gh", "vh", "gt", "vt")}
        print(f"| all | **mean** | **{m['gh']:.2f}** | **{m['vh']:.2f}** | **{m['gh'] / m['vh']:.2f}** | "
              f"**{m['gt']:.2f}** | **{m['vt']:.2f}** | |")
        print(f"\ntarget: mean heading ratio <= 0.80 (got {m['gh'] / m['vh']:.2f}); total below VQF's "
              f"({m['gt']:.2f} vs {m['vt']:.2f}); 28 and 32 no worse than VQF's: "
              + ", ".join(f"{t[:2]} {rows[t]['gh']:.2f} vs {rows[t]['vh']:.2f}" for t in CHECK[3:]))
    print("run time [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in seconds.items()) + " (gyrovert: tilt + heading)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
