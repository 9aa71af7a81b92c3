"""The values that go in and out of the estimator: an IMU sample, an attitude, diagnostics, state.

Frames: body FRD, earth NED; quaternions Hamilton ``[w, x, y, z]`` rotating body FRD into NED.
Units are SI and appear in the field names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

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
    """The tilt was (re-)initialised from the accelerometer: first sample, a gap (not held, see
    ``GAP_HELD``), or a timestamp that jumped back (a reboot). The heading is kept."""
    ACCEL_UNUSABLE = 32
    """The specific-force norm was below ``min_accel_norm_m_s2``: a gyro-only step."""
    GATED = 64
    """Prolonged acceleration detected: the accelerometer correction is off, the gyro runs alone."""
    AT_REST = 128
    """Rest detected (gyro and accelerometer steady): the gyro bias is learnt from the mean gyro."""
    RECOVERY = 256
    """The closed gate reopened by the recovery rule: the specific force has been at g for a window (the
    acceleration is over), or a steady turn gives the vertical; the low-pass restarted from this sample."""
    AIDED_AIRSPEED = 512
    """The specific force was compensated with the kinematic acceleration from airspeed."""
    AIDED_VELOCITY = 1024
    """The specific force was compensated with the acceleration from NED (GPS) velocity."""
    STEADY_TURN = 4096
    """Unaided, a steady coordinated turn was recognised: the rotation axis served as the vertical."""
    VELOCITY_OBSERVER = 8192
    """The attitude is the velocity observer's (GNSS velocity fused in the error-state filter of
    ``estimator/velocity_observer.py``); the gated filter runs beside it, slaved to its attitude."""
    GAP_HELD = 2048
    """A gap longer than ``max_gap_s`` (but not longer than ``hold_gap_s``), during which the vehicle was
    accelerating (the accelerometer's norm is not g), was not integrated: the attitude was held across it."""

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


# Attitude and Diagnostics are read-only records over one flat tuple (layout below) rather than dataclasses:
# the streaming filter returns one per sample, and building a tuple subclass from the tuple the kernel
# returns costs a tenth of a frozen dataclass's __init__ (about 0.3 us against 2 us on our 2-core machine),
# which is what per-sample update() from Python is made of once the kernel is compiled. Fields are read as
# attributes, exactly as before; the records are immutable (no __dict__, no setters) and compare by value.
R_T, R_QW, R_QX, R_QY, R_QZ, R_ROLL, R_PITCH, R_YAW, R_WX, R_WY, R_WZ = range(11)
R_STATUS, R_WEIGHT, R_TILT_ERR, R_BX, R_BY, R_BZ, R_SIGMA, R_N_USED, R_N_SKIPPED, R_N_RESETS, R_TAU = range(11, 22)
N_RECORD = 22
_tuple_new = tuple.__new__


def _field(i: int, doc: str) -> property:
    return property(itemgetter(i), doc=doc)


class Diagnostics(tuple):
    """What the filter did in the last step: returned, never logged."""

    __slots__ = ()

    def __new__(cls, status: int, accel_weight: float, tilt_error_rad: float, gyro_bias_rad_s: Vector3,
                predicted_tilt_sigma_rad: float, samples_used: int, samples_skipped: int, resets: int,
                tau_s: float = math.nan) -> Diagnostics:
        bx, by, bz = gyro_bias_rad_s
        return _tuple_new(cls, (math.nan,) * 11 + (status, accel_weight, tilt_error_rad, bx, by, bz,
                                                   predicted_tilt_sigma_rad, samples_used, samples_skipped,
                                                   resets, tau_s))

    status = _field(R_STATUS, "Bit flags, see :class:`Status`.")
    accel_weight = _field(R_WEIGHT, """Fraction ``1 - k = T0 / (tau + T0)`` of the tilt error corrected in this
    step (eq. 8); 0 when the accelerometer was not used.""")
    tilt_error_rad = _field(R_TILT_ERR, """Angle between the measured specific force and the one predicted by the
    gyro-propagated attitude, before the correction (rad); NaN when not computed in this step.""")
    gyro_bias_rad_s = property(itemgetter(R_BX, R_BY, R_BZ), doc="Gyro bias subtracted in this step (rad/s, FRD).")
    predicted_tilt_sigma_rad = _field(R_SIGMA, "Eq. (6) RMS tilt error for the configured noise; NaN when the "
                                               "noise figures are not given.")
    samples_used = _field(R_N_USED, "Samples used since the filter was created or reset.")
    samples_skipped = _field(R_N_SKIPPED, "Samples skipped (bad input, time not increasing).")
    resets = _field(R_N_RESETS, "(Re-)initialisations from the accelerometer.")
    tau_s = _field(R_TAU, "Time constant of the accelerometer low-pass in this step (s): adaptive in the gated "
                          "filter.")

    @property
    def gated(self) -> bool:
        return bool(self.status & Status.GATED)

    @property
    def at_rest(self) -> bool:
        return bool(self.status & Status.AT_REST)

    def __repr__(self) -> str:
        return (f"Diagnostics(status={self.status!r}, accel_weight={self.accel_weight!r}, "
                f"tilt_error_rad={self.tilt_error_rad!r}, gyro_bias_rad_s={self.gyro_bias_rad_s!r}, "
                f"predicted_tilt_sigma_rad={self.predicted_tilt_sigma_rad!r}, samples_used={self.samples_used!r}, "
                f"samples_skipped={self.samples_skipped!r}, resets={self.resets!r}, tau_s={self.tau_s!r})")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Diagnostics) and tuple.__eq__(self[R_STATUS:], other[R_STATUS:])

    def __ne__(self, other: object) -> bool:
        return not self == other

    __hash__ = tuple.__hash__


class Attitude(tuple):
    """The estimate after one sample (an immutable record; fields as attributes).

    ``q``: quaternion body FRD -> NED, ``[w, x, y, z]``, ``w >= 0``. ``roll_rad, pitch_rad, yaw_rad``: ZYX
    Euler angles (the MAVLink ``ATTITUDE`` convention); yaw is gyro-integrated only: it starts at 0 and
    drifts, the accelerometer cannot see heading. ``rates_rad_s``: body rates (gyro minus bias), rad/s, FRD.
    """

    __slots__ = ()

    def __new__(cls, t_s: float, q: tuple[float, float, float, float], roll_rad: float, pitch_rad: float,
                yaw_rad: float, rates_rad_s: Vector3, diagnostics: Diagnostics) -> Attitude:
        qw, qx, qy, qz = q
        wx, wy, wz = rates_rad_s
        return _tuple_new(cls, (t_s, qw, qx, qy, qz, roll_rad, pitch_rad, yaw_rad, wx, wy, wz)
                          + tuple(diagnostics)[R_STATUS:])

    t_s = _field(R_T, "Time of the sample, s (sensor clock).")
    q = property(itemgetter(R_QW, R_QX, R_QY, R_QZ), doc="Quaternion body FRD -> NED, [w, x, y, z], w >= 0.")
    roll_rad = _field(R_ROLL, "ZYX roll, rad.")
    pitch_rad = _field(R_PITCH, "ZYX pitch, rad.")
    yaw_rad = _field(R_YAW, "ZYX yaw, rad (gyro-integrated only).")
    rates_rad_s = property(itemgetter(R_WX, R_WY, R_WZ), doc="Body rates (gyro minus bias), rad/s, FRD.")

    @property
    def diagnostics(self) -> Diagnostics:
        return _tuple_new(Diagnostics, self)

    def __repr__(self) -> str:
        return (f"Attitude(t_s={self.t_s!r}, q={self.q!r}, roll_rad={self.roll_rad!r}, "
                f"pitch_rad={self.pitch_rad!r}, yaw_rad={self.yaw_rad!r}, rates_rad_s={self.rates_rad_s!r}, "
                f"diagnostics={self.diagnostics!r})")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Attitude) and tuple.__eq__(self, other)

    def __ne__(self, other: object) -> bool:
        return not self == other

    __hash__ = tuple.__hash__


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
