"""gyrovert's outgoing messages: ATTITUDE, ATTITUDE_QUATERNION, diagnostics, heartbeat, stream requests.

Everything goes out from gyrovert's own component (``MAV_COMP_ID_ONBOARD_COMPUTER``, 191) of the
autopilot's system, so an autopilot routes it to its other links and a ground station can tell it
from the autopilot's own ``ATTITUDE``. Attitude messages carry the autopilot's boot time of the IMU
sample they were computed from. A message with a non-finite number is never sent: the functions
return None instead, and the caller counts it.
"""

from __future__ import annotations

import math

from gyrovert.estimator import Attitude

from .mav import mavlink, pack

__all__ = ["encode_attitude", "encode_attitude_quaternion", "encode_heartbeat", "encode_named_floats",
           "encode_set_message_interval", "diagnostic_values"]

_UINT32 = 1 << 32


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def encode_attitude(mav, att: Attitude, time_boot_ms: int) -> bytes | None:
    r, p, y = att.roll_rad, att.pitch_rad, att.yaw_rad
    wx, wy, wz = att.rates_rad_s
    if not _finite(r, p, y, wx, wy, wz):
        return None
    return pack(mav, mavlink.MAVLink_attitude_message(time_boot_ms % _UINT32, r, p, y, wx, wy, wz))


def encode_attitude_quaternion(mav, att: Attitude, time_boot_ms: int) -> bytes | None:
    qw, qx, qy, qz = att.q
    wx, wy, wz = att.rates_rad_s
    if not _finite(qw, qx, qy, qz, wx, wy, wz):
        return None
    return pack(mav, mavlink.MAVLink_attitude_quaternion_message(
        time_boot_ms % _UINT32, qw, qx, qy, qz, wx, wy, wz, [0.0, 0.0, 0.0, 0.0]))


def encode_heartbeat(mav, active: bool) -> bytes:
    """``MAV_TYPE_ONBOARD_CONTROLLER`` heartbeat: ACTIVE while estimating, STANDBY otherwise."""
    return pack(mav, mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
        mavlink.MAV_STATE_ACTIVE if active else mavlink.MAV_STATE_STANDBY, 3))


def diagnostic_values(att: Attitude) -> dict[str, float]:
    """The estimator diagnostics sent as ``NAMED_VALUE_FLOAT`` (names at most 10 characters)."""
    d = att.diagnostics
    return {
        "gv_accw": d.accel_weight,  # accelerometer weight of the last step (0: gated off / not used)
        "gv_tilterr": d.tilt_error_rad,  # accel-vs-gyro tilt disagreement, rad
        "gv_bias_x": d.gyro_bias_rad_s[0],
        "gv_bias_y": d.gyro_bias_rad_s[1],
        "gv_bias_z": d.gyro_bias_rad_s[2],
        "gv_sigma": d.predicted_tilt_sigma_rad,  # eq. (6) predicted tilt error, rad
        "gv_status": float(d.status),
        "gv_resets": float(d.resets),
    }


def encode_named_floats(mav, values: dict[str, float], time_boot_ms: int) -> list[bytes]:
    """One ``NAMED_VALUE_FLOAT`` per finite value (NaN diagnostics, e.g. an unknown sigma, are not sent)."""
    out = []
    for name, value in values.items():
        if math.isfinite(value):
            out.append(pack(mav, mavlink.MAVLink_named_value_float_message(
                time_boot_ms % _UINT32, name.encode("ascii")[:10], float(value))))
    return out


def encode_set_message_interval(mav, target_system: int, target_component: int, message_id: int,
                                rate_hz: float, confirmation: int = 0) -> bytes:
    """``COMMAND_LONG`` ``MAV_CMD_SET_MESSAGE_INTERVAL``: param1 message id, param2 interval in us."""
    interval_us = float(round(1e6 / rate_hz)) if rate_hz > 0 else -1.0
    return pack(mav, mavlink.MAVLink_command_long_message(
        target_system, target_component, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, confirmation,
        float(message_id), interval_us, 0.0, 0.0, 0.0, 0.0, 0.0))
