"""The fleet table: one row per distinct log content, in a Parquet file (pyarrow).

Rows are keyed by the content hash; ``path`` is where the content was first found (the first in path
order); another path holding the same bytes is a ``copy`` row naming it in ``copy_of``. The replay settings are stored
in the file's metadata, so a resumed run cannot mix two settings in one table. Writes go to a
temporary file renamed over the old one: a crash mid-write leaves the previous table intact.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

FIRST = ("path", "content_hash", "status", "error", "format", "vehicle_type", "autopilot", "duration_s",
         "size_bytes", "mtime_ns")
LAST = ("copy_of", "worker", "elapsed_s", "summary_json")
SETTINGS_KEY = b"gyrovert.settings"
VERSION_KEY = b"gyrovert.version"


class TableError(ValueError):
    """The output file is not a fleet table, or was made with other settings; the message says which."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gyrovert")
    except PackageNotFoundError:
        return "unknown"


def read_table(path: Path) -> tuple[list[dict], str | None]:
    """The rows and the settings JSON of an existing table (``[], None`` when there is none yet)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.exists():
        return [], None
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise TableError(f"{path} exists but is not a Parquet table ({exc}); give another -o or move it") from exc
    meta = table.schema.metadata or {}
    if SETTINGS_KEY not in meta:
        raise TableError(f"{path} is a Parquet file but not a gyrovert fleet table; give another -o")
    return table.to_pylist(), meta[SETTINGS_KEY].decode()


def _column_order(rows: list[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    middle = [c for c in seen if c not in FIRST and c not in LAST]
    return list(FIRST) + middle + list(LAST)


def to_arrow(rows: list[dict], settings_json: str):
    """The rows (sorted by path) as a pyarrow Table with the settings in its metadata."""
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: r["path"])
    columns = _column_order(rows)
    arrays = {c: pa.array([r.get(c) for r in rows]) for c in columns}
    table = pa.table(arrays)
    return table.replace_schema_metadata({SETTINGS_KEY: settings_json.encode(), VERSION_KEY: _version().encode()})


def write_table(path: Path, rows: list[dict], settings_json: str) -> None:
    """Write the table atomically (temporary file, then rename)."""
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(to_arrow(rows, settings_json), tmp)
    os.replace(tmp, path)


def check_settings(path: Path, stored: str | None, wanted: str) -> None:
    """Raise TableError when the table was made with other replay settings than this run's."""
    if stored is None or stored == wanted:
        return
    old, new = json.loads(stored), json.loads(wanted)
    changed = sorted(k for k in set(old["params"]) | set(new["params"])
                     if old["params"].get(k) != new["params"].get(k))
    changed += [k for k in ("imu", "boot", "offline") if old.get(k) != new.get(k)]
    raise TableError(f"{path} was made with other replay settings (differing: {', '.join(changed)}); "
                     "run with the same options to add to it, or give another -o for a new table")
