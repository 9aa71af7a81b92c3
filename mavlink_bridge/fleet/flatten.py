"""A replay summary (the nested dict of ``summary.json``) as flat table columns.

Every figure gets a column: nested dicts join their keys with ``_`` (``difference_inclination_rms_deg``),
3-vectors become ``_x``, ``_y``, ``_z`` columns, lists of names stay lists, and count tables whose keys
depend on the log (records read, skipped by reason, the log's other estimates) are kept as JSON text.
The whole summary is also kept as it is (``summary_json``), so nothing is lost to the flattening.
"""

from __future__ import annotations

import json

# Keys whose sub-keys vary from log to log: one JSON text column each, not a column per key.
_AS_JSON = ("read", "skipped", "reference_vs_alternatives")
# Keys already in the row under their own name (path, format) or not a figure of the flight.
_LEFT_OUT = ("log",)

_VEHICLES = (("copter", "copter"), ("heli", "helicopter"), ("plane", "plane"), ("rover", "rover"),
             ("sub", "submarine"), ("blimp", "blimp"), ("tracker", "antenna tracker"))


def vehicle_type(autopilot: str, fmt: str) -> str:
    """The vehicle as the autopilot's name says it (``ArduCopter V4.0.3`` -> copter); PX4 logs and IMU
    CSV files do not name it: ``unknown``, ``none (IMU file)``."""
    name = (autopilot or "").lower()
    for key, vehicle in _VEHICLES:
        if key in name:
            return vehicle
    return "none (IMU file)" if fmt == "csv" else "unknown"


def _is_vector(value) -> bool:
    """A 3-vector of figures (bias, vibration per axis), not a list of instance numbers or names."""
    return (isinstance(value, list) and len(value) == 3 and any(isinstance(v, float) for v in value)
            and all(v is None or isinstance(v, float) for v in value))


def flatten_summary(summary: dict, prefix: str = "") -> dict:
    """The summary's figures as ``{column: scalar or list}``."""
    out: dict = {}
    for key, value in summary.items():
        if not prefix and key in _LEFT_OUT:
            continue
        name = f"{prefix}{key}"
        if not prefix and key in _AS_JSON:
            out[f"{name}_json"] = json.dumps(value, sort_keys=True) if value is not None else None
        elif isinstance(value, dict):
            out.update(flatten_summary(value, prefix=f"{name}_"))
        elif _is_vector(value):
            out.update({f"{name}_{axis}": v for axis, v in zip("xyz", value, strict=True)})
        else:
            out[name] = value
    return out
