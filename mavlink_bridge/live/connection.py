"""The link to the autopilot: a pymavlink URL in, datagrams or byte chunks out, one peer to answer.

URLs as pymavlink takes them: ``udpin:HOST:PORT`` (listen), ``udpout:HOST:PORT`` (send to),
``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen), a serial device ``/dev/ttyACM0`` with
``--baud`` (:mod:`gyrovert.mavlink_bridge.live.serial_link`: pyserial, reopened when the device comes back).
UDP is handled with a plain socket rather than pymavlink's ``mavudp``: ``udpin`` there
sends every outgoing message to *every* address it has ever heard from (a spoofer included), while
here outgoing messages go to the one address the autopilot's heartbeat came from (:meth:`lock_peer`).
TCP goes through ``mavutil.mavlink_connection``; TCP and serial are byte streams, so their parser
keeps state across reads, while UDP datagrams are parsed one by one.
"""

from __future__ import annotations

import select
import socket

__all__ = ["Link", "open_link", "LinkError"]

UDP_MAX = 65535


class LinkError(ValueError):
    """The URL cannot be opened (bad syntax, port in use, no such device)."""


def _host_port(rest: str, url: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not (0 <= int(port) < 65536):
        raise LinkError(f"{url!r}: expected HOST:PORT after the scheme, e.g. udpin:0.0.0.0:14550")
    return host or "0.0.0.0", int(port)


class Link:
    """Base: ``fileno()`` for select, ``read()`` -> list of (bytes, address), ``send(bytes)``."""

    datagram = True
    kind = "?"

    def fileno(self) -> int:
        raise NotImplementedError

    def read(self) -> list[tuple[bytes, object]]:
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def lock_peer(self, address: object) -> None:
        """Answer only ``address`` from now on (UDP server); no-op elsewhere."""

    def maintain(self, now: float) -> list[tuple[str, dict]]:
        """Periodic upkeep (reopening a serial device that went away); the events to log, (name, fields)."""
        return []

    @property
    def peer(self) -> object:
        return None

    def wait(self, timeout_s: float) -> bool:
        """True when there is something to read within ``timeout_s``."""
        try:
            r, _, _ = select.select([self.fileno()], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            return False
        return bool(r)

    def close(self) -> None:
        raise NotImplementedError


class UdpLink(Link):
    """``udpin`` (bind, answer the locked peer) or ``udpout`` (send to a fixed address)."""

    def __init__(self, host: str, port: int, server: bool) -> None:
        self.kind = "udpin" if server else "udpout"
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # 4 MiB (the kernel caps it at net.core.rmem_max): about a second of 1-kHz IMU datagrams, so a process
        # descheduled for a moment on a loaded machine loses nothing
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        try:
            if server:
                self.sock.bind((host, port))
                self._peer = None
            else:
                self._peer = (socket.gethostbyname(host), port)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot open {self.kind}:{host}:{port}: {exc.strerror}") from exc
        self.sock.setblocking(False)
        self.server = server

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> list[tuple[bytes, object]]:
        out = []
        for _ in range(256):  # bounded, so periodic work still runs under a flood
            try:
                data, addr = self.sock.recvfrom(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED from a previous sendto on Linux
                continue
            out.append((data, addr))
        return out

    def send(self, data: bytes) -> None:
        if self._peer is None:
            return
        try:
            self.sock.sendto(data, self._peer)
        except OSError:
            pass  # a full buffer or an unreachable peer: the next message tries again

    def lock_peer(self, address: object) -> None:
        if self.server:
            self._peer = address

    @property
    def peer(self) -> object:
        return self._peer

    def close(self) -> None:
        self.sock.close()


class StreamLink(Link):
    """TCP or serial through pymavlink's ``mavutil``; a byte stream, so ``datagram`` is False."""

    datagram = False

    def __init__(self, url: str, baud: int) -> None:
        from .mav import mavutil

        self.kind = "stream"
        try:
            self.conn = mavutil.mavlink_connection(url, baud=baud, autoreconnect=True)
        except Exception as exc:  # pymavlink raises anything from OSError to SerialException
            raise LinkError(f"cannot open {url!r}: {exc}") from exc

    def fileno(self) -> int:
        return self.conn.fd if getattr(self.conn, "fd", None) is not None else self.conn.port.fileno()

    def read(self) -> list[tuple[bytes, object]]:
        try:
            data = self.conn.recv(4096)
        except Exception:  # a dropped TCP connection reconnects on the next read
            return []
        return [(bytes(data), None)] if data else []

    def send(self, data: bytes) -> None:
        try:
            self.conn.write(data)
        except Exception:
            pass

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass


def link_kind(url: str) -> str:
    """``"udpin"``, ``"udpout"``, ``"tcp"`` or ``"serial"`` for a URL :func:`open_link` accepts; raises
    :class:`LinkError` saying which forms exist otherwise (so a command can check its URL before any work)."""
    scheme, sep, rest = url.partition(":")
    if sep and scheme in ("udpin", "udp", "udpout"):
        _host_port(rest, url)
        return "udpout" if scheme == "udpout" else "udpin"
    if sep and scheme in ("tcp", "tcpin"):
        _host_port(rest, url)
        return "tcp"
    if url.startswith("/dev/") or url.upper().startswith("COM") or url.startswith("/"):
        return "serial"
    raise LinkError(f"{url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
                    "or a serial device such as /dev/ttyACM0 (any absolute path)")


def open_link(url: str, baud: int = 115200) -> Link:
    """Open a pymavlink-style URL (see the module docstring)."""
    kind = link_kind(url)
    if kind in ("udpin", "udpout"):
        return UdpLink(*_host_port(url.partition(":")[2], url), server=kind == "udpin")
    if kind == "tcp":
        return StreamLink(url, baud)
    from .serial_link import SerialLink  # pyserial, loaded for serial ports only

    return SerialLink(url, baud)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port on ``host`` that nothing is bound to now (for a local bridge and its peer)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]
