"""The CSV contract: gyrovert's IMU input and attitude output columns (fixed; tools rely on them).

Input: a header row, then one sample per row.
    required  t [s], gx,gy,gz [rad/s], ax,ay,az [m/s^2 specific force, body FRD: level at rest
              reads (0, 0, -9.81)]
    optional  mx,my,mz [gauss], airspeed [m/s], vn,ve,vd [m/s, NED]; an empty or NaN cell in an
              optional column means "not measured at this sample" (GPS at 5 Hz beside IMU at 400 Hz).
A row whose required cells are not all finite numbers, or whose ``t`` does not increase, is
skipped and counted; a missing required column is an error naming it. ``.csv.gz`` is read directly.

Output: ``t,qw,qx,qy,qz,roll,pitch,yaw`` (rad), one row per accepted input sample, then the
diagnostic columns.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..samples import ImuTable

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "OUTPUT_COLUMNS",
    "DIAGNOSTIC_COLUMNS",
    "CsvContractError",
    "ReadReport",
    "read_imu_csv",
    "read_attitude_csv",
    "estimate_columns",
    "write_estimate_csv",
    "write_reference_csv",
    "write_imu_csv",
]

REQUIRED_COLUMNS = ("t", "gx", "gy", "gz", "ax", "ay", "az")
OPTIONAL_COLUMNS = ("mx", "my", "mz", "airspeed", "vn", "ve", "vd")
OUTPUT_COLUMNS = ("t", "qw", "qx", "qy", "qz", "roll", "pitch", "yaw")
DIAGNOSTIC_COLUMNS = ("status", "accel_weight", "tilt_error", "bias_x", "bias_y", "bias_z", "tau")


class CsvContractError(ValueError):
    """The file does not follow the CSV contract (e.g. a required column is missing)."""


@dataclass
class ReadReport:
    """What the reader skipped, by reason, with the first few line numbers of each."""

    rows_read: int = 0
    rows_accepted: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    examples: dict[str, list[int]] = field(default_factory=dict)

    @property
    def rows_skipped(self) -> int:
        return sum(self.skipped.values())

    def skip(self, reason: str, line: int) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1
        ex = self.examples.setdefault(reason, [])
        if len(ex) < 5:
            ex.append(line)

    def summary(self) -> str:
        if not self.skipped:
            return f"{self.rows_accepted} rows read, none skipped"
        parts = [f"{n} {reason} (lines {', '.join(map(str, self.examples[reason]))}"
                 f"{', ...' if n > len(self.examples[reason]) else ''})" for reason, n in self.skipped.items()]
        return f"{self.rows_accepted} rows read, {self.rows_skipped} skipped: " + "; ".join(parts)


def _open_text(path: Path) -> io.TextIOBase:
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8", newline="")
    return open(path, encoding="utf-8", newline="")


def _parse_float(cell: str) -> float:
    try:
        return float(cell)
    except ValueError:
        return math.nan


def _read_table(path: Path, required: tuple[str, ...], optional: tuple[str, ...]
                ) -> tuple[dict[str, list[float]], ReadReport, list[str]]:
    """Read the columns; a file cut short (a truncated ``.gz``, a copy interrupted) is read as far as it
    is intact and the rest is counted as skipped; a file that is not text is a :class:`CsvContractError`."""
    report = ReadReport()
    try:
        with _open_text(path) as fh:
            return _read_rows(path, csv.reader(fh), required, optional, report)
    except UnicodeDecodeError as exc:
        raise CsvContractError(f"{path}: not a text CSV file (byte {exc.start} is not UTF-8 text); expected a "
                               f"header row with {','.join(required)}") from exc
    except gzip.BadGzipFile as exc:
        raise CsvContractError(f"{path}: not a gzip file ({exc}); name it .csv if it is not compressed") from exc


def _read_rows(path: Path, reader, required: tuple[str, ...], optional: tuple[str, ...], report: ReadReport
               ) -> tuple[dict[str, list[float]], ReadReport, list[str]]:
    header = next(reader, None)
    if header is None:
        raise CsvContractError(f"{path}: empty file, expected a header row with {','.join(required)}")
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise CsvContractError(
            f"{path}: missing required column{'s' if len(missing) > 1 else ''} "
            f"{', '.join(repr(m) for m in missing)} (header has: {', '.join(header)})")
    present_optional = [c for c in optional if c in header]
    idx_req = [header.index(c) for c in required]
    idx_opt = [header.index(c) for c in present_optional]
    cols: dict[str, list[float]] = {c: [] for c in (*required, *present_optional)}
    width = len(header)
    t_last = -math.inf
    line_no = 1
    try:
        for line_no, row in enumerate(reader, start=2):
            if not row or (len(row) == 1 and not row[0].strip()):
                continue
            report.rows_read += 1
            if len(row) < width:
                row = row + [""] * (width - len(row))
            values = [_parse_float(row[i]) for i in idx_req]
            if not all(math.isfinite(v) for v in values):
                report.skip("non-numeric or non-finite required value", line_no)
                continue
            t = values[0]
            if t <= t_last:
                report.skip("t not increasing", line_no)
                continue
            t_last = t
            for name, v in zip(required, values, strict=True):
                cols[name].append(v)
            for name, i in zip(present_optional, idx_opt, strict=True):
                v = _parse_float(row[i])
                cols[name].append(v if math.isfinite(v) else math.nan)
            report.rows_accepted += 1
    except (EOFError, zlib.error, csv.Error):  # cut short: keep what was intact
        report.skip("file truncated or corrupt after this line", line_no)
    return cols, report, present_optional


def read_imu_csv(path: str | Path) -> tuple[ImuTable, ReadReport]:
    """Read an IMU file of the CSV contract; bad rows are skipped and counted in the report."""
    path = Path(path)
    cols, report, present = _read_table(path, REQUIRED_COLUMNS, OPTIONAL_COLUMNS)

    def stack(names: tuple[str, ...]) -> np.ndarray | None:
        if not all(n in cols for n in names):
            if any(n in cols for n in names):
                raise CsvContractError(f"{path}: columns {','.join(names)} must come together "
                                       f"(found only {','.join(n for n in names if n in cols)})")
            return None
        return np.column_stack([np.asarray(cols[n], dtype=float) for n in names]).reshape(-1, len(names))

    table = ImuTable(
        t_s=np.asarray(cols["t"], dtype=float),
        gyro_rad_s=stack(("gx", "gy", "gz")),
        accel_m_s2=stack(("ax", "ay", "az")),
        mag_gauss=stack(("mx", "my", "mz")),
        airspeed_m_s=np.asarray(cols["airspeed"], dtype=float) if "airspeed" in present else None,
        vel_ned_m_s=stack(("vn", "ve", "vd")),
    )
    return table, report


def read_attitude_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, ReadReport]:
    """Read a reference attitude file: ``t,qw,qx,qy,qz`` (body FRD -> NED), optional ``scored`` (0/1).

    Rows whose quaternion is NaN are kept (NaN marks "reference lost", e.g. motion-capture
    occlusion) so that they line up with the IMU; returns ``(t_s, q, scored_or_None, report)``.
    """
    path = Path(path)
    cols, report, present = _read_table(path, ("t",), ("qw", "qx", "qy", "qz", "scored"))
    missing = [c for c in ("qw", "qx", "qy", "qz") if c not in present]
    if missing:
        raise CsvContractError(f"{path}: missing reference column(s) {', '.join(missing)}")
    q = np.column_stack([np.asarray(cols[c], dtype=float) for c in ("qw", "qx", "qy", "qz")]).reshape(-1, 4)
    scored = np.asarray(cols["scored"], dtype=float) > 0.5 if "scored" in present else None
    return np.asarray(cols["t"], dtype=float), q, scored, report


def _write(path: Path, header: list[str], data: np.ndarray, fmt: list[str]) -> None:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "wt", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        if len(data):
            np.savetxt(fh, data, fmt=fmt, delimiter=",")


def estimate_columns(est) -> dict[str, np.ndarray]:
    """The diagnostic columns of an :class:`estimator.Estimate`, named as in ``DIAGNOSTIC_COLUMNS``."""
    bias = est.gyro_bias_rad_s
    return {"status": est.status, "accel_weight": est.accel_weight, "tilt_error": est.tilt_error_rad,
            "bias_x": bias[:, 0], "bias_y": bias[:, 1], "bias_z": bias[:, 2], "tau": est.tau_s}


def write_estimate_csv(path: str | Path, est) -> None:
    """Write an :class:`estimator.Estimate` in the output contract: ``OUTPUT_COLUMNS`` then
    ``DIAGNOSTIC_COLUMNS``, one row per sample the filter accepted."""
    diagnostics = estimate_columns(est)
    header = [*OUTPUT_COLUMNS, *diagnostics]
    n = len(est.t_s)
    data = (np.column_stack([est.t_s, est.q, est.roll_rad, est.pitch_rad, est.yaw_rad, *diagnostics.values()])
            if n else np.empty((0, len(header))))
    _write(Path(path), header, data, ["%.6f"] + ["%.12g"] * (len(header) - 1))


def write_reference_csv(path: str | Path, t_s: np.ndarray, q: np.ndarray, scored: np.ndarray | None = None,
                        euler_rad: np.ndarray | None = None) -> int:
    """Write a reference attitude file (``t,qw,qx,qy,qz``, body FRD -> NED; then ``scored`` 0/1 and
    ``roll,pitch,yaw`` in rad when given) that :func:`read_attitude_csv` reads back. Rows are sorted by
    time and repeated times dropped (the reader requires ``t`` to increase); returns the rows written."""
    t_s = np.asarray(t_s, float)
    order = np.argsort(t_s, kind="stable")
    keep = np.ones(len(order), bool)
    keep[1:] = np.diff(t_s[order]) > 0
    rows = order[keep]
    header, parts, fmt = ["t", "qw", "qx", "qy", "qz"], [t_s[rows], np.asarray(q, float)[rows]], ["%.6f"] + ["%.9g"] * 4
    if scored is not None:
        header.append("scored")
        parts.append(np.asarray(scored, float)[rows])
        fmt.append("%d")
    if euler_rad is not None:
        header += ["roll", "pitch", "yaw"]
        parts.append(np.asarray(euler_rad, float)[rows])
        fmt += ["%.9g"] * 3
    data = np.column_stack(parts) if len(rows) else np.empty((0, len(header)))
    _write(Path(path), header, data, fmt)
    return int(len(rows))


def write_imu_csv(path: str | Path, table: ImuTable) -> None:
    """Write an :class:`ImuTable` in the input contract (optional columns only when present)."""
    header = list(REQUIRED_COLUMNS)
    parts = [table.t_s, table.gyro_rad_s, table.accel_m_s2]
    if table.mag_gauss is not None:
        header += ["mx", "my", "mz"]
        parts.append(table.mag_gauss)
    if table.airspeed_m_s is not None:
        header.append("airspeed")
        parts.append(table.airspeed_m_s)
    if table.vel_ned_m_s is not None:
        header += ["vn", "ve", "vd"]
        parts.append(table.vel_ned_m_s)
    data = np.column_stack(parts) if len(table) else np.empty((0, len(header)))
    _write(Path(path), header, data, ["%.6f"] + ["%.9g"] * (len(header) - 1))
