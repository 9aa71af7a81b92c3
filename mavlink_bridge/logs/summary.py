"""One log read and replayed, the way every command does it: ``gyrovert replay`` (one log, many logs with
``--jobs``) and ``gyrovert fleet`` (one Dask task per log) all call :func:`replay_file`, so a log's
summary has the same numbers whichever way it was run.
"""

from __future__ import annotations

from pathlib import Path

from .common import LogFormatError, ReferenceAttitude
from .report import Replay, replay_log

__all__ = ["replay_file"]


def replay_file(path: str | Path, params=None, imu: int = 0, boot: int | None = None,
                reference: str | Path | None = None, offline: bool = False) -> Replay:
    """Read ``path`` (any format :func:`~mavlink_bridge.logs.read_log` reads), replay it and summarise.

    ``reference``: an attitude CSV (t,qw,qx,qy,qz) to compare with instead of the log's own attitude.
    Raises :class:`LogFormatError` for a log with nothing usable in it (the message says why) and
    ``CsvContractError`` / ``OSError`` for a bad reference file.
    """
    from ..csv_contract import read_attitude_csv
    from . import read_log

    log = read_log(path, imu=imu, boot=boot)
    if len(log.imu) == 0:
        raise LogFormatError(f"{path}: no usable IMU sample ({log.counts.summary()})")
    if reference is not None:
        t_ref, q_ref, _, _ = read_attitude_csv(reference)
        log.reference = ReferenceAttitude(t_ref, q_ref, f"{reference}")
    return replay_log(log, params, offline=offline)
