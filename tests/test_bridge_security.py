"""Signing and the source filter, with real processes on 127.0.0.1; the signing key file format."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time

import pytest

from gyrovert.mavlink_bridge.live.signing import SigningPolicy, key_from_text, load_key_file
from tests.support.bridge_harness import ENV, ROOT, BridgeProcess, run_vfc

PASSPHRASE = "correct horse battery staple"


def test_key_file_hex_is_the_key_and_other_text_is_a_passphrase(tmp_path):
    hex_key = "00112233445566778899aabbccddeeff" * 2
    assert key_from_text(hex_key + "\n") == bytes.fromhex(hex_key)
    assert key_from_text(PASSPHRASE) == hashlib.sha256(PASSPHRASE.encode()).digest()
    assert key_from_text(hex_key[:-1]) == hashlib.sha256(hex_key[:-1].encode()).digest()  # 63 chars: passphrase
    with pytest.raises(ValueError, match="empty"):
        key_from_text("  \n")
    with pytest.raises(ValueError, match="cannot read"):
        load_key_file(tmp_path / "missing")
    with pytest.raises(ValueError, match="needs a key"):
        SigningPolicy(key=None, require=True)


def _keyfile(tmp_path, text, name="key.txt"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_signed_link_works_both_ways(tmp_path):
    key = _keyfile(tmp_path, PASSPHRASE)
    bridge = BridgeProcess(tmp_path, "--signing-key-file", key, "--require-signing")
    # the flight controller also requires signing: it only scores what the bridge signed
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "4", "--speedup", "4",
                     "--signing-key-file", key, "--require-signing")
    assert bridge.stop() == 0
    s = bridge.stats()["signing"]
    assert s["good_signature"] > 100 and s["rejected"] == 0
    assert report["attitude_received"] > 100 and report["counts"].get("rx_bad_data", 0) == 0
    assert report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0


@pytest.mark.parametrize("case", ["unsigned", "wrong_key"])
def test_required_signing_drops_and_counts_unsigned_and_bad_signatures(tmp_path, case):
    bridge = BridgeProcess(tmp_path, "--signing-key-file", _keyfile(tmp_path, PASSPHRASE), "--require-signing")
    extra = [] if case == "unsigned" else ["--signing-key-file", _keyfile(tmp_path, "not the key", "other.txt")]
    report = run_vfc(bridge.port, tmp_path, "--synthetic", "wobble", "--duration-s", "3", "--speedup", "3", *extra)
    assert bridge.stop() == 0
    stats = bridge.stats()
    assert report["attitude_received"] == 0
    assert stats["autopilot"] is None and stats["counts"].get("imu_used", 0) == 0
    s = stats["signing"]
    assert s["rejected"] > 20  # everything the autopilot sends at its 1 Hz defaults (no request got through)
    if case == "unsigned":
        assert s["unsigned_rejected"] == s["rejected"] and s["bad_signature"] == 0
    else:
        assert s["bad_signature"] == s["rejected"]


SPOOFER = r"""
import json, socket, sys, time
from gyrovert.mavlink_bridge.live.mav import mavlink, new_parser, pack
port, seconds = int(sys.argv[1]), float(sys.argv[2])
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("127.0.0.1", 0)); sock.setblocking(False)
ids = [(1, 1), (42, 1)]   # the autopilot's own ids from another address, and another system
mavs = [new_parser(s, c) for s, c in ids]
received = sent = 0
t_end = time.monotonic() + seconds
k = 0
while time.monotonic() < t_end:
    for mav in mavs:
        if k % 200 == 0:
            sock.sendto(pack(mav, mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)), ("127.0.0.1", port))
        # rolled 90 degrees and spinning: anything of this reaching the estimator shows in the score
        t_us = int((7.0 + k * 0.005) * 1e6) + 3
        sock.sendto(pack(mav, mavlink.MAVLink_raw_imu_message(t_us, 0, -1000, 0, 3000, 0, 0, 0, 0, 0, 0, 0)),
                    ("127.0.0.1", port))
        sent += 1
    k += 1
    try:
        while True:
            received += len(sock.recv(65535))
    except BlockingIOError:
        pass
    time.sleep(0.005)
print(json.dumps({"sent": sent, "received_bytes": received}))
"""


def _locked_on(bridge) -> list | None:
    """The [sysid, compid] the bridge follows, once its stats file says so."""
    try:
        return bridge.stats().get("autopilot")
    except (OSError, ValueError):
        return None


def test_spoofed_imu_from_other_sources_is_ignored_and_counted(tmp_path):
    bridge = BridgeProcess(tmp_path)
    vfc = subprocess.Popen(
        [sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "vfc", "--mavlink", f"udpout:127.0.0.1:{bridge.port}",
         "--synthetic", "wobble", "--duration-s", "6", "--speedup", "1.5", "--quiet",
         "--report-json", str(tmp_path / "r.json")], env=ENV, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30.0  # the real autopilot's heartbeat comes first: wait until the bridge has it
    while _locked_on(bridge) != [1, 1] and time.monotonic() < deadline:
        time.sleep(0.2)
    spoof = subprocess.run([sys.executable, "-c", SPOOFER, str(bridge.port), "2.5"], capture_output=True, text=True,
                           env=ENV, cwd=ROOT, timeout=30, check=True)
    vfc.wait(60)
    assert bridge.stop() == 0
    report = json.loads((tmp_path / "r.json").read_text())
    spoofer = json.loads(spoof.stdout)
    stats = bridge.stats()
    assert spoofer["sent"] > 500
    assert stats["counts"]["foreign_imu"] >= spoofer["sent"] * 0.9
    assert stats["autopilot"] == [1, 1]
    assert spoofer["received_bytes"] == 0, "the bridge answered the spoofer"
    assert report["gyrovert_mavlink"]["inclination_max_deg"] < 3.0  # the 90 deg roll never got in
