"""Structured logging: one event per line, ``event key=value ...`` or one JSON object.

The bridge reports through named events (``autopilot_found``, ``stream_accepted``, ``reboot``,
``status`` ...) with fields, so a log can be grepped by people and parsed by programs alike.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time

__all__ = ["configure", "event"]


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    text = str(value)
    return json.dumps(text) if (" " in text or not text) else text


class _TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        fields = getattr(record, "fields", {})
        stamp = time.strftime("%H:%M:%S", time.localtime(record.created)) + f".{int(record.msecs):03d}"
        kv = " ".join(f"{k}={_fmt(v)}" for k, v in fields.items())
        return f"{stamp} {record.levelname.lower():<7} {record.getMessage()} {kv}".rstrip()


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        doc = {"t": round(record.created, 3), "level": record.levelname.lower(), "event": record.getMessage()}
        for k, v in getattr(record, "fields", {}).items():
            doc[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        return json.dumps(doc, default=str)


def configure(name: str, fmt: str = "text", level: str = "info") -> logging.Logger:
    """A logger writing to stderr in ``fmt`` ("text" or "json")."""
    if fmt not in ("text", "json"):
        raise ValueError(f"log format must be 'text' or 'json', got {fmt!r}")
    logger = logging.getLogger(name)
    logger.handlers.clear()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_JsonFormatter() if fmt == "json" else _TextFormatter())
    logger.addHandler(handler)
    logger.setLevel(level.upper())
    logger.propagate = False
    return logger


def event(logger: logging.Logger, level: int, name: str, **fields: object) -> None:
    if logger.isEnabledFor(level):
        logger.log(level, name, extra={"fields": fields})
