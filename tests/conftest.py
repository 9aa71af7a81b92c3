"""Shared test fixtures (the helpers themselves are in tests/support)."""

from __future__ import annotations

import pytest

from tests.support.paths import shared_data_file


@pytest.fixture
def shared_data():
    return shared_data_file
