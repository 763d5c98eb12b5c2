"""Pole placement on seeded random plants: certified poles inside; infeasible requests reported.

References: eigenvalues recomputed with numpy; the closed-form limit of an uncontrollable mode
(a mode at s = λ that B2 cannot move must lie in the region, so the largest feasible α is −λ).
"""

import numpy as np
import pytest

from designer.lmi.polytope import Polytope, Vertex
from designer.lmi.regions import Region
from designer.lmi.synthesis import Objective, synthesize, synthesize_polytope

#: Relative accuracy of the bisection on α in the diagnostics.
ALPHA_RTOL = 2e-3

PURE = Objective(hinf_weight=0.0, h2_weight=0.0)

REGIONS = [
    {"alpha": 2.0, "disk_radius": 40.0, "min_damping": 0.5},
    {"alpha": 1.0, "disk_radius": None, "min_damping": 0.8},
    {"alpha": None, "disk_radius": 10.0, "disk_center": -12.0, "min_damping": None},
    {"alpha": None, "disk_radius": None, "min_damping": None, "vertical_strip": [-8.0, -3.0]},
    {},  # the thesis region
]


#: Random nominal plants are redrawn until their controllability matrix is this well
#: conditioned: nearly uncontrollable plants need gains ~1e5 to reach the regions and are a
#: solver-accuracy question, not a placement one.
MAX_CTRB_COND = 200.0


def random_polytope(rng, n, m, nv, spread=0.02):
    while True:
        A0, B0 = rng.normal(size=(n, n)) / np.sqrt(n), rng.normal(size=(n, m))
        ctrb = np.hstack([np.linalg.matrix_power(A0, k) @ B0 for k in range(n)])
        if np.linalg.cond(ctrb) < MAX_CTRB_COND:
            break
    verts = []
    for i in range(nv):
        A = A0 + spread * rng.normal(size=(n, n))
        B = B0 + spread * rng.normal(size=(n, m))
        verts.append(Vertex(A=A, B1=B.copy(), B2=B, C1=np.eye(n)[:1], D11=np.zeros((1, m)),
                            D12=np.zeros((1, m)), label=f"v{i}"))
    return Polytope(tuple(verts), basis="user")


#: (states, inputs) of the random plants; single-input plants of order >= 4 need gains ~1e5
#: (eigenvector condition ~1e8) for the small regions and are left to the solver study.
SIZES = [(2, 1), (3, 1), (3, 2), (4, 2), (5, 3), (6, 4)]


@pytest.mark.parametrize("seed", range(len(SIZES)))
@pytest.mark.parametrize("region_spec", REGIONS, ids=lambda r: str(sorted(r.items())))
def test_random_plants_certified_poles_inside(seed, region_spec):
    # a controllable single plant can be placed in any region: always feasible
    rng = np.random.default_rng(100 + seed)
    n, m = SIZES[seed]
    poly = random_polytope(rng, n=n, m=m, nv=1)
    _check_placement(poly, Region.from_spec(region_spec))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("region_spec", REGIONS[:2], ids=lambda r: str(sorted(r.items())))
def test_random_small_polytopes_certified_poles_inside(seed, region_spec):
    # vertices 0.1 % apart: quadratic D-stabilizability is inherited from the nominal plant
    rng = np.random.default_rng(200 + seed)
    poly = random_polytope(rng, n=2 + seed % 3, m=1 + seed % 2, nv=3, spread=1e-3)
    _check_placement(poly, Region.from_spec(region_spec))


def _check_placement(poly, region):
    res = synthesize_polytope(poly, region=region, objective=PURE)
    assert res.status == "certified", (res.status, res.diagnostics)
    for v in poly.vertices:
        p = np.linalg.eigvals(v.A + v.B2 @ res.K)
        assert np.all(region.margin(p) > 0), (region.describe(), p)
    assert res.bounds == {"hinf": None, "h2": None}


@pytest.mark.parametrize("lam", [0.5, 2.0, 7.0])
def test_uncontrollable_mode_infeasible_with_closed_form_alpha(lam):
    # x2' = lam x2 is not reachable from u: Re s < -alpha needs alpha < -lam
    A = np.array([[0.0, 1.0, 0.0], [-2.0, -1.0, 0.0], [0.0, 0.0, lam]])
    B = np.array([[0.0], [1.0], [0.0]])
    v = Vertex(A=A, B1=B, B2=B, C1=np.eye(3)[:1], D11=np.zeros((1, 1)), D12=np.zeros((1, 1)),
               label="p")
    spec = {"vertices": [{"label": "p", **{k: getattr(v, k).tolist() for k in
                                            ("A", "B1", "B2", "C1", "D11", "D12")}}],
            "region": {"alpha": 1.0, "disk_radius": None, "min_damping": None}}
    with pytest.warns(Warning):  # uncontrollable vertex
        res = synthesize(spec)
    assert res.status == "infeasible"
    d = res.diagnostics
    assert "region:half_plane" in d["infeasible_families"]
    np.testing.assert_allclose(d["largest_feasible_alpha"], -lam, rtol=ALPHA_RTOL, atol=ALPHA_RTOL)
    assert any("alpha" in s for s in d["suggestions"])


def test_empty_intersection_reported_infeasible():
    rng = np.random.default_rng(5)
    poly = random_polytope(rng, n=3, m=2, nv=1)
    # Re s < -10 and -8 < Re s < -3 cannot both hold
    region = Region.from_spec({"alpha": 10.0, "disk_radius": None, "min_damping": None,
                               "vertical_strip": [-8.0, -3.0]})
    res = synthesize_polytope(poly, region=region, objective=PURE)
    assert res.status == "infeasible"
    fam = {f["family"]: f["feasible_alone"] for f in res.diagnostics["families"]}
    assert fam["region:half_plane"] and fam["region:vertical_strip"] and not fam["region:all"]
    assert res.to_dict()["K"] is None
