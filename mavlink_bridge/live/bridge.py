"""The live bridge: the autopilot's IMU in, gyrovert's attitude out, for hours, through bad links.

One loop, one thread: wait for a datagram (or a chunk of a serial / TCP stream), parse it, feed
every IMU sample from the autopilot to the estimator, and answer with ``ATTITUDE`` and
``ATTITUDE_QUATERNION`` right away (latency is the time it takes to do that once). Between
datagrams: heartbeat at 1 Hz, stream requests, diagnostics, the status line.

Who is the autopilot: the first heartbeat from a component that is an autopilot (``autopilot`` field
not ``MAV_AUTOPILOT_INVALID``, not a ground station or companion), or the one given with
``autopilot_sysid`` / ``autopilot_compid``. Its ``autopilot`` field picks the unit profile and IMU
message (ArduPilot RAW_IMU, PX4 HIGHRES_IMU, anything else the generic profile) unless
``--autopilot`` forces one; when that message does not arrive but another IMU message does, the
bridge reads the one that arrives, whatever the acknowledgements said. Its system and component ids
are kept for the life of the process; over UDP its address too, until it has been silent for longer
than ``max_gap_s`` (after which the estimator re-initialises anyway) and a heartbeat with the same ids
comes from a new address: a restarted autopilot, or a second flight from a new port, is taken at its
first heartbeat and its streams are requested again. Everything else is ignored and counted: that is
the source filter (other ids are never accepted). With signing required, unsigned and badly signed
input never gets that far.

Aiding goes with the IMU sample it belongs to: a ``GLOBAL_POSITION_INT`` with the first sample at or
after its ``time_boot_ms`` (as :func:`gyrovert.mavlink_bridge.logs.common.place_aiding` does offline), a
``VFR_HUD`` (no time field) with the latest sample. The autopilot sends them after that sample, so the
filter is rolled back one sample and runs it again with the value (the attitude already sent for it
stays as sent); the state is then the one ``gyrovert replay`` computes from the same samples.

Lost samples are counted from the MAVLink sequence numbers of the autopilot's messages and the steps
actually received (:mod:`gyrovert.mavlink_bridge.timebase`), not from the rate asked for.

Bad input is counted and skipped, never raised: bad frames, bad CRCs and signatures (pymavlink's
``BAD_DATA``), samples with non-finite or implausible values, timestamps that repeat or go back.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from gyrovert.estimator import ComplementaryFilter, FilterParams, ImuSample, Status, quaternion
from gyrovert.estimator.nine_axis import with_heading

from ..files.jsonio import dumps
from . import decode, encode, link_budget
from .connection import open_link
from .heading import BridgeHeading
from .imu_units_monitor import ImuUnitMonitor
from .logfmt import event
from .mav import COMP_ID_ONBOARD_COMPUTER, mavlink, new_parser, reset_parser
from .options import BridgeOptions
from .signing import SigningPolicy, enable_signing, signing_counts
from .stream_request import StreamRequester
from .timebase import ClockVerdict, SampleClock

__all__ = ["BridgeOptions", "Bridge", "PLAUSIBLE_GYRO_RAD_S", "PLAUSIBLE_ACCEL_M_S2"]

PLAUSIBLE_GYRO_RAD_S = 70.0
"""A gyro reading above this norm (4000 deg/s, twice the widest MEMS range) is garbage, not motion."""
PLAUSIBLE_ACCEL_M_S2 = 400.0
"""An accelerometer reading above this norm (about 40 g) is garbage."""

_FLOAT32_MAX = 3.4e38
IMU_SWITCH_AFTER_S = 2.0
"""The IMU message being read has not arrived for this long since it was asked for (or last arrived)
while another IMU message did: read the other one (long enough for a stream request's round trip and
the autopilot's 1-Hz defaults, short against a flight)."""
_IMU_PREFERENCE = {"HIGHRES_IMU": 3, "SCALED_IMU": 2, "SCALED_IMU2": 2, "SCALED_IMU3": 2, "RAW_IMU": 1}
"""Which IMU message to fall back to: float SI first, then the spec's milli-units, then RAW_IMU (whose
scale the spec leaves to the autopilot)."""
_NON_AUTOPILOT_TYPES = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_GIMBAL,
                        mavlink.MAV_TYPE_ADSB, mavlink.MAV_TYPE_CAMERA}


class Bridge:
    """The bridge's state and loop. ``run(should_stop)`` until ``should_stop()`` is true."""

    def __init__(self, opts: BridgeOptions, params: FilterParams, signing: SigningPolicy,
                 log: logging.Logger, clock: Callable[[], float] = time.monotonic) -> None:
        self.opts = opts
        # its velocity is GLOBAL_POSITION_INT, the autopilot's own estimate
        self.params = params = decode.with_velocity_source(params, decode.VELOCITY_FROM_AUTOPILOT)
        self.log = log
        self.now = clock
        # "auto": the profile comes with the autopilot's heartbeat (_maybe_lock_autopilot)
        self.profile = opts.profile_for(opts.autopilot) if opts.autopilot != "auto" else None
        self.imu_name = opts.imu_message or (self.profile.imu_message if self.profile else "")
        self.link = open_link(opts.connect, opts.baud)
        self.baud = opts.baud if getattr(self.link, "kind", "") == "serial" else None
        self.mav = new_parser(src_system=opts.autopilot_sysid or 1, src_component=COMP_ID_ONBOARD_COMPUTER)
        self.signing = signing
        enable_signing(self.mav, signing)
        t_warm = time.perf_counter()
        # numba when asked for and available (GYROVERT_PURE_PYTHON=1 still forces the Python kernel)
        self.filter = ComplementaryFilter(params, backend="auto" if opts.kernel == "numba" else "python")
        # load / compile the kernel now, not on the autopilot's first sample: nothing is sent (no heartbeat:
        # "ready") before this is done
        self.filter.rollback(self.filter.checkpoint())
        self.filter.update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -9.80665), airspeed_m_s=20.0, vel_ned_m_s=(1.0, 0, 0))
        self.filter.reset()
        self.warmup_s = time.perf_counter() - t_warm
        self.attitude_rate_hz = opts.attitude_rate_hz
        if self.baud:
            self.attitude_rate_hz = link_budget.fit_attitude_rate_hz(
                opts.attitude_rate_hz, self.baud, opts.imu_rate_hz, opts.diagnostics_rate_hz, bool(signing.key))
        self.clock = SampleClock(params.max_gap_s)
        self.heading = BridgeHeading(opts.mag, opts.declination, params.max_gap_s)
        self.streams = StreamRequester()
        self.units_monitor = ImuUnitMonitor(self.imu_name, self.profile, params.gravity_m_s2)
        self.count: Counter[str] = Counter()
        self.autopilot: tuple[int, int] | None = None
        self.autopilot_addr: object = None
        self.autopilot_last_seen = -math.inf
        self.autopilot_mav_type: int | None = None  # from its HEARTBEAT: a rotorcraft gives no airspeed aiding
        self.autopilot_lost = False
        self.unix_minus_boot_us: int | None = None
        # aiding measured since the last IMU sample: passed with the next sample, once (the estimator
        # wants each measurement at the sample it belongs to, NaN / None at the others)
        self.airspeed_new: float | None = None
        self.vel_ned_new: tuple[float, float, float] | None = None
        # the last sample run and the filter's state before it: an aiding value that belongs to that sample
        # but arrives after it is applied by running the sample again (see the module docstring)
        self._last_sample: ImuSample | None = None
        self._last_sample_boot_ms = 0
        self._last_sample_wall = -math.inf
        self._before_last_sample: object = None
        self._heading_turn: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        self._seq_last: int | None = None  # the autopilot's last MAVLink sequence number
        self._seq_missed = 0  # its messages missing since the last IMU sample
        self._wanted_imu_at = -math.inf  # when the IMU message being read last arrived (or was asked for)
        self.last_att = None
        self.last_att_boot_ms = 0
        self.last_out_t_s = -math.inf
        self.next_out_t_s = -math.inf
        self._t0 = self.now()
        self._next_heartbeat = self._t0
        self._next_diag = self._t0
        self._next_status = self._t0 + opts.status_interval_s if opts.status_interval_s else math.inf
        self._next_rate_check = self._t0 + 1.0
        self._rate_window = (self._t0, 0)
        self._rate_low_windows = 0
        self._other_imu: Counter[tuple[str, int]] = Counter()  # IMU messages seen but not read, by (type, id)
        self._rate_retry_after = 3  # seconds of low IMU rate before asking again (doubles while it stays low)
        self._status_prev = (self._t0, Counter())
        self.imu_rate_hz = 0.0
        self._jitter = (math.nan, math.nan)  # (mean step, its standard deviation) s, over the last status interval

    # ------------------------------------------------------------------ loop
    def run(self, should_stop: Callable[[], bool]) -> int:
        deadline = self._t0 + self.opts.duration_s if self.opts.duration_s else math.inf
        # Everything allocated so far (numpy, pymavlink's message tables: ~10^5 objects) lives for the
        # whole run: move it out of the garbage collector's sight, so that a full collection does not
        # walk it all and stall an ATTITUDE by milliseconds.
        gc.collect()
        gc.freeze()
        # "start" is said once the loop can answer at once (kernel loaded, collector settled)
        event(self.log, logging.INFO, "start", connect=self.opts.connect, autopilot=self.opts.autopilot,
              imu=f"{self.imu_name or 'from the heartbeat'}[{self.opts.imu_id}]", tau_s=self.params.resolved_tau_s,
              signing=("required" if self.signing.require else "on") if self.signing.key else "off",
              kernel=self.filter.backend, warmup_s=round(self.warmup_s, 3), ready=True)
        if self.opts.kernel != self.filter.backend:
            event(self.log, logging.WARNING, "kernel_unavailable", asked=self.opts.kernel, running=self.filter.backend,
                  hint="pip install 'gyrovert[fast]' for numba, and GYROVERT_PURE_PYTHON unset")
        if self.baud and self.attitude_rate_hz != self.opts.attitude_rate_hz:
            event(self.log, logging.WARNING, "attitude_rate_capped_for_link", baud=self.baud,
                  asked_hz=self.opts.attitude_rate_hz or "every sample", sending_hz=self.attitude_rate_hz,
                  hint="a faster baud rate, or a lower --attitude-rate-hz")
        while not should_stop():
            now = self.now()
            if now >= deadline:
                break
            if self.link.wait(0.02):
                for data, addr in self.link.read():
                    self.handle_bytes(data, addr)
            self.periodic(self.now())
        self.write_stats()
        event(self.log, logging.INFO, "stop", **self.summary_fields())
        self.link.close()
        return 0

    # ------------------------------------------------------------------ input
    def handle_bytes(self, data: bytes, addr: object) -> None:
        """Parse one datagram (or stream chunk); never raises."""
        self.count["datagrams"] += 1
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; a parser bug must not end the process
            self.count["parser_errors"] += 1
            reset_parser(self.mav)
            return
        if self.link.datagram and reset_parser(self.mav):
            self.count["truncated_frames"] += 1
        for msg in msgs:
            try:
                self.handle_message(msg, addr)
            except Exception as exc:  # counted and logged (first few with the traceback), never fatal
                self.count["internal_errors"] += 1
                if self.count["internal_errors"] <= 3:
                    event(self.log, logging.ERROR, "internal_error", message=msg.get_type(), error=repr(exc),
                          trace=traceback.format_exc(limit=3))

    def handle_message(self, msg, addr: object) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            if "signature" in reason:
                self.count["rejected_signature"] += 1
            elif "CRC" in reason:
                self.count["bad_crc"] += 1
            elif "prefix" in reason:
                self.count["garbage_bytes"] += 1
            else:
                self.count["bad_frames"] += 1
            return
        if kind == "UNKNOWN" or kind.startswith("UNKNOWN"):
            self.count["unknown_messages"] += 1
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        now = self.now()
        if kind == "HEARTBEAT" and self.autopilot is None:
            self._maybe_lock_autopilot(msg, src, addr, now)
        elif src == self.autopilot and self.link.datagram and addr != self.autopilot_addr:
            self._maybe_take_over(msg, addr, now)
        if src != self.autopilot or (self.link.datagram and self.autopilot_addr is not None
                                     and addr != self.autopilot_addr):
            self.count["foreign_imu" if kind in decode.IMU_MESSAGES else "foreign_messages"] += 1
            return
        self.autopilot_last_seen = now
        self._track_sequence(msg.get_seq())
        if self.autopilot_lost:
            self.autopilot_lost = False
            event(self.log, logging.INFO, "autopilot_back", sysid=src[0], compid=src[1])
        if kind in decode.IMU_MESSAGES:
            if kind == self.imu_name and decode.imu_instance(msg) == self.opts.imu_id:
                self._wanted_imu_at = now
                if self._other_imu:
                    self._other_imu.clear()
                self.on_imu(msg, now)
            else:
                self.count["other_imu"] += 1
                self._other_imu[(kind, decode.imu_instance(msg))] += 1
        elif kind == "COMMAND_ACK":
            st = self.streams.on_ack(int(msg.command), int(msg.result))
            if st is not None:
                if st.result == "accepted":
                    event(self.log, logging.INFO, "stream_accepted", message=st.name, rate_hz=st.accepted_hz,
                          denied=st.denied or "none")
                elif st.result != "pending":
                    event(self.log, logging.WARNING, "stream_refused", message=st.name, result=st.result,
                          denied=st.denied or "none")
                else:
                    event(self.log, logging.INFO, "stream_denied_stepping_down", message=st.name,
                          next_rate_hz=st.asking_hz)
        elif kind == "VFR_HUD":
            v = decode.decode_airspeed(msg) if decode.airspeed_usable(self.autopilot_mav_type) else None
            if v is not None:
                self.count["airspeed_received"] += 1
                self._on_aiding(now, airspeed=v)
        elif kind == "GLOBAL_POSITION_INT":
            self.heading.on_position(msg, self.log)
            self.count["velocity_received"] += 1
            self._on_aiding(now, vel=decode.decode_velocity_ned(msg), boot_ms=int(msg.time_boot_ms))
        elif kind == "SYSTEM_TIME":
            if int(msg.time_unix_usec) > 0:
                self.unix_minus_boot_us = int(msg.time_unix_usec) - int(msg.time_boot_ms) * 1000

    def _track_sequence(self, seq: int) -> None:
        """Count the autopilot's messages that went missing (MAVLink sequence numbers, modulo 256)."""
        last = self._seq_last
        if last is None:
            self._seq_last = seq
            return
        step = (seq - last) % 256
        if step == 0 or (last - seq) % 256 <= 8:
            return  # a duplicate, or one that arrived after a later one (reordered): nothing new is missing
        if step <= 128:
            self._seq_missed += step - 1
        self._seq_last = seq  # (a jump back by more than 8: a sender that restarted its count)

    def _takeover_silence_s(self) -> float:
        """How long the locked address must have been silent for a new one with the same ids to take its
        place: the gap after which the estimator re-initialises anyway (max_gap_s), so that nothing the
        old sender could still add is lost, and never longer than link_timeout_s."""
        return min(self.params.max_gap_s, self.opts.link_timeout_s)

    def _maybe_take_over(self, msg, addr: object, now: float) -> None:
        """A message with the autopilot's ids from a new UDP address: a restarted autopilot, or a new sender
        (a second flight, a moved endpoint), taken once the locked address has been silent long enough
        (:meth:`_takeover_silence_s`). Its first message of any kind will do: a heartbeat can be forged as
        easily as anything else, and the new sender streams at its defaults until asked."""
        silent_s = now - self.autopilot_last_seen
        if silent_s <= self._takeover_silence_s():
            return
        self.autopilot_addr = addr
        self.link.lock_peer(addr)
        event(self.log, logging.WARNING, "autopilot_address_changed", address=addr, first_message=msg.get_type(),
              old_silent_s=round(silent_s, 3), action="requesting the streams again")
        self._new_sender(msg, now)

    def _maybe_lock_autopilot(self, msg, src: tuple[int, int], addr: object, now: float) -> None:
        if int(msg.autopilot) == mavlink.MAV_AUTOPILOT_INVALID or int(msg.type) in _NON_AUTOPILOT_TYPES:
            return
        if src[1] == COMP_ID_ONBOARD_COMPUTER:
            return
        if self.opts.autopilot_sysid and src[0] != self.opts.autopilot_sysid:
            return
        if self.opts.autopilot_compid and src[1] != self.opts.autopilot_compid:
            return
        self.autopilot = src
        self.autopilot_addr = addr
        self.autopilot_last_seen = now
        self.autopilot_mav_type = int(msg.type) if msg.get_type() == "HEARTBEAT" else None
        self.link.lock_peer(addr)
        self.mav.srcSystem = src[0]
        event(self.log, logging.INFO, "autopilot_found", sysid=src[0], compid=src[1],
              mav_type=int(msg.type), autopilot_field=int(msg.autopilot), address=addr)
        self._new_sender(msg, now)

    def _new_sender(self, msg, now: float) -> None:
        """A (new) autopilot behind the locked ids: its profile, its streams, a heartbeat at once."""
        if self.opts.autopilot == "auto" and msg.get_type() == "HEARTBEAT":
            name = decode.profile_name_for_heartbeat(int(msg.autopilot))
            if self.profile is None or self.profile.name.split("+")[0] != name:
                self.profile = self.opts.profile_for(name)
                if not self.opts.imu_message:
                    self.imu_name = self.profile.imu_message
                self.units_monitor = ImuUnitMonitor(self.imu_name, self.profile, self.params.gravity_m_s2)
                event(self.log, logging.INFO, "profile", autopilot=name, source="heartbeat",
                      imu=self.imu_name, hint="--autopilot to force one")
        self._seq_last = None
        self._seq_missed = 0
        self._last_sample = None
        self._next_heartbeat = now  # answer at once: the other side may be waiting for it (vfc --run-bridge)
        self.request_streams()

    def request_streams(self) -> None:
        self._wanted_imu_at = max(self._wanted_imu_at, self.now())
        self.streams.request(self.imu_name, self._imu_rate_to_ask(), step_down=True)
        if self.opts.aiding_rate_hz > 0:
            self.streams.request("VFR_HUD", self.opts.aiding_rate_hz, step_down=True)
            self.streams.request("GLOBAL_POSITION_INT", self.opts.aiding_rate_hz, step_down=True)
        self._rate_low_windows = 0

    def _imu_rate_to_ask(self) -> float:
        """The IMU rate to request: --imu-rate-hz, or what fits a serial link's baud rate (said once)."""
        rate = self.opts.imu_rate_hz
        if self.baud:
            fit = link_budget.fit_imu_rate_hz(rate, self.baud, self.imu_name, self.opts.aiding_rate_hz,
                                              bool(self.signing.key))
            if fit < rate and self.count["imu_rate_capped_for_link"] == 0:
                event(self.log, logging.WARNING, "imu_rate_capped_for_link", baud=self.baud, message=self.imu_name,
                      asked_hz=rate, requesting_hz=fit, hint="a faster baud rate (SERIALn_BAUD / MAV_n_...)")
            if fit < rate:
                self.count["imu_rate_capped_for_link"] += 1
            rate = fit
        return rate

    def _on_aiding(self, now: float, *, airspeed: float | None = None,
                   vel: tuple[float, float, float] | None = None, boot_ms: int | None = None) -> None:
        """Give an aiding value to the sample it belongs to (see the module docstring)."""
        last = self._last_sample
        belongs_to_last = (last is not None and now - self._last_sample_wall < 0.25
                           and (boot_ms is None or boot_ms <= self._last_sample_boot_ms
                                or (self.clock.counts.unix_time and self.unix_minus_boot_us is None)))
        if not belongs_to_last:
            if airspeed is not None:
                self.airspeed_new = airspeed
            if vel is not None:
                self.vel_ned_new = vel
            return
        sample = replace(last, airspeed_m_s=airspeed if airspeed is not None else last.airspeed_m_s,
                         vel_ned_m_s=vel if vel is not None else last.vel_ned_m_s)
        self.filter.rollback(self._before_last_sample)
        att = self.filter.update_sample(sample)
        att = with_heading(att, quaternion.multiply(*self._heading_turn, *att.q))  # the stage ran on this sample
        self._last_sample = sample
        self.count["aiding_rerun"] += 1
        if att.diagnostics.status & Status.INITIALISED:
            self.last_att = att

    def on_imu(self, msg, now: float) -> None:
        c = self.count
        c["imu_received"] += 1
        r = decode.decode_imu(msg, self.profile)
        if r is None:
            return
        verdict = self.clock.classify(r.time_us, self._seq_missed)
        self._seq_missed = 0
        if verdict in (ClockVerdict.DUPLICATE, ClockVerdict.OUT_OF_ORDER):
            return
        if verdict == ClockVerdict.REBOOT:
            event(self.log, logging.WARNING, "reboot", detail="IMU timestamps jumped back: estimator re-initialised",
                  jump_s=self.clock.last_gap_s)
            self.unix_minus_boot_us = None
            self.request_streams()  # a rebooted autopilot forgets the rates it was asked for
        elif verdict == ClockVerdict.GAP:
            event(self.log, logging.WARNING, "gap", detail="no IMU sample for longer than max_gap_s: the estimator "
                  "re-initialises the tilt, or holds it while the vehicle accelerates (hold_gap_s)",
                  gap_s=self.clock.last_gap_s, max_gap_s=self.params.max_gap_s)
        if not r.gyro_valid:
            c["incomplete_samples"] += 1
            return
        gyro, accel = r.gyro_rad_s, r.accel_m_s2
        if not all(math.isfinite(v) for v in (*gyro, *accel)):
            c["nonfinite_samples"] += 1
            return
        if (math.sqrt(gyro[0] ** 2 + gyro[1] ** 2 + gyro[2] ** 2) > PLAUSIBLE_GYRO_RAD_S
                or math.sqrt(accel[0] ** 2 + accel[1] ** 2 + accel[2] ** 2) > PLAUSIBLE_ACCEL_M_S2):
            c["implausible_samples"] += 1
            return
        if r.gyro_clipped:
            c["gyro_clipped"] += 1
        if r.accel_clipped or not r.accel_valid:
            c["accel_clipped" if r.accel_clipped else "accel_missing"] += 1
            accel = (0.0, 0.0, 0.0)  # no usable direction: a gyro-only step (min_accel_norm_m_s2)
        t_s = self.clock.seconds(r.time_us)
        check_units = r.accel_valid and not r.accel_clipped and self.units_monitor.profile is not None
        units_report = self.units_monitor.add(t_s, gyro, accel) if check_units else None
        if units_report:  # at most once per sensor: raw counts, or another unit than the profile's
            event(self.log, logging.WARNING, "imu_units", **units_report)
        airspeed, vel = self.airspeed_new, self.vel_ned_new
        self.airspeed_new = self.vel_ned_new = None
        sample = ImuSample(t_s, gyro, accel, airspeed_m_s=airspeed, vel_ned_m_s=vel)
        self._before_last_sample = self.filter.checkpoint()
        att = self.filter.update_sample(sample)
        self._last_sample = sample
        self._last_sample_wall = now
        self._last_sample_boot_ms = self._boot_ms(r.time_us, t_s, count=False)
        tilt_q = att.q
        att = self.heading.update(att, gyro, r.mag, c)
        # the heading stage's turn about the vertical at this sample, kept for an aiding re-run of it
        w, x, y, z = tilt_q
        self._heading_turn = quaternion.multiply(*att.q, w, -x, -y, -z)
        if self.heading.missing_warning:
            self.heading.missing_warning = False
            c["mag_missing"] += 1
            event(self.log, logging.WARNING, "mag_missing", detail="--mag on, but the IMU messages carry no "
                  "magnetometer: the yaw is the gyro's (and GNSS velocity's, when sent)")
        st = att.diagnostics.status
        if st & Status.RESET:
            c["estimator_resets"] += 1
        if st & (Status.SKIPPED_BAD_INPUT | Status.SKIPPED_TIME):
            c["estimator_skipped"] += 1
        if not st & Status.INITIALISED:
            return
        c["imu_used"] += 1
        self.last_att = att
        self.last_att_boot_ms = self._boot_ms(r.time_us, t_s)
        # output on a grid of sensor time, each tick taking the sample nearest to it (jittered IMU times
        # must not make a 50 Hz output drift down to 46 Hz)
        period = 1.0 / self.attitude_rate_hz if self.attitude_rate_hz else 0.0
        half_sample = 0.5 * self.clock.counts.nominal_period_s if period else 0.0
        if not math.isfinite(half_sample):
            half_sample = 0.0
        if t_s + half_sample >= self.next_out_t_s or t_s < self.last_out_t_s or st & Status.RESET:
            self.send_attitude(att, self.last_att_boot_ms)
            self.next_out_t_s += period
            if self.next_out_t_s <= t_s + half_sample or self.next_out_t_s > t_s + period + half_sample:
                self.next_out_t_s = t_s + period  # first sample, after a gap or a reboot
            self.last_out_t_s = t_s

    def _boot_ms(self, time_us: int, t_s: float, count: bool = True) -> int:
        """The autopilot's boot time of a sample, in ms, for the outgoing messages."""
        if not self.clock.counts.unix_time:
            return (time_us + 500) // 1000
        if self.unix_minus_boot_us is not None:
            return max((time_us - self.unix_minus_boot_us + 500) // 1000, 0)
        if count:
            self.count["unstamped_attitude"] += 1  # Unix-time IMU and no SYSTEM_TIME yet: time since first sample
        return int(t_s * 1000.0)

    # ------------------------------------------------------------------ output
    def send_attitude(self, att, boot_ms: int) -> None:
        if not all(abs(v) < _FLOAT32_MAX for v in att.rates_rad_s):
            self.count["not_sent_nonfinite"] += 1
            return
        a = encode.encode_attitude(self.mav, att, boot_ms)
        q = encode.encode_attitude_quaternion(self.mav, att, boot_ms)
        if a is None or q is None:
            self.count["not_sent_nonfinite"] += 1
            return
        self.link.send(a + q)  # one datagram: each sendto costs tens of us, and MAVLink parsers take several frames
        self.count["attitude_sent"] += 1

    def periodic(self, now: float) -> None:
        o = self.opts
        for name, fields in self.link.maintain(now):  # a serial device that went away, or came back
            event(self.log, logging.INFO if name == "serial_reopened" else logging.WARNING, name, **fields)
            if name == "serial_reopened":
                self._seq_last = None
                self._next_heartbeat = now
                if self.autopilot is not None:
                    event(self.log, logging.INFO, "streams_requested_again", reason="serial device reopened")
                    self.request_streams()
        if now >= self._next_heartbeat and (self.autopilot is not None or self.link.peer is not None
                                            or not self.link.datagram):
            self._next_heartbeat = now + 1.0
            self.link.send(encode.encode_heartbeat(self.mav, active=self.last_att is not None))
            self.count["heartbeats_sent"] += 1
        if self.autopilot is not None:
            due = self.streams.due(now)
            if due is not None:
                mid, rate = due
                self.link.send(encode.encode_set_message_interval(self.mav, *self.autopilot, mid, rate))
            if not self.autopilot_lost and now - self.autopilot_last_seen > o.link_timeout_s:
                self.autopilot_lost = True
                event(self.log, logging.WARNING, "autopilot_lost", silent_s=now - self.autopilot_last_seen)
        if now >= self._next_rate_check:
            self._check_rate(now)
        if o.diagnostics_rate_hz and now >= self._next_diag:
            self._next_diag = now + 1.0 / o.diagnostics_rate_hz
            if self.last_att is not None and not self.autopilot_lost:
                values = encode.diagnostic_values(self.last_att) | self.heading.diagnostic_values()
                for buf in encode.encode_named_floats(self.mav, values, self.last_att_boot_ms):
                    self.link.send(buf)
        if now >= self._next_status:
            self._next_status = now + o.status_interval_s
            self.status_line(now)

    def _check_rate(self, now: float) -> None:
        """Measure the IMU rate actually received; ask again when it stays far below the accepted rate
        (an autopilot that rebooted, or a request lost on the way)."""
        t_prev, n_prev = self._rate_window
        n = self.count["imu_received"]
        self.imu_rate_hz = (n - n_prev) / max(now - t_prev, 1e-9)
        self._rate_window = (now, n)
        self._next_rate_check = now + 1.0
        st = self._imu_stream()
        if st is None or not self.streams.idle or self.autopilot_lost:
            return
        if not self.opts.imu_message and now - self._wanted_imu_at >= IMU_SWITCH_AFTER_S and self._other_imu:
            # The message being read does not come (an autopilot that denies it, ignores it, or acknowledges
            # it and sends something else) but another IMU message does: read that one instead (each
            # message's units are known) and say so. What arrives decides, not what was acknowledged.
            wanted = [k for k in self._other_imu if k[1] == self.opts.imu_id]
            if wanted:
                kind = max(wanted, key=lambda k: (_IMU_PREFERENCE.get(k[0], 0), self._other_imu[k]))[0]
                event(self.log, logging.WARNING, "imu_message_switched", asked=self.imu_name, result=st.result,
                      now_reading=kind, imu_id=self.opts.imu_id, hint="--imu-message to choose")
                self.imu_name = kind
                self.units_monitor = ImuUnitMonitor(kind, self.profile, self.params.gravity_m_s2)
                self._other_imu.clear()
                self.request_streams()
                return
        target = st.accepted_hz or st.asking_hz
        if self.imu_rate_hz < 0.5 * target:
            self._rate_low_windows += 1
            if self._rate_low_windows >= self._rate_retry_after:
                event(self.log, logging.WARNING, "stream_rate_low", message=self.imu_name,
                      received_hz=self.imu_rate_hz, accepted_hz=st.accepted_hz, action="requesting again",
                      next_check_s=min(2 * self._rate_retry_after, 60))
                self.request_streams()
                self._rate_retry_after = min(2 * self._rate_retry_after, 60)  # an autopilot that never obliges
        else:
            self._rate_low_windows = 0
            self._rate_retry_after = 3

    # ------------------------------------------------------------------ reporting
    def _imu_stream(self):
        """The stream request state of the IMU message being read (None before there is one)."""
        if not self.imu_name:
            return None
        return self.streams.streams.get(getattr(mavlink, f"MAVLINK_MSG_ID_{self.imu_name}"))

    def stats(self) -> dict:
        cc = self.clock.counts
        mean_dt, jitter = self._jitter
        imu_stream = self._imu_stream()
        sig = signing_counts(self.mav)
        rejected = self.count["rejected_signature"]
        out = {
            "uptime_s": self.now() - self._t0,
            "autopilot": list(self.autopilot) if self.autopilot else None,
            "autopilot_address": list(self.autopilot_addr) if isinstance(self.autopilot_addr, tuple) else None,
            "imu_message": self.imu_name or None,
            "profile": self.profile.name if self.profile else None,
            "kernel": self.filter.backend,
            "link": {"kind": getattr(self.link, "kind", "?"), "baud": self.baud,
                     "attitude_rate_hz": self.attitude_rate_hz,
                     "reopened": getattr(self.link, "reopened", 0),
                     "writes_dropped": getattr(self.link, "write_dropped", 0)},
            "imu_rate_received_hz": self.imu_rate_hz,
            "imu_rate_accepted_hz": imu_stream.accepted_hz if imu_stream else None,
            "imu_rates_denied_hz": imu_stream.denied if imu_stream else [],
            "stream_requests_sent": self.streams.requests_sent,
            "timestamps": {"unix_time": cc.unix_time, "accepted": cc.accepted, "duplicates": cc.duplicates,
                           "out_of_order": cc.out_of_order, "lost": cc.lost, "reboots": cc.reboots,
                           "gaps": cc.gaps, "nominal_period_s": cc.nominal_period_s,
                           "mean_dt_s": mean_dt, "jitter_s": jitter},
            "signing": {**sig, "rejected": rejected, "unsigned_rejected": max(rejected - sig["bad_signature"], 0)},
            "counts": dict(self.count),
        }
        if self.last_att is not None:
            a = self.last_att
            out["attitude"] = {"t_s": a.t_s, "roll_rad": a.roll_rad, "pitch_rad": a.pitch_rad, "yaw_rad": a.yaw_rad,
                               "status": Status.describe(a.diagnostics.status)}
        return out

    def write_stats(self) -> None:
        if not self.opts.stats_file:
            return
        path = Path(self.opts.stats_file)
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(dumps(self.stats()))
            os.replace(tmp, path)
        except (OSError, ValueError) as exc:
            event(self.log, logging.WARNING, "stats_file_not_written", path=str(path), error=str(exc))

    def summary_fields(self) -> dict:
        c = self.count
        cc = self.clock.counts
        return {"imu_used": c["imu_used"], "attitude_sent": c["attitude_sent"], "duplicates": cc.duplicates,
                "out_of_order": cc.out_of_order, "lost": cc.lost, "reboots": cc.reboots, "gaps": cc.gaps,
                "bad_crc": c["bad_crc"], "garbage": c["garbage_bytes"] + c["bad_frames"] + c["truncated_frames"],
                "rejected_signature": c["rejected_signature"],
                "foreign": c["foreign_imu"] + c["foreign_messages"], "internal_errors": c["internal_errors"]}

    def status_line(self, now: float) -> None:
        t_prev, c_prev = self._status_prev
        dt = max(now - t_prev, 1e-9)
        c = self.count
        self._status_prev = (now, Counter(c))
        self._jitter = self.clock.take_jitter()
        fields = {"imu_hz": (c["imu_received"] - c_prev["imu_received"]) / dt,
                  "att_hz": (c["attitude_sent"] - c_prev["attitude_sent"]) / dt,
                  "dt_ms": self._jitter[0] * 1e3, "jitter_ms": self._jitter[1] * 1e3}
        fields.update(self.summary_fields())
        if self.last_att is not None:
            fields["roll_deg"] = math.degrees(self.last_att.roll_rad)
            fields["pitch_deg"] = math.degrees(self.last_att.pitch_rad)
        if self.autopilot is None:
            fields["waiting"] = "for the autopilot's heartbeat"
        event(self.log, logging.INFO, "status", **fields)
        self.write_stats()
