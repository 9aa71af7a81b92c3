"""MAVLink telemetry logs (``.tlog``), read with numpy: frames found by magic byte and checksum.

A ``.tlog`` is a sequence of (8-byte big-endian receive time in us since 1970, MAVLink frame). Rather
than walking it frame by frame, every position holding a MAVLink 1 (``FE``) or 2 (``FD``) magic byte
followed by the id of a message we want is a candidate, and a candidate is a frame when its
CRC-16/MCRF4XX (with the message's ``CRC_EXTRA``) checks out -- computed for all candidates of one
length at once. A corrupt frame fails its checksum and is counted; the next intact one is found as
if nothing happened. Field layouts and ``CRC_EXTRA`` come from pymavlink's ardupilotmega dialect.

Units (see ``../shared/data/README.md``): ``RAW_IMU`` / ``SCALED_IMU*`` from ArduPilot are milli-g and
milli-rad/s (other autopilots may send raw counts in RAW_IMU, so it is used only from ArduPilot);
``HIGHRES_IMU`` is m/s^2 and rad/s; ``ATTITUDE`` / ``AHRS2`` rad; ``GLOBAL_POSITION_INT`` vx,vy,vz cm/s NED;
``VFR_HUD`` airspeed m/s. All body FRD.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from gyrovert.estimator import STANDARD_GRAVITY_M_S2

from ..live.decode import VELOCITY_FROM_AUTOPILOT, airspeed_usable
from ..samples import ImuTable
from .common import (
    LogFormatError,
    LogRead,
    ReadCounts,
    ReferenceAttitude,
    Vibration,
    clean_imu,
    place_aiding,
    untrim,
)

__all__ = ["read_tlog", "MavlinkFrames", "WANTED"]

WANTED = ("HEARTBEAT", "HIGHRES_IMU", "RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "ATTITUDE",
          "ATTITUDE_QUATERNION", "AHRS2", "VFR_HUD", "GLOBAL_POSITION_INT", "VIBRATION", "STATUSTEXT", "PARAM_VALUE")
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
_STRUCT_TO_NUMPY = {"B": "u1", "b": "i1", "c": "S1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
                    "q": "<i8", "Q": "<u8", "f": "<f4", "d": "<f8", "s": "S1"}


def _message_class(name: str):
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    return getattr(dialect, f"MAVLink_{name.lower()}_message")


def _wire_dtype(cls) -> np.dtype:
    """The payload layout of a pymavlink message class as a numpy dtype (wire order)."""
    fmt = cls.unpacker.format
    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
    codes = []
    i = 1 if fmt[0] in "<>=!@" else 0
    while i < len(fmt):
        j = i
        while fmt[j].isdigit():
            j += 1
        count = int(fmt[i:j]) if j > i else 1
        code = fmt[j]
        if code == "s":
            codes.append(f"S{count}")
        elif count > 1:
            codes.append(f"({count},){_STRUCT_TO_NUMPY[code]}")
        else:
            codes.append(_STRUCT_TO_NUMPY[code])
        i = j + 1
    return np.dtype({"names": list(cls.ordered_fieldnames), "formats": codes})


def _crc_x25(rows: np.ndarray, crc_extra: int) -> np.ndarray:
    """CRC-16/MCRF4XX of each row of ``rows`` (uint8, (M, L)) followed by ``crc_extra``, vectorised."""
    crc = np.full(rows.shape[0], 0xFFFF, np.uint32)

    def feed(b):
        nonlocal crc
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF

    for k in range(rows.shape[1]):
        feed(rows[:, k].astype(np.uint32))
    feed(np.uint32(crc_extra))
    return crc


class MavlinkFrames:
    """The intact frames of chosen message types in a byte buffer, each type decoded in one go."""

    def __init__(self, data: bytes | np.ndarray, names=WANTED, counts: ReadCounts | None = None) -> None:
        self.buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
        self.counts = counts if counts is not None else ReadCounts()
        self.classes = {n: _message_class(n) for n in names}
        self._by_id = {c.id: n for n, c in self.classes.items()}
        self._wanted_low = np.zeros(256, bool)
        self._wanted_low[[i & 0xFF for i in self._by_id]] = True
        self.frames: dict[str, np.ndarray] = {}
        """name -> structured array of decoded payloads (fields as in pymavlink)."""
        self.positions: dict[str, np.ndarray] = {}
        self._find()

    def _find(self) -> None:
        buf, n = self.buf, len(self.buf)
        found: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {name: [] for name in self.classes}
        failed: list[tuple[str, np.ndarray]] = []
        for magic, hdr in ((0xFE, 6), (0xFD, 10)):
            if n < hdr + 2:
                continue
            pos = np.flatnonzero(buf[8: n - hdr - 1] == magic) + 8
            # only the message ids wanted (one table look-up; MAVLink 2's low id byte first), and a
            # tlog frame follows its 8-byte big-endian receive time in us: the top two bytes of a
            # time between 2000 and 2100 are 0x0003..0x000e, which rules out most magic bytes that
            # are payload (and keeps the checksum work small)
            pos = pos[self._wanted_low[buf[pos + (5 if magic == 0xFE else 7)]]]
            top = (buf[pos - 8].astype(np.int64) << 8) | buf[pos - 7]
            pos = pos[(top >= 3) & (top <= 15)]
            if not len(pos):
                continue
            plen = buf[pos + 1].astype(np.int64)
            if magic == 0xFE:
                msgid = buf[pos + 5].astype(np.int64)
                signed = np.zeros(len(pos), bool)
            else:
                msgid = (buf[pos + 7].astype(np.int64) | (buf[pos + 8].astype(np.int64) << 8)
                         | (buf[pos + 9].astype(np.int64) << 16))
                incompat = buf[pos + 2]
                signed = (incompat & 1) > 0
                ok_flags = (incompat & ~np.uint8(1)) == 0
                pos, plen, msgid, signed = pos[ok_flags], plen[ok_flags], msgid[ok_flags], signed[ok_flags]
            for mid, name in self._by_id.items():
                sel = msgid == mid
                if not sel.any():
                    continue
                cls = self.classes[name]
                p_all, l_all = pos[sel], plen[sel]
                for length in np.unique(l_all):
                    length = int(length)
                    p = p_all[l_all == length]
                    if length > cls.unpacker.size:
                        continue  # longer than the message can be: not this message
                    end = p + hdr + length + 2
                    whole = end <= n
                    if (~whole).any():
                        self.counts.skip(f"{name} frames cut off by the end of the file", int((~whole).sum()))
                    p = p[whole]
                    if not len(p):
                        continue
                    rows = buf[p[:, None] + np.arange(1, hdr + length + 2)]
                    crc = _crc_x25(rows[:, : hdr - 1 + length], cls.crc_extra)
                    got = rows[:, hdr - 1 + length].astype(np.uint32) | (
                        rows[:, hdr + length].astype(np.uint32) << 8)
                    good = crc == got
                    failed.append((name, p[~good]))
                    if good.any():
                        payload = np.zeros((int(good.sum()), cls.unpacker.size), np.uint8)
                        payload[:, :length] = rows[good, hdr - 1: hdr - 1 + length]
                        found[name].append((p[good], payload))
        dtypes = {name: _wire_dtype(cls) for name, cls in self.classes.items()}
        for name, parts in found.items():
            if not parts:
                continue
            p = np.concatenate([a for a, _ in parts])
            payload = np.concatenate([b for _, b in parts])
            order = np.argsort(p, kind="stable")
            dt = dtypes[name]
            self.positions[name] = p[order]
            self.frames[name] = payload[order][:, : dt.itemsize].copy().view(dt).reshape(-1)
            self.counts.records[name] = len(p)
        for name, p in failed:
            self.counts.skip(f"corrupt {name} frames (checksum)", len(p))

    def receive_time_s(self, name: str) -> np.ndarray:
        """The tlog's own receive timestamp of each frame (s since 1970), from the 8 bytes before it."""
        return self._rx_time(self.positions[name])

    def _rx_time(self, p: np.ndarray) -> np.ndarray:
        ok = p >= 8
        t = np.full(len(p), np.nan)
        raw = self.buf[p[ok, None] - 8 + np.arange(8)].copy().view(">u8").reshape(-1)
        t[ok] = raw.astype(float) * 1e-6
        return t


def _boot_time_for_receive_time(frames: MavlinkFrames, name: str, keep: dict[str, np.ndarray]) -> np.ndarray | None:
    """Boot time (s) of frames without a time field (AHRS2, VFR_HUD): their tlog receive time minus
    the offset (receive time - ``ATTITUDE.time_boot_ms``) of the ATTITUDE frames around them."""
    if "ATTITUDE" not in frames.frames or name not in frames.frames:
        return None
    att = keep["ATTITUDE"]
    if not att.any():
        return None
    t_rx_att = frames.receive_time_s("ATTITUDE")[att]
    offset = t_rx_att - frames.frames["ATTITUDE"]["time_boot_ms"][att].astype(float) * 1e-3
    t_rx = frames.receive_time_s(name)[keep[name]]
    order = np.argsort(t_rx_att)
    # the median over a few neighbours absorbs the link's delivery jitter
    padded = np.pad(offset[order], 5, mode="edge")
    smooth = np.median(np.lib.stride_tricks.sliding_window_view(padded, 11), axis=1)
    return t_rx - np.interp(t_rx, t_rx_att[order], smooth)


def boot_segments(t_s: np.ndarray, reboot_jump_s: float = 1.0) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges of the runs between reboots: the time since boot drops by more
    than ``reboot_jump_s`` at a reboot (smaller steps back are jitter, dropped later)."""
    if not len(t_s):
        return []
    breaks = np.flatnonzero(np.diff(t_s) < -reboot_jump_s) + 1
    edges = [0, *breaks.tolist(), len(t_s)]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _imu_from(frames: MavlinkFrames, name: str, ardupilot: bool):
    m = frames.frames[name]
    if name == "HIGHRES_IMU":
        t = m["time_usec"].astype(float) * 1e-6
        acc_scale, gyro_scale, mag_scale, unit = 1.0, 1.0, 1.0, "m/s^2, rad/s, gauss"
    else:
        if name == "RAW_IMU" and not ardupilot:
            return None  # raw sensor counts of unknown scale
        t = (m["time_usec"].astype(float) * 1e-6 if "time_usec" in m.dtype.names
             else m["time_boot_ms"].astype(float) * 1e-3)
        acc_scale, gyro_scale, mag_scale, unit = STANDARD_GRAVITY_M_S2 * 1e-3, 1e-3, 1e-3, \
            "milli-g, milli-rad/s, milligauss"
    gyro = np.column_stack([m[c].astype(float) for c in ("xgyro", "ygyro", "zgyro")]) * gyro_scale
    accel = np.column_stack([m[c].astype(float) for c in ("xacc", "yacc", "zacc")]) * acc_scale
    mag = np.column_stack([m[c].astype(float) for c in ("xmag", "ymag", "zmag")]) * mag_scale
    if name == "HIGHRES_IMU" and "fields_updated" in m.dtype.names:
        mag[(m["fields_updated"].astype(int) & 0x1C0) == 0] = np.nan  # bits 6-8: x/y/zmag updated
    mag[~np.any(mag != 0.0, axis=1)] = np.nan  # all three zero: no magnetometer
    return t, gyro, accel, mag, f"{name} ({unit})"


def read_tlog(path: str | Path, imu: int = 0, data: bytes | None = None, boot: int | None = None) -> LogRead:
    """Read IMU instance ``imu`` (0: HIGHRES_IMU or RAW_IMU, 1: SCALED_IMU2, 2: SCALED_IMU3), the
    autopilot's ATTITUDE and the aiding of a MAVLink telemetry log. A telemetry log may span several
    boots of the autopilot (its time since boot starts again): ``boot`` picks one, 0 first; by default
    the one with the most IMU samples. Everything returned belongs to that boot."""
    path = Path(path)
    counts = ReadCounts()
    if data is None:
        data = path.read_bytes()
    frames = MavlinkFrames(data, counts=counts)
    f = frames.frames
    if not f:
        raise LogFormatError(f"{path}: no intact MAVLink frame of a message gyrovert reads "
                             f"({', '.join(WANTED)}); not a telemetry log, or corrupt ({counts.summary()})")
    autopilot_id = mav_type = None
    if "HEARTBEAT" in f:
        hb = f["HEARTBEAT"]
        flying = hb[(hb["autopilot"] != 8)]  # 8 = MAV_AUTOPILOT_INVALID: a GCS's own heartbeat
        if len(flying):
            values, n = np.unique(flying["autopilot"], return_counts=True)
            autopilot_id = int(values[np.argmax(n)])
            types, n = np.unique(flying["type"], return_counts=True)
            mav_type = int(types[np.argmax(n)])
    ardupilot = autopilot_id == MAV_AUTOPILOT_ARDUPILOTMEGA
    texts = []
    if "STATUSTEXT" in f:
        texts = [bytes(s).split(b"\0", 1)[0].decode("ascii", "replace") for s in f["STATUSTEXT"]["text"]]
    version = next((s.split(" (")[0] for s in texts if s.startswith(("APM:", "ArduCopter", "ArduPlane",
                                                                     "ArduRover", "PX4"))), None)
    autopilot = version or {MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", MAV_AUTOPILOT_PX4: "PX4"}.get(
        autopilot_id, "unknown")

    candidates = {0: ["HIGHRES_IMU", "RAW_IMU", "SCALED_IMU"], 1: ["SCALED_IMU2"], 2: ["SCALED_IMU3"]}
    instances = [i for i, names in candidates.items()
                 if any(n in f and (n != "RAW_IMU" or ardupilot) for n in names)]
    got = None
    for name in candidates.get(imu, []):
        if name in f:
            got = _imu_from(frames, name, ardupilot)
            if got is not None:
                break
    if got is None:
        extra = " (RAW_IMU is there, but not from ArduPilot: raw counts of unknown scale)" if (
            imu == 0 and "RAW_IMU" in f and not ardupilot) else ""
        raise LogFormatError(f"{path}: no IMU messages for instance {imu}{extra}; instances in this log: "
                             f"{instances or 'none'} ({counts.summary()})")
    t, gyro, accel, mag, imu_source = got
    imu_name = imu_source.split(" ")[0]
    imu_pos = frames.positions[imu_name]
    segments = boot_segments(t)
    if boot is None:
        boot = int(np.argmax([b - a for a, b in segments]))
    if not 0 <= boot < len(segments):
        raise LogFormatError(f"{path}: no boot {boot} in this log: it holds {len(segments)} boot(s), 0 to "
                             f"{len(segments) - 1}")
    a, b = segments[boot]
    lo = imu_pos[a] if boot > 0 else 0
    hi = imu_pos[segments[boot + 1][0]] if boot + 1 < len(segments) else len(frames.buf)
    if len(segments) > 1:
        lengths = ", ".join(f"{t[y - 1] - t[x]:.0f} s" for x, y in segments)
        counts.notes.append(f"the log holds {len(segments)} boots of the autopilot ({lengths}); using boot {boot}"
                            f" (choose another with --boot K)")
        counts.skip("IMU samples of other boots", len(t) - (b - a))
    t, gyro, accel, mag = t[a:b], gyro[a:b], accel[a:b], mag[a:b]
    t_raw = t
    t, gyro, accel = clean_imu(t, gyro, accel, counts)
    mag = place_aiding(t, t_raw, mag) if np.isfinite(mag).any() else None
    keep = {name: (p >= lo) & (p < hi) for name, p in frames.positions.items()}
    f = {name: m[keep[name]] for name, m in f.items()}

    alternatives: dict[str, ReferenceAttitude] = {}
    reference = None
    from gyrovert.estimator.quaternion import from_euler_array

    if "ATTITUDE" in f and len(f["ATTITUDE"]):
        a_ = f["ATTITUDE"]
        q = from_euler_array(*(a_[c].astype(float) for c in ("roll", "pitch", "yaw")))
        reference = ReferenceAttitude(a_["time_boot_ms"].astype(float) * 1e-3, q, "ATTITUDE: the autopilot's "
                                      "attitude (rad)")
    if "ATTITUDE_QUATERNION" in f and len(f["ATTITUDE_QUATERNION"]):
        a_ = f["ATTITUDE_QUATERNION"]
        q = np.column_stack([a_[c].astype(float) for c in ("q1", "q2", "q3", "q4")])
        q[q[:, 0] < 0] *= -1
        alternatives["ATTITUDE_QUATERNION"] = ReferenceAttitude(
            a_["time_boot_ms"].astype(float) * 1e-3, q, "ATTITUDE_QUATERNION: the autopilot's attitude")
    if "AHRS2" in f and len(f["AHRS2"]):
        t_boot = _boot_time_for_receive_time(frames, "AHRS2", keep)
        if t_boot is not None:
            a_ = f["AHRS2"]
            q = from_euler_array(*(a_[c].astype(float) for c in ("roll", "pitch", "yaw")))
            alternatives["AHRS2"] = ReferenceAttitude(t_boot, q, "AHRS2: ArduPilot's backup DCM attitude (rad), "
                                                      "time from the tlog receive time")
    if reference is None and alternatives:
        reference = next(iter(alternatives.values()))
    params = {}
    if "PARAM_VALUE" in frames.frames:  # parameters of any boot: they are sent once, usually early
        pv = frames.frames["PARAM_VALUE"]
        for pid, value in zip(pv["param_id"], pv["param_value"], strict=True):
            params[bytes(pid).split(b"\0", 1)[0].decode("ascii", "replace")] = float(value)
    trim_x, trim_y = params.get("AHRS_TRIM_X", 0.0), params.get("AHRS_TRIM_Y", 0.0)
    if ardupilot and (trim_x or trim_y):
        for name, ref in [("", reference), *alternatives.items()]:
            if ref is not None and name != "ATTITUDE_QUATERNION" and not ref.source.endswith("out"):
                ref.q = untrim(ref.q, trim_x, trim_y)
                ref.source += f", AHRS_TRIM ({np.degrees(trim_x):.2f}, {np.degrees(trim_y):.2f}) deg taken out"
    elif ardupilot:
        counts.notes.append("no AHRS_TRIM_X/Y parameter in this telemetry log: the reference attitude may "
                            "differ from the IMU's frame by the board trim")

    vel = airspeed = position = None
    if "GLOBAL_POSITION_INT" in f and len(f["GLOBAL_POSITION_INT"]):
        g = f["GLOBAL_POSITION_INT"]
        fixed = (g["lat"] != 0) | (g["lon"] != 0)
        if fixed.any():
            k = int(np.argmax(fixed))
            position = (float(g["lat"][k]) * 1e-7, float(g["lon"][k]) * 1e-7, float(g["alt"][k]) * 1e-3)
        v = np.column_stack([g[c].astype(float) for c in ("vx", "vy", "vz")]) * 0.01
        vel = place_aiding(t, g["time_boot_ms"].astype(float) * 1e-3, v)
    if "VFR_HUD" in f and len(f["VFR_HUD"]):
        t_boot = _boot_time_for_receive_time(frames, "VFR_HUD", keep)
        if t_boot is not None and airspeed_usable(mav_type):
            airspeed = place_aiding(t, t_boot, f["VFR_HUD"]["airspeed"].astype(float))
        elif t_boot is not None:
            counts.notes.append(f"VFR_HUD airspeed not used: the vehicle is a rotorcraft (MAV_TYPE {mav_type}), "
                                "whose airspeed is an estimate, not a reading along body x")
    vibration = None
    if "VIBRATION" in f and len(f["VIBRATION"]):
        v = f["VIBRATION"]
        vibration = Vibration(v["time_usec"].astype(float) * 1e-6,
                              np.column_stack([v[c].astype(float) for c in ("vibration_x", "vibration_y",
                                                                             "vibration_z")]),
                              sum(v[c].astype(float) for c in ("clipping_0", "clipping_1", "clipping_2")))
    table = ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel, mag_gauss=mag, airspeed_m_s=airspeed,
                     vel_ned_m_s=vel)
    return LogRead(path=str(path), format="tlog", imu=table, imu_source=f"{imu_source}, instance {imu}",
                   imu_instances=instances, reference=reference, alternatives=alternatives,
                   vibration=vibration, autopilot=autopilot, counts=counts, params=params, position_deg=position,
                   velocity_source=VELOCITY_FROM_AUTOPILOT if vel is not None else None)


def looks_like_tlog(head: bytes) -> bool:
    """A tlog starts with an 8-byte receive time (plausibly after 2000) and a MAVLink magic byte."""
    if len(head) < 9 or head[8] not in (0xFE, 0xFD):
        return False
    t_us = struct.unpack(">Q", head[:8])[0]
    return 946684800e6 < t_us < 4102444800e6
