"""A serial port (a UART such as TELEM2, or USB) to the autopilot, that survives the device going away.

A companion computer's link to its autopilot is a tty: ``/dev/ttyAMA0``, ``/dev/serial0``, or a USB
``/dev/ttyACM0`` that vanishes when the cable is pulled and comes back (often under the same
``/dev/serial/by-id/...`` name) when it is plugged in again. pyserial opens and configures the port
(baud, 8N1, raw mode); reads and writes go straight to its file descriptor, non-blocking, so a slow
link drops output instead of stalling the loop. When a read reports the device gone (EOF or EIO), the
port is closed and :meth:`SerialLink.maintain` tries to open the same path again every
:data:`REOPEN_EVERY_S`; each step is returned as an event for the caller to log (and, once reopened,
to ask for its streams again: the autopilot may have rebooted with the cable).
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import time

__all__ = ["SerialLink", "REOPEN_EVERY_S"]

REOPEN_EVERY_S = 0.5
"""How often a missing device is tried again (s): a USB device re-enumerates within about a second."""
WAITING_LOG_EVERY_S = 30.0
"""While the device stays away, say so this often (s) rather than at every attempt."""


class SerialLink:
    """A tty opened with pyserial at ``baud``; ``datagram`` is False (a byte stream). The interface of
    :class:`gyrovert.mavlink_bridge.live.connection.Link` (not imported: connection opens this module)."""

    datagram = False
    kind = "serial"

    def __init__(self, path: str, baud: int) -> None:
        import serial  # pyserial: a dependency, imported here so UDP-only use does not load it

        self._serial = serial
        self.path, self.baud = path, int(baud)
        self.port = None
        self.events: list[tuple[str, dict]] = []
        self._lost_at: float | None = None
        self._next_try = 0.0
        self._next_waiting_log = 0.0
        self.reopened = 0
        self.write_dropped = 0
        if not self._open():
            self._lost_at = time.monotonic()

    # ---- opening and losing the device
    def _open(self) -> bool:
        try:
            port = self._serial.Serial(self.path, self.baud, timeout=0, write_timeout=0)
        except (OSError, ValueError, self._serial.SerialException) as exc:
            now = time.monotonic()
            if now >= self._next_waiting_log:
                self._next_waiting_log = now + WAITING_LOG_EVERY_S
                self.events.append(("serial_waiting", {"device": self.path, "error": str(exc),
                                                       "retry_every_s": REOPEN_EVERY_S}))
            return False
        fd = port.fileno()
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) | os.O_NONBLOCK)
        self.port = port
        return True

    def _lose(self, why: str) -> None:
        if self.port is None:
            return
        try:
            self.port.close()
        except Exception:  # a vanished device may fail to close: it is gone either way
            pass
        self.port = None
        self._lost_at = time.monotonic()
        self._next_try = self._lost_at + REOPEN_EVERY_S
        self._next_waiting_log = self._lost_at + WAITING_LOG_EVERY_S
        self.events.append(("serial_lost", {"device": self.path, "reason": why,
                                            "action": f"reopening every {REOPEN_EVERY_S:g} s"}))

    def maintain(self, now: float) -> list[tuple[str, dict]]:
        """Try to reopen a lost device when due; the events since the last call (name, fields)."""
        if self.port is None and now >= self._next_try:
            self._next_try = now + REOPEN_EVERY_S
            if self._open():
                away = now - self._lost_at if self._lost_at is not None else 0.0
                self.reopened += 1
                self.events.append(("serial_reopened", {"device": self.path, "baud": self.baud,
                                                        "away_s": round(away, 3)}))
        out, self.events = self.events, []
        return out

    # ---- the Link interface
    peer = None

    def lock_peer(self, address: object) -> None:
        """A serial line has one peer: nothing to lock."""

    def fileno(self) -> int:
        return self.port.fileno() if self.port is not None else -1

    def wait(self, timeout_s: float) -> bool:
        if self.port is None:
            time.sleep(max(min(timeout_s, REOPEN_EVERY_S), 0.0))
            return False
        try:
            r, _, _ = select.select([self.port.fileno()], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            self._lose("select failed")
            return False
        return bool(r)

    def read(self) -> list[tuple[bytes, object]]:
        if self.port is None:
            return []
        try:
            data = os.read(self.port.fileno(), 4096)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError as exc:
            self._lose(os.strerror(exc.errno) if exc.errno else str(exc))
            return []
        if not data:  # readable and empty: the other end hung up (the device went away)
            self._lose("end of file")
            return []
        return [(data, None)]

    def send(self, data: bytes) -> None:
        if self.port is None:
            self.write_dropped += 1
            return
        try:
            n = os.write(self.port.fileno(), data)
            if n < len(data):
                self.write_dropped += 1  # the UART's buffer is full: the rest of this message is dropped
        except (BlockingIOError, InterruptedError):
            self.write_dropped += 1
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.ENXIO, errno.ENODEV, errno.EBADF):
                self._lose(os.strerror(exc.errno))
            else:
                self.write_dropped += 1

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except Exception:
                pass
            self.port = None
