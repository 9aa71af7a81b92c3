"""The noise of an IMU from a still record, as ``gyrovert tune`` reports it: the still segment found or
checked, the Allan analysis per axis (``gyrovert.estimator.imu_noise``), the time constant it calls for (eqs. 5-7),
the warnings a user needs (too short, not static, clipping, gaps), and the config file it writes."""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyrovert.estimator.imu_noise import ImuNoise

__all__ = ["NoiseAnalysis", "analyse", "config_text"]

_WHITE_TARGET_HALF_WIDTH = 0.10
"""An ARW / VRW interval wider than +-10 % draws a "record too short" warning."""



@dataclass
class NoiseAnalysis:
    """What :func:`analyse` found."""

    summary: dict
    """The ``--json`` object: figures per axis in SI and datasheet units, tau*, the warnings."""
    noise: ImuNoise
    """The Allan curves and fitted terms behind it (for the plot)."""


def _term_json(term) -> dict:
    return {"value": term.value, "ci": [term.ci_low, term.ci_high], "tau_s": term.tau_s,
            "upper_bound": term.upper_bound, "note": term.note}


def analyse(table, start_s: float | None, end_s: float | None, gravity_m_s2: float,
            progress=None) -> NoiseAnalysis:
    """Select the still segment, run the Allan analysis and the tuning; ValueError says why it cannot."""
    import numpy as np

    from gyrovert.estimator import stillness, tuning
    from gyrovert.estimator.imu_noise import identify_imu_noise, tilt_tuning

    t, gyro, accel = table.t_s, table.gyro_rad_s, table.accel_m_s2
    warnings: list[str] = []
    auto = start_s is None and end_s is None
    floors = None
    try:
        whole = stillness.window_stats(t, gyro, accel)
        floors = (whole.gyro_floor, whole.accel_floor)
    except ValueError:
        whole = None
    if auto:
        seg = stillness.longest_still_segment(t, gyro, accel) if whole is not None else None
        if seg is None:
            raise ValueError("no still segment found (no three consecutive quiet 1-s windows): record the sensor "
                             "at rest, or give the segment with --start/--end")
        lo, hi = seg.start_index, seg.end_index
    else:
        t_lo = -math.inf if start_s is None else start_s
        t_hi = math.inf if end_s is None else end_s
        if t_hi <= t_lo:
            raise ValueError(f"--end ({end_s}) must be after --start ({start_s})")
        idx = np.flatnonzero((t >= t_lo) & (t <= t_hi))
        if len(idx) == 0:
            raise ValueError(f"no sample between --start {start_s} and --end {end_s} "
                             f"(the record spans {t[0]:.3f}..{t[-1]:.3f} s)")
        lo, hi = int(idx[0]), int(idx[-1]) + 1
    n = hi - lo
    if n < 64:
        raise ValueError(f"the segment holds {n} samples; an Allan analysis needs 64 or more (a few seconds)")
    ts, gs, acs = t[lo:hi], gyro[lo:hi], accel[lo:hi]
    dt = np.diff(ts)
    period = float((ts[-1] - ts[0]) / (n - 1))
    if dt.max() > 2.0 * float(np.median(dt)):
        k = int(np.argmax(dt))
        warnings.append(f"timestamps: a gap of {dt[k]:.3g} s at t = {ts[k]:.3f} s inside the segment; the Allan "
                        "deviation assumes uniform sampling (choose a segment without gaps)")
    jitter = float(np.std(dt) / period)
    if jitter > 0.05:
        warnings.append(f"timestamps jitter by {100 * jitter:.0f} % of the period; treated as uniform at "
                        f"the mean period {period * 1e3:.3g} ms")

    # Not static?
    if not auto and n >= 40 and floors is not None:
        try:
            frac = stillness.quiet_fraction(ts, gs, acs, floor=floors)
            seg_stats = stillness.window_stats(ts, gs, acs)
            # the segment's RMS spread against the still floor: a few seconds of motion in a still minute
            # already make the Allan deviation measure the motion (its variance swamps the noise's)
            excess = max(float(np.sqrt(np.mean(seg_stats.gyro_spread ** 2))) / max(floors[0], 1e-12),
                         float(np.sqrt(np.mean(seg_stats.accel_spread ** 2))) / max(floors[1], 1e-12))
        except ValueError:
            frac, excess = 1.0, 1.0
        if frac < 0.9 or excess > 2.0:
            warnings.append(f"not static: {100 * (1 - frac):.0f} % of the segment's 1-s windows move (gyro or "
                            "accelerometer spread above twice the record's quietest), and its RMS spread is "
                            f"{excess:.3g} times the still floor; the Allan deviation then measures the motion, not "
                            "the noise (leave --start/--end out to use the longest still segment)")
    norm = float(np.linalg.norm(acs.mean(axis=0)))
    if abs(norm - gravity_m_s2) > 0.05 * gravity_m_s2:
        warnings.append(f"not static: the mean specific force is {norm:.3f} m/s^2, not g = {gravity_m_s2:.4g} "
                        "(accelerating, or an accelerometer scale error above 5 %)")
    clipped = stillness.clipped_samples(acs, gravity_m_s2=gravity_m_s2)
    if clipped.any():
        axes = ", ".join(f"{a}: {c}" for a, c in zip("xyz", clipped, strict=True) if c)
        warnings.append(f"accelerometer clipping: samples at the range limit ({axes}); the VRW and the tilt "
                        "are biased, cut the segment to exclude them")

    noise = identify_imu_noise(gs, acs, period, progress=progress)
    tune = tilt_tuning(noise, gravity_m_s2)

    # Too short (or not right) for each quantity: one warning per sensor and term.
    duration = n * period
    for sensor, label in (("gyro", "gyro"), ("accel", "accelerometer")):
        axes = getattr(noise, sensor)
        white_name = "ARW" if sensor == "gyro" else "VRW"
        bad = [a for a in axes if a.white.upper_bound]
        if bad:
            warnings.append(f"{label} {white_name}: {bad[0].white.note}")
        else:
            half = max(max(a.white.ci_high / a.white.value - 1, 1 - a.white.ci_low / a.white.value) for a in axes)
            if half > _WHITE_TARGET_HALF_WIDTH:
                need = duration * (half / _WHITE_TARGET_HALF_WIDTH) ** 2
                warnings.append(f"record too short for the {label} {white_name}: {duration:.0f} s still gives "
                                f"+-{100 * half:.0f} %; about {need:.0f} s would give +-10 %")
        for term, name in (("bias_instability", "bias instability"), ("random_walk", "random walk")):
            bounds = [a for a in axes if getattr(a, term).upper_bound]
            if bounds:
                which = ", ".join(ax for ax, a in zip("xyz", axes, strict=True) if getattr(a, term).upper_bound)
                warnings.append(f"record too short for the {label} {name} ({which}): "
                                f"{getattr(bounds[0], term).note}")

    def per_axis(sensor: str, term: str) -> list[float]:
        return [float(v) for v in noise.figures(sensor, term)]

    detail = {s: {a: {t: _term_json(getattr(ax, t)) for t in ("white", "bias_instability", "random_walk")}
                  for a, ax in zip("xyz", getattr(noise, s), strict=True)} for s in ("gyro", "accel")}
    result = {
        "input": None,
        "samples": int(len(t)),
        "record_s": float(t[-1] - t[0]),
        "segment": {"start_s": float(ts[0]), "end_s": float(ts[-1]), "duration_s": duration, "samples": n,
                    "auto_detected": auto},
        "sample_rate_hz": 1.0 / period,
        "confidence": noise.gyro[0].curve.confidence,
        "gyro_arw_rad_sqrt_s": per_axis("gyro", "white"),
        "gyro_arw_deg_sqrt_h": [tuning.arw_to_deg_per_sqrt_h(v) for v in per_axis("gyro", "white")],
        "accel_vrw_m_s_sqrt_s": per_axis("accel", "white"),
        "accel_vrw_ug_sqrt_hz": [tuning.vrw_to_ug_per_sqrt_hz(v, gravity_m_s2) for v in per_axis("accel", "white")],
        "gyro_bias_instability_rad_s": per_axis("gyro", "bias_instability"),
        "gyro_bias_instability_deg_h": [math.degrees(v) * 3600 for v in per_axis("gyro", "bias_instability")],
        "gyro_bias_instability_upper_bound": [a.bias_instability.upper_bound for a in noise.gyro],
        "gyro_rrw_rad_s_sqrt_s": per_axis("gyro", "random_walk"),
        "gyro_rrw_upper_bound": [a.random_walk.upper_bound for a in noise.gyro],
        "accel_bias_instability_m_s2": per_axis("accel", "bias_instability"),
        "accel_bias_instability_upper_bound": [a.bias_instability.upper_bound for a in noise.accel],
        "accel_rw_m_s2_sqrt_s": per_axis("accel", "random_walk"),
        "gyro_bias_rad_s": list(tune.gyro_bias_rad_s),
        "tau_s": tune.tau_s,
        "roll_tau_s": tune.roll_tau_s,
        "pitch_tau_s": tune.pitch_tau_s,
        "sigma_tilt_rad": tune.sigma_tilt_rad,
        "sigma_tilt_deg": math.degrees(tune.sigma_tilt_rad),
        "bias_instability_tilt_error_rad": tune.bias_instability_tilt_error_rad,
        "constant_bias_tilt_error_rad": tune.constant_bias_tilt_error_rad,
        "tilt_arw_rad_sqrt_s": tune.gyro_arw_rad_sqrt_s,
        "tilt_vrw_m_s_sqrt_s": tune.accel_vrw_m_s_sqrt_s,
        "warnings": warnings,
        "detail": detail,
    }
    return NoiseAnalysis(result, noise)


def config_text(result: dict, source: str) -> str:
    """The TOML ``[filter]`` table (FilterParams field names) for ``--config``: what helps the filter that reads it.

    Active: the turn-on gyro bias, which the gated filter starts from and refines (at rest within seconds, in
    motion over minutes), so that a log that starts moving is not flown with the bias unknown. The noise
    figures are written commented out: the gated filter would raise its adaptive tau's lower bound to eq. (7)'s
    tau*, the white-noise optimum at rest, and forbid the shorter tau that motion needs (measured worse on
    BROAD trials 01, 04, 21 and the PX4 sample, benchmarks/tune_config.py); the plain filter uses them as tau.
    """
    seg = result["segment"]
    b = result["gyro_bias_rad_s"]
    return (
        f"# written by gyrovert tune from {source}, still segment {seg['start_s']:.3f}..{seg['end_s']:.3f} s "
        f"({seg['duration_s']:.1f} s)\n"
        "[filter]\n"
        "# The gyro's turn-on bias (rad/s, body FRD), the mean of the still segment. The gated filter starts from\n"
        "# it and keeps refining it (at rest within seconds), so on another power-up it costs little.\n"
        f"initial_gyro_bias_rad_s = [{b[0]:.6g}, {b[1]:.6g}, {b[2]:.6g}]\n"
        "# The measured noise (RMS of the x and y axes): tau* = V_VRW / (g N_ARW) (eq. 7) = "
        f"{result['tau_s']:.4g} s, leaving {result['sigma_tilt_deg']:.3g} deg\n"
        "# RMS of tilt at rest (eq. 6). For the plain filter (plain = true) they set tau = tau*. Left out for the\n"
        "# gated filter: it would take tau* as the lower bound of its adaptive tau, the optimum at rest, and\n"
        "# lose the shorter tau that motion needs.\n"
        f"# gyro_arw_rad_sqrt_s = {result['tilt_arw_rad_sqrt_s']:.6g}\n"
        f"# accel_vrw_m_s_sqrt_s = {result['tilt_vrw_m_s_sqrt_s']:.6g}\n"
        "# plain = true\n"
    )
