"""The bridge over a serial line, end to end: two pseudo-terminal pairs joined back to back (what socat or
a null-modem cable does), the bridge on one end by path, the virtual flight controller on the other; the
device pulled out and plugged back in. Separate processes; pyserial configures both ends."""

from __future__ import annotations

import json
import os
import select
import subprocess
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from gyrovert.mavlink_bridge.live import link_budget
from tests.support.bridge_harness import ENV, ROOT, BridgeProcess, gyrovert


class NullModem:
    """Bytes from one pty's master go to the other's: the bridge opens ``self.device`` (a symlink, as
    ``/dev/serial/by-id/...`` is), the virtual flight controller ``self.fc_device``. :meth:`unplug` closes
    the bridge's pty and removes the symlink (the bridge reads EIO, as from a USB device pulled out);
    :meth:`replug` makes a new pty behind the same name."""

    def __init__(self, tmp: Path) -> None:
        self.device = tmp / "ttyFC"
        self._lock = threading.Lock()
        self._bridge_end = self._new_pty()
        self._fc_end = self._new_pty()
        self.fc_device = self._fc_end[2]
        os.symlink(self._bridge_end[2], self.device)
        self.bytes_relayed = 0
        self._stop = False
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    @staticmethod
    def _new_pty() -> tuple[int, int, str]:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing before the other side opens it
        os.set_blocking(master, False)
        return master, slave, os.ttyname(slave)

    def _relay(self) -> None:
        while not self._stop:
            with self._lock:
                ends = [e for e in (self._bridge_end, self._fc_end) if e is not None]
            try:
                ready, _, _ = select.select([e[0] for e in ends], [], [], 0.02)
            except (OSError, ValueError):
                continue
            with self._lock:
                for fd in ready:
                    src, dst = ((self._bridge_end, self._fc_end) if self._bridge_end and fd == self._bridge_end[0]
                                else (self._fc_end, self._bridge_end))
                    try:
                        data = os.read(fd, 65536)
                    except OSError:
                        continue
                    if dst is None:
                        continue  # the bridge's device is unplugged: bytes from the flight controller are lost
                    try:
                        os.write(dst[0], data)
                        self.bytes_relayed += len(data)
                    except OSError:
                        pass  # the other side's buffer is full: dropped, as by a UART

    def unplug(self) -> None:
        with self._lock:
            master, slave, _ = self._bridge_end
            self._bridge_end = None
            os.close(master)
            os.close(slave)
            os.unlink(self.device)

    def replug(self) -> None:
        with self._lock:
            self._bridge_end = self._new_pty()
            os.symlink(self._bridge_end[2], self.device)

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        for end in (self._bridge_end, self._fc_end):
            if end is not None:
                os.close(end[0])
                os.close(end[1])


@pytest.fixture
def modem(tmp_path):
    m = NullModem(tmp_path)
    yield m
    m.close()


def _vfc(modem: NullModem, tmp_path: Path, baud: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen(gyrovert("vfc", "--mavlink", modem.fc_device, "--baud", str(baud), "--quiet",
                                     "--report-json", str(tmp_path / "vfc.json"), "--attitude-log",
                                     str(tmp_path / "att.csv"), "--wait-bridge-s", "30", *args),
                            env=ENV, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _report(proc: subprocess.Popen, tmp_path: Path) -> dict:
    out, err = proc.communicate(timeout=120)
    assert (tmp_path / "vfc.json").exists(), out + err
    return json.loads((tmp_path / "vfc.json").read_text())


@pytest.mark.parametrize("baud", [57600, 115200, 921600])
def test_serial_link_end_to_end_at_common_baud_rates(tmp_path, modem, baud):
    bridge = BridgeProcess(tmp_path, "--baud", str(baud), connect=str(modem.device))
    report = _report(_vfc(modem, tmp_path, baud, "--synthetic", "wobble", "--duration-s", "4", "--speedup", "2"),
                     tmp_path)
    assert bridge.alive
    assert bridge.stop() == 0
    stats = bridge.stats()
    assert stats["link"]["kind"] == "serial" and stats["link"]["baud"] == baud
    assert stats["counts"].get("internal_errors", 0) == 0 and stats["counts"].get("bad_crc", 0) == 0
    fit = link_budget.fit_imu_rate_hz(200.0, baud, "RAW_IMU", 10.0)
    asked = [r for name, r, _ in report["requests"] if name == "RAW_IMU"]
    if baud == 57600:  # 200 Hz of RAW_IMU (8000 B/s) does not fit 5760 B/s: the bridge asks for what fits
        assert fit < 100 and asked[0] == pytest.approx(fit, rel=1e-3)
        assert "imu_rate_capped_for_link" in bridge.log and "attitude_rate_capped_for_link" in bridge.log
        assert stats["link"]["attitude_rate_hz"] < 50
    else:
        assert asked[0] == 200.0 and stats["imu_rate_accepted_hz"] == 200.0
    assert report["attitude_received"] > 0.8 * 4 * min(stats["link"]["attitude_rate_hz"], fit)
    assert report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0


def test_serial_device_pulled_out_and_plugged_back_in(tmp_path, modem):
    """The bridge waits, reopens the same path, asks for its streams again, and logs each step."""
    bridge = BridgeProcess(tmp_path, "--baud", "115200", connect=str(modem.device))
    vfc = _vfc(modem, tmp_path, 115200, "--synthetic", "wobble", "--duration-s", "9", "--speedup", "1")
    deadline = time.monotonic() + 40
    while not bridge.log.count("stream_accepted") and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(2.0)
    modem.unplug()
    time.sleep(1.5)
    modem.replug()
    report = _report(vfc, tmp_path)
    alive = bridge.alive
    assert bridge.stop() == 0 and alive
    log = bridge.log
    for step in ("serial_lost", "serial_reopened", "streams_requested_again"):
        assert step in log, log
    assert log.index("serial_lost") < log.index("serial_reopened") < log.index("streams_requested_again")
    assert len([r for r in report["requests"] if r[0] == "RAW_IMU"]) >= 2  # asked again after the reopen
    t = np.loadtxt(tmp_path / "att.csv", delimiter=",", skiprows=1, ndmin=2)[:, 0]
    assert np.diff(t).max() > 1.0  # the time it was unplugged
    assert t.max() > 9.0 - 1.5  # and attitude again after
    stats = bridge.stats()
    assert stats["link"]["reopened"] == 1 and stats["counts"].get("internal_errors", 0) == 0


def test_a_serial_device_missing_at_start_is_waited_for(tmp_path):
    """A service started before its USB autopilot enumerates: the bridge says it waits, and keeps running."""
    missing = tmp_path / "ttyNotYet"
    res = subprocess.run(gyrovert("bridge", "--connect", str(missing), "--duration-s", "1.5", "--status-interval-s",
                                  "0"), capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "serial_waiting" in res.stderr and str(missing) in res.stderr and "Traceback" not in res.stderr
