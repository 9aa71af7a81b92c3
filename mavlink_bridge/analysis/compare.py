"""Compare an estimate with the autopilot's own attitude: roll, pitch and inclination differences.

The reference is sampled at its own times (ATT at 10-25 Hz, vehicle_attitude at ~100 Hz); the
estimate, one row per IMU sample, is interpolated onto them (normalised linear interpolation of the
quaternion between the two IMU samples around each reference time), and only where those two samples
are close enough in time to interpolate between (not across a gap or a reset).
"""

from __future__ import annotations

import numpy as np

__all__ = ["interpolate_quaternions", "difference_series", "summarise_differences", "vibration_summary"]


def interpolate_quaternions(t_s: np.ndarray, q: np.ndarray, t_query: np.ndarray, max_step_s: float = 0.5
                            ) -> tuple[np.ndarray, np.ndarray]:
    """``q`` (body -> NED) at ``t_query``; returns ``(q_at, valid)``, NaN rows where not valid."""
    out = np.full((len(t_query), 4), np.nan)
    if len(t_s) < 2 or len(t_query) == 0:
        return out, np.zeros(len(t_query), bool)
    i = np.clip(np.searchsorted(t_s, t_query, side="right") - 1, 0, len(t_s) - 2)
    t0, t1 = t_s[i], t_s[i + 1]
    valid = (t_query >= t_s[0]) & (t_query <= t_s[-1]) & (t1 - t0 <= max_step_s)
    w = np.clip((t_query - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0, 1.0)[:, None]
    q0, q1 = q[i], q[i + 1].copy()
    q1[np.sum(q0 * q1, axis=1) < 0] *= -1.0
    qi = (1 - w) * q0 + w * q1
    qi /= np.linalg.norm(qi, axis=1, keepdims=True)
    out[valid] = qi[valid]
    return out, valid & np.all(np.isfinite(out), axis=1)


def difference_series(q_est_at_ref: np.ndarray, q_ref: np.ndarray) -> dict[str, np.ndarray]:
    """Per reference sample: roll and pitch difference (deg, wrapped) and inclination difference (deg,
    the BROAD metric: the tilt part of the error rotation, blind to heading)."""
    from gyrovert.estimator import metrics
    from gyrovert.estimator.quaternion import to_euler_array

    r_e, p_e, _ = to_euler_array(q_est_at_ref)
    r_r, p_r, _ = to_euler_array(q_ref)
    return {
        "roll_deg": np.degrees(metrics.wrap_angle_rad(r_e - r_r)),
        "pitch_deg": np.degrees(metrics.wrap_angle_rad(p_e - p_r)),
        "inclination_deg": np.degrees(metrics.inclination_error_rad(q_est_at_ref, q_ref)),
    }


def summarise_differences(diff: dict[str, np.ndarray], mask: np.ndarray | None = None) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, d in diff.items():
        d = d if mask is None else d[mask]
        d = d[np.isfinite(d)]
        key = name.removesuffix("_deg")
        out[f"{key}_rms_deg"] = float(np.sqrt(np.mean(d * d))) if d.size else float("nan")
        out[f"{key}_max_deg"] = float(np.max(np.abs(d))) if d.size else float("nan")
    return out


def vibration_summary(t_s: np.ndarray, accel_m_s2: np.ndarray, vibration=None,
                      clip_m_s2: float = 15.5 * 9.80665) -> dict:
    """Vibration and clipping: gyrovert's own figures from the samples, and the autopilot's.

    Own vibration: RMS per axis of the specific force minus its 1 s moving average (what ArduPilot's
    VIBE reports, but from the logged samples, so aliased at a low log rate). Own clipping: samples with
    an axis at or beyond ``clip_m_s2`` (a 16 g accelerometer at its rail).
    """
    out: dict = {}
    n = len(t_s)
    if n > 2:
        rate = 1.0 / np.median(np.diff(t_s))
        w = max(1, int(round(rate)))
        kernel = np.ones(w) / w
        smooth = np.column_stack([np.convolve(accel_m_s2[:, k], kernel, mode="same") for k in range(3)])
        hp = (accel_m_s2 - smooth)[w // 2: n - w // 2] if n > w else accel_m_s2 - accel_m_s2.mean(0)
        out["vibration_rms_m_s2"] = [float(v) for v in np.sqrt(np.mean(hp * hp, axis=0))]
    out["clipped_samples"] = int(np.sum(np.any(np.abs(accel_m_s2) >= clip_m_s2, axis=1)))
    if vibration is not None and len(vibration.t_s):
        out["autopilot_vibration_max_m_s2"] = [float(v) for v in np.nanmax(vibration.level_m_s2, axis=0)]
        out["autopilot_vibration_mean_m_s2"] = [float(v) for v in np.nanmean(vibration.level_m_s2, axis=0)]
        clip = vibration.clip_count[np.isfinite(vibration.clip_count)]
        out["autopilot_clip_events"] = int(clip[-1] - clip[0]) if clip.size else 0
    return out
