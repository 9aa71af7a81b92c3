"""Flight-log readers: ArduPilot DataFlash ``.bin``, MAVLink ``.tlog``, PX4 ``.ulg`` and the CSV contract.

:func:`read_log` picks the format from the file's first bytes (the extension only breaks a tie) and
returns a :class:`LogRead`: the estimator's SI samples as an :class:`~mavlink_bridge.samples.ImuTable`
(with any airspeed / NED-velocity aiding), the autopilot's own attitude as the reference, its vibration
figures, and counts of everything skipped. Broken files never raise anything but
:class:`LogFormatError` (a ``ValueError``) with a message saying what was wrong.

The binary readers do not go through ``pymavlink.mavutil.mavlink_connection``, which treats any path
containing ``/bin/`` as a program to execute; :func:`open_with_pymavlink` is the guarded way to hand a
log to pymavlink when that is wanted (comparisons, benchmarks).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .common import LogFormatError, LogRead, ReadCounts, ReferenceAttitude, Vibration

__all__ = ["FORMATS", "LogFormatError", "LogRead", "ReadCounts", "ReferenceAttitude", "Vibration",
           "detect_format", "open_with_pymavlink", "read_log"]

FORMATS = ("dataflash", "tlog", "ulog", "csv")
_EXTENSIONS = {".bin": "dataflash", ".tlog": "tlog", ".ulg": "ulog", ".csv": "csv", ".gz": "csv"}


def detect_format(path: str | Path, head: bytes | None = None) -> str:
    """The log format of ``path`` from its content; raises LogFormatError when it is none of them."""
    path = Path(path)
    if head is None:
        with open(path, "rb") as fh:
            head = fh.read(64)
    from .dataflash import looks_like_dataflash
    from .tlog import looks_like_tlog
    from .ulog import looks_like_ulog

    if looks_like_ulog(head):
        return "ulog"
    if looks_like_dataflash(head):
        return "dataflash"
    if looks_like_tlog(head):
        return "tlog"
    if head[:2] == b"\x1f\x8b" or head.lstrip()[:1].isalpha() and b"," in head:
        return "csv"
    by_ext = _EXTENSIONS.get(path.suffix.lower())
    if by_ext in ("dataflash", "tlog", "ulog"):
        return by_ext  # a damaged start: let the reader resynchronise and count
    raise LogFormatError(f"{path}: not a log gyrovert reads: expected an ArduPilot DataFlash .bin, a MAVLink "
                         f".tlog, a PX4 .ulg or a CSV of the contract (first bytes {head[:8].hex(' ')})")


def read_log(path: str | Path, imu: int = 0, boot: int | None = None) -> LogRead:
    """Read any supported log: IMU instance ``imu`` (0 = first), and for telemetry logs spanning
    several autopilot boots, boot ``boot`` (default: the longest)."""
    path = Path(path)
    if imu < 0:
        raise LogFormatError(f"--imu must be an instance number >= 0, got {imu}")
    try:
        fmt = detect_format(path)
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        if fmt == "dataflash":
            from .dataflash import read_dataflash

            return read_dataflash(path, imu)
        if fmt == "tlog":
            from .tlog import read_tlog

            return read_tlog(path, imu, boot=boot)
        if fmt == "ulog":
            from .ulog import read_ulog

            return read_ulog(path, imu)
        from .csvlog import read_csv_log

        return read_csv_log(path, imu)
    except LogFormatError:
        raise
    except ValueError as exc:  # e.g. the CSV contract's errors (they name the file)
        msg = str(exc)
        raise LogFormatError(msg if str(path) in msg else f"{path}: {msg}") from exc
    except (KeyError, IndexError, TypeError) as exc:  # damage no check above foresaw: still no traceback
        raise LogFormatError(f"{path}: damaged {fmt} log, cannot be read: {type(exc).__name__}: {exc}") from exc
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc


def open_with_pymavlink(path: str | Path, tmpdir: str | None = None):
    """``mavutil.mavlink_connection`` for a log file, never running it as a program.

    pymavlink executes any existing file whose path contains ``/bin/`` (or ends in ``.elf``); such a
    path is reached through a symlink in a temporary folder instead. Returns ``(connection, cleanup)``.
    """
    from pymavlink import mavutil

    path = Path(path).resolve()
    link_dir = None
    target = str(path)
    if "/bin/" in target or target.endswith(".elf"):
        link_dir = tempfile.mkdtemp(prefix="gyrovert-log-", dir=tmpdir)
        target = os.path.join(link_dir, path.name)
        os.symlink(path, target)

    def cleanup():
        if link_dir is not None:
            os.unlink(target)
            os.rmdir(link_dir)

    return mavutil.mavlink_connection(target, dialect="ardupilotmega"), cleanup
