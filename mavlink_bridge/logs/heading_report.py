"""The magnetometer heading stage on a replayed log, and what the replay summary says about it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .common import LogRead

__all__ = ["apply_heading", "heading_summary"]


def apply_heading(log: LogRead, est, heading_params):
    """``est`` with its heading from the log's magnetometer (:func:`estimator.heading.estimate_heading` after
    the tilt estimate, online or offline alike); ``est`` unchanged when ``heading_params`` is None."""
    if heading_params is None or log.imu.mag_gauss is None:
        return est
    from estimator import Status
    from estimator.heading import estimate_heading

    h = estimate_heading(est.t_s, est.q, log.imu.gyro_rad_s, log.imu.mag_gauss, heading_params,
                         gnss_heading=(est.status & Status.AIDED_VELOCITY) > 0)
    return replace(est, q=h.q, heading=h)


def heading_summary(log: LogRead, est, notes: list[str], q_ref_at=None, q_ref=None) -> dict:
    """Which source held the heading for how long, the disturbed time, the learned field, and the heading
    difference from the autopilot's own attitude (when the magnetometer was used and a reference exists)."""
    from estimator import metrics
    from estimator.heading import HeadingSource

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
