"""Exact symmetry of every LMI, Clarabel vs SCS, Parameter re-solves without recompiling, the
solve-basis rule, solver warnings reaching the result, and progress reports.

References: COMPleib TG1 (stored Riccati optimum, ``data/plants/compleib``), the two-mass-spring
benchmark and its Riccati optima (``refs``).
"""

import warnings

import cvxpy as cp
import numpy as np
import pytest

from designer.lmi.polytope import Polytope
from designer.lmi.problem import SynthesisProblem
from designer.lmi.regions import Region, thesis_region
from designer.lmi.synthesis import Objective, load_plant_spec, synthesize, synthesize_polytope

from .refs import PLANTS, compleib, spec_single, thesis_models, two_mass_spring

#: SCS is run with eps 1e-6 (SOLVER_TOLERANCES); its optimum is within this of Clarabel's
#: (relative), the margin difference (1e-5 vs 1e-7) included.
SCS_RTOL = 2e-3
RICCATI_RTOL = 1e-4
HINF = {"hinf_weight": 1.0, "h2_weight": 0.0, "minimize_gain": False}


@pytest.fixture(scope="module")
def thesis_poly():
    return Polytope.from_models(thesis_models(), labels=["none", "sym", "asym"])


def _psd_symmetric(prob, rng):
    for var in prob.problem.variables():
        val = rng.normal(size=var.shape)
        if var.attributes.get("nonneg"):
            val = np.abs(val)
        var.value = 0.5 * (val + val.T) if var.attributes.get("symmetric") else val
    n_psd = 0
    for c in prob.problem.constraints:
        if isinstance(c, cp.constraints.PSD):
            E = c.expr.value
            np.testing.assert_array_equal(E, E.T)
            n_psd += 1
    return n_psd


@pytest.mark.parametrize("dt", [0.0, 0.05])
def test_every_lmi_is_exactly_symmetric(thesis_poly, dt):
    from dataclasses import replace

    poly = replace(thesis_poly, dt=dt)
    region = Region.from_spec({"alpha": 2.0, "disk_radius": 150.0, "min_damping": 0.5,
                               "vertical_strip": [-150.0, -1.0]})  # all four piece kinds
    rng = np.random.default_rng(0)
    for gain in (None, "minimize"):
        prob = SynthesisProblem.for_design(poly, region, Objective(), margin=1e-7, gain=gain)
        prob.set_values(region, Objective(), X0=np.eye(3))
        n_psd = _psd_symmetric(prob, rng)
        pieces = len(region.lmi(dt).pieces)
        # (X ≻ 0 continuous), region pieces × 3 vertices, H∞ × 3, H2 Schur × 3 (the H2 Lyapunov
        # block is a principal submatrix of the squared H∞ LMI), gain LMI
        assert n_psd == (1 if dt == 0 else 0) + 3 * pieces + 3 + 3 + (gain is not None)


@pytest.mark.parametrize("objective", [HINF, {"hinf_weight": 0.0, "h2_weight": 1.0}])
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
    spec = spec_single(compleib(name), HINF)
    a = synthesize(spec, solver="CLARABEL")
    b = synthesize(spec, solver="SCS")
    assert a.status == "certified"
    if b.status == "certified":
        np.testing.assert_allclose(b.bounds["hinf"], a.bounds["hinf"], rtol=SCS_RTOL)
    else:  # SCS may stop short of the accuracy; it must then say so, never claim success
        assert b.status in ("uncertified", "solver_error")


@pytest.mark.slow
def test_clarabel_and_scs_agree_on_thesis_hinf_design(thesis_poly):
    obj = Objective(hinf_weight=1.0, h2_weight=0.0, minimize_gain=False)
    a = synthesize_polytope(thesis_poly, region=thesis_region(), objective=obj, solver="CLARABEL")
    b = synthesize_polytope(thesis_poly, region=thesis_region(), objective=obj, solver="SCS")
    assert a.status == "certified", a.certification.failed()
    if b.status == "certified":
        np.testing.assert_allclose(b.bounds["hinf"], a.bounds["hinf"], rtol=SCS_RTOL)
    else:
        assert b.status in ("uncertified", "solver_error", "infeasible")


def test_parameter_resolve_matches_fresh_build_and_reuses_compilation(thesis_poly):
    region = thesis_region()
    prob = SynthesisProblem.for_design(thesis_poly, region, Objective(), margin=1e-7)
    prob.solve(region, Objective(hinf_weight=1.0, h2_weight=1.0))
    cache_before = prob.problem._cache.param_prog
    assert cache_before is not None
    new_obj = Objective(hinf_weight=1.0, h2_weight=0.2)
    new_region = Region.from_spec({"alpha": 12.0, "disk_radius": 200.0, "min_damping": 0.707})
    raw = prob.solve(new_region, new_obj)
    assert prob.problem._cache.param_prog is cache_before  # no recompilation
    fresh = SynthesisProblem.for_design(thesis_poly, new_region, new_obj, margin=1e-7)
    fresh = fresh.solve(new_region, new_obj)
    assert raw["status"] == fresh["status"] == "optimal"
    # the criterion a·g + b·tr Q (γ alone is flat at this weighting: g ~ 2e-3 against tr Q ~ 60)
    np.testing.assert_allclose(raw["gam"] + 0.2 * raw["trQ"], fresh["gam"] + 0.2 * fresh["trQ"], rtol=1e-6)
    np.testing.assert_allclose(raw["trQ"], fresh["trQ"], rtol=1e-5)


def test_diagonal_scaling_only_when_it_improves_the_conditioning_figure():
    # issue 8: TG1's row/column norm ratio 96 grows to 487 with the balancing; it is then left
    # out, and the H2 design certifies at the COMPleib optimum 5.121369
    tg1 = compleib("TG1")
    res = synthesize(spec_single(tg1, {"hinf_weight": 0.0, "h2_weight": 1.0}))
    sc = res.scaling
    assert not sc["applied"] and sc["row_col_norm_ratio_if_scaled"] > sc["row_col_norm_ratio_before"]
    assert res.status == "certified" and res.solver["name"] == "CLARABEL"
    ref = tg1["reference"]["h2_optimal_state_feedback"]
    np.testing.assert_allclose(res.bounds["h2"], ref, rtol=RICCATI_RTOL)
    # the thesis canonical file: the scaling lowers the figure and is applied
    res = synthesize(load_plant_spec(PLANTS / "thesis_polytope.json"))
    sc = res.scaling
    assert sc["applied"] and sc["row_col_norm_ratio_after"] < sc["row_col_norm_ratio_before"]
    assert res.status == "certified"


def test_unscaled_canonical_thesis_polytope_certifies_in_the_libraries_solve_basis():
    # the raw companion form (issue 3: inaccurate and uncertified when solved as it is) is
    # solved in a basis of the library's choosing (the LQR Gramian of the centre, then the
    # basis of its own solution if needed) and certifies
    from designer.lmi.solve import solve_gain

    poly = Polytope.from_models(thesis_models(), basis="canonical")
    res = synthesize_polytope(poly, region=thesis_region(), scale=False)
    assert res.status == "certified"
    assert res.stages[0]["basis"] != "given"
    # without the pre-solve basis, the re-centred solves rescue it
    sol = solve_gain(poly, thesis_region(), Objective(), scale=False, presolve=False)
    assert sol.cc is not None and sol.cc["ok"]


def test_solver_warnings_reach_the_result_and_never_escape():
    # SCS stopped after a few iterations: cvxpy's "Solution may be inaccurate" is recorded
    from designer.lmi.solve import run_solver

    p = two_mass_spring()
    poly = Polytope.from_spec(spec_single(p, {}))
    prob = SynthesisProblem.for_design(poly, Region(), Objective(0.0, 1.0), margin=1e-7)
    prob.set_values(Region(), Objective(0.0, 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing may escape to Python's warning machinery
        out = run_solver(prob.problem, "SCS", {"max_iters": 30, "eps_abs": 1e-9, "eps_rel": 1e-9})
    assert out["status"] == "optimal_inaccurate"
    assert any("Solution may be inaccurate" in w for w in out["warnings"])


def test_inaccurate_solve_is_listed_in_the_synthesis_warnings(thesis_poly):
    # SCS limited to 200 iterations: inaccurate solves, whose warnings must be in the result
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = synthesize_polytope(thesis_poly, region=thesis_region(), solver="SCS",
                                  solver_options={"max_iters": 200})
    inaccurate = [s for s in res.stages if s["status"] == "optimal_inaccurate"]
    assert inaccurate
    assert any("Solution may be inaccurate" in w for w in res.warnings)
    assert res.status != "certified" or res.certification.ok


def test_progress_is_called_after_every_solve(thesis_poly):
    lines = []
    res = synthesize_polytope(thesis_poly, region=thesis_region(), progress=lines.append)
    assert res.status == "certified"
    assert len(lines) == len(res.stages) + 1  # every solve, then the certification
    assert all(" s " in ln or ln.endswith(" s") or " s (" in ln for ln in lines)
    assert lines[-1].startswith("LMI state feedback: certification")


def test_unknown_solver_is_a_config_error(thesis_poly):
    from identification.errors import ConfigError

    with pytest.raises(ConfigError, match="solver"):
        synthesize_polytope(thesis_poly, solver="NOSUCHSOLVER")
