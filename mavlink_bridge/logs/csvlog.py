"""The CSV contract as a log format: the samples as they are, no reference of its own."""

from __future__ import annotations

from pathlib import Path

from gyrovert.mavlink_bridge.files.csvio import read_imu_csv

from .common import LogRead, ReadCounts

__all__ = ["read_csv_log"]


def read_csv_log(path: str | Path, imu: int = 0) -> LogRead:
    table, report = read_imu_csv(path)
    counts = ReadCounts(records={"rows": report.rows_accepted}, skipped=dict(report.skipped))
    return LogRead(path=str(path), format="csv", imu=table, imu_source="CSV contract (SI, body FRD)",
                   imu_instances=[0], reference=None, alternatives={}, vibration=None, autopilot="unknown",
                   counts=counts)
