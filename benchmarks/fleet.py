"""`gyrovert fleet` throughput: logs per minute on a Dask LocalCluster of 1 and 2 workers, the scaling
ratio, and the fleet path's cost per log against `replay` of the same logs in one process.

    python benchmarks/fleet.py            # the shipped logs (12 variants) and 6 synthetic 5-min 400 Hz logs
    python benchmarks/fleet.py --quick    # the shipped logs only

Two sets of logs: the 4 shipped logs, each also cut short by a few bytes twice (so 12 distinct contents,
the same work each), and synthetic 5-minute 400 Hz ArduPilot DataFlash logs (a typical flight's IMU
rate; 120 000 samples each, benchmarks/logs.py's generator, other seeds).

What is timed, all in this process's run, wall clock:
- replay: ``replay_file`` on every log in turn, one process (warm: imports and the compiled kernel loaded);
- fleet N: the fleet run's client path on a LocalCluster of N single-threaded worker processes, already
  started and warmed (each worker has replayed one log): planning, one task per log (hash, replay,
  flatten), gathering, the Parquet table written. Cluster start-up is a fixed cost, shown apart.
Per-log overhead = (fleet 1 - replay) / logs: what the cluster adds to each log, against a typical
(median) log's replay time. Not a test: it prints tables. The machine is shared: see the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from estimator import FilterParams  # noqa: E402
from mavlink_bridge.fleet.inputs import find_logs, plan_run  # noqa: E402
from mavlink_bridge.fleet.runner import Gatherer, run_on_cluster  # noqa: E402
from mavlink_bridge.fleet.table import write_table  # noqa: E402
from mavlink_bridge.fleet.task import Settings  # noqa: E402
from mavlink_bridge.logs.summary import replay_file  # noqa: E402

SHIPPED = ("ardupilot/arducopter_hexa_gentle.bin", "ardupilot/arduplane_1s.BIN", "px4/sample.ulg",
           "tlog/apm_copter_40min.tlog")


def shipped_set(folder: Path) -> Path:
    folder.mkdir(parents=True)
    for rel in SHIPPED:
        data = (ROOT / "flight_logs" / rel).read_bytes()
        name = Path(rel)
        for cut in (0, 1, 2):  # the same log and two cut a byte or two short: distinct contents, same work
            (folder / f"{name.stem}_{cut}{name.suffix}").write_bytes(data[: len(data) - cut])
    return folder


def synthetic_set(folder: Path, n: int = 6, duration_s: float = 300.0) -> Path:
    from logs import synthetic_dataflash

    folder.mkdir(parents=True)
    for k in range(n):
        synthetic_dataflash(folder / f"synthetic_{k}.bin", duration_s, seed=100 + k)
    return folder


def _warm(path: str) -> None:
    """Imports and the compiled kernel, loaded on a worker before timing."""
    replay_file(path)


def _cpu_s() -> float:
    """CPU seconds of this process (client and, for a LocalCluster, the scheduler) and all its children
    (nannies and workers): the fleet's whole cost, which other users of a shared machine cannot inflate."""
    import psutil

    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for child in me.children(recursive=True):
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.NoSuchProcess:
            pass
    return total


def time_replay(paths: list[str], repeats: int) -> tuple[float, float, list[float]]:
    """Best wall time of the loop, its CPU time, and each log's CPU time (best of the repeats)."""
    replay_file(paths[0])  # warm
    walls, cpus, each = [], [], [float("inf")] * len(paths)
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), _cpu_s()
        for k, p in enumerate(paths):
            t0 = time.process_time()
            replay_file(p)
            each[k] = min(each[k], time.process_time() - t0)
        walls.append(time.perf_counter() - w0)
        cpus.append(_cpu_s() - c0)
    return min(walls), min(cpus), each


def fleet_pass(client, folder: Path, out: Path) -> int:
    """One fleet run's client path into a new table: plan, one task per log, gather, write."""
    settings = Settings(FilterParams())
    logs, _ = find_logs([folder])
    rows: dict = {}
    plan = plan_run(logs, rows)
    gatherer = Gatherer(rows)
    run_on_cluster(client, plan, settings, gatherer, 2, lambda: None, lambda *a: None)
    write_table(out, list(gatherer.rows.values()), settings.to_json())
    bad = [r for r in gatherer.rows.values() if r["status"] != "ok"]
    assert not bad, bad
    return len(gatherer.rows)


def time_fleet(folder: Path, workers: int, out: Path, warm_log: str, repeats: int) -> tuple[float, float, float]:
    """(start-up + warm-up wall time, best wall time of a pass, its CPU time) on a LocalCluster."""
    from contextlib import ExitStack

    from mavlink_bridge.fleet.runner import open_client

    t0 = time.perf_counter()
    with ExitStack() as stack:  # the cluster `gyrovert fleet` starts
        client = open_client(stack, "local", workers)
        client.run(_warm, warm_log)
        t_start = time.perf_counter() - t0
        walls, cpus = [], []
        for k in range(repeats):
            w0, c0 = time.perf_counter(), _cpu_s()
            fleet_pass(client, folder, out.with_name(f"{out.stem}_{k}.parquet"))
            walls.append(time.perf_counter() - w0)
            cpus.append(_cpu_s() - c0)
    return t_start, min(walls), min(cpus)


def bench_set(name: str, folder: Path, tmp: Path, repeats: int) -> tuple[str, str]:
    paths = [f.path for f in find_logs([folder])[0]]
    n = len(paths)
    wall_r, cpu_r, each = time_replay(paths, repeats)
    start1, wall_1, cpu_1 = time_fleet(folder, 1, tmp / f"{name[:8]}_1.parquet", paths[0], repeats)
    start2, wall_2, cpu_2 = time_fleet(folder, 2, tmp / f"{name[:8]}_2.parquet", paths[0], repeats)
    typical = statistics.median(each)
    rate = {k: 60 * n / t for k, t in (("replay", wall_r), ("1", wall_1), ("2", wall_2))}
    over_wall, over_cpu = (wall_1 - wall_r) / n, (cpu_1 - cpu_r) / n
    speed = (f"| {name} | {n} | {rate['replay']:.0f} | {rate['1']:.0f} | {rate['2']:.0f} | "
             f"{rate['2'] / rate['1']:.2f} | {start1:.1f} / {start2:.1f} |")
    cost = (f"| {name} | {1000 * typical:.0f} | {1000 * cpu_r / n:.0f} | {1000 * cpu_1 / n:.0f} | "
            f"{1000 * cpu_2 / n:.0f} | {1000 * over_cpu:.1f} | **{100 * over_cpu / typical:.1f} %** | "
            f"{1000 * over_wall:.1f} ({100 * over_wall / typical:.0f} %) |")
    return speed, cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the shipped logs only")
    ap.add_argument("--repeats", type=int, default=3, help="passes per measurement; the best is kept (default 3)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        sets = [("shipped logs x3", shipped_set(tmp / "shipped"))]
        if not args.quick:
            t0 = time.perf_counter()
            sets.append(("synthetic 5-min 400 Hz .bin", synthetic_set(tmp / "synthetic")))
            print(f"(synthesised the 5-minute logs in {time.perf_counter() - t0:.1f} s)\n")
        load = os.getloadavg()[0]
        results = [bench_set(name, folder, tmp, args.repeats) for name, folder in sets]
        print(f"## gyrovert fleet on a LocalCluster: {os.cpu_count()} CPUs, load average {load:.1f} before, "
              f"{os.getloadavg()[0]:.1f} after (best of {args.repeats} passes)\n")
        print("| logs | n | replay, 1 process [logs/min] | fleet, 1 worker [logs/min] | fleet, 2 workers [logs/min] | "
              "scaling 2 vs 1 workers | cluster start + warm-up, 1 / 2 workers [s] |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        print("\n".join(r[0] for r in results))
        print("\nCost per log, CPU time (client, scheduler, nannies and workers; not inflated by other users):\n")
        print("| logs | typical (median) replay [ms CPU] | replay, 1 process [ms CPU/log] | fleet, 1 worker "
              "[ms CPU/log] | fleet, 2 workers [ms CPU/log] | overhead [ms CPU/log] | overhead / typical replay | "
              "overhead, wall clock [ms/log] |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        print("\n".join(r[1] for r in results))


if __name__ == "__main__":
    main()
