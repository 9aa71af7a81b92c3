"""``gyrovert sim suite --small`` on real JSBSim: the table, JSON and JUnit agree; ``--baseline`` passes on
its own output and fails on a doctored one; the same seed gives the same numbers; the split is fixed."""

from __future__ import annotations

import io
import json
import math
import xml.etree.ElementTree as ET
from contextlib import redirect_stderr, redirect_stdout

import pytest

from gyrovert.mavlink_bridge.cli import main
from gyrovert.sim.bench.suite import SMALL_RUNS, Margins, compare, run_list
from gyrovert.sim.flight.airframes import AIRFRAMES


def _suite(*argv: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(["sim", "suite", "--small", "--jobs", "1", *argv])
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    d = tmp_path_factory.mktemp("suite")
    rc, out = _suite("-o", str(d))
    return d, rc, out


@pytest.fixture(scope="module")
def second(first, tmp_path_factory):
    """The same suite again, checked against the first one's JSON as its baseline."""
    d = tmp_path_factory.mktemp("suite2")
    rc, out = _suite("--json", str(d / "again.json"), "--junit", str(d / "again.xml"),
                     "--baseline", str(first[0] / "suite.json"))
    return d, rc, out


def _runs(path):
    return json.loads(path.read_text())["runs"]


def test_small_suite_writes_table_json_and_junit_that_agree(first):
    d, rc, out = first
    assert rc == 0, out
    runs = _runs(d / "suite.json")
    assert [r["id"] for r in runs] == [f"{a}/{m}/{k}" for a, m, k in SMALL_RUNS]
    root = ET.parse(d / "suite.junit.xml").getroot()
    suite = root.find("testsuite")
    cases = suite.findall("testcase")
    assert int(suite.get("tests")) == len(cases) == len(runs)
    assert suite.get("failures") == "0" and suite.get("errors") == "0"
    for r, case in zip(runs, cases, strict=True):
        assert r["error"] is None, r["error"]
        assert set(r["scores"]) == {"gyrovert_aided", "gyrovert", "vqf", "fusion"}
        props = {p.get("name"): p.get("value") for p in case.iter("property")}
        for est, s in r["scores"].items():
            assert float(props[f"{est}.tilt_rmse_deg"]) == s["tilt_rmse_deg"]
            assert math.isfinite(s["tilt_rmse_deg"]) and s["tilt_max_deg"] >= s["tilt_rmse_deg"] > 0.0
            # the printed table carries the same numbers, rounded
            line = next(line for line in out.splitlines() if line.startswith(r["id"]))
            assert f"{s['tilt_rmse_deg']:.2f}/{s['tilt_max_deg']:.1f}" in line
        assert case.get("classname").endswith(f"{r['split']}.{r['airframe']}")
        assert r["gnss_fixes"] > 0 and r["samples_missing"] >= 0
    assert "TUNE" in out and "CHECK" in out


def test_same_seed_same_numbers_and_baseline_passes_on_itself(first, second):
    d, rc, out = second
    assert rc == 0, out
    assert "0 regression(s)" in out
    a, b = _runs(first[0] / "suite.json"), _runs(d / "again.json")
    assert [r["scores"] for r in a] == [r["scores"] for r in b]
    assert [r["sensors"] for r in a] == [r["sensors"] for r in b]


def test_filter_options_reach_gyrovert_and_are_recorded(first, tmp_path):
    """``gyrovert sim suite --gnss-vel-sigma-m-s 2`` runs gyrovert with that parameter (it used to be parsed and
    ignored: every suite ran the defaults), says so, and records it; the references run as before."""
    rc, out = _suite("--gnss-vel-sigma-m-s", "2.0", "--json", str(tmp_path / "s.json"))
    assert rc == 0, out
    assert "gnss_vel_sigma_m_s=2.0" in out
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["filter_params"] == {"gnss_vel_sigma_m_s": 2.0}
    assert json.loads((first[0] / "suite.json").read_text())["filter_params"] == {}
    base, new = _runs(first[0] / "suite.json"), doc["runs"]
    assert any(b["scores"]["gyrovert_aided"] != n["scores"]["gyrovert_aided"] for b, n in zip(base, new, strict=True))
    assert [b["scores"]["vqf"] for b in base] == [n["scores"]["vqf"] for n in new]
    rc, _ = _suite("--gnss-vel-sigma-m-s", "-1")
    assert rc == 2


def test_a_one_hz_receiver_still_aligns_on_the_course(tmp_path):
    """The small suite's c172x turn with GNSS at 1 Hz: the course alignment's window used to break at every
    fix later than the 1-s aiding_timeout_s, that is at every other fix of a 1-Hz receiver, and the aligned
    start came late (measured 0.79 / 1.5 deg aided); its limit is now 2.5 fix intervals: 0.48 / 1.2."""
    rc, out = _suite("--set", "gnss_rate_hz=1", "--only", "c172x/turn60", "--json", str(tmp_path / "s.json"))
    assert rc == 0, out
    (run,) = _runs(tmp_path / "s.json")
    assert run["sensors"]["gnss_rate_hz"] == 1.0
    assert run["scores"]["gyrovert_aided"]["tilt_rmse_deg"] < 0.6


def test_baseline_fails_on_a_doctored_baseline(first, tmp_path):
    doc = json.loads((first[0] / "suite.json").read_text())
    victim = doc["runs"][1]
    victim["scores"]["gyrovert_aided"]["tilt_rmse_deg"] *= 0.5  # "it used to be twice as good"
    path = tmp_path / "doctored.json"
    path.write_text(json.dumps(doc))
    rc, out = _suite("--baseline", str(path), "--junit", str(tmp_path / "x.xml"))
    assert rc == 1
    assert f"REGRESSION {victim['id']}: gyrovert_aided tilt_rmse_deg" in out
    suite = ET.parse(tmp_path / "x.xml").getroot().find("testsuite")
    failed = [c for c in suite.findall("testcase") if c.find("failure") is not None]
    assert [f"{c.get('classname').rsplit('.', 1)[1]}/{c.get('name')}" for c in failed] == [victim["id"]]


def test_compare_margins_are_the_documented_ones():
    base = [{"id": "x", "scores": {"gyrovert_aided": {"tilt_rmse_deg": 1.0, "tilt_max_deg": 2.0}}}]

    def run(rmse, mx):
        return [{"id": "x", "scores": {"gyrovert_aided": {"tilt_rmse_deg": rmse, "tilt_max_deg": mx}}}]

    assert compare(run(1.149, 2.0), base)["x"] == []  # 1.0 * 1.1 + 0.05
    assert compare(run(1.151, 2.0), base)["x"]
    assert compare(run(1.0, 2.399), base)["x"] == []  # 2.0 * 1.1 + 0.2
    assert compare(run(1.0, 2.401), base)["x"]
    assert compare(run(float("nan"), 2.0), base)["x"]  # NaN is a regression, not a pass
    assert compare(run(1.2, 2.0), base, Margins(rel=0.0, abs_rmse_deg=0.25))["x"] == []
    nonfinite = run(1.0, 2.0)
    nonfinite[0]["scores"]["gyrovert_aided"]["nonfinite_samples"] = 3  # scores skip them: counted instead
    assert "non-finite" in compare(nonfinite, base)["x"][0]
    raised = [{"id": "x", "scores": {}, "estimator_errors": {"gyrovert_aided": "ValueError: boom"}}]
    assert compare(raised, base)["x"] == ["gyrovert_aided did not run (ValueError: boom)"]
    assert compare([{"id": "y", "scores": {}}], base) == {"_new": ["y"], "_missing": ["x"]}
    with pytest.raises(ValueError, match="margin rel"):
        Margins(rel=-1.0)


def test_unreadable_baseline_is_a_usage_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    rc, _ = _suite("--baseline", str(bad), "--only", "nothing-matches")
    assert rc == 2


def test_split_is_fixed_and_halves_partition_the_full_list():
    full = run_list("full")
    tune, check = run_list("full", "tune"), run_list("full", "check")
    assert {r.run_id for r in tune} | {r.run_id for r in check} == {r.run_id for r in full}
    assert not {r.run_id for r in tune} & {r.run_id for r in check}
    assert {r.airframe for r in tune if r.airframe != "F450"} == {"c172x", "f16", "c172p", "A4", "p51d"}
    assert {r.airframe for r in check if r.airframe != "F450"} == {"J3Cub", "c182", "t6texan2", "T38", "pc7", "pa28"}
    assert len({r.airframe for r in full}) >= 8 and len(AIRFRAMES) >= 8
    # a run's seed depends on its id and the master seed only
    assert {r.run_id: r.seed for r in tune}.items() <= {r.run_id: r.seed for r in full}.items()
    assert run_list("full", master_seed=2)[0].seed != full[0].seed
