"""What `gyrovert bridge` costs on a companion computer: memory and CPU, compiled kernel or not.

    python benchmarks/bridge_cost.py [--duration-s 25] [--rates 200 1000] [--attitude-rate-hz 50]

For each estimator kernel (``--kernel numba``, the ``fast`` extra; and ``--kernel python``, the default) and
each IMU rate, a fresh bridge is started (``--attitude-rate-hz 50``: the default output), the virtual
flight controller in this process waits for its first heartbeat (kernel loaded), then streams RAW_IMU
in real time over UDP on 127.0.0.1. Measured from /proc: the bridge's resident memory (VmRSS) once
ready and before any sample, its peak (VmHWM) at the end, and its CPU time (user + system) per second
of flight after the first 5 s, in % of one core; the latency from an IMU sample sent to its ATTITUDE
back (p50, p99, ms). The start-up time (process start to first heartbeat)
is printed too. The machine's load average is printed beside the table: CPU figures of a shared machine
are upper bounds.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _proc_mem_mib(pid: int, key: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def measure(pure_python: bool, rate_hz: float, duration_s: float, attitude_rate_hz: float) -> dict:
    from gyrovert.sim.vfc.virtual_fc import VirtualFlightController, synthetic_source

    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("GYROVERT_PURE_PYTHON", None)
    if pure_python:
        env["GYROVERT_PURE_PYTHON"] = "1"
    source = synthetic_source("wobble", duration_s, rate_hz, seed=1)
    t_start = time.monotonic()
    bridge = subprocess.Popen([sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "bridge", "--connect",
                               f"udpin:127.0.0.1:{port}", "--attitude-rate-hz", str(attitude_rate_hz),
                               "--imu-rate-hz", str(rate_hz), "--status-interval-s", "0",
                               "--kernel", "python" if pure_python else "numba"],
                              env=env, cwd=ROOT, stderr=subprocess.DEVNULL)
    fc = VirtualFlightController(source, f"udpout:127.0.0.1:{port}", speedup=1.0, loop_rate_hz=2.0 * rate_hz,
                                 linger_s=0.3)
    if not fc.wait_for_gyrovert(300.0, alive=lambda: bridge.poll() is None):
        raise RuntimeError("the bridge did not answer")
    ready_s = time.monotonic() - t_start
    rss_ready = _proc_mem_mib(bridge.pid, "VmRSS")
    samples: list[tuple[float, float]] = []
    done = threading.Event()

    def monitor() -> None:
        while not done.wait(1.0):
            try:
                samples.append((time.monotonic(), _proc_cpu_s(bridge.pid)))
            except OSError:
                return

    th = threading.Thread(target=monitor, daemon=True)
    th.start()
    report = fc.run()
    done.set()
    th.join()
    rss_end, hwm = _proc_mem_mib(bridge.pid, "VmRSS"), _proc_mem_mib(bridge.pid, "VmHWM")
    bridge.send_signal(signal.SIGINT)
    bridge.wait(10)
    warm = [s for s in samples if s[0] - samples[0][0] >= 5.0]
    cpu = (warm[-1][1] - warm[0][1]) / (warm[-1][0] - warm[0][0]) if len(warm) > 1 else float("nan")
    import numpy as np

    lat = report.att_latency_s[np.isfinite(report.att_latency_s)] * 1e3
    p50, p99 = (float(np.percentile(lat, 50)), float(np.percentile(lat, 99))) if lat.size else (np.nan, np.nan)
    return {"kernel": "python" if pure_python else "numba", "rate_hz": rate_hz, "ready_s": ready_s, "p50": p50,
            "p99": p99,
            "rss_ready": rss_ready, "rss_end": rss_end, "hwm": hwm, "cpu": 100.0 * cpu,
            "imu_sent": report.counts.get("imu_sent", 0), "att_back": len(report.att_q)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration-s", type=float, default=25.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0])
    ap.add_argument("--attitude-rate-hz", type=float, default=50.0)
    args = ap.parse_args(argv)
    rows = [measure(pure, rate, args.duration_s, args.attitude_rate_hz)
            for pure in (False, True) for rate in args.rates]
    out = f"{args.attitude_rate_hz:g} Hz" if args.attitude_rate_hz else "one per IMU sample"
    print(f"\nbridge cost, RAW_IMU in real time for {args.duration_s:g} s, ATTITUDE {out} "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"  {'kernel':<8}{'IMU Hz':>8}{'ready s':>9}{'RSS ready MiB':>15}{'RSS end MiB':>13}{'peak MiB':>10}"
          f"{'CPU % core':>12}{'ATT back':>10}{'p50 ms':>8}{'p99 ms':>8}")
    for r in rows:
        print(f"  {r['kernel']:<8}{r['rate_hz']:>8g}{r['ready_s']:>9.1f}{r['rss_ready']:>15.1f}{r['rss_end']:>13.1f}"
              f"{r['hwm']:>10.1f}{r['cpu']:>12.1f}{r['att_back']:>10}{r['p50']:>8.2f}{r['p99']:>8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
