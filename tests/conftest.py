"""Shared test fixtures. Real data lives in ../shared/data (our machines and CI only)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/synth.py


def shared_data_file(relative: str) -> Path:
    """Path of a file in ../shared/data, or skip the test saying exactly what is missing."""
    path = SHARED_DATA / relative
    if not path.exists():
        pytest.skip(f"real test data not available: {path} is missing (../shared/data exists only on "
                    "the project's machines and in CI)")
    return path


@pytest.fixture
def shared_data():
    return shared_data_file
