"""The identification section shows, per model, the estimator chosen and why (with the table of
candidates and their held-out figures), whether feedback was detected, and the delay with the
interval the data support; a models.json without those keys still renders.

References: the artifact values themselves (each row must show exactly what models.json holds,
escaped), and for the end-to-end case a simulated plant with a known dead time (the written
interval must contain it).
"""

from __future__ import annotations

import html
import re
import warnings

import numpy as np
import pytest
from scipy.signal import lfilter

from designer.artifacts import write_artifact
from identification.io import identify_recordings, models_document
from reports.html import build_report, render_report

from .fixtures import full_artifacts

EVIL = '<script>alert("pwned")</script>'
ESCAPED = html.escape(EVIL, quote=True)


def _choices(m: dict) -> dict:
    """``m`` with the keys the identification writes (shapes as in identification/estimators.py,
    identification/delay.py), user-visible strings carrying markup."""
    m["estimator"] = {
        "method": "oe", "requested": "auto", "reason": f"open-loop data; {EVIL} decides",
        "structure": {"na": 3, "nb": 3, "nk": 1}, "holdout": "the validation recordings",
        "candidates": [
            {"method": "ls", "na": 6, "nb": 6, "nk": 13, "simulation_percent": -17.03,
             "whiteness_ok": False, "cross_ok": False, "error": None},
            {"method": "oe", "na": 3, "nb": 3, "nk": 1, "simulation_percent": 87.94,
             "whiteness_ok": True, "cross_ok": True, "error": None},
            {"method": "subspace", "na": 3, "nb": 3, "nk": 1, "simulation_percent": "-inf",
             "whiteness_ok": False, "cross_ok": False, "error": f"diverges {EVIL}"},
        ],
        "structure_search": None}
    m["closed_loop"] = {
        "detected": True, "method": f"oe: {EVIL}",
        "evidence": {"test": "x", "max_abs_correlation": 0.1692, "at_lag": 3, "bound": 0.0471,
                     "lags_outside": 16, "reference_given": True}}
    m["delay_interval"] = {"nk": 1, "nk_low": 1, "nk_high": 9, "method": "leading-coefficient scan",
                           "rule": f"delays 1..9 {EVIL}", "loss_argmin": 8}
    m["arx"]["nk"] = 1
    return m


def _section(doc: str) -> str:
    body = doc[doc.index('<section id="identification">'):]
    return body[: body.index("</section>")]


def _rows(sec: str) -> list[list[str]]:
    """Every table row of the section as its cells' text (tags stripped, entities kept)."""
    out = []
    for tr in re.findall(r"<tr>(.*?)</tr>", sec, re.S):
        out.append([re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<t[dh]>(.*?)</t[dh]>", tr, re.S)])
    return out


def test_estimator_feedback_and_delay_rows_show_the_artifact_values_escaped(stub_drawing):
    art = full_artifacts()
    m = _choices(art["models"]["models"][0])
    sec = _section(build_report({"models": {"models": [m]}}))
    assert "<script" not in sec.lower()
    kv = {r[0]: r[1] for r in _rows(sec) if len(r) == 2}
    assert kv["estimator"] == "oe (requested: auto)"
    assert kv["why this estimator"] == f"open-loop data; {ESCAPED} decides"
    assert kv["feedback detected (closed loop)"].startswith("yes (")
    for shown in ("0.169 at lag 3", "99 % bound 0.0471", "16 lag(s) outside", "reference column given"):
        assert shown in kv["feedback detected (closed loop)"], shown
    assert kv["closed-loop handling"] == f"oe: {ESCAPED}"
    # dead time of nk samples: max(nk - 1, 0) dt
    assert kv["delay interval the data support"] == (
        f"nk = 1 … 9 (0 … {8 * m['dt']:.4g} s of dead time; leading-coefficient scan); used: nk = 1")
    assert kv["delay interval rule"] == f"delays 1..9 {ESCAPED}"
    cands = [r for r in _rows(sec) if len(r) == 9]
    assert cands[0] == ["chosen", "estimator", "na", "nb", "nk", "held-out simulation fit [%]",
                        "residuals white", "independent of the input", "error"]
    assert cands[1:] == [
        ["", "ls", "6", "6", "13", "-17.0", "FAIL", "FAIL", "—"],
        ["✓", "oe", "3", "3", "1", "87.9", "pass", "pass", "—"],
        ["", "subspace", "3", "3", "1", "—", "FAIL", "FAIL", f"diverges {ESCAPED}"],
    ]
    assert "Estimator candidates (held out: the validation recordings)" in sec


def test_models_json_without_the_choice_keys_still_renders(stub_drawing):
    art = full_artifacts()
    for m in art["models"]["models"]:
        for k in ("estimator", "closed_loop", "delay_interval"):
            m.pop(k, None)
    sec = _section(build_report({"models": art["models"]}))
    for absent in ("why this estimator", "feedback detected", "delay interval", "Estimator candidates"):
        assert absent not in sec, absent
    assert "dead time" in sec  # the delay the model uses is still shown
    # and with the keys present but null (closed_loop of an old file, no candidates)
    m = _choices(full_artifacts()["models"]["models"][0])
    m["closed_loop"] = None
    m["delay_interval"] = None
    m["estimator"]["candidates"] = []
    sec = _section(build_report({"models": {"models": [m]}}))
    assert "why this estimator" in sec
    assert "feedback detected" not in sec and "Estimator candidates" not in sec


#: Simulated dead time of the end-to-end case, samples (ARX nk = TRUE_NK, runtime timing).
TRUE_NK = 4


def test_identify_writes_the_rows_the_report_shows(tmp_path, stub_drawing):
    # reference: y = q^-4 0.2 / (1 - 0.8 q^-1) u + small white noise (a known dead time of three
    # samples); the written interval must contain nk = 4 and the report must show what was written
    rng = np.random.default_rng(3)
    n = 2000
    u = np.sign(rng.standard_normal(n // 5 + 1)).repeat(5)[:n]
    y = lfilter(np.r_[np.zeros(TRUE_NK), 0.2], [1.0, -0.8], u) + 0.01 * rng.standard_normal(n)
    rec = tmp_path / "plant.csv"
    rec.write_text("time,u,y\n" + "".join(f"{0.1 * k:.1f},{a:.17g},{b:.17g}\n"
                                           for k, (a, b) in enumerate(zip(u, y, strict=True))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = identify_recordings([rec], orders=(1, 1, TRUE_NK))
    doc = models_document(models)
    run = tmp_path / "run"
    run.mkdir()
    write_artifact(run / "models.json", doc, "models")  # schema-validated
    m = doc["models"][0]
    di = m["delay_interval"]
    assert di["nk_low"] <= TRUE_NK <= di["nk_high"]
    sec = _section(render_report(run).read_text(encoding="utf-8"))
    kv = {r[0]: r[1] for r in _rows(sec) if len(r) == 2}
    assert kv["estimator"] == f"{m['estimator']['method']} (requested: auto)"
    assert kv["why this estimator"] == html.escape(m["estimator"]["reason"], quote=True)
    assert kv["feedback detected (closed loop)"].startswith("no (")
    assert kv["delay interval the data support"].startswith(
        f"nk = {di['nk_low']} … {di['nk_high']} (")
    assert kv["delay interval the data support"].endswith(f"used: nk = {TRUE_NK}")


@pytest.mark.parametrize("value", [None, "n/a"])
def test_malformed_candidate_values_do_not_break_the_table(stub_drawing, value):
    m = _choices(full_artifacts()["models"]["models"][0])
    m["estimator"]["candidates"][1]["simulation_percent"] = value
    m["estimator"]["candidates"][1]["whiteness_ok"] = value
    sec = _section(build_report({"models": {"models": [m]}}))
    row = next(r for r in _rows(sec) if len(r) == 9 and r[1] == "oe")
    assert row[5] == "—" and row[6] == "n/a"
