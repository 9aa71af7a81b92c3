"""`gyrovert fleet` on a real Dask cluster: a scheduler and two workers started here with the ``dask``
command line on 127.0.0.1, the shipped logs, copies of them (cut short, so other logs; and one exact
copy), and two corrupt files."""

from __future__ import annotations

import json
import random
import shutil
import subprocess
import time

import pyarrow.parquet as pq
import pytest

from tests.support.cli import GYROVERT, run
from tests.support.dask_cluster import DaskCluster
from tests.support.paths import ROOT

LOGS = ROOT / "flight_logs"
SHIPPED = ("ardupilot/arducopter_hexa_gentle.bin", "ardupilot/arduplane_1s.BIN", "px4/sample.ulg",
           "tlog/apm_copter_40min.tlog")
RUN_DEPENDENT = ("worker", "elapsed_s")  # which worker did a log and how long it took: not the log's figures


@pytest.fixture(scope="module")
def fleet_logs(tmp_path_factory):
    """The shipped logs, copies cut short (other logs), an exact copy, and two corrupt files."""
    root = tmp_path_factory.mktemp("fleet") / "logs"
    for rel in SHIPPED:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(LOGS / rel, root / rel)
    copies = root / "copies"
    copies.mkdir()
    for rel, name, fraction in (("ardupilot/arducopter_hexa_gentle.bin", "hexa_first60pct.bin", 0.6),
                                ("tlog/apm_copter_40min.tlog", "copter_first30pct.tlog", 0.3),
                                ("px4/sample.ulg", "px4_first70pct.ulg", 0.7)):
        data = (LOGS / rel).read_bytes()
        (copies / name).write_bytes(data[: int(len(data) * fraction)])
    shutil.copy2(LOGS / "ardupilot/arduplane_1s.BIN", copies / "plane_same_bytes.BIN")
    corrupt = root / "corrupt"
    corrupt.mkdir()
    (corrupt / "junk.ulg").write_bytes(b"ULog\x01\x12\x35" + bytes(100))
    (corrupt / "noise.bin").write_bytes(random.Random(15).randbytes(20000))
    (root / "notes.txt").write_text("not a log: folders are searched for .bin, .tlog and .ulg only\n")
    return root


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = DaskCluster(tmp_path_factory.mktemp("dask"), n_workers=2)
    yield c
    c.close()


@pytest.fixture(scope="module")
def local_table(fleet_logs, tmp_path_factory):
    """The reference: the same logs on a local cluster of one worker."""
    out = tmp_path_factory.mktemp("local") / "local.parquet"
    run("fleet", fleet_logs, "-o", out, "--workers", "1")
    return out


def rows_of(path, drop=RUN_DEPENDENT):
    return [{k: v for k, v in r.items() if k not in drop} for r in pq.read_table(path).to_pylist()]


def by_name(rows):
    return {r["path"].split("/logs/", 1)[1]: r for r in rows}


def test_killing_a_worker_mid_log_still_gives_the_full_table(fleet_logs, cluster, local_table, tmp_path):
    """First on the cluster, so its workers are fresh (a first log takes seconds: imports, the compiled
    kernel loading): the one seen holding a log is killed, nanny and all; Dask gives its log to the other
    worker. A new worker then takes its place for the tests after this one."""
    out = tmp_path / "killed.parquet"
    fleet = subprocess.Popen([GYROVERT, "fleet", str(fleet_logs), "-o", str(out), "--scheduler", cluster.address],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        victim = None
        with cluster.client() as c:
            deadline = time.monotonic() + 60
            while victim is None and time.monotonic() < deadline and fleet.poll() is None:
                names = {addr: w["name"] for addr, w in c.scheduler_info()["workers"].items()}
                busy = [names[a] for a, keys in c.processing().items() if keys and a in names]
                victim = busy[0] if busy else None
                time.sleep(0.02)
            assert victim is not None, "no worker was seen holding a log"
            cluster.kill(victim)
            stdout, stderr = fleet.communicate(timeout=120)
            assert [w["name"] for w in c.scheduler_info()["workers"].values()] == [({"w0", "w1"} - {victim}).pop()]
    finally:
        if fleet.poll() is None:
            fleet.kill()
            fleet.communicate()
        cluster.start_worker("w2")
        cluster.wait_for_workers(2, 60)
    assert fleet.returncode == 0, stderr
    assert "0 failed on the cluster" in stdout
    assert rows_of(out) == rows_of(local_table)


def test_the_cluster_table_equals_the_one_worker_local_one(fleet_logs, cluster, local_table, tmp_path):
    out = tmp_path / "cluster.parquet"
    p = run("fleet", fleet_logs, "-o", out, "--scheduler", cluster.address)
    assert "Traceback" not in p.stderr
    assert rows_of(out) == rows_of(local_table)
    rows = by_name(rows_of(out))
    assert set(rows) == {*SHIPPED, "copies/hexa_first60pct.bin", "copies/copter_first30pct.tlog",
                         "copies/px4_first70pct.ulg", "copies/plane_same_bytes.BIN", "corrupt/junk.ulg",
                         "corrupt/noise.bin"}
    workers = {r["worker"] for r in pq.read_table(out).to_pylist()}
    assert workers <= {"w0", "w1", "w2"} and None not in workers
    overview = (tmp_path / "cluster_overview.md").read_text()
    assert "## The 10 flights that stand out most" in overview and "corrupt/noise.bin" in overview
    assert f"`gyrovert replay {rows['tlog/apm_copter_40min.tlog']['path']} --report fleet_reports/" in overview
    assert (tmp_path / "cluster_overview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    hexa = rows["ardupilot/arducopter_hexa_gentle.bin"]
    assert hexa["status"] == "ok" and hexa["format"] == "dataflash" and hexa["vehicle_type"] == "copter"
    assert hexa["samples"] == 2055 and len(hexa["content_hash"]) == 64
    assert rows["copies/hexa_first60pct.bin"]["samples"] < 2055  # a copy cut short is another log
    # an exact copy is one row of figures: the other path says whose bytes it holds
    copy, original = rows["copies/plane_same_bytes.BIN"], rows["ardupilot/arduplane_1s.BIN"]
    assert {copy["status"], original["status"]} == {"copy", "ok"}
    assert copy["content_hash"] == original["content_hash"]
    kept = copy if copy["status"] == "ok" else original
    assert (copy if kept is original else original)["copy_of"] == kept["path"]
    # corrupt logs: one error row each, with the reason
    for name in ("corrupt/junk.ulg", "corrupt/noise.bin"):
        assert rows[name]["status"] == "error" and rows[name]["error"] and rows[name]["content_hash"]
        assert rows[name]["samples"] is None
    assert "no DataFlash FMT record found" in rows["corrupt/noise.bin"]["error"]


def test_a_row_has_the_numbers_of_replay(fleet_logs, local_table):
    rows = by_name(rows_of(local_table))
    for name in ("tlog/apm_copter_40min.tlog",):
        row = rows[name]
        direct = json.loads(run("replay", row["path"], "--json").stdout)
        assert json.loads(row["summary_json"]) == direct
        assert row["difference_inclination_rms_deg"] == direct["difference"]["inclination_rms_deg"]
        assert row["gated_fraction"] == direct["gated_fraction"]
        assert row["vibration_rms_m_s2_z"] == direct["vibration_rms_m_s2"][2]


def test_a_rerun_skips_everything_and_a_new_log_is_the_only_work(fleet_logs, cluster, local_table, tmp_path):
    out = tmp_path / "again.parquet"
    shutil.copy2(local_table, out)
    before = pq.read_table(out).to_pylist()
    p = run("fleet", fleet_logs, "-o", out, "--scheduler", cluster.address)
    assert "10 already in" in p.stderr and "0 to do" in p.stderr and "0 logs replayed" in p.stdout
    assert pq.read_table(out).to_pylist() == before  # not a figure, worker or time changed
    extra = tmp_path / "extra"
    extra.mkdir()
    data = (LOGS / "ardupilot/arducopter_hexa_gentle.bin").read_bytes()
    (extra / "hexa_first40pct.bin").write_bytes(data[: int(len(data) * 0.4)])
    p = run("fleet", fleet_logs, extra, "-o", out, "--scheduler", cluster.address)
    assert "10 already in" in p.stderr and "1 to do" in p.stderr and "1 logs replayed" in p.stdout
    after = pq.read_table(out).to_pylist()
    assert len(after) == len(before) + 1
    assert [r for r in after if "extra" not in r["path"]] == before


def test_other_replay_settings_are_refused_on_an_existing_table(fleet_logs, local_table, tmp_path):
    out = tmp_path / "t.parquet"
    shutil.copy2(local_table, out)
    p = run("fleet", fleet_logs, "-o", out, "--tau", "3", check=False)
    assert p.returncode == 2 and "other replay settings (differing: tau_s)" in p.stderr
    assert "Traceback" not in p.stderr
