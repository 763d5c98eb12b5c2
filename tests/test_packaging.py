"""The stated dependency bounds are the tested ones.

``pyproject.toml`` gives every dependency a lower bound; ``.ci/min-versions.txt`` pins exactly
those releases for the CI run with the oldest allowed versions (``.ci/run``, step 2). The two
files must name the same packages at the same versions, or the "oldest tested" claim is false.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_REQ = re.compile(r"^\s*([A-Za-z0-9_.-]+)\s*>=\s*([^,;\s]+)\s*$")


def _lower_bounds() -> dict[str, str]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(meta["dependencies"]) + list(meta["optional-dependencies"]["test"])
    out = {}
    for r in reqs:
        m = _REQ.match(r)
        assert m, f"pyproject.toml: {r!r} should be 'name>=version' (a tested lower bound, no cap)"
        out[m.group(1).lower()] = m.group(2)
    return out


def _pins() -> dict[str, str]:
    out = {}
    for line in (ROOT / ".ci" / "min-versions.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, ver = line.partition("==")
            out[name.strip().lower()] = ver.strip()
    return out


def test_lower_bounds_are_the_pinned_minimum_versions():
    assert _lower_bounds() == _pins()


def test_ci_runs_fresh_environments_with_both_version_sets():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python -m venv" in ci and "--upgrade" in ci
    assert "-c .ci/min-versions.txt" in ci
