"""The input-unit options of replay, convert and tune, and what they say about a record in the wrong units.

A CSV file from elsewhere may hold deg/s, g, milliseconds or z-up axes. The options declare them, so the
file works unedited (``--time-unit``, ``--gyro-unit``, ``--accel-unit``, ``--frame``, ``--accel-sign``);
the record is then checked from its data (:mod:`gyrovert.estimator.input_check`) and each finding is reported with
the option that fixes it.

**Errors** (the command stops, exit 1, before any estimate) are findings after which the estimate would be
meaningless: a time step longer than ``max_gap_s`` (every sample a gap), an accelerometer norm more than
30 % from g (the gate would stay closed, the tilt would be scaled), a gyro that predicts the accelerometer's
turning at least twice as badly as another unit or axis sign does, an at-rest gyro above 0.1 rad/s with
no motion to confirm its unit, and +g on the accelerometer's z axis (at rest, or most of the time).
**Warnings** (printed, the command goes on): the last two when the unit, frame or sign was declared on the
command line (the gyro may really have a large bias, the sensor may really be upside down), and an at-rest
accelerometer norm 5-30 % from g (a scale error, or not at rest).

A flight log's format fixes its units, so the options apply to CSV input only; the check runs on every input,
and on a flight log its findings are warnings (with the way round: ``gyrovert convert`` it to CSV, declare there).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from gyrovert.estimator.input_check import (
    ACCEL_SIGNS,
    ACCEL_UNITS,
    FRAMES,
    GYRO_UNITS,
    TIME_UNITS,
    Finding,
    InputUnits,
    check_imu,
)

from ..logs.common import LogFormatError
from ..samples import ImuTable

__all__ = ["OPTIONS", "InputUnitsError", "add_unit_arguments", "units_from_args", "finding_text", "finding_json",
           "checked_table", "prepare_table", "report_findings", "error_message", "reference_time_factor"]

OPTIONS: dict[str, str] = {"time": "--time-unit", "gyro": "--gyro-unit", "accel": "--accel-unit", "frame": "--frame",
                           "accel_sign": "--accel-sign"}
"""InputUnits field -> its option, the same in every subcommand."""


class InputUnitsError(LogFormatError):
    """The record's data contradict its declared units (the message lists each error and its fix)."""


def add_unit_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("input units and axes (CSV input; a flight log's format fixes them)")
    g.add_argument("--time-unit", choices=tuple(TIME_UNITS), default=None,
                   help="unit of the t column (and of --reference's, when that overlaps the input only so) "
                        "(default s)")
    g.add_argument("--gyro-unit", choices=tuple(GYRO_UNITS), default=None, help="unit of gx,gy,gz (default rad/s)")
    g.add_argument("--accel-unit", choices=tuple(ACCEL_UNITS), default=None,
                   help="unit of ax,ay,az: m/s2, g (9.80665 m/s^2) or mg (default m/s2)")
    g.add_argument("--frame", choices=FRAMES, default=None,
                   help="body axes of both sensors: frd (x forward, y right, z down) or flu (x forward, y left, "
                        "z up: ROS, BROAD), turned into FRD as (x, -y, -z) (default frd)")
    g.add_argument("--accel-sign", choices=ACCEL_SIGNS, default=None,
                   help="what ax,ay,az report: specific-force (level at rest: -g on the down axis) or gravity "
                        "(the opposite sign) (default specific-force)")


def units_from_args(args: argparse.Namespace) -> tuple[InputUnits, frozenset[str]]:
    """The declared units (defaults where not given) and the set of fields given on the command line."""
    given = {f: getattr(args, opt[2:].replace("-", "_"), None) for f, opt in OPTIONS.items()}
    given = {f: v for f, v in given.items() if v is not None}
    return InputUnits(**given), frozenset(given)


def _fix_text(f: Finding, units: InputUnits) -> str:
    if not f.fixes:
        return f.advice
    alts = []
    for fix in f.fixes:
        alts.append(" ".join(f"{OPTIONS[k]} {v}" for k, v in fix.items()))
    text = "set " + ", or ".join(alts)
    return f"{text} ({f.advice})" if f.advice else text


def finding_text(f: Finding, units: InputUnits | None = None) -> str:
    """One line: what was found, then how to fix it."""
    fix = _fix_text(f, units or InputUnits())
    return f"{f.found}; {fix}" if fix else f.found


def finding_json(f: Finding, units: InputUnits | None = None) -> dict:
    return {"concept": f.concept, "severity": f.severity, "found": f.found,
            "fix": _fix_text(f, units or InputUnits()), "options": [
                {OPTIONS[k]: v for k, v in fix.items()} for fix in f.fixes]}


def checked_table(table: ImuTable, fmt: str, args: argparse.Namespace, source: object, *, gravity_m_s2: float,
                  max_gap_s: float) -> tuple[ImuTable, list[str], list[dict]]:
    """The subcommands' one call: ``table`` in SI / FRD as the options declare it, the warnings as lines and
    every finding as JSON. Raises InputUnitsError (a LogFormatError) naming each error and its fix."""
    units, declared = units_from_args(args)
    table, findings = prepare_table(table, fmt, units, declared, gravity_m_s2=gravity_m_s2, max_gap_s=max_gap_s)
    if fmt != "csv":  # the format fixes the units: say what the data show, and how to override, but go on
        how = (f"a {fmt} log's format fixes its units: if the data are right, `gyrovert convert` the log to CSV "
               "and declare its units there")
        findings = [replace(f, severity="warning", advice=f"{f.advice}; {how}" if f.advice else how)
                    for f in findings]
    if any(f.severity == "error" for f in findings):
        raise InputUnitsError(error_message(source, findings, units))
    return (table, [finding_text(f, units) for f in findings if f.severity != "error"],
            [finding_json(f, units) for f in findings])


def prepare_table(table: ImuTable, fmt: str, units: InputUnits, declared: frozenset[str], *,
                  gravity_m_s2: float, max_gap_s: float) -> tuple[ImuTable, list[Finding]]:
    """Check ``table`` as read (in the declared units) and return it in SI / FRD with the findings.

    Raises InputUnitsError when units are declared for a flight log (its format fixes them)."""
    if fmt != "csv" and declared:
        opts = ", ".join(OPTIONS[k] for k in sorted(declared))
        raise InputUnitsError(f"{opts} apply to CSV input only; a {fmt} log's units are fixed by its format")
    if len(table) == 0:
        return table, []
    findings = check_imu(table.t_s, table.gyro_rad_s, table.accel_m_s2, units, declared,
                         gravity_m_s2=gravity_m_s2, max_gap_s=max_gap_s)
    if units.is_contract:
        return table, findings
    t_s, gyro, accel = units.to_si(table.t_s, table.gyro_rad_s, table.accel_m_s2)
    return replace(table, t_s=t_s, gyro_rad_s=gyro, accel_m_s2=accel), findings


def report_findings(prog: str, source: object, findings: list[Finding], units: InputUnits,
                    stream=None) -> bool:
    """Print each finding to ``stream`` (stderr); True when one is an error (the caller exits 1)."""
    stream = stream if stream is not None else sys.stderr
    for f in findings:
        print(f"{prog}: {source}: {'error' if f.severity == 'error' else 'warning'}: {finding_text(f, units)}",
              file=stream)
    return any(f.severity == "error" for f in findings)


def error_message(source: object, findings: list[Finding], units: InputUnits) -> str:
    """The error findings as one message (for a LogFormatError / a row of a many-log run)."""
    return f"{source}: " + "; ".join(finding_text(f, units) for f in findings if f.severity == "error")


def reference_time_factor(t_input_s: np.ndarray, t_ref: np.ndarray, units: InputUnits) -> float:
    """The factor that turns a reference file's ``t`` into seconds: the declared time unit's when the reference
    then overlaps the input, else 1 (a reference kept in seconds beside an input in ms)."""
    factor = TIME_UNITS[units.time]
    if factor == 1.0 or len(t_input_s) == 0 or len(t_ref) == 0:
        return factor
    lo, hi = float(t_input_s[0]), float(t_input_s[-1])

    def overlap(k: float) -> float:
        return float(np.mean((t_ref * k >= lo) & (t_ref * k <= hi)))

    return factor if overlap(factor) >= overlap(1.0) else 1.0
