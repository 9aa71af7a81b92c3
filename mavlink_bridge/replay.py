"""Run the estimator over a recorded flight log or IMU file and write the attitude and a report.

Inputs: ArduPilot DataFlash .bin, MAVLink .tlog, PX4 .ulg (the format is read from the file), or the
CSV contract. For a flight log the autopilot's own attitude is the reference: the summary gives the
RMS and maximum roll, pitch and inclination difference from it, the time the accelerometer correction
was gated off, vibration and clipping; --report DIR adds summary.md, summary.json and attitude.png.
Several logs at once (gyrovert replay logs/*.bin --jobs 2) print one row per log.


Input columns: t [s], gx,gy,gz [rad/s], ax,ay,az [m/s^2, body FRD, (0,0,-9.81) level at rest];
optional mx,my,mz [gauss], airspeed [m/s], vn,ve,vd [m/s NED]. Output columns:
t,qw,qx,qy,qz,roll,pitch,yaw [rad], then status,accel_weight,tilt_error,bias_x,bias_y,bias_z.
Bad rows are skipped and counted. With --reference REF.csv (t,qw,qx,qy,qz[,scored]) the
inclination error against that reference is printed (the BROAD benchmark metric).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .filter_options import add_filter_arguments, params_from_args
from .heading_options import add_mag_arguments, heading_params_for

HELP = "estimate attitude for every sample of a flight log (.bin, .tlog, .ulg) or IMU CSV file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", type=Path, nargs="+", metavar="LOG",
                   help="flight log (.bin, .tlog, .ulg) or IMU samples in the CSV contract (.csv, .csv.gz)")
    p.add_argument("-o", "--output", type=Path,
                   help="attitude CSV to write (.csv or .csv.gz); with several logs, a folder for LOG.estimate.csv")
    p.add_argument("--reference", type=Path,
                   help="reference attitude CSV (t,qw,qx,qy,qz, optional scored) to score against")
    p.add_argument("--report", type=Path, metavar="DIR",
                   help="write summary.md, summary.json and attitude.png here (a subfolder per log with several)")
    p.add_argument("--imu", type=int, default=0, metavar="N", help="IMU instance to read (0 = first; default 0)")
    p.add_argument("--boot", type=int, metavar="K",
                   help="for a telemetry log spanning several autopilot boots: which one (default: the longest)")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="logs replayed in parallel (default 1)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--offline", action="store_true",
                   help="acausal estimate for log analysis: a forward and a backward pass, using the future too")
    add_filter_arguments(p)
    add_mag_arguments(p)


def _mag_options(args: argparse.Namespace) -> dict:
    """The heading options, as a plain dict a worker process can take."""
    return {k: getattr(args, k, None) for k in ("mag", "declination_deg", "mag_calibration", "mag_tau_s")}


def score_against_reference(t_s, q_est, accel_m_s2, t_ref, q_ref, scored) -> dict:
    """Inclination RMSE / max (deg) of the estimate and of accelerometer-only tilt against a reference.

    The estimate is taken at each reference time: exactly where the times coincide (within 1 us,
    a reference sampled with the IMU, as BROAD's), else interpolated between the two IMU samples around
    it (a reference at its own rate, as an autopilot's). Only reference rows that are finite (and
    ``scored``, when given) and inside the estimate's time span count.
    """
    import numpy as np

    from estimator import accel_tilt_array, metrics, quaternion

    from .logs.compare import interpolate_quaternions

    t_s = np.asarray(t_s, float)
    t_ref = np.asarray(t_ref, float)
    roll_a, pitch_a = accel_tilt_array(accel_m_s2)
    q_acc = quaternion.from_euler_array(roll_a, pitch_a, np.zeros_like(roll_a))
    q_at, valid = interpolate_quaternions(t_s, q_est, t_ref)
    q_acc_at, _ = interpolate_quaternions(t_s, q_acc, t_ref)
    if len(t_s) and len(t_ref):  # exact matches, also at the very ends of the record
        idx = np.clip(np.searchsorted(t_s, t_ref), 0, len(t_s) - 1)
        left = np.clip(idx - 1, 0, len(t_s) - 1)
        idx = np.where(np.abs(t_s[left] - t_ref) < np.abs(t_s[idx] - t_ref), left, idx)
        exact = np.abs(t_s[idx] - t_ref) <= 1e-6
        q_at[exact], q_acc_at[exact] = q_est[idx[exact]], q_acc[idx[exact]]
        valid |= exact
    mask = valid & np.all(np.isfinite(q_ref), axis=1)
    if scored is not None:
        mask &= scored
    out = {"samples_scored": int(mask.sum())}
    for name, q in (("gyrovert", q_at), ("accel_only", q_acc_at)):
        err = np.degrees(metrics.inclination_error_rad(q[mask], q_ref[mask]))
        out[name] = {"inclination_rmse_deg": metrics.rmse(err),
                     "inclination_max_deg": float(err.max()) if err.size else float("nan")}
    # heading too (meaningful with the magnetometer; without, the gyro's yaw starts at 0)
    out["gyrovert"]["heading_rmse_deg"] = metrics.rmse(np.degrees(metrics.heading_error_rad(q_at[mask],
                                                                                           q_ref[mask])))
    return out


def _is_plain_csv(path: Path) -> bool:
    from .logs import LogFormatError, detect_format

    try:
        return detect_format(path) == "csv"
    except (LogFormatError, OSError):
        return False


def run(args: argparse.Namespace) -> int:
    try:
        args.params = params_from_args(args)
    except ValueError as exc:
        print(f"gyrovert replay: bad filter parameter: {exc}", file=sys.stderr)
        return 2
    if len(args.inputs) > 1:
        return _run_many(args)
    if _is_plain_csv(args.inputs[0]) and args.report is None:
        args.input = args.inputs[0]
        return _run_csv(args)
    return _run_log(args)


def _write_output(path: Path, est) -> None:
    from .csv_contract import write_estimate_csv

    extra = {"status": est.status, "accel_weight": est.accel_weight, "tilt_error": est.tilt_error_rad,
             "bias_x": est.gyro_bias_rad_s[:, 0], "bias_y": est.gyro_bias_rad_s[:, 1],
             "bias_z": est.gyro_bias_rad_s[:, 2], "tau": est.tau_s}
    if getattr(est, "heading", None) is not None:  # 0 gyro, 1 magnetometer, 2 GNSS; 1 = field disturbed
        extra |= {"heading_source": est.heading.source, "mag_disturbed": est.heading.disturbed.astype(int)}
    write_estimate_csv(path, est.t_s, est.q, est.roll_rad, est.pitch_rad, est.yaw_rad, extra)


def _replay_one(path: Path, params, imu: int, boot, output: Path | None, report: Path | None,
                reference: Path | None = None, offline: bool = False, mag_options: dict | None = None):
    """Read, replay and report one log; returns (summary, Replay). Raises LogFormatError."""
    import numpy as np

    from .csv_contract import read_attitude_csv
    from .logs import LogFormatError, ReferenceAttitude, read_log
    from .logs.report import replay_log, write_report

    log = read_log(path, imu=imu, boot=boot)
    if len(log.imu) == 0:
        raise LogFormatError(f"{path}: no usable IMU sample ({log.counts.summary()})")
    if reference is not None:
        t_ref, q_ref, _, _ = read_attitude_csv(reference)
        log.reference = ReferenceAttitude(t_ref, q_ref, f"{reference}")
    m = log.imu.mag_gauss
    try:
        heading, notes = heading_params_for(argparse.Namespace(**(mag_options or {})),
                                            m is not None and bool(np.isfinite(m).any()), log.params, log.position_deg)
    except ValueError as exc:
        raise LogFormatError(f"{path}: {exc}") from exc
    r = replay_log(log, params, offline=offline, heading=heading, heading_notes=notes)
    if output is not None:
        _write_output(output, r.estimate)
        r.summary["output"] = str(output)
    if report is not None:
        paths = write_report(r, report)
        r.summary["report"] = {k: str(v) for k, v in paths.items()}
        paths["json"].write_text(json.dumps(r.summary, indent=2) + "\n")
    return r.summary, r


def _job(path: Path, params, imu, boot, output, report, offline=False, mag_options=None) -> dict:
    """One log of a many-log run, in a worker process: errors become a row, never a crash."""
    from .logs import LogFormatError

    try:
        return _replay_one(path, params, imu, boot, output, report, offline=offline, mag_options=mag_options)[0]
    except (LogFormatError, OSError) as exc:
        return {"log": str(path), "error": str(exc)}


def _run_many(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from .logs.report import summary_table

    params = args.params
    if args.reference is not None:
        print("gyrovert replay: --reference applies to one input only", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print(f"gyrovert replay: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    stems = {}
    for p in args.inputs:
        stem = p.name
        stems[p] = stem if stem not in stems.values() else f"{p.parent.name}_{stem}"
    if args.output is not None:
        args.output.mkdir(parents=True, exist_ok=True)
    jobs = [(p, params, args.imu, args.boot,
             args.output / f"{stems[p]}.estimate.csv" if args.output else None,
             args.report / stems[p] if args.report else None, args.offline, _mag_options(args)) for p in args.inputs]
    summaries: dict[Path, dict] = {}
    from .progress import ProgressBar

    progress = ProgressBar("gyrovert replay")
    progress(0, len(jobs))
    if args.jobs == 1:
        for j in jobs:
            summaries[j[0]] = _job(*j)
            progress(len(summaries), len(jobs), j[0].name)
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {pool.submit(_job, *j): j[0] for j in jobs}
            for fut in as_completed(futures):
                summaries[futures[fut]] = fut.result()
                progress(len(summaries), len(jobs), futures[fut].name)
    ordered = [summaries[p] for p in args.inputs]
    table = summary_table(ordered)
    if args.report is not None:
        args.report.mkdir(parents=True, exist_ok=True)
        (args.report / "summary.md").write_text("# gyrovert replay: summary\n\n" + table)
        (args.report / "summary.json").write_text(json.dumps(ordered, indent=2) + "\n")
    if args.json:
        print(json.dumps(ordered))
    else:
        print(table, end="")
    return 0 if all("error" not in s for s in ordered) else 1


def _run_log(args: argparse.Namespace) -> int:
    from .csv_contract import CsvContractError
    from .logs import LogFormatError
    from .logs.report import markdown_summary

    params = args.params
    path = args.inputs[0]
    try:
        summary, _ = _replay_one(path, params, args.imu, args.boot, args.output, args.report, args.reference,
                                 offline=args.offline, mag_options=_mag_options(args))
    except (LogFormatError, CsvContractError, OSError) as exc:
        print(f"gyrovert replay: {exc}", file=sys.stderr)
        return 1 if isinstance(exc, LogFormatError) else 2
    if args.json:
        print(json.dumps(summary))
        return 0
    print(markdown_summary(summary), end="")
    if args.output:
        print(f"\nwrote {args.output}")
    if args.report:
        print(f"report: {', '.join(summary['report'].values())}")
    return 0


def _run_csv(args: argparse.Namespace) -> int:
    import numpy as np

    from estimator import Status, estimate, estimate_offline

    from .csv_contract import CsvContractError, read_attitude_csv, read_imu_csv

    params = args.params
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
    from .logs.heading_report import apply_heading

    has_mag = table.mag_gauss is not None and bool(np.isfinite(table.mag_gauss).any())
    try:
        heading, heading_notes = heading_params_for(args, has_mag)
    except ValueError as exc:
        print(f"gyrovert replay: {exc}", file=sys.stderr)
        return 2
    from .logs.common import LogRead, ReadCounts

    est = apply_heading(LogRead(str(args.input), "csv", table, "", [], None, {}, None, "unknown", ReadCounts()),
                        est, heading)
    if args.output:
        _write_output(args.output, est)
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
        "heading_source": "magnetometer" if est.heading is not None else "gyro (and GNSS velocity when given)",
        "heading_notes": heading_notes,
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
        if est.heading is not None:
            print(f"  heading error against it (magnetometer): RMSE {sc['gyrovert']['heading_rmse_deg']:.2f} deg")
    return 0
