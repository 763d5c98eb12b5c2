"""Shared fixtures for the report tests."""

from __future__ import annotations

import pytest

from .fixtures import full_artifacts, write_run


@pytest.fixture
def full():
    """All four artifacts (fresh copy per test)."""
    return full_artifacts()


@pytest.fixture
def run_dir(tmp_path, full):
    """A run folder holding the four artifacts."""
    return write_run(tmp_path / "run", full)
