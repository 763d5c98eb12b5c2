"""Tolerance: corrupted artifacts (wrong types, junk, huge numbers) still give a full report."""

from __future__ import annotations

import copy
import re
import warnings

import numpy as np
import pytest

from reports.html import SECTIONS, build_report

from .fixtures import full_artifacts, sweep_artifact

JUNK = (None, "x", -1, 0, [], {}, "inf", "-inf", "nan", [[1, 2], "a"], {"a": 1}, True, 1e308,
        -1e308, [None], "<script>")
N_CASES = 36
EDITS_PER_CASE = 8
#: geometry attributes that must always hold finite numbers (Chromium logs an error otherwise)
GEOMETRY = re.compile(r' (?:x|y|x1|x2|y1|y2|cx|cy|r|width|height|d|points|viewBox|transform)='
                      r'"([^"]*)"')


def _shrink(o):
    """Cut every long list to 40 items: same structure, faster rendering."""
    if isinstance(o, dict):
        return {k: _shrink(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_shrink(v) for v in o[:40]]
    return o


def _paths(o, pre=()):
    if isinstance(o, dict):
        for k, v in o.items():
            yield (*pre, k)
            yield from _paths(v, (*pre, k))
    elif isinstance(o, list):
        for i, v in enumerate(o[:3]):
            yield (*pre, i)
            yield from _paths(v, (*pre, i))


@pytest.fixture(scope="module")
def small():
    art = _shrink({**full_artifacts(), "sweep": sweep_artifact()})
    return art, list(_paths(art))


def _corrupt(base, paths, rng, edits):
    art = copy.deepcopy(base)
    for idx in rng.choice(len(paths), edits, replace=False):
        *head, last = paths[idx]
        node = art
        try:
            for k in head:
                node = node[k]
            node[last] = copy.deepcopy(JUNK[rng.integers(len(JUNK))])
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit replaced a parent
    return art


#: spec-level cases (figures stubbed): many more corruptions, cheaply
N_SPEC_CASES = 150
SPEC_EDITS = 14


def _walk_numbers(o):
    if isinstance(o, dict):
        for v in o.values():
            yield from _walk_numbers(v)
    elif isinstance(o, (list, tuple)):
        for v in o:
            yield from _walk_numbers(v)
    elif isinstance(o, np.ndarray) and o.dtype.kind in "fc":
        yield from o.ravel().tolist()
    elif isinstance(o, float):
        yield o


@pytest.mark.parametrize("case", range(N_SPEC_CASES))
def test_random_corruptions_give_clean_figure_specs(small, case, monkeypatch):
    from reports import plotting

    base, paths = small
    art = _corrupt(base, paths, np.random.default_rng(5000 + case), SPEC_EDITS)
    specs = []
    monkeypatch.setattr(plotting, "_CACHE", type(plotting._CACHE)())

    def record(draw, data):
        specs.append(data)
        return '<svg class="mpl" viewBox="0 0 1 1"></svg>\n', ()

    monkeypatch.setattr(plotting, "_render_raw", record)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        doc = build_report(art)
    for a, _ in SECTIONS:
        assert f'<section id="{a}">' in doc
    # every number handed to matplotlib is finite, NaN (a gap) or a plain limit: never
    # infinite, never beyond the 1e30 junk threshold
    for spec in specs:
        for v in _walk_numbers(spec):
            assert not (isinstance(v, float) and (np.isinf(v) or abs(v) > 1e30)), v
    assert re.search(r"[0-9]{25}", doc) is None
    assert "<script" not in doc


@pytest.mark.parametrize("case", range(N_CASES))
def test_random_corruptions_still_render_every_section(small, case):
    base, paths = small
    rng = np.random.default_rng(1000 + case)
    art = copy.deepcopy(base)
    for idx in rng.choice(len(paths), EDITS_PER_CASE, replace=False):
        *head, last = paths[idx]
        node = art
        try:
            for k in head:
                node = node[k]
            node[last] = copy.deepcopy(JUNK[rng.integers(len(JUNK))])
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit replaced a parent
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow / invalid arithmetic
        doc = build_report(art)
    for a, _ in SECTIONS:
        assert f'<section id="{a}">' in doc
    for value in GEOMETRY.findall(doc):
        assert "nan" not in value and "inf" not in value, value
    assert re.search(r"[0-9]{25}", doc) is None  # no 300-digit renderings of 1e308
    assert doc.count("<figure") == doc.count("<svg")
    assert "could not be drawn" not in doc
    assert "<script" not in doc
