"""pymavlink, loaded so that it speaks MAVLink 2: import ``mavutil`` and ``mavlink`` from here, never directly.

pymavlink picks its wire protocol when its dialect module is loaded, from the ``MAVLINK20``
environment variable: without it, it speaks MAVLink 1 and rejects extension fields (``RAW_IMU.id``)
and signing. So the variable is set *before* ``mavutil`` is imported, and the dialect is (re)loaded
once here in case something imported pymavlink earlier in the same process.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402  (must follow the environment variable)

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":
    mavutil.set_dialect("ardupilotmega")

mavlink = mavutil.mavlink
"""The ardupilotmega dialect module (a superset of ``common``), MAVLink 2."""

COMP_ID_ONBOARD_COMPUTER = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


def new_parser(src_system: int = 1, src_component: int = COMP_ID_ONBOARD_COMPUTER) -> mavlink.MAVLink:
    """A MAVLink encoder/decoder with no file behind it: bytes in, messages out, never raising on bad bytes.

    ``robust_parsing`` turns bad prefixes, bad CRCs and bad signatures into ``BAD_DATA`` messages
    (counted by the caller) instead of exceptions.
    """
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


def reset_parser(mav: mavlink.MAVLink) -> int:
    """Drop any partial message held by the parser (a datagram ended mid-message); returns the bytes dropped."""
    left = len(mav.buf) - mav.buf_index
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False
    return max(left, 0)


def pack(mav: mavlink.MAVLink, msg) -> bytes:
    """Serialise ``msg`` with ``mav``'s ids, sequence number and signing, advancing the sequence."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf
