"""Configuration files and declared options: the one TOML loader, and the documentation of a frozen
dataclass's fields (the docstring under each field), from which the command-line help, the config-file
keys and the README's parameter tables are all generated."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
import tomllib
from pathlib import Path

__all__ = ["load_toml", "field_docs"]


def load_toml(path: str | Path) -> dict:
    """The TOML document at ``path``; ValueError saying why when it cannot be read or parsed."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ValueError(f"cannot read config file {path}: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {path} is not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ValueError(f"config file {path} is not a text (TOML) file: {exc.reason}") from exc


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> the docstring written under it in the class body (whitespace folded), for every
    field of the dataclass ``cls``; a field without one maps to ``""``."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = next(node for node in tree.body if isinstance(node, ast.ClassDef)).body
    docs: dict[str, str] = {}
    for node, after in zip(body, [*body[1:], None], strict=True):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[node.target.id] = " ".join(after.value.value.split())
    return {f.name: docs.get(f.name, "") for f in dataclasses.fields(cls)}
