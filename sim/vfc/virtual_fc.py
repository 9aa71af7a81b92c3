"""A virtual flight controller: plays a flight over MAVLink as an autopilot would, and scores what comes back.

It streams a :class:`SampleSource` (time, gyro, accelerometer, aiding and the true attitude, from
the JSBSim bench, a recorded log, CSV files or the built-in synthetic manoeuvres) in real time or
faster (``speedup``):

* a heartbeat at 1 Hz (an ArduPilot plane or a PX4 vehicle), ``SYSTEM_TIME`` at 1 Hz, its own
  ``ATTITUDE`` (the truth, from component 1) at 4 Hz;
* the IMU in that autopilot's message and units: ArduPilot ``RAW_IMU`` in int16 milli-g /
  milli-rad/s (clipped at the int16 range), PX4 ``HIGHRES_IMU`` in float SI units; ``time_usec`` is
  the boot time (or Unix time with ``unix_time``);
* ``VFR_HUD`` airspeed and ``GLOBAL_POSITION_INT`` NED velocity;
* every stream at 1 Hz until asked otherwise with ``MAV_CMD_SET_MESSAGE_INTERVAL``, which it answers
  as the real one does: ArduPilot *denies* a rate above 0.8 x its loop rate (``loop_rate_hz``) and
  keeps an accepted interval in whole milliseconds (160 Hz asked is a 6-ms interval: 167 Hz sent), PX4
  accepts and caps at the IMU rate. ``accept_unknown_streams``: acknowledge a request for a message it
  does not stream as accepted (as some firmware does) and go on not sending it.

Before the flight, :meth:`VirtualFlightController.wait_for_gyrovert` sends heartbeats until gyrovert's
heartbeat comes back (the bridge sends none before its kernel is ready), answering its stream requests.

It receives gyrovert's ``ATTITUDE`` / ``ATTITUDE_QUATERNION`` (component 191) back, matches each to
the sample it was computed from by its boot time, and scores it against the truth beside
accelerometer-only tilt and the same samples replayed offline (:func:`score`).

Faults (:class:`Faults`) for tests: packet loss, duplicates, reordering, garbage datagrams, bad
CRCs (a flipped byte) inside a time window; a reboot (silence, then the boot clock restarts at zero
and the stream rates are forgotten); a link outage (nothing in or out).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gyrovert.estimator import STANDARD_GRAVITY_M_S2, quaternion
from gyrovert.mavlink_bridge.analysis.scoring import inclination_stats, nearest_indices

__all__ = ["SampleSource", "Faults", "VirtualFlightController", "FlightReport", "score", "format_score",
           "synthetic_source", "SYNTHETIC_FLIGHTS", "source_from_csv", "source_from_bench", "source_from_log"]

G = STANDARD_GRAVITY_M_S2
UNIX_EPOCH_AT_BOOT_US = 1_700_000_000_000_000
"""Unix time (us) of the virtual autopilot's power-on when ``unix_time`` is set (November 2023)."""


# ---------------------------------------------------------------------------------------- sources
@dataclass
class SampleSource:
    """A flight as arrays, SI units, body FRD / NED: what the flight controller's sensors read, and the truth.

    ``airspeed_m_s`` (N,) and ``vel_ned_m_s`` (N, 3) may be None (not measured) or hold NaN where not
    measured; ``q_true`` (N, 4) is body FRD -> NED ``[w, x, y, z]``, NaN where unknown.
    """

    t_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    q_true: np.ndarray
    airspeed_m_s: np.ndarray | None = None
    vel_ned_m_s: np.ndarray | None = None
    name: str = "flight"
    truth_name: str = "the truth"
    """What ``q_true`` is (a log's own attitude estimate is a reference, not the truth)."""
    mag_gauss: np.ndarray | None = None
    """(N, 3) magnetometer, gauss, body FRD, NaN where not measured (the last value is sent until the next)."""

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 2:
            raise ValueError(f"a sample source needs at least 2 samples, got {n}")
        for nm, shape in (("gyro_rad_s", (n, 3)), ("accel_m_s2", (n, 3)), ("q_true", (n, 4))):
            if np.shape(getattr(self, nm)) != shape:
                raise ValueError(f"{nm} must have shape {shape}, got {np.shape(getattr(self, nm))}")
        if not np.all(np.diff(self.t_s) > 0):
            raise ValueError("t_s must increase strictly")

    @property
    def rate_hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.t_s)))

    def __len__(self) -> int:
        return len(self.t_s)


def source_from_csv(imu_csv: str | Path, truth_csv: str | Path) -> SampleSource:
    """A source from the CSV contract: ``imu.csv`` (t, gyro, accel, optional airspeed, vn/ve/vd) and a
    truth file ``t,qw,qx,qy,qz`` (the JSBSim bench writes both); truth is taken at the nearest time."""
    from gyrovert.mavlink_bridge.files.csvio import read_attitude_csv, read_imu_csv

    table, _ = read_imu_csv(imu_csv)
    t_ref, q_ref, _, _ = read_attitude_csv(truth_csv)
    if len(t_ref) == 0:
        raise ValueError(f"{truth_csv}: no truth rows")
    idx = nearest_indices(t_ref, table.t_s)
    return SampleSource(table.t_s, table.gyro_rad_s, table.accel_m_s2, q_ref[idx], table.airspeed_m_s,
                        table.vel_ned_m_s, name=Path(imu_csv).stem)


def source_from_log(path: str | Path, imu: int = 0) -> SampleSource:
    """A source from a recorded autopilot log (ArduPilot .bin, .tlog, PX4 .ulg;
    :func:`gyrovert.mavlink_bridge.logs.read_log`):
    its IMU and aiding, scored against the autopilot's own attitude estimate (nearest in time, NaN where
    the log has none within 50 ms)."""
    from gyrovert.mavlink_bridge.logs import read_log

    log = read_log(path, imu=imu)
    tab = log.imu
    q = np.full((len(tab), 4), np.nan)
    ref = log.reference
    if ref is not None and len(ref):
        j = nearest_indices(ref.t_s, tab.t_s)
        near = np.abs(ref.t_s[j] - tab.t_s) <= 0.05
        q[near] = ref.q[j[near]]
    return SampleSource(tab.t_s, tab.gyro_rad_s, tab.accel_m_s2, q, tab.airspeed_m_s, tab.vel_ned_m_s,
                        name=Path(path).name, truth_name=f"the log's own attitude ({ref.source})" if ref else "none",
                        mag_gauss=tab.mag_gauss)


def source_from_bench(result) -> SampleSource:
    """A source from a JSBSim bench run (:func:`gyrovert.sim.bench.run.run_bench`): the IMU samples that reached the
    estimator, their truth, and the airspeed / GPS velocity at the samples that carry one."""
    imu, aiding = result.imu, result.aiding
    return SampleSource(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, result.q_true, aiding.airspeed_m_s,
                        aiding.vel_ned_m_s, name=f"{result.flight.scenario} ({result.flight.aircraft}, JSBSim)",
                        mag_gauss=getattr(result, "mag_gauss", None))


def _smooth_schedule(t: np.ndarray, knots: list[tuple[float, float]]) -> np.ndarray:
    """Piecewise smoothstep through ``(time, value)`` knots (value held after the last)."""
    out = np.full_like(t, knots[-1][1])
    for (t0, v0), (t1, v1) in zip(knots[:-1], knots[1:], strict=True):
        m = (t >= t0) & (t < t1)
        u = (t[m] - t0) / (t1 - t0)
        out[m] = v0 + (v1 - v0) * u * u * (3 - 2 * u)
    out[t < knots[0][0]] = knots[0][1]
    return out


def _kinematic_flight(t: np.ndarray, roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, accel_ned: np.ndarray):
    """Gyro (body rates from the Euler-angle rates) and specific force for a given attitude history."""
    droll, dpitch, dyaw = (np.gradient(a, t) for a in (roll, pitch, yaw))
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    p = droll - dyaw * sp
    q = dpitch * cr + dyaw * sr * cp
    r = -dpitch * sr + dyaw * cr * cp
    qt = quaternion.from_euler_array(roll, pitch, yaw)
    f_ned = accel_ned - np.array([0.0, 0.0, G])
    f_body = quaternion.rotate_array(quaternion.conjugate_array(qt), f_ned)
    return np.column_stack([p, q, r]), f_body, qt


def _turns(t: np.ndarray):
    """A plane at 25 m/s: S-turns (bank +-35 deg, 8 s period), then a steady 30 deg turn and roll-out,
    repeating every 40 s. Coordinated, level: the centripetal acceleration tilts the apparent vertical
    by the bank angle, which is exactly what fools accelerometer-only tilt."""
    speed = 25.0
    tc = np.mod(t, 40.0)
    s_turn = np.radians(35.0) * np.sin(2 * np.pi * tc / 8.0) * _smooth_schedule(tc, [(0, 0), (2, 1), (22, 1), (24, 0)])
    steady = _smooth_schedule(tc, [(24, 0), (26, np.radians(30)), (34, np.radians(30)), (36, 0)])
    roll = np.where(tc < 24, s_turn, steady)
    pitch = np.full_like(t, np.radians(3.0))
    yaw_rate = G * np.tan(roll) / speed
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * np.diff(t))])
    vel = speed * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(t)])
    acc = np.column_stack([-speed * yaw_rate * np.sin(yaw), speed * yaw_rate * np.cos(yaw), np.zeros_like(t)])
    gyro, f, qt = _kinematic_flight(t, roll, pitch, np.unwrap(yaw), acc)
    return gyro, f, qt, np.full_like(t, speed), vel


def _wobble(t: np.ndarray):
    """A hovering multirotor rocking in roll and pitch (+-12 / +-8 deg) while turning slowly; no
    linear acceleration, so the accelerometer sees gravity only."""
    roll = np.radians(12.0) * np.sin(2 * np.pi * 0.25 * t)
    pitch = np.radians(8.0) * np.sin(2 * np.pi * 0.17 * t + 1.0)
    yaw = 0.2 * t
    gyro, f, qt = _kinematic_flight(t, roll, pitch, yaw, np.zeros((len(t), 3)))
    return gyro, f, qt, np.zeros_like(t), np.zeros((len(t), 3))


SYNTHETIC_FLIGHTS = {"turns": _turns, "wobble": _wobble}
"""Built-in flights with exact truth (for the demo and the tests when the JSBSim bench is not wanted)."""


def synthetic_source(kind: str = "turns", duration_s: float = 40.0, rate_hz: float = 200.0, *, seed: int = 0,
                     gyro_arw_rad_sqrt_s: float = 0.0017, accel_vrw_m_s_sqrt_s: float = 0.01,
                     gyro_bias_rad_s=(0.002, -0.003, 0.001)) -> SampleSource:
    """A synthetic flight (:data:`SYNTHETIC_FLIGHTS`) sampled at ``rate_hz`` with seeded white noise
    (ARW in rad/sqrt(s), VRW in m/s/sqrt(s)) and a constant gyro bias."""
    if kind not in SYNTHETIC_FLIGHTS:
        raise ValueError(f"synthetic flight must be one of {', '.join(SYNTHETIC_FLIGHTS)}, got {kind!r}")
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError(f"duration_s and rate_hz must be > 0, got {duration_s!r}, {rate_hz!r}")
    n = int(round(duration_s * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    gyro, accel, qt, airspeed, vel = SYNTHETIC_FLIGHTS[kind](t)
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    gyro = gyro + np.asarray(gyro_bias_rad_s) + rng.standard_normal((n, 3)) * gyro_arw_rad_sqrt_s / math.sqrt(dt)
    accel = accel + rng.standard_normal((n, 3)) * accel_vrw_m_s_sqrt_s / math.sqrt(dt)
    return SampleSource(t, gyro, accel, qt, airspeed, vel, name=f"synthetic-{kind}")


# ---------------------------------------------------------------------------------------- faults
@dataclass(frozen=True)
class Faults:
    """What goes wrong on the link, in flight (source) time. Probabilities are per outgoing datagram."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    """Probability that a datagram is held back and sent after the next one."""
    garbage: float = 0.0
    """Probability of an extra datagram of random bytes."""
    bad_crc: float = 0.0
    """Probability that one byte of the datagram is flipped (the CRC or signature then fails)."""
    window_s: tuple[float, float] = (0.0, math.inf)
    """Flight-time interval in which the probabilistic faults above are active."""
    reboot_at_s: float | None = None
    """Flight time of an autopilot reboot: silent for ``reboot_silence_s``, then time_usec restarts."""
    reboot_silence_s: float = 0.3
    outage_s: tuple[float, float] | None = None
    """(start, end) flight time of a link outage: nothing is sent or received."""

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder", "garbage", "bad_crc"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"fault probability {name} must be in [0, 1], got {v!r}")
        if not self.window_s[0] <= self.window_s[1]:
            raise ValueError(f"fault window must be (start, end) with start <= end, got {self.window_s!r}")
        if self.outage_s is not None and not self.outage_s[0] <= self.outage_s[1]:
            raise ValueError(f"outage must be (start, end) with start <= end, got {self.outage_s!r}")

    @property
    def end_s(self) -> float:
        """When the last fault ends (flight time); -inf without faults."""
        ends = [-math.inf]
        if any(getattr(self, n) for n in ("loss", "duplicate", "reorder", "garbage", "bad_crc")):
            ends.append(self.window_s[1])
        if self.reboot_at_s is not None:
            ends.append(self.reboot_at_s + self.reboot_silence_s)
        if self.outage_s is not None:
            ends.append(self.outage_s[1])
        return max(ends)


# ---------------------------------------------------------------------------------------- the controller
@dataclass
class FlightReport:
    """What happened: the attitude gyrovert sent back, matched to source samples, and the counts."""

    source_name: str
    autopilot: str
    speedup: float
    sent_idx: np.ndarray
    """Indices of the source samples sent as IMU messages (once each, before faults)."""
    att_idx: np.ndarray
    """For every matched ATTITUDE_QUATERNION from component 191: the source sample it was computed from."""
    att_q: np.ndarray
    att_recv_wall_s: np.ndarray
    att_latency_s: np.ndarray
    """Receive time minus the send time of the sample it belongs to (wall clock), s."""
    airspeed_idx: np.ndarray
    """Source samples at which VFR_HUD (airspeed) was sent."""
    velocity_idx: np.ndarray
    """Source samples at which GLOBAL_POSITION_INT (velocity) was sent."""
    euler_idx: np.ndarray
    euler_rpy: np.ndarray
    """Matched ATTITUDE (Euler) messages: source index and (roll, pitch, yaw) rad."""
    counts: dict = field(default_factory=dict)
    requests: list = field(default_factory=list)
    """(message name, asked Hz, result) for every SET_MESSAGE_INTERVAL received."""
    imu_rate_hz: float = 0.0
    """The IMU stream rate in force at the end."""
    sources_seen: dict = field(default_factory=dict)
    """"sysid/compid" -> message count of everything received."""


class VirtualFlightController:
    """Plays ``source`` to ``url`` (a pymavlink URL; usually ``udpout:127.0.0.1:PORT`` to a bridge
    listening with ``udpin``). See the module docstring."""

    def __init__(self, source: SampleSource, url: str, *, autopilot: str = "ardupilot", speedup: float = 1.0,
                 loop_rate_hz: float = 400.0, faults: Faults | None = None, signing=None, sysid: int = 1,
                 compid: int = 1, boot_offset_s: float = 7.0, unix_time: bool = False, forward_url: str | None = None,
                 baud: int = 115200, accept_unknown_streams: bool = False,
                 default_rate_hz: float = 1.0, linger_s: float = 0.5, seed: int = 0, log=None) -> None:
        from gyrovert.mavlink_bridge.live.connection import open_link
        from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser
        from gyrovert.mavlink_bridge.live.signing import SigningPolicy, enable_signing

        if autopilot not in ("ardupilot", "px4"):
            raise ValueError(f"autopilot must be 'ardupilot' or 'px4', got {autopilot!r}")
        if not (speedup > 0 and math.isfinite(speedup)):
            raise ValueError(f"speedup must be a finite factor > 0, got {speedup!r}")
        self.ml = mavlink
        self.source = source
        self.autopilot = autopilot
        self.speedup = float(speedup)
        self.loop_rate_hz = float(loop_rate_hz)
        self.faults = faults or Faults()
        self.sysid, self.compid = sysid, compid
        self.boot_offset_s = boot_offset_s
        self.unix_time = unix_time
        self.default_rate_hz = default_rate_hz
        self.linger_s = linger_s
        self.rng = np.random.default_rng(seed)
        self.log = log or (lambda text: None)
        self.accept_unknown_streams = accept_unknown_streams
        self.link = open_link(url, baud)
        self.forward = open_link(forward_url) if forward_url else None
        self.mav = new_parser(sysid, compid)
        enable_signing(self.mav, signing or SigningPolicy())
        self.imu_name = "RAW_IMU" if autopilot == "ardupilot" else "HIGHRES_IMU"
        self.imu_id = getattr(mavlink, f"MAVLINK_MSG_ID_{self.imu_name}")
        self.ids = {n: getattr(mavlink, f"MAVLINK_MSG_ID_{n}") for n in
                    (self.imu_name, "VFR_HUD", "GLOBAL_POSITION_INT")}
        self.names = {v: k for k, v in self.ids.items()}
        self._reset_rates()
        self.counts: dict[str, int] = {}
        self.requests: list = []
        self.sources_seen: dict[str, int] = {}
        self._held: bytes | None = None
        self._att: list = []  # (recv wall, time_boot_ms, q) from compid 191
        self._euler: list = []  # (recv wall, time_boot_ms, rpy)
        self._epochs: list[tuple[float, float]] = []  # (source time from which it holds, source time of boot)
        self._offline = False
        self._mag = _held_values(source.mag_gauss, len(source))
        self._imu_emitting = False
        self._now_src = float(source.t_s[0])

    # ---- helpers
    def _count(self, key: str, n: int = 1) -> None:
        self.counts[key] = self.counts.get(key, 0) + n

    def _reset_rates(self) -> None:
        self.rate_hz = {mid: self.default_rate_hz for mid in self.ids.values()}
        self.next_due = {mid: -math.inf for mid in self.ids.values()}

    def _boot_us(self, ts: float) -> int:
        return int(round((ts - self._boot_start) * 1e6))

    def _time_usec(self, ts: float) -> int:
        return self._boot_us(ts) + (UNIX_EPOCH_AT_BOOT_US if self.unix_time else 0)

    def _in_window(self, ts: float) -> bool:
        w = self.faults.window_s
        return w[0] <= ts < w[1]

    def _emit(self, buf: bytes, ts: float) -> None:
        """Send one datagram through the fault injector."""
        f = self.faults
        if self._offline:
            return
        if self.forward is not None:
            self.forward.send(buf)
        if not self._in_window(ts):
            if self._held is not None:
                self.link.send(self._held)
                self._held = None
            self.link.send(buf)
            return
        r = self.rng
        if f.garbage and r.random() < f.garbage:
            junk = bytes(r.integers(0, 256, int(r.integers(1, 280)), dtype=np.uint8))
            if r.random() < 0.5:
                junk = b"\xfd" + junk  # looks like the start of a MAVLink 2 frame
            self.link.send(junk)
            self._count("fault_garbage")
        if f.loss and r.random() < f.loss:
            self._count("fault_lost")
            if self._imu_emitting:
                self._count("fault_lost_imu")
            return
        if f.bad_crc and r.random() < f.bad_crc and len(buf) > 12:
            b = bytearray(buf)
            i = int(r.integers(10, len(b)))
            b[i] ^= int(r.integers(1, 256))
            buf = bytes(b)
            self._count("fault_bad_crc")
        if f.reorder and self._held is None and r.random() < f.reorder:
            self._held = buf
            self._count("fault_reordered")
            return
        self.link.send(buf)
        if self._held is not None:
            self.link.send(self._held)
            self._held = None
        if f.duplicate and r.random() < f.duplicate:
            self.link.send(buf)
            self._count("fault_duplicated")

    def _pack(self, msg) -> bytes:
        from gyrovert.mavlink_bridge.live.mav import pack

        return pack(self.mav, msg)

    # ---- outgoing messages
    def _heartbeat(self) -> bytes:
        ml = self.ml
        if self.autopilot == "ardupilot":
            kind, ap = ml.MAV_TYPE_FIXED_WING, ml.MAV_AUTOPILOT_ARDUPILOTMEGA
        else:
            kind, ap = ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_PX4
        return self._pack(ml.MAVLink_heartbeat_message(kind, ap, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
                                                       ml.MAV_STATE_ACTIVE, 3))

    def _imu(self, i: int, ts: float) -> bytes:
        ml = self.ml
        g, a = self.source.gyro_rad_s[i], self.source.accel_m_s2[i]
        if self.autopilot == "ardupilot":
            acc, gyr = raw_imu_counts(a), raw_imu_counts(g, 1.0)
            mag = raw_imu_counts(self._mag[i], 1.0).tolist()  # milligauss
            return self._pack(ml.MAVLink_raw_imu_message(self._time_usec(ts), *acc.tolist(), *gyr.tolist(),
                                                         *mag, 0, 0))
        m = self._mag[i]
        return self._pack(ml.MAVLink_highres_imu_message(
            self._time_usec(ts), *(float(v) for v in a), *(float(v) for v in g), *(float(v) for v in m),
            1013.25, 0.0, 0.0, 25.0, 0b111111111111 if np.any(m != 0.0) else 0b111000111111, 0))

    def _aiding(self, mid: int, i: int, ts: float) -> bytes | None:
        ml = self.ml
        s = self.source
        if self.names[mid] == "VFR_HUD":
            if s.airspeed_m_s is None or not np.isfinite(s.airspeed_m_s[i]):
                return None
            v = float(s.airspeed_m_s[i])
            return self._pack(ml.MAVLink_vfr_hud_message(v, v, 0, 50, 100.0, 0.0))
        if s.vel_ned_m_s is None or not np.all(np.isfinite(s.vel_ned_m_s[i])):
            return None
        vn, ve, vd = velocity_cm_s(s.vel_ned_m_s[i]).tolist()
        return self._pack(ml.MAVLink_global_position_int_message(
            int(self._boot_us(ts) // 1000) % (1 << 32), 473977420, 85455940, 500000, 100000, vn, ve, vd, 65535))

    def _own_attitude(self, i: int, ts: float) -> bytes | None:
        q = self.source.q_true[i]
        if not np.all(np.isfinite(q)):
            return None
        r, p, y = quaternion.to_euler(*q)
        return self._pack(self.ml.MAVLink_attitude_message(int(self._boot_us(ts) // 1000) % (1 << 32),
                                                           r, p, y, 0.0, 0.0, 0.0))

    # ---- incoming messages
    def _receive(self, now_wall: float) -> None:
        for data, addr in self.link.read():
            if self._offline:
                self._count("dropped_during_outage")
                continue
            self.link.lock_peer(addr)  # udpin: answer whoever talks to us
            msgs = self.mav.parse_buffer(data) or []
            if self.link.datagram:
                from gyrovert.mavlink_bridge.live.mav import reset_parser

                reset_parser(self.mav)  # a datagram holds whole frames: never carry a fragment over
            for m in msgs:
                self._on_message(m, now_wall)

    def _on_message(self, m, now_wall: float) -> None:
        kind = m.get_type()
        if kind == "BAD_DATA":
            self._count("rx_bad_data")
            return
        key = f"{m.get_srcSystem()}/{m.get_srcComponent()}"
        self.sources_seen[key] = self.sources_seen.get(key, 0) + 1
        from_gyrovert = m.get_srcComponent() == self.ml.MAV_COMP_ID_ONBOARD_COMPUTER
        if from_gyrovert and self.forward is not None:
            self.forward.send(bytes(m.get_msgbuf()))
        if kind == "ATTITUDE_QUATERNION" and from_gyrovert:
            q = (m.q1, m.q2, m.q3, m.q4)
            if not all(math.isfinite(v) for v in q):
                self._count("rx_attitude_nonfinite")
            self._att.append((now_wall, int(m.time_boot_ms), q))
        elif kind == "ATTITUDE" and from_gyrovert:
            rpy = (m.roll, m.pitch, m.yaw)
            if not all(math.isfinite(v) for v in rpy):
                self._count("rx_attitude_nonfinite")
            self._euler.append((now_wall, int(m.time_boot_ms), rpy))
        elif kind == "NAMED_VALUE_FLOAT" and from_gyrovert:
            self._count("rx_named_value_float")
            if not math.isfinite(m.value):
                self._count("rx_attitude_nonfinite")
        elif kind == "HEARTBEAT" and from_gyrovert:
            self._count("rx_gyrovert_heartbeat")
        elif kind == "COMMAND_LONG" and m.command == self.ml.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_message_interval(m)

    def _set_message_interval(self, m) -> None:
        ml = self.ml
        mid, interval_us = int(m.param1), float(m.param2)
        if mid not in self.rate_hz:
            result = ml.MAV_RESULT_ACCEPTED if self.accept_unknown_streams else ml.MAV_RESULT_UNSUPPORTED
            asked = math.nan
        else:
            if interval_us == 0:
                asked = self.default_rate_hz
            elif interval_us < 0:
                asked = 0.0
            else:
                asked = 1e6 / interval_us
            if self.autopilot == "ardupilot" and asked > 0.8 * self.loop_rate_hz:
                result = ml.MAV_RESULT_DENIED  # ArduPilot's GCS_MAVLINK::set_message_interval
            else:
                result = ml.MAV_RESULT_ACCEPTED
                if self.autopilot == "px4":
                    self.rate_hz[mid] = min(asked, self.source.rate_hz)
                elif interval_us > 0:  # ArduPilot keeps the interval as a whole number of milliseconds (uint16)
                    self.rate_hz[mid] = 1000.0 / max(int(interval_us) // 1000, 1)
                else:
                    self.rate_hz[mid] = asked
                self.next_due[mid] = -math.inf
        known = getattr(ml, "mavlink_map", {}).get(mid)
        name = self.names.get(mid, known.msgname if known is not None else str(mid))
        self.requests.append((name, asked, "accepted" if result == 0 else
                              "denied" if result == ml.MAV_RESULT_DENIED else "unsupported"))
        ack = self._pack(ml.MAVLink_command_ack_message(m.command, result, 0, 0, m.get_srcSystem(),
                                                        m.get_srcComponent()))
        self._emit(ack, self._now_src)

    # ---- the flight
    def wait_for_gyrovert(self, timeout_s: float, alive=None) -> bool:
        """Before the flight: a heartbeat every 0.25 s until gyrovert's heartbeat comes back (its stream
        requests are answered meanwhile, so the flight starts at the rates asked). False after
        ``timeout_s``, or as soon as ``alive()`` (the bridge process) turns false."""
        deadline = time.monotonic() + timeout_s
        next_hb = 0.0
        while self.counts.get("rx_gyrovert_heartbeat", 0) == 0:
            now = time.monotonic()
            if now >= deadline or (alive is not None and not alive()):
                return False
            if now >= next_hb:
                next_hb = now + 0.25
                self.link.send(self._heartbeat())
            self._serve_until(min(next_hb, deadline))
        self._serve_until(time.monotonic() + 0.05)  # the stream requests that follow the heartbeat
        return True

    def _serve_until(self, deadline_wall: float) -> None:
        while True:
            now = time.monotonic()
            remaining = deadline_wall - now
            if remaining <= 0:
                return
            if self.link.wait(min(remaining, 0.01)):
                self._receive(time.monotonic())

    def run(self) -> FlightReport:
        s = self.source
        t = s.t_s
        t0 = float(t[0])
        self._boot_start = t0 - self.boot_offset_s
        self._epochs = [(-math.inf, self._boot_start)]
        f = self.faults
        rebooted = False
        n = len(s)
        send_wall = np.full(n, np.nan)
        sent = np.zeros(n, bool)
        aid_sent = {"VFR_HUD": np.zeros(n, bool), "GLOBAL_POSITION_INT": np.zeros(n, bool)}
        next_hb = next_sys = next_att = t0
        half_sample = 0.5 / s.rate_hz
        import gc

        gc.collect()
        gc.freeze()  # keep full collections (milliseconds over numpy's objects) out of the timing
        wall0 = time.monotonic() + 0.05
        self._now_src = t0
        self.wall0, self.t0 = wall0, t0
        for i in range(n):
            ts = float(t[i])
            self._serve_until(wall0 + (ts - t0) / self.speedup)
            self._now_src = ts
            outage = f.outage_s is not None and f.outage_s[0] <= ts < f.outage_s[1]
            rebooting = f.reboot_at_s is not None and f.reboot_at_s <= ts < f.reboot_at_s + f.reboot_silence_s
            if outage != self._offline:
                self.log(f"link outage {'begins' if outage else 'ends'} at t={ts:.2f} s")
            self._offline = outage or rebooting
            if rebooting:
                continue
            if f.reboot_at_s is not None and ts >= f.reboot_at_s + f.reboot_silence_s and not rebooted:
                rebooted = True
                self._boot_start = ts - 0.001  # time_usec restarts near zero
                self._epochs.append((ts, self._boot_start))
                self._reset_rates()
                self.mav.seq = 0
                next_hb = next_sys = ts
                self._count("reboots")
                self.log(f"reboot: boot clock restarted at t={ts:.2f} s, stream rates back to defaults")
            if ts >= next_hb:
                next_hb += 1.0
                self._emit(self._heartbeat(), ts)
            if ts >= next_sys:
                next_sys += 1.0
                unix_us = UNIX_EPOCH_AT_BOOT_US + self._boot_us(ts)
                self._emit(self._pack(self.ml.MAVLink_system_time_message(
                    unix_us, int(self._boot_us(ts) // 1000) % (1 << 32))), ts)
            if ts >= next_att:
                next_att += 0.25
                buf = self._own_attitude(i, ts)
                if buf is not None:
                    self._emit(buf, ts)
            for mid, rate in self.rate_hz.items():
                if rate <= 0 or ts + half_sample < self.next_due[mid]:  # the sample nearest each tick
                    continue
                if mid == self.imu_id:
                    buf = self._imu(i, ts)
                    sent[i] = True
                    send_wall[i] = time.monotonic()
                    self._count("imu_sent")
                    self._imu_emitting = True
                else:
                    buf = self._aiding(mid, i, ts)
                    if buf is None:  # not measured at this sample (GPS at 5 Hz in a 400 Hz log): still due
                        continue
                    aid_sent[self.names[mid]][i] = True
                period = 1.0 / rate
                nd = self.next_due[mid] + period
                self.next_due[mid] = nd if nd > ts - period else ts + period  # never a burst to catch up
                self._emit(buf, ts)
                self._imu_emitting = False
        self._offline = False
        if self._held is not None:
            self.link.send(self._held)
        self._serve_until(time.monotonic() + self.linger_s)
        return self._report(send_wall, sent, aid_sent)

    def _match(self, entries, send_wall):
        """Source index of each (recv wall, time_boot_ms, value): by boot time, in the boot epoch that
        was current when the message arrived (a reboot restarts the boot clock)."""
        t = self.source.t_s
        idx_out, vals, walls, lat = [], [], [], []
        starts = np.array([e[0] for e in self._epochs])
        for wall, ms, val in entries:
            ts_recv = self.t0 + (wall - self.wall0) * self.speedup
            k = int(np.searchsorted(starts, ts_recv + 0.05 * self.speedup, side="right")) - 1
            ts = ms / 1000.0 + self._epochs[max(k, 0)][1]
            j = int(nearest_indices(t, ts))
            if abs(t[j] - ts) > 0.0011:
                self._count("rx_attitude_unmatched")
                continue
            idx_out.append(j)
            vals.append(val)
            walls.append(wall)
            lat.append(wall - send_wall[j])
        return (np.asarray(idx_out, int), np.asarray(vals, float).reshape(-1, len(entries[0][2]) if entries else 4),
                np.asarray(walls, float), np.asarray(lat, float))

    def _report(self, send_wall, sent, aid_sent) -> FlightReport:
        idx, q, walls, lat = self._match(self._att, send_wall)
        eidx, rpy, _, _ = self._match(self._euler, send_wall)
        self.counts["rx_attitude_quaternion"] = len(self._att)
        self.counts["rx_attitude"] = len(self._euler)
        self.link.close()
        if self.forward is not None:
            self.forward.close()
        return FlightReport(self.source.name, self.autopilot, self.speedup, np.flatnonzero(sent), idx,
                            q.reshape(-1, 4), walls, lat, np.flatnonzero(aid_sent["VFR_HUD"]),
                            np.flatnonzero(aid_sent["GLOBAL_POSITION_INT"]), eidx, rpy.reshape(-1, 3),
                            dict(self.counts), list(self.requests), float(self.rate_hz[self.imu_id]),
                            dict(self.sources_seen))


def _held_values(mag: np.ndarray | None, n: int) -> np.ndarray:
    """The magnetometer an autopilot would send with each IMU sample: the last measured value (zeros, "no
    magnetometer", before the first one or without any)."""
    if mag is None:
        return np.zeros((n, 3))
    ok = np.all(np.isfinite(mag), axis=1)
    last = np.maximum.accumulate(np.where(ok, np.arange(len(mag)), -1))
    return np.where((last >= 0)[:, None], mag[np.maximum(last, 0)], 0.0)


# ------------------------------------------------------------------------------------- on the wire
def raw_imu_counts(x: np.ndarray, unit: float = G) -> np.ndarray:
    """RAW_IMU's int16 counts of an accelerometer (``unit`` g: milli-g), gyro or magnetometer (``unit`` 1:
    milli-rad/s, milligauss)."""
    return np.clip(np.round(np.asarray(x) / unit * 1000.0), -32768, 32767).astype(int)


def velocity_cm_s(v_ned_m_s: np.ndarray) -> np.ndarray:
    """GLOBAL_POSITION_INT's int16 velocity, cm/s."""
    return np.clip(np.round(np.asarray(v_ned_m_s, dtype=float) * 100.0), -32768, 32767).astype(int)


def as_sent(source: SampleSource, autopilot: str):
    """Gyro, specific force and velocity as the bridge decodes them from what this autopilot sends: RAW_IMU's
    milli-units and GLOBAL_POSITION_INT's cm/s are what gyrovert gets over the link, so the offline replay
    that the link is compared with must run on them too (HIGHRES_IMU carries floats)."""
    gyro, accel = source.gyro_rad_s, source.accel_m_s2
    if autopilot == "ardupilot":
        gyro, accel = raw_imu_counts(gyro, 1.0) / 1000.0, raw_imu_counts(accel) / 1000.0 * G
    vel = source.vel_ned_m_s
    if vel is not None:
        finite = np.all(np.isfinite(vel), axis=1)
        vel = np.where(finite[:, None], velocity_cm_s(np.where(finite[:, None], vel, 0.0)) / 100.0, np.nan)
    return gyro, accel, vel


# ---------------------------------------------------------------------------------------- scoring
def score(report: FlightReport, source: SampleSource, params=None, *, after_s: float | None = None) -> dict:
    """Inclination error (deg) of gyrovert through MAVLink, of the same samples replayed offline, and of
    accelerometer-only tilt, all at the samples gyrovert answered (and after ``after_s`` flight time)."""
    from gyrovert.estimator import FilterParams, accel_tilt_quaternion_array, estimate, metrics
    from gyrovert.mavlink_bridge.live.decode import VELOCITY_FROM_AUTOPILOT, with_velocity_source

    # the velocity goes as GLOBAL_POSITION_INT: the offline run takes its latency as the bridge does
    params = with_velocity_source(params or FilterParams(), VELOCITY_FROM_AUTOPILOT)
    idx = report.att_idx
    keep = np.ones(len(idx), bool) if after_s is None else source.t_s[idx] >= after_s
    finite = np.all(np.isfinite(report.att_q), axis=1) if len(idx) else np.zeros(0, bool)
    keep &= finite & np.all(np.isfinite(source.q_true[idx]), axis=1)  # scored only where there is a reference
    q_ref = source.q_true[idx[keep]]
    live = np.degrees(metrics.inclination_error_rad(report.att_q[keep], q_ref))
    sent = report.sent_idx
    # the aiding gyrovert had, where the bridge puts it (sent after the IMU sample of the same instant):
    # VFR_HUD (no time field) with the latest IMU sample sent at or before it, GLOBAL_POSITION_INT (its
    # time_boot_ms) with the first IMU sample sent at or after it
    n = len(source)
    gyro_sent, accel_sent, vel_sent = as_sent(source, report.autopilot)
    airspeed, vel = np.full(n, np.nan), np.full((n, 3), np.nan)
    for aid_idx, values, out_arr, latest in ((report.airspeed_idx, source.airspeed_m_s, airspeed, True),
                                             (report.velocity_idx, vel_sent, vel, False)):
        if values is None or len(aid_idx) == 0 or len(sent) == 0:
            continue
        if latest:
            pos = np.searchsorted(sent, aid_idx, side="right") - 1
            ok = pos >= 0
        else:
            pos = np.searchsorted(sent, aid_idx, side="left")
            ok = pos < len(sent)
        out_arr[sent[pos[ok]]] = values[aid_idx[ok]]
    offline = estimate(source.t_s[sent], gyro_sent[sent], accel_sent[sent], params,
                       airspeed_m_s=airspeed[sent], vel_ned_m_s=vel[sent])
    pos = np.searchsorted(sent, idx[keep])
    pos = np.clip(pos, 0, max(len(sent) - 1, 0))
    off = np.degrees(metrics.inclination_error_rad(offline.q[pos], q_ref)) if len(sent) else np.zeros(0)
    q_acc = accel_tilt_quaternion_array(source.accel_m_s2[idx[keep]])
    acc = np.degrees(metrics.inclination_error_rad(q_acc, q_ref))
    lat = report.att_latency_s[keep]
    lat = lat[np.isfinite(lat)]
    return {
        "gyrovert_mavlink": inclination_stats(live),
        "gyrovert_mavlink_heading_rmse_deg": metrics.rmse(np.degrees(metrics.heading_error_rad(
            report.att_q[keep], q_ref))) if keep.any() else math.nan,
        "gyrovert_offline": inclination_stats(off),
        "accel_only": inclination_stats(acc),
        "attitude_received": int(len(report.att_q)),
        "attitude_nonfinite": int((~finite).sum()) + int(report.counts.get("rx_attitude_nonfinite", 0)),
        "imu_sent": int(report.counts.get("imu_sent", 0)),
        "imu_rate_hz": report.imu_rate_hz,
        "latency_ms": ({"p50": float(np.percentile(lat, 50) * 1e3), "p99": float(np.percentile(lat, 99) * 1e3),
                        "max": float(lat.max() * 1e3)} if lat.size else None),
    }


def format_score(sc: dict, title: str) -> str:
    rows = [("gyrovert via MAVLink", sc["gyrovert_mavlink"]), ("gyrovert offline replay", sc["gyrovert_offline"]),
            ("accelerometer only", sc["accel_only"])]
    ref = sc["gyrovert_offline"]["inclination_rmse_deg"]
    lines = [title, f"  {'estimator':<26}{'RMSE [deg]':>11}{'max [deg]':>11}{'vs offline':>12}{'samples':>9}"]
    for label, s in rows:
        ratio = s["inclination_rmse_deg"] / ref if ref and math.isfinite(ref) and ref > 0 else math.nan
        lines.append(f"  {label:<26}{s['inclination_rmse_deg']:>11.2f}{s['inclination_max_deg']:>11.2f}"
                     f"{ratio:>11.2f}x{s['samples']:>9}")
    lat = sc.get("latency_ms")
    if lat:
        lines.append(f"  IMU sent -> ATTITUDE back: p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms, "
                     f"max {lat['max']:.2f} ms")
    return "\n".join(lines)
