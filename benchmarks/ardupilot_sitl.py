"""ArduPilot SITL: tilt against the simulator's own truth, gyrovert next to ArduPilot's EKF3 and the IMU-only
references, all on the same samples in this one process.

The two tlogs of ../shared/data/ardupilot_sitl (ArduPlane banked turns, ArduCopter aggressive flight) are read
as ``gyrovert replay`` reads them (GNSS velocity; VFR_HUD airspeed for the plane only: a rotorcraft's is an
estimate). The truth is SIM_STATE, EKF3 is the ATTITUDE of the same burst, both at the time of the burst's
HIGHRES_IMU (:mod:`gyrovert.sim.bench.sitl_truth`). Two windows: the whole record from 5 s after the first IMU
sample, and from 10 s (after EKF3's own initialisation, the fair one for it).

    .venv/bin/python benchmarks/ardupilot_sitl.py
Needs the bench extra for VQF and Fusion (pip install -e '.[bench]'); they are reported as unavailable without it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gyrovert.estimator import FilterParams, estimate, estimate_offline, metrics  # noqa: E402
from gyrovert.mavlink_bridge.live.decode import with_velocity_source  # noqa: E402
from gyrovert.mavlink_bridge.logs import read_log  # noqa: E402
from gyrovert.sim.bench.references import UnavailableError, run_reference  # noqa: E402
from gyrovert.sim.bench.sitl_truth import read_sitl_truth  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "ardupilot_sitl"
LOGS = ["arduplane_sitl_turns_short.tlog", "arducopter_sitl_moderate.tlog"]
WINDOWS_S = (5.0, 10.0)


def _estimates(log) -> dict:
    imu = log.imu
    aid = {"vel_ned_m_s": imu.vel_ned_m_s, "airspeed_m_s": imu.airspeed_m_s}
    params = with_velocity_source(FilterParams(), log.velocity_source)  # as gyrovert replay does
    out = {
        "gyrovert aided": lambda: estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, params, **aid).q,
        "gyrovert aided --offline": lambda: estimate_offline(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, params,
                                                             **aid).q,
        "gyrovert unaided": lambda: estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, FilterParams()).q,
    }
    for name in ("vqf", "fusion"):
        out[name] = (lambda n=name: run_reference(n, imu.t_s, imu.gyro_rad_s, imu.accel_m_s2))
    return out


def main() -> int:
    if not DATA.is_dir():
        print(f"no SITL data at {DATA}: nothing to measure")
        return 1
    for name in LOGS:
        path = DATA / name
        log = read_log(path)
        truth = read_sitl_truth(path)
        t = log.imu.t_s
        i = np.clip(np.searchsorted(t, truth.t_s), 0, len(t) - 1)
        rows = {"ArduPilot EKF3 (ATTITUDE)": truth.q_ekf}
        for label, run in _estimates(log).items():
            try:
                rows[label] = run()[i]
            except UnavailableError as exc:
                print(f"  {label}: unavailable ({exc})")
        print(f"\n{name}: {len(t)} IMU samples, {len(truth.t_s)} truth pairs")
        print("| estimator | " + " | ".join(f"tilt RMSE / max from {w:.0f} s [deg]" for w in WINDOWS_S) + " |")
        print("|---|" + "---|" * len(WINDOWS_S))
        for label, q in rows.items():
            cells = []
            for w in WINDOWS_S:
                ok = (truth.t_s >= t[0] + w) & np.isfinite(truth.q_ekf[:, 0])
                e = np.degrees(metrics.inclination_error_rad(q[ok], truth.q_true[ok]))
                cells.append(f"{np.sqrt(np.mean(e ** 2)):.3f} / {e.max():.2f}")
            print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
