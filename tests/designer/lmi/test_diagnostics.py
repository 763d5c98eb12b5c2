"""Infeasibility diagnostics that hold: every suggestion is re-solved (here, independently, by
a full synthesis) and feasible, names the config key under its prefix, and is rounded towards
the larger region.

References: closed-form limits of uncontrollable modes (a mode that B2 cannot move must lie in
the region, so the feasible boundary of each region number is the mode's own value), and the
two-mass-spring Riccati H∞ optimum (``refs``).
"""

import math

import numpy as np
import pytest

from designer.lmi.diagnostics import round_safe
from designer.lmi.polytope import Polytope, Vertex
from designer.lmi.regions import Region
from designer.lmi.synthesis import Objective, synthesize_polytope

from .refs import riccati_hinf, spec_single, two_mass_spring

PURE = Objective(hinf_weight=0.0, h2_weight=0.0)
#: Relative accuracy of the bisection (13 steps) on a bracket of a few units.
BISECT_RTOL = 2e-3


def plant_with_fixed_modes(A_fixed: np.ndarray) -> Polytope:
    """A controllable double integrator-like part plus modes ``A_fixed`` that u cannot move."""
    k = A_fixed.shape[0]
    A = np.zeros((2 + k, 2 + k))
    A[:2, :2] = [[0.0, 1.0], [-2.0, -1.0]]
    A[2:, 2:] = A_fixed
    B = np.zeros((2 + k, 1))
    B[1, 0] = 1.0
    C = np.ones((1, 2 + k))
    v = Vertex(A=A, B1=B, B2=B, C1=C, D11=np.zeros((1, 1)), D12=np.zeros((1, 1)), label="p")
    return Polytope((v,))


def _certified(poly, spec):
    res = synthesize_polytope(poly, region=Region.from_spec(spec), objective=PURE, diagnose=False)
    return res.status == "certified"


def _suggested(diag, key):
    rel = [r for r in diag["relaxations"]
           if r["key"] == key and r["verified"] and not r["other_pieces_removed"]]
    assert rel, diag["suggestions"]
    return rel[0]


@pytest.mark.filterwarnings("ignore:.*not controllable")
def test_alpha_just_below_the_request_is_suggested_only_if_it_holds():
    # issue 8: "relax region.alpha to 9.99" for a requested 10 that was not feasible at 9.99.
    # A fixed mode at s = -9.995 makes 9.995 the exact boundary.
    poly = plant_with_fixed_modes(np.array([[-9.995]]))
    spec = {"alpha": 10.0, "disk_radius": 100.0}
    res = synthesize_polytope(poly, region=Region.from_spec(spec), objective=PURE, key_prefix="lmi.region")
    assert res.status == "infeasible"
    d = res.diagnostics
    np.testing.assert_allclose(d["largest_feasible_alpha"], 9.995, rtol=BISECT_RTOL)
    rel = _suggested(d, "lmi.region.alpha")
    assert rel["suggested"] <= 9.995 and rel["suggested"] <= rel["boundary"]  # rounded down
    assert any(s.startswith(f"set lmi.region.alpha = {rel['suggested']:g}") for s in d["suggestions"])
    # independent re-solve of the suggestion (full synthesis, other pieces kept): feasible ...
    assert _certified(poly, {**spec, "alpha": rel["suggested"]})
    # ... while just above the true boundary it is not
    assert not _certified(poly, {**spec, "alpha": 9.999})


@pytest.mark.filterwarnings("ignore:.*not controllable")
def test_disk_radius_rounded_up_and_verified():
    poly = plant_with_fixed_modes(np.array([[-30.0]]))
    spec = {"alpha": 1.0, "disk_radius": 20.0}
    res = synthesize_polytope(poly, region=Region.from_spec(spec), objective=PURE, key_prefix="lmi.region")
    d = res.diagnostics
    np.testing.assert_allclose(d["smallest_feasible_disk_radius"], 30.0, rtol=BISECT_RTOL)
    rel = _suggested(d, "lmi.region.disk_radius")
    assert rel["suggested"] >= rel["boundary"] >= 30.0 * (1 - BISECT_RTOL)
    assert _certified(poly, {**spec, "disk_radius": rel["suggested"]})


@pytest.mark.filterwarnings("ignore:.*not controllable")
def test_damping_rounded_down_and_verified():
    # fixed pair -1.5 ± 4.77j: damping 0.3
    zeta, wn = 0.3, 5.0
    s, w = zeta * wn, wn * math.sqrt(1 - zeta**2)
    poly = plant_with_fixed_modes(np.array([[-s, w], [-w, -s]]))
    spec = {"alpha": 0.5, "min_damping": 0.5}
    res = synthesize_polytope(poly, region=Region.from_spec(spec), objective=PURE, key_prefix="lmi.region")
    d = res.diagnostics
    np.testing.assert_allclose(d["largest_feasible_min_damping"], zeta, rtol=BISECT_RTOL)
    rel = _suggested(d, "lmi.region.min_damping")
    assert rel["suggested"] <= rel["boundary"] <= zeta * (1 + BISECT_RTOL)
    assert _certified(poly, {**spec, "min_damping": rel["suggested"]})


def test_hard_bound_suggestion_names_the_objective_key_and_holds():
    p = two_mass_spring()
    g = riccati_hinf(p["A"], p["B1"], p["B2"], p["C1"], p["D12"])
    poly = Polytope.from_spec(spec_single(p, {}))
    obj = Objective(hinf_weight=0.0, h2_weight=1.0, hinf_bound=0.95 * g)
    res = synthesize_polytope(poly, region=Region(), objective=obj, key_prefix="lmi.region",
                              objective_prefix="lmi.objective")
    assert res.status == "infeasible"
    d = res.diagnostics
    rel = _suggested(d, "lmi.objective.hinf_bound")
    assert rel["suggested"] >= g  # the optimum, rounded up
    assert any(s.startswith("set lmi.objective.hinf_bound = ") for s in d["suggestions"])
    again = synthesize_polytope(poly, region=Region(),
                                objective=Objective(0.0, 1.0, hinf_bound=rel["suggested"]))
    assert again.status == "certified" and again.bounds["hinf"] < rel["suggested"]


@pytest.mark.filterwarnings("ignore:.*not controllable")
def test_diagnostics_report_progress_for_every_solve():
    poly = plant_with_fixed_modes(np.array([[-3.0]]))
    lines = []
    res = synthesize_polytope(poly, region=Region.from_spec({"alpha": 5.0}), objective=PURE,
                              progress=lines.append)
    assert res.status == "infeasible"
    feas = [ln for ln in lines if ln.startswith("diagnostics: feasibility")]
    assert len(feas) == res.diagnostics["solves"] > 5
    assert all(ln.rstrip().endswith(" s") for ln in feas)


@pytest.mark.parametrize("value, direction, expected", [
    (9.99549, -1, 9.99), (9.99549, +1, 10.0), (0.0123456, -1, 0.0123), (-2.0005, -1, -2.01),
    (30.04, +1, 30.1), (0.5, -1, 0.5), (200.0, +1, 200.0),
])
def test_round_safe_rounds_towards_the_larger_region(value, direction, expected):
    assert round_safe(value, direction) == pytest.approx(expected, rel=1e-12)


def test_unproved_infeasibility_is_not_diagnosed_when_only_proofs_are_asked_for(monkeypatch):
    # the solver reports infeasible_inaccurate and the feasibility re-solve proves nothing: with
    # diagnose="proved" no diagnostic re-solve runs (counted), and the result says why; a proved
    # infeasibility (the uncontrollable mode of test_fixed_mode_*) is still diagnosed
    from designer.lmi import diagnostics as diag_mod
    from designer.lmi import statefeedback as sf
    from designer.lmi.solve import GainSolution

    poly = plant_with_fixed_modes(np.array([[-0.5]]))
    n = poly.n

    def fake_solve_gain(*_a, **_k):
        return GainSolution(status="infeasible_inaccurate", scaling={"state_scaling": [1.0] * n},
                            margin=3e-8, solver_name="CLARABEL")

    calls = []
    monkeypatch.setattr(sf, "solve_gain", fake_solve_gain)
    monkeypatch.setattr(diag_mod.Feasibility, "test", lambda self, *a, **k: (False, "infeasible_inaccurate"))
    monkeypatch.setattr(sf, "diagnose_infeasibility", lambda *a, **k: calls.append(1) or {})
    region = Region.from_spec({"alpha": 1.0})
    res = synthesize_polytope(poly, region=region, objective=PURE, diagnose="proved")
    assert res.status == "infeasible" and res.diagnostics["unproved"] and not calls
    res = synthesize_polytope(poly, region=region, objective=PURE, diagnose=True)
    assert res.status == "infeasible" and calls == [1]
    monkeypatch.undo()
    proved = synthesize_polytope(poly, region=Region.from_spec({"alpha": 1.0}), objective=PURE,
                                 diagnose="proved", key_prefix="lmi.region")
    assert proved.status == "infeasible" and "unproved" not in proved.diagnostics
    assert proved.diagnostics["suggestions"]
