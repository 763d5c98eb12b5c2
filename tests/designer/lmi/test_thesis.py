"""The thesis polytope (Table C.1 → Tustin → common basis) with the thesis region is certified;
the appendix C vertices as printed (three different bases) are warned about and infeasible.

References: thesis Table C.1 / appendix C / section 5.6 (α = 10, r = 200, ζ = 0.707); the
closed-loop checks recompute eigenvalues and norms with numpy/python-control independently.
"""

import warnings

import control
import numpy as np
import pytest

from designer.lmi.polytope import Polytope
from designer.lmi.regions import thesis_region
from designer.lmi.synthesis import load_plant_spec, synthesize, synthesize_polytope
from identification.errors import DesignerWarning

from .refs import PLANTS, thesis_models

#: Two solves of one problem in two bases (balanced vs canonical scaled) agree to this.
BASIS_RTOL = 1e-4


@pytest.fixture(scope="module")
def thesis_result():
    poly = Polytope.from_models(thesis_models(), labels=["none", "sym", "asym"])
    return poly, synthesize_polytope(poly, region=thesis_region())


def test_thesis_polytope_certified_in_thesis_region(thesis_result):
    poly, res = thesis_result
    assert res.status == "certified", res.certification.failed()
    assert res.solver["status"] == "optimal"
    assert {c.name for c in res.certification.checks} >= {
        "poles_in_region", "random_poles_in_region", "hinf_bound", "h2_bound", "lmi_certificate"}
    for v, rep in zip(poly.vertices, res.vertices, strict=True):
        p = np.linalg.eigvals(v.A + v.B2 @ res.K)  # independent recomputation
        assert np.all(p.real < -10)
        assert np.all(np.abs(p) < 200)
        assert np.all(-p.real / np.abs(p) > 0.707)
        cl = control.ss(v.A + v.B2 @ res.K, v.B1, v.C1 + v.D12 @ res.K, v.D11)
        # python-control's H∞ norm of the closed loop is below the certified bound
        assert control.system_norm(cl, p="inf", method="scipy") <= res.bounds["hinf"] * (1 + 1e-6)
        np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(rep.poles), rtol=1e-8)
    assert res.certification.random_count == 200 and res.certification.random_all_in_region


def test_bundled_thesis_plant_file_gives_the_same_design(thesis_result):
    # the file holds the canonical basis and the thesis region explicitly; the library
    # realizes the same models in its balanced basis: the same design, the gain compared in
    # the canonical basis
    _, res = thesis_result
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignerWarning)
        spec = load_plant_spec(PLANTS / "thesis_polytope.json")
        res2 = synthesize(spec)
    assert spec["region"]["alpha"] == 10.0 and res2.region == thesis_region()
    assert res2.status == "certified" and res2.solver["status"] == "optimal"
    np.testing.assert_allclose(res2.K, res.K_canonical, rtol=BASIS_RTOL)
    np.testing.assert_allclose(res2.bounds["h2"], res.bounds["h2"], rtol=BASIS_RTOL)


def test_plant_file_without_region_is_stability_only(tmp_path):
    import json

    spec = json.loads((PLANTS / "thesis_polytope.json").read_text())
    del spec["region"]
    res = synthesize(spec)
    assert res.status == "certified" and res.region.stability_only
    poles = np.concatenate([v.poles for v in res.vertices])
    assert np.all(poles.real < 0) and not np.all(poles.real < -10)  # the thesis region is not imposed


def test_raw_appendix_c_vertices_warned_and_diagnosed():
    spec = load_plant_spec(PLANTS / "thesis_appendix_c_raw.json")
    with pytest.warns(DesignerWarning, match="different state bases"):
        res = synthesize(spec)
    assert res.status == "infeasible" and res.K is None
    d = res.diagnostics
    # as printed, even the half-plane Re s < -10 alone is infeasible ...
    fam = {f["family"]: f["feasible_alone"] for f in d["families"]}
    assert fam["region:half_plane"] is False
    # ... while every vertex alone is feasible: the common basis is what is missing
    assert all(fam[f"vertex:{lab}"] for lab in ("no payload", "symmetric payload", "asymmetric payload"))
    assert d["largest_feasible_alpha_alone"] < 10
    assert d["basis_mismatch"] and any("common basis" in s for s in d["suggestions"])
    # the suggestion for alpha is re-solved and feasible, and names the key
    assert any(s.startswith("set region.alpha = ") and "re-solved" in s for s in d["suggestions"])
    assert any("different state bases" in w for w in res.warnings)


def test_raw_vertices_same_transfer_functions_as_table_c1():
    # the printed matrices realize (up to 4-digit rounding) the Table C.1 models: only the
    # state bases differ, so in the canonical basis the same specification is feasible
    spec = load_plant_spec(PLANTS / "thesis_appendix_c_raw.json")
    for v, mdl in zip(spec["vertices"], thesis_models(), strict=True):
        raw = control.ss(v["A"], v["B2"], v["C1"], v["D12"])
        np.testing.assert_allclose(np.sort_complex(control.poles(raw)),
                                   np.sort_complex(control.poles(mdl)), rtol=2e-2, atol=2e-3)
