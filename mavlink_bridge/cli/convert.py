"""Convert a flight log (.bin, .tlog, .ulg) to the CSV contract: t,gx,gy,gz,ax,ay,az [s, rad/s, m/s^2,
body FRD] with airspeed and vn,ve,vd when the log has them, ``t`` the log's own time since boot.
--reference-out also writes the autopilot's attitude (t,qw,qx,qy,qz body FRD -> NED), the file
``gyrovert replay IMU.csv --reference REF.csv`` scores against. A CSV in other units or axes
(--time-unit, --gyro-unit, --accel-unit, --frame, --accel-sign) is written in the contract's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import EXIT_INPUT, UsageError, add_log_selection, check_outputs, existing_file, fail

PROG = "gyrovert convert"
HELP = "convert a flight log (.bin, .tlog, .ulg) to the CSV contract"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=existing_file, metavar="LOG", help="flight log: .bin, .tlog, .ulg (or a CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="IMU CSV to write (.csv or .csv.gz)")
    p.add_argument("--reference-out", type=Path, metavar="REF.csv",
                   help="also write the autopilot's attitude as t,qw,qx,qy,qz")
    add_log_selection(p)
    p.add_argument("--mag", choices=("auto", "on", "off"), default="auto",
                   help="write the magnetometer as mx,my,mz [gauss]: auto (when the log has one), on (require "
                        "it), off (leave it out)")
    from ..files.units import add_unit_arguments

    add_unit_arguments(p)


def run(args: argparse.Namespace) -> int:
    from gyrovert.estimator import FilterParams
    from gyrovert.mavlink_bridge.files.csvio import write_imu_csv, write_reference_csv
    from gyrovert.mavlink_bridge.logs import LogFormatError, read_log

    from ..files.units import InputUnitsError, checked_table

    try:
        check_outputs([(args.output, "-o", False), (args.reference_out, "--reference-out", False)])
    except UsageError as exc:
        return fail(PROG, str(exc))
    try:
        log = read_log(args.input, imu=args.imu, boot=args.boot)
        defaults = FilterParams()
        log.imu, unit_warnings, _ = checked_table(log.imu, log.format, args, args.input,
                                                  gravity_m_s2=defaults.gravity_m_s2, max_gap_s=defaults.max_gap_s)
    except LogFormatError as exc:
        return fail(PROG, f"{'error: ' if isinstance(exc, InputUnitsError) else ''}{exc}", EXIT_INPUT)
    for w in unit_warnings:
        print(f"gyrovert convert: {args.input}: warning: {w}", file=sys.stderr)
    if args.mag == "off":
        log.imu.mag_gauss = None
    elif args.mag == "on" and log.imu.mag_gauss is None:
        return fail(PROG, f"{args.input}: --mag on, but the log has no magnetometer data", EXIT_INPUT)
    write_imu_csv(args.output, log.imu)
    print(f"gyrovert convert: {args.input} ({log.format}, {log.autopilot}): {log.counts.summary()}")
    for note in log.counts.notes:
        print(f"  note: {note}")
    print(f"  wrote {len(log.imu)} samples of {log.imu_source} to {args.output}")
    if args.reference_out:
        if log.reference is None:
            return fail(PROG, f"{args.input} has no reference attitude", EXIT_INPUT)
        rows = write_reference_csv(args.reference_out, log.reference.t_s, log.reference.q)
        print(f"  wrote {rows} reference attitudes ({log.reference.source}) to {args.reference_out}")
    return 0
