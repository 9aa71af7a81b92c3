"""ArduPilot DataFlash ``.bin`` logs, read with numpy: every record of a type decoded in one go.

The format (the one pymavlink's ``DFReader`` reads): records ``A3 95 TYPE payload``; ``FMT`` records
(type 128) declare each type's length, name, struct format and column names. There is no checksum,
so a record is accepted when its header is followed, at exactly its declared length, by another
header (or the end of the file), or is itself where an accepted record ends; records overlapping an
accepted one are false headers inside a payload. Bytes outside accepted records are counted as
skipped, so corrupt and truncated logs read what is intact and say how much was lost.

Units as found in ArduPilot logs: ``IMU`` Gyr rad/s, Acc m/s^2 body FRD (AccZ ~ -9.8 at rest),
``TimeUS`` us since boot; ``ATT``/``AHR2`` degrees; ``NKQ``/``XKQ`` Q1..Q4 = [w, x, y, z] body -> NED;
``GPS`` Spd m/s, GCrs deg, VZ m/s down; ``ARSP`` Airspeed m/s; ``VIBE`` m/s^2 and clip counts.
ArduPilot >= 4.1 logs one ``IMU`` type with an instance column ``I``; older logs ``IMU``, ``IMU2``, ``IMU3``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..live.decode import VELOCITY_FROM_RECEIVER
from ..samples import ImuTable
from .common import (
    LogFormatError,
    LogRead,
    ReadCounts,
    ReferenceAttitude,
    Vibration,
    clean_imu,
    place_aiding,
    quat_from_euler_deg,
    untrim,
)

__all__ = ["HEAD", "DataFlash", "read_dataflash", "write_dataflash", "looks_like_dataflash"]

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
FMT_LEN = 89

# format character -> (numpy type, multiplier) ; as pymavlink's DFReader.FORMAT_TO_STRUCT
FORMAT_CHARS: dict[str, tuple[str, float | None]] = {
    "a": ("(32,)<i2", None), "b": ("i1", None), "B": ("u1", None), "g": ("<f2", None),
    "h": ("<i2", None), "H": ("<u2", None), "i": ("<i4", None), "I": ("<u4", None),
    "f": ("<f4", None), "n": ("S4", None), "N": ("S16", None), "Z": ("S64", None),
    "c": ("<i2", 0.01), "C": ("<u2", 0.01), "e": ("<i4", 0.01), "E": ("<u4", 0.01),
    "L": ("<i4", 1.0e-7), "d": ("<f8", None), "M": ("u1", None), "q": ("<i8", None), "Q": ("<u8", None),
}


@dataclass(frozen=True)
class MessageFormat:
    type: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]

    @property
    def dtype(self) -> np.dtype:
        return _dtype(self.format, self.columns)

    def multiplier(self, column: str) -> float | None:
        return FORMAT_CHARS[self.format[self.columns.index(column)]][1]


@functools.lru_cache(maxsize=4096)
def _dtype(fmt: str, columns: tuple[str, ...]) -> np.dtype:
    return np.dtype({"names": list(columns), "formats": [FORMAT_CHARS[c][0] for c in fmt]})


def looks_like_dataflash(head: bytes) -> bool:
    """A DataFlash log starts with an FMT record (``A3 95 80``)."""
    return head[:3] == HEAD + bytes([FMT_TYPE])


def _decode_str(b: bytes) -> str:
    return b.split(b"\0", 1)[0].decode("ascii", "replace")


class DataFlash:
    """An indexed DataFlash log: the accepted record offsets per type, decoded on request."""

    def __init__(self, data: bytes | np.ndarray, counts: ReadCounts | None = None) -> None:
        self.buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
        self.counts = counts if counts is not None else ReadCounts()
        self.formats: dict[int, MessageFormat] = {}
        self.by_name: dict[str, MessageFormat] = {}
        self.offsets: dict[int, np.ndarray] = {}
        self._index()

    # -- indexing ---------------------------------------------------------------------------
    def _index(self) -> None:
        buf, n = self.buf, len(self.buf)
        if n < 3:
            self.counts.skip("bytes in a file too short to hold a record", n)
            return
        cand = np.flatnonzero((buf[:-2] == 0xA3) & (buf[1:-1] == 0x95))
        types = buf[cand + 2]
        self._read_formats(cand[types == FMT_TYPE])
        lengths = np.zeros(256, np.int64)
        for t, f in self.formats.items():
            lengths[t] = f.length
        length = lengths[types]
        known = length > 0
        self.counts.skip("record headers of a type no FMT declares", int((~known).sum()))
        end = cand + length
        fits = known & (end <= n)
        truncated = known & (end > n)
        is_head = np.zeros(n + 1, bool)
        is_head[cand[known]] = True
        is_head[n] = True
        chained = fits & is_head[np.minimum(end, n)]
        # a record where an accepted record ends is a record too (it may be followed by corruption)
        ends_of_chained = np.zeros(n + 1, bool)
        ends_of_chained[end[chained]] = True
        accepted = chained | (fits & ends_of_chained[cand])
        pos, stop = cand[accepted], end[accepted]
        # drop false headers inside an accepted record's payload
        if len(pos) > 1:
            prev_stop = np.maximum.accumulate(stop)
            inside = np.zeros(len(pos), bool)
            inside[1:] = pos[1:] < prev_stop[:-1]
            pos, stop = pos[~inside], stop[~inside]
            accepted_types = types[accepted][~inside]
        else:
            accepted_types = types[accepted]
        covered = int((stop - pos).sum())
        if truncated.any():
            self.counts.skip("truncated record at the end of the file", 1)
        self.counts.skip("bytes not in any intact record", n - covered)
        order = np.argsort(accepted_types, kind="stable")
        sorted_types = accepted_types[order]
        bounds = np.searchsorted(sorted_types, np.arange(257))
        for t in self.formats:
            if bounds[t + 1] > bounds[t]:
                self.offsets[t] = pos[order[bounds[t]:bounds[t + 1]]]

    def _read_formats(self, fmt_pos: np.ndarray) -> None:
        n = len(self.buf)
        fmt_pos = fmt_pos[fmt_pos + FMT_LEN <= n]
        if not len(fmt_pos):
            return
        rec = self.buf[fmt_pos[:, None] + np.arange(3, FMT_LEN)].copy().view(
            np.dtype([("type", "u1"), ("length", "u1"), ("name", "S4"), ("format", "S16"), ("columns", "S64")]))
        rec = rec.reshape(-1)
        for t, length, name_b, fmt_b, cols_b in zip(rec["type"].tolist(), rec["length"].tolist(), rec["name"].tolist(),
                                                    rec["format"].tolist(), rec["columns"].tolist(), strict=True):
            if t in self.formats:  # the usual case: the same FMT written again; a redefinition is noted below
                f0 = self.formats[t]
                if f0.length == length and f0.format == _decode_str(fmt_b):
                    continue
            name, fmt, cols = _decode_str(name_b), _decode_str(fmt_b), _decode_str(cols_b)
            columns = tuple(cols.split(",")) if cols else ()
            ok = (name.isprintable() and name and fmt and all(c in FORMAT_CHARS for c in fmt)
                  and len(columns) == len(fmt) and len(set(columns)) == len(columns))
            if ok:
                mf = MessageFormat(t, name, length, fmt, columns)
                ok = mf.dtype.itemsize == length - 3
            if not ok:
                self.counts.skip("unusable FMT records", 1)
                continue
            if t in self.formats and self.formats[t] != mf:
                self.counts.notes.append(f"FMT of type {t} redefined as {name}; the first definition is kept")
                continue
            self.formats[t] = mf
            self.by_name.setdefault(name, mf)
        if FMT_TYPE not in self.formats:
            self.formats[FMT_TYPE] = MessageFormat(FMT_TYPE, "FMT", FMT_LEN, "BBnNZ",
                                                   ("Type", "Length", "Name", "Format", "Columns"))

    # -- decoding ---------------------------------------------------------------------------
    def has(self, name: str) -> bool:
        f = self.by_name.get(name)
        return f is not None and f.type in self.offsets

    def records(self, name: str) -> np.ndarray | None:
        """All records of ``name`` as a numpy structured array (raw values, no multipliers)."""
        f = self.by_name.get(name)
        if f is None or f.type not in self.offsets:
            return None
        pos = self.offsets[f.type]
        raw = self.buf[pos[:, None] + np.arange(3, f.length)]
        return raw.copy().view(f.dtype).reshape(-1)

    def column(self, name: str, records: np.ndarray, column: str) -> np.ndarray:
        """One column as float, with the format's multiplier applied (centi-degrees -> degrees ...)."""
        f = self.by_name[name]
        v = records[column].astype(float)
        mult = f.multiplier(column)
        return v * mult if mult is not None else v

    def time_s(self, name: str, records: np.ndarray) -> np.ndarray:
        f = self.by_name[name]
        if "TimeUS" in f.columns:
            return records["TimeUS"].astype(float) * 1e-6
        if "TimeMS" in f.columns:
            return records["TimeMS"].astype(float) * 1e-3
        raise LogFormatError(f"DataFlash message {name} has no TimeUS or TimeMS column")

    def parameter(self, name: str, default: float = 0.0) -> float:
        """The last logged value of parameter ``name`` (PARM records), or ``default``."""
        recs = self.records("PARM")
        if recs is None or "Name" not in recs.dtype.names or "Value" not in recs.dtype.names:
            return default
        hit = np.flatnonzero(recs["Name"] == name.encode())
        return float(recs["Value"][hit[-1]]) if len(hit) else default

    def messages_text(self) -> list[str]:
        recs = self.records("MSG")
        if recs is None or "Message" not in recs.dtype.names:
            return []
        return [_decode_str(m) for m in recs["Message"]]


# ---- the reader ---------------------------------------------------------------------------------
def _instance(df: DataFlash, base: str, instance: int, instance_col: str = "I"):
    """Records of instance ``instance`` of ``base``: ``base`` with an ``I`` column (AP >= 4.1), or the
    numbered types ``base``, ``base2``, ``base3`` (older logs). Returns (name, records) or None."""
    f = df.by_name.get(base)
    if f is not None and instance_col in f.columns:
        recs = df.records(base)
        if recs is None:
            return None
        recs = recs[recs[instance_col] == instance]
        return (base, recs) if len(recs) else None
    name = base if instance == 0 else f"{base}{instance + 1}"
    recs = df.records(name)
    return (name, recs) if recs is not None and len(recs) else None


def _imu_instances(df: DataFlash) -> list[int]:
    f = df.by_name.get("IMU")
    if f is not None and "I" in f.columns:
        recs = df.records("IMU")
        return sorted(int(i) for i in np.unique(recs["I"])) if recs is not None else []
    return [i for i, name in enumerate(("IMU", "IMU2", "IMU3")) if df.has(name)]


def _require(df: DataFlash, name: str, columns: tuple[str, ...], path) -> None:
    f = df.by_name[name]
    missing = [c for c in columns if c not in f.columns]
    if missing or not ("TimeUS" in f.columns or "TimeMS" in f.columns):
        raise LogFormatError(f"{path}: the FMT record of {name} lacks column(s) "
                             f"{', '.join(missing) or 'TimeUS'} (columns: {','.join(f.columns)}): a damaged "
                             f"FMT record or an unknown log layout")


def _usable(df: DataFlash, name: str, columns: tuple[str, ...]) -> bool:
    f = df.by_name.get(name)
    if f is None or f.type not in df.offsets:
        return False
    if not all(c in f.columns for c in columns) or not ("TimeUS" in f.columns or "TimeMS" in f.columns):
        df.counts.skip(f"{name} records (FMT lacks the columns gyrovert needs)", len(df.offsets[f.type]))
        return False
    return True


def _euler_reference(df: DataFlash, name: str, source: str) -> ReferenceAttitude | None:
    if not _usable(df, name, ("Roll", "Pitch", "Yaw")):
        return None
    recs = df.records(name)
    if recs is None or not len(recs):
        return None
    t = df.time_s(name, recs)
    q = quat_from_euler_deg(df.column(name, recs, "Roll"), df.column(name, recs, "Pitch"),
                            df.column(name, recs, "Yaw"))
    return ReferenceAttitude(t, q, source)


def _quat_reference(df: DataFlash, name: str, source: str, core: int | None = None) -> ReferenceAttitude | None:
    if not _usable(df, name, ("Q1", "Q2", "Q3", "Q4")):
        return None
    recs = df.records(name)
    if recs is None or not len(recs):
        return None
    if core is not None and "C" in recs.dtype.names:
        recs = recs[recs["C"] == core]
        if not len(recs):
            return None
    q = np.column_stack([recs[c].astype(float) for c in ("Q1", "Q2", "Q3", "Q4")])
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / norm
    q[q[:, 0] < 0] *= -1.0
    return ReferenceAttitude(df.time_s(name, recs), q, source)


def _vibration(df: DataFlash) -> Vibration | None:
    if not _usable(df, "VIBE", ("VibeX", "VibeY", "VibeZ")):
        return None
    recs = df.records("VIBE")
    if recs is None or not len(recs):
        return None
    names = recs.dtype.names
    if "IMU" in names:  # AP >= 4.1: one row per IMU; take the worst IMU per time
        t = df.time_s("VIBE", recs)
    else:
        t = df.time_s("VIBE", recs)
    level = np.column_stack([recs[c].astype(float) for c in ("VibeX", "VibeY", "VibeZ")])
    clip_cols = [c for c in ("Clip0", "Clip1", "Clip2", "Clip") if c in names]
    clip = np.sum([recs[c].astype(float) for c in clip_cols], axis=0) if clip_cols else np.zeros(len(t))
    return Vibration(t, level, clip)


def read_dataflash(path: str | Path, imu: int = 0, data: bytes | None = None) -> LogRead:
    """Read the IMU instance ``imu`` (0 = first), the autopilot's attitude and the aiding of a ``.bin``."""
    path = Path(path)
    counts = ReadCounts()
    if data is None:
        data = path.read_bytes()
    df = DataFlash(data, counts)
    if not df.formats or len(df.formats) <= 1 and not df.offsets:
        raise LogFormatError(f"{path}: no DataFlash FMT record found; not an ArduPilot .bin log, or "
                             f"its start is corrupt ({counts.summary()})")
    instances = _imu_instances(df)
    got = _instance(df, "IMU", imu)
    if got is None:
        raise LogFormatError(f"{path}: no IMU records for instance {imu} (instances in this log: "
                             f"{instances or 'none'}; {counts.summary()})")
    imu_name, recs = got
    _require(df, imu_name, ("GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"), path)
    t = df.time_s(imu_name, recs)
    gyro = np.column_stack([df.column(imu_name, recs, c) for c in ("GyrX", "GyrY", "GyrZ")])
    accel = np.column_stack([df.column(imu_name, recs, c) for c in ("AccX", "AccY", "AccZ")])
    counts.records[imu_name] = len(recs)
    t, gyro, accel = clean_imu(t, gyro, accel, counts)

    alternatives: dict[str, ReferenceAttitude] = {}
    trim_x, trim_y = df.parameter("AHRS_TRIM_X"), df.parameter("AHRS_TRIM_Y")
    trim_note = (f", AHRS_TRIM ({np.degrees(trim_x):.2f}, {np.degrees(trim_y):.2f}) deg taken out"
                 if trim_x or trim_y else "")
    att = _euler_reference(df, "ATT", f"ATT: the active EKF's attitude (deg){trim_note}")
    ahr2 = _euler_reference(df, "AHR2", f"AHR2: the backup DCM attitude (deg){trim_note}")
    for ref in (att, ahr2):
        if ref is not None and (trim_x or trim_y):
            ref.q = untrim(ref.q, trim_x, trim_y)
    if ahr2 is not None:
        alternatives["AHR2"] = ahr2
    for name, core in (("NKQ1", None), ("NKQ", 0), ("XKQ1", None), ("XKQ", 0)):
        ref = _quat_reference(df, name, f"{name}: EKF core 0 quaternion", core)
        if ref is not None:
            alternatives[name] = ref
    for name in ("ATT", "AHR2", "NKQ1", "XKQ1", "NKQ", "XKQ"):
        if df.has(name):
            counts.records[name] = len(df.offsets[df.by_name[name].type])
    reference = att if att is not None else next(iter(alternatives.values()), None)

    airspeed = vel = position = None
    gps = _instance(df, "GPS", 0)
    if gps is not None:
        name, g = gps
        fix = g["Status"] >= 3 if "Status" in g.dtype.names else np.ones(len(g), bool)
        g = g[fix]
        if len(g) and _usable(df, name, ("Lat", "Lng", "Alt")):
            position = tuple(float(df.column(name, g[:1], c)[0]) for c in ("Lat", "Lng", "Alt"))
        if len(g) and _usable(df, name, ("Spd", "GCrs", "VZ")):
            spd = df.column(name, g, "Spd")
            crs = np.radians(df.column(name, g, "GCrs"))
            v = np.column_stack([spd * np.cos(crs), spd * np.sin(crs), df.column(name, g, "VZ")])
            vel = place_aiding(t, df.time_s(name, g), v)
            counts.records["GPS (3-D fix)"] = len(g)
    arsp = _instance(df, "ARSP", 0)
    if arsp is not None and _usable(df, arsp[0], ("Airspeed",)):
        name, a = arsp
        airspeed = place_aiding(t, df.time_s(name, a), df.column(name, a, "Airspeed"))
        counts.records[name] = len(a)

    autopilot = next((m.split(" (")[0] for m in df.messages_text()
                      if m.startswith(("ArduCopter", "ArduPlane", "ArduRover", "ArduSub", "Rover", "Blimp",
                                       "AntennaTracker", "APM:"))), "ArduPilot (version not logged)")
    mag = None
    got_mag = _instance(df, "MAG", 0)
    if got_mag is not None and _usable(df, got_mag[0], ("MagX", "MagY", "MagZ")):
        name, mrec = got_mag
        m = np.column_stack([df.column(name, mrec, c) for c in ("MagX", "MagY", "MagZ")]) * 1e-3  # mGauss -> G
        mag = place_aiding(t, df.time_s(name, mrec), m)
        counts.records[name] = len(mrec)
    table = ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel, mag_gauss=mag, airspeed_m_s=airspeed,
                     vel_ned_m_s=vel)
    return LogRead(path=str(path), format="dataflash", imu=table,
                   imu_source=f"{imu_name} instance {imu} (Gyr rad/s, Acc m/s^2, TimeUS)",
                   imu_instances=instances, reference=reference, alternatives=alternatives,
                   vibration=_vibration(df), autopilot=autopilot, counts=counts, params=_parameters(df),
                   position_deg=position, velocity_source=VELOCITY_FROM_RECEIVER if vel is not None else None)


def _parameters(df: DataFlash) -> dict[str, float]:
    """Every logged parameter, its last value (PARM records)."""
    recs = df.records("PARM")
    if recs is None or "Name" not in recs.dtype.names or "Value" not in recs.dtype.names:
        return {}
    return {_decode_str(bytes(n)): float(v) for n, v in zip(recs["Name"], recs["Value"], strict=True)}


# ---- a writer, for synthetic logs (benchmarks, tests) -------------------------------------------
def _fmt_record(type_: int, name: str, fmt: str, columns: str) -> bytes:
    length = 3 + np.dtype({"names": columns.split(","), "formats": [FORMAT_CHARS[c][0] for c in fmt]}).itemsize
    body = np.zeros(1, np.dtype([("type", "u1"), ("length", "u1"), ("name", "S4"), ("format", "S16"),
                                 ("columns", "S64")]))
    body[0] = (type_, length, name.encode(), fmt.encode(), columns.encode())
    return HEAD + bytes([FMT_TYPE]) + body.tobytes()


def write_dataflash(path: str | Path, messages: dict[str, tuple[str, str, dict[str, np.ndarray]]]) -> None:
    """Write a DataFlash log: ``{name: (format, columns, {column: values})}``, records interleaved
    by their ``TimeUS`` column. For synthetic logs of any length (the one-hour benchmark, tests)."""
    header = _fmt_record(FMT_TYPE, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    blocks, times = [], []
    for k, (name, (fmt, columns, values)) in enumerate(messages.items()):
        type_ = 129 + k
        header += _fmt_record(type_, name, fmt, columns)
        cols = columns.split(",")
        n = len(values[cols[0]])
        dt = np.dtype({"names": ["h1", "h2", "t", *cols], "formats": ["u1", "u1", "u1", *[
            FORMAT_CHARS[c][0] for c in fmt]]})
        rec = np.zeros(n, dt)
        rec["h1"], rec["h2"], rec["t"] = 0xA3, 0x95, type_
        for c, f in zip(cols, fmt, strict=True):
            mult = FORMAT_CHARS[f][1]
            v = np.asarray(values[c])
            rec[c] = np.round(v / mult) if mult else v
        blocks.append(rec.view(np.uint8).reshape(n, dt.itemsize))
        times.append(np.asarray(values["TimeUS"], dtype=np.int64))
    # interleave by time: a stable merge of the blocks, written row by row per block type
    all_t = np.concatenate(times)
    which = np.concatenate([np.full(len(t), k) for k, t in enumerate(times)])
    row = np.concatenate([np.arange(len(t)) for t in times])
    order = np.argsort(all_t, kind="stable")
    with open(path, "wb") as fh:
        fh.write(header)
        chunk = 200_000
        for s in range(0, len(order), chunk):
            part = order[s:s + chunk]
            fh.write(b"".join(blocks[which[i]][row[i]].tobytes() for i in part))
