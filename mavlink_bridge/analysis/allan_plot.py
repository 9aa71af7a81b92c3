"""The Allan-deviation figure of ``gyrovert tune``: log-log curves, error bands and the fitted slopes.

matplotlib is imported here only (headless ``Agg`` backend), so nothing else pays for it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gyrovert.estimator.allan import BIAS_INSTABILITY_FACTOR, AxisNoise
from gyrovert.estimator.imu_noise import ImuNoise

_COLOURS = ("tab:red", "tab:green", "tab:blue")


def _draw_sensor(ax, axes: tuple[AxisNoise, AxisNoise, AxisNoise], unit: str, white_label: str,
                 white_unit: str) -> None:
    tau_all = np.concatenate([a.curve.tau_s for a in axes])
    span = np.logspace(np.log10(tau_all.min()), np.log10(tau_all.max()), 50)
    for name, a, colour in zip("xyz", axes, _COLOURS, strict=True):
        c = a.curve
        ok = c.reliable
        ax.fill_between(c.tau_s, c.ci_low, c.ci_high, color=colour, alpha=0.15, linewidth=0)
        ax.loglog(c.tau_s[ok], c.adev[ok], "-", color=colour, label=f"{name}")
        if (~ok).any():
            first_bad = np.flatnonzero(~ok)[0]
            sel = slice(max(first_bad - 1, 0), None)
            ax.loglog(c.tau_s[sel], c.adev[sel], ":", color=colour)
        w, b, k = a.white, a.bias_instability, a.random_walk
        if np.isfinite(w.value):
            ax.loglog(span, w.value / np.sqrt(span), "--", color=colour, linewidth=0.8,
                      label=f"{name} {white_label} {'<' if w.upper_bound else ''}{w.value:.3g} {white_unit} (-1/2)")
            ax.plot([1.0], [w.value], "o", color=colour, markersize=4)
        if np.isfinite(b.value):
            ax.axhline(BIAS_INSTABILITY_FACTOR * b.value, color=colour, linestyle="-.", linewidth=0.8,
                       label=f"{name} B {'<' if b.upper_bound else ''}{b.value:.3g} {unit} (0.664 B)")
        if np.isfinite(k.value) and not k.upper_bound:
            ax.loglog(span, k.value * np.sqrt(span / 3.0), linestyle=(0, (1, 2)), color=colour, linewidth=0.8,
                      label=f"{name} K {k.value:.3g} {unit}/sqrt(s) (+1/2)")
            ax.plot([3.0], [k.value], "s", color=colour, markersize=4)
    ax.set_xlabel("cluster time tau [s]")
    ax.set_ylabel(f"Allan deviation [{unit}]")
    ax.grid(True, which="both", alpha=0.3)
    _legend_by_axis(ax)


def _legend_by_axis(ax) -> None:
    """The legend under the panel, one column per axis (x, y, z), readable: entries are padded so that
    each column holds one axis' curve and fitted lines."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    columns = [[(h, lab) for h, lab in zip(handles, labels, strict=True) if lab.split(" ")[0] == name]
               for name in "xyz"]
    rows = max(len(c) for c in columns)
    blank = (Line2D([], [], linestyle="none"), "")
    ordered = [entry for c in columns for entry in c + [blank] * (rows - len(c))]
    ax.legend(*zip(*ordered, strict=True), fontsize=8.5, loc="upper center", bbox_to_anchor=(0.5, -0.13),
              ncol=3, frameon=False)


def write_allan_plot(path: str | Path, noise: ImuNoise, title: str) -> None:
    """Write the PNG: gyro and accelerometer panels; dotted where fewer than 9 clusters remain."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_g, ax_a) = plt.subplots(1, 2, figsize=(15, 7.5))
    _draw_sensor(ax_g, noise.gyro, "rad/s", "ARW", "rad/sqrt(s)")
    ax_g.set_title("gyro")
    _draw_sensor(ax_a, noise.accel, "m/s^2", "VRW", "m/s/sqrt(s)")
    ax_a.set_title("accelerometer")
    fig.suptitle(title + "\nsolid: the curve (dotted where fewer than 9 clusters remain); dashed: white noise "
                 "(-1/2 slope, read at 1 s); dash-dot: bias instability floor; fine dots: random walk (+1/2)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
