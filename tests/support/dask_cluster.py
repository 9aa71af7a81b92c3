"""A real Dask cluster on 127.0.0.1 for the fleet tests: ``dask scheduler`` and ``dask worker`` processes
started with the ``dask`` command line, each in its own process group so that one can be killed whole
(nanny and worker) and all of them are always stopped."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

DASK = shutil.which("dask", path=str(Path(sys.executable).parent))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class DaskCluster:
    """``n_workers`` single-threaded workers named ``w0``, ``w1``, ... on a scheduler at ``address``."""

    def __init__(self, folder: Path, n_workers: int = 2, start_timeout_s: float = 60.0):
        assert DASK, "the dask command line (dask[distributed]) is not installed in this environment"
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.address = f"tcp://127.0.0.1:{free_port()}"
        self.procs: dict[str, subprocess.Popen] = {}
        try:
            port = self.address.rsplit(":", 1)[1]
            self._start("scheduler", [DASK, "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"])
            for i in range(n_workers):
                self.start_worker(f"w{i}")
            self.wait_for_workers(n_workers, start_timeout_s)
        except BaseException:
            self.close()
            raise

    def _start(self, name: str, cmd: list[str]) -> None:
        log = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 - kept open for the process's life
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=self.folder,
                                            start_new_session=True)

    def start_worker(self, name: str) -> None:
        """One more ``dask worker`` (one process, one thread) named ``name``; does not wait for it."""
        self._start(name, [DASK, "worker", self.address, "--nworkers", "1", "--nthreads", "1", "--name", name,
                           "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(self.folder / name)])

    def client(self, timeout: str = "30s"):
        from distributed import Client

        return Client(self.address, timeout=timeout)

    def wait_for_workers(self, n: int, timeout_s: float) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=timeout_s)

    def log(self, name: str) -> str:
        return (self.folder / f"{name}.log").read_text(errors="replace")

    def kill(self, name: str) -> None:
        """SIGKILL the whole ``dask worker`` process group: nanny and worker die at once, nothing restarts."""
        proc = self.procs[name]
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    continue
        deadline = time.monotonic() + 10
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
