"""Run the estimator over a recorded IMU file (the CSV contract) and write the attitude.

Input columns: t [s], gx,gy,gz [rad/s], ax,ay,az [m/s^2, body FRD, (0,0,-9.81) level at rest];
optional mx,my,mz [gauss], airspeed [m/s], vn,ve,vd [m/s NED]. Output columns:
t,qw,qx,qy,qz,roll,pitch,yaw [rad], then status,accel_weight,tilt_error,bias_x,bias_y,bias_z,tau.
The default filter is the gated one (inertial-frame low-pass, adaptive tau, acceleration gate, gyro bias
estimation, airspeed/velocity aiding when those columns are present); --plain runs the paper's filter.
Bad rows are skipped and counted. With --reference REF.csv (t,qw,qx,qy,qz[,scored]) the
inclination error against that reference is printed (the BROAD benchmark metric).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .filter_options import add_filter_arguments, params_from_args

HELP = "estimate attitude for every sample of an IMU CSV file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, help="IMU samples, CSV contract (.csv or .csv.gz)")
    p.add_argument("-o", "--output", type=Path, help="attitude CSV to write (.csv or .csv.gz)")
    p.add_argument("--reference", type=Path,
                   help="reference attitude CSV (t,qw,qx,qy,qz, optional scored) to score against")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--offline", action="store_true",
                   help="acausal estimate for log analysis: a forward and a backward pass, using the future too")
    add_filter_arguments(p)


def score_against_reference(t_s, q_est, accel_m_s2, t_ref, q_ref, scored) -> dict:
    """Inclination RMSE / max (deg) of the estimate and of accelerometer-only tilt against a reference.

    Reference rows are matched to estimate rows by timestamp (within 1 us); only matched rows where
    the reference is finite (and ``scored``, when given) count.
    """
    import numpy as np

    from estimator import accel_tilt_array, metrics, quaternion

    idx = np.searchsorted(t_ref, t_s)
    idx = np.clip(idx, 0, max(len(t_ref) - 1, 0))
    if len(t_ref) == 0:
        matched = np.zeros(len(t_s), bool)
    else:
        left = np.clip(idx - 1, 0, len(t_ref) - 1)
        closer_left = np.abs(t_ref[left] - t_s) < np.abs(t_ref[idx] - t_s)
        idx = np.where(closer_left, left, idx)
        matched = np.abs(t_ref[idx] - t_s) <= 1e-6
    mask = matched & np.all(np.isfinite(q_ref[idx]), axis=1)
    if scored is not None:
        mask &= scored[idx]
    roll_a, pitch_a = accel_tilt_array(accel_m_s2)
    q_acc = quaternion.from_euler_array(roll_a, pitch_a, np.zeros_like(roll_a))
    out = {"samples_scored": int(mask.sum())}
    for name, q in (("gyrovert", q_est), ("accel_only", q_acc)):
        err = np.degrees(metrics.inclination_error_rad(q[mask], q_ref[idx][mask]))
        out[name] = {"inclination_rmse_deg": metrics.rmse(err),
                     "inclination_max_deg": float(err.max()) if err.size else float("nan")}
    return out


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from estimator import Status, estimate, estimate_offline

    from .csv_contract import CsvContractError, read_attitude_csv, read_imu_csv, write_estimate_csv

    try:
        params = params_from_args(args)
    except ValueError as exc:
        print(f"gyrovert replay: bad filter parameter: {exc}", file=sys.stderr)
        return 2
    try:
        table, report = read_imu_csv(args.input)
        ref = read_attitude_csv(args.reference) if args.reference else None
    except (CsvContractError, OSError) as exc:
        print(f"gyrovert replay: {exc}", file=sys.stderr)
        return 2
    if len(table) == 0:
        print(f"gyrovert replay: {args.input}: no usable sample ({report.summary()})", file=sys.stderr)
        return 1

    run_filter = estimate_offline if args.offline else estimate
    est = run_filter(table.t_s, table.gyro_rad_s, table.accel_m_s2, params, airspeed_m_s=table.airspeed_m_s,
                     vel_ned_m_s=table.vel_ned_m_s)
    if args.output:
        write_estimate_csv(args.output, est.t_s, est.q, est.roll_rad, est.pitch_rad, est.yaw_rad, {
            "status": est.status, "accel_weight": est.accel_weight, "tilt_error": est.tilt_error_rad,
            "bias_x": est.gyro_bias_rad_s[:, 0], "bias_y": est.gyro_bias_rad_s[:, 1],
            "bias_z": est.gyro_bias_rad_s[:, 2], "tau": est.tau_s})
    dt = np.diff(table.t_s, prepend=table.t_s[0])

    duration = float(table.t_s[-1] - table.t_s[0])
    summary = {
        "input": str(args.input),
        "samples": len(table),
        "duration_s": duration,
        "rows_skipped": report.rows_skipped,
        "skipped_by_reason": report.skipped,
        "filter_samples_skipped": est.final_state.samples_skipped,
        "filter_resets": est.final_state.resets,
        "filter": "plain" if params.plain else "gated",
        "mode": "offline" if args.offline else "online",
        "tau_s": params.resolved_tau_s if not params.adaptive_tau else None,
        "tau_median_s": float(np.median(est.tau_s)),
        "time_gated_s": float(dt[(est.status & Status.GATED) > 0].sum()),
        "time_at_rest_s": float(dt[(est.status & Status.AT_REST) > 0].sum()),
        "aided_samples": int(np.count_nonzero(est.status & (Status.AIDED_AIRSPEED | Status.AIDED_VELOCITY))),
        "final_gyro_bias_rad_s": list(est.final_state.gyro_bias_rad_s),
        "predicted_tilt_sigma_deg": float(np.degrees(params.predicted_tilt_sigma_rad)),
        "output": str(args.output) if args.output else None,
    }
    if ref is not None:
        t_ref, q_ref, scored, _ = ref
        summary["reference"] = str(args.reference)
        summary["score"] = score_against_reference(est.t_s, est.q, table.accel_m_s2, t_ref, q_ref, scored)

    if args.json:
        print(json.dumps(summary, allow_nan=True))
        return 0
    print(f"gyrovert replay: {args.input}: {report.summary()}")
    tau_text = (f"tau = {params.resolved_tau_s:.3g} s" if not params.adaptive_tau
                else f"adaptive tau, median {summary['tau_median_s']:.2f} s")
    print(f"  {len(table)} samples over {duration:.1f} s, {summary['filter']} filter {summary['mode']}, {tau_text}, "
          f"gated {summary['time_gated_s']:.1f} s, filter skipped {est.final_state.samples_skipped}, "
          f"resets {est.final_state.resets}")
    if args.output:
        print(f"  wrote {args.output}")
    if ref is not None:
        sc = summary["score"]
        print(f"  inclination error against {args.reference} ({sc['samples_scored']} samples scored):")
        print(f"    {'estimator':<22}{'RMSE [deg]':>12}{'max [deg]':>12}")
        for name, label in (("gyrovert", "gyrovert"), ("accel_only", "accelerometer only")):
            print(f"    {label:<22}{sc[name]['inclination_rmse_deg']:>12.2f}{sc[name]['inclination_max_deg']:>12.2f}")
    return 0
