"""Discrete-time synthesis: H2 / H∞ optima against discrete Riccati solutions, z-plane regions
against eigenvalues, the discrete observer, PLANT.json with ``dt``, and integral action.

References (``refs``, no LMI code): ``scipy.linalg.solve_discrete_are`` (LQR with cross term),
bisection on the discrete full-information game DARE, exact ZOH (``scipy.linalg.expm``),
eigenvalues recomputed with numpy and mapped back by ``s = log(z)/dt`` against the closed-form
region definitions, and the final-value theorem for the integrator.
"""

import json

import numpy as np
import pytest

import designer.cli as cli
from designer.analysis.norms import h2_norm_discrete, hinf_norm, hinf_norm_discrete
from designer.artifacts import read_artifact
from designer.lmi.polytope import Polytope, Vertex
from designer.lmi.regions import Region, thesis_region
from designer.lmi.synthesis import Objective, synthesize, synthesize_observer, synthesize_polytope
from identification.continuous import controllable_canonical
from identification.sampled import SampledModel

from .refs import (
    central_hinf_gain_discrete,
    compleib,
    riccati_h2_discrete,
    riccati_hinf_discrete,
    spec_single,
    thesis_models,
    two_mass_spring,
    zoh,
)

THESIS = {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0, "min_damping": 0.707}
#: LMI optimum vs discrete Riccati optimum, relative.
RICCATI_RTOL = 1e-4
#: Accuracy of the Riccati references themselves (residual checks at 1e-6).
REF_ACCURACY = 1e-6

PLANTS = {"HE1": lambda: compleib("HE1"), "DIS1": lambda: compleib("DIS1"),
          "two-mass-spring": two_mass_spring}
CASES = [(name, dt) for name in PLANTS for dt in (0.05, 0.2)]


def s_of(z, dt):
    """s = log(z)/dt with z = 0 (deadbeat delay states) mapped to -inf (numpy)."""
    z = np.asarray(z, dtype=complex)
    out = np.full(z.shape, -np.inf + 0j)
    nz = np.abs(z) > 0
    out[nz] = np.log(z[nz]) / dt
    return out


def _discrete(name, dt):
    return zoh(PLANTS[name](), dt)


def _args(p):
    return p["A"], p["B1"], p["B2"], p["C1"], p["D12"]


@pytest.mark.parametrize("name, dt", CASES)
def test_discrete_references_are_consistent(name, dt):
    # the central gain of the game DARE at 1.001 γ* reaches a norm below that level (the
    # reference checked by an independent norm computation)
    p = _discrete(name, dt)
    g = riccati_hinf_discrete(*_args(p))
    K = central_hinf_gain_discrete(*_args(p), 1.001 * g)
    n = hinf_norm_discrete(p["A"] + p["B2"] @ K, p["B1"], p["C1"] + p["D12"] @ K, p["D11"])
    assert g * (1 - REF_ACCURACY) <= n < 1.001 * g


@pytest.mark.parametrize("name, dt", CASES)
def test_discrete_h2_optimum_equals_dare(name, dt):
    p = _discrete(name, dt)
    ref = riccati_h2_discrete(*_args(p))
    res = synthesize(spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0}, dt=dt))
    assert res.status == "certified" and res.domain == "discrete", res.certification.failed()
    np.testing.assert_allclose(res.bounds["h2"], ref, rtol=RICCATI_RTOL)
    actual = res.vertices[0].h2  # Stein equation of the closed loop (designer.analysis)
    np.testing.assert_allclose(actual, ref, rtol=RICCATI_RTOL)
    assert actual >= ref * (1 - REF_ACCURACY)


@pytest.mark.parametrize("name, dt", CASES)
def test_discrete_hinf_optimum_equals_game_dare(name, dt):
    p = _discrete(name, dt)
    ref = riccati_hinf_discrete(*_args(p))
    opt = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0, "minimize_gain": False}, dt=dt))
    assert opt.status == "certified", opt.certification.failed()
    np.testing.assert_allclose(opt.bounds["hinf"], ref, rtol=RICCATI_RTOL)
    assert opt.vertices[0].hinf >= ref * (1 - REF_ACCURACY)
    # default: 1 % given up for a gain comparable to the central game controller's
    res = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0}, dt=dt))
    assert res.status == "certified"
    np.testing.assert_allclose(res.optimum["hinf"], ref, rtol=RICCATI_RTOL)
    assert res.bounds["hinf"] <= 1.01 * res.optimum["hinf"] * (1 + 1e-6)
    Kc = central_hinf_gain_discrete(*_args(p), 1.01 * ref)
    assert np.linalg.norm(res.K, 2) <= 1.5 * np.linalg.norm(Kc, 2)


# ---------------------------------------------------------------------------------------
# z-plane regions on random plants
# ---------------------------------------------------------------------------------------
REGIONS = [
    {"alpha": 2.0},
    {"alpha": 1.0, "min_damping": 0.6},
    {"disk_radius": 15.0, "min_damping": 0.4},
    {"alpha": 3.0, "disk_radius": 30.0, "min_damping": 0.707},
    {"vertical_strip": [-20.0, -2.0]},
    {},  # stability only: |z| < 1
]


def random_discrete_polytope(rng, n, m, nv, dt, spread=1e-3):
    """ZOH of seeded random continuous plants (vertices 0.1 % apart)."""
    while True:
        A0, B0 = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        ctrb = np.hstack([np.linalg.matrix_power(A0, k) @ B0 for k in range(n)])
        if np.linalg.cond(ctrb) < 200.0:
            break
    verts = []
    for i in range(nv):
        B = B0 + spread * rng.normal(size=(n, m))
        p = {"A": A0 + spread * rng.normal(size=(n, n)), "B1": B.copy(), "B2": B}
        d = zoh(p, dt)
        verts.append(Vertex(A=d["A"], B1=d["B1"], B2=d["B2"], C1=np.eye(n)[:1], D11=np.zeros((1, m)),
                            D12=np.zeros((1, m)), label=f"v{i}"))
    return Polytope(tuple(verts), dt=dt)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("region_spec", REGIONS, ids=lambda r: str(sorted(r.items())))
def test_z_plane_regions_against_eigenvalues(seed, region_spec):
    rng = np.random.default_rng(300 + seed)
    dt = 0.02
    poly = random_discrete_polytope(rng, n=2 + seed, m=1 + seed % 2, nv=2, dt=dt)
    region = Region.from_spec(region_spec)
    res = synthesize_polytope(poly, region=region, objective=Objective(hinf_weight=0.0, h2_weight=0.0))
    assert res.status == "certified", (res.status, res.diagnostics)
    for v in poly.vertices:
        z = np.linalg.eigvals(v.A + v.B2 @ res.K)  # numpy
        assert np.all(np.abs(z) < 1)
        s = s_of(z, dt)
        fin = np.isfinite(s)
        # closed-form membership (independent of the region classes)
        if "alpha" in region_spec:
            assert np.all(s.real < -region_spec["alpha"])
        if "disk_radius" in region_spec:
            assert np.all(np.abs(s) < region_spec["disk_radius"])
        if "min_damping" in region_spec:
            assert np.all(-s[fin].real / np.abs(s[fin]) > region_spec["min_damping"])
        if "vertical_strip" in region_spec:
            lo, hi = region_spec["vertical_strip"]
            assert np.all((s.real > lo) & (s.real < hi))


def _sampled_thesis(dead=(0.0, 0.012, 0.025), dt=0.01):
    models = []
    for mdl, tau in zip(thesis_models(), dead, strict=True):
        cc = controllable_canonical(mdl)
        models.append(SampledModel.from_continuous(cc.A, cc.B, cc.C, cc.D, dt, dead_time_s=tau))
    return models


def _check_poles_in_spec(z, dt, alpha, radius, zeta):
    s = s_of(z, dt)
    fin = np.isfinite(s)
    assert np.all(np.abs(z) < 1) and np.all(s.real < -alpha)
    assert np.all(np.abs(s) < radius)
    assert np.all(-s[fin].real / np.abs(s[fin]) > zeta)


def test_discrete_region_and_mixed_objective_on_sampled_models_with_dead_time():
    # the thesis payload models sampled at 10 ms with 0 / 1.2 / 2.5 samples of dead time (memory
    # states that the region must hold too; a frequency disk |s| < 200 would keep them away
    # from z = 0, which these delays do not allow)
    dt = 0.01
    poly = Polytope.from_sampled(_sampled_thesis(), rho=0.1)
    # (one common X for three different dead times: quadratic D-stability holds up to ζ ≈ 0.25
    # here, while each vertex alone reaches 0.5)
    spec = {"alpha": 4.0, "min_damping": 0.2}
    res = synthesize_polytope(poly, region=Region.from_spec(spec), objective=Objective(1.0, 1.0))
    assert res.status == "certified", res.diagnostics
    assert res.lmi_region["plane"] == "z"
    for v, rep in zip(poly.vertices, res.vertices, strict=True):
        z = np.linalg.eigvals(v.A + v.B2 @ res.K)
        _check_poles_in_spec(z, dt, 4.0, np.inf, 0.2)
        cl = (v.A + v.B2 @ res.K, v.B1, v.C2 + v.D22 @ res.K)
        assert h2_norm_discrete(*cl) <= res.bounds["h2"] * (1 + 1e-6)
        np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(rep.poles), rtol=1e-8, atol=1e-12)


def test_thesis_region_in_discrete_time_is_diagnosed_with_verified_relaxations():
    # at 100 Hz the inner z-plane image of the thesis region is a little smaller than the
    # region: infeasible for the sampled payload models; the suggested damping is re-solved
    poly = Polytope.from_sampled(_sampled_thesis(dead=(0.0, 0.0, 0.0)), rho=0.1)
    res = synthesize_polytope(poly, region=thesis_region(), objective=Objective(1.0, 1.0),
                              key_prefix="lmi.region")
    assert res.status == "infeasible"
    rel = {r["key"]: r for r in res.diagnostics["relaxations"] if not r.get("other_pieces_removed")}
    zeta = rel["lmi.region.min_damping"]["suggested"]
    assert rel["lmi.region.min_damping"]["verified"] and zeta < 0.707
    again = synthesize_polytope(poly, region=Region.from_spec({**THESIS, "min_damping": zeta}),
                                objective=Objective(0.0, 0.0))
    assert again.status == "certified"
    for v in poly.vertices:
        _check_poles_in_spec(np.linalg.eigvals(v.A + v.B2 @ again.K), 0.01, 10.0, 200.0, zeta)


def test_discrete_observer_by_duality():
    dt = 0.01
    poly = Polytope.from_sampled(_sampled_thesis())
    region = Region.from_spec({"alpha": 5.0, "min_damping": 0.3})
    obs = synthesize_observer(poly, region=region)
    assert obs.status == "certified" and obs.domain == "discrete"
    assert obs.L.shape == (poly.plant_states, 1)
    rng = np.random.default_rng(2)
    pairs = poly.observer_pairs()
    for lam in [*np.eye(3), *rng.dirichlet(np.ones(3), size=30)]:
        A = sum(li * Ai for li, (Ai, _) in zip(lam, pairs, strict=True))
        C = sum(li * Ci for li, (_, Ci) in zip(lam, pairs, strict=True))
        _check_poles_in_spec(np.linalg.eigvals(A - obs.L @ C), dt, 5.0, np.inf, 0.3)


def test_plant_file_with_dt_through_the_cli(tmp_path):
    p = zoh(compleib("HE1"), 0.1)
    spec = spec_single(p, {"hinf_weight": 0.0, "h2_weight": 1.0}, dt=0.1)
    del spec["region"]
    path = tmp_path / "PLANT.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out"  # a run folder holds only what designer wrote (PLANT.json stays outside)
    assert cli.main(["synthesize", str(path), "--out", str(out)]) == 0
    doc = read_artifact(out / "synthesis.json", "synthesis")
    assert doc["domain"] == "discrete" and doc["dt"] == 0.1 and doc["status"] == "certified"
    np.testing.assert_allclose(doc["bounds"]["synthesis"]["h2"], riccati_h2_discrete(*_args(p)),
                               rtol=RICCATI_RTOL)
    assert doc["lmi_region"]["plane"] == "z" and "poles_s" in doc["vertices"][0]


# ---------------------------------------------------------------------------------------
# integral action: the final-value theorem
# ---------------------------------------------------------------------------------------
def test_continuous_integrator_rejects_constant_input_disturbance():
    poly = Polytope.from_models(thesis_models(), rho=0.1).with_integrator(5.0)
    res = synthesize_polytope(poly, region=Region.from_spec({"alpha": 2.0}), objective=Objective(0.0, 1.0))
    assert res.status == "certified"
    for v in poly.vertices:
        Acl = v.A + v.B2 @ res.K
        # y = Cy x + Dy u + Dyw w with u = K x; DC gain from w (final-value theorem, s = 0)
        Cy = v.Cy + v.Dy @ res.K
        dc = Cy @ np.linalg.solve(-Acl, v.B1) + v.Dyw
        assert abs(dc[0, 0]) <= 1e-9 * max(1.0, hinf_norm(Acl, v.B1, Cy, v.Dyw))


def test_discrete_integrator_rejects_constant_input_disturbance():
    poly = Polytope.from_sampled(_sampled_thesis(), rho=0.1).with_integrator(5.0)
    res = synthesize_polytope(poly, region=Region.from_spec({"alpha": 2.0}), objective=Objective(0.0, 1.0))
    assert res.status == "certified"
    for v in poly.vertices:
        Acl = v.A + v.B2 @ res.K
        # DC gain at z = 1 from a constant input disturbance to y[k] = Cy x[k]
        dc = v.Cy @ np.linalg.solve(np.eye(poly.n) - Acl, v.B1)
        assert abs(dc[0, 0]) <= 1e-9 * np.abs(v.Cy @ np.linalg.pinv(np.eye(poly.n) - Acl) @ v.B1).max() + 1e-9
