"""Every link fault, one row each: does the bridge keep running, stay finite, and how fast does it recover?

    python benchmarks/bridge_faults.py [--flight turns]

For each fault the virtual flight controller (``gyrovert vfc``, the wobble flight: 10 s at 200 Hz, played
2x faster than real time) streams to a fresh ``gyrovert bridge`` process on 127.0.0.1; the fault is active
from 4 s to 6 s of flight time (a reboot: silent from 5.7 s, then time_usec restarts at 0). Columns:
the bridge's exit code after SIGTERM (0: it was still running and stopped cleanly), how many ATTITUDE
messages arrived during the fault and how many were non-finite, the flight time from the end of the
fault to the first ATTITUDE and to the error staying below 2 degrees for good, the largest error after
that, and the bridge's own counter that shows it saw the fault. The same flight without a fault is the
first row.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
START, END, FLIGHT = 4.0, 6.0, 10.0
THRESHOLD_DEG = 2.0
WINDOW = ["--fault-window", str(START), str(END)]
FAULTS = {
    "none": [],
    "loss 30 %": ["--loss", "0.3", *WINDOW],
    "duplicates 30 %": ["--duplicate", "0.3", *WINDOW],
    "reordering 30 %": ["--reorder", "0.3", *WINDOW],
    "garbage 50 %": ["--garbage", "0.5", *WINDOW],
    "bad CRC 30 %": ["--bad-crc", "0.3", *WINDOW],
    "all of the above": ["--loss", "0.2", "--duplicate", "0.2", "--reorder", "0.2", "--garbage", "0.3",
                         "--bad-crc", "0.2", *WINDOW],
    "reboot": ["--reboot-at", str(END - 0.3)],
    "link outage 2 s": ["--outage", str(START), str(END)],
}


def _evidence(stats: dict) -> str:
    ts, c = stats["timestamps"], stats["counts"]
    parts = [f"{k} {v}" for k, v in (("lost", ts["lost"]), ("dup", ts["duplicates"]), ("ooo", ts["out_of_order"]),
                                     ("crc", c.get("bad_crc", 0)),
                                     ("junk", c.get("garbage_bytes", 0) + c.get("bad_frames", 0)
                                      + c.get("truncated_frames", 0)),
                                     ("reboot", ts["reboots"]), ("gap", ts["gaps"])) if v]
    return ", ".join(parts) or "-"


def run_one(name: str, args: list[str], tmp: Path, flight: str) -> dict:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    stats_path = tmp / f"{port}.json"
    bridge = subprocess.Popen([sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "bridge", "--connect",
                               f"udpin:127.0.0.1:{port}", "--stats-file", str(stats_path), "--status-interval-s", "1"],
                              env=ENV, cwd=ROOT, stderr=subprocess.DEVNULL)
    time.sleep(0.8)
    att_log = tmp / f"{port}.att.csv"
    subprocess.run([sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "vfc", "--mavlink", f"udpout:127.0.0.1:{port}",
                    "--synthetic", flight, "--duration-s", str(FLIGHT), "--speedup", "2", "--seed", "5",
                    "--quiet", "--attitude-log", str(att_log), *args], env=ENV, cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    alive = bridge.poll() is None
    bridge.send_signal(signal.SIGTERM)
    rc = bridge.wait(15)
    d = np.loadtxt(att_log, delimiter=",", skiprows=1, ndmin=2)
    t, err = d[:, 0], d[:, 5]
    finite = np.all(np.isfinite(d[:, 1:6]), axis=1)
    end = END if args else START
    during = (t >= START) & (t < END)
    after = t >= end
    first = float(t[after].min() - end) if after.any() else float("nan")
    bad = np.flatnonzero(after & ~(err < THRESHOLD_DEG))
    recovered_at = float(t[bad[-1] + 1] - end) if len(bad) and bad[-1] + 1 < len(t) else (0.0 if not len(bad) else
                                                                                          float("nan"))
    recovered_at = max(recovered_at, first)
    settled = t >= end + max(recovered_at, 0.0)
    return {"fault": name, "alive": alive, "rc": rc, "during": int(during.sum()), "nonfinite": int((~finite).sum()),
            "first_s": first, "recovered_s": recovered_at,
            "max_after_deg": float(err[settled].max()) if settled.any() else float("nan"),
            "evidence": _evidence(json.loads(stats_path.read_text()))}


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flight", choices=("wobble", "turns"), default="wobble",
                    help="wobble: a hovering multirotor; turns: a plane in S-turns (the faults hit mid-turn)")
    flight = ap.parse_args(argv).flight
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in FAULTS.items():
            rows.append(run_one(name, args, Path(tmp), flight))
            print(f"  ... {name}", file=sys.stderr, flush=True)
    print(f"{flight} flight, 200 Hz RAW_IMU, ATTITUDE at 50 Hz; fault from {START:g} to {END:g} s of flight time")
    print(f"{'fault':<18}{'running':>8}{'exit':>5}{'att in fault':>13}{'non-finite':>11}{'first att':>10}"
          f"{'< 2 deg':>9}{'max after':>10}  bridge saw")
    for r in rows:
        print(f"{r['fault']:<18}{'yes' if r['alive'] else 'NO':>8}{r['rc']:>5}{r['during']:>13}{r['nonfinite']:>11}"
              f"{r['first_s']:>9.3f}s{r['recovered_s']:>8.3f}s{r['max_after_deg']:>9.2f}°  {r['evidence']}")
    print("first att / < 2 deg: flight time from the end of the fault to the first ATTITUDE, and until the error "
          "stays below 2 degrees")
    return 0


if __name__ == "__main__":
    sys.exit(main())
