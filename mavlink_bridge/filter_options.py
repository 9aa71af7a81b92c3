"""Command-line options for the filter parameters, derived from the ``FilterParams`` declaration."""

from __future__ import annotations

import argparse
import dataclasses

from estimator import FilterParams

# Short spellings the README and the issues use; every field also has its full --field-name flag.
ALIASES: dict[str, str] = {
    "tau_s": "--tau",
    "gyro_arw_rad_sqrt_s": "--arw",
    "accel_vrw_m_s_sqrt_s": "--vrw",
}


def add_filter_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("filter parameters (see README: Parameters)")
    docs = FilterParams.field_docs()
    for f in dataclasses.fields(FilterParams):
        flags = [f"--{f.name.replace('_', '-')}"]
        if f.name in ALIASES:
            flags.insert(0, ALIASES[f.name])
        kwargs: dict = {"dest": f"param_{f.name}", "default": None, "help": docs[f.name].replace("%", "%%")}
        if f.name == "initial_gyro_bias_rad_s":
            kwargs.update(nargs=3, type=float, metavar=("BX", "BY", "BZ"))
        else:
            kwargs.update(type=float, metavar="X")
        group.add_argument(*flags, **kwargs)


def params_from_args(args: argparse.Namespace) -> FilterParams:
    """A FilterParams from the parsed options; raises ValueError with the field's own message."""
    given = {f.name: getattr(args, f"param_{f.name}") for f in dataclasses.fields(FilterParams)}
    given = {k: (tuple(v) if isinstance(v, list) else v) for k, v in given.items() if v is not None}
    return FilterParams(**given)
