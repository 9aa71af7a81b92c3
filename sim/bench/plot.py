"""attitude.png: truth against gyrovert and the accelerometer alone, every estimator's tilt error, and
gyrovert's time constant with the gate.

One colour per estimator in every panel (``COLOURS``), legends outside the axes so that no curve is hidden.
The last panel shows the filter's time constant ``tau`` rather than the per-sample accelerometer weight:
with GNSS-velocity aiding the correction is applied once per velocity interval, so the per-sample weight is
a comb of spikes that says little; ``tau`` is what the correction does over time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gyrovert.estimator import Status, metrics, quaternion

COLOURS = {"truth": "k", "gyrovert_aided": "C0", "gyrovert": "C9", "plain": "C2", "vqf": "C4", "fusion": "C1",
           "accel_only": "C3"}
"""The colour of each estimator, the same in every panel."""

LABELS = {"truth": "truth (JSBSim)", "gyrovert_aided": "gyrovert, aided", "gyrovert": "gyrovert, unaided",
          "plain": "plain filter", "vqf": "VQF", "fusion": "x-io Fusion", "accel_only": "accelerometer only"}


def _legend(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)


def plot_attitude(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    t = result.imu.t_s
    est = result.estimate
    shown = "gyrovert_aided" if "gyrovert_aided" in result.scores else "gyrovert"
    euler_true = result.flight.euler_rad[result.imu.kept]
    q_acc = result.quaternions.get("accel_only")
    fig, ax = plt.subplots(4, 1, figsize=(13, 11), sharex=True, gridspec_kw={"height_ratios": [3, 3, 3, 2]})
    a0, a1 = result.window_s
    for a in ax:
        a.axvspan(a0, a1, color="0.93", zorder=0)
        a.grid(alpha=0.3)
    r_acc, p_acc, _ = quaternion.to_euler_array(q_acc) if q_acc is not None else (None, None, None)
    for i, (name, est_angle, acc_angle) in enumerate((("roll", est.roll_rad, r_acc), ("pitch", est.pitch_rad, p_acc))):
        if acc_angle is not None:
            ax[i].plot(t, np.degrees(acc_angle), color=COLOURS["accel_only"], lw=0.5, alpha=0.6,
                       label=LABELS["accel_only"])
        ax[i].plot(t, np.degrees(euler_true[:, i]), color=COLOURS["truth"], lw=1.6, label=LABELS["truth"])
        ax[i].plot(t, np.degrees(est_angle), color=COLOURS[shown], lw=1.0, label=LABELS[shown])
        ax[i].set_ylabel(f"{name} [deg]")
        _legend(ax[i])
    for name, q in result.quaternions.items():
        err = np.degrees(metrics.inclination_error_rad(q, result.q_true))
        ax[2].plot(t, np.maximum(err, 1e-3), color=COLOURS.get(name), lw=1.0 if name.startswith("gyrovert") else 0.6,
                   label=LABELS.get(name, name))
    ax[2].axhline(result.bias_floor_deg, color="0.4", ls="--", lw=0.8, label="accelerometer-bias floor")
    ax[2].set_yscale("log")
    ax[2].set_ylim(1e-2, 100)
    ax[2].set_ylabel("tilt error [deg]")
    _legend(ax[2])
    ax[3].plot(t, est.tau_s, color=COLOURS[shown], lw=1.0, label=f"time constant tau ({LABELS[shown]})")
    gated = (np.asarray(est.status) & Status.GATED) != 0
    if gated.any():
        ax[3].fill_between(t, 0, 1, where=gated, color="C3", alpha=0.25, step="mid",
                           transform=ax[3].get_xaxis_transform(), label="gate closed: gyro only")
    ax[3].set_yscale("log")
    ax[3].yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax[3].yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax[3].set_ylabel("tau [s]")
    ax[3].set_xlabel("t [s] (grey band: the manoeuvre)")
    _legend(ax[3])
    f = result.flight
    fig.suptitle(f"{f.scenario} on {f.aircraft}, IMU {result.imu_preset} at {f.rate_hz:g} Hz, seed {result.seed}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
