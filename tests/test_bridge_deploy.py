"""The files shipped for a companion computer (mavlink_bridge/live/deploy/) say what the bridge accepts."""

from __future__ import annotations

import argparse
import configparser
import shlex
import tomllib
from pathlib import Path

from gyrovert.mavlink_bridge.cli.bridge import add_arguments, bridge_params_from_args, options_from_args

DEPLOY = Path(__file__).resolve().parent.parent / "mavlink_bridge" / "live" / "deploy"


def _options(argv: list[str]):
    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(argv)
    return options_from_args(args), bridge_params_from_args(args)


def test_systemd_unit_restarts_on_failure_and_reads_the_shipped_config(tmp_path):
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str
    unit.read(DEPLOY / "gyrovert-bridge.service")
    service = unit["Service"]
    assert service["Restart"] == "on-failure" and float(service["RestartSec"]) > 0
    argv = shlex.split(service["ExecStart"])
    assert argv[0].endswith("/gyrovert") and argv[1] == "bridge"
    config = argv[argv.index("--config") + 1]
    assert config == "/etc/gyrovert/bridge.toml"
    assert "dialout" in service["SupplementaryGroups"]  # the serial port's group
    assert unit["Install"]["WantedBy"] == "multi-user.target"
    # the shipped bridge.toml is what that path holds: every key is an option the bridge knows
    opts, params = _options(argv[2:argv.index("--config")] + ["--config", str(DEPLOY / "bridge.toml")])
    assert opts.connect == "/dev/serial0" and opts.baud == 921600 and opts.autopilot == "auto"
    assert opts.stats_file.startswith("/var/lib/gyrovert/")  # StateDirectory=gyrovert
    assert service["StateDirectory"] == "gyrovert"


def test_router_and_mavproxy_examples_point_at_the_udp_port_of_the_commented_connect_line():
    text = (DEPLOY / "bridge.toml").read_text()
    udp = next(line.lstrip("# ").strip() for line in text.splitlines() if "udpin:" in line and "connect" in line)
    connect = tomllib.loads(udp)["connect"]
    _options(["--connect", connect])  # a valid URL for the bridge
    port = connect.rsplit(":", 1)[1]
    router = configparser.ConfigParser(strict=False, interpolation=None, inline_comment_prefixes=None)
    router.read_string("\n".join(line for line in (DEPLOY / "mavlink-router.conf").read_text().splitlines()
                                 if not line.lstrip().startswith("#")))
    ends = {s: router[s] for s in router.sections() if s.startswith("UdpEndpoint")}
    assert ends["UdpEndpoint gyrovert"]["Port"] == port and ends["UdpEndpoint gyrovert"]["Address"] == "127.0.0.1"
    assert router["UartEndpoint autopilot"]["Baud"] == "921600"
    assert f"--out=udp:127.0.0.1:{port}" in (DEPLOY / "mavproxy.txt").read_text()
