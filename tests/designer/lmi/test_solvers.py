"""Exact symmetry of every LMI, Clarabel vs SCS, and Parameter re-solves without recompiling."""

import cvxpy as cp
import numpy as np
import pytest

from designer.lmi.polytope import Polytope
from designer.lmi.regions import Region
from designer.lmi.synthesis import Objective, SynthesisProblem, synthesize, synthesize_polytope

from .refs import compleib, spec_single, thesis_models, two_mass_spring

#: SCS is run with eps 1e-6 (SOLVER_TOLERANCES); its optimum is within this of Clarabel's
#: (relative), the margin difference (1e-5 vs 1e-7) included.
SCS_RTOL = 2e-3


@pytest.fixture(scope="module")
def thesis_poly():
    return Polytope.from_models(thesis_models(), labels=["none", "sym", "asym"])


def test_every_lmi_is_exactly_symmetric(thesis_poly):
    region = Region.from_spec({"vertical_strip": [-150.0, -1.0]})  # all four piece kinds
    prob = SynthesisProblem.for_design(thesis_poly, region, Objective(), margin=1e-7)
    prob.set_values(region, Objective())
    rng = np.random.default_rng(0)
    # evaluate each PSD expression at a random (non-symmetric-friendly) point: exact symmetry
    for var in prob.problem.variables():
        val = rng.normal(size=var.shape)
        var.value = 0.5 * (val + val.T) if var.attributes.get("symmetric") else val
    n_psd = 0
    for c in prob.problem.constraints:
        if isinstance(c, cp.constraints.PSD):
            E = c.expr.value
            np.testing.assert_array_equal(E, E.T)
            n_psd += 1
    # X ≻ 0, 4 region pieces × 3 vertices, H∞ × 3, H2 Lyapunov + Schur × 3
    assert n_psd == 1 + 12 + 3 + 6


@pytest.mark.parametrize("objective", [{"hinf_weight": 1.0, "h2_weight": 0.0},
                                       {"hinf_weight": 0.0, "h2_weight": 1.0}])
def test_clarabel_and_scs_agree_on_two_mass_spring(objective):
    spec = spec_single(two_mass_spring(), objective)
    a = synthesize(spec, solver="CLARABEL")
    b = synthesize(spec, solver="SCS")
    assert a.status == "certified" and b.status == "certified"
    key = "hinf" if objective["hinf_weight"] else "h2"
    np.testing.assert_allclose(b.bounds[key], a.bounds[key], rtol=SCS_RTOL)
    assert b.solver["name"] == "SCS" and a.solver["name"] == "CLARABEL"


@pytest.mark.parametrize("name", ["HE1", "DIS1"])
def test_clarabel_and_scs_agree_on_compleib_hinf(name):
    spec = spec_single(compleib(name), {"hinf_weight": 1.0, "h2_weight": 0.0})
    a = synthesize(spec, solver="CLARABEL")
    b = synthesize(spec, solver="SCS")
    assert a.status == "certified" and b.status == "certified"
    np.testing.assert_allclose(b.bounds["hinf"], a.bounds["hinf"], rtol=SCS_RTOL)


@pytest.mark.slow
def test_clarabel_and_scs_agree_on_thesis_hinf_design(thesis_poly):
    obj = Objective(hinf_weight=1.0, h2_weight=0.0)
    a = synthesize_polytope(thesis_poly, objective=obj, solver="CLARABEL")
    b = synthesize_polytope(thesis_poly, objective=obj, solver="SCS")
    assert a.status == "certified", a.certification.failed()
    if b.status == "certified":
        np.testing.assert_allclose(b.bounds["hinf"], a.bounds["hinf"], rtol=SCS_RTOL)
    else:  # SCS may stop short of the accuracy; it must then say so, never claim success
        assert b.status in ("uncertified", "solver_error", "infeasible")


def test_parameter_resolve_matches_fresh_build_and_reuses_compilation(thesis_poly):
    region = Region.from_spec({})
    t = thesis_poly.balancing_scaling()
    sp = thesis_poly.transformed(np.diag(t))
    prob = SynthesisProblem.for_design(sp, region, Objective(), margin=1e-7)
    prob.solve(region, Objective(hinf_weight=1.0, h2_weight=1.0))
    cache_before = prob.problem._cache.param_prog
    assert cache_before is not None
    new_obj = Objective(hinf_weight=1.0, h2_weight=0.2)
    new_region = Region.from_spec({"alpha": 12.0})
    raw = prob.solve(new_region, new_obj)
    assert prob.problem._cache.param_prog is cache_before  # no recompilation
    fresh = SynthesisProblem.for_design(sp, new_region, new_obj, margin=1e-7).solve(new_region, new_obj)
    assert raw["status"] == fresh["status"] == "optimal"
    np.testing.assert_allclose(raw["gam"], fresh["gam"], rtol=1e-5)
    np.testing.assert_allclose(raw["trQ"], fresh["trQ"], rtol=1e-5)


def test_scaling_matters_for_the_thesis_polytope(thesis_poly):
    # issue 3: unscaled, the thesis polytope comes back inaccurate with a pole outside the
    # region; with the common balancing it is optimal and certified
    scaled = synthesize_polytope(thesis_poly)
    assert scaled.status == "certified" and scaled.solver["status"] == "optimal"
    raw = synthesize_polytope(thesis_poly, scale=False)
    assert raw.status != "certified" or raw.solver["status"] != "optimal"


def test_unknown_solver_is_a_config_error(thesis_poly):
    from identification.errors import ConfigError

    with pytest.raises(ConfigError, match="solver"):
        synthesize_polytope(thesis_poly, solver="NOSUCHSOLVER")
