"""What every subcommand shares: the exit codes, checks of output paths made *before* the work, and
argument types that refuse impossible values with a message instead of a traceback.

Exit codes (the same for every subcommand):
- 0: done;
- 1: the input could not be used as asked: not a log this reader knows, a missing column, no usable
  sample, a reference that does not overlap the record, no answer from the bridge;
- 2: the command line is wrong: a bad option value, an input file that does not exist or cannot be
  read, an output that cannot be written.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = ["EXIT_OK", "EXIT_INPUT", "EXIT_USAGE", "UsageError", "check_writable", "check_outputs", "fail",
           "add_log_selection", "hidden_alias", "positive_float", "non_negative_float", "probability",
           "existing_file"]

EXIT_OK = 0
EXIT_INPUT = 1
EXIT_USAGE = 2


class UsageError(ValueError):
    """The command line asks for something impossible; the message says what and how to fix it."""


def check_writable(path: Path, what: str, directory: bool = False) -> None:
    """Raise :class:`UsageError` unless ``path`` can be written (a file, or a folder to write into);
    missing parent folders are created, as the command would. Leaves no file behind."""
    path = Path(path)
    target = path if directory else path.parent
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot create the folder {target}: {exc.strerror}") from exc
    if not target.is_dir():
        raise UsageError(f"{what} {path}: {target} is not a folder")
    if directory:
        if not os.access(target, os.W_OK | os.X_OK):
            raise UsageError(f"{what} {path}: the folder is not writable")
        return
    if path.is_dir():
        raise UsageError(f"{what} {path}: is a folder, expected a file name")
    existed = path.exists()
    try:
        with open(path, "a"):
            pass
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot write it: {exc.strerror}") from exc
    if not existed:
        path.unlink()


def check_outputs(outputs: Iterable[tuple[Path | None, str, bool]]) -> None:
    """:func:`check_writable` for each ``(path, what, directory)`` given (None: not asked for)."""
    for path, what, directory in outputs:
        if path is not None:
            check_writable(path, what, directory)


def add_log_selection(p: argparse.ArgumentParser, what: str = "the log") -> None:
    """``--imu N`` and ``--boot K``: which IMU instance, and which boot of a log that spans several."""
    p.add_argument("--imu", type=int, default=0, metavar="N",
                   help=f"IMU instance of {what} to read (0 = the first; default 0)")
    p.add_argument("--boot", type=int, metavar="K",
                   help="for a telemetry log spanning several autopilot boots: which one (default: the longest)")


def instance_or_legacy(text: str) -> int | str:
    """argparse type of ``--imu`` where it once meant something else (a preset, a file): an IMU instance
    number, or the old kind of value as text for the command to map to its new option."""
    try:
        return int(text)
    except ValueError:
        return text


def hidden_alias(p, old: str, dest: str, **kwargs) -> None:
    """An old option name kept working but not shown: ``old`` stores into ``dest`` like the new name."""
    p.add_argument(old, dest=dest, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs)


def fail(prog: str, message: str, code: int = EXIT_USAGE) -> int:
    """Print ``prog: message`` on stderr and return ``code`` (for ``return fail(...)`` in ``run``)."""
    print(f"{prog}: {message}", file=sys.stderr)
    return code


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text}")
    return value


def probability(text: str) -> float:
    """argparse type: a probability in [0, 1]."""
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability between 0 and 1, got {text}")
    return value


def existing_file(text: str) -> Path:
    """argparse type: a path to a file that exists (said at once, before any work)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: no such file" if not path.exists() else f"{text}: not a file")
    return path
