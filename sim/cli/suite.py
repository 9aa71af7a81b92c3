"""The ``gyrovert sim suite`` front end: run the suite, print the table, write JSON and JUnit XML, check a baseline.

Exit status: 0; 1 when ``--baseline`` finds a regression (or ``--fail-on-target`` a run that misses issue
13's target, or a run fails to fly); 2 on bad options or an unreadable baseline.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

__all__ = ["add_suite_arguments", "run_suite", "format_table", "junit_xml"]

LABELS = {"gyrovert_aided": "aided", "gyrovert": "unaided", "vqf": "VQF", "fusion": "Fusion"}


def add_suite_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("suite (gyrovert sim suite [options]; -o DIR, --seed and --rate-hz apply too)")
    g.add_argument("--split", choices=("tune", "check", "all"), default="all",
                   help="run the TUNE half, the CHECK half or all (the fixed assignment: sim/bench/suite.py)")
    g.add_argument("--small", action="store_true", help="three short runs at 100 Hz (the test suite's form)")
    g.add_argument("--seeds", type=int, default=2, metavar="N", help="seeds per airframe and manoeuvre (default 2)")
    g.add_argument("--only", metavar="TEXT", help="only runs whose id (airframe/manoeuvre/k) contains TEXT")
    g.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: up to 2)")
    g.add_argument("--json", type=Path, metavar="FILE", help="write the results here (default DIR/suite.json)")
    g.add_argument("--junit", type=Path, metavar="FILE", help="write JUnit XML here (default DIR/suite.junit.xml)")
    g.add_argument("--baseline", type=Path, metavar="FILE",
                   help="a previous --json: exit 1 when any run regresses beyond the margins")
    g.add_argument("--margin-rel", type=float, default=0.10, metavar="F",
                   help="relative margin of --baseline (default 0.10)")
    g.add_argument("--margin-rmse", type=float, default=0.05, metavar="DEG",
                   help="absolute tilt-RMSE margin of --baseline (default 0.05 deg)")
    g.add_argument("--margin-max", type=float, default=0.2, metavar="DEG",
                   help="absolute tilt-max margin of --baseline (default 0.2 deg)")
    g.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="what-if: override a drawn sensor condition in every run, e.g. gnss_latency_s=0, "
                        "imu_gaps= (none), gnss_dropouts=10:2 (sim/sensors/suite_sensors.py SensorSpec); repeatable")
    g.add_argument("--fail-on-target", action="store_true",
                   help="also exit 1 when gyrovert aided misses issue 13's target (RMSE < 0.5, max < 1.5 deg)")


def _cell(s: dict | None) -> str:
    if s is None or not math.isfinite(s["tilt_rmse_deg"]):
        return "n/a"
    return f"{s['tilt_rmse_deg']:.2f}/{s['tilt_max_deg']:.1f}"


def format_table(results: list[dict], regressions: dict[str, list[str]] | None = None) -> str:
    from gyrovert.sim.bench.suite import ESTIMATORS, TARGET_MAX_DEG, TARGET_RMSE_DEG, meets_target, summarise

    head = (f"{'run':<22}{'half':<6}{'IMU':<10}{'GNSS':>9}{'n [g]':>10}{'floor':>6}"
            + "".join(f"{LABELS[e]:>12}" for e in ESTIMATORS) + f"{'target':>8}{'wall':>6}")
    lines = ["tilt error RMSE/max [deg] against JSBSim's truth, after a 5-s warm-up; floor: the tilt of the "
             "accelerometer's level reading with its drawn bias and misalignment (no estimator removes it in level "
             f"flight); target: aided RMSE < {TARGET_RMSE_DEG} and max < {TARGET_MAX_DEG}", head,
             "-" * len(head)]
    for r in results:
        if r.get("error"):
            lines.append(f"{r['id']:<22}{r['split']:<6}FAILED: {r['error']}")
            continue
        sens = r["sensors"]
        gnss = f"{sens['gnss_rate_hz']:.0f}Hz/{1000 * sens['gnss_latency_s']:.0f}ms"
        met = meets_target(r)
        mark = "n/a" if met is None else ("ok" if met else "miss")
        if regressions and regressions.get(r["id"]):
            mark += " REG"
        floor = r.get("accel_floor_deg", r["accel_bias_floor_deg"])  # a baseline from before the key: the bias's
        lines.append(f"{r['id']:<22}{r['split']:<6}{r['imu']:<10}{gnss:>9}"
                     f"{r['load_factor_min']:>5.1f}..{r['load_factor_max']:<3.1f}{floor:>6.2f}"
                     + "".join(f"{_cell(r['scores'].get(e)):>12}" for e in ESTIMATORS)
                     + f"{mark:>8}{r['wall_s']:>6.1f}")
    summary = summarise(results)
    lines.append("")
    for part in ("tune", "check", "all"):
        row = summary.get(part)
        if not row:
            continue
        cells = "  ".join(f"{LABELS[e]} {row[e]['mean_rmse_deg']:.2f}/{row[e]['worst_max_deg']:.1f}"
                          for e in ESTIMATORS if e in row)
        ratio = f"; unaided/VQF {row['unaided_over_vqf']:.2f}" if "unaided_over_vqf" in row else ""
        lines.append(f"{part.upper():<6}{row['runs']:>3} runs, mean RMSE/worst max: {cells}; "
                     f"aided target met {row['aided_target_met']}/{row['runs']}{ratio}")
    if summary["failed"]:
        lines.append(f"failed to fly: {', '.join(summary['failed'])}")
    return "\n".join(lines)


def junit_xml(results: list[dict], regressions: dict[str, list[str]] | None, fail_on_target: bool,
              total_s: float) -> bytes:
    """One testcase per run: an error when it could not fly, a failure when it regressed (or missed the
    target with ``fail_on_target``); every score is a property."""
    from gyrovert.sim.bench.suite import TARGET_MAX_DEG, TARGET_RMSE_DEG, meets_target

    suite = ET.Element("testsuite", name="gyrovert sim suite", tests=str(len(results)), time=f"{total_s:.3f}")
    failures = errors = 0
    for r in results:
        case = ET.SubElement(suite, "testcase", classname=f"gyrovert.sim.bench.suite.{r['split']}.{r['airframe']}",
                             name=f"{r['manoeuvre']}/{r['k']}", time=f"{r.get('wall_s', 0.0):.3f}")
        props = ET.SubElement(case, "properties")
        for key in ("seed", "imu"):
            ET.SubElement(props, "property", name=key, value=str(r[key]))
        for est, s in r["scores"].items():
            for key in ("tilt_rmse_deg", "tilt_max_deg"):
                ET.SubElement(props, "property", name=f"{est}.{key}", value=repr(s[key]))
        if r.get("error"):
            errors += 1
            ET.SubElement(case, "error", message=r["error"])
            continue
        reasons = list((regressions or {}).get(r["id"], []))
        if fail_on_target and meets_target(r) is False:
            s = r["scores"]["gyrovert_aided"]
            reasons.append(f"gyrovert_aided misses the target: RMSE {s['tilt_rmse_deg']:.3f} "
                           f"(< {TARGET_RMSE_DEG}), max {s['tilt_max_deg']:.3f} (< {TARGET_MAX_DEG})")
        if reasons:
            failures += 1
            ET.SubElement(case, "failure", message=reasons[0]).text = "\n".join(reasons)
    suite.set("failures", str(failures))
    suite.set("errors", str(errors))
    root = ET.Element("testsuites")
    root.append(suite)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def _load_baseline(path: Path) -> list[dict]:
    data = json.loads(path.read_text())
    runs = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(runs, list) or not all(isinstance(r, dict) and "id" in r and "scores" in r for r in runs):
        raise ValueError("expected the JSON that `gyrovert sim suite --json` writes (an object with 'runs')")
    return runs


def _changed_params(params) -> dict:
    """The fields of ``params`` that differ from the defaults (what ``--config`` and the filter options set)."""
    import dataclasses

    from gyrovert.estimator import FilterParams

    default = FilterParams()
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
            if getattr(params, f.name) != getattr(default, f.name)}


def run_suite(args: argparse.Namespace) -> int:
    from functools import partial

    from gyrovert.mavlink_bridge.cli.filter_options import params_from_args
    from gyrovert.sim.bench.suite import (
        Margins,
        compare,
        meets_target,
        parse_sensor_overrides,
        run_list,
        run_one,
        summarise,
    )

    try:
        params = params_from_args(args)
        specs = run_list("small" if args.small else "full", args.split, args.seed, args.rate_hz, args.seeds)
        margins = Margins(args.margin_rel, args.margin_rmse, args.margin_max)
        jobs = args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1)
        if jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {jobs}")
        baseline = _load_baseline(args.baseline) if args.baseline else None
        sensor_overrides = parse_sensor_overrides(args.set)
    except (ValueError, OSError) as exc:  # json.JSONDecodeError is a ValueError
        print(f"gyrovert sim suite: {exc}", file=sys.stderr)
        return 2
    if args.only:
        specs = [s for s in specs if args.only in s.run_id]
    t0 = time.perf_counter()
    changed = _changed_params(params)
    if changed:
        print(f"gyrovert's parameters (aided and unaided): {', '.join(f'{k}={v}' for k, v in changed.items())}")
    one = partial(run_one, sensor_overrides=sensor_overrides, params=params)
    if jobs == 1 or len(specs) <= 1:
        results = [one(s) for s in specs]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(one, specs))
    total = time.perf_counter() - t0

    regressions = compare(results, baseline, margins) if baseline is not None else None
    print(format_table(results, regressions))
    print(f"{len(results)} runs in {total:.1f} s wall ({jobs} worker{'s' if jobs > 1 else ''})")
    for r in results:
        for name, why in r["unavailable"].items():
            print(f"{r['id']}: {name} unavailable ({why})")
            break
    json_path = args.json or (args.output / "suite.json" if args.output else None)
    junit_path = args.junit or (args.output / "suite.junit.xml" if args.output else None)
    doc = {"suite": "gyrovert sim suite", "size": "small" if args.small else "full", "split": args.split,
           "sensor_overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in sensor_overrides.items()},
           "filter_params": changed, "master_seed": args.seed, "margins": margins.__dict__, "wall_s": total,
           "runs": results, "summary": summarise(results)}
    for path, data in ((json_path, (json.dumps(doc, indent=1, allow_nan=True) + "\n").encode()),
                       (junit_path, junit_xml(results, regressions, args.fail_on_target, total))):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            print(f"wrote {path}")

    status = 0
    if regressions is not None:
        bad = {k: v for k, v in regressions.items() if not k.startswith("_") and v}
        for run_id, reasons in bad.items():
            print(f"REGRESSION {run_id}: {'; '.join(reasons)}")
        if regressions["_new"]:
            print(f"not in the baseline (not compared): {', '.join(regressions['_new'])}")
        if regressions["_missing"]:
            print(f"in the baseline but not run: {', '.join(regressions['_missing'])}")
        print(f"baseline {args.baseline}: {len(bad)} regression(s) beyond rel {margins.rel:g}, "
              f"RMSE +{margins.abs_rmse_deg:g} deg, max +{margins.abs_max_deg:g} deg")
        status = 1 if bad else 0
    if args.fail_on_target and any(meets_target(r) is False for r in results):
        status = 1
    if any(r.get("error") for r in results) and (args.fail_on_target or baseline is not None):
        status = 1
    return status
