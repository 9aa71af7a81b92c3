"""Is an IMU record in the units and axes the estimator expects? Checked from the data alone.

The estimator takes ``t`` in s, the gyro in rad/s and the accelerometer's specific force in m/s^2,
body FRD (level at rest it reads (0, 0, -g)). Records from elsewhere often hold deg/s, g, milliseconds
or a z-up frame, and each leaves a mark in the data that needs no reference attitude:

* **time unit**: the median step. A median step longer than ``max_gap_s`` makes every step a gap
  (the filter re-initialises at each sample); read as ms or us it gives an IMU rate.
* **accelerometer unit**: the norm at rest (in motion: the median norm; a vehicle's mean specific force
  is about g) is g in m/s^2, 1 in g, 1000 in milli-g.
* **accelerometer sign**: at rest (or, in motion, most of the time) it points down the body z axis of
  an upright FRD sensor. +g on z is a z-up frame (FLU: ROS, BROAD) or the opposite sign convention
  (the accelerometer reporting gravity rather than specific force); the data cannot tell those two
  apart (each is a self-consistent frame), so both fixes are named.
* **gyro unit**: in motion, the rate at which the accelerometer's direction turns, ``(df/dt x f) / |f|^2``
  (sampled where ``|f|`` says gravity alone), must equal the gyro's rate perpendicular to ``f``: their
  ratio is 1 for rad/s and pi/180 for deg/s, and an axis with the opposite sign means the gyro and the
  accelerometer are in different frames. At rest a gyro in rad/s reads its bias and noise, far below
  0.1 rad/s; in deg/s it reads 57 times more.

Findings say what was found and which declaration would fix it (``fixes``: concept -> value, see
:class:`InputUnits`); the caller turns them into its own option names. Pure functions over arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .constants import STANDARD_GRAVITY_M_S2

__all__ = ["GYRO_UNITS", "ACCEL_UNITS", "TIME_UNITS", "FRAMES", "ACCEL_SIGNS", "InputUnits", "Finding",
           "GyroFit", "rest_mask", "gyro_fit", "gyro_scale_fit", "check_imu"]

GYRO_UNITS: dict[str, float] = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
"""Gyro units and their value in rad/s."""
ACCEL_UNITS: dict[str, float] = {"m/s2": 1.0, "g": STANDARD_GRAVITY_M_S2, "mg": STANDARD_GRAVITY_M_S2 / 1000.0}
"""Accelerometer units and their value in m/s^2 (1 g = 9.80665 m/s^2, the unit's definition)."""
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
"""Time units and their value in s."""
FRAMES = ("frd", "flu")
"""Body axes of both sensors: FRD (x forward, y right, z down) or FLU (x forward, y left, z up; ROS REP-103,
BROAD), turned into FRD by (x, -y, -z): a 180-degree turn about x, so the attitude is of that FRD body."""
ACCEL_SIGNS = ("specific-force", "gravity")
"""What the accelerometer reports: specific force (level at rest: -g on the down axis), or its opposite."""

MAX_GYRO_AT_REST_RAD_S = 0.1
"""A gyro at rest reading more than this RMS (5.7 deg/s; the filter bounds its bias at 2 deg/s) is not in rad/s."""
MAX_PLAUSIBLE_GYRO_RAD_S = 70.0
"""4000 deg/s, twice the widest common MEMS range: a 99.9th-percentile rate above it is not in rad/s."""
ACCEL_NORM_TOLERANCE = 0.3
"""The at-rest norm may differ from g by this fraction (a scale error) and still be in m/s^2; beyond it is
another unit."""
ACCEL_SCALE_WARNING = 0.05
"""An at-rest norm further than this fraction from g draws a warning (scale error or not at rest)."""
UNIT_MATCH = 1.4
"""A measured ratio within this factor of a unit's factor names that unit."""

_REST_ACCEL_SPREAD = 0.02
"""A rest window's accelerometer spread is below this fraction of its mean norm (whatever the unit)."""


@dataclass(frozen=True)
class InputUnits:
    """How a record's columns are to be read: units and axes. The defaults are the CSV contract's."""

    time: str = "s"
    gyro: str = "rad/s"
    accel: str = "m/s2"
    frame: str = "frd"
    accel_sign: str = "specific-force"

    def __post_init__(self) -> None:
        for name, allowed in (("time", TIME_UNITS), ("gyro", GYRO_UNITS), ("accel", ACCEL_UNITS),
                              ("frame", FRAMES), ("accel_sign", ACCEL_SIGNS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")

    @property
    def is_contract(self) -> bool:
        """True when nothing is to be converted."""
        return self == InputUnits()

    def to_si(self, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t_s, gyro_rad_s, accel_m_s2)`` body FRD specific force; new arrays, the inputs untouched."""
        t_s = np.asarray(t, float) * TIME_UNITS[self.time]
        g = np.asarray(gyro, float) * GYRO_UNITS[self.gyro]
        a = np.asarray(accel, float) * ACCEL_UNITS[self.accel]
        if self.accel_sign == "gravity":
            a = -a
        if self.frame == "flu":
            flip = np.array([1.0, -1.0, -1.0])
            g, a = g * flip, a * flip
        return t_s, g, a


@dataclass(frozen=True)
class Finding:
    """One thing the data say about their units. ``fixes``: alternative declarations that would fix it,
    each a mapping of :class:`InputUnits` field -> value (empty: no declaration can, the data must change)."""

    concept: str
    """``time``, ``gyro``, ``accel``, ``sign`` or ``axes``."""
    severity: str
    """``error`` (the estimate would be meaningless) or ``warning``."""
    found: str
    """What the data show, with the numbers."""
    fixes: tuple[dict[str, str], ...] = field(default_factory=tuple)
    advice: str = ""
    """What else to do or check."""


@dataclass(frozen=True)
class GyroFit:
    """Which reading of the gyro best predicts how the accelerometer's direction turns, over 0.5-s windows."""

    scale: float
    """Factor on the gyro (as read) of the best hypothesis: 1 when its unit is right."""
    signs: tuple[float, float, float]
    """Per-axis signs of the best hypothesis: (1, 1, 1) when gyro and accelerometer share their axes."""
    error_deg: float
    """Median angle between the predicted and the measured direction at the windows' ends, best hypothesis."""
    identity_error_deg: float
    """The same for the gyro as read."""
    windows: int
    """Windows compared (those where the accelerometer's direction turned by 3 degrees or more)."""

    @property
    def contradicts(self) -> bool:
        """True when another reading explains the motion at least twice as well as the gyro as read."""
        return (self.windows >= _FIT_MIN_WINDOWS and (self.scale != 1.0 or self.signs != (1.0, 1.0, 1.0))
                and self.error_deg < 0.5 * self.identity_error_deg)

    @property
    def confirms(self) -> bool:
        """True when the gyro as read explains the motion at least twice as well as any other reading."""
        return (self.windows >= _FIT_MIN_WINDOWS and self.scale == 1.0 and self.signs == (1.0, 1.0, 1.0)
                and self.runner_up_error_deg > 2.0 * self.error_deg)

    runner_up_error_deg: float = math.nan
    alternative_scales: tuple[float, ...] = ()
    """Other scales that explain the motion within 25 % as well (too little rotation to tell them apart)."""


_FIT_WINDOW_S = 0.5
_FIT_SMOOTH_S = 0.1
_FIT_MIN_TURN_DEG = 3.0
_FIT_MIN_WINDOWS = 10
_FIT_MAX_WINDOWS = 400
_SIGNS = ((1.0, 1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0), (-1.0, -1.0, -1.0))


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    out = (c[n:] - c[:-n]) / n
    pad = n - 1
    return np.vstack([np.repeat(out[:1], pad // 2, axis=0), out, np.repeat(out[-1:], pad - pad // 2, axis=0)])


def rest_mask(t_s: np.ndarray, gyro: np.ndarray, accel: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """(N,) bool: samples in 1-s windows that are quiet (as :mod:`gyrovert.estimator.stillness` finds them) and whose
    accelerometer spread is below 2 % of its norm (so that a record in constant motion has no "rest").
    Unit-free: the spreads are compared with the record's own, and with the norm."""
    from .stillness import window_stats

    n = len(t_s)
    mask = np.zeros(n, bool)
    if n < 2 or not float(np.median(np.diff(t_s))) > 0:  # no sampling period to cut windows with
        return mask
    try:
        ws = window_stats(t_s, gyro, accel, window_s=window_s)
    except (ValueError, ZeroDivisionError):
        return mask
    for k in np.flatnonzero(ws.quiet):
        lo, hi = ws.edges[k], ws.edges[k + 1]
        norm = float(np.linalg.norm(accel[lo:hi].mean(axis=0)))
        if norm > 0 and ws.accel_spread[k] < _REST_ACCEL_SPREAD * norm:
            mask[lo:hi] = True
    return mask


def _propagation_errors(t: np.ndarray, g: np.ndarray, starts: np.ndarray, n_w: int, v0: np.ndarray,
                        v1: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """(C,) median angles (deg) between each window's end direction and its start direction turned by
    ``gyro * ks[c]`` (``ks`` (C, 3): one gyro reading per row), all readings at once, in steps of about 10 ms
    (the gyro's integral over each step: first order in the step's angle, exact enough to rank readings)."""
    theta = np.vstack([np.zeros((1, 3)), np.cumsum(g[:-1] * np.diff(t)[:, None], axis=0)])  # integral of g dt
    period = float(np.median(np.diff(t)))
    step = max(1, min(n_w, int(round(0.01 / period))))
    edges = list(range(0, n_w, step)) + [n_w]
    v = np.repeat(v0[None], len(ks), axis=0)  # (C, W, 3)
    k = ks[:, None, :]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        w = (theta[starts + b] - theta[starts + a])[None] * k
        vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
        wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
        v = v + np.stack([vy * wz - vz * wy, vz * wx - vx * wz, vx * wy - vy * wx], axis=-1)
        v /= np.sqrt(np.sum(v * v, axis=-1))[..., None]
    cos = np.clip(np.sum(v * v1[None], axis=-1), -1.0, 1.0)
    return np.median(np.degrees(np.arccos(cos)), axis=1)


def _fit_windows(t: np.ndarray, accel: np.ndarray, gravity_m_s2: float, max_windows: int = _FIT_MAX_WINDOWS):
    """``(starts, n_w, v0, v1)`` of the windows the fits compare, or None when the record is too short."""
    n = len(t)
    if n < 20:
        return None
    period = float(np.median(np.diff(t)))
    if not (period > 0):
        return None
    n_w = max(2, int(round(_FIT_WINDOW_S / period)))
    f = _smooth(np.asarray(accel, float), max(1, int(round(_FIT_SMOOTH_S / period))))
    nf = np.linalg.norm(f, axis=1)
    starts = np.arange(0, max(0, n - n_w - 1), max(1, n_w // 2))
    band = 0.1 * gravity_m_s2
    starts = starts[(np.abs(nf[starts] - gravity_m_s2) < band) & (np.abs(nf[starts + n_w] - gravity_m_s2) < band)]
    v0 = f[starts] / nf[starts, None]
    v1 = f[starts + n_w] / nf[starts + n_w, None]
    turned = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", v0, v1), -1.0, 1.0)))
    keep = turned >= _FIT_MIN_TURN_DEG
    starts, v0, v1 = starts[keep], v0[keep], v1[keep]
    if len(starts) > max_windows:
        pick = np.linspace(0, len(starts) - 1, max_windows).astype(int)
        starts, v0, v1 = starts[pick], v0[pick], v1[pick]
    return starts, n_w, v0, v1


def gyro_scale_fit(t_s: np.ndarray, gyro: np.ndarray, accel_m_s2: np.ndarray,
                   gravity_m_s2: float = STANDARD_GRAVITY_M_S2, max_windows: int = 200
                   ) -> tuple[float, float, float, int]:
    """The gyro scale (any value, 0.003..300) that best predicts the accelerometer's turning, for a sensor in
    counts of unknown size (a live link's RAW_IMU). Returns ``(scale, error_deg, identity_error_deg, windows)``;
    scale NaN when fewer than 10 windows moved. Cheap enough for a live loop: at most ``max_windows`` windows."""
    t = np.asarray(t_s, float)
    g = np.asarray(gyro, float)
    w = _fit_windows(t, accel_m_s2, gravity_m_s2, max_windows)
    if w is None or len(w[0]) < _FIT_MIN_WINDOWS:
        return math.nan, math.nan, math.nan, 0 if w is None else len(w[0])
    starts, n_w, v0, v1 = w

    def errs(scales: np.ndarray) -> np.ndarray:
        return _propagation_errors(t, g, starts, n_w, v0, v1, np.repeat(scales[:, None], 3, axis=1))

    grid = np.append(10.0 ** np.linspace(-2.5, 2.5, 26), 1.0)
    coarse = errs(grid)
    fine = grid[int(np.argmin(coarse[:-1]))] * 10.0 ** np.linspace(-0.2, 0.2, 9)
    fine_errs = errs(fine)
    j = int(np.argmin(fine_errs))
    return float(fine[j]), float(fine_errs[j]), float(coarse[-1]), len(starts)


def gyro_fit(t_s: np.ndarray, gyro: np.ndarray, accel_m_s2: np.ndarray, unit_factor: float = 1.0,
             gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> GyroFit:
    """Test readings of the gyro (every unit of :data:`GYRO_UNITS` relative to ``unit_factor``, the declared
    one's, times each axis-sign pattern) against the accelerometer: over 0.5-s windows that start and end with
    ``|f|`` within 10 % of g and in which the accelerometer's direction turns by 3 degrees or more, propagate
    its starting direction with the gyro (``dv/dt = v x omega``) and measure the angle to its end direction.
    Linear acceleration spoils every hypothesis alike; a wrong unit or axis spoils only its own.
    ``t_s`` in s, ``gyro`` in rad/s as declared, ``accel_m_s2`` in m/s^2."""
    t = np.asarray(t_s, float)
    g = np.asarray(gyro, float)
    w = _fit_windows(t, accel_m_s2, gravity_m_s2)
    if w is None or len(w[0]) < _FIT_MIN_WINDOWS:
        return GyroFit(1.0, (1.0, 1.0, 1.0), math.nan, math.nan, 0 if w is None else len(w[0]))
    starts, n_w, v0, v1 = w
    readings = [(round(u / unit_factor, 12), signs) for u in sorted(set(GYRO_UNITS.values())) for signs in _SIGNS]
    errs = _propagation_errors(t, g, starts, n_w, v0, v1, np.array([sc * np.asarray(sg) for sc, sg in readings]))
    results = [(float(e), sc, sg) for e, (sc, sg) in zip(errs, readings, strict=True)]
    results.sort(key=lambda r: r[0])
    identity = next(r[0] for r in results if r[1] == 1.0 and r[2] == (1.0, 1.0, 1.0))
    # With little rotation (translation moves the accelerometer's direction too) several readings tie: take the
    # commonest unit among those within 25 % of the best, and the sensors' own axes unless another sign pattern
    # is at least twice as good at that scale.
    ties = [r for r in results if r[0] <= 1.25 * results[0][0]]
    order = list(GYRO_UNITS.values())

    def priority(scale: float) -> int:
        return min(range(len(order)), key=lambda i: abs(math.log(order[i] / (scale * unit_factor))))

    scales = sorted({r[1] for r in ties}, key=priority)
    scale = scales[0]
    at_scale = [r for r in results if r[1] == scale]
    own = next(r for r in at_scale if r[2] == (1.0, 1.0, 1.0))
    best = at_scale[0] if own[0] > 2.0 * at_scale[0][0] else own
    runner_up = min(r[0] for r in results if r is not best)
    return GyroFit(best[1], best[2], best[0], identity, len(starts), runner_up_error_deg=runner_up,
                   alternative_scales=tuple(scales[1:]))


def _nearest_unit(ratio: float, units: dict[str, float]) -> str | None:
    """The unit whose factor is within :data:`UNIT_MATCH` of ``ratio`` (the factor the data need)."""
    if not (math.isfinite(ratio) and ratio > 0):
        return None
    best = min(units, key=lambda u: abs(math.log(ratio / units[u])))
    return best if abs(math.log(ratio / units[best])) < math.log(UNIT_MATCH) else None


def _check_time(t: np.ndarray, units: InputUnits, max_gap_s: float) -> Finding | None:
    dt = np.diff(t)
    dt = dt[dt > 0]
    if len(dt) == 0:
        return None
    raw_step = float(np.median(dt))
    step = raw_step * TIME_UNITS[units.time]
    if step <= max_gap_s:
        return None
    # the unit that makes the rate an IMU's (2 Hz .. 20 kHz), the one nearest 300 Hz when two do
    cands = [u for u, f in TIME_UNITS.items() if 2.0 <= 1.0 / (raw_step * f) <= 20000.0]
    cands.sort(key=lambda u: abs(math.log(1.0 / (raw_step * TIME_UNITS[u]) / 300.0)))
    found = (f"t steps by {raw_step:.6g} (median; declared in {units.time}: {step:.3g} s), longer than max_gap_s = "
             f"{max_gap_s:g} s: every sample would be a gap, the filter re-initialising at each")
    fixes = tuple({"time": u} for u in cands[:1] if u != units.time)
    advice = (f"as {cands[0]} that is {1.0 / (raw_step * TIME_UNITS[cands[0]]):.4g} Hz" if cands else
              "no unit gives an IMU rate: check the t column")
    return Finding("time", "error", found, fixes, advice)


def _check_accel_unit(accel: np.ndarray, rest: np.ndarray, units: InputUnits, g0: float) -> Finding | None:
    norms = np.linalg.norm(accel, axis=1)
    norms = norms[np.isfinite(norms)]
    if len(norms) == 0:
        return None
    at_rest = rest.sum() >= 20
    norm = float(np.median(np.linalg.norm(accel[rest], axis=1))) if at_rest else float(np.median(norms))
    where = "at rest" if at_rest else "median over the record (no still part found)"
    rel = norm / g0
    if abs(rel - 1.0) <= ACCEL_NORM_TOLERANCE:
        if at_rest and abs(rel - 1.0) > ACCEL_SCALE_WARNING:
            return Finding("accel", "warning", f"accelerometer norm {where} is {norm:.4g} m/s^2, not g = {g0:.5g} "
                           f"({100 * (rel - 1):+.0f} %)", (), "a scale error, or the sensor was not at rest")
        return None
    raw_norm = norm / ACCEL_UNITS[units.accel]
    unit = _nearest_unit(g0 / raw_norm, ACCEL_UNITS) if raw_norm > 0 else None
    found = (f"accelerometer norm {where} is {raw_norm:.4g} in the declared {units.accel} "
             f"({norm:.4g} m/s^2), not g = {g0:.5g} m/s^2")
    if unit is not None and unit != units.accel:
        return Finding("accel", "error", found, ({"accel": unit},),
                       f"in {unit} it reads {raw_norm * ACCEL_UNITS[unit]:.4g} m/s^2")
    scale = g0 / raw_norm if raw_norm > 0 else math.nan
    return Finding("accel", "error", found, (),
                   f"no unit fits: raw sensor counts? they need a scale of about {scale:.4g} m/s^2 per count")


def _check_sign(accel: np.ndarray, rest: np.ndarray, units: InputUnits, g0: float,
                declared: frozenset[str]) -> Finding | None:
    norms = np.linalg.norm(accel, axis=1)
    ok = np.isfinite(norms) & (norms > 0)
    if rest.sum() >= 20:
        sel, where = rest & ok, "at rest"
    else:
        sel, where = ok & (np.abs(norms - g0) < 0.1 * g0), "in the record's quieter samples (no still part found)"
    if sel.sum() < 20:
        return None
    down = float(np.median(accel[sel, 2] / norms[sel]))
    if down <= 0.5:
        return None
    explicit = bool({"frame", "accel_sign"} & declared)
    found = (f"the accelerometer's z reads {down:+.2f} of its norm {where}: +g on z, where an upright FRD sensor "
             "reads -g (specific force)")
    other_frame = "flu" if units.frame == "frd" else "frd"
    other_sign = "gravity" if units.accel_sign == "specific-force" else "specific-force"
    advice = ("declare the frame if both sensors are z-up (ROS REP-103 FLU, BROAD: a turn to the left reads "
              "positive gz), or the sign if the accelerometer alone reports gravity rather than specific force; "
              "the data cannot tell the two apart")
    if explicit:
        advice = "the frame and sign were declared: the sensor may be upside down; else " + advice
    return Finding("sign", "warning" if explicit else "error", found,
                   ({"frame": other_frame}, {"accel_sign": other_sign}), advice)


def _check_gyro(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, rest: np.ndarray, units: InputUnits,
                g0: float, declared: frozenset[str]) -> list[Finding]:
    factor = GYRO_UNITS[units.gyro]
    fit = gyro_fit(t, gyro, accel, factor, g0)
    if fit.contradicts:
        unit = min(GYRO_UNITS, key=lambda u: abs(math.log(GYRO_UNITS[u] / (fit.scale * factor))))
        motion = (f"over {fit.windows} half-second windows of motion, the gyro as read predicts the accelerometer's "
                  f"turning with a median error of {fit.identity_error_deg:.3g} deg")
        flipped = [a for a, s in zip("xyz", fit.signs, strict=True) if s < 0]
        if fit.signs != (1.0, 1.0, 1.0):
            what = f"the gyro's {', '.join(flipped)} axis{'es' if len(flipped) > 1 else ''} negated"
            if unit != units.gyro:
                what += f" and read in {unit}"
            return [Finding("axes", "error", f"{motion}; {what}, {fit.error_deg:.3g} deg: the gyro and the "
                            "accelerometer are not in the same body axes",
                            (),
                            "give both sensors in the same axes (FRD; or both FLU with the frame declared)")]
        alts = [min(GYRO_UNITS, key=lambda u: abs(math.log(GYRO_UNITS[u] / (sc * factor))))
                for sc in fit.alternative_scales]
        alts = [u for u in dict.fromkeys(alts) if u not in (unit, units.gyro)]
        return [Finding("gyro", "error", f"{motion}; read as {unit}, {fit.error_deg:.3g} deg",
                        tuple({"gyro": u} for u in (unit, *alts)),
                        f"{', '.join(alts)} fit{'s' if len(alts) == 1 else ''} the motion about as well: too little "
                        "rotation to tell" if alts else "")]
    out: list[Finding] = []
    if rest.sum() >= 20:
        rms = float(np.sqrt(np.mean(np.sum(gyro[rest] ** 2, axis=1))))
        if rms > MAX_GYRO_AT_REST_RAD_S:
            found = (f"at rest the gyro reads {rms / factor:.3g} {units.gyro} RMS ({rms:.3g} rad/s = "
                     f"{math.degrees(rms):.3g} deg/s), more than a gyro's bias and noise (below "
                     f"{MAX_GYRO_AT_REST_RAD_S:g} rad/s)")
            if fit.confirms:
                out.append(Finding("gyro", "warning", found, (), "the motion confirms the unit: a large gyro bias"))
            else:
                fixes = ({"gyro": "deg/s"},) if units.gyro == "rad/s" else ()
                out.append(Finding("gyro", "warning" if "gyro" in declared else "error", found, fixes,
                                   "the record has too little motion to tell the unit from the accelerometer"))
            return out
    norms = np.linalg.norm(gyro, axis=1)
    norms = norms[np.isfinite(norms)]
    if len(norms) and float(np.percentile(norms, 99.9)) > MAX_PLAUSIBLE_GYRO_RAD_S and not fit.confirms:
        p = float(np.percentile(norms, 99.9))
        out.append(Finding("gyro", "error", f"the gyro's 99.9th-percentile rate is {p:.4g} rad/s, beyond any MEMS "
                           "gyro's range (4000 deg/s = 70 rad/s)",
                           ({"gyro": "deg/s"},) if units.gyro == "rad/s" else (), ""))
    return out


def check_imu(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, units: InputUnits | None = None,
              declared: frozenset[str] = frozenset(), *, gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
              max_gap_s: float = 0.5, max_samples: int = 250_000) -> list[Finding]:
    """Check a record read with ``units`` (the raw columns, before :meth:`InputUnits.to_si`).

    Each check runs on the data as the earlier findings' first fix would make them (time, then the
    accelerometer's unit, its sign, then the gyro), so one run names every fix. ``declared``: the
    :class:`InputUnits` fields the user gave explicitly; a sign finding against a declared frame or sign
    is a warning (the sensor may really be upside down), and so is an at-rest gyro reading against a declared
    gyro unit (it may really have a large bias); every other finding keeps its severity. Only the first
    ``max_samples`` samples are checked (17 minutes at 250 Hz: a record's units do not change).
    """
    units = units or InputUnits()
    findings: list[Finding] = []
    n = min(len(t), max_samples)  # units do not change within a record: its first part tells them
    t = np.asarray(t, float).reshape(-1)[:n]
    gyro = np.asarray(gyro, float).reshape(-1, 3)[:n]
    accel = np.asarray(accel, float).reshape(-1, 3)[:n]
    if n < 40:
        return findings
    cache: dict[InputUnits, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def assumed() -> tuple[InputUnits, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The units the findings so far point to, and the record in SI as they read it."""
        u = units
        for f in findings:
            if f.fixes:
                u = replace(u, **f.fixes[0])
        if u not in cache:
            cache[u] = (t, gyro, accel) if u.is_contract else u.to_si(t, gyro, accel)
        return u, cache[u]

    f = _check_time(t, units, max_gap_s)
    if f:
        findings.append(f)
    u, (ts, gs, acs) = assumed()
    rest = rest_mask(ts, gs, acs)
    f = _check_accel_unit(acs, rest, u, gravity_m_s2)
    if f:
        findings.append(f)
    u, (ts, gs, acs) = assumed()
    f = _check_sign(acs, rest, u, gravity_m_s2, declared)
    if f:
        findings.append(f)
    u, (ts, gs, acs) = assumed()
    findings.extend(_check_gyro(ts, gs, acs, rest, u, gravity_m_s2, declared))
    return findings
