"""Does what ``gyrovert tune --write-config`` writes help the filter that reads it? Inclination RMSE (deg).

For each record: ``tune``'s analysis on its auto-detected still segment, the config text it writes, read
back as ``replay --config`` reads it, the gated filter run with and without it, scored against the
record's reference. Records: the 10 BROAD trials in ../shared/data/broad (each starts still; motion
capture; CC-BY-4.0, Laidig et al., Data 6(7):72, 2021) split into a TUNE half and a CHECK half, and the
shipped logs that have a still segment (autopilot's attitude as reference).

    .venv/bin/python benchmarks/tune_config.py [--variants]

Columns: no_config (the default gated filter), old_config (what tune wrote before: the noise figures, which
raise the adaptive tau's lower bound to tau*), new_config (what it writes now, read back from its text).
--variants adds: the turn-on bias of the previous record (a wrong power-up) and rest thresholds at 5 sigma.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from gyrovert.estimator import FilterParams, estimate  # noqa: E402
from gyrovert.mavlink_bridge.analysis.noise import analyse, config_text  # noqa: E402
from gyrovert.mavlink_bridge.analysis.scoring import score_against_reference  # noqa: E402
from gyrovert.mavlink_bridge.cli.filter_options import load_filter_config  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "broad"
# The project's split (README, "Accuracy"): the five trials the filter was first built on are the TUNE half.
TUNE_HALF = ["01_undisturbed_slow_rotation_A", "06_undisturbed_fast_rotation_A", "15_undisturbed_fast_translation_A",
             "21_undisturbed_fast_combined", "24_disturbed_tapping_A"]
CHECK_HALF = ["04_undisturbed_slow_rotation_with_breaks_A", "10_undisturbed_slow_translation_A",
              "26_disturbed_phone_vibration_A", "28_disturbed_stationary_magnet_A", "32_disturbed_attached_magnet_1cm"]
SHIPPED = ["flight_logs/px4/sample.ulg", "flight_logs/ardupilot/arducopter_hexa_gentle.bin"]


def _records():
    from gyrovert.mavlink_bridge.files.broad import load_broad_trial
    from gyrovert.mavlink_bridge.logs import read_log

    for half, names in (("TUNE", TUNE_HALF), ("CHECK", CHECK_HALF)):
        for name in names:
            path = DATA / f"{name}.mat"
            if not path.exists():
                print(f"skip {name}: {path} not found")
                continue
            tr = load_broad_trial(path)
            yield half, name, tr.imu, (tr.imu.t_s, tr.q_ref, tr.movement)
    for rel in SHIPPED:
        log = read_log(ROOT / rel)
        ref = (log.reference.t_s, log.reference.q, None) if log.reference is not None else None
        yield "shipped", Path(rel).name, log.imu, ref


def _score(imu, ref, params: FilterParams) -> float:
    est = estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, params, airspeed_m_s=imu.airspeed_m_s,
                   vel_ned_m_s=imu.vel_ned_m_s)
    t_ref, q_ref, scored = ref
    return score_against_reference(est.t_s, est.q, imu.accel_m_s2, t_ref, q_ref, scored)["gyrovert"][
        "inclination_rmse_deg"]


def _config_params(text: str) -> FilterParams:
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    try:
        return FilterParams(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in load_filter_config(Path(fh.name)).items()})
    finally:
        Path(fh.name).unlink()


_prev_bias = [0.0, 0.0, 0.0]


def main() -> int:
    variants = "--variants" in sys.argv
    rows = []
    t0 = time.perf_counter()
    for half, name, imu, ref in _records():
        try:
            res = analyse(imu, None, None, 9.80665).summary
        except ValueError as exc:
            print(f"{name}: tune: {exc}")
            continue
        cfg = _config_params(config_text(res, name))
        arw, vrw = res["tilt_arw_rad_sqrt_s"], res["tilt_vrw_m_s_sqrt_s"]
        row = {"half": half, "name": name, "tau_star_s": res["tau_s"], "still_s": res["segment"]["duration_s"],
               "no_config": _score(imu, ref, FilterParams()),
               "old_config": _score(imu, ref, FilterParams(gyro_arw_rad_sqrt_s=arw, accel_vrw_m_s_sqrt_s=vrw)),
               "new_config": _score(imu, ref, cfg)}
        if variants:
            rate = res["sample_rate_hz"]
            sg = max(res["gyro_arw_rad_sqrt_s"]) * rate ** 0.5
            sa = max(res["accel_vrw_m_s_sqrt_s"]) * rate ** 0.5
            row["sig_g"], row["sig_a"] = sg, sa
            row["rest5"] = _score(imu, ref, FilterParams(rest_gyro_threshold_rad_s=5 * sg,
                                                         rest_accel_threshold_m_s2=5 * sa))
            row["bias_cross"] = _score(imu, ref, FilterParams(initial_gyro_bias_rad_s=tuple(_prev_bias)))
            _prev_bias[:] = res["gyro_bias_rad_s"]
        rows.append(row)
        print(f"  {half:<8}{name:<46} done", file=sys.stderr)
    keys = [k for k in rows[0] if k not in ("half", "name")] if rows else []
    print(f"| half | record | {' | '.join(keys)} |")
    print("|---|---|" + "---:|" * len(keys))
    for r in rows:
        print(f"| {r['half']} | {r['name']} | " + " | ".join(f"{r[k]:.3g}" for k in keys) + " |")
    for half in ("TUNE", "CHECK", "shipped"):
        sel = [r for r in rows if r["half"] == half]
        if sel:
            print(f"| {half} | mean | " + " | ".join(f"{np.mean([r[k] for r in sel]):.3g}" for k in keys) + " |")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
