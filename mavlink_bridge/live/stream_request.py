"""Asking the autopilot for the IMU stream with ``MAV_CMD_SET_MESSAGE_INTERVAL``, and stepping down.

ArduPilot *denies* (``COMMAND_ACK`` ``MAV_RESULT_DENIED``) a rate above 0.8 x its scheduler loop rate
instead of capping it, and keeps sending its default: so on DENIED the rate is lowered by
:data:`STEP_DOWN` and asked again, until one is accepted or :data:`MIN_RATE_HZ` is reached. An ack
says only which *command* it answers, not which message, so one request is in flight at a time.
No answer within :data:`ACK_TIMEOUT_S` is retried (UDP loses packets) up to :data:`MAX_TRIES`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .mav import mavlink

__all__ = ["StreamRequester", "StreamState", "STEP_DOWN", "MIN_RATE_HZ"]

STEP_DOWN = 0.8
MIN_RATE_HZ = 1.0
ACK_TIMEOUT_S = 0.3
MAX_TRIES = 5


@dataclass
class StreamState:
    message_id: int
    name: str
    wanted_hz: float
    asking_hz: float
    step_down: bool
    accepted_hz: float | None = None
    denied: list[float] = field(default_factory=list)
    result: str = "pending"  # pending | accepted | denied | unanswered | unsupported


class StreamRequester:
    """A queue of stream requests, driven by :meth:`due` (what to send now) and :meth:`on_ack`."""

    def __init__(self) -> None:
        self.streams: dict[int, StreamState] = {}
        self._queue: list[int] = []
        self._current: int | None = None
        self._sent_at = -1e9
        self._tries = 0
        self.requests_sent = 0

    def request(self, name: str, rate_hz: float, step_down: bool = True) -> None:
        """Ask (again) for message ``name`` at ``rate_hz``; ``step_down`` on DENIED (else give up)."""
        mid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        old = self.streams.get(mid)
        self.streams[mid] = StreamState(mid, name, rate_hz, rate_hz, step_down)
        if old is not None:  # asked again: the rate last accepted stays reported until the new answer
            self.streams[mid].accepted_hz = old.accepted_hz
        if mid not in self._queue and mid != self._current:
            self._queue.append(mid)

    def due(self, now_s: float) -> tuple[int, float] | None:
        """(message id, rate) to send a ``SET_MESSAGE_INTERVAL`` for now, or None."""
        if self._current is not None:
            if now_s - self._sent_at < ACK_TIMEOUT_S:
                return None
            if self._tries >= MAX_TRIES:
                self.streams[self._current].result = "unanswered"
                self._current = None
        if self._current is None:
            if not self._queue:
                return None
            self._current = self._queue.pop(0)
            self._tries = 0
        st = self.streams[self._current]
        self._tries += 1
        self._sent_at = now_s
        self.requests_sent += 1
        return st.message_id, st.asking_hz

    def on_ack(self, command: int, result: int) -> StreamState | None:
        """Feed a ``COMMAND_ACK``; returns the stream whose request it settled (or None)."""
        if command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL or self._current is None:
            return None
        st = self.streams[self._current]
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            return None
        if result == mavlink.MAV_RESULT_ACCEPTED:
            st.accepted_hz = st.asking_hz
            st.result = "accepted"
            self._current = None
            return st
        if result == mavlink.MAV_RESULT_DENIED and st.step_down:
            st.denied.append(st.asking_hz)
            lower = round(st.asking_hz * STEP_DOWN, 1)
            if lower >= MIN_RATE_HZ:
                st.asking_hz = lower
                self._tries = 0
                self._sent_at = -1e9  # ask again at once
                return st
        st.result = "denied" if result == mavlink.MAV_RESULT_DENIED else "unsupported"
        self._current = None
        return st

    @property
    def idle(self) -> bool:
        return self._current is None and not self._queue
