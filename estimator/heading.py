"""Heading from the magnetometer: a stage after the tilt filter that corrects yaw only.

The tilt filter (:class:`~estimator.ComplementaryFilter`) gives each sample a quaternion body FRD -> NED
whose roll and pitch come from the accelerometer and whose yaw is the gyro integrated (and, with GNSS
velocity, aligned from the course over ground). This stage keeps one number of its own, the yaw offset
``delta``, and returns ``q_z(delta) * q_tilt``: a rotation about the NED vertical, so roll and pitch are
exactly those of the tilt filter and only the heading changes.

Each sample, the calibrated magnetometer is turned into NED with the corrected attitude; the horizontal
field should point to the declination (magnetic north, east of true north by ``declination_rad``). The
heading error ``e = wrap(declination - atan2(m_E, m_N))`` is corrected by the fraction
``k = T0 / (tau + T0)`` of a first-order low-pass of time constant ``heading_tau_s`` (the heading
counterpart of eq. 8: the gyro's yaw high-passed, the magnetometer's low-passed). The first samples
average the error (``k = 1 / n``) so that the heading is aligned at once.

Magnetic disturbances (a magnet, steel, motor currents) change the norm and the dip of the field.
Against a learned reference norm and dip, as VQF does (Laidig and Seel, Information Fusion 91, 2023,
sec. 3.5), a sample whose norm differs by more than ``norm_threshold`` (relative) or whose dip differs by
more than ``dip_threshold_rad`` marks the field disturbed; the heading is then held on the gyro (``k = 0``)
until the field has agreed with the reference for ``min_undisturbed_s``. A field that stays consistent
with itself (a candidate norm and dip) for ``new_field_s`` of rotation is a new reference: the field
changed for good (the vehicle moved indoors, the calibration changed) and is trusted again. A rejection
that lasts more than ``max_rejection_s`` falls back to a reduced gain so that a wrong reference cannot
freeze the heading for ever.

Units: the magnetometer may be in any unit (gauss, uT, counts): only its direction and its norm relative
to the learned reference are used. Calibration offsets are in the same unit as the input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .mag_calibration import MagCalibration
from .quaternion import rotation_vector_to_quat

__all__ = ["HeadingDiagnostics", "HeadingEstimate", "HeadingFilter", "HeadingParams", "HeadingSource",
           "HeadingState", "MagCalibration", "estimate_heading"]

_TWO_PI = 2.0 * math.pi


class HeadingSource(IntEnum):
    """What holds the heading at a sample."""

    GYRO = 0
    """Gyro only: no magnetometer, or the field is disturbed and no GNSS velocity aids; the heading drifts
    with the gyro's vertical bias (typically 0.1 to 1 deg/min for a MEMS gyro with its bias learnt)."""
    MAGNETOMETER = 1
    """The magnetometer corrected the heading at this sample, or at one less than ``max_gap_s`` before (a
    magnetometer slower than the IMU). A value repeated unchanged for longer is a held or stuck sensor: not."""
    GNSS = 2
    """The magnetometer is absent or disturbed and the tilt filter fuses GNSS velocity, which aligns and
    corrects the heading from the course over ground and the horizontal acceleration."""


# (field name, lower bound, strict?) for the numeric fields; the message says unit and meaning
_BOUNDS = {
    "heading_tau_s": (0.0, True, "time constant of the magnetometer heading correction in s"),
    "norm_threshold": (0.0, True, "relative field-norm difference that marks a disturbance (0.1 = 10 %)"),
    "dip_threshold_rad": (0.0, True, "dip-angle difference that marks a disturbance, rad"),
    "min_undisturbed_s": (0.0, False, "time the field must agree with the reference before it is used again, s"),
    "new_field_s": (0.0, True, "time of rotation in a self-consistent new field before it becomes the reference, s"),
    "new_field_first_s": (0.0, False, "time of a self-consistent field before it becomes the first reference, s"),
    "new_field_min_rate_rad_s": (0.0, False, "body rate above which time counts for a new field, rad/s"),
    "max_rejection_s": (0.0, False, "longest time the magnetometer is ignored before the reduced gain, s"),
    "rejection_factor": (1.0, False, "gain divisor after max_rejection_s, and recovery speed of that timer"),
    "reference_tau_s": (0.0, True, "time constant with which the reference norm and dip follow the field, s"),
    "min_horizontal_fraction": (0.0, False, "smallest horizontal share of the field used for heading"),
    "max_gap_s": (0.0, True, "longest step in s counted in the timers and the gain"),
    "innovation_sigmas": (0.0, False, "clip of the heading innovation in multiples of its RMS (0: no clip)"),
    "innovation_floor_rad": (0.0, True, "smallest clip of the heading innovation, rad"),
    "innovation_tau_s": (0.0, True, "time constant of the learned innovation RMS, s"),
    "max_heading_step_rad": (0.0, False, "heading step of the tilt filter absorbed, rad (0: none)"),
}


@dataclass(frozen=True)
class HeadingParams:
    """Parameters of :class:`HeadingFilter`. Defaults are VQF's (Laidig and Seel 2023, table 1) except
    where said."""

    heading_tau_s: float = 25.0
    """Time constant of the heading correction (s): the magnetometer's heading is low-passed with
    ``1 / (1 + p tau)``, the gyro's yaw high-passed. It trades the magnetometer's heading error (the field's
    inhomogeneity where the vehicle moves, and the tilt error times ``tan(dip)`` in the tilt compensation)
    against the drift of the gyro's yaw. Default 25 s, chosen on the BROAD TUNE trials (mean heading RMSE
    2.75 / 1.95 / 1.81 deg at 9 / 25 / 40 s; 40 s lost on the slow trial 01, where the bias drift shows);
    VQF's ``tauMag`` is 9 s. A vehicle whose gyro drifts faster than 0.05 deg/s wants it shorter."""
    norm_threshold: float = 0.1
    """Relative difference of the field norm from the reference that marks a disturbance (VQF's
    ``magNormTh``, 0.1)."""
    dip_threshold_rad: float = math.radians(10.0)
    """Difference of the dip from the reference that marks a disturbance, rad (VQF's ``magDipTh``, 10 deg)."""
    min_undisturbed_s: float = 0.5
    """The field must agree with the reference this long (s) before it is used again (VQF, 0.5 s)."""
    new_field_s: float = 20.0
    """A field consistent with itself for this long (s) while the vehicle turns faster than
    ``new_field_min_rate_rad_s`` replaces the reference (VQF's ``magNewTime``, 20 s): a field that keeps its
    norm and dip while the body rotates is the earth's, not the vehicle's own."""
    new_field_first_s: float = 5.0
    """The same for the first reference, counted whether or not the vehicle turns (s; VQF 5 s, counted only
    while turning there: a vehicle that starts at rest would otherwise have no reference)."""
    new_field_min_rate_rad_s: float = math.radians(20.0)
    """Body rate above which time counts towards a new field (rad/s; VQF's ``magNewMinGyr``, 20 deg/s)."""
    max_rejection_s: float = 60.0
    """Longest time (s) the magnetometer is ignored; longer, it corrects with the gain divided by
    ``rejection_factor`` (VQF's ``magMaxRejectionTime``, 60 s)."""
    rejection_factor: float = 2.0
    """Gain divisor past ``max_rejection_s``; that timer also falls this much faster than it rises (VQF, 2)."""
    reference_tau_s: float = 20.0
    """Time constant with which the undisturbed reference norm and dip follow the field (s; VQF's
    ``magRefTau``, 20 s)."""
    min_horizontal_fraction: float = 0.05
    """Smallest ratio of the horizontal field to its norm for which the heading is measured (near the
    magnetic poles, or with a badly wrong tilt, the horizontal direction is noise). Default 0.05."""
    declination_rad: float = 0.0
    """Magnetic declination, rad, positive east: the horizontal field points this far east of true north.
    0 gives magnetic heading. From ``--declination-deg`` or the World Magnetic Model at the position."""
    max_gap_s: float = 0.5
    """Longest step (s) between magnetometer samples counted in the timers and the gain; a longer gap counts
    as this long (the tilt filter's ``max_gap_s``)."""
    skip_repeated: bool = True
    """A sample equal in all three axes to the previous one is not a new measurement (a magnetometer slower
    than the IMU, its last value held): it is not used. Paired with the current attitude a held sample is off
    by the rotation since it was measured (BROAD: 29 % of the samples of trial 06 are held, at up to
    900 deg/s). Default True."""
    innovation_sigmas: float = 3.0
    """The heading innovation is clipped to this many times its learned RMS (0: not clipped). Default 3 (a
    Gaussian innovation exceeds it 0.3 % of the time). Measured: a magnet passing across the horizontal field
    (norm and dip nearly unchanged, so not detected) moved the simulated heading 0.39 deg instead of 0.98; on
    BROAD the mean heading RMSE is 1.95 / 1.63 deg (TUNE / CHECK) with it, 1.95 / 1.59 without."""
    innovation_floor_rad: float = math.radians(2.0)
    """Smallest clip, rad: twice the heading noise of a 3 mG magnetometer on a 0.2 G horizontal field (0.9 deg).
    Default 2 deg."""
    innovation_tau_s: float = 100.0
    """Time constant of the learned innovation RMS, s: long against a passing disturbance (a magnet passes in
    seconds), so that it does not raise its own clip. Default 100 s."""
    max_heading_step_rad: float = math.radians(0.5)
    """A change of the tilt filter's heading beyond its gyro integration larger than this in one sample (rad) is
    a step (its outright alignment from GNSS velocity): while the magnetometer holds the heading it is taken
    out of the output. 0 passes every step through. Default 0.5 deg: the tilt filter's continuous heading
    correction moves a few millidegrees per sample. Measured on the bench (takeoff, turbulence): the GNSS
    alignment stepped the heading by 6-7 deg, which the magnetometer then took 25 s to pull back."""
    soft_gate: bool = False
    """Below the disturbance thresholds, scale the gain by ``1 - d^2``, ``d`` the larger of the norm and dip
    deviations as a fraction of their thresholds: a field that drifts towards a disturbance (a magnet
    approaching) is trusted less before it is rejected. Default False: on BROAD it lowered the TUNE half's mean
    heading RMSE (1.95 -> 1.85 deg) but raised the CHECK half's (1.63 -> 1.72 deg)."""
    calibration: MagCalibration = field(default_factory=MagCalibration)
    """Hard- and soft-iron correction applied to every sample before anything else."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in _BOUNDS:
                lo, strict, what = _BOUNDS[f.name]
                v = getattr(self, f.name)
                ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and (
                    v > lo if strict else v >= lo)
                if not ok:
                    raise ValueError(f"{f.name} must be a finite number {'>' if strict else '>='} {lo} "
                                     f"({what}), got {v!r}")
        d = self.declination_rad
        if not (isinstance(d, int | float) and not isinstance(d, bool) and math.isfinite(d) and abs(d) <= math.pi):
            raise ValueError(f"declination_rad must be a finite angle in [-pi, pi] rad (east positive), got {d!r}")
        if not isinstance(self.calibration, MagCalibration):
            raise ValueError(f"calibration must be a MagCalibration, got {type(self.calibration).__name__}")


@dataclass(frozen=True)
class HeadingState:
    """Everything :class:`HeadingFilter` changes from step to step; readable and settable, so a run split and
    resumed equals one run."""

    yaw_offset_rad: float = 0.0
    """The correction ``delta``: the output is ``q_z(delta) * q_tilt``."""
    t_last_s: float = math.nan
    n_mag_used: int = 0
    """Magnetometer samples used so far (the start-up gain is ``1 / n``)."""
    ref_norm: float = 0.0
    """Learned reference field norm (input unit); 0 while none is learned."""
    ref_dip_rad: float = 0.0
    candidate_norm: float = 0.0
    candidate_dip_rad: float = 0.0
    candidate_s: float = 0.0
    disturbed: bool = False
    undisturbed_s: float = 0.0
    rejection_s: float = 0.0
    samples_skipped: int = 0
    """Samples whose attitude input was not finite or whose time did not increase (output held)."""
    mag_skipped: int = 0
    """Samples without a new usable magnetometer value: missing, not finite, zero, repeated (see
    ``skip_repeated``) or too vertical."""
    q_last: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    t_mag_s: float = math.nan
    """Time of the last magnetometer sample used (the gain and the timers count magnetometer time)."""
    mag_last: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    """The last raw magnetometer sample, to recognise a repeated (not updated) one."""
    mag_source: int = 0
    """The :class:`HeadingSource` of the last magnetometer sample: it holds until the next one, within
    ``max_gap_s``."""
    innovation_var_rad2: float = 0.0
    """Learned mean square of the (clipped) heading innovation, rad^2 (see ``innovation_sigmas``)."""
    q_tilt_last: tuple[float, float, float, float] | None = None
    """The previous sample's input (tilt filter) quaternion, to see the tilt filter's own heading steps."""
    steps_absorbed: int = 0
    """Heading steps of the tilt filter (its GNSS alignment) absorbed while the magnetometer held the heading."""


class HeadingDiagnostics(NamedTuple):
    """What the heading stage did at one sample: returned, never logged."""

    source: HeadingSource
    disturbed: bool
    """The field differs from the learned reference: the magnetometer is not used."""
    gain: float
    """Fraction of the heading error corrected at this sample (0 when not used)."""
    heading_error_rad: float
    """Magnetometer heading minus the estimate before the correction, rad; NaN when not measured."""
    yaw_offset_rad: float
    ref_norm: float
    """Learned reference field norm, input unit (0 until learned)."""
    ref_dip_rad: float
    """Learned reference dip, rad, positive down."""
    norm: float
    """This sample's calibrated field norm, input unit; NaN when not measured."""
    dip_rad: float


_ST = [f.name for f in fields(HeadingState)]
_I = {name: i for i, name in enumerate(_ST)}
(I_DELTA, I_T, I_N, I_RN, I_RD, I_CN, I_CD, I_CT, I_DIST, I_UT, I_RT, I_SKIP, I_MSKIP, I_Q, I_TM, I_MLAST,
 I_MSRC, I_IV, I_QT, I_NSTEP) = range(len(_ST))


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def _rotate(w: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


def _yawed(delta: float, w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """``q_z(delta) * q``: q turned about the NED vertical by ``delta``; ``w >= 0``."""
    c, s = math.cos(0.5 * delta), math.sin(0.5 * delta)
    qw, qx, qy, qz = c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w
    return (qw, qx, qy, qz) if qw >= 0.0 else (-qw, -qx, -qy, -qz)


def _consistent(p: HeadingParams, norm: float, dip: float, ref_norm: float, ref_dip: float) -> bool:
    return abs(norm - ref_norm) < p.norm_threshold * ref_norm and abs(dip - ref_dip) < p.dip_threshold_rad


def _track_field(s: list, p: HeadingParams, dt: float, norm: float, dip: float, rate: float) -> None:
    """Disturbance detection against the reference, and acceptance of a new field (VQF's rules, sec. 3.5)."""
    k_ref = dt / (p.reference_tau_s + dt)
    if s[I_RN] > 0.0:
        if _consistent(p, norm, dip, s[I_RN], s[I_RD]):
            s[I_UT] += dt
            if s[I_UT] >= p.min_undisturbed_s:
                s[I_DIST] = False
                s[I_RN] += k_ref * (norm - s[I_RN])
                s[I_RD] += k_ref * (dip - s[I_RD])
        else:
            s[I_UT] = 0.0
            s[I_DIST] = True
    if s[I_CN] > 0.0 and _consistent(p, norm, dip, s[I_CN], s[I_CD]):
        first = s[I_RN] == 0.0
        if first or rate >= p.new_field_min_rate_rad_s:
            s[I_CT] += dt
        s[I_CN] += k_ref * (norm - s[I_CN])
        s[I_CD] += k_ref * (dip - s[I_CD])
        if (first and s[I_CT] >= p.new_field_first_s) or (s[I_DIST] and s[I_CT] >= p.new_field_s):
            s[I_RN], s[I_RD] = s[I_CN], s[I_CD]
            s[I_DIST] = False
            s[I_UT] = p.min_undisturbed_s
    else:
        s[I_CT] = 0.0
        s[I_CN], s[I_CD] = norm, dip


def _gain(s: list, p: HeadingParams, dt: float, norm: float, dip: float) -> float:
    """The correction fraction: ``1 / n`` at start-up, ``T0 / (tau + T0)`` after; 0 while disturbed (reduced
    past ``max_rejection_s``). Below the thresholds, with ``soft_gate``, the gain falls with the square of the
    deviation from the reference, so that a disturbance growing towards the threshold pulls the heading less."""
    k = max(dt / (p.heading_tau_s + dt), 1.0 / (s[I_N] + 1))
    if p.soft_gate and s[I_RN] > 0.0 and not s[I_DIST]:
        dev = max(abs(norm - s[I_RN]) / (p.norm_threshold * s[I_RN]), abs(dip - s[I_RD]) / p.dip_threshold_rad)
        k *= max(1.0 - dev * dev, 0.0)
    if s[I_DIST]:
        if s[I_RT] <= p.max_rejection_s:
            s[I_RT] += dt
            return 0.0
        return k / p.rejection_factor
    s[I_RT] = max(s[I_RT] - p.rejection_factor * dt, 0.0)
    return k


def _absorb_heading_step(s: list, p: HeadingParams, q: tuple, rates: tuple, dt: float) -> None:
    """While the magnetometer holds the heading, a step in the tilt filter's own heading (its outright alignment
    from GNSS velocity, a re-initialisation) is taken out of the output: ``c = q * inv(q_last exp(w dt / 2))``
    is what the tilt filter changed beyond the gyro in this step, and its part about the vertical,
    ``2 atan2(c_z, c_w)``, is subtracted from ``delta`` when larger than ``max_heading_step_rad``. Smaller,
    continuous corrections pass (the magnetometer pulls them back with its own time constant)."""
    if s[I_MSRC] != HeadingSource.MAGNETOMETER or s[I_DIST] or s[I_N] == 0:
        return
    aw, ax, ay, az = s[I_QT]
    rw, rx, ry, rz = rotation_vector_to_quat(rates[0] * dt, rates[1] * dt, rates[2] * dt)  # exp(w dt / 2)
    pw, px, py, pz = (aw * rw - ax * rx - ay * ry - az * rz, aw * rx + ax * rw + ay * rz - az * ry,
                      aw * ry - ax * rz + ay * rw + az * rx, aw * rz + ax * ry - ay * rx + az * rw)
    qw, qx, qy, qz = q
    # c = q * conj(p): only its w and z are needed
    cw = qw * pw + qx * px + qy * py + qz * pz
    cz = -qw * pz - qx * py + qy * px + qz * pw
    step = _wrap(2.0 * math.atan2(cz, cw))
    if abs(step) > p.max_heading_step_rad:
        s[I_DELTA] = _wrap(s[I_DELTA] - step)
        s[I_NSTEP] += 1


def _clipped_innovation(s: list, p: HeadingParams, dt: float, err: float) -> float:
    """The heading innovation clipped to ``innovation_sigmas`` times its learned RMS (at least
    ``innovation_floor_rad``): a disturbance that turns the field without changing its norm or dip (a magnet
    across the horizontal field) then pulls the heading by at most ``k * clip`` per sample, while a real
    heading offset (after a long stretch on the gyro) is still corrected, at that bounded rate."""
    if p.innovation_sigmas <= 0.0:
        return err
    n = s[I_N]
    clip = max(p.innovation_sigmas * math.sqrt(s[I_IV]), p.innovation_floor_rad) if n > 0 else math.pi
    used = min(max(err, -clip), clip)
    k_var = max(dt / (p.innovation_tau_s + dt), 1.0 / (n + 1))
    s[I_IV] += k_var * (used * used - s[I_IV])
    return used


def _vector(v) -> tuple[float, float, float] | None:
    """Three finite floats, or None for anything else (missing, NaN, not a 3-vector)."""
    if v is None:
        return None
    try:
        x, y, z = v
        x, y, z = float(x), float(y), float(z)
    except (TypeError, ValueError):
        return None
    return (x, y, z) if math.isfinite(x + y + z) else None


def _step(s: list, p: HeadingParams, t: float, q: tuple, gyro: tuple, mag: tuple | None, gnss: bool
          ) -> tuple[tuple[float, float, float, float], HeadingDiagnostics]:
    nan = math.nan
    try:
        qw, qx, qy, qz = q
        qw, qx, qy, qz, t = float(qw), float(qx), float(qy), float(qz), float(t)
    except (TypeError, ValueError):
        qw = qx = qy = qz = t = nan
    if t - s[I_T] < -p.max_gap_s:  # the clock was reset (a reboot): start its count again, keep the heading
        s[I_T] = s[I_TM] = nan
    dt = t - s[I_T] if s[I_T] == s[I_T] else 0.0
    if not (math.isfinite(qw + qx + qy + qz + t) and qw * qw + qx * qx + qy * qy + qz * qz > 0.5) or dt < 0.0 or (
            dt == 0.0 and s[I_T] == t):
        s[I_SKIP] += 1
        return s[I_Q], _diag(s, HeadingSource.GYRO, 0.0, nan, nan, nan)
    g = _vector(gyro)
    if s[I_QT] is not None and g is not None and p.max_heading_step_rad > 0.0:
        _absorb_heading_step(s, p, (qw, qx, qy, qz), g, dt)
    s[I_QT] = (qw, qx, qy, qz)
    s[I_T] = t
    out = _yawed(s[I_DELTA], qw, qx, qy, qz)
    fallback = HeadingSource.GNSS if gnss else HeadingSource.GYRO
    m = None
    raw = _vector(mag)
    if raw is not None and not (p.skip_repeated and raw == s[I_MLAST]):
        m = p.calibration.apply(*raw)
        s[I_MLAST] = raw
    norm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]) if m is not None else 0.0
    if norm <= 0.0:
        s[I_MSKIP] += 1
        s[I_Q] = out
        recent = s[I_MSRC] == HeadingSource.MAGNETOMETER and t - s[I_TM] <= p.max_gap_s
        return out, _diag(s, HeadingSource.MAGNETOMETER if recent else fallback, 0.0, nan, nan, nan)
    dt = min(t - s[I_TM], p.max_gap_s) if s[I_TM] == s[I_TM] else 0.0
    s[I_TM] = t
    mn, me, md = _rotate(*out, *m)
    horizontal = math.hypot(mn, me)
    dip = math.atan2(md, horizontal)
    _track_field(s, p, dt, norm, dip, math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) if g is not None else 0.0)
    if horizontal < p.min_horizontal_fraction * norm:
        s[I_MSKIP] += 1
        s[I_Q] = out
        s[I_MSRC] = fallback
        return out, _diag(s, fallback, 0.0, nan, norm, dip)
    err = _wrap(p.declination_rad - math.atan2(me, mn))
    k = _gain(s, p, dt, norm, dip)
    if k > 0.0:
        used = _clipped_innovation(s, p, dt, err)
        s[I_N] += 1
        s[I_DELTA] = _wrap(s[I_DELTA] + k * used)
        out = _yawed(s[I_DELTA], qw, qx, qy, qz)
    s[I_Q] = out
    s[I_MSRC] = HeadingSource.MAGNETOMETER if k > 0.0 else fallback
    return out, _diag(s, s[I_MSRC], k, err, norm, dip)


def _diag(s: list, source: HeadingSource, k: float, err: float, norm: float, dip: float) -> HeadingDiagnostics:
    return HeadingDiagnostics(source, bool(s[I_DIST]), k, err, s[I_DELTA], s[I_RN], s[I_RD], norm, dip)


class HeadingFilter:
    """The heading stage, one sample at a time: ``update(t_s, q_tilt, rates_rad_s, mag)`` -> (q, diagnostics).

    ``q_tilt``: the tilt filter's quaternion body FRD -> NED for this sample; ``rates_rad_s``: the body rates
    less the tilt filter's gyro bias (``Attitude.rates_rad_s``: for the new-field rule, and to tell the tilt
    filter's own heading steps from its gyro integration); ``mag``: the magnetometer, body FRD, any unit, or
    None / NaN when not measured at this sample; ``gnss_heading``: the tilt filter fuses GNSS velocity at this
    sample (its heading is observable without the magnetometer). Bad input is skipped and counted, never raised.
    """

    def __init__(self, params: HeadingParams | None = None, state: HeadingState | None = None) -> None:
        if params is not None and not isinstance(params, HeadingParams):
            raise ValueError(f"params must be a HeadingParams, got {type(params).__name__}")
        self.params = params if params is not None else HeadingParams()
        self.state = state if state is not None else HeadingState()

    @property
    def state(self) -> HeadingState:
        v = list(self._s)
        v[I_DIST] = bool(v[I_DIST])
        v[I_N], v[I_SKIP], v[I_MSKIP], v[I_MSRC] = int(v[I_N]), int(v[I_SKIP]), int(v[I_MSKIP]), int(v[I_MSRC])
        v[I_NSTEP] = int(v[I_NSTEP])
        v[I_QT] = None if v[I_QT] is None else tuple(v[I_QT])
        v[I_Q], v[I_MLAST] = tuple(v[I_Q]), tuple(v[I_MLAST])
        return HeadingState(*v)

    @state.setter
    def state(self, state: HeadingState) -> None:
        if not isinstance(state, HeadingState):
            raise ValueError(f"state must be a HeadingState, got {type(state).__name__}")
        self._s = [getattr(state, n) for n in _ST]
        self._s[I_Q], self._s[I_MLAST] = tuple(self._s[I_Q]), tuple(self._s[I_MLAST])
        self._s[I_QT] = None if self._s[I_QT] is None else tuple(self._s[I_QT])

    def reset(self) -> None:
        self.state = HeadingState()

    def update(self, t_s: float, q_tilt, rates_rad_s, mag, gnss_heading: bool = False
               ) -> tuple[tuple[float, float, float, float], HeadingDiagnostics]:
        return _step(self._s, self.params, t_s, q_tilt, rates_rad_s, mag, bool(gnss_heading))


@dataclass(frozen=True)
class HeadingEstimate:
    """Per-sample results of :func:`estimate_heading`."""

    q: np.ndarray
    """(N, 4) body FRD -> NED with the corrected heading."""
    source: np.ndarray
    """(N,) :class:`HeadingSource` values."""
    disturbed: np.ndarray
    gain: np.ndarray
    heading_error_rad: np.ndarray
    yaw_offset_rad: np.ndarray
    ref_norm: np.ndarray
    ref_dip_rad: np.ndarray
    final_state: HeadingState


def estimate_heading(t_s, q_tilt, rates_rad_s, mag, params: HeadingParams | None = None, *, gnss_heading=None,
                     initial_state: HeadingState | None = None) -> HeadingEstimate:
    """The heading stage over a whole record: the same loop as :meth:`HeadingFilter.update`, so the same
    numbers. ``t_s`` (N,), ``q_tilt`` (N, 4), ``rates_rad_s`` (N, 3) (``Estimate.rates_rad_s``), ``mag``
    (N, 3) or None (rows of NaN where not measured), ``gnss_heading`` (N,) bool or None."""
    t = np.asarray(t_s, float).reshape(-1)
    n = len(t)
    q = np.asarray(q_tilt, float)
    gyro = np.asarray(rates_rad_s, float)
    m = np.full((n, 3), np.nan) if mag is None else np.asarray(mag, float)
    for name, a, w in (("q_tilt", q, 4), ("rates_rad_s", gyro, 3), ("mag", m, 3)):
        if a.shape != (n, w):
            raise ValueError(f"{name} must have shape {(n, w)}, got {a.shape}")
    gnss = np.zeros(n, bool) if gnss_heading is None else np.asarray(gnss_heading, bool).reshape(-1)
    if gnss.shape != (n,):
        raise ValueError(f"gnss_heading must have shape {(n,)}, got {gnss.shape}")
    f = HeadingFilter(params, initial_state)
    q_out = np.empty((n, 4))
    d = np.empty((n, 7))
    step, s, p = _step, f._s, f.params
    for i, (ti, qi, gi, mi, ai) in enumerate(zip(t.tolist(), q.tolist(), gyro.tolist(), m.tolist(), gnss.tolist(),
                                                 strict=True)):
        qo, dg = step(s, p, ti, qi, gi, mi, ai)
        q_out[i] = qo
        d[i] = dg[:7]
    return HeadingEstimate(q=q_out, source=d[:, 0].astype(np.int64), disturbed=d[:, 1] > 0.5, gain=d[:, 2],
                           heading_error_rad=d[:, 3], yaw_offset_rad=d[:, 4], ref_norm=d[:, 5], ref_dip_rad=d[:, 6],
                           final_state=f.state)
