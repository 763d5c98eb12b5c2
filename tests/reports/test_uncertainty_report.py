"""The uncertainty-bound figure beside the model-vs-data figure, and the certificate's sets
table (reports.figures.uncertainty_figure, reports.html). Reference: the artifact values
themselves (the figure draws exactly what models.json holds)."""

from __future__ import annotations

import re

import numpy as np
from numpy.testing import assert_allclose

from reports import figures as F
from reports.html import build_report


def _uncertainty(n=30):
    w = np.logspace(-1, 2, n)
    bound = np.where(w > 30.0, 1.5, 0.1 + 0.001 * w)
    return {"frequency_rad_s": w.tolist(), "relative_bound": bound.tolist(),
            "components": {"reduction": (0.01 * np.ones(n)).tolist(),
                           "covariance": (0.02 * np.ones(n)).tolist(),
                           "nonparametric": [None] * 5 + (0.08 * np.ones(n - 5)).tolist(),
                           "raw": bound.tolist()},
            "rule": "test rule <b>", "band_rad_s": [0.3, 30.0], "median_in_band": 0.11}


def _items(fig, gid):
    return [it for p in fig.spec["panels"] for it in p["items"] if it.get("gid") == gid]


def test_uncertainty_figure_draws_the_stored_bound_and_components():
    m = {"name": "light", "uncertainty": _uncertainty()}
    fig = F.uncertainty_figure(m, index=0)
    (line,) = _items(fig, "uncertainty-bound")
    assert_allclose(line["x"], m["uncertainty"]["frequency_rad_s"])
    assert_allclose(line["y"], m["uncertainty"]["relative_bound"])
    (nonpar,) = _items(fig, "uncertainty-nonparametric")
    assert len(nonpar["x"]) == 25  # the null (unused) points are left out
    assert fig.spec["panels"][0]["ylog"]
    assert any(it["type"] == "vspan" and it["lo"] == 0.3 for it in fig.spec["panels"][0]["items"])
    assert F.uncertainty_figure({"name": "x"}) is None
    assert F.uncertainty_figure({"uncertainty": {"frequency_rad_s": [1.0], "relative_bound": [0.1]}}) is None


def test_report_shows_the_bound_beside_the_model_and_the_certificate_sets(full, stub_drawing):
    full["models"]["models"][0]["uncertainty"] = _uncertainty()
    cert = full["gains"].setdefault("certificate", {}).setdefault("lmi", {}) or {}
    cert.update({"proved": False, "method": "not proved", "statement": "s",
                 "sets": [{"name": "hull", "plant_set": "hull of 3", "proved": True,
                           "method": "common_quadratic",
                           "worst": 0.95, "worst_at": "hull"},
                          {"name": "full_models", "plant_set": "3 full models", "proved": False,
                           "method": "eigenvalues", "worst": 1.2568, "worst_at": "heavy"}]})
    full["gains"]["certificate"]["lmi"] = cert
    doc = build_report(full)
    ids = re.findall(r'<figure id="([^"]+)">', doc)
    assert ids[ids.index("model-data-0") + 1] == "uncertainty-0"
    assert "test rule &lt;b&gt;" in doc  # the rule is escaped
    table = doc[doc.index('class="sets"'):]
    table = table[: table.index("</table>")]
    assert "full_models" in table and "NOT proved" in table and "1.257 (heavy)" in table
