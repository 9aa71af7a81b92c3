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

_WHITE_TARGET_HALF_WIDTH = 0.10
"""An ARW / VRW interval wider than +-10 % draws a "record too short" warning."""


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
    from .input_units import add_unit_arguments

    add_unit_arguments(p)


def _term_json(term) -> dict:
    return {"value": term.value, "ci": [term.ci_low, term.ci_high], "tau_s": term.tau_s,
            "upper_bound": term.upper_bound, "note": term.note}


def analyse(table, start_s: float | None, end_s: float | None, gravity_m_s2: float,
            progress=None) -> dict:
    """Select the still segment, run the Allan analysis and the tuning; returns the result dict
    (the ``--json`` object) plus the ``ImuNoise`` under key ``"_noise"``."""
    import numpy as np

    from estimator import stillness, tuning
    from estimator.imu_noise import identify_imu_noise, tilt_tuning

    t, gyro, accel = table.t_s, table.gyro_rad_s, table.accel_m_s2
    warnings: list[str] = []
    auto = start_s is None and end_s is None
    floors = None
    try:
        whole = stillness.window_stats(t, gyro, accel)
        floors = (whole.gyro_floor, whole.accel_floor)
    except ValueError:
        whole = None
    if auto:
        seg = stillness.longest_still_segment(t, gyro, accel) if whole is not None else None
        if seg is None:
            raise ValueError("no still segment found (no three consecutive quiet 1-s windows): record the sensor "
                             "at rest, or give the segment with --start/--end")
        lo, hi = seg.start_index, seg.end_index
    else:
        t_lo = -math.inf if start_s is None else start_s
        t_hi = math.inf if end_s is None else end_s
        if t_hi <= t_lo:
            raise ValueError(f"--end ({end_s}) must be after --start ({start_s})")
        idx = np.flatnonzero((t >= t_lo) & (t <= t_hi))
        if len(idx) == 0:
            raise ValueError(f"no sample between --start {start_s} and --end {end_s} "
                             f"(the record spans {t[0]:.3f}..{t[-1]:.3f} s)")
        lo, hi = int(idx[0]), int(idx[-1]) + 1
    n = hi - lo
    if n < 64:
        raise ValueError(f"the segment holds {n} samples; an Allan analysis needs 64 or more (a few seconds)")
    ts, gs, acs = t[lo:hi], gyro[lo:hi], accel[lo:hi]
    dt = np.diff(ts)
    period = float((ts[-1] - ts[0]) / (n - 1))
    if dt.max() > 2.0 * float(np.median(dt)):
        k = int(np.argmax(dt))
        warnings.append(f"timestamps: a gap of {dt[k]:.3g} s at t = {ts[k]:.3f} s inside the segment; the Allan "
                        "deviation assumes uniform sampling (choose a segment without gaps)")
    jitter = float(np.std(dt) / period)
    if jitter > 0.05:
        warnings.append(f"timestamps jitter by {100 * jitter:.0f} % of the period; treated as uniform at "
                        f"the mean period {period * 1e3:.3g} ms")

    # Not static?
    if not auto and n >= 40 and floors is not None:
        try:
            frac = stillness.quiet_fraction(ts, gs, acs, floor=floors)
            seg_stats = stillness.window_stats(ts, gs, acs)
            # the segment's RMS spread against the still floor: a few seconds of motion in a still minute
            # already make the Allan deviation measure the motion (its variance swamps the noise's)
            excess = max(float(np.sqrt(np.mean(seg_stats.gyro_spread ** 2))) / max(floors[0], 1e-12),
                         float(np.sqrt(np.mean(seg_stats.accel_spread ** 2))) / max(floors[1], 1e-12))
        except ValueError:
            frac, excess = 1.0, 1.0
        if frac < 0.9 or excess > 2.0:
            warnings.append(f"not static: {100 * (1 - frac):.0f} % of the segment's 1-s windows move (gyro or "
                            "accelerometer spread above twice the record's quietest), and its RMS spread is "
                            f"{excess:.3g} times the still floor; the Allan deviation then measures the motion, not "
                            "the noise (leave --start/--end out to use the longest still segment)")
    norm = float(np.linalg.norm(acs.mean(axis=0)))
    if abs(norm - gravity_m_s2) > 0.05 * gravity_m_s2:
        warnings.append(f"not static: the mean specific force is {norm:.3f} m/s^2, not g = {gravity_m_s2:.4g} "
                        "(accelerating, or an accelerometer scale error above 5 %)")
    clipped = stillness.clipped_samples(acs, gravity_m_s2=gravity_m_s2)
    if clipped.any():
        axes = ", ".join(f"{a}: {c}" for a, c in zip("xyz", clipped, strict=True) if c)
        warnings.append(f"accelerometer clipping: samples at the range limit ({axes}); the VRW and the tilt "
                        "are biased, cut the segment to exclude them")

    noise = identify_imu_noise(gs, acs, period, progress=progress)
    tune = tilt_tuning(noise, gravity_m_s2)

    # Too short (or not right) for each quantity: one warning per sensor and term.
    duration = n * period
    for sensor, label in (("gyro", "gyro"), ("accel", "accelerometer")):
        axes = getattr(noise, sensor)
        white_name = "ARW" if sensor == "gyro" else "VRW"
        bad = [a for a in axes if a.white.upper_bound]
        if bad:
            warnings.append(f"{label} {white_name}: {bad[0].white.note}")
        else:
            half = max(max(a.white.ci_high / a.white.value - 1, 1 - a.white.ci_low / a.white.value) for a in axes)
            if half > _WHITE_TARGET_HALF_WIDTH:
                need = duration * (half / _WHITE_TARGET_HALF_WIDTH) ** 2
                warnings.append(f"record too short for the {label} {white_name}: {duration:.0f} s still gives "
                                f"+-{100 * half:.0f} %; about {need:.0f} s would give +-10 %")
        for term, name in (("bias_instability", "bias instability"), ("random_walk", "random walk")):
            bounds = [a for a in axes if getattr(a, term).upper_bound]
            if bounds:
                which = ", ".join(ax for ax, a in zip("xyz", axes, strict=True) if getattr(a, term).upper_bound)
                warnings.append(f"record too short for the {label} {name} ({which}): "
                                f"{getattr(bounds[0], term).note}")

    def per_axis(sensor: str, term: str) -> list[float]:
        return [float(v) for v in noise.figures(sensor, term)]

    detail = {s: {a: {t: _term_json(getattr(ax, t)) for t in ("white", "bias_instability", "random_walk")}
                  for a, ax in zip("xyz", getattr(noise, s), strict=True)} for s in ("gyro", "accel")}
    result = {
        "input": None,
        "samples": int(len(t)),
        "record_s": float(t[-1] - t[0]),
        "segment": {"start_s": float(ts[0]), "end_s": float(ts[-1]), "duration_s": duration, "samples": n,
                    "auto_detected": auto},
        "sample_rate_hz": 1.0 / period,
        "confidence": noise.gyro[0].curve.confidence,
        "gyro_arw_rad_sqrt_s": per_axis("gyro", "white"),
        "gyro_arw_deg_sqrt_h": [tuning.arw_to_deg_per_sqrt_h(v) for v in per_axis("gyro", "white")],
        "accel_vrw_m_s_sqrt_s": per_axis("accel", "white"),
        "accel_vrw_ug_sqrt_hz": [tuning.vrw_to_ug_per_sqrt_hz(v, gravity_m_s2) for v in per_axis("accel", "white")],
        "gyro_bias_instability_rad_s": per_axis("gyro", "bias_instability"),
        "gyro_bias_instability_deg_h": [math.degrees(v) * 3600 for v in per_axis("gyro", "bias_instability")],
        "gyro_bias_instability_upper_bound": [a.bias_instability.upper_bound for a in noise.gyro],
        "gyro_rrw_rad_s_sqrt_s": per_axis("gyro", "random_walk"),
        "gyro_rrw_upper_bound": [a.random_walk.upper_bound for a in noise.gyro],
        "accel_bias_instability_m_s2": per_axis("accel", "bias_instability"),
        "accel_bias_instability_upper_bound": [a.bias_instability.upper_bound for a in noise.accel],
        "accel_rw_m_s2_sqrt_s": per_axis("accel", "random_walk"),
        "gyro_bias_rad_s": list(tune.gyro_bias_rad_s),
        "tau_s": tune.tau_s,
        "roll_tau_s": tune.roll_tau_s,
        "pitch_tau_s": tune.pitch_tau_s,
        "sigma_tilt_rad": tune.sigma_tilt_rad,
        "sigma_tilt_deg": math.degrees(tune.sigma_tilt_rad),
        "bias_instability_tilt_error_rad": tune.bias_instability_tilt_error_rad,
        "constant_bias_tilt_error_rad": tune.constant_bias_tilt_error_rad,
        "tilt_arw_rad_sqrt_s": tune.gyro_arw_rad_sqrt_s,
        "tilt_vrw_m_s_sqrt_s": tune.accel_vrw_m_s_sqrt_s,
        "warnings": warnings,
        "detail": detail,
        "_noise": noise,
    }
    return result


def config_text(result: dict, source: str) -> str:
    """The TOML ``[filter]`` table (FilterParams field names) for ``--config``: what helps the filter that reads it.

    Active: the turn-on gyro bias, which the gated filter starts from and refines (at rest within seconds, in
    motion over minutes), so that a log that starts moving is not flown with the bias unknown. The noise
    figures are written commented out: the gated filter would raise its adaptive tau's lower bound to eq. (7)'s
    tau*, the white-noise optimum at rest, and forbid the shorter tau that motion needs (measured worse on
    BROAD trials 01, 04, 21 and the PX4 sample, benchmarks/tune_config.py); the plain filter uses them as tau.
    """
    seg = result["segment"]
    b = result["gyro_bias_rad_s"]
    return (
        f"# written by gyrovert tune from {source}, still segment {seg['start_s']:.3f}..{seg['end_s']:.3f} s "
        f"({seg['duration_s']:.1f} s)\n"
        "[filter]\n"
        "# The gyro's turn-on bias (rad/s, body FRD), the mean of the still segment. The gated filter starts from\n"
        "# it and keeps refining it (at rest within seconds), so on another power-up it costs little.\n"
        f"initial_gyro_bias_rad_s = [{b[0]:.6g}, {b[1]:.6g}, {b[2]:.6g}]\n"
        "# The measured noise (RMS of the x and y axes): tau* = V_VRW / (g N_ARW) (eq. 7) = "
        f"{result['tau_s']:.4g} s, leaving {result['sigma_tilt_deg']:.3g} deg\n"
        "# RMS of tilt at rest (eq. 6). For the plain filter (plain = true) they set tau = tau*. Left out for the\n"
        "# gated filter: it would take tau* as the lower bound of its adaptive tau, the optimum at rest, and\n"
        "# lose the shorter tau that motion needs.\n"
        f"# gyro_arw_rad_sqrt_s = {result['tilt_arw_rad_sqrt_s']:.6g}\n"
        f"# accel_vrw_m_s_sqrt_s = {result['tilt_vrw_m_s_sqrt_s']:.6g}\n"
        "# plain = true\n"
    )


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
    from estimator import STANDARD_GRAVITY_M_S2, FilterParams
    from mavlink_bridge.logs import LogFormatError, read_log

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
    from .input_units import InputUnitsError, checked_table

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
        result = analyse(table, args.start, args.end, gravity,
                         progress=ProgressBar("Allan deviation, 6 axes", unit=None).fraction if show else None)
    except ValueError as exc:
        print(f"gyrovert tune: {args.input}: {exc}", file=sys.stderr)
        return 1
    noise = result.pop("_noise")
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
        from mavlink_bridge.analysis.allan_plot import write_allan_plot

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
