"""One log replayed: the estimate, its comparison with the autopilot, and the report files.

:func:`replay_log` runs the estimator over a :class:`LogRead` (passing the log's airspeed and NED
velocity as aiding when the estimator accepts them) and summarises: RMS and maximum roll, pitch and
inclination difference from the autopilot's attitude, the same for accelerometer-only tilt, time with
the accelerometer correction off (gated), vibration and clipping. :func:`write_report` writes
``summary.json``, ``summary.md`` and ``attitude.png`` into a folder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gyrovert.mavlink_bridge.files.jsonio import json_ready, write_json
from gyrovert.mavlink_bridge.logs.common import LogRead

from .compare import difference_series, interpolate_quaternions, summarise_differences, vibration_summary

__all__ = ["Replay", "replay_log", "write_report", "markdown_summary", "summary_table"]


@dataclass
class Replay:
    log: LogRead
    estimate: object
    """The estimator's :class:`~estimator.Estimate`."""
    q_accel: np.ndarray
    """(N, 4) accelerometer-only tilt (heading 0), per IMU sample."""
    gated: np.ndarray
    """(N,) True where the accelerometer correction was not applied."""
    diff: dict[str, np.ndarray] | None
    diff_accel: dict[str, np.ndarray] | None
    t_ref_matched: np.ndarray | None
    summary: dict


def _aiding_kwargs(log: LogRead) -> tuple[dict, list[str]]:
    """The log's airspeed and NED velocity as the estimator's aiding keywords, where the log has them."""
    kwargs = {}
    for key, values in (("airspeed_m_s", log.imu.airspeed_m_s), ("vel_ned_m_s", log.imu.vel_ned_m_s)):
        if values is not None and np.isfinite(values).any():
            kwargs[key] = values
    return kwargs, list(kwargs)


def replay_log(log: LogRead, params=None, offline: bool = False, heading=None, heading_notes=()) -> Replay:
    """Run the estimator over the log (``offline``: the forward-backward estimate, when the estimator
    has one) and compare it with the log's reference. ``heading``: HeadingParams to take the heading from
    the log's magnetometer (None: gyro and GNSS only)."""
    from gyrovert.estimator import FilterParams, Status, accel_tilt_quaternion_array, estimate, estimate_offline

    from ..live.decode import with_velocity_source
    from .heading_report import apply_heading, heading_summary

    params = with_velocity_source(params if params is not None else FilterParams(), log.velocity_source)
    t = log.imu.t_s
    kwargs, aiding_used = _aiding_kwargs(log)
    est = (estimate_offline if offline else estimate)(t, log.imu.gyro_rad_s, log.imu.accel_m_s2, params, **kwargs)
    est = apply_heading(log, est, heading)
    q_acc = accel_tilt_quaternion_array(log.imu.accel_m_s2)
    gated = (est.status & Status.GATED) > 0
    dt = np.diff(t, prepend=t[0]) if len(t) else np.zeros(0)
    dt = np.where((dt > 0) & (dt <= params.max_gap_s), dt, 0.0)
    summary: dict = {
        "log": log.path,
        "format": log.format,
        "autopilot": log.autopilot,
        "imu": log.imu_source,
        "imu_instances": log.imu_instances,
        "samples": len(t),
        "imu_rate_hz": log.imu_rate_hz,
        "duration_s": log.duration_s,
        "t_first_s": float(t[0]) if len(t) else None,
        "read": log.counts.records,
        "skipped": log.counts.skipped,
        "skipped_total": sum(log.counts.skipped.values()),
        "notes": log.counts.notes,
        "tau_s": params.resolved_tau_s,
        "tau_median_s": float(np.median(est.tau_s)) if len(t) else params.resolved_tau_s,
        "predicted_tilt_sigma_deg": math.degrees(params.predicted_tilt_sigma_rad),
        "imu_delay_s": params.imu_delay_s,
        "latitude_deg": params.latitude_deg,  # None: a flat, non-rotating Earth
        "filter": "plain" if params.plain else "gated",
        "mode": "offline" if offline else "online",
        "aiding_available": [k for k, v in (("airspeed_m_s", log.imu.airspeed_m_s),
                                            ("vel_ned_m_s", log.imu.vel_ned_m_s))
                             if v is not None and np.isfinite(v).any()],
        "aiding_used": aiding_used,
        "filter_samples_skipped": est.final_state.samples_skipped,
        "filter_resets": est.final_state.resets,
        "gated_s": float(np.sum(dt[gated])),
        "gated_fraction": float(np.sum(dt[gated]) / max(np.sum(dt), 1e-12)),
        "at_rest_s": float(np.sum(dt[(est.status & Status.AT_REST) > 0])),
        "aided_samples": int(np.count_nonzero(est.status & (Status.AIDED_AIRSPEED | Status.AIDED_VELOCITY))),
        "final_gyro_bias_rad_s": [float(v) for v in est.gyro_bias_rad_s[-1]] if len(t) else None,
    }
    summary.update(vibration_summary(t, log.imu.accel_m_s2, log.vibration))
    diff = diff_acc = t_matched = None
    ref = log.reference
    if ref is not None and len(ref):
        max_step = max(2.5 / log.imu_rate_hz if math.isfinite(log.imu_rate_hz) else 0.5, 0.05)
        q_at, valid = interpolate_quaternions(t, est.q, ref.t_s, max_step_s=max(max_step, params.max_gap_s))
        q_acc_at, valid_a = interpolate_quaternions(t, q_acc, ref.t_s, max_step_s=max(max_step, params.max_gap_s))
        valid &= valid_a & np.all(np.isfinite(ref.q), axis=1)
        diff = difference_series(q_at[valid], ref.q[valid])
        diff_acc = difference_series(q_acc_at[valid], ref.q[valid])
        t_matched = ref.t_s[valid]
        summary["reference"] = ref.source
        summary["reference_samples_compared"] = int(valid.sum())
        summary["heading"] = heading_summary(log, est, list(heading_notes), q_at[valid], ref.q[valid])
        summary["difference"] = summarise_differences(diff)
        summary["difference_accel_only"] = summarise_differences(diff_acc)
        for name, alt in log.alternatives.items():
            qa, va = interpolate_quaternions(alt.t_s, alt.q, ref.t_s, max_step_s=1.0)
            va &= np.all(np.isfinite(ref.q), axis=1)
            summary.setdefault("reference_vs_alternatives", {})[name] = summarise_differences(
                difference_series(qa[va], ref.q[va]))
    else:
        summary["reference"] = None
        summary["heading"] = heading_summary(log, est, list(heading_notes))
    return Replay(log, est, q_acc, gated, diff, diff_acc, t_matched, json_ready(summary))


def markdown_summary(s: dict) -> str:
    lines = [f"# gyrovert replay: {Path(s['log']).name}", "",
             f"- log: `{s['log']}` ({s['format']}, {s['autopilot']})",
             f"- IMU: {s['imu']}; {s['samples']} samples at {s['imu_rate_hz'] or float('nan'):.1f} Hz over "
             f"{s['duration_s']:.1f} s (instances in the log: {s['imu_instances']})",
             f"- filter: {s['filter']}, {s['mode']}, median tau {s['tau_median_s']:.3g} s; "
             f"aiding used: {', '.join(s['aiding_used']) or 'none'} "
             f"(in the log: {', '.join(s['aiding_available']) or 'none'})",
             f"- accelerometer correction off (gated): {s['gated_s']:.1f} s ({100 * s['gated_fraction']:.1f} %)",
             f"- filter skipped {s['filter_samples_skipped']} samples, {s['filter_resets']} resets",
             f"- read: {', '.join(f'{n} {k}' for k, n in s['read'].items())}"]
    lines.append(f"- skipped: {', '.join(f'{n} {k}' for k, n in s['skipped'].items()) or 'none'}")
    for note in s["notes"]:
        lines.append(f"- note: {note}")
    vib = s.get("vibration_rms_m_s2")
    if vib:
        lines.append(f"- vibration (own, from the logged samples): RMS {vib[0]:.2f}, {vib[1]:.2f}, {vib[2]:.2f} m/s^2 "
                     f"(x, y, z); samples at the 16 g rail: {s['clipped_samples']}")
    if "autopilot_vibration_max_m_s2" in s:
        v = s["autopilot_vibration_max_m_s2"]
        m = s["autopilot_vibration_mean_m_s2"]
        lines.append(f"- vibration (autopilot): mean {m[0]:.1f}, {m[1]:.1f}, {m[2]:.1f}, max {v[0]:.1f}, {v[1]:.1f}, "
                     f"{v[2]:.1f} m/s^2; clipping events {s['autopilot_clip_events']}")
    if s.get("reference"):
        d, a = s["difference"], s["difference_accel_only"]
        lines += ["", f"## Difference from the autopilot's attitude ({s['reference']}, "
                      f"{s['reference_samples_compared']} samples)", "",
                  "| estimate | roll RMS [deg] | roll max | pitch RMS | pitch max | inclination RMS "
                  "| inclination max |",
                  "|---|---:|---:|---:|---:|---:|---:|"]

        def row(label, x):
            return (f"| {label} | {x['roll_rms_deg']:.2f} | {x['roll_max_deg']:.2f} | {x['pitch_rms_deg']:.2f} | "
                    f"{x['pitch_max_deg']:.2f} | {x['inclination_rms_deg']:.2f} | {x['inclination_max_deg']:.2f} |")

        lines += [row("gyrovert", d), row("accelerometer only", a)]
        for name, x in (s.get("reference_vs_alternatives") or {}).items():
            lines.append(row(f"{name} (the log's own)", x))
    else:
        lines += ["", "No reference attitude in this log."]
    if s.get("score"):
        sc = s["score"]
        lines += ["", f"## Inclination error against {s['reference']} ({sc['samples_scored']} samples scored)", "",
                  "| estimator | RMSE [deg] | max [deg] |", "|---|---:|---:|"]
        for key, label in (("gyrovert", "gyrovert"), ("accel_only", "accelerometer only")):
            x = sc[key]
            lines.append(f"| {label} | {_fmt(x['inclination_rmse_deg'])} | {_fmt(x['inclination_max_deg'])} |")
        if sc.get("gyro_delay_s") is not None:
            d = sc["gyro_delay_s"]
            declared = s.get("imu_delay_s") or 0.0
            lines += ["", f"The gyro lags this reference by {d * 1e3:.2f} ms (measured from the gyro alone, "
                          f"`metrics.gyro_delay_s`); declared: {declared * 1e3:.2f} ms. To take it out of the "
                          f"estimate: `--imu-delay-s {max(d, 0.0):.6g}`."]
    return "\n".join(lines) + "\n"


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


PLOT_COLOURS = {"gyrovert": "C0", "autopilot": "C1", "accel_only": "0.7", "roll": "tab:purple",
                "pitch": "tab:brown", "inclination": "k", "x": "tab:red", "y": "tab:green", "z": "tab:blue"}
"""One colour per meaning in every panel of attitude.png (estimators, difference components, axes)."""


def _legend(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)


def _plot(r: Replay, path: Path) -> None:
    """attitude.png: roll and pitch (gyrovert, the autopilot, the accelerometer alone), their difference,
    the filter's time constant with the gate, and the gyro bias. The time constant is shown rather than
    the per-sample accelerometer weight, which is a comb of spikes when the correction comes once per
    aiding interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gyrovert.estimator.quaternion import to_euler_array

    c = PLOT_COLOURS
    e, log = r.estimate, r.log
    t0 = log.imu.t_s[0] if len(log.imu) else 0.0
    t = log.imu.t_s - t0
    roll_a, pitch_a, _ = to_euler_array(r.q_accel)
    fig, ax = plt.subplots(5, 1, figsize=(13, 13), sharex=True,
                           gridspec_kw={"height_ratios": [3, 3, 2, 1.5, 2]})
    ref = log.reference
    if ref is not None and len(ref):
        rr, rp, _ = to_euler_array(ref.q)
    for k, (name, est_v, acc_v) in enumerate((("roll", e.roll_rad, roll_a), ("pitch", e.pitch_rad, pitch_a))):
        ax[k].plot(t, np.degrees(acc_v), color=c["accel_only"], lw=0.6, label="accelerometer only")
        if ref is not None and len(ref):
            ax[k].plot(ref.t_s - t0, np.degrees(rr if k == 0 else rp), color=c["autopilot"], lw=1.2,
                       label=f"autopilot ({ref.source.split(':')[0]})")
        ax[k].plot(t, np.degrees(est_v), color=c["gyrovert"], lw=0.9, label="gyrovert")
        ax[k].set_ylabel(f"{name} [deg]")
    if r.diff is not None:
        for key in ("roll", "pitch", "inclination"):
            ax[2].plot(r.t_ref_matched - t0, r.diff[f"{key}_deg"], color=c[key], lw=0.8, label=key)
    ax[2].set_ylabel("gyrovert - autopilot [deg]")
    ax[3].plot(t, e.tau_s, color=c["gyrovert"], lw=0.9, label="time constant tau")
    ax[3].fill_between(t, 0, 1, where=r.gated, color="C3", alpha=0.25, step="mid",
                       transform=ax[3].get_xaxis_transform(), label="gated: gyro only")
    ax[3].set_ylabel("tau [s]")
    for k, axis in enumerate("xyz"):
        ax[4].plot(t, np.degrees(e.gyro_bias_rad_s[:, k]), color=c[axis], lw=0.9, label=f"bias {axis}")
    ax[4].set_ylabel("gyro bias [deg/s]")
    ax[4].set_xlabel(f"time since the first IMU sample [s] (log time {t0:.1f} s since boot)")
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            _legend(a)
    s = r.summary
    title = f"{Path(log.path).name}: {log.autopilot}, {s['samples']} samples at {s['imu_rate_hz'] or 0:.0f} Hz"
    if s.get("difference"):
        d = s["difference"]
        title += (f"\nvs autopilot: roll RMS {d['roll_rms_deg']:.2f} deg, pitch RMS {d['pitch_rms_deg']:.2f} deg, "
                  f"inclination RMS {d['inclination_rms_deg']:.2f} deg")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(r: Replay, folder: str | Path) -> dict[str, Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"json": folder / "summary.json", "markdown": folder / "summary.md", "png": folder / "attitude.png"}
    write_json(paths["json"], r.summary)
    paths["markdown"].write_text(markdown_summary(r.summary))
    _plot(r, paths["png"])
    if getattr(r.estimate, "heading", None) is not None:
        from .heading_report import plot_heading

        paths["heading_png"] = folder / "heading.png"
        plot_heading(r, paths["heading_png"])
    return paths


def summary_table(summaries: list[dict]) -> str:
    """One Markdown row per log: the differences from the autopilot, gating, vibration."""
    lines = ["| log | autopilot | IMU rate [Hz] | duration [s] | roll RMS [deg] | pitch RMS [deg] | "
             "inclination RMS [deg] | inclination max [deg] | gated [%] | clip events | error |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for s in summaries:
        if "error" in s:
            lines.append(f"| {Path(s['log']).name} | | | | | | | | | | {s['error']} |")
            continue
        d = s.get("difference") or {}

        def f(key, d=d):
            v = d.get(key)
            return f"{v:.2f}" if v is not None else "-"

        lines.append(f"| {Path(s['log']).name} | {s['autopilot']} | {s['imu_rate_hz'] or 0:.1f} | "
                     f"{s['duration_s']:.1f} | "
                     f"{f('roll_rms_deg')} | {f('pitch_rms_deg')} | {f('inclination_rms_deg')} | "
                     f"{f('inclination_max_deg')} | {100 * s['gated_fraction']:.1f} | "
                     f"{s.get('autopilot_clip_events', s.get('clipped_samples', 0))} | |")
    return "\n".join(lines) + "\n"
