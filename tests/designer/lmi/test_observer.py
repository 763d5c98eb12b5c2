"""Observer gain by the dual LMI: A_i − L C_i inside the observer region for every vertex.

Reference: eigenvalues of A_i − L C_i recomputed with numpy at the vertices and at random
convex combinations (A(λ), C(λ)).
"""

import numpy as np
import pytest

from designer.lmi.polytope import Polytope
from designer.lmi.regions import Region
from designer.lmi.synthesis import default_observer_region, synthesize_observer

from .refs import thesis_models


@pytest.fixture(scope="module")
def poly():
    return Polytope.from_models(thesis_models(), labels=["none", "sym", "asym"])


def test_thesis_observer_certified_in_the_example_region(poly):
    region = default_observer_region()
    obs = synthesize_observer(poly, region=region)
    assert obs.status == "certified" and obs.certified
    assert region.piece("half_plane").alpha > 10  # faster than the controller region
    assert obs.L.shape == (3, 1)
    rng = np.random.default_rng(1)
    for lam in [*np.eye(3), *rng.dirichlet(np.ones(3), size=50)]:
        A = sum(li * v.A for li, v in zip(lam, poly.vertices, strict=True))
        C = sum(li * v.Cy for li, v in zip(lam, poly.vertices, strict=True))
        assert np.all(region.margin(np.linalg.eigvals(A - obs.L @ C)) > 0)
    d = obs.to_dict()
    assert d["status"] == "certified" and len(d["vertices"]) == 3
    assert all(v["in_region"] for v in d["vertices"])


def test_observer_from_pairs_and_configurable_region():
    rng = np.random.default_rng(2)
    A0, C0 = rng.normal(size=(3, 3)), rng.normal(size=(1, 3))
    pairs = [(A0 + 0.001 * rng.normal(size=(3, 3)), C0) for _ in range(3)]
    region = Region.from_spec({"alpha": 5.0, "disk_radius": 50.0, "min_damping": 0.6})
    obs = synthesize_observer(pairs, region=region)
    assert obs.status == "certified"
    for A, C in pairs:
        assert np.all(region.margin(np.linalg.eigvals(A - obs.L @ C)) > 0)


def test_unobservable_unstable_mode_is_infeasible():
    # x3' = 2 x3 is invisible in y: no L can move it into Re s < -1
    A = np.array([[0.0, 1.0, 0.0], [-2.0, -3.0, 0.0], [0.0, 0.0, 2.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    region = Region.from_spec({"alpha": 1.0, "disk_radius": None, "min_damping": None})
    obs = synthesize_observer([(A, C)], region=region, key_prefix="lmi.observer")
    assert obs.status == "infeasible" and obs.L is None
    np.testing.assert_allclose(obs.diagnostics["largest_feasible_alpha"], -2.0, rtol=2e-3)
    # the suggestion names the observer's config key (issue 8: not region.alpha)
    assert any(s.startswith("set lmi.observer.alpha = ") for s in obs.diagnostics["suggestions"])


def test_observer_without_region_is_stability_only(poly):
    obs = synthesize_observer(poly)
    assert obs.status == "certified" and obs.region.stability_only
    assert all(np.all(p.real < 0) for p in obs.poles)


def test_observer_gain_bound_and_minimization(poly):
    region = Region.from_spec({"alpha": 5.0})
    free = synthesize_observer(poly, region=region)
    small = synthesize_observer(poly, region=region, minimize_gain=True)
    assert free.certified and small.certified
    n_free, n_small = np.linalg.norm(free.L, 2), np.linalg.norm(small.L, 2)
    assert n_small <= n_free
    bound = 1.05 * n_small
    bounded = synthesize_observer(poly, region=region, gain_bound=bound)
    assert bounded.certified and np.linalg.norm(bounded.L, 2) <= bound
    assert "gain_bound" in {c.name for c in bounded.checks}
    for (A, C) in poly.observer_pairs():  # recomputed with numpy
        assert np.all(np.linalg.eigvals(A - bounded.L @ C).real < -5.0)
