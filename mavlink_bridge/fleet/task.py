"""What one Dask task does with one log, on a worker: hash it, and unless the table already has that
content, replay it with the summary of ``gyrovert replay --report`` and return one flat row.

Runs where the log is (the worker reads the file, so the client never has to): the hash read also
warms the page cache for the reader. A log that cannot be read is a row with the reason, never an
exception; anything else that goes wrong raises, and Dask retries the task (``retries``).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

from .flatten import flatten_summary, vehicle_type

HASH_NAME = "sha256"
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Settings:
    """How every log of a table is replayed; stored with the table, so a resumed run cannot mix two."""

    params: object
    """The estimator's :class:`~estimator.FilterParams`."""
    imu: int = 0
    boot: int | None = None
    offline: bool = False

    def to_json(self) -> str:
        import dataclasses

        return json.dumps({"params": dataclasses.asdict(self.params), "imu": self.imu, "boot": self.boot,
                           "offline": self.offline}, sort_keys=True)


def content_hash(path: str | Path) -> str:
    """The file's SHA-256, hex: a log's identity in the table, whatever its name or folder."""
    h = hashlib.new(HASH_NAME)
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def _detected_format(path: str) -> str | None:
    from ..logs import LogFormatError, detect_format

    try:
        return detect_format(path)
    except (LogFormatError, OSError):
        return None


def analyse_log(path: str, size_bytes: int, mtime_ns: int, settings: Settings,
                known_hashes: frozenset[str] = frozenset()) -> dict:
    """One row of the table for the log at ``path`` (a path the worker sees).

    ``status`` is ``ok`` (the summary's figures in the row), ``error`` (the log cannot be read; ``error``
    says why) or ``known`` (its content hash is in ``known_hashes``: nothing replayed, the caller adds
    this path to that row).
    """
    from ..analysis.replay_file import replay_file
    from ..files.csvio import CsvContractError
    from ..logs import LogFormatError

    try:
        from distributed import get_worker

        worker = get_worker().name
    except (ImportError, ValueError):
        worker = None
    start = time.perf_counter()
    row: dict = {"path": path, "content_hash": None, "size_bytes": size_bytes, "mtime_ns": mtime_ns,
                 "status": "ok", "error": None, "worker": str(worker) if worker is not None else None}
    try:
        row["content_hash"] = content_hash(path)
    except OSError as exc:
        return {**row, "status": "error", "error": f"{path}: cannot read: {exc.strerror or exc}",
                "elapsed_s": time.perf_counter() - start}
    if row["content_hash"] in known_hashes:
        return {**row, "status": "known", "elapsed_s": time.perf_counter() - start}
    try:
        summary = replay_file(path, settings.params, imu=settings.imu, boot=settings.boot,
                              offline=settings.offline).summary
    except (LogFormatError, CsvContractError, OSError) as exc:
        return {**row, "status": "error", "error": str(exc), "format": _detected_format(path),
                "elapsed_s": time.perf_counter() - start}
    row.update({"format": summary["format"], "vehicle_type": vehicle_type(summary["autopilot"], summary["format"]),
                "duration_s": summary["duration_s"]})
    row.update(flatten_summary(summary))
    row["summary_json"] = json.dumps(summary, sort_keys=True)
    row["elapsed_s"] = time.perf_counter() - start
    return row
