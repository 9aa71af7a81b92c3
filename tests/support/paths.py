"""Where the project and the real test data are; real data lives in ../shared/data (the project's
machines and CI only), and a test that needs it skips saying exactly what is missing."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = ROOT.parent / "shared" / "data"


def shared_data_file(relative: str) -> Path:
    """Path of a file in ../shared/data, or skip the test saying exactly what is missing."""
    path = SHARED_DATA / relative
    if not path.exists():
        pytest.skip(f"real test data not available: {path} is missing (../shared/data exists only on "
                    "the project's machines and in CI)")
    return path
