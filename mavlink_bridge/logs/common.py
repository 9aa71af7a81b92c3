"""What every log reader returns: the estimator's SI samples, the autopilot's own attitude, aiding,
the autopilot's vibration figures, and an account of what was skipped.

Readers convert at the edge (units and frames of each format, see ``../shared/data/README.md``):
everything here is SI, body FRD, earth NED, quaternions ``[w, x, y, z]`` body -> NED, and ``t_s`` is
the log's own clock in seconds since the autopilot booted, as recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..samples import ImuTable

__all__ = ["LogFormatError", "LogRead", "ReadCounts", "ReferenceAttitude", "Vibration", "place_aiding",
           "clean_imu", "quat_from_euler_deg", "untrim"]


class LogFormatError(ValueError):
    """The file is not a log this reader understands, or holds nothing usable; the message says which."""


@dataclass
class ReadCounts:
    """What a reader kept and what it skipped, by reason (never raised, always counted)."""

    records: dict[str, int] = field(default_factory=dict)
    """Decoded records per message name."""
    skipped: dict[str, int] = field(default_factory=dict)
    """Skipped records or bytes per reason (corrupt, truncated, unknown message type, ...)."""
    notes: list[str] = field(default_factory=list)

    def skip(self, reason: str, n: int = 1) -> None:
        if n:
            self.skipped[reason] = self.skipped.get(reason, 0) + int(n)

    def summary(self) -> str:
        used = ", ".join(f"{n} {name}" for name, n in self.records.items() if n)
        text = f"read {used or 'nothing'}"
        if self.skipped:
            text += "; skipped " + ", ".join(f"{n} {reason}" for reason, n in self.skipped.items())
        return text


@dataclass
class ReferenceAttitude:
    """The autopilot's own attitude estimate: ``q`` (N, 4) body FRD -> NED at ``t_s`` (N,)."""

    t_s: np.ndarray
    q: np.ndarray
    source: str
    """What it is, e.g. ``"ATT (ArduPilot EKF, deg)"``."""

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass
class Vibration:
    """The autopilot's own vibration and clipping figures (ArduPilot VIBE / MAVLink VIBRATION)."""

    t_s: np.ndarray
    level_m_s2: np.ndarray
    """(N, 3) vibration level per axis, m/s^2 (ArduPilot: RMS of the high-passed accelerometer)."""
    clip_count: np.ndarray
    """(N,) accelerometer clipping events so far (cumulative, all IMUs added up)."""


@dataclass
class LogRead:
    """Everything a reader got out of one log."""

    path: str
    format: str
    """``dataflash``, ``tlog``, ``ulog`` or ``csv``."""
    imu: ImuTable
    imu_source: str
    """Which messages and instance the samples come from, and their unit conversion."""
    imu_instances: list[int]
    """The IMU instances present in the log (choose one with ``--imu N``)."""
    reference: ReferenceAttitude | None
    alternatives: dict[str, ReferenceAttitude]
    """Other attitude estimates in the log (AHR2, NKQ1, AHRS2, ...), by message name."""
    vibration: Vibration | None
    autopilot: str
    """Autopilot and version as found in the log (``"ArduCopter V4.0.3"``), or ``"unknown"``."""
    counts: ReadCounts
    params: dict[str, float] = field(default_factory=dict)
    """The autopilot's parameters as logged (ArduPilot PARM / PARAM_VALUE), for example ``COMPASS_OFS_X``."""
    position_deg: tuple[float, float, float] | None = None
    """The first GNSS position (latitude, longitude in degrees, altitude in m), for the declination."""
    velocity_source: str | None = None
    """Where the velocity (``imu.vel_ned_m_s``) comes from, when the log says so: ``VELOCITY_FROM_AUTOPILOT``
    (the autopilot's own estimate) or ``VELOCITY_FROM_RECEIVER``; None: no velocity, or a receiver's
    (:func:`~mavlink_bridge.live.decode.with_velocity_source` fits the parameters to it)."""

    @property
    def duration_s(self) -> float:
        return float(self.imu.t_s[-1] - self.imu.t_s[0]) if len(self.imu) > 1 else 0.0

    @property
    def imu_rate_hz(self) -> float:
        if len(self.imu) < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.imu.t_s)))


def quat_from_euler_deg(roll_deg, pitch_deg, yaw_deg) -> np.ndarray:
    """(N, 4) quaternions body FRD -> NED from ZYX Euler angles in degrees (ArduPilot ATT/AHR2)."""
    from gyrovert.estimator.quaternion import from_euler_array

    r, p, y = (np.radians(np.asarray(a, dtype=float)) for a in (roll_deg, pitch_deg, yaw_deg))
    return np.asarray(from_euler_array(r, p, y))


def untrim(q_vehicle: np.ndarray, trim_x_rad: float, trim_y_rad: float) -> np.ndarray:
    """ArduPilot's attitude (ATT, AHR2, ATTITUDE) is of the *vehicle* body: the IMU's (autopilot body)
    attitude rotated by the ``AHRS_TRIM_X/Y`` parameters; the logged IMU samples are in the autopilot
    body. This puts the reference back into the IMU's frame: ``q_imu = q_vehicle * q(trim_x, trim_y, 0)``
    (checked against the EKF's own NKQ quaternions, which are of the autopilot body: 0.01 deg)."""
    from gyrovert.estimator.quaternion import from_euler_array, multiply_array

    q_trim = from_euler_array(np.array(trim_x_rad), np.array(trim_y_rad), np.array(0.0))
    return multiply_array(q_vehicle, np.broadcast_to(q_trim, q_vehicle.shape))


def clean_imu(t_s: np.ndarray, gyro: np.ndarray, accel: np.ndarray, counts: ReadCounts
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop samples with a non-finite value or a time that does not increase (the CSV contract's
    rule), counting them, so the table can be written and read back unchanged."""
    t_s = np.asarray(t_s, dtype=float)
    finite = np.isfinite(t_s) & np.all(np.isfinite(gyro), axis=1) & np.all(np.isfinite(accel), axis=1)
    counts.skip("IMU samples with a non-finite value", int((~finite).sum()))
    t_s, gyro, accel = t_s[finite], gyro[finite], accel[finite]
    if len(t_s):
        running_max = np.maximum.accumulate(t_s)
        increasing = np.ones(len(t_s), bool)
        increasing[1:] = t_s[1:] > running_max[:-1]
        counts.skip("IMU samples whose time did not increase", int((~increasing).sum()))
        t_s, gyro, accel = t_s[increasing], gyro[increasing], accel[increasing]
    return t_s, gyro, accel


def place_aiding(t_imu: np.ndarray, t_aid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Put each aiding measurement on the first IMU sample at or after its time (NaN elsewhere),
    the CSV contract's "not measured at this sample" convention."""
    values = np.asarray(values, dtype=float)
    out = np.full((len(t_imu),) + values.shape[1:], np.nan)
    if len(t_imu) == 0 or len(t_aid) == 0:
        return out
    idx = np.searchsorted(t_imu, t_aid, side="left")
    ok = idx < len(t_imu)
    # one measurement per IMU sample: the newest one wins
    out[idx[ok]] = values[ok]
    return out
