"""Convert a flight log (.bin, .tlog, .ulg) to the CSV contract: t,gx,gy,gz,ax,ay,az [s, rad/s, m/s^2,
body FRD] with airspeed and vn,ve,vd when the log has them, ``t`` the log's own time since boot.
--reference-out also writes the autopilot's attitude (t,qw,qx,qy,qz body FRD -> NED), the file
``gyrovert replay IMU.csv --reference REF.csv`` scores against.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "convert a flight log (.bin, .tlog, .ulg) to the CSV contract"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, metavar="LOG", help="flight log: .bin, .tlog, .ulg (or a CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="IMU CSV to write (.csv or .csv.gz)")
    p.add_argument("--reference-out", type=Path, metavar="REF.csv",
                   help="also write the autopilot's attitude as t,qw,qx,qy,qz")
    p.add_argument("--imu", type=int, default=0, metavar="N", help="IMU instance (0 = first; default 0)")
    p.add_argument("--boot", type=int, metavar="K", help="boot of a multi-boot telemetry log (default: longest)")
    p.add_argument("--mag", choices=("auto", "on", "off"), default="auto",
                   help="write the magnetometer as mx,my,mz [gauss]: auto (when the log has one), on (require "
                        "it), off (leave it out)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .csv_contract import write_imu_csv
    from .logs import LogFormatError, read_log

    try:
        log = read_log(args.input, imu=args.imu, boot=args.boot)
    except LogFormatError as exc:
        print(f"gyrovert convert: {exc}", file=sys.stderr)
        return 1
    if args.mag == "off":
        log.imu.mag_gauss = None
    elif args.mag == "on" and log.imu.mag_gauss is None:
        print(f"gyrovert convert: {args.input}: --mag on, but the log has no magnetometer data", file=sys.stderr)
        return 1
    write_imu_csv(args.output, log.imu)
    print(f"gyrovert convert: {args.input} ({log.format}, {log.autopilot}): {log.counts.summary()}")
    for note in log.counts.notes:
        print(f"  note: {note}")
    print(f"  wrote {len(log.imu)} samples of {log.imu_source} to {args.output}")
    if args.reference_out:
        if log.reference is None:
            print(f"gyrovert convert: {args.input} has no reference attitude", file=sys.stderr)
            return 1
        order = np.argsort(log.reference.t_s, kind="stable")
        t, q = log.reference.t_s[order], log.reference.q[order]
        keep = np.ones(len(t), bool)
        keep[1:] = np.diff(t) > 0
        opener = __import__("gzip").open if args.reference_out.suffix == ".gz" else open
        with opener(args.reference_out, "wt", encoding="utf-8", newline="") as fh:
            fh.write("t,qw,qx,qy,qz\n")
            np.savetxt(fh, np.column_stack([t[keep], q[keep]]), fmt=["%.6f"] + ["%.9g"] * 4, delimiter=",")
        print(f"  wrote {int(keep.sum())} reference attitudes ({log.reference.source}) to {args.reference_out}")
    return 0
