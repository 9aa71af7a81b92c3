"""JSON out: strict JSON (no NaN: null instead) with plain Python numbers, for every summary the project
writes (replay, tune, sim, vfc, the bridge's stats file)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

__all__ = ["json_ready", "dumps", "write_json"]


def json_ready(value: object) -> object:
    """``value`` with NaN and infinities as None, numpy scalars and arrays as Python numbers and lists,
    dataclasses as dicts, recursively: what strict JSON can hold."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return json_ready(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value: object, indent: int | None = None) -> str:
    """Strict JSON text of :func:`json_ready` ``(value)``; anything else JSON cannot hold (an enum, a
    custom object) is written as its ``str``."""
    return json.dumps(json_ready(value), indent=indent, allow_nan=False, default=str)


def write_json(path: str | Path, value: object, indent: int | None = 2) -> Path:
    """Write :func:`dumps` ``(value)`` and a newline to ``path``; returns the path."""
    path = Path(path)
    path.write_text(dumps(value, indent) + "\n")
    return path
