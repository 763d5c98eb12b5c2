"""Shared fixtures for the report tests."""

from __future__ import annotations

from collections import OrderedDict

import pytest

from .fixtures import full_artifacts, write_run

#: what the stub draws: a valid, empty inline SVG
STUB_SVG = '<svg class="mpl" width="10pt" height="10pt" viewBox="0 0 10 10"></svg>\n'


@pytest.fixture(autouse=True)
def _serial_rendering(monkeypatch):
    """Figures drawn in the test process (the pool has its own tests): no pool start per
    report, and monkeypatched drawing applies."""
    monkeypatch.setenv("REPORT_WORKERS", "1")


@pytest.fixture
def stub_drawing(monkeypatch):
    """For tests about tables and structure: every figure is an empty SVG (its spec is
    still built), in a cache of its own so the real cache is not polluted."""
    from reports import plotting

    monkeypatch.setattr(plotting, "_CACHE", OrderedDict())
    monkeypatch.setattr(plotting, "_render_raw", lambda draw, data: (STUB_SVG, ()))


@pytest.fixture
def full():
    """All four artifacts (fresh copy per test)."""
    return full_artifacts()


@pytest.fixture
def run_dir(tmp_path, full):
    """A run folder holding the four artifacts."""
    return write_run(tmp_path / "run", full)
