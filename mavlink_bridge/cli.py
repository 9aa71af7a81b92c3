"""The ``gyrovert`` command: one entry point, one module per subcommand.

Each subcommand module exposes ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``,
and keeps heavy imports inside ``run`` so that ``--help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> module implementing it
SUBCOMMANDS: dict[str, str] = {
    "replay": "mavlink_bridge.replay",
    "convert": "mavlink_bridge.convert",
    "tune": "mavlink_bridge.tune",
    "sim": "sim.cli",
    "bridge": "mavlink_bridge.bridge_cli",
    "vfc": "mavlink_bridge.vfc_cli",
    "fleet": "mavlink_bridge.fleet.cli",
}


def build_parser() -> argparse.ArgumentParser:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("gyrovert")
    except PackageNotFoundError:  # running from a source tree without installing
        ver = "unknown"
    parser = argparse.ArgumentParser(
        prog="gyrovert",
        description="Attitude estimation for drones and aircraft: a complementary filter with "
                    "acceleration-gated correction.")
    parser.add_argument("--version", action="version", version=f"gyrovert {ver}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
