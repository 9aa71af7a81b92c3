"""Latency and CPU of the live bridge: IMU at 1 kHz in real time, every sample answered.

    python benchmarks/bridge_latency.py            # 60 s
    python benchmarks/bridge_latency.py --soak     # 10 minutes, and the bridge's memory over time

The virtual flight controller (this process) streams RAW_IMU at 1 kHz to ``gyrovert bridge`` (a
separate process, ``--attitude-rate-hz 0``: one ATTITUDE per IMU sample) over UDP on 127.0.0.1 and
times each sample from the moment it is sent to the moment its ATTITUDE_QUATERNION is back. The
bridge's CPU time comes from /proc (user + system), its memory from VmRSS. Beside it, in the same
run, the in-process cost of each stage (decode, filter step, encode) shows where the time goes.
Targets (issue 6): p99 < 2 ms, CPU < 30 % of one core, memory flat over the soak.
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

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

P99_TARGET_MS = 2.0
CPU_TARGET = 0.30


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _proc_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _stage_costs(n: int = 20000) -> dict[str, float]:
    """Microseconds per call of each stage, in this process (the same code the bridge runs)."""
    from gyrovert.estimator import ComplementaryFilter, ImuSample
    from gyrovert.mavlink_bridge.live import decode, encode
    from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser, pack

    tx, rx = new_parser(1, 1), new_parser(1, 191)
    frames = [pack(tx, mavlink.MAVLink_raw_imu_message(1_000_000 + 1000 * i, 5, -3, -1000, 1, 2, 3, 0, 0, 0, 0, 0))
              for i in range(n)]
    prof = decode.PROFILES["ardupilot"]
    t0 = time.perf_counter()
    msgs = [rx.parse_buffer(f)[0] for f in frames]
    t1 = time.perf_counter()
    readings = [decode.decode_imu(m, prof) for m in msgs]
    t_decoded = time.perf_counter()
    f = ComplementaryFilter()
    f.update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8))  # the first step loads (or compiles) numba's kernel
    f.reset()
    t2 = time.perf_counter()
    atts = [f.update_sample(ImuSample(r.time_us * 1e-6, r.gyro_rad_s, r.accel_m_s2)) for r in readings]
    t3 = time.perf_counter()
    for a in atts:
        encode.encode_attitude(rx, a, 1000)
        encode.encode_attitude_quaternion(rx, a, 1000)
    t4 = time.perf_counter()
    us = 1e6 / n
    return {"parse (pymavlink)": (t1 - t0) * us, "decode to SI": (t_decoded - t1) * us,
            f"filter step ({f.backend} kernel)": (t3 - t2) * us,
            "encode ATTITUDE + _QUATERNION": (t4 - t3) * us}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--soak", action="store_true", help="run 10 minutes and report the memory over time")
    ap.add_argument("--duration-s", type=float, default=None, help="flight length (default 60, soak 600)")
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    args = ap.parse_args(argv)
    duration = args.duration_s or (600.0 if args.soak else 60.0)

    from gyrovert.sim.vfc.virtual_fc import VirtualFlightController, synthetic_source

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    bridge = subprocess.Popen([sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "bridge", "--connect",
                               f"udpin:127.0.0.1:{port}", "--attitude-rate-hz", "0", "--imu-rate-hz",
                               str(args.rate_hz), "--status-interval-s", "0", "--log-format", "json",
                               "--kernel", "numba"],  # GYROVERT_PURE_PYTHON=1 still forces the Python kernel
                              env=env, cwd=ROOT, stderr=subprocess.DEVNULL)
    print(f"generating {duration:.0f} s of IMU at {args.rate_hz:g} Hz ...", flush=True)
    source = synthetic_source("wobble", duration, args.rate_hz, seed=1)
    fc = VirtualFlightController(source, f"udpout:127.0.0.1:{port}", speedup=1.0,
                                 loop_rate_hz=2.0 * args.rate_hz, linger_s=0.3)
    if not fc.wait_for_gyrovert(300.0, alive=lambda: bridge.poll() is None):  # its heartbeat: kernel ready
        print("the bridge did not answer", file=sys.stderr)
        return 1
    samples: list[tuple[float, float, float]] = []  # (wall, cpu s, rss MiB)
    done = threading.Event()

    def monitor():
        while not done.wait(1.0):
            try:
                samples.append((time.monotonic(), _proc_cpu_s(bridge.pid), _proc_rss_mib(bridge.pid)))
            except OSError:
                return

    th = threading.Thread(target=monitor, daemon=True)
    th.start()
    print(f"flying {duration:.0f} s in real time to the bridge (pid {bridge.pid}) ...", flush=True)
    report = fc.run()
    done.set()
    th.join()
    bridge.send_signal(signal.SIGINT)
    bridge.wait(10)

    lat = report.att_latency_s[np.isfinite(report.att_latency_s)] * 1e3
    warm = [s for s in samples if s[0] - samples[0][0] >= 5.0] if samples else []
    cpu = (warm[-1][1] - warm[0][1]) / (warm[-1][0] - warm[0][0]) if len(warm) > 1 else float("nan")
    sent = report.counts.get("imu_sent", 0)
    p50, p99, pmax = (np.percentile(lat, 50), np.percentile(lat, 99), lat.max()) if lat.size else (np.nan,) * 3
    from gyrovert import estimator

    print(f"\nestimator kernel: {estimator.backend()} (GYROVERT_PURE_PYTHON=1 for the Python one)")
    print(f"bridge latency, IMU {report.imu_rate_hz:g} Hz for {duration:.0f} s: {sent} RAW_IMU sent, "
          f"{lat.size} ATTITUDE_QUATERNION back ({100.0 * lat.size / max(sent, 1):.2f} %)")
    print(f"  {'measure':<34}{'value':>10}{'target':>10}{'ratio':>8}  ok")
    for label, value, target in (("latency p50 [ms]", p50, None), ("latency p99 [ms]", p99, P99_TARGET_MS),
                                 ("latency max [ms]", pmax, None), ("bridge CPU [% of one core]", 100 * cpu,
                                                                    100 * CPU_TARGET)):
        ok = "" if target is None else ("yes" if value < target else "NO")
        ratio = f"{value / target:.2f}" if target else ""
        tgt = f"{target:g}" if target else ""
        print(f"  {label:<34}{value:>10.3f}{tgt:>10}{ratio:>8}  {ok}")
    if warm:
        rss = np.array([s[2] for s in warm])
        mins = (np.array([s[0] for s in warm]) - warm[0][0]) / 60.0
        slope = float(np.polyfit(mins, rss, 1)[0]) if len(rss) > 2 else float("nan")
        print(f"  {'bridge RSS start / end [MiB]':<34}{rss[0]:>6.1f} / {rss[-1]:.1f}   max {rss.max():.1f}, "
              f"slope {slope * 1000:.1f} KiB/min")
        if args.soak:
            step = max(len(warm) // 10, 1)
            print("  RSS over the soak: " + ", ".join(f"{(s[0] - warm[0][0]) / 60:.0f} min {s[2]:.1f}"
                                                       for s in warm[::step]))
    print("\nin-process cost per IMU sample, the same code (us):")
    costs = _stage_costs()
    total = sum(costs.values())
    for name, us in costs.items():
        print(f"  {name:<34}{us:>8.1f}   {100 * us / total:>5.1f} %")
    print(f"  {'total':<34}{total:>8.1f}   -> at {args.rate_hz:g} Hz {total * args.rate_hz / 1e4:.1f} % of a core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
