"""Time to read the IMU and the reference attitude out of each shipped log: gyrovert's readers next to
pymavlink's plain ``recv_match`` loop (and pyulog for .ulg), in the same run, with ratios; then a
synthetic one-hour 400 Hz DataFlash log replayed end to end (read, estimate, compare).

    python benchmarks/logs.py            # the shipped logs and the one-hour log
    python benchmarks/logs.py --quick    # the shipped logs only

Not a test: it prints tables. Times are the best of a few repeats (wall clock, a shared machine).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gyrovert.estimator import FilterParams  # noqa: E402
from gyrovert.mavlink_bridge.analysis.report import replay_log  # noqa: E402
from gyrovert.mavlink_bridge.logs import open_with_pymavlink, read_log  # noqa: E402
from gyrovert.mavlink_bridge.logs.dataflash import write_dataflash  # noqa: E402

LOGS = [
    ("px4/sample.ulg", None),
    ("ardupilot/arducopter_hexa_gentle.bin", ["IMU", "ATT"]),
    ("ardupilot/arduplane_1s.BIN", ["IMU", "ATT"]),
    ("tlog/apm_copter_40min.tlog", ["RAW_IMU", "ATTITUDE"]),
]


def best_of(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def pymavlink_loop(path: Path, types: list[str]) -> int:
    """The plain way: recv_match over the log, keeping the IMU and attitude values."""
    conn, cleanup = open_with_pymavlink(path)
    rows = 0
    try:
        while True:
            m = conn.recv_match(type=types)
            if m is None:
                return rows
            m.to_dict()
            rows += 1
    finally:
        cleanup()


def pyulog_read(path: Path, topics=None) -> int:
    from pyulog import ULog

    u = ULog(str(path), topics)
    return sum(len(d.data["timestamp"]) for d in u.data_list)


def shipped_logs(repeats: int) -> None:
    print("## Reading the IMU and the reference out of each shipped log\n")
    print("| log | size [MB] | records | gyrovert read_log [s] | pymavlink recv_match loop [s] | ratio | "
          "pyulog, all topics [s] | pyulog, the 4 topics [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for rel, types in LOGS:
        path = ROOT / "flight_logs" / rel
        log = read_log(path)
        ours = best_of(lambda path=path: read_log(path), repeats)
        n = len(log.imu) + (len(log.reference) if log.reference is not None else 0)
        size = path.stat().st_size / 1e6
        if types is None:
            from gyrovert.mavlink_bridge.logs.ulog import TOPICS

            full = best_of(lambda path=path: pyulog_read(path), repeats)
            filt = best_of(lambda path=path: pyulog_read(path, TOPICS), repeats)
            print(f"| {rel} | {size:.1f} | {n} | {ours:.4f} | - | - | {full:.4f} | {filt:.4f} "
                  f"(gyrovert is pyulog on these + {ours - filt:+.4f}) |")
        else:
            plain = best_of(lambda path=path, types=types: pymavlink_loop(path, types), max(1, repeats - 1))
            print(f"| {rel} | {size:.1f} | {n} | {ours:.4f} | {plain:.4f} | {plain / ours:.0f}x | - | - |")
    print()


def synthetic_dataflash(path: Path, duration_s: float, rate_hz: float = 400.0, seed: int = 1) -> None:
    """A DataFlash log with IMU at ``rate_hz`` and ATT at 10 Hz of a gentle rocking motion."""
    rng = np.random.default_rng(seed)
    g = 9.80665
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    roll, pitch = np.radians(10) * np.sin(0.5 * t), np.radians(5) * np.sin(0.3 * t)
    droll, dpitch = np.radians(10) * 0.5 * np.cos(0.5 * t), np.radians(5) * 0.3 * np.cos(0.3 * t)
    # body rates of a yaw-free roll/pitch motion (ZYX): p = droll - 0, q = cos(roll) dpitch, r = -sin(roll) dpitch
    gyro = np.column_stack([droll, np.cos(roll) * dpitch, -np.sin(roll) * dpitch]) + rng.normal(0, 0.003, (n, 3))
    accel = np.column_stack([g * np.sin(pitch), -g * np.sin(roll) * np.cos(pitch), -g * np.cos(roll) * np.cos(pitch)])
    accel += rng.normal(0, 0.05, (n, 3))
    t_us = (10_000_000 + t * 1e6).astype(np.int64)
    k = int(rate_hz // 10)
    write_dataflash(path, {
        "IMU": ("QffffffB", "TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,I",
                {"TimeUS": t_us, "GyrX": gyro[:, 0], "GyrY": gyro[:, 1], "GyrZ": gyro[:, 2],
                 "AccX": accel[:, 0], "AccY": accel[:, 1], "AccZ": accel[:, 2], "I": np.zeros(n, int)}),
        "ATT": ("Qccc", "TimeUS,Roll,Pitch,Yaw", {"TimeUS": t_us[::k] + 50, "Roll": np.degrees(roll[::k]),
                                                  "Pitch": np.degrees(pitch[::k]), "Yaw": np.zeros(len(t_us[::k]))}),
    })


def one_hour(tmp: Path) -> None:
    print("## A one-hour 400 Hz DataFlash log, end to end\n")
    path = tmp / "one_hour_400hz.bin"
    t0 = time.perf_counter()
    synthetic_dataflash(path, 3600.0)
    print(f"(synthesised {path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - t0:.1f} s)\n")
    t0 = time.perf_counter()
    log = read_log(path)
    t_read = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = replay_log(log, FilterParams())
    t_replay = time.perf_counter() - t0
    # pymavlink on the first minute only (the whole hour takes minutes), scaled to the hour
    minute = tmp / "one_minute_400hz.bin"
    synthetic_dataflash(minute, 60.0)
    t_minute = best_of(lambda: pymavlink_loop(minute, ["IMU", "ATT"]), 1)
    t_read_minute = best_of(lambda: read_log(minute), 3)
    print("| step | time [s] |")
    print("|---|---:|")
    print(f"| read (gyrovert read_log): {len(log.imu)} IMU + {len(log.reference)} ATT records | {t_read:.2f} |")
    print(f"| estimate + compare with ATT (estimator.estimate, the current batch loop) | {t_replay:.2f} |")
    print(f"| **end to end** | **{t_read + t_replay:.2f}** |")
    print(f"| for comparison: pymavlink recv_match loop over the first minute, x60 | {t_minute * 60:.1f} |")
    print(f"| gyrovert read_log over the same minute, x60 (ratio {t_minute / t_read_minute:.0f}x) | "
          f"{t_read_minute * 60:.2f} |")
    print(f"\n(inclination RMS vs the synthetic ATT: {r.summary['difference']['inclination_rms_deg']:.2f} deg)\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the shipped logs only")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    shipped_logs(args.repeats)
    if not args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            one_hour(Path(tmp))


if __name__ == "__main__":
    main()
