"""The installed ``gyrovert`` console script, run as a user runs it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

GYROVERT = shutil.which("gyrovert", path=str(Path(sys.executable).parent))


def run(*args, check: bool = True, timeout: float = 120) -> subprocess.CompletedProcess:
    """``gyrovert ARGS...``; with ``check``, a non-zero exit fails the test with its output."""
    assert GYROVERT, "the gyrovert console script is not installed in this environment"
    p = subprocess.run([GYROVERT, *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"gyrovert {args} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p
