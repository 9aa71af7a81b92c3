"""The fleet overview: which flights to look at first, as Markdown and a PNG (matplotlib).

The distributions of the difference from the autopilot's attitude (inclination RMS), the time the
accelerometer correction was gated off and vibration, over every log read; and the flights that stand
out most, each with the ``gyrovert replay`` command that shows its full report.

A flight stands out by how far its worst figure lies above the fleet's median, in units of the fleet's
spread (1.4826 x the median absolute deviation, the standard deviation for normal data, robust to the
outliers it is looking for). The spread is never taken below the figure's resolution (in ``FIGURES``),
so a fleet of near-identical flights does not turn a hundredth of a degree into a standout. Counts
(clipping events) span orders of magnitude and are compared as log10(1 + count), resolution a factor 2.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
from pathlib import Path

import numpy as np

# (derived figure, label, unit, resolution: the smallest spread that means something, on the scale compared)
FIGURES = (
    ("difference_inclination_rms_deg", "inclination difference from the autopilot, RMS", "deg", 0.1),
    ("difference_inclination_max_deg", "inclination difference from the autopilot, max", "deg", 0.5),
    ("gated_percent", "time with the accelerometer correction gated off", "%", 1.0),
    ("vibration_rms_m_s2", "vibration (own: RMS of the high-passed specific force, norm of x, y, z)", "m/s^2", 0.1),
    ("clip_events", "accelerometer clipping (autopilot's events, else own samples at the rail)", "events",
     math.log10(2)),
    ("gyro_bias_deg_s", "final gyro-bias estimate, magnitude", "deg/s", 0.05),
)
LOG_SCALE = ("clip_events",)
TOP = 10


def _norm3(row: dict, name: str) -> float | None:
    v = [row.get(f"{name}_{a}") for a in "xyz"]
    return float(math.sqrt(sum(x * x for x in v))) if all(x is not None for x in v) else None


def derived_figures(row: dict) -> dict[str, float | None]:
    """The overview's figures of one ``ok`` row."""
    clip = row.get("autopilot_clip_events")
    bias = _norm3(row, "final_gyro_bias_rad_s")
    return {
        "difference_inclination_rms_deg": row.get("difference_inclination_rms_deg"),
        "difference_inclination_max_deg": row.get("difference_inclination_max_deg"),
        "gated_percent": 100 * row["gated_fraction"] if row.get("gated_fraction") is not None else None,
        "vibration_rms_m_s2": _norm3(row, "vibration_rms_m_s2"),
        "clip_events": float(clip if clip is not None else row.get("clipped_samples") or 0),
        "gyro_bias_deg_s": math.degrees(bias) if bias is not None else None,
    }


def standouts(rows: list[dict], top: int = TOP) -> list[tuple[float, dict, str]]:
    """``(score, row, reason)`` of the ``top`` flights whose worst figure is furthest above the median."""
    figs = [derived_figures(r) for r in rows]
    scored = [(0.0, "", r) for r in rows]
    for key, label, unit, resolution in FIGURES:
        vals = np.array([f[key] if f[key] is not None else np.nan for f in figs], float)
        ok = np.isfinite(vals)
        if ok.sum() < 2:
            continue
        scale = np.log10(1 + np.maximum(vals, 0)) if key in LOG_SCALE else vals
        med = float(np.median(scale[ok]))
        spread = max(1.4826 * float(np.median(np.abs(scale[ok] - med))), resolution)
        for i in np.flatnonzero(ok):
            z = (scale[i] - med) / spread
            if z > scored[i][0]:
                reason = (f"{label}: {vals[i]:.3g} {unit} (fleet median {float(np.median(vals[ok])):.3g}, "
                          f"{z:.1f} spreads above)")
                scored[i] = (float(z), reason, rows[i])
    ranked = sorted(scored, key=lambda s: (-s[0], s[2]["path"]))
    return [(z, row, reason) for z, reason, row in ranked[:top] if z > 0]


def replay_command(path: str, settings_json: str | None, report_dir: str) -> str:
    """The ``gyrovert replay`` command that shows this log's report with the fleet run's settings."""
    from gyrovert.estimator import FilterParams

    from ..cli.filter_options import ALIASES

    args = ["gyrovert", "replay", path, "--report", report_dir]
    if settings_json:
        s = json.loads(settings_json)
        if s.get("imu"):
            args += ["--imu", str(s["imu"])]
        if s.get("boot") is not None:
            args += ["--boot", str(s["boot"])]
        if s.get("offline"):
            args.append("--offline")
        defaults = json.loads(json.dumps(dataclasses.asdict(FilterParams())))  # tuples as lists, as stored
        for name, value in s["params"].items():
            if name in defaults and value != defaults[name] and value is not None:
                flag = ALIASES.get(name, f"--{name.replace('_', '-')}")
                if isinstance(value, bool):
                    args.append(flag if value else f"--no-{name.replace('_', '-')}")
                elif isinstance(value, list):
                    args += [flag, *(repr(float(v)) for v in value)]
                else:
                    args += [flag, repr(value)]
    return shlex.join(args)


def shown_path(path: str) -> str:
    """A log's path as the overview shows it: relative to the current folder when inside it (shorter,
    and the replay command works from there), else as in the table (absolute)."""
    import os

    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def _dist_line(label: str, unit: str, vals: np.ndarray) -> str:
    if not vals.size:
        return f"| {label} | {unit} | 0 | - | - | - | - |"
    p50, p90 = np.percentile(vals, [50, 90])
    return f"| {label} | {unit} | {vals.size} | {vals.min():.3g} | {p50:.3g} | {p90:.3g} | {vals.max():.3g} |"


def _values(rows: list[dict], key: str) -> np.ndarray:
    v = [derived_figures(r)[key] for r in rows]
    return np.array([x for x in v if x is not None and math.isfinite(x)], float)


def markdown(all_rows: list[dict], settings_json: str | None, table_path: Path, png_path: Path) -> str:
    ok = [r for r in all_rows if r["status"] == "ok"]
    bad = sorted((r for r in all_rows if r["status"] in ("error", "failed")), key=lambda r: r["path"])
    copies = sum(r["status"] == "copy" for r in all_rows)
    hours = sum(r.get("duration_s") or 0 for r in ok) / 3600
    lines = [f"# gyrovert fleet: {len(all_rows)} logs", "",
             f"Table: `{shown_path(str(table_path))}`. Logs read: {len(ok)} ({hours:.2f} h of IMU data); unreadable: "
             f"{sum(r['status'] == 'error' for r in bad)}; failed on the cluster (run again): "
             f"{sum(r['status'] == 'failed' for r in bad)}; copies of another log: {copies}.", "",
             f"![fleet overview]({png_path.name})", "", "## Distributions", "",
             "| figure | unit | logs | min | median | 90th percentile | max |", "|---|---|---:|---:|---:|---:|---:|"]
    lines += [_dist_line(label, unit, _values(ok, key)) for key, label, unit, _ in FIGURES]
    lines += ["", f"## The {TOP} flights that stand out most", "",
              "Score: the flight's worst figure, in fleet spreads (1.4826 MAD) above the fleet median.", "",
              "| # | log | vehicle | duration [s] | score | why | report |", "|---:|---|---|---:|---:|---|---|"]
    for k, (z, row, reason) in enumerate(standouts(ok), 1):
        path = shown_path(row["path"])
        cmd = replay_command(path, settings_json, f"fleet_reports/{k:02d}_{Path(path).stem}")
        lines.append(f"| {k} | `{path}` | {row.get('vehicle_type')} | {row.get('duration_s') or 0:.1f} | "
                     f"{z:.1f} | {reason} | `{cmd}` |")
    if bad:
        lines += ["", "## Logs without figures", "", "| log | status | reason |", "|---|---|---|"]
        lines += [f"| `{shown_path(r['path'])}` | {r['status']} | {(r.get('error') or '').replace('|', '/')} |"
                  for r in bad]
    return "\n".join(lines) + "\n"


def plot(all_rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    ok = [r for r in all_rows if r["status"] == "ok"]
    panels = (("difference_inclination_rms_deg", "difference from the autopilot\n(inclination RMS, per log)", "deg"),
              ("gated_percent", "accelerometer correction gated off\n(share of the log's time)", "%"),
              ("vibration_rms_m_s2", "vibration (own, RMS of the high-passed\nspecific force, |xyz|)", "m/s^2"))
    fig, ax = plt.subplots(1, 4, figsize=(16, 4.4))
    for a, (key, title, unit) in zip(ax, panels, strict=False):
        vals = _values(ok, key)
        if vals.size:
            a.hist(vals, bins=max(5, min(40, int(np.sqrt(vals.size) * 2))), color="C0", alpha=0.8)
            a.plot(vals, np.zeros_like(vals), "|", color="k", ms=12, label="one log")
            a.axvline(np.median(vals), color="C3", lw=1, ls="--", label=f"median {np.median(vals):.3g}")
            a.legend(fontsize=8)
        a.set_xlabel(f"[{unit}]")
        a.set_ylabel("logs")
        a.yaxis.set_major_locator(MaxNLocator(integer=True))
        a.set_title(title, fontsize=9)
        a.grid(alpha=0.3)
    figs = [derived_figures(r) for r in ok]
    x = [f["gated_percent"] for f in figs]
    y = [f["difference_inclination_rms_deg"] for f in figs]
    pts = [(xi, yi, r) for xi, yi, r in zip(x, y, ok, strict=True) if xi is not None and yi is not None]
    a = ax[3]
    a.scatter([p[0] for p in pts], [p[1] for p in pts], s=18, color="C0")
    x_mid = (min(p[0] for p in pts) + max(p[0] for p in pts)) / 2 if pts else 0.0
    for _z, row, _ in standouts(ok, top=5):
        for xi, yi, r in pts:
            if r is row:
                right = xi > x_mid
                a.annotate(Path(r["path"]).name, (xi, yi), fontsize=7, xytext=(-4 if right else 4, 4),
                           textcoords="offset points", ha="right" if right else "left")
    a.set_xlabel("gated [%]")
    a.set_ylabel("inclination RMS difference [deg]")
    a.set_title("per log with a reference attitude\n(the 5 that stand out most named)", fontsize=9)
    a.grid(alpha=0.3)
    fig.suptitle(f"gyrovert fleet: {len(ok)} logs read of {len(all_rows)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_overview(all_rows: list[dict], settings_json: str | None, table_path: Path, md_path: Path,
                   png_path: Path) -> None:
    plot(all_rows, png_path)
    md_path.write_text(markdown(all_rows, settings_json, table_path, png_path))
