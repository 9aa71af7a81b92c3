"""Sensor timestamps -> estimator time, with the link's defects counted: jitter, duplicates,
out-of-order and lost samples, gaps and reboots.

The estimator's step comes from the autopilot's ``time_usec``, never from the arrival time: packets
are delayed and bunched by the link, the sensor clock is not. MAVLink says ``time_usec`` is either
time since boot or Unix time, "to be told apart by magnitude": anything above
:data:`UNIX_THRESHOLD_US` (about 31 years) is Unix time.

What happens to each sample:

* same timestamp as the previous one: a duplicate, dropped;
* older than the previous one by at most ``max_gap_s``: out of order, dropped (the estimator
  cannot go back);
* older by more than ``max_gap_s``: the autopilot rebooted (its boot clock restarted): accepted,
  and the estimator re-initialises its tilt from the accelerometer;
* newer by more than ``max_gap_s`` (``FilterParams.max_gap_s``, default 0.5 s): a gap too long to
  integrate (a link outage): accepted, and the estimator re-initialises;
* otherwise accepted.

Lost samples are counted from what was actually expected, not from the rate asked for: an autopilot
sends on its scheduler's ticks (ArduPilot asked for 160 Hz on a 200 Hz loop sends 5-ms steps with a
10-ms one in every five, 167 Hz on average), so a step twice the usual one is not by itself a loss.
When the caller knows how many of the sender's messages went missing before this one (the MAVLink
sequence number, ``missed``), a step counts as lost only when messages did go missing, and then as
many samples as the step holds beyond the mean step of the steps that lost nothing (at most
``missed``). Without ``missed`` (a file), a step longer than 1.5 median steps counts its missing
samples as lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["UNIX_THRESHOLD_US", "SampleClock", "ClockVerdict", "ClockCounts"]

UNIX_THRESHOLD_US = 1_000_000_000_000_000
"""``time_usec`` above this (1e15 us, 31.7 years) is Unix time, below it time since boot."""


class ClockVerdict:
    ACCEPT = "accept"
    DUPLICATE = "duplicate"
    OUT_OF_ORDER = "out_of_order"
    REBOOT = "reboot"
    GAP = "gap"


@dataclass
class ClockCounts:
    accepted: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    lost: int = 0
    reboots: int = 0
    gaps: int = 0
    unix_time: bool = False
    nominal_period_s: float = math.nan
    dt_sums: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Count, sum and sum of squares of the accepted steps (s) since the last
    :meth:`SampleClock.take_jitter`: constant memory for a process that runs for days."""


class SampleClock:
    """Turns ``time_us`` into estimator seconds and classifies each sample (see the module docstring)."""

    def __init__(self, max_gap_s: float) -> None:
        if not (math.isfinite(max_gap_s) and max_gap_s > 0):
            raise ValueError(f"max_gap_s must be a finite time > 0 in seconds, got {max_gap_s!r}")
        self.max_gap_us = int(max_gap_s * 1e6)
        self.counts = ClockCounts()
        self._last_us: int | None = None
        self._base_us = 0
        self._period_us = math.nan
        self._recent_dt: list[int] = []
        self._clean_dt_us = math.nan  # running mean of the steps across which no message went missing
        self.last_gap_s = 0.0

    def classify(self, time_us: int, missed: int | None = None) -> str:
        """One of :class:`ClockVerdict`; updates the counters and the clock when the sample is accepted.

        ``missed``: how many of the sender's messages (of any kind) did not arrive between the previous
        sample and this one, from their sequence numbers; None when unknown (see the module docstring)."""
        c = self.counts
        last = self._last_us
        if last is None:
            c.unix_time = time_us > UNIX_THRESHOLD_US
            self._base_us = time_us if c.unix_time else 0
            self._last_us = time_us
            c.accepted += 1
            return ClockVerdict.ACCEPT
        dt = time_us - last
        if dt == 0:
            c.duplicates += 1
            return ClockVerdict.DUPLICATE
        if dt < 0:
            if -dt <= self.max_gap_us:
                c.out_of_order += 1
                return ClockVerdict.OUT_OF_ORDER
            c.reboots += 1
            c.accepted += 1
            self.last_gap_s = dt * 1e-6
            c.unix_time = time_us > UNIX_THRESHOLD_US
            self._base_us = time_us if c.unix_time else 0
            self._last_us = time_us
            return ClockVerdict.REBOOT
        c.accepted += 1
        self._last_us = time_us
        if dt > self.max_gap_us:
            c.gaps += 1
            self.last_gap_s = dt * 1e-6
            return ClockVerdict.GAP
        # nominal period: the median of the last steps (robust to jitter and to the lost samples themselves)
        recent = self._recent_dt
        recent.append(dt)
        if len(recent) > 63:
            del recent[:32]
        if len(recent) in (1, 4, 16) or len(recent) % 16 == 0:
            self._period_us = float(sorted(recent)[len(recent) // 2])
        c.nominal_period_s = self._period_us * 1e-6
        c.lost += self._lost_in_step(dt, missed)
        d = dt * 1e-6
        sums = c.dt_sums
        sums[0] += 1.0
        sums[1] += d
        sums[2] += d * d
        return ClockVerdict.ACCEPT

    def _lost_in_step(self, dt: int, missed: int | None) -> int:
        if missed is None:
            return max(int(round(dt / self._period_us)) - 1, 0) if dt > 1.5 * self._period_us else 0
        if missed <= 0:
            # a complete step: what "expected" means (weight 1/64: a few seconds of history at 200 Hz)
            m = self._clean_dt_us
            self._clean_dt_us = float(dt) if math.isnan(m) else m + (dt - m) / 64.0
            return 0
        expected = self._clean_dt_us if math.isfinite(self._clean_dt_us) else self._period_us
        return min(missed, max(int(round(dt / expected)) - 1, 0)) if expected > 0 else 0

    def seconds(self, time_us: int) -> float:
        """Estimator time in s for an accepted ``time_us`` (boot time as is; Unix time from the first sample)."""
        return (time_us - self._base_us) * 1e-6

    def take_jitter(self) -> tuple[float, float]:
        """(mean step, standard deviation of the step) in s since the last call; NaN when empty."""
        n, total, squares = self.counts.dt_sums
        self.counts.dt_sums = [0.0, 0.0, 0.0]
        if n < 2:
            return math.nan, math.nan
        mean = total / n
        return mean, math.sqrt(max(squares / n - mean * mean, 0.0) * n / (n - 1))
