"""The ``gyrovert`` command: one entry point, one module per subcommand, found through a registry.

Each subcommand module exposes ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``,
and keeps heavy imports inside ``run`` so that ``--help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMAND_GROUP = "gyrovert.commands"
"""The entry-point group that names the subcommands (pyproject.toml): ``name = "package.module"``. The
command line finds them there, so it imports nothing of ``sim`` itself and no import cycle can form."""

ORDER = ("replay", "convert", "tune", "fleet", "bridge", "vfc", "sim")
"""Display order of the known subcommands in ``gyrovert --help``; others follow alphabetically."""


def subcommands() -> dict[str, str]:
    """name -> module of every registered subcommand, in display order."""
    from importlib.metadata import entry_points

    found = {ep.name: ep.value for ep in entry_points(group=COMMAND_GROUP)}
    if not found:
        raise SystemExit("gyrovert: no subcommands registered: the package is not installed "
                         "(run `pip install -e .` or `make demo`)")
    ranked = sorted(found, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))
    return {n: found[n] for n in ranked}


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
    for name, module_name in subcommands().items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or argparse's own usage error (already printed): its code, no raise
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
