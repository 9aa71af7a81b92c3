"""`gyrovert fleet` throughput: logs per minute on a Dask LocalCluster of 1 and 2 workers, the scaling
ratio, and the fleet path's cost per log against `replay` of the same logs in one process.

    python benchmarks/fleet.py            # the shipped logs (12 variants) and 6 synthetic 5-min 400 Hz logs
    python benchmarks/fleet.py --long     # and 4 synthetic 20-min 400 Hz logs
    python benchmarks/fleet.py --quick    # the shipped logs only

Two sets of logs: the 4 shipped logs, each also cut short by a few bytes twice (so 12 distinct contents,
the same work each), and synthetic 5-minute 400 Hz ArduPilot DataFlash logs (a typical flight's IMU
rate; 120 000 samples each, benchmarks/logs.py's generator, other seeds), with --long also 4 such logs
of 20 minutes.

What is timed, all in this run, wall clock and CPU time (best of --repeats passes):
- replay: ``replay_file`` on every log in turn in this process (warm: imports and the compiled kernel
  loaded), CPU time of this thread;
- fleet N: the fleet run's client path on the LocalCluster `gyrovert fleet` starts (N single-threaded
  worker processes), started and warmed before (each worker has replayed one log): planning, one task
  per log (hash, replay, flatten), gathering, the Parquet table written; CPU time of this process
  (client and scheduler) and all its children (nannies, workers). Cluster start-up is shown apart.
Replay and 1-worker passes alternate, so both see the same moments of a shared machine. Per-log
overhead = (fleet 1 - replay) / logs: what the cluster adds to each log, against a typical (median)
log's replay CPU time. CPU time is the figure to trust on a loaded machine (other users stretch wall
time, not this run's CPU seconds). Not a test: it prints tables.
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
sys.path.insert(0, str(ROOT / "benchmarks"))

from gyrovert.estimator import FilterParams  # noqa: E402
from gyrovert.mavlink_bridge.analysis.replay_file import replay_file  # noqa: E402
from gyrovert.mavlink_bridge.fleet.inputs import find_logs, plan_run  # noqa: E402
from gyrovert.mavlink_bridge.fleet.runner import Gatherer, run_on_cluster  # noqa: E402
from gyrovert.mavlink_bridge.fleet.table import write_table  # noqa: E402
from gyrovert.mavlink_bridge.fleet.task import Settings, content_hash  # noqa: E402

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


def replay_pass(paths: list[str]) -> tuple[float, float, list[float]]:
    """``replay_file`` on every log in turn in this thread: wall time, CPU time, each log's CPU time
    (this thread's own: the LocalCluster's scheduler, idle in its own thread meanwhile, is not counted)."""
    import resource

    def thread_cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_THREAD)
        return r.ru_utime + r.ru_stime

    each = []
    w0 = time.perf_counter()
    for p in paths:
        c0 = thread_cpu()
        replay_file(p)
        each.append(thread_cpu() - c0)
    return time.perf_counter() - w0, sum(each), each


def fleet_pass(client, folder: Path, out: Path) -> tuple[float, float]:
    """One fleet run's client path into a new table (plan, one task per log, gather, write): wall and
    CPU time of the whole cluster and client."""
    w0, c0 = time.perf_counter(), _cpu_s()
    settings = Settings(FilterParams())
    logs, _ = find_logs([folder])
    rows: dict = {}
    plan = plan_run(logs, rows)
    gatherer = Gatherer(rows)
    run_on_cluster(client, plan, settings, gatherer, 2, lambda: None, lambda *a: None)
    write_table(out, list(gatherer.rows.values()), settings.to_json())
    wall, cpu = time.perf_counter() - w0, _cpu_s() - c0
    bad = [r for r in gatherer.rows.values() if r["status"] != "ok"]
    assert not bad and len(gatherer.rows) == len(logs), bad
    return wall, cpu


def measure(folder: Path, workers: int, out: Path, repeats: int, with_replay: bool) -> dict:
    """Best-of-``repeats`` wall and CPU times of fleet passes on a LocalCluster of ``workers`` (the one
    `gyrovert fleet` starts), alternated with replay passes in this process when ``with_replay``, so that
    both see the same moments of a shared machine."""
    from contextlib import ExitStack

    from gyrovert.mavlink_bridge.fleet.runner import open_client

    paths = [f.path for f in find_logs([folder])[0]]
    res: dict = {"n": len(paths), "fleet_wall": [], "fleet_cpu": [], "replay_wall": [], "replay_cpu": [],
                 "each": [float("inf")] * len(paths)}
    t0 = time.perf_counter()
    with ExitStack() as stack:
        client = open_client(stack, "local", workers)
        client.run(_warm, paths[0])
        replay_file(paths[0])
        res["start_s"] = time.perf_counter() - t0
        for k in range(repeats):
            if with_replay:
                wall, cpu, each = replay_pass(paths)
                res["replay_wall"].append(wall)
                res["replay_cpu"].append(cpu)
                res["each"] = [min(a, b) for a, b in zip(res["each"], each, strict=True)]
            wall, cpu = fleet_pass(client, folder, out.with_name(f"{out.stem}_{k}.parquet"))
            res["fleet_wall"].append(wall)
            res["fleet_cpu"].append(cpu)
    return res


def bench_set(name: str, folder: Path, tmp: Path, repeats: int) -> tuple[str, str]:
    one = measure(folder, 1, tmp / f"{folder.name}_1.parquet", repeats, with_replay=True)
    two = measure(folder, 2, tmp / f"{folder.name}_2.parquet", repeats, with_replay=False)
    n = one["n"]
    wall_r, cpu_r = min(one["replay_wall"]), min(one["replay_cpu"])
    wall_1, cpu_1 = min(one["fleet_wall"]), min(one["fleet_cpu"])
    wall_2, cpu_2 = min(two["fleet_wall"]), min(two["fleet_cpu"])
    typical = statistics.median(one["each"])
    c0 = time.process_time()
    for p in find_logs([folder])[0]:
        content_hash(p.path)
    hash_ms = 1000 * (time.process_time() - c0) / n
    rate = {k: 60 * n / t for k, t in (("replay", wall_r), ("1", wall_1), ("2", wall_2))}
    over_wall, over_cpu = (wall_1 - wall_r) / n, (cpu_1 - cpu_r) / n
    speed = (f"| {name} | {n} | {rate['replay']:.0f} | {rate['1']:.0f} | {rate['2']:.0f} | "
             f"{rate['2'] / rate['1']:.2f} | {one['start_s']:.1f} / {two['start_s']:.1f} |")
    cost = (f"| {name} | {1000 * typical:.0f} | {1000 * cpu_r / n:.0f} | {1000 * cpu_1 / n:.0f} | "
            f"{1000 * cpu_2 / n:.0f} | {1000 * over_cpu:.1f} | {hash_ms:.1f} | **{100 * over_cpu / typical:.1f} %** | "
            f"{1000 * over_wall:.1f} ({100 * over_wall / typical:.0f} %) |")
    return speed, cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the shipped logs only")
    ap.add_argument("--long", action="store_true", help="also 4 synthetic 20-minute logs (a few minutes more)")
    ap.add_argument("--repeats", type=int, default=5, help="passes per measurement; the best is kept (default 5)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        sets = [("shipped logs x3", shipped_set(tmp / "shipped"))]
        t0 = time.perf_counter()
        if not args.quick:
            sets.append(("synthetic 5-min 400 Hz .bin", synthetic_set(tmp / "synthetic")))
        if args.long:
            sets.append(("synthetic 20-min 400 Hz .bin", synthetic_set(tmp / "synthetic20", n=4, duration_s=1200.0)))
        if len(sets) > 1:
            print(f"(synthesised the logs in {time.perf_counter() - t0:.1f} s)\n")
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
              "[ms CPU/log] | fleet, 2 workers [ms CPU/log] | overhead [ms CPU/log] | of which the SHA-256 [ms] | "
              "overhead / typical replay | "
              "overhead, wall clock [ms/log] |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        print("\n".join(r[1] for r in results))


if __name__ == "__main__":
    main()
