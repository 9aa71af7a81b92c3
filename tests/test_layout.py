"""The layout's import rule, checked on every import statement (module level and inside functions):
``estimator`` imports nothing of the project, the I/O package ``mavlink_bridge`` imports ``estimator``
only, ``sim`` may import both, and nothing imports ``sim`` (the command line finds it through the
``gyrovert.commands`` entry-point group). So no import cycle can form between the packages."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.support.paths import ROOT

PACKAGES = ("estimator", "mavlink_bridge", "sim")
ALLOWED = {"estimator": set(), "mavlink_bridge": {"estimator"}, "sim": {"estimator", "mavlink_bridge"}}


def _imports(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, project package) for every import in the file, relative ones resolved."""
    module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    pkg_parts = module.split(".")[:-1] if path.name != "__init__.py" else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[: len(pkg_parts) - node.level + 1]
                names = [".".join([*base, node.module] if node.module else base)]
            else:
                names = [node.module or ""]
        else:
            continue
        for name in names:
            top = name.removeprefix("gyrovert.").split(".")[0]
            if top in PACKAGES and top != package:
                found.append((node.lineno, top))
    return found


def _sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_what_the_layout_allows(package):
    files = _sources(package)
    assert files, f"no sources found under {package}/"
    wrong = [f"{f.relative_to(ROOT)}:{line} imports {top}" for f in files for line, top in _imports(f, package)
             if top not in ALLOWED[package]]
    assert not wrong, "import rule broken:\n" + "\n".join(wrong)


def test_the_rule_sees_function_level_and_relative_imports(tmp_path, monkeypatch):
    """The checker itself: an import inside a function and a relative one climbing out are both found."""
    pkg = tmp_path / "mavlink_bridge" / "live"
    pkg.mkdir(parents=True)
    bad = pkg / "x.py"
    bad.write_text("def f():\n    from sim import bench\n\nfrom ..cli import y\n")
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    assert _imports(bad, "mavlink_bridge") == [(2, "sim")]
    assert _imports(bad, "sim") == [(4, "mavlink_bridge")]


def test_the_command_line_finds_every_subcommand_through_the_registry():
    from gyrovert.mavlink_bridge.cli import subcommands

    assert set(subcommands()) >= {"replay", "convert", "tune", "bridge", "vfc", "sim"}
    assert subcommands()["sim"] == "gyrovert.sim.cli.sim"
