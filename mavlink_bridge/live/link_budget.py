"""What a serial link can carry: the IMU rate and the ATTITUDE rate that fit its baud rate.

A UART at ``baud`` carries ``baud / 10`` bytes/s each way (8N1: a start and a stop bit per byte). The
autopilot's side carries the IMU stream, the aiding streams and its own few messages; ours carries
ATTITUDE + ATTITUDE_QUATERNION per output, a heartbeat and the diagnostics. Asking for more than fits
does not give more samples: the autopilot's queue overflows and drops whole messages at random, which
looks like (and is) loss. So the bridge asks for the rate that fits in :data:`LINK_SHARE` of the link
and says so. Frame sizes are measured by packing each message with every field non-zero (MAVLink 2,
unsigned; signing adds 13 bytes, counted when signing is on), so real frames (trailing zeros trimmed)
are never larger.
"""

from __future__ import annotations

import math
from functools import cache

__all__ = ["LINK_SHARE", "frame_bytes", "fit_imu_rate_hz", "fit_attitude_rate_hz", "link_bytes_per_s"]

LINK_SHARE = 0.8
"""Part of a link's bytes the bridge plans to use: the rest absorbs the autopilot's other messages
(STATUSTEXT, parameters, mission traffic) and the jitter of its send queue."""
SIGNATURE_BYTES = 13
AUTOPILOT_OTHER_B_S = 21 + 24 + 4 * 40
"""The autopilot's own messages at their defaults beside ours: HEARTBEAT and SYSTEM_TIME at 1 Hz,
ATTITUDE at 4 Hz (bytes/s)."""


def link_bytes_per_s(baud: int) -> float:
    """Bytes per second one way on a UART at ``baud`` (8N1)."""
    return baud / 10.0


@cache
def frame_bytes(name: str) -> int:
    """Bytes of one MAVLink 2 frame of message ``name`` with every field non-zero (unsigned)."""
    from .mav import mavlink, new_parser, pack

    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
    args = []
    for field_name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = cls.array_lengths[cls.ordered_fieldnames.index(field_name)] if field_name in cls.ordered_fieldnames \
            else 0
        if kind == "char":
            args.append(b"x" * max(length, 1))
        elif length:
            args.append([1] * length)
        else:
            args.append(1.5 if kind in ("float", "double") else 1)
    return len(pack(new_parser(1, 1), cls(*args)))


def fit_imu_rate_hz(wanted_hz: float, baud: int, imu_message: str, aiding_rate_hz: float,
                    signed: bool = False) -> float:
    """The IMU rate (Hz, a whole-ms interval) to ask for on a ``baud`` link: ``wanted_hz`` or less, so that the IMU,
    the aiding streams and the autopilot's own messages fit in :data:`LINK_SHARE` of the link."""
    extra = SIGNATURE_BYTES if signed else 0
    aiding = aiding_rate_hz * (frame_bytes("VFR_HUD") + frame_bytes("GLOBAL_POSITION_INT") + 2 * extra)
    room = LINK_SHARE * link_bytes_per_s(baud) - aiding - AUTOPILOT_OTHER_B_S
    fits = max(room / (frame_bytes(imu_message) + extra), 1.0)
    # a whole-millisecond interval: ArduPilot keeps intervals in ms (truncated), so 92 Hz asked is 100 Hz sent
    return wanted_hz if wanted_hz <= fits else 1000.0 / math.ceil(1000.0 / fits)


def fit_attitude_rate_hz(wanted_hz: float, baud: int, imu_rate_hz: float, diagnostics_rate_hz: float,
                         signed: bool = False) -> float:
    """The ATTITUDE output rate (Hz of sensor time) that fits our direction of a ``baud`` link;
    ``wanted_hz`` 0 (one per IMU sample) means ``imu_rate_hz``. Returns ``wanted_hz`` when it fits."""
    extra = SIGNATURE_BYTES if signed else 0
    per_output = frame_bytes("ATTITUDE") + frame_bytes("ATTITUDE_QUATERNION") + 2 * extra
    diag = diagnostics_rate_hz * 8 * (frame_bytes("NAMED_VALUE_FLOAT") + extra)
    room = LINK_SHARE * link_bytes_per_s(baud) - diag - (frame_bytes("HEARTBEAT") + extra)
    fits = max(room / per_output, 1.0)
    rate = wanted_hz or imu_rate_hz
    return wanted_hz if rate <= fits else float(math.floor(fits))
