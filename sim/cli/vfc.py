"""Fly a virtual flight controller over MAVLink and score the attitude that comes back.

    gyrovert vfc --mavlink udpout:127.0.0.1:14551            # to a running `gyrovert bridge`
    gyrovert vfc --run-bridge --synthetic turns --speedup 4  # starts the bridge too (make demo)

The flight is a built-in synthetic manoeuvre (--synthetic turns|wobble, exact truth, seeded noise),
the CSV contract (--imu imu.csv --truth truth.csv, as `gyrovert sim` writes them), or a recorded
autopilot log (--log FILE; scored against the log's own attitude estimate). The virtual
autopilot behaves like ArduPilot (RAW_IMU in milli-units; SET_MESSAGE_INTERVAL denied above
0.8 x --loop-rate-hz) or PX4 (HIGHRES_IMU). Faults for testing: --loss, --duplicate, --reorder,
--garbage, --bad-crc (probabilities inside --fault-window), --reboot-at, --outage.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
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
    probability,
)
from gyrovert.mavlink_bridge.cli.filter_options import add_filter_arguments, params_from_args
from gyrovert.mavlink_bridge.live.connection import link_kind

PROG = "gyrovert vfc"
HELP = "virtual flight controller: stream a flight over MAVLink, score gyrovert's ATTITUDE"


RUN_BRIDGE_WAIT_S = 600.0
"""How long ``--run-bridge`` waits for the bridge it started, by default (s): its first run compiles the kernel
(2-2.5 min on this project's idle 2-core machine, more when it is loaded: a 120-s wait failed a fresh clone's
``make demo``); the wait ends at once if the bridge exits."""
WAIT_NOTE_S = 30.0
"""How often the wait says it is still waiting (s)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("flight")
    src.add_argument("--synthetic", choices=("turns", "wobble"), default=None,
                     help="built-in flight: 'turns' (a plane's S-turns and a steady turn) or 'wobble' "
                          "(a hovering multirotor rocking); the default when --imu is not given is turns")
    src.add_argument("--duration-s", type=positive_float, default=40.0, metavar="S",
                     help="synthetic flight length, s (default 40)")
    src.add_argument("--rate-hz", type=positive_float, default=200.0, metavar="HZ",
                     help="synthetic IMU sample rate, Hz (default 200)")
    src.add_argument("--seed", type=int, default=0, help="noise and fault random seed (default 0)")
    src.add_argument("--imu-csv", type=existing_file, metavar="IMU.csv",
                     help="IMU samples in the CSV contract to play instead (with --truth)")
    src.add_argument("--truth", type=existing_file, metavar="TRUTH.csv",
                     help="true attitude t,qw,qx,qy,qz for --imu-csv")
    src.add_argument("--log", type=existing_file, metavar="LOG",
                     help="a recorded autopilot log to play (ArduPilot .bin, .tlog, PX4 .ulg), "
                          "scored against the log's own attitude estimate")
    src.add_argument("--imu", type=instance_or_legacy, default=0, metavar="N",
                     help="with --log: the IMU instance to play (default 0)")
    hidden_alias(src, "--log-imu", "imu", type=int)
    fc = p.add_argument_group("virtual flight controller")
    fc.add_argument("--mavlink", metavar="URL", help="where to stream, e.g. udpout:127.0.0.1:14551")
    fc.add_argument("--baud", type=int, default=115200,
                    help="serial baud rate when --mavlink is a serial device (default 115200)")
    fc.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot",
                    help="which autopilot to behave as: its HEARTBEAT, IMU message and stream answers")
    fc.add_argument("--sysid", type=int, default=1, help="MAVLink system id of the virtual autopilot (default 1)")
    fc.add_argument("--accept-unknown-streams", action="store_true",
                    help="acknowledge requests for messages it does not stream as accepted (and not send them)")
    fc.add_argument("--speedup", type=positive_float, default=1.0, metavar="X",
                    help="play the flight this many times faster than real time (default 1)")
    fc.add_argument("--loop-rate-hz", type=positive_float, default=400.0, metavar="HZ",
                    help="scheduler loop rate; ArduPilot denies stream rates above 0.8 x this (default 400)")
    fc.add_argument("--unix-time", action="store_true", help="stamp the IMU with Unix time instead of boot time")
    fc.add_argument("--forward", metavar="URL", help="also send everything (ours and gyrovert's) here, as an "
                                                     "autopilot routes a companion's messages to a ground station")
    fc.add_argument("--signing-key-file", type=Path, help="sign outgoing messages with this key / passphrase")
    fc.add_argument("--require-signing", action="store_true", help="ignore unsigned input")
    fl = p.add_argument_group("faults (flight time)")
    for name in ("loss", "duplicate", "reorder", "garbage", "bad_crc"):
        fl.add_argument(f"--{name.replace('_', '-')}", type=probability, default=0.0, metavar="P",
                        help=f"probability per datagram of {name.replace('_', ' ')} (default 0)")
    fl.add_argument("--fault-window", type=float, nargs=2, metavar=("START", "END"), default=(0.0, math.inf))
    fl.add_argument("--reboot-at", type=float, metavar="T", help="autopilot reboot at flight time T")
    fl.add_argument("--outage", type=float, nargs=2, metavar=("START", "END"), help="link outage")
    out = p.add_argument_group("output")
    out.add_argument("--run-bridge", action="store_true",
                     help="start `gyrovert bridge` on a free 127.0.0.1 port for this flight and stop it after")
    out.add_argument("--wait-bridge-s", type=float, default=None, metavar="S",
                     help="before flying, send heartbeats until the bridge's heartbeat comes back, for up to S "
                          f"seconds (default: {RUN_BRIDGE_WAIT_S:g} with --run-bridge, for as long as the started "
                          "bridge runs: its first run compiles the kernel, minutes on a 2-core machine; "
                          "else 0, fly at once)")
    out.add_argument("--bridge-arg", action="append", default=[], metavar="ARG",
                     help="extra argument for the started bridge (repeatable), e.g. --bridge-arg=--imu-rate-hz=100")
    out.add_argument("--score-after", type=float, default=None, metavar="T", help="score only after flight time T")
    out.add_argument("--report-json", type=Path, metavar="FILE", help="write the score and counts as JSON")
    out.add_argument("--attitude-log", type=Path, metavar="FILE",
                     help="write every matched ATTITUDE_QUATERNION as CSV")
    out.add_argument("--quiet", action="store_true")
    add_filter_arguments(p)


def _filter_flags(args: argparse.Namespace) -> list[str]:
    from gyrovert.estimator import FilterParams

    flags = ["--config", str(args.config)] if args.config else []
    for f in dataclasses.fields(FilterParams):
        v = getattr(args, f"param_{f.name}")
        if v is not None:
            flags += [f"--{f.name.replace('_', '-')}", *(str(x) for x in (v if isinstance(v, list) else [v]))]
    return flags


def run(args: argparse.Namespace) -> int:
    from gyrovert.sim.vfc.virtual_fc import source_from_csv, source_from_log, synthetic_source

    try:
        if isinstance(args.imu, str):  # the old spelling of --imu-csv
            args.imu_csv, args.imu = existing_file(args.imu), 0
        if args.log:
            source = source_from_log(args.log, args.imu)
        elif args.imu_csv:
            if not args.truth:
                raise ValueError("--imu-csv needs --truth (the true attitude to score against)")
            source = source_from_csv(args.imu_csv, args.truth)
        else:
            source = synthetic_source(args.synthetic or "turns", args.duration_s, args.rate_hz, seed=args.seed)
    except (ValueError, OSError, argparse.ArgumentTypeError) as exc:
        return fail(PROG, str(exc))
    return fly(source, args)


def fly_source(source, argv: list[str]) -> int:
    """Fly ``source`` (a :class:`gyrovert.sim.vfc.virtual_fc.SampleSource`) with ``gyrovert vfc`` options given as
    ``argv`` (``gyrovert sim SCENARIO --mavlink URL`` comes through here)."""
    p = argparse.ArgumentParser(prog="gyrovert vfc")
    add_arguments(p)
    return fly(source, p.parse_args(argv))


def fly(source, args: argparse.Namespace) -> int:
    """Stream ``source`` as a flight controller, score what comes back, print the table."""
    import os
    import signal
    import subprocess
    import tempfile

    import numpy as np

    from gyrovert.mavlink_bridge.live.signing import SigningPolicy, load_key_file
    from gyrovert.sim.vfc.virtual_fc import Faults, VirtualFlightController, format_score, score

    say = (lambda text: None) if args.quiet else (lambda text: print(f"vfc: {text}", file=sys.stderr))
    try:
        params = params_from_args(args)
        faults = Faults(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder, garbage=args.garbage,
                        bad_crc=args.bad_crc, window_s=tuple(args.fault_window), reboot_at_s=args.reboot_at,
                        outage_s=tuple(args.outage) if args.outage else None)
        key = load_key_file(args.signing_key_file) if args.signing_key_file else None
        policy = SigningPolicy(key=key, require=args.require_signing)
        if not args.mavlink and not args.run_bridge:
            raise ValueError("give --mavlink URL (a bridge listening there) or --run-bridge")
        for url in (args.mavlink, args.forward):
            if url:
                link_kind(url)
        check_outputs([(args.report_json, "--report-json", False), (args.attitude_log, "--attitude-log", False)])
    except (ValueError, OSError) as exc:
        return fail(PROG, str(exc))

    bridge = None
    url = args.mavlink
    stats_path = None
    if args.run_bridge:
        from gyrovert.mavlink_bridge.live.connection import free_udp_port

        port = free_udp_port()
        url = f"udpout:127.0.0.1:{port}"
        stats_path = Path(tempfile.mkdtemp(prefix="gyrovert-vfc-")) / "bridge-stats.json"
        # no --autopilot: the bridge takes the profile from the virtual autopilot's heartbeat, as from a real one
        import importlib.util

        # the compiled kernel when installed (the demo plays the flight 8x faster than real time); a
        # --bridge-arg=--kernel=... given by the user comes later and wins
        kernel = ["--kernel", "numba"] if importlib.util.find_spec("numba") is not None else []
        cmd = [sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "bridge", "--connect", f"udpin:127.0.0.1:{port}",
               "--stats-file", str(stats_path), "--status-interval-s", "5", *kernel,
               *_filter_flags(args), *args.bridge_arg]
        if args.signing_key_file:
            cmd += ["--signing-key-file", str(args.signing_key_file)]
        say(f"starting the bridge: gyrovert bridge --connect udpin:127.0.0.1:{port} ...")
        bridge = subprocess.Popen(cmd, stderr=None if not args.quiet else subprocess.DEVNULL,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"})
    wait_s = args.wait_bridge_s if args.wait_bridge_s is not None else (RUN_BRIDGE_WAIT_S if args.run_bridge else 0.0)
    try:
        fc = VirtualFlightController(source, url, autopilot=args.autopilot, speedup=args.speedup,
                                     loop_rate_hz=args.loop_rate_hz, faults=faults, signing=policy,
                                     unix_time=args.unix_time, forward_url=args.forward, seed=args.seed, log=say,
                                     sysid=args.sysid, baud=args.baud,
                                     accept_unknown_streams=args.accept_unknown_streams)
        if wait_s > 0:
            say(f"waiting up to {wait_s:g} s for the bridge's heartbeat (it sends none before it is ready)")
            if not _wait_for_bridge(fc, wait_s, bridge, say):
                why = ("the bridge exited" if bridge is not None and bridge.poll() is not None else
                       f"no heartbeat from component 191 in {wait_s:g} s")
                print(f"gyrovert vfc: {why}; not flying (is the bridge running and listening at {url}? "
                      "do the signing keys match?)", file=sys.stderr)
                return 1
        say(f"flying {source.name}: {len(source)} samples, {source.t_s[-1] - source.t_s[0]:.1f} s at "
            f"{source.rate_hz:.0f} Hz, {args.autopilot}, speedup {args.speedup:g}, to {url}")
        report = fc.run()
    finally:
        if bridge is not None:
            bridge.send_signal(signal.SIGINT)
            try:
                bridge.wait(10)
            except subprocess.TimeoutExpired:
                bridge.kill()
    sc = score(report, source, params, after_s=args.score_after)
    sc["requests"] = report.requests
    sc["counts"] = report.counts
    sc["sources_seen"] = report.sources_seen
    if stats_path is not None and stats_path.exists():
        sc["bridge"] = json.loads(stats_path.read_text())
    if args.report_json:
        from gyrovert.mavlink_bridge.files.jsonio import write_json

        write_json(args.report_json, sc)
    if args.attitude_log:
        from gyrovert.estimator import metrics

        err = np.degrees(metrics.inclination_error_rad(report.att_q, source.q_true[report.att_idx]))
        data = np.column_stack([source.t_s[report.att_idx], report.att_q, err, report.att_latency_s * 1e3])
        np.savetxt(args.attitude_log, data, delimiter=",", fmt="%.9g",
                   header="t,qw,qx,qy,qz,inclination_error_deg,latency_ms", comments="")
    asked = ", ".join(f"{n} {r:g} Hz {res}" for n, r, res in report.requests) or "none"
    print(f"stream requests: {asked}; IMU sent {sc['imu_sent']} at {report.imu_rate_hz:g} Hz")
    print(format_score(sc, f"Inclination error against {source.truth_name}, {source.name} "
                           f"({sc['attitude_received']} ATTITUDE_QUATERNION from component 191):"))
    if "bridge" in sc:
        b = sc["bridge"]
        print(f"bridge: IMU {b['imu_message']} accepted at {b['imu_rate_accepted_hz']} Hz "
              f"(denied {b['imu_rates_denied_hz'] or 'none'}), timestamps {b['timestamps']['accepted']} accepted, "
              f"{b['timestamps']['duplicates']} duplicates, {b['timestamps']['lost']} lost")
    if not sc["attitude_received"]:
        return fail(PROG, _no_answer_reasons(url, report, args), EXIT_INPUT)
    return 0


def _wait_for_bridge(fc, wait_s: float, bridge, say) -> bool:
    """Wait up to ``wait_s`` for the bridge's heartbeat, saying every :data:`WAIT_NOTE_S` that it still waits; False
    at once when the bridge this command started (``bridge``, or None) has exited. Why the note: a first run
    compiles the kernel before the bridge says it is ready, and on a loaded machine that is minutes of silence."""
    alive = (lambda: bridge.poll() is None) if bridge is not None else None
    waited = 0.0
    while waited < wait_s:
        step = min(WAIT_NOTE_S, wait_s - waited)
        if fc.wait_for_gyrovert(step, alive=alive):
            return True
        if alive is not None and not alive():
            return False
        waited += step
        if waited < wait_s:
            say(f"still waiting for the bridge after {waited:.0f} s (a first run compiles its kernel)")
    return False


def _no_answer_reasons(url: str, report, args: argparse.Namespace) -> str:
    """What did not come back, and the usual reasons, for a flight that got no ATTITUDE at all."""
    heard = ", ".join(f"{k} {v}" for k, v in sorted(report.counts.items()) if k.startswith("rx_") and v) or "nothing"
    reasons = [f"no gyrovert bridge is listening at {url} (start one: gyrovert bridge --connect "
               f"udpin:{url.partition(':')[2]}, or use --run-bridge)" if url.startswith("udpout:") else
               f"no gyrovert bridge answers at {url}"]
    if args.signing_key_file or args.require_signing:
        reasons.append("the bridge and this flight use different signing keys (or one of them none)")
    else:
        reasons.append("the bridge requires signed messages (--require-signing) and this flight sends none")
    reasons.append("the bridge follows another autopilot (it keeps the first system it hears; restart it)")
    return ("no ATTITUDE_QUATERNION came back from component 191 during the flight (heard from the link: "
            f"{heard}). Likely: " + "; or ".join(reasons))
