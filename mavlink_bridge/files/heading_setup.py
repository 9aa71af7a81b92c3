"""Command-line options of the magnetometer heading (``--mag``, ``--declination-deg``, ``--mag-calibration``,
``--mag-tau-s``), turned into :class:`gyrovert.estimator.heading.HeadingParams` for one log or link.

Declination: ``--declination-deg`` when given; else, when the log has a GNSS position, the World Magnetic
Model there (``pygeomag``, optional: ``pip install 'gyrovert[mag]'``); else 0 (magnetic heading), said so.
Calibration: ArduPilot's logged magnetometer (``MAG``, ``RAW_IMU``/``SCALED_IMU`` x/y/zmag) and PX4's
``vehicle_magnetometer`` are already corrected by the autopilot, so none is applied by default;
``--mag-calibration FILE`` (an ArduPilot ``.param`` file, ``NAME VALUE`` or ``NAME,VALUE`` per line) or
``--mag-calibration log`` (the log's own ``COMPASS_*`` parameters) apply ``COMPASS_OFS/DIA/ODI`` to a raw one.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

__all__ = ["add_mag_arguments", "heading_params_for", "read_param_file", "wmm_declination_deg"]

MAG_MODES = ("auto", "on", "off")
WMM_EPOCH_YEAR = 2027.5
"""Date used for the World Magnetic Model when the log's date is unknown: the middle of WMM2025's five-year
validity (the declination changes by about 0.1 deg a year)."""


def add_mag_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("heading from the magnetometer")
    g.add_argument("--mag", choices=MAG_MODES, default="auto",
                   help="use the magnetometer for heading: auto (when the input has one, default), on (require "
                        "it), off (yaw from the gyro and GNSS velocity only)")
    g.add_argument("--declination-deg", type=float, default=None,
                   help="magnetic declination, deg east; default: World Magnetic Model at the log's GNSS "
                        "position (needs pygeomag), else 0 (magnetic heading)")
    g.add_argument("--mag-calibration", default=None, metavar="FILE|log",
                   help="apply hard/soft-iron calibration COMPASS_OFS*/DIA*/ODI* from an ArduPilot parameter "
                        "file, or from the log's own parameters ('log'); for raw magnetometer data only")
    g.add_argument("--mag-tau-s", type=float, default=None,
                   help="time constant of the magnetometer heading correction, s (default 25)")


def read_param_file(path: str | Path) -> dict[str, float]:
    """An ArduPilot parameter file (``NAME VALUE``, ``NAME,VALUE`` or ``NAME\\tVALUE``; ``#`` comments)."""
    params: dict[str, float] = {}
    for line in Path(path).read_text(encoding="utf-8", errors="replace").splitlines():
        parts = re.split(r"[\s,]+", line.split("#", 1)[0].strip())
        if len(parts) >= 2:
            try:
                params[parts[0]] = float(parts[1])
            except ValueError:
                continue
    return params


def wmm_declination_deg(lat_deg: float, lon_deg: float, alt_m: float, year: float = WMM_EPOCH_YEAR) -> float:
    """Declination (deg, east positive) from the World Magnetic Model; raises ImportError without pygeomag."""
    from pygeomag import GeoMag

    return float(GeoMag().calculate(glat=lat_deg, glon=lon_deg, alt=alt_m / 1000.0, time=year,
                                    allow_date_outside_lifespan=True).d)


def heading_params_for(args: argparse.Namespace, has_mag: bool, log_params: dict[str, float] | None = None,
                       position_deg: tuple[float, float, float] | None = None):
    """(HeadingParams or None when the magnetometer is not used, notes). Raises ValueError with a message for
    ``--mag on`` without a magnetometer, a bad calibration file or bad values."""
    from gyrovert.estimator.heading import HeadingParams, MagCalibration

    mode = getattr(args, "mag", "auto") or "auto"
    notes: list[str] = []
    if mode == "off" or (mode == "auto" and not has_mag):
        if not has_mag:
            notes.append("no magnetometer in the input: yaw is the gyro's (it drifts), aligned and corrected by "
                         "GNSS velocity when the log has it")
        return None, notes
    if not has_mag:
        raise ValueError("--mag on, but the input has no magnetometer data (RAW_IMU/SCALED_IMU/HIGHRES_IMU x/y/zmag, "
                         "DataFlash MAG, ULog vehicle_magnetometer/sensor_mag, CSV mx,my,mz)")
    kw: dict = {}
    if getattr(args, "mag_tau_s", None) is not None:
        kw["heading_tau_s"] = args.mag_tau_s
    cal_arg = getattr(args, "mag_calibration", None)
    if cal_arg:
        try:
            source = dict(log_params or {}) if cal_arg == "log" else read_param_file(cal_arg)
        except OSError as exc:
            raise ValueError(f"--mag-calibration {cal_arg}: cannot read it: {exc}") from exc
        if not any(k.startswith("COMPASS_OFS") for k in source):
            raise ValueError(f"--mag-calibration {cal_arg}: no COMPASS_OFS_X/Y/Z parameter in it")
        kw["calibration"] = MagCalibration.from_ardupilot(source)
        notes.append(f"magnetometer calibration COMPASS_OFS/DIA/ODI from {cal_arg}")
    decl = getattr(args, "declination_deg", None)
    if decl is not None:
        notes.append(f"declination {decl:.2f} deg (--declination-deg)")
    elif position_deg is not None and all(math.isfinite(v) for v in position_deg):
        try:
            decl = wmm_declination_deg(*position_deg)
            notes.append(f"declination {decl:.2f} deg from the World Magnetic Model at {position_deg[0]:.4f}, "
                         f"{position_deg[1]:.4f} (date {WMM_EPOCH_YEAR})")
        except ImportError:
            notes.append("declination 0 (magnetic heading): install pygeomag (pip install 'gyrovert[mag]') for "
                         "the World Magnetic Model at the log's position, or give --declination-deg")
    else:
        notes.append("declination 0 (magnetic heading): no GNSS position; give --declination-deg for true heading")
    if decl is not None:
        kw["declination_rad"] = math.radians(decl)
    return HeadingParams(**kw), notes
