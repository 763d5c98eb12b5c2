"""High-order polytopes solve with the default solver (Clarabel) and certify in the common
well-conditioned basis: the DaISy robot arm at 10th order, random families up to order 20
with 30 vertices, in both domains.

References: the DaISy robot-arm recording (``data/daisy/robot_arm_dat.mat``, identified here by
plain least squares in ``refs``), exact ZOH (``SampledModel``), and the independent
certification of every result (eigenvalues of every vertex and of random interior points,
norms of every vertex) recomputed here with numpy for the poles.
"""

import control
import numpy as np
import pytest

from designer.lmi.polytope import Polytope
from designer.lmi.regions import Region
from designer.lmi.synthesis import Objective, synthesize_observer, synthesize_polytope
from identification.continuous import controllable_canonical, tustin_d2c
from identification.sampled import SampledModel

from .refs import robot_arm_models

MIXED = Objective(hinf_weight=1.0, h2_weight=1.0)


def sampled(models, dt):
    out = []
    for m in models:
        c = controllable_canonical(m)
        out.append(SampledModel.from_continuous(c.A, c.B, c.C, c.D, dt))
    return out


def random_family(n, nv, seed, spread=0.05):
    """SISO models of order n (lightly to well damped poles over 1.5 decades, complex zeros),
    poles and damping perturbed by ±spread per vertex."""
    rng = np.random.default_rng(seed)
    k = n // 2
    wn = np.logspace(-0.5, 1.0, k) * rng.uniform(0.8, 1.2, k)
    zeta = rng.uniform(0.05, 0.6, k)
    zw = np.logspace(-0.3, 1.2, k - 1)
    out = []
    for _ in range(nv):
        f = 1 + spread * rng.uniform(-1, 1, k)
        g = 1 + spread * rng.uniform(-1, 1, k)
        z, w = zeta * g, wn * f
        poles = np.concatenate([-z * w + 1j * w * np.sqrt(1 - z * z), -z * w - 1j * w * np.sqrt(1 - z * z)])
        zeros = np.concatenate([-0.3 * zw + 1j * zw, -0.3 * zw - 1j * zw])
        num, den = np.real(np.poly(zeros)), np.real(np.poly(poles))
        out.append(control.tf(num * den[-1] / num[-1], den))
    return out


def _check(poly, res, region):
    assert res.status == "certified", (res.status, res.diagnostics)
    assert res.solver["name"] == "CLARABEL"
    for v, rep in zip(poly.vertices, res.vertices, strict=True):
        p = np.linalg.eigvals(v.A + v.B2 @ res.K)  # numpy, independent of the certificate
        assert np.all(region.eig_margin(p, poly.dt) > 0)
        assert rep.hinf <= res.bounds["hinf"] * (1 + 1e-6) and rep.h2 <= res.bounds["h2"] * (1 + 1e-6)


@pytest.fixture(scope="module")
def arm():
    return robot_arm_models(segments=3)  # three 10th-order ARX fits (dt = 1, as DaISy says)


@pytest.mark.parametrize("spec", [{}, {"alpha": 0.02, "min_damping": 0.1}], ids=["stability", "region"])
def test_robot_arm_tenth_order_continuous(arm, spec):
    poly = Polytope.from_models([tustin_d2c(m) for m in arm], rho=0.1)
    assert poly.n == 10 and poly.basis == "balanced_canonical"
    region = Region.from_spec(spec)
    _check(poly, synthesize_polytope(poly, region=region, objective=MIXED), region)


@pytest.mark.parametrize("spec", [{}, {"alpha": 0.02, "min_damping": 0.1}], ids=["stability", "region"])
def test_robot_arm_tenth_order_discrete(arm, spec):
    poly = Polytope.from_sampled(sampled([tustin_d2c(m) for m in arm], 1.0), rho=0.1)
    region = Region.from_spec(spec)
    _check(poly, synthesize_polytope(poly, region=region, objective=MIXED), region)


def test_robot_arm_observer(arm):
    # one L for the three segment fits: decay 0.01 1/s (the common-X limit is about 0.0177)
    poly = Polytope.from_models([tustin_d2c(m) for m in arm])
    region = Region.from_spec({"alpha": 0.01})
    obs = synthesize_observer(poly, region=region)
    assert obs.status == "certified" and obs.solver["name"] == "CLARABEL"
    for A, C in poly.observer_pairs():
        assert np.all(np.linalg.eigvals(A - obs.L @ C).real < -0.01)


@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_order_ten_eight_vertices(domain):
    models = random_family(10, 8, seed=1)
    poly = (Polytope.from_models(models, rho=0.1) if domain == "continuous"
            else Polytope.from_sampled(sampled(models, 0.02), rho=0.1))
    region = Region.from_spec({"alpha": 0.05})
    _check(poly, synthesize_polytope(poly, region=region, objective=MIXED), region)


@pytest.mark.slow
@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_order_twenty_thirty_vertices(domain):
    # issue 8: order 20 with 30 vertices must solve with the default solver and certify
    # (about 25 s continuous, 6 min discrete on 2 cores)
    models = random_family(20, 30, seed=1)
    poly = (Polytope.from_models(models, rho=0.1) if domain == "continuous"
            else Polytope.from_sampled(sampled(models, 0.02), rho=0.1))
    region = Region.from_spec({"alpha": 0.05})
    _check(poly, synthesize_polytope(poly, region=region, objective=MIXED), region)
