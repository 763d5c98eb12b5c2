"""A failing design never crashes (issue 15.8): whatever stage fails, the artifacts are written
and marked, the failure line names the stage, and the exit code is 1 (not 3).

Reference: the CLI contract of DESIGN.md ("Exit 0 success, 1 design failed (infeasible,
certification failed; artifacts written and marked) ... 3 internal error (a bug)"). The known
crash (a closed-loop level tank whose observer LMI is infeasible in both domains: exit 3,
``zip() argument 2 is shorter than argument 1`` in ``ObserverResult.to_dict``, nothing written)
is reproduced by constructing the failing objects directly: an infeasible observer result has
labels for every vertex and no poles.
"""

import json
import shutil

import numpy as np
import pytest

import designer.lmi.synthesis
from designer import rundir
from designer.cli import EXIT_DESIGN_FAILED, main
from designer.lmi.regions import Region
from designer.lmi.results import ObserverResult, SynthesisResult
from tests.conftest import PLATFORM_DATA

LABELS = ("tank_low", "tank_mid", "tank_high")


def _infeasible_observer(labels=LABELS, dt=0.1, status="infeasible"):
    return ObserverResult(status=status, region=Region(), certification=None,
                          solver={"name": "CLARABEL", "status": status, "solve_time_s": 0.0},
                          dt=dt, labels=tuple(labels))


@pytest.mark.parametrize("status", ["infeasible", "solver_error"])
def test_an_observer_without_a_gain_writes_one_row_per_vertex(status):
    doc = _infeasible_observer(status=status).to_dict()  # raised ValueError from zip(strict=True)
    assert doc["status"] == status and doc["L"] is None
    assert [v["label"] for v in doc["vertices"]] == list(LABELS)
    assert all(v["poles"] == [] and v["in_region"] is False for v in doc["vertices"])
    json.dumps(doc, allow_nan=False)


def test_an_infeasible_synthesis_has_no_bounds_and_no_vertex_rows():
    res = SynthesisResult(status="infeasible", region=Region(), certification=None,
                          solver={"name": "CLARABEL", "status": "infeasible"}, dt=0.1, labels=LABELS)
    doc = res.to_dict()
    assert doc["status"] == "infeasible" and doc["K"] is None and doc["vertices"] == []
    assert doc["bounds"]["synthesis"] == {"hinf": None, "h2": None}
    json.dumps(doc, allow_nan=False)


BASE = """
[[recordings]]
path = "symmetric.csv"
[[recordings]]
path = "no_payload.csv"
[identification]
na = 3
nb = 2
nk = 0
[validation]
interior_points = 2
[lmi]
domain = "{domain}"
"""


@pytest.mark.slow
@pytest.mark.parametrize("domain", ["continuous", "auto"])
def test_observer_infeasible_in_every_domain_is_marked_and_exits_by_the_recommendation(
        tmp_path, capsys, monkeypatch, domain):
    calls = []

    def infeasible(poly, **kw):
        calls.append(poly.dt)
        return _infeasible_observer(poly.labels, poly.dt)

    monkeypatch.setattr(designer.lmi.synthesis, "synthesize_observer", infeasible)
    for f in PLATFORM_DATA.glob("*.csv"):
        shutil.copy(f, tmp_path / f.name)
    cfg = tmp_path / "c.toml"
    cfg.write_text(BASE.format(domain=domain))
    out = tmp_path / "out"
    code = main(["design", str(cfg), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    # the exit rule (issue 17): 0 when the recommended controller (the simplest that passes: the
    # PID baseline or the RFL may, on these recordings) passes, 1 when none does; the LMI's
    # failure is named on one line either way
    recommended = json.loads((out / "validation.json").read_text())["comparison"]["recommended"]
    assert code == (0 if recommended else EXIT_DESIGN_FAILED), err
    assert len(calls) == (2 if domain == "auto" else 1)  # both domains tried under auto
    fail = [ln for ln in err.splitlines() if "design failed" in ln or "LMI design does not hold" in ln]
    assert len(fail) == 1 and "observer" in fail[0] and "infeasible" in fail[0], err
    for name in ("models.json", "gains.json", "validation.json", "synthesis.json", "report.html"):
        assert (out / name).is_file(), name
    rundir.verify_run_folder(out)
    g = json.loads((out / "gains.json").read_text())
    assert g["lmi"]["status"] != "certified" and g["lmi"]["stages"]["observer"] == "infeasible"
    assert g["lmi"]["controller"] is None
    assert g["verdict"]["lmi"]["pass"] is False
    s = json.loads((out / "synthesis.json").read_text())
    assert [v["poles"] for v in s["observer"]["vertices"]] == [[], []]
    v = json.loads((out / "validation.json").read_text())
    assert "lmi" not in v["robustness"] and np.isfinite(len(v["verdict"]))


def test_a_failed_verdict_without_failed_checks_still_gives_one_failure_line():
    from designer.pipeline import _failure_line

    line = _failure_line({"status": "certified"}, {"lmi": {"pass": False, "failed": [], "worst": None}},
                         None, None, None)
    assert line is not None and "LMI controller fails its verdict" in line
    ok = {"lmi": {"pass": True, "failed": []}}
    assert _failure_line({"status": "certified"}, ok, None, None, None) is None
