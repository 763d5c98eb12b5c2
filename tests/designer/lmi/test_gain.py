"""Implementable gains: the 14 further COMPleib plants (optima against the stored Riccati
references, H∞ gains against the central Riccati controller at 1.01 γ*), hard gain bounds.

References: ``data/plants/compleib/more_plants.json`` (COMPleib v1.1 plants with H∞ / H2 optima
computed by independent Riccati code, see its README), recomputed here by scipy
(``refs.riccati_hinf``), and the central controller of the game ARE at 1.01 γ*
(``refs.central_hinf_gain``; Zhou, Doyle & Glover sec. 16.9).
"""

import numpy as np
import pytest

from designer.analysis.norms import hinf_norm
from designer.lmi.synthesis import synthesize

from .refs import central_hinf_gain, compleib, compleib_more_names, riccati_hinf, spec_single

#: LMI optimum vs the stored Riccati optimum (issue 8).
RICCATI_RTOL = 1e-4
#: The minimum-gain H∞ design at (1 + δ) γ* may not need more than this multiple of the
#: central controller's gain at 1.01 γ* (which is one of the gains the LMI could return).
CENTRAL_FACTOR = 1.5
DELTA = 0.01

NAMES = compleib_more_names()
HINF_NAMES = [n for n in NAMES if "hinf_optimal_state_feedback" in compleib(n)["reference"]]
H2_NAMES = [n for n in NAMES if "h2_optimal_state_feedback" in compleib(n)["reference"]]


def test_fourteen_plants_with_references():
    assert len(set(HINF_NAMES) | set(H2_NAMES)) == 14 and "AC1" not in HINF_NAMES + H2_NAMES


# (AC2's reference is the epsilon -> 0 limit of a regularized problem, see the README)
@pytest.mark.parametrize("name", [n for n in HINF_NAMES if n != "AC2"])
def test_stored_hinf_references_are_reproduced_by_scipy(name):
    p = compleib(name)
    g = riccati_hinf(p["A"], p["B1"], p["B2"], p["C1"], p["D12"], rtol=1e-9)
    np.testing.assert_allclose(g, p["reference"]["hinf_optimal_state_feedback"], rtol=1e-6)


@pytest.mark.parametrize("name", HINF_NAMES)
def test_hinf_optimum_and_a_gain_comparable_to_the_central_controller(name):
    p = compleib(name)
    ref = p["reference"]["hinf_optimal_state_feedback"]
    res = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0}))
    assert res.status == "certified", res.certification.failed()
    np.testing.assert_allclose(res.optimum["hinf"], ref, rtol=RICCATI_RTOL)
    # what was given up, and the gain before/after, are reported
    g = res.gain
    assert g["minimized"] and g["suboptimality"] == DELTA
    assert res.bounds["hinf"] <= (1 + DELTA) * res.optimum["hinf"] * (1 + 1e-6)
    np.testing.assert_allclose(g["hinf_given_up"], res.bounds["hinf"] - res.optimum["hinf"], rtol=1e-12)
    assert g["norm"] <= g["norm_before"]
    v = res.vertices[0]
    assert v.hinf <= res.bounds["hinf"] * (1 + 1e-9)
    if name != "AC2":  # AC2's optimum is a limit: no central controller exists at 1.01 of it
        Kc = central_hinf_gain(p["A"], p["B1"], p["B2"], p["C1"], p["D12"], (1 + DELTA) * ref)
        # the reference gain itself meets the level (independent norm computation)
        Acl, Ccl = p["A"] + p["B2"] @ Kc, p["C1"] + p["D12"] @ Kc
        assert hinf_norm(Acl, p["B1"], Ccl, p["D11"]) < (1 + DELTA) * ref
        assert np.linalg.norm(res.K, 2) <= CENTRAL_FACTOR * np.linalg.norm(Kc, 2)


@pytest.mark.parametrize("name", H2_NAMES)
def test_h2_optimum_equals_the_stored_reference(name):
    p = compleib(name)
    ref = p["reference"]["h2_optimal_state_feedback"]
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0}))
    assert res.status == "certified", res.certification.failed()
    assert res.solver["name"] == "CLARABEL"
    np.testing.assert_allclose(res.bounds["h2"], ref, rtol=RICCATI_RTOL)
    np.testing.assert_allclose(res.vertices[0].h2, ref, rtol=RICCATI_RTOL)


def test_hard_gain_bound_is_met_and_costs_h2_performance():
    p = compleib("AC6")
    free = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0}))
    n_free = np.linalg.norm(free.K, 2)
    bound = 0.6 * n_free
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0, "gain_bound": bound}))
    assert res.status == "certified", res.certification.failed()
    assert np.linalg.norm(res.K, 2) <= bound * (1 + 1e-9)
    assert "gain_bound" in {c.name for c in res.certification.checks}
    # a smaller gain cannot do better than the unconstrained H2 optimum
    assert res.bounds["h2"] >= free.bounds["h2"] * (1 - 1e-6)
    assert res.gain["norm_before"] > bound >= res.gain["norm"]


def test_unreachable_gain_bound_is_reported_as_failed_check():
    # REA1 is open-loop unstable (pole at +1.99): no gain of norm 1e-6 stabilizes it
    p = compleib("REA1")
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0, "gain_bound": 1e-6}))
    assert res.status == "uncertified"
    assert res.certification.failed() == ["gain_bound"]
