"""Running the real bridge and the virtual flight controller as separate processes on 127.0.0.1."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from gyrovert.mavlink_bridge.live.connection import free_udp_port

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
# The flights are played 2 to 8 times faster than real time: the bridge runs the compiled kernel when numba
# is installed (GYROVERT_PURE_PYTHON=1 still forces the Python one; a test's own --kernel comes later and wins)
KERNEL = ["--kernel", "numba"] if importlib.util.find_spec("numba") is not None else []



def gyrovert(*args: str) -> list[str]:
    return [sys.executable, "-m", "gyrovert.mavlink_bridge.cli", *args]


class BridgeProcess:
    """``gyrovert bridge --connect udpin:127.0.0.1:PORT`` with a stats file and its log captured."""

    def __init__(self, tmp: Path, *extra: str, port: int | None = None, connect: str | None = None) -> None:
        """``connect``: another URL than udpin on a free port (a serial device: ``port`` is then only a name)."""
        self.port = port or free_udp_port()
        self.stats_path = tmp / f"bridge-{self.port}.json"
        self.log_path = tmp / f"bridge-{self.port}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            gyrovert("bridge", "--connect", connect or f"udpin:127.0.0.1:{self.port}",
                     "--stats-file", str(self.stats_path), "--status-interval-s", "1", *KERNEL, *extra),
            stdout=self._log, stderr=subprocess.STDOUT, env=ENV, cwd=ROOT)
        self._wait_bound()

    def _wait_bound(self) -> None:
        deadline = time.monotonic() + 60  # "start" comes once the kernel is loaded (seconds on a busy machine)
        while time.monotonic() < deadline:
            if "event=start" in self.log or " start " in self.log:
                return
            if self.proc.poll() is not None:
                raise RuntimeError(f"bridge exited early:\n{self.log}")
            time.sleep(0.05)
        raise RuntimeError(f"bridge did not start:\n{self.log}")

    @property
    def log(self) -> str:
        return self.log_path.read_text()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = -9
        self._log.close()
        return rc

    def stats(self) -> dict:
        return json.loads(self.stats_path.read_text())


def run_vfc(port: int, tmp: Path, *args: str, timeout: float = 120) -> dict:
    """Fly ``gyrovert vfc --mavlink udpout:127.0.0.1:PORT ARGS`` to the end; its JSON report."""
    report = tmp / f"vfc-{port}-{time.monotonic_ns()}.json"
    att_log = report.with_suffix(".att.csv")
    res = subprocess.run(gyrovert("vfc", "--mavlink", f"udpout:127.0.0.1:{port}", "--report-json", str(report),
                                  "--attitude-log", str(att_log), "--quiet", *args),
                         capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=timeout)
    if not report.exists():
        raise RuntimeError(f"vfc failed (rc {res.returncode}):\n{res.stdout}\n{res.stderr}")
    doc = json.loads(report.read_text())
    doc["_stdout"] = res.stdout
    doc["_attitude_log"] = str(att_log)
    return doc
