"""attitude.png: truth against gyrovert and the accelerometer alone, the errors, and the accelerometer weight."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from estimator import Status, metrics


def plot_attitude(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.imu.t_s
    est = result.estimate
    euler_true = result.flight.euler_rad[result.imu.kept]
    q_acc = result.quaternions.get("accel_only")
    fig, ax = plt.subplots(4, 1, figsize=(11, 11), sharex=True)
    for a in ax:
        a0, a1 = result.window_s
        a.axvspan(a0, a1, color="0.92", zorder=0)
    from estimator import quaternion

    label = "gyrovert (aided)" if "gyrovert_aided" in result.scores else "gyrovert"
    r_acc, p_acc, _ = quaternion.to_euler_array(q_acc) if q_acc is not None else (None, None, None)
    for i, (name, est_angle, acc_angle) in enumerate((("roll", est.roll_rad, r_acc), ("pitch", est.pitch_rad, p_acc))):
        ax[i].plot(t, np.degrees(euler_true[:, i]), "k", lw=1.5, label="truth (JSBSim)")
        ax[i].plot(t, np.degrees(est_angle), "C0", lw=1, label=label)
        if acc_angle is not None:
            ax[i].plot(t, np.degrees(acc_angle), "C3", lw=0.5, alpha=0.5, label="accelerometer only")
        ax[i].set_ylabel(f"{name} [deg]")
        ax[i].legend(loc="upper right", fontsize=8)
    for name, q in result.quaternions.items():
        err = np.degrees(metrics.inclination_error_rad(q, result.q_true))
        ax[2].plot(t, err, lw=0.8 if name.startswith("gyrovert") else 0.5, label=name)
    ax[2].axhline(result.bias_floor_deg, color="0.5", ls="--", lw=0.8, label="accel-bias floor")
    ax[2].set_yscale("log")
    ax[2].set_ylim(1e-2, 100)
    ax[2].set_ylabel("tilt error [deg]")
    ax[2].legend(loc="upper right", fontsize=7, ncol=3)
    ax[3].plot(t, est.accel_weight, "C0", lw=0.8, label=f"{label} accel weight 1-k")
    ax[3].set_ylabel("accel weight")
    gated = (np.asarray(est.status) & Status.GATED) != 0
    if gated.any():
        top = max(float(np.nanmax(est.accel_weight)), 1e-6)
        ax[3].fill_between(t, 0, top, where=gated, color="C1", alpha=0.3, step="mid", label="gate closed")
    ax[3].set_xlabel("t [s] (grey: manoeuvre)")
    ax[3].legend(loc="upper right", fontsize=8)
    f = result.flight
    fig.suptitle(f"{f.scenario} on {f.aircraft}, IMU {result.imu_preset} at {f.rate_hz:g} Hz, seed {result.seed}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
