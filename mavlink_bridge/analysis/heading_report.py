"""The magnetometer heading stage on a replayed log, and what the replay summary says about it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..logs.common import LogRead

__all__ = ["apply_heading", "heading_summary", "plot_heading"]


def apply_heading(log: LogRead, est, heading_params):
    """``est`` with its heading from the log's magnetometer (:func:`gyrovert.estimator.heading.estimate_heading` after
    the tilt estimate, online or offline alike); ``est`` unchanged when ``heading_params`` is None."""
    if heading_params is None or log.imu.mag_gauss is None:
        return est
    from gyrovert.estimator import Status
    from gyrovert.estimator.heading import estimate_heading

    h = estimate_heading(est.t_s, est.q, est.rates_rad_s, log.imu.mag_gauss, heading_params,
                         gnss_heading=(est.status & Status.AIDED_VELOCITY) > 0)
    return replace(est, q=h.q, heading=h)


def heading_summary(log: LogRead, est, notes: list[str], q_ref_at=None, q_ref=None) -> dict:
    """Which source held the heading for how long, the disturbed time, the learned field, and the heading
    difference from the autopilot's own attitude (when the magnetometer was used and a reference exists)."""
    from gyrovert.estimator import metrics
    from gyrovert.estimator.heading import HeadingSource

    t = est.t_s
    dt = np.diff(t, prepend=t[0]) if len(t) else np.zeros(0)
    dt = np.where((dt > 0) & (dt <= 0.5), dt, 0.0)
    total = max(float(dt.sum()), 1e-12)
    out: dict = {"notes": list(notes)}
    m = log.imu.mag_gauss
    if m is not None and np.isfinite(m).any():
        norm = float(np.nanmedian(np.linalg.norm(m, axis=1)))
        out["mag_median_norm_gauss"] = norm
        if not 0.1 <= norm <= 1.0:
            out["notes"].append(f"the magnetometer's median norm is {norm:.4g} in what the format calls gauss; "
                                "the Earth's field is 0.25-0.65 G: its unit is not gauss, only its direction is used")
    h = getattr(est, "heading", None)
    out["source"] = "magnetometer" if h is not None else "gyro (and GNSS velocity when given)"
    if h is None:
        out["source_fraction"] = {"gyro": 1.0}
        return out
    out["source_fraction"] = {s.name.lower(): float(dt[h.source == s].sum() / total) for s in HeadingSource}
    out["disturbed_s"] = float(dt[h.disturbed].sum())
    out["reference_norm_gauss"] = float(h.final_state.ref_norm)
    out["reference_dip_deg"] = float(np.degrees(h.final_state.ref_dip_rad))
    if q_ref_at is not None and len(q_ref_at):
        out["heading_difference_rms_deg"] = metrics.rmse(np.degrees(metrics.heading_error_rad(q_ref_at, q_ref)))
    return out


def plot_heading(r, path) -> None:
    """heading.png: gyrovert's yaw next to the autopilot's, their difference, and where the field was disturbed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gyrovert.estimator import metrics
    from gyrovert.estimator.quaternion import to_euler_array

    e, log = r.estimate, r.log
    t0 = log.imu.t_s[0] if len(log.imu) else 0.0
    t = log.imu.t_s - t0
    fig, ax = plt.subplots(2, 1, figsize=(12, 6), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    ax[0].plot(t, np.degrees(e.yaw_rad), color="C0", lw=0.9, label="gyrovert")
    ref = log.reference
    if ref is not None and len(ref):
        ax[0].plot(ref.t_s - t0, np.degrees(to_euler_array(ref.q)[2]), color="C1", lw=1.0,
                   label=f"autopilot ({ref.source.split(':')[0]})")
    ax[0].set_ylabel("yaw [deg]")
    if r.t_ref_matched is not None and len(r.t_ref_matched) and ref is not None:
        from .compare import interpolate_quaternions

        q_at, ok = interpolate_quaternions(log.imu.t_s, e.q, ref.t_s, max_step_s=0.5)
        ok &= np.all(np.isfinite(ref.q), axis=1)
        d = np.degrees(metrics.wrap_angle_rad(to_euler_array(q_at[ok])[2] - to_euler_array(ref.q[ok])[2]))
        ax[1].plot(ref.t_s[ok] - t0, d, color="k", lw=0.8, label="yaw difference")
    h = getattr(e, "heading", None)
    if h is not None:
        ax[1].fill_between(t, 0, 1, where=h.disturbed, color="C3", alpha=0.25, step="mid",
                           transform=ax[1].get_xaxis_transform(), label="magnetic field disturbed")
    ax[1].set_ylabel("gyrovert - autopilot [deg]")
    ax[1].set_xlabel("time since the first IMU sample [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
