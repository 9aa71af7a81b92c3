"""Which files a fleet run analyses, and which of them the table already has.

Folders are searched recursively for autopilot logs (``.bin``, ``.tlog``, ``.ulg``, any case); a file
named on the command line is taken whatever its name (an IMU CSV of the contract too). Paths are made
absolute: the workers open them, so they must be paths every worker sees (a shared filesystem).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

LOG_SUFFIXES = (".bin", ".tlog", ".ulg")


@dataclass(frozen=True)
class LogFile:
    path: str
    size_bytes: int
    mtime_ns: int


def find_logs(inputs: list[Path]) -> tuple[list[LogFile], list[str]]:
    """The log files under ``inputs`` (sorted, each once) and a message per input that is not there."""
    found: dict[str, LogFile] = {}
    problems = []
    for item in inputs:
        if item.is_dir():
            candidates = sorted(p for p in item.rglob("*") if p.suffix.lower() in LOG_SUFFIXES and p.is_file()
                                and not any(part.startswith(".") for part in p.relative_to(item).parts))
        elif item.is_file():
            candidates = [item]
        else:
            problems.append(f"{item}: no such file or folder")
            continue
        for p in candidates:
            path = str(p.resolve())
            st = os.stat(path)
            found[path] = LogFile(path, st.st_size, st.st_mtime_ns)
    return [found[k] for k in sorted(found)], problems


@dataclass
class Plan:
    todo: list[LogFile]
    """Logs to send to the workers."""
    known_hashes: frozenset[str]
    """Contents the table has figures (or an error) for: a worker finding one of these replays nothing."""
    skipped: int
    """Logs skipped without opening them: same path, size and modification time as a row."""


def _still_good(row: dict, log: LogFile) -> bool:
    return (row["status"] in ("ok", "error", "copy") and bool(row.get("content_hash"))
            and row["size_bytes"] == log.size_bytes and row["mtime_ns"] == log.mtime_ns)


def plan_run(logs: list[LogFile], rows: dict[str, dict]) -> Plan:
    """Split ``logs`` into the ones to do and the ones the table (``rows`` by path) already has.

    A row counts when its log was read (``ok``), found unreadable (``error``, with a hash) or is a
    copy, and the file has the same size and modification time; a ``failed`` row (the cluster gave up
    on it) or a changed file is done again: its old row is dropped from ``rows``, and so are the
    copies of a dropped row (done again when given).
    """
    current = {log.path: log for log in logs}
    drop = {p for p, r in rows.items() if p in current and not _still_good(r, current[p])}
    primaries = {r["content_hash"] for p, r in rows.items()
                 if p not in drop and r["status"] in ("ok", "error") and r.get("content_hash")}
    drop |= {p for p, r in rows.items() if r["status"] == "copy" and r["content_hash"] not in primaries}
    for p in drop:
        del rows[p]
    todo = sorted((log for log in logs if log.path not in rows), key=lambda f: -f.size_bytes)
    # largest first: the long tasks start early and the last ones to finish are short
    return Plan(todo, frozenset(primaries), len(logs) - len(todo))
