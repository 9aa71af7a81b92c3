"""MAVLink IMU and aiding messages -> the estimator's SI sample (the unit conversion happens here only).

Units on the wire (MAVLink common.xml, and what the autopilots actually send):

* ``SCALED_IMU``, ``SCALED_IMU2``, ``SCALED_IMU3``: int16 milli-g, milli-rad/s, milli-gauss (by the spec).
* ``RAW_IMU``: the spec calls it "raw" (sensor counts); ArduPilot fills it with the same milli-units
  as ``SCALED_IMU``. A :class:`UnitProfile` says which, so another autopilot's counts can be scaled.
* ``HIGHRES_IMU`` (PX4): float m/s^2, rad/s, gauss, with a ``fields_updated`` bitmask.

All of them are body FRD, and the accelerometer reports specific force (level at rest: z = -1 g),
so no axis change is needed. An int16 field at the end of its range (-32768 or 32767) means the
value was clipped; a clipped accelerometer has no usable direction, so that sample is fed to the
estimator as gyro-only (an accelerometer of zero norm, see ``FilterParams.min_accel_norm_m_s2``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from gyrovert.estimator import STANDARD_GRAVITY_M_S2

__all__ = ["UnitProfile", "PROFILES", "profile_name_for_heartbeat", "ImuReading", "IMU_MESSAGES", "decode_imu",
           "decode_airspeed", "decode_velocity_ned", "imu_instance"]

INT16_MIN, INT16_MAX = -32768, 32767
MILLI_G_M_S2 = STANDARD_GRAVITY_M_S2 / 1000.0

IMU_MESSAGES = ("HIGHRES_IMU", "RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
"""The IMU messages gyrovert reads."""

# HIGHRES_IMU.fields_updated bits (HIGHRES_IMU_UPDATED_FLAGS)
_HR_ACCEL = 0b000000111
_HR_GYRO = 0b000111000
_HR_MAG = 0b111000000


@dataclass(frozen=True)
class UnitProfile:
    """How one autopilot fills the IMU messages: the SI value of one unit of ``RAW_IMU``'s fields,
    and which message it streams by default."""

    name: str
    raw_accel_m_s2_per_lsb: float
    """``RAW_IMU.xacc`` unit in m/s^2 (ArduPilot: 1 milli-g)."""
    raw_gyro_rad_s_per_lsb: float
    """``RAW_IMU.xgyro`` unit in rad/s (ArduPilot: 1 milli-rad/s)."""
    raw_mag_gauss_per_lsb: float
    """``RAW_IMU.xmag`` unit in gauss (ArduPilot: 1 milli-gauss)."""
    imu_message: str
    """The message requested from this autopilot."""

    def __post_init__(self) -> None:
        for name in ("raw_accel_m_s2_per_lsb", "raw_gyro_rad_s_per_lsb", "raw_mag_gauss_per_lsb"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite scale > 0, got {v!r}")
        if self.imu_message not in IMU_MESSAGES:
            raise ValueError(f"imu_message must be one of {', '.join(IMU_MESSAGES)}, got {self.imu_message!r}")


PROFILES: dict[str, UnitProfile] = {
    "ardupilot": UnitProfile("ardupilot", MILLI_G_M_S2, 1e-3, 1e-3, "RAW_IMU"),
    "px4": UnitProfile("px4", MILLI_G_M_S2, 1e-3, 1e-3, "HIGHRES_IMU"),
    # Anything else (MAV_AUTOPILOT_GENERIC, iNav, a custom board): HIGHRES_IMU, whose float SI units the
    # spec fixes; RAW_IMU's "raw counts" have no spec'd scale, so milli-units are only a guess (--raw-*-scale).
    "generic": UnitProfile("generic", MILLI_G_M_S2, 1e-3, 1e-3, "HIGHRES_IMU"),
}


def profile_name_for_heartbeat(autopilot_field: int) -> str:
    """The profile for a HEARTBEAT's ``autopilot`` field (MAV_AUTOPILOT): ArduPilot, PX4, else generic."""
    from .mav import mavlink

    return {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot", mavlink.MAV_AUTOPILOT_PX4: "px4"}.get(
        int(autopilot_field), "generic")


@dataclass(frozen=True, slots=True)
class ImuReading:
    """One decoded IMU message, SI, body FRD; ``time_us`` as sent (boot or Unix time, see timebase)."""

    time_us: int
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]
    accel_clipped: bool
    gyro_clipped: bool
    accel_valid: bool = True
    gyro_valid: bool = True
    mag: tuple[float, float, float] | None = None
    """Magnetometer, gauss, body FRD; None when the message has none (all zero) or did not update it."""


def imu_instance(msg) -> int:
    """Which IMU a message describes: ``SCALED_IMU2`` is IMU 1, ``SCALED_IMU3`` IMU 2, ``RAW_IMU`` and
    ``HIGHRES_IMU`` carry an ``id`` (0 when the extension field is absent)."""
    kind = msg.get_type()
    if kind == "SCALED_IMU2":
        return 1
    if kind == "SCALED_IMU3":
        return 2
    if kind == "SCALED_IMU":
        return 0
    return int(getattr(msg, "id", 0) or 0)


def _clipped(*values: int) -> bool:
    return any(v <= INT16_MIN or v >= INT16_MAX for v in values)


def decode_imu(msg, profile: UnitProfile) -> ImuReading | None:
    """An :class:`ImuReading` from one of :data:`IMU_MESSAGES`, or None for anything else."""
    kind = msg.get_type()
    if kind == "HIGHRES_IMU":
        flags = int(msg.fields_updated)
        if flags == 0:  # senders that never fill the mask: take every field
            flags = _HR_ACCEL | _HR_GYRO | _HR_MAG
        return ImuReading(
            time_us=int(msg.time_usec),
            gyro_rad_s=(float(msg.xgyro), float(msg.ygyro), float(msg.zgyro)),
            accel_m_s2=(float(msg.xacc), float(msg.yacc), float(msg.zacc)),
            accel_clipped=False, gyro_clipped=False,
            accel_valid=(flags & _HR_ACCEL) == _HR_ACCEL,
            gyro_valid=(flags & _HR_GYRO) == _HR_GYRO,
            mag=_mag(float(msg.xmag), float(msg.ymag), float(msg.zmag), 1.0) if flags & _HR_MAG == _HR_MAG else None)
    if kind == "RAW_IMU":
        sa, sg, sm = profile.raw_accel_m_s2_per_lsb, profile.raw_gyro_rad_s_per_lsb, profile.raw_mag_gauss_per_lsb
        time_us = int(msg.time_usec)
    elif kind in ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3"):
        sa, sg, sm = MILLI_G_M_S2, 1e-3, 1e-3
        time_us = int(msg.time_boot_ms) * 1000
    else:
        return None
    ax, ay, az = int(msg.xacc), int(msg.yacc), int(msg.zacc)
    gx, gy, gz = int(msg.xgyro), int(msg.ygyro), int(msg.zgyro)
    return ImuReading(
        time_us=time_us,
        gyro_rad_s=(gx * sg, gy * sg, gz * sg),
        accel_m_s2=(ax * sa, ay * sa, az * sa),
        accel_clipped=_clipped(ax, ay, az),
        gyro_clipped=_clipped(gx, gy, gz),
        mag=_mag(int(msg.xmag), int(msg.ymag), int(msg.zmag), sm))


def _mag(x: float, y: float, z: float, scale: float) -> tuple[float, float, float] | None:
    """The magnetometer in gauss, or None when it is all zero (no magnetometer) or not finite."""
    if (x == 0 and y == 0 and z == 0) or not math.isfinite(x + y + z):
        return None
    return (x * scale, y * scale, z * scale)


ROTORCRAFT_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35})
"""MAV_TYPE quadrotor, coaxial, helicopter, hexa-, octo-, tricopter, dodeca- and decarotor: vehicles that do not
fly where they point. Their ``VFR_HUD.airspeed`` is an estimate (ArduCopter: ground speed less the wind
estimate), not a pitot reading along body x, so it is not airspeed aiding (the filter's ``omega x v`` along
body x, and the velocity observer's course alignment, assume a wing-borne vehicle)."""


def airspeed_usable(mav_type: int | None) -> bool:
    """Whether a vehicle of this MAV_TYPE (None: not known) gives airspeed aiding."""
    return mav_type is None or int(mav_type) not in ROTORCRAFT_TYPES


def decode_airspeed(msg) -> float | None:
    """True airspeed in m/s from ``VFR_HUD`` (float m/s), None when not finite or negative."""
    v = float(msg.airspeed)
    return v if math.isfinite(v) and v >= 0.0 else None


AUTOPILOT_VELOCITY_MAX_LATENCY_S = 0.02
"""The longest delay (s) behind the IMU of a velocity that is the autopilot's own estimate (GLOBAL_POSITION_INT,
PX4's vehicle_local_position): its EKF predicts its output to the current IMU time, the GNSS receiver's delay
(EK3_GPS_DELAY, EKF2_GPS_DELAY) compensated inside; what is left is the IMU sample or two it is attached to.
It becomes ``gnss_max_latency_s`` when the user has not given one (:func:`with_velocity_source`)."""


VELOCITY_FROM_AUTOPILOT = "autopilot"
"""A velocity source: the autopilot's own estimate (GLOBAL_POSITION_INT, PX4's vehicle_local_position)."""
VELOCITY_FROM_RECEIVER = "receiver"
"""A velocity source: a GNSS receiver's own fixes (a DataFlash GPS message, the Python API's arrays)."""


def with_velocity_source(params, source: str | None):
    """``params`` fitted to the velocity's source, each field only where the user left it None. For
    :data:`VELOCITY_FROM_AUTOPILOT`: ``gnss_max_latency_s`` is :data:`AUTOPILOT_VELOCITY_MAX_LATENCY_S`, and
    the observer gets no accelerometer-bias and no gyro scale-factor states (``accel_bias_sigma_m_s2 = 0``,
    ``gyro_scale_sigma = 0``: that velocity was integrated with the autopilot's attitude, and sensor errors
    fitted to it learn the autopilot's errors). A receiver's (or None: no velocity, or not known) keeps the
    defaults, which are a receiver's."""
    if source is None or source == VELOCITY_FROM_RECEIVER:
        return params
    if source != VELOCITY_FROM_AUTOPILOT:
        raise ValueError(f"velocity source must be {VELOCITY_FROM_AUTOPILOT!r}, {VELOCITY_FROM_RECEIVER!r} or None, "
                         f"got {source!r}")
    changes = {}
    if params.gnss_max_latency_s is None:
        changes["gnss_max_latency_s"] = AUTOPILOT_VELOCITY_MAX_LATENCY_S
    for name in ("accel_bias_sigma_m_s2", "gyro_scale_sigma"):
        if getattr(params, name) is None:
            changes[name] = 0.0
    return dataclasses.replace(params, **changes) if changes else params


def decode_velocity_ned(msg) -> tuple[float, float, float]:
    """NED ground velocity in m/s from ``GLOBAL_POSITION_INT`` (int16 cm/s)."""
    return (int(msg.vx) * 0.01, int(msg.vy) * 0.01, int(msg.vz) * 0.01)
