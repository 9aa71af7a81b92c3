"""The client side of a fleet run: connect to (or start) a Dask cluster, send one task per log, gather
the rows into the table as they come, and checkpoint it, so a crash or Ctrl-C loses at most a minute.

Dask does the distribution: a task that raises is retried ``retries`` times, and a task whose worker
dies is given to another worker (up to the scheduler's ``distributed.scheduler.allowed-failures``
worker deaths, 3 by default). A task Dask gives up on is a ``failed`` row, done again by the next run.
"""

from __future__ import annotations

import logging
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from .inputs import LogFile, Plan
from .task import Settings, analyse_log

CHECKPOINT_S = 30.0
# A batch run watched through its progress bar needs none of Dask's live statistics: with the worker
# profiler off and the monitors slowed, an idle local cluster costs ~13 ms of CPU per second instead of
# ~80 (measured on this project's 2-CPU machine; the dashboard is off too).
BATCH_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
# A worker runs its task in a thread, and glibc gives that thread its own malloc arena, trimmed back to
# the system after every log (Dask also sets MALLOC_TRIM_THRESHOLD_): the estimator's arrays then cost
# ~5x the page faults and ~15 ms more system CPU per log than in one process (benchmarks/fleet.py).
# One arena and glibc's own trim threshold give a worker the memory behaviour of `gyrovert replay`.
WORKER_ENVIRON = {"MALLOC_ARENA_MAX": 1, "MALLOC_TRIM_THRESHOLD_": None}


def batch_config() -> dict:
    """The Dask settings of the local cluster: BATCH_CONFIG and WORKER_ENVIRON for the spawned workers."""
    import dask
    import distributed  # noqa: F401 - registers distributed's defaults in dask.config

    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENVIRON}
    return {**BATCH_CONFIG, "distributed.nanny.pre-spawn-environ": environ}


@dataclass
class RunCounts:
    replayed: int = 0
    unreadable: int = 0
    copies: int = 0
    failed: int = 0
    messages: list[str] = field(default_factory=list)


def open_client(stack: ExitStack, scheduler: str, workers: int):
    """A Dask client: a LocalCluster of ``workers`` single-threaded processes on 127.0.0.1 for
    ``local``, else the scheduler at ``scheduler`` (``tcp://HOST:8786``)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler == "local":
        stack.enter_context(dask.config.set(batch_config()))
        cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                   host="127.0.0.1", scheduler_port=0, dashboard_address=":0",
                                                   silence_logs=logging.ERROR))
        return stack.enter_context(Client(cluster))
    return stack.enter_context(Client(scheduler, timeout="20s"))


def _as_copy(row: dict, primary_path: str) -> dict:
    return {k: row.get(k) for k in ("path", "content_hash", "size_bytes", "mtime_ns", "worker", "elapsed_s")} | {
        "status": "copy", "copy_of": primary_path}


class Gatherer:
    """Adds the workers' rows to the table's rows (by path), keeping one full row per content."""

    def __init__(self, rows: dict[str, dict]):
        self.rows = rows
        self.by_hash = {r["content_hash"]: p for p, r in rows.items()
                        if r["status"] in ("ok", "error") and r.get("content_hash")}
        self.new: set[str] = set()
        self.counts = RunCounts()

    def add(self, row: dict) -> None:
        path, digest = row["path"], row.get("content_hash")
        self.new.add(path)
        primary = self.by_hash.get(digest) if digest else None
        if row["status"] == "known" or (primary is not None and primary != path):
            if row["status"] != "known" and primary in self.new and path < primary:
                # two copies in one run: the first path in order keeps the figures, whatever finished first
                self.rows[primary] = _as_copy(self.rows[primary], path)
                self.rows[path], self.by_hash[digest] = row, path
            else:
                self.rows[path] = _as_copy(row, primary)
            self.counts.copies += 1
            return
        self.rows[path] = row
        if digest and row["status"] in ("ok", "error"):
            self.by_hash[digest] = path
        self.counts.replayed += row["status"] == "ok"
        self.counts.unreadable += row["status"] == "error"
        self.counts.failed += row["status"] == "failed"


def _failed_row(log: LogFile, reason: str) -> dict:
    return {"path": log.path, "content_hash": None, "size_bytes": log.size_bytes, "mtime_ns": log.mtime_ns,
            "status": "failed", "error": reason}


def _eta_note(done: int, total: int, start: float) -> str:
    elapsed = time.monotonic() - start
    if done == 0 or elapsed <= 0:
        return ""
    rate = done / elapsed
    left = (total - done) / rate
    return f"{60 * rate:.1f} logs/min, ETA {int(left // 60)}m{int(left % 60):02d}s"


def run_on_cluster(client, plan: Plan, settings: Settings, gatherer: Gatherer, retries: int, checkpoint,
                   progress) -> None:
    """Send every log of the plan and gather the rows; ``checkpoint()`` writes the table."""
    from distributed import as_completed

    todo = plan.todo
    if not todo:
        return
    [known] = client.scatter([plan.known_hashes], broadcast=True)
    futures = client.map(analyse_log, [f.path for f in todo], [f.size_bytes for f in todo],
                         [f.mtime_ns for f in todo], settings=settings, known_hashes=known,
                         retries=retries, pure=False)
    log_of = {fut.key: log for fut, log in zip(futures, todo, strict=True)}
    start = last_write = time.monotonic()
    done = 0
    progress(0, len(todo))
    for batch in as_completed(futures).batches():  # the finished ones since the last look, fetched at once
        rows = _gather(client, [f for f in batch if f.status == "finished"])
        for fut in batch:
            row = rows.get(fut.key)
            if row is None:  # an exception after the retries, a worker killed too often, the scheduler lost
                row = _failed_row(log_of[fut.key], f"the cluster gave up on this log ({_reason(fut)}); "
                                                   "run again to retry it")
            gatherer.add(row)
            fut.release()
        done += len(batch)
        progress(done, len(todo), _eta_note(done, len(todo), start))
        if time.monotonic() - last_write > CHECKPOINT_S:
            checkpoint()
            last_write = time.monotonic()


def _gather(client, finished: list) -> dict:
    """The rows of finished futures by key, in one request; one by one if that fails (a result lost with
    its worker after finishing is computed again, and that may fail)."""
    if not finished:
        return {}
    try:
        return dict(zip((f.key for f in finished), client.gather(finished), strict=True))
    except Exception:  # noqa: BLE001 - whatever it was, each future is asked on its own below
        out = {}
        for f in finished:
            try:
                out[f.key] = f.result()
            except Exception:  # noqa: BLE001 - a failed row, with the future's own reason
                pass
        return out


def _reason(fut) -> str:
    try:
        exc = fut.exception()
        return f"{type(exc).__name__}: {exc}"
    except Exception as why:  # noqa: BLE001 - a cancelled future has no exception to give
        return f"{type(why).__name__}: {why}"


def default_overview_paths(output: Path) -> tuple[Path, Path]:
    stem = output.name.removesuffix(".parquet")
    return output.with_name(f"{stem}_overview.md"), output.with_name(f"{stem}_overview.png")
