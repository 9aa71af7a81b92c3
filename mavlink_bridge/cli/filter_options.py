"""Command-line options for the filter parameters, derived from the ``FilterParams`` declaration."""

from __future__ import annotations

import argparse
import dataclasses
import re
from pathlib import Path

from gyrovert.estimator import FilterParams

from ..files.config import field_docs, load_toml

# Short spellings the README and the issues use; every field also has its full --field-name flag.
ALIASES: dict[str, str] = {
    "tau_s": "--tau",
    "gyro_arw_rad_sqrt_s": "--arw",
    "accel_vrw_m_s_sqrt_s": "--vrw",
}


# The unit suffixes of the field names (the project's naming rule), longest first, as they read in a metavar.
_UNITS = (("_hz", "HZ"), ("_deg", "DEG"), ("_rad_sqrt_s", "RAD/SQRT(S)"), ("_m_s_sqrt_s", "M/S/SQRT(S)"),
          ("_rad_s", "RAD/S"), ("_m_s2", "M/S^2"), ("_m_s", "M/S"), ("_rad", "RAD"), ("_s", "S"))


def _unit_metavar(name: str) -> str:
    """The option's value placeholder from its field name's unit: ``tau_min_s`` -> ``S``."""
    return next((m for suffix, m in _UNITS if name.endswith(suffix)), "X")


def _plain(doc: str) -> str:
    """A field's docstring as help text: without the reStructuredText markup (``x``, :mod:`x`)."""
    doc = re.sub(r":(?:mod|func|class|meth):`~?([^`]+)`", r"\1", doc)
    return doc.replace("``", "")


def add_filter_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("filter parameters (see README: Parameters)")
    group.add_argument("--config", type=Path, metavar="FILE",
                       help="TOML file with a [filter] table of parameters (the field names below, "
                            "e.g. tau_s = 1.5); options given on the command line override it")
    docs = field_docs(FilterParams)
    for f in dataclasses.fields(FilterParams):
        flags = [f"--{f.name.replace('_', '-')}"]
        if f.name in ALIASES:
            flags.insert(0, ALIASES[f.name])
        kwargs: dict = {"dest": f"param_{f.name}", "default": None, "help": _plain(docs[f.name]).replace("%", "%%")}
        if f.type in ("bool", bool):
            kwargs.update(action=argparse.BooleanOptionalAction)
        elif f.name == "initial_gyro_bias_rad_s":
            kwargs.update(nargs=3, type=float, metavar=("BX", "BY", "BZ"))
        else:
            kwargs.update(type=float, metavar=_unit_metavar(f.name))
        group.add_argument(*flags, **kwargs)


def load_filter_config(path: Path, other_keys: frozenset[str] = frozenset()) -> dict:
    """The ``[filter]`` table of a TOML config file, checked against the FilterParams fields. Any other
    top-level key or table is refused (a misspelt ``[filtr]`` must not be ignored silently), except
    ``other_keys``: the command's own options (the bridge takes its options at the top level)."""
    doc = load_toml(path)
    stray = sorted(k for k in doc if k != "filter" and k.replace("-", "_") not in other_keys)
    if stray:
        where = " or one of the command's options" if other_keys else ""
        named = ", ".join(f"[{k}]" if isinstance(doc[k], dict) else k for k in stray)
        raise ValueError(f"config file {path}: unknown key(s) or table(s) {named}; "
                         f"the filter parameters go in a [filter] table{where}")
    table = doc.get("filter", {})
    if not isinstance(table, dict):
        raise ValueError(f"config file {path}: [filter] must be a table")
    known = {f.name for f in dataclasses.fields(FilterParams)}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ValueError(f"config file {path}: unknown [filter] key(s) {', '.join(unknown)}; "
                         f"expected some of {', '.join(sorted(known))}")
    return dict(table)


def params_from_args(args: argparse.Namespace, other_config_keys: frozenset[str] = frozenset()) -> FilterParams:
    """A FilterParams from ``--config`` and the options; raises ValueError with the field's own message.
    ``other_config_keys``: top-level config keys the command itself reads (see :func:`load_filter_config`)."""
    given = load_filter_config(args.config, other_config_keys) if getattr(args, "config", None) else {}
    for f in dataclasses.fields(FilterParams):
        value = getattr(args, f"param_{f.name}")
        if value is not None:
            given[f.name] = value
    given = {k: (tuple(v) if isinstance(v, list) else v) for k, v in given.items()}
    return FilterParams(**given)


def parameters_markdown() -> str:
    """The README's parameter table, generated from the FilterParams declaration (tests keep them equal)."""
    docs = field_docs(FilterParams)
    defaults = FilterParams()
    lines = ["| parameter (`--flag`, config key) | default | meaning |", "|---|---|---|"]
    for f in dataclasses.fields(FilterParams):
        flag = ALIASES.get(f.name, f"--{f.name.replace('_', '-')}")
        value = getattr(defaults, f.name)
        shown = "None" if value is None else (f"{value:.6g}" if isinstance(value, float) else str(value))
        lines.append(f"| `{flag}`, `{f.name}` | {shown} | {docs[f.name].replace('|', '/')} |")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m gyrovert.mavlink_bridge.cli.filter_options  -> the README table
    print(parameters_markdown())
