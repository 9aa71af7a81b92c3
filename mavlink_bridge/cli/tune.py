"""Measure an IMU's noise on a static record and pick the filter's time constant (eqs. 5-7).

The record (a flight log gyrovert reads: ArduPilot .bin, MAVLink .tlog, PX4 .ulg, or the CSV
contract t,gx,gy,gz,ax,ay,az) must hold a still segment: the sensor resting,
motors off. It is found automatically (the longest run of 1-s windows whose spread stays within
twice the quietest ones') unless --start/--end give it. Each gyro and accelerometer axis gets an
overlapping Allan deviation, read by the IEEE Std 952 slopes: angle / velocity random walk (the
-1/2 line at tau = 1 s), bias instability (the flat minimum / 0.664) and rate random walk (the
+1/2 line at tau = 3 s), with their 68 % intervals. From ARW and VRW: tau* = V / (g N) (eq. 7),
the tilt error left at tau* (eq. 6) and what the bias instability adds, tau* B (eq. 5).

A CSV in other units or axes takes the same options as replay (--gyro-unit, --accel-unit, --time-unit,
--frame, --accel-sign); a wrong unit found in the data is an error naming the option.

ARW and VRW need a minute or two of rest; bias instability needs the curve's floor, typically
an hour or more for a MEMS gyro: a quantity the record is too short for is reported as an upper
bound, with a warning saying so.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..analysis.noise import analyse, config_text
from ..files.jsonio import dumps
from .common import (
    EXIT_INPUT,
    UsageError,
    add_log_selection,
    check_outputs,
    existing_file,
    fail,
    hidden_alias,
    positive_float,
)
from .progress import ProgressBar

PROG = "gyrovert tune"
HELP = "measure IMU noise (Allan deviation) on a still record and recommend tau"

_LONG_RECORD_SAMPLES = 200_000
"""Segments at least this long show a progress bar (when stderr is a terminal)."""

def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=existing_file, metavar="LOG",
                   help="flight log (.bin, .tlog, .ulg) or IMU samples in the CSV contract (.csv, .csv.gz)")
    add_log_selection(p)
    p.add_argument("--start", type=float, metavar="T", help="start of the still segment, s (record time)")
    p.add_argument("--end", type=float, metavar="T", help="end of the still segment, s (record time)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--write-config", type=Path, metavar="FILE",
                   help="write a TOML [filter] table for `gyrovert replay --config FILE`")
    p.add_argument("--plot", type=Path, metavar="PNG", help="write the Allan-deviation plot (log-log, fitted slopes)")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar on stderr")
    bar.add_argument("--no-progress", dest="progress", action="store_false",
                     help=f"never show it (default: on for segments of {_LONG_RECORD_SAMPLES} samples or more, "
                          "when stderr is a terminal)")
    p.add_argument("--gravity-m-s2", dest="gravity", type=positive_float, default=None, metavar="G",
                   help="local gravity in m/s^2 for eqs. (6), (7) (default 9.80665)")
    hidden_alias(p, "--gravity", "gravity", type=positive_float)
    from ..files.units import add_unit_arguments

    add_unit_arguments(p)


def _fmt_term(term, digits: int = 3) -> str:
    if not math.isfinite(term.value):
        return "n/a"
    if term.upper_bound:
        return f"<{term.value:.{digits}g}"
    return f"{term.value:.{digits}g}"


def _print_table(result: dict, noise) -> None:
    seg = result["segment"]
    how = "auto-detected" if seg["auto_detected"] else "--start/--end"
    print(f"gyrovert tune: {result['input']}: still segment {seg['start_s']:.2f}..{seg['end_s']:.2f} s "
          f"({seg['duration_s']:.1f} s of {result['record_s']:.1f} s, {seg['samples']} samples at "
          f"{result['sample_rate_hz']:.4g} Hz, {how})")
    pct = round(100 * result["confidence"])
    print(f"  {'quantity':<30}{'x':>12}{'y':>12}{'z':>12}  unit   ({pct} % interval of x; < = upper bound)")
    rows = [
        ("gyro ARW (N)", "gyro", "white", "rad/sqrt(s)"),
        ("gyro bias instability (B)", "gyro", "bias_instability", "rad/s"),
        ("gyro rate random walk (K)", "gyro", "random_walk", "rad/s/sqrt(s)"),
        ("accel VRW", "accel", "white", "m/s/sqrt(s)"),
        ("accel bias instability", "accel", "bias_instability", "m/s^2"),
        ("accel random walk", "accel", "random_walk", "m/s^2/sqrt(s)"),
    ]
    for label, sensor, term, unit in rows:
        axes = getattr(noise, sensor)
        cells = "".join(f"{_fmt_term(getattr(a, term)):>12}" for a in axes)
        x = getattr(axes[0], term)
        ci = f"[{x.ci_low:.3g}, {x.ci_high:.3g}]" if math.isfinite(x.ci_low) else ""
        print(f"  {label:<30}{cells}  {unit} {ci}")
    arw_h = result["gyro_arw_deg_sqrt_h"]
    vrw_ug = result["accel_vrw_ug_sqrt_hz"]
    bi_h = result["gyro_bias_instability_deg_h"]
    print(f"  {'  in datasheet units':<30}" + "".join(f"{v:>12.3g}" for v in arw_h) + "  deg/sqrt(h)")
    print(f"  {'':<30}" + "".join(f"{v:>12.3g}" for v in bi_h) + "  deg/h (bias instability)")
    print(f"  {'':<30}" + "".join(f"{v:>12.3g}" for v in vrw_ug) + "  ug/sqrt(Hz)")
    print(f"  {'mean gyro (turn-on bias)':<30}" + "".join(f"{v:>12.3g}" for v in result["gyro_bias_rad_s"])
          + "  rad/s")
    print(f"  tau* = {result['tau_s']:.3g} s (eq. 7; roll {result['roll_tau_s']:.3g} s, pitch "
          f"{result['pitch_tau_s']:.3g} s)")
    print(f"  predicted tilt error at tau*: {result['sigma_tilt_deg']:.3g} deg RMS (eq. 6, white noise)")
    bi = result["bias_instability_tilt_error_rad"]
    if bi is not None and math.isfinite(bi):
        bound = "at most " if any(result["gyro_bias_instability_upper_bound"][:2]) else ""
        print(f"  bias instability adds {bound}tau* B = {math.degrees(bi):.3g} deg (eq. 5)")
    print(f"  the turn-on bias, if not removed, adds tau* |b| = "
          f"{math.degrees(result['constant_bias_tilt_error_rad']):.3g} deg (eq. 5)")
    if result.get("config"):
        print(f"  wrote {result['config']} (gyrovert replay --config {result['config']})")
    if result.get("plot"):
        print(f"  wrote {result['plot']}")
    for w in result["warnings"]:
        print(f"  warning: {w}")


def run(args: argparse.Namespace) -> int:
    from gyrovert.estimator import STANDARD_GRAVITY_M_S2, FilterParams
    from gyrovert.mavlink_bridge.logs import LogFormatError, read_log

    gravity = STANDARD_GRAVITY_M_S2 if args.gravity is None else args.gravity
    if args.start is not None and args.end is not None and args.end <= args.start:  # before reading the data
        return fail(PROG, f"--end ({args.end}) must be after --start ({args.start})")
    try:
        check_outputs([(args.write_config, "--write-config", False), (args.plot, "--plot", False)])
    except UsageError as exc:
        return fail(PROG, str(exc))
    try:
        log = read_log(args.input, imu=args.imu, boot=args.boot)
    except LogFormatError as exc:
        return fail(PROG, str(exc), EXIT_INPUT)
    from ..files.units import InputUnitsError, checked_table

    try:
        table, unit_warnings, _ = checked_table(log.imu, log.format, args, args.input, gravity_m_s2=gravity,
                                                max_gap_s=FilterParams().max_gap_s)
    except InputUnitsError as exc:
        return fail(PROG, f"error: {exc}", EXIT_INPUT)
    if len(table) < 64:
        print(f"gyrovert tune: {args.input}: {len(table)} usable IMU samples, 64 or more needed "
              f"({log.counts.summary()})", file=sys.stderr)
        return 1
    show = args.progress
    if show is None:
        show = len(table) >= _LONG_RECORD_SAMPLES and sys.stderr.isatty()
    try:
        found = analyse(table, args.start, args.end, gravity,
                         progress=ProgressBar("Allan deviation, 6 axes", unit=None).fraction if show else None)
    except ValueError as exc:
        print(f"gyrovert tune: {args.input}: {exc}", file=sys.stderr)
        return 1
    result, noise = found.summary, found.noise
    result["input"] = str(args.input)
    result["format"] = log.format
    result["imu_source"] = log.imu_source
    if log.counts.skipped:
        result["warnings"].insert(0, f"input: {log.counts.summary()}")
    result["warnings"][:0] = [f"input: {w}" for w in unit_warnings]
    if args.write_config:
        args.write_config.write_text(config_text(result, str(args.input)), encoding="utf-8")
        result["config"] = str(args.write_config)
    if args.plot:
        from gyrovert.mavlink_bridge.analysis.allan_plot import write_allan_plot

        seg = result["segment"]
        write_allan_plot(args.plot, noise, f"{args.input}: {seg['start_s']:.1f}..{seg['end_s']:.1f} s, "
                                           f"tau* = {result['tau_s']:.3g} s")
        result["plot"] = str(args.plot)
    if not args.json:
        _print_table(result, noise)
        return 0
    print(dumps(result))
    for w in result["warnings"]:  # the JSON holds them too; a script's user should still see them
        print(f"gyrovert tune: warning: {w}", file=sys.stderr)
    return 0
