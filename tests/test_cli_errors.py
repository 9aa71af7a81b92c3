"""Wrong input and impossible options: one clear line on stderr, the documented exit code, never a
traceback, and the check comes before the work (issue 12's list of former tracebacks).

Exit codes (mavlink_bridge/cli/common.py): 1 = the input cannot be used, 2 = the command line is wrong."""

from __future__ import annotations

import gzip

import pytest

from tests.support.cli import run
from tests.support.paths import ROOT

BROAD_IMU = ROOT / "flight_logs/broad/21_undisturbed_fast_combined.imu.csv.gz"
PX4 = ROOT / "flight_logs/px4/sample.ulg"
UNWRITABLE = "/proc/gyrovert-cannot-write-here/out"  # /proc refuses new folders, even to root


def _fails_cleanly(p, code: int, *words: str) -> None:
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)


@pytest.mark.parametrize("argv,what", [
    (["replay", PX4, "-o", UNWRITABLE + ".csv"], "-o"),
    (["replay", PX4, "--report", UNWRITABLE], "--report"),
    (["convert", PX4, "-o", UNWRITABLE + ".csv"], "-o"),
    (["convert", PX4, "-o", "/dev/null", "--reference-out", UNWRITABLE + ".csv"], "--reference-out"),
    (["tune", PX4, "--write-config", UNWRITABLE + ".toml"], "--write-config"),
    (["tune", PX4, "--plot", UNWRITABLE + ".png"], "--plot"),
    (["sim", "turn30", "-o", UNWRITABLE], "-o"),
    (["vfc", "--run-bridge", "--report-json", UNWRITABLE + ".json"], "--report-json"),
])
def test_an_unwritable_output_is_refused_before_the_work(argv, what):
    p = run(*argv, check=False, timeout=60)
    _fails_cleanly(p, 2, what, "cannot")
    assert "flown" not in p.stderr  # the simulator did not fly the flight first


def test_a_truncated_gz_is_read_as_far_as_it_is_intact(tmp_path):
    data = BROAD_IMU.read_bytes()
    cut = tmp_path / "cut.csv.gz"
    cut.write_bytes(data[: len(data) // 2])
    p = run("replay", cut, "--json", check=False)
    assert p.returncode == 0 and "Traceback" not in p.stderr
    import json

    s = json.loads(p.stdout)
    full_rows = len(gzip.open(BROAD_IMU, "rt").read().splitlines()) - 1
    assert 0.3 * full_rows < s["samples"] < 0.7 * full_rows
    assert s["skipped"] == {"file truncated or corrupt after this line": 1}


def test_a_binary_file_as_reference_is_a_message(tmp_path):
    junk = tmp_path / "ref.csv"
    junk.write_bytes(bytes(range(256)) * 8)
    _fails_cleanly(run("replay", BROAD_IMU, "--reference", junk, check=False), 1, "not a text CSV file")


def test_a_reference_that_does_not_overlap_in_time_is_an_error(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text("t,qw,qx,qy,qz\n1000000,1,0,0,0\n1000001,1,0,0,0\n")
    _fails_cleanly(run("replay", BROAD_IMU, "--reference", ref, check=False), 1, "no reference row overlaps")


def test_a_missing_input_file_is_a_command_line_error(tmp_path):
    _fails_cleanly(run("replay", tmp_path / "nosuch.bin", check=False), 2, "no such file")
    _fails_cleanly(run("tune", tmp_path / "nosuch.csv", check=False), 2, "no such file")


@pytest.mark.parametrize("argv,words", [
    (["vfc", "--mavlink", "foo"], ["'foo'", "udpin:HOST:PORT"]),
    (["vfc", "--mavlink", "udpout:127.0.0.1:9", "--speedup", "0"], ["--speedup", "> 0"]),
    (["vfc", "--mavlink", "udpout:127.0.0.1:9", "--speedup", "-2"], ["--speedup", "> 0"]),
    (["vfc", "--mavlink", "udpout:127.0.0.1:9", "--loss", "1.5"], ["--loss", "probability"]),
    (["sim", "turn30", "--mavlink", "bar"], ["'bar'", "udpin:HOST:PORT"]),
    (["sim", "turn30", "-o", "x", "--speedup", "0"], ["--speedup", "> 0"]),
])
def test_impossible_options_are_refused_with_the_reason(argv, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _fails_cleanly(run(*argv, check=False, timeout=60), 2, *words)


@pytest.mark.parametrize("text,words", [
    ("[filtr]\ntau_s = 1.0\n", ["[filtr]", "[filter]"]),
    ("tau_s = 1.0\n", ["tau_s", "[filter]"]),
    ("[filter]\ntau = 1.0\n", ["unknown [filter] key(s) tau"]),
])
def test_a_config_with_keys_outside_filter_is_refused_by_replay(text, words, tmp_path):
    cfg = tmp_path / "gyrovert.toml"
    cfg.write_text(text)
    _fails_cleanly(run("replay", BROAD_IMU, "--config", cfg, check=False), 2, *words)


def test_vfc_with_no_bridge_says_what_did_not_come_back(tmp_path):
    from gyrovert.mavlink_bridge.live.connection import free_udp_port

    port = free_udp_port()
    p = run("vfc", "--mavlink", f"udpout:127.0.0.1:{port}", "--synthetic", "wobble", "--duration-s", "2",
            "--speedup", "4", "--quiet", check=False, timeout=90)
    _fails_cleanly(p, 1, "no ATTITUDE_QUATERNION came back",
                   f"no gyrovert bridge is listening at udpout:127.0.0.1:{port}", "signing")


def test_bridge_stats_file_in_a_missing_folder_is_refused_at_start(tmp_path):
    p = run("bridge", "--connect", "udpin:127.0.0.1:0", "--stats-file", UNWRITABLE + ".json", "--duration-s", "1",
            check=False, timeout=60)
    _fails_cleanly(p, 2, "--stats-file")
