"""Fly a scenario in JSBSim with a realistic IMU and score gyrovert and the reference estimators.

Writes DIR/imu.csv (t,gx,gy,gz,ax,ay,az,airspeed,vn,ve,vd: the replay CSV contract; airspeed and
GPS velocity are NaN between their samples), DIR/truth.csv (t,qw,qx,qy,qz,roll,pitch,yaw),
DIR/estimate.csv (gyrovert, aided when the estimator accepts aiding), DIR/report.json (the scores,
the IMU's drawn errors, the accelerometer-bias floor) and DIR/attitude.png.
The reference estimators VQF and x-io Fusion come with the bench extra (pip install 'gyrovert[bench]');
without them their columns say "n/a".
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from gyrovert.mavlink_bridge.cli.common import (
    EXIT_INPUT,
    check_outputs,
    existing_file,
    fail,
    hidden_alias,
    instance_or_legacy,
    positive_float,
)
from gyrovert.mavlink_bridge.cli.filter_options import add_filter_arguments, params_from_args
from gyrovert.mavlink_bridge.live.connection import link_kind

PROG = "gyrovert sim"
HELP = "fly a manoeuvre in JSBSim with a realistic IMU and score the estimators against the truth"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario name (see --list), or `suite` for the Monte-Carlo suite")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", help="directory to write the results to")
    p.add_argument("--list", action="store_true", help="list the scenarios, one a line, name first")
    p.add_argument("--aircraft", help="JSBSim aircraft (c172x or f16; default: the scenario's first)")
    p.add_argument("--imu-model", default="icm42688", metavar="PRESET",
                   help="IMU error preset: icm42688 (default), bmi088, adis16470, uncalibrated")
    p.add_argument("--rate-hz", type=positive_float, default=None, metavar="HZ",
                   help="IMU sample rate, Hz (default 400; suite --small: 100)")
    hidden_alias(p, "--rate", "rate_hz", type=positive_float)
    p.add_argument("--seed", type=int, default=1, help="seed of the IMU and GPS noise (default 1)")
    p.add_argument("--duration-s", type=positive_float, metavar="S",
                   help="simulated seconds (default: the scenario's)")
    hidden_alias(p, "--duration", "duration_s", type=positive_float)
    p.add_argument("--vibration", metavar="G,HZ",
                   help="add an engine vibration sinusoid: amplitude in g along body z, frequency in Hz")
    p.add_argument("--no-plot", action="store_true", help="skip attitude.png")
    p.add_argument("--mavlink", metavar="URL",
                   help="then stream the flight over MAVLink as a virtual flight controller to a running "
                        "`gyrovert bridge` (e.g. udpout:127.0.0.1:14550) and score the ATTITUDE that comes back")
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot",
                   help="with --mavlink: behave like ArduPilot (RAW_IMU) or PX4 (HIGHRES_IMU) (default ardupilot)")
    p.add_argument("--speedup", type=positive_float, default=1.0, metavar="X",
                   help="with --mavlink: play this many times real time (default 1)")
    p.add_argument("--log", type=existing_file, metavar="LOG",
                   help="instead of a scenario, re-stream a recorded log (.bin, .tlog, .ulg or the CSV contract) "
                        "with --mavlink, scored against the log's own attitude estimate")
    hidden_alias(p, "--from-log", "log", type=existing_file)
    p.add_argument("--imu", type=instance_or_legacy, default=0, metavar="N",
                   help="with --log: the IMU instance to play (default 0)")
    hidden_alias(p, "--log-imu", "imu", type=int)
    p.add_argument("--mag", choices=("auto", "on", "off"), default="auto",
                   help="simulate the magnetometer (sim/sensors/mag_model.py) and run the 9-axis column "
                        "gyrovert_9d; with --mavlink it is sent in the IMU messages (auto = on; off: none)")
    add_filter_arguments(p)
    from gyrovert.sim.cli.suite import add_suite_arguments

    add_suite_arguments(p)


def _list() -> int:
    from gyrovert.sim.flight.scenarios import SCENARIOS

    for s in SCENARIOS.values():
        print(f"{s.name:<11} {'/'.join(s.aircraft):<10} {s.default_duration_s:>5.0f} s  {s.description}")
    return 0


def _fmt(x) -> str:
    return "  n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:5.2f}"


def print_scores(report: dict, stream=None) -> None:
    stream = stream if stream is not None else sys.stdout
    print(f"{report['scenario']} on {report['aircraft']}, IMU {report['imu']} at {report['rate_hz']:g} Hz: "
          f"load factor {report['load_factor_min']:.2f}..{report['load_factor_max']:.2f} g, "
          f"accelerometer-bias floor atan(b_a/g) = {report['accel_bias_floor_deg']:.2f} deg", file=stream)
    print(f"  {'estimator':<15}{'tilt RMSE':>10}{'tilt max':>9}{'man RMSE':>9}{'man max':>8}"
          f"{'roll RMSE':>10}{'pitch RMSE':>11}{'recover':>9}   [deg, s]", file=stream)
    for name, s in report["scores"].items():
        rec = s["recovery_s"]
        print(f"  {name:<15}{_fmt(s['tilt_rmse_run_deg']):>10}{_fmt(s['tilt_max_run_deg']):>9}"
              f"{_fmt(s['tilt_rmse_manoeuvre_deg']):>9}{_fmt(s['tilt_max_manoeuvre_deg']):>8}"
              f"{_fmt(s['roll_rmse_run_deg']):>10}{_fmt(s['pitch_rmse_run_deg']):>11}"
              f"{'never' if rec is None else f'{rec:.1f}':>9}", file=stream)
    for name, why in report["unavailable"].items():
        print(f"  {name:<15}unavailable: {why}", file=stream)


def write_outputs(result, out: Path, plot: bool = True) -> dict:
    """The five files of a run; returns the report written to report.json."""
    from gyrovert.mavlink_bridge.files.csvio import write_estimate_csv, write_imu_csv, write_reference_csv
    from gyrovert.mavlink_bridge.files.jsonio import write_json
    from gyrovert.mavlink_bridge.samples import ImuTable

    out.mkdir(parents=True, exist_ok=True)
    imu = result.imu
    write_imu_csv(out / "imu.csv", ImuTable(t_s=imu.t_s, gyro_rad_s=imu.gyro_rad_s, accel_m_s2=imu.accel_m_s2,
                                            airspeed_m_s=result.aiding.airspeed_m_s,
                                            vel_ned_m_s=result.aiding.vel_ned_m_s))
    e = result.flight.euler_rad[imu.kept]
    write_reference_csv(out / "truth.csv", imu.t_s, result.q_true, euler_rad=e)
    write_estimate_csv(out / "estimate.csv", result.estimate)
    report = result.report()
    report["estimate_csv_is"] = "gyrovert_aided" if "gyrovert_aided" in result.scores else "gyrovert"
    write_json(out / "report.json", report, indent=1)
    if plot:
        from gyrovert.sim.bench.plot import plot_attitude

        plot_attitude(result, out / "attitude.png")
    return report


def run(args: argparse.Namespace) -> int:
    if args.list:
        return _list()
    if isinstance(args.imu, str):  # the old spelling of --imu-model
        print(f"gyrovert sim: note: --imu {args.imu} is spelt --imu-model {args.imu} now", file=sys.stderr)
        args.imu_model, args.imu = args.imu, 0
    try:
        if args.mavlink:
            link_kind(args.mavlink)
        check_outputs([(args.output, "-o", True)])
    except ValueError as exc:
        return fail(PROG, str(exc))
    if args.log is not None:
        return _from_log(args)
    if args.scenario == "suite":
        from gyrovert.sim.cli.suite import run_suite

        return run_suite(args)
    if not args.scenario or not (args.output or args.mavlink):
        return fail(PROG, "give a SCENARIO and -o DIR and/or --mavlink URL (or --list)")
    try:
        params = params_from_args(args)
        overrides = {}
        if args.vibration:
            g_amp, hz = (float(x) for x in args.vibration.split(","))
            overrides = {"vibration_m_s2": g_amp * 9.80665, "vibration_hz": hz}
    except ValueError as exc:
        print(f"gyrovert sim: bad option: {exc}", file=sys.stderr)
        return 2

    from gyrovert.mavlink_bridge.cli.progress import ProgressBar
    from gyrovert.sim.bench.run import run_bench
    from gyrovert.sim.flight.jsbsim_adapter import TrimError

    bar = ProgressBar(f"gyrovert sim {args.scenario}", unit=" s simulated")
    try:
        from gyrovert.sim.bench.run import ESTIMATORS

        estimators = tuple(e for e in ESTIMATORS if e != "gyrovert_9d" or args.mag != "off")
        result = run_bench(args.scenario, aircraft=args.aircraft, imu_preset=args.imu_model,
                           rate_hz=args.rate_hz if args.rate_hz is not None else 400.0,
                           seed=args.seed, duration_s=args.duration_s, params=params, imu_overrides=overrides,
                           progress=bar, estimators=estimators)
    except (ValueError, TrimError) as exc:
        bar.finish()
        print(f"gyrovert sim: {exc}", file=sys.stderr)
        return 2
    bar.finish("flown and scored")
    if args.output:
        report = write_outputs(result, args.output, plot=not args.no_plot)
        print_scores(report)
        print(f"  wrote {args.output}/imu.csv, truth.csv, estimate.csv, report.json"
              f"{'' if args.no_plot else ', attitude.png'}")
    if args.mavlink:
        from gyrovert.sim.cli.vfc import fly_source
        from gyrovert.sim.vfc.virtual_fc import source_from_bench

        return fly_source(source_from_bench(result), ["--mavlink", args.mavlink, "--autopilot", args.autopilot,
                                                      "--speedup", str(args.speedup), *_filter_argv(args)])
    return 0


def _from_log(args: argparse.Namespace) -> int:
    """``gyrovert sim --log LOG --mavlink URL``: a recorded flight played by the virtual flight controller."""
    if not args.mavlink or args.scenario or args.output:
        return fail(PROG, "--log LOG needs --mavlink URL, and no SCENARIO or -o")
    from gyrovert.sim.cli.vfc import fly_source
    from gyrovert.sim.vfc.virtual_fc import source_from_log

    try:
        source = source_from_log(args.log, args.imu)
    except (ValueError, OSError) as exc:
        return fail(PROG, f"{args.log}: {exc}", EXIT_INPUT)
    return fly_source(source, ["--mavlink", args.mavlink, "--autopilot", args.autopilot, "--speedup",
                               str(args.speedup), *_filter_argv(args)])


def _filter_argv(args: argparse.Namespace) -> list[str]:
    from gyrovert.sim.cli.vfc import _filter_flags

    return _filter_flags(args)
