"""Objective variants: linear vs squared form, hard bounds γ0/ν0, mixed trade-off.

References: Riccati optima (scipy, see ``refs``) of the two-mass-spring benchmark and HE1.
"""

import numpy as np
import pytest

from designer.lmi.synthesis import synthesize

from .refs import compleib, riccati_h2, riccati_hinf, spec_single, two_mass_spring

RICCATI_RTOL = 1e-4


@pytest.fixture(scope="module")
def plant():
    p = two_mass_spring()
    args = (p["A"], p["B1"], p["B2"], p["C1"], p["D12"])
    return p, riccati_hinf(*args), riccati_h2(*args)


def test_linear_form_reaches_the_same_hinf_optimum(plant):
    p, g_ref, _ = plant
    res = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0, "form": "linear",
                                     "minimize_gain": False}))
    assert res.status == "certified"
    np.testing.assert_allclose(res.bounds["hinf"], g_ref, rtol=RICCATI_RTOL)
    res = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0, "form": "linear"}))
    assert res.status == "certified"
    np.testing.assert_allclose(res.optimum["hinf"], g_ref, rtol=RICCATI_RTOL)
    assert res.bounds["hinf"] <= 1.01 * res.optimum["hinf"] * (1 + 1e-6)


def test_hinf_hard_bound_with_h2_objective(plant):
    p, g_ref, h_ref = plant
    g0 = 1.2 * g_ref
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0, "hinf_bound": g0}))
    assert res.status == "certified", res.certification.failed()
    assert res.bounds["hinf"] < g0 and res.vertices[0].hinf < g0
    # the H2 optimum under an H∞ constraint cannot beat the unconstrained Riccati optimum
    assert res.bounds["h2"] >= h_ref * (1 - RICCATI_RTOL)
    names = {c.name for c in res.certification.checks}
    assert "hinf_hard_bound" in names


def test_hard_bound_below_riccati_optimum_is_infeasible(plant):
    p, g_ref, _ = plant
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0,
                                     "hinf_bound": 0.95 * g_ref}))
    assert res.status == "infeasible"
    fam = {f["family"]: f["feasible_alone"] for f in res.diagnostics["families"]}
    assert fam["bounds"] is False
    assert any("bound" in s for s in res.diagnostics["suggestions"])


def test_h2_hard_bound_below_riccati_optimum_is_infeasible():
    p = compleib("HE1")
    h_ref = p["reference"]["h2_optimal_state_feedback"]
    ok = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0,
                                    "h2_bound": 1.5 * h_ref}))
    assert ok.status == "certified" and ok.bounds["h2"] < 1.5 * h_ref
    bad = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0,
                                     "h2_bound": 0.9 * h_ref}))
    assert bad.status == "infeasible"


def test_mixed_tradeoff_is_monotone(plant):
    p, g_ref, h_ref = plant
    out = []
    for a in (0.1, 1.0, 10.0):
        r = synthesize(spec_single(p, {"hinf_weight": a, "h2_weight": 1.0}))
        assert r.status == "certified"
        out.append((r.bounds["hinf"], r.bounds["h2"]))
        # neither bound beats its own Riccati optimum
        assert r.bounds["hinf"] >= g_ref * (1 - RICCATI_RTOL)
        assert r.bounds["h2"] >= h_ref * (1 - RICCATI_RTOL)
    hinf, h2 = np.array(out).T
    assert np.all(np.diff(hinf) <= 1e-6 * hinf[0])  # more H∞ weight: smaller H∞ bound
    assert np.all(np.diff(h2) >= -1e-6 * h2[0])  # ... at the price of a larger H2 bound
