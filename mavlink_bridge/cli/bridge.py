"""Run gyrovert beside an autopilot: read its IMU over MAVLink, send the attitude back.

    gyrovert bridge --connect udpin:0.0.0.0:14550

waits for the autopilot's heartbeat, asks for the IMU stream (RAW_IMU for ArduPilot, HIGHRES_IMU
for PX4; stepping the rate down while the autopilot denies it), and sends ATTITUDE and
ATTITUDE_QUATERNION from component 191 (onboard computer), stamped with the autopilot's boot time,
plus NAMED_VALUE_FLOAT diagnostics (gv_accw, gv_tilterr, gv_bias_x/y/z, gv_sigma, gv_status,
gv_resets). A status line every few seconds; stop with Ctrl-C or SIGTERM.

--config FILE takes a TOML file with the same keys as the options (connect = "udpin:...",
imu_rate_hz = 100, ...) and the filter parameters in a [filter] table; options on the command line
override the file.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..files.config import field_docs, load_toml
from .common import check_outputs
from .filter_options import _plain, _unit_metavar, add_filter_arguments, params_from_args

HELP = "live: read the autopilot's IMU over MAVLink, send ATTITUDE back"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from gyrovert.mavlink_bridge.live.options import BridgeOptions

    docs = field_docs(BridgeOptions)
    for f in dataclasses.fields(BridgeOptions):
        flag = "--" + f.name.replace("_", "-")
        kwargs: dict = {"dest": f"bridge_{f.name}", "default": None, "help": _plain(docs[f.name]).replace("%", "%%")}
        if f.type in ("bool", bool):
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kwargs["type"] = {"int": int, "float": float, "str": str}.get(str(f.type), str)
            if f.name == "connect":
                kwargs["metavar"] = "URL"
            elif kwargs["type"] is str:
                kwargs["metavar"] = f.name.split("_")[-1].upper()
            else:
                unit = _unit_metavar(f.name)
                kwargs["metavar"] = "N" if unit == "X" and kwargs["type"] is int else unit
        p.add_argument(flag, **kwargs)
    add_filter_arguments(p)


def options_from_args(args: argparse.Namespace):
    """BridgeOptions from ``--config`` (top-level keys) and the options; ValueError says what is wrong."""
    from gyrovert.mavlink_bridge.live.options import BridgeOptions

    names = {f.name: f for f in dataclasses.fields(BridgeOptions)}
    given: dict = {}
    if getattr(args, "config", None):
        for key, value in load_toml(args.config).items():
            if key == "filter":
                continue
            name = key.replace("-", "_")
            if name not in names:
                raise ValueError(f"config file {args.config}: unknown key {key!r}; expected [filter] or one of "
                                 f"{', '.join(names)}")
            given[name] = value
    for name in names:
        value = getattr(args, f"bridge_{name}")
        if value is not None:
            given[name] = value
    if "connect" not in given:
        raise ValueError("--connect URL is required (or connect = \"...\" in the config file), "
                         "e.g. --connect udpin:0.0.0.0:14550")
    for name, value in given.items():  # TOML ints where floats are expected are fine; the rest must match
        kind = str(names[name].type)
        if kind == "float" and isinstance(value, int) and not isinstance(value, bool):
            given[name] = float(value)
        expected = {"float": float, "int": int, "str": str, "bool": bool}[kind]
        if not isinstance(given[name], expected) or (expected is int and isinstance(given[name], bool)):
            raise ValueError(f"{name} must be a {kind}, got {value!r}")
    return BridgeOptions(**given)


def bridge_params_from_args(args: argparse.Namespace):
    """The filter parameters of a bridge run: the bridge's config file holds its own options at the top
    level beside the ``[filter]`` table, so those keys are not strays there."""
    from gyrovert.mavlink_bridge.live.options import BridgeOptions

    return params_from_args(args, frozenset(f.name for f in dataclasses.fields(BridgeOptions)))


def run(args: argparse.Namespace) -> int:
    import signal

    from gyrovert.mavlink_bridge.live import logfmt
    from gyrovert.mavlink_bridge.live.bridge import Bridge
    from gyrovert.mavlink_bridge.live.connection import LinkError
    from gyrovert.mavlink_bridge.live.signing import SigningPolicy, load_key_file

    try:
        opts = options_from_args(args)
        params = bridge_params_from_args(args)
        check_outputs([(Path(opts.stats_file) if opts.stats_file else None, "--stats-file", False)])
        key = load_key_file(opts.signing_key_file) if opts.signing_key_file else None
        policy = SigningPolicy(key=key, require=opts.require_signing)
    except ValueError as exc:
        print(f"gyrovert bridge: {exc}", file=sys.stderr)
        return 2
    log = logfmt.configure("gyrovert.bridge", opts.log_format)
    try:
        bridge = Bridge(opts, params, policy, log)
    except LinkError as exc:
        print(f"gyrovert bridge: {exc}", file=sys.stderr)
        return 2

    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return bridge.run(lambda: stop["signal"] is not None)
