"""The values that go in and out of the estimator: an IMU sample, an attitude, diagnostics, state.

Frames: body FRD, earth NED; quaternions Hamilton ``[w, x, y, z]`` rotating body FRD into NED.
Units are SI and appear in the field names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ImuSample", "Attitude", "Diagnostics", "FilterState", "Status"]

Vector3 = tuple[float, float, float]


class Status:
    """Bit flags in :attr:`Diagnostics.status`, describing what the last ``update`` did."""

    INITIALISED = 1
    """The attitude is valid (the filter has been initialised from an accelerometer sample)."""
    ACCEL_USED = 2
    """The accelerometer correction was applied in this step."""
    SKIPPED_BAD_INPUT = 4
    """The sample had a non-finite value and was skipped; the attitude is the previous one."""
    SKIPPED_TIME = 8
    """The timestamp did not increase (duplicate or out of order) and the sample was skipped."""
    RESET = 16
    """The tilt was (re-)initialised from the accelerometer: first sample, a gap longer than
    ``max_gap_s``, or a timestamp that jumped back (a reboot). The heading is kept."""
    ACCEL_UNUSABLE = 32
    """The specific-force norm was below ``min_accel_norm_m_s2``: a gyro-only step."""
    GATED = 64
    """Prolonged acceleration detected: the accelerometer correction is off, the gyro runs alone."""
    AT_REST = 128
    """Rest detected (gyro and accelerometer steady): the gyro bias is learnt from the mean gyro."""
    RECOVERY = 256
    """The gate stayed closed too long and is forced open (the recovery rule)."""
    AIDED_AIRSPEED = 512
    """The specific force was compensated with the kinematic acceleration from airspeed."""
    AIDED_VELOCITY = 1024
    """The specific force was compensated with the acceleration from NED (GPS) velocity."""

    @staticmethod
    def describe(status: int) -> list[str]:
        """The names of the flags set in ``status``."""
        return [name for name, bit in vars(Status).items()
                if name.isupper() and isinstance(bit, int) and status & bit]


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample in SI units, body FRD.

    ``accel_m_s2`` is the specific force: level and at rest it reads ``(0, 0, -g)``.
    The optional fields are the aiding a flight controller may also have.
    """

    t_s: float
    gyro_rad_s: Vector3
    accel_m_s2: Vector3
    mag_gauss: Vector3 | None = None
    airspeed_m_s: float | None = None
    vel_ned_m_s: Vector3 | None = None


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """What the filter did in the last step: returned, never logged."""

    status: int
    """Bit flags, see :class:`Status`."""
    accel_weight: float
    """Fraction ``1 - k = T0 / (tau + T0)`` of the tilt error corrected in this step (eq. 8); 0 when
    the accelerometer was not used."""
    tilt_error_rad: float
    """Angle between the measured specific force and the one predicted by the gyro-propagated
    attitude, before the correction (rad); NaN when not computed in this step."""
    gyro_bias_rad_s: Vector3
    """Gyro bias subtracted in this step (rad/s, body FRD)."""
    predicted_tilt_sigma_rad: float
    """Eq. (6) RMS tilt error for the configured noise; NaN when the noise figures are not given."""
    samples_used: int
    samples_skipped: int
    resets: int
    tau_s: float = math.nan
    """Time constant of the accelerometer low-pass in this step (s): adaptive in the gated filter."""

    @property
    def gated(self) -> bool:
        return bool(self.status & Status.GATED)

    @property
    def at_rest(self) -> bool:
        return bool(self.status & Status.AT_REST)


@dataclass(frozen=True, slots=True)
class Attitude:
    """The estimate after one sample."""

    t_s: float
    q: tuple[float, float, float, float]
    """Quaternion body FRD -> NED, ``[w, x, y, z]``, ``w >= 0``."""
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    """ZYX Euler angles (the MAVLink ``ATTITUDE`` convention). Yaw is gyro-integrated only: it
    starts at 0 and drifts, the accelerometer cannot see heading."""
    rates_rad_s: Vector3
    """Body rates (gyro minus bias), rad/s, FRD."""
    diagnostics: Diagnostics


@dataclass(frozen=True, slots=True)
class FilterState:
    """Everything that changes from step to step; readable and settable, so a run can be split,
    saved and resumed with identical results."""

    q: tuple[float, float, float, float]
    gyro_bias_rad_s: Vector3
    t_last_s: float
    initialised: bool
    samples_used: int = 0
    samples_skipped: int = 0
    resets: int = 0
    memory: tuple[float, ...] | None = None
    """The gated filter's internal memory (inertial-frame low-pass, rest and gate statistics, aiding
    history) in the kernel's layout, so a saved state resumes exactly. None in a state built by hand:
    the filter then starts its memory afresh from ``q`` at the next sample."""
