"""Tolerance: corrupted artifacts (wrong types, junk, huge numbers) still give a full report."""

from __future__ import annotations

import copy
import re
import warnings

import numpy as np
import pytest

from reports.html import SECTIONS, build_report

from .fixtures import full_artifacts

JUNK = (None, "x", -1, 0, [], {}, "inf", "-inf", "nan", [[1, 2], "a"], {"a": 1}, True, 1e308,
        -1e308, [None], "<script>")
N_CASES = 60
EDITS_PER_CASE = 8
#: geometry attributes that must always hold finite numbers (Chromium logs an error otherwise)
GEOMETRY = re.compile(r' (?:x|y|x1|x2|y1|y2|cx|cy|r|width|height|d|points|viewBox)="([^"]*)"')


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
    art = _shrink(full_artifacts())
    return art, list(_paths(art))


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
    assert "<script" not in doc
