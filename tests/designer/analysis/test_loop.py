"""Robust-stability certificates of a sampled loop over a polytope, against independent checks.

References:
* the spectral radius of ``M(λ)`` on dense simplex grids (computed here, finer than the
  module's own check grid): a proof must never contradict it, and a family with an unstable
  grid point must be refused;
* closed forms: ``[[½, 2λ], [2(1 − λ), ½]]`` has eigenvalues ``½ ± 2√(λ(1 − λ))``, unstable at
  λ = ½; ``z² + b z + a`` is Schur stable iff ``|a| < 1`` and ``|b| < 1 + a`` (Jury), a convex
  triangle, so a segment of companion matrices with both ends inside is stable;
* no common quadratic Lyapunov function by a dual certificate (theorem of alternatives): Yᵢ ⪰ 0
  with ``Σ (Mᵢ Yᵢ Mᵢᵀ − Yᵢ) ≻ 0`` contradicts ``MᵢᵀPMᵢ − P ⪯ 0`` for every P ≻ 0
  (``0 < tr(P Σ(·)) = Σ tr((MᵢᵀPMᵢ − P) Yᵢ) <= 0``); found by cvxpy, checked in numpy;
* the sampled plants of the ZOH family rebuilt with ``identification.sampled.SampledModel``
  and ``designer.analysis.margins.loop_matrices``;
* the Lipschitz / curvature bounds of the ZOH family against finite differences and linear
  interpolation on random simplices; the grid covering radius and the cell diameter of the
  Freudenthal triangulation against random points.
"""

import json
from math import comb

import control
import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla

from designer.analysis.loop import (
    certify_grid,
    certify_vertices,
    common_quadratic,
    grid_covering_radius,
    parameter_dependent,
    sampled_loop_family,
    simplex_grid,
    zoh_bounds,
)
from designer.analysis.margins import loop_matrices
from designer.artifacts import to_jsonable
from identification.sampled import SampledModel


def _dense_grid(v):
    return simplex_grid(v, {2: 400, 3: 60}[v])


def _rho(Ms, lam):
    return np.max(np.abs(np.linalg.eigvals(np.tensordot(lam, Ms, axes=(1, 0)))), axis=1)


def _random_simplex(rng, v, k):
    return rng.dirichlet(np.ones(v), size=k)


# --------------------------------------------------------------------------------------------
# affine families
# --------------------------------------------------------------------------------------------
def test_certificate_agrees_with_the_spectral_radius_on_random_polytopes():
    rng = np.random.default_rng(11)
    counts = {"common_quadratic": 0, "parameter_dependent": 0, "refuted": 0, "none": 0}
    for i in range(60):
        v, n = 2 + i % 2, int(rng.integers(2, 7))
        M0 = rng.normal(size=(n, n))
        M0 *= rng.uniform(0.5, 0.97) / np.max(np.abs(np.linalg.eigvals(M0)))
        Ms = np.array([M0 + 10 ** rng.uniform(-2, -0.3) * rng.normal(size=(n, n)) / np.sqrt(n)
                       for _ in range(v)])
        c = certify_vertices(Ms, loop=f"polytope {i}")
        counts[c.method] += 1
        rho = _rho(Ms, _dense_grid(v))
        if c.proved:
            assert rho.max() < 1.0, f"polytope {i}: proved but a grid point has ρ = {rho.max()}"
            lam = _random_simplex(rng, v, 200)
            Ml = np.tensordot(lam, Ms, axes=(1, 0))
            if c.method == "common_quadratic":
                (P,) = c.P
                assert np.linalg.eigvalsh(P)[0] > 0
                Q = np.swapaxes(Ml, 1, 2) @ P @ Ml - P
            else:
                Pl = np.tensordot(lam, np.array(c.P), axes=(1, 0))
                assert np.all(np.linalg.eigvalsh(Pl)[:, 0] > 0)
                Q = np.swapaxes(Ml, 1, 2) @ Pl @ Ml - Pl
            assert np.all(np.linalg.eigvalsh(0.5 * (Q + np.swapaxes(Q, 1, 2)))[:, -1] < 0)
        if rho.max() >= 1.0:
            assert c.method == "refuted", f"polytope {i}: unstable grid point, got {c.method}"
        if c.method == "refuted":
            lam = np.array(c.counterexample["weights"])
            assert _rho(Ms, lam[None])[0] >= 1.0
    assert counts["common_quadratic"] >= 10 and counts["refuted"] >= 3, counts


def test_refuses_a_family_whose_midpoint_is_unstable():
    # M(λ) = [[½, 2λ], [2(1 − λ), ½]]: eigenvalues ½ ± 2√(λ(1 − λ)); both vertices have ρ = ½
    A1, A2 = np.array([[0.5, 2.0], [0.0, 0.5]]), np.array([[0.5, 0.0], [2.0, 0.5]])
    c = certify_vertices([A1, A2], loop="the test loop", plant_set="plant of the test set")
    assert not c.proved and c.method == "refuted"
    assert c.vertex_spectral_radius == pytest.approx((0.5, 0.5))
    lam = c.counterexample["weights"][0]
    assert c.counterexample["spectral_radius"] == pytest.approx(0.5 + 2 * np.sqrt(lam * (1 - lam)), rel=1e-9)
    assert c.counterexample["spectral_radius"] >= 1.0
    assert c.statement.startswith("The test loop is not Schur stable for every plant of the test set")


def _companion(a, b):
    return np.array([[0.0, 1.0], [-a, -b]])  # characteristic polynomial z² + b z + a


def _no_cqlf_certificate(Ms):
    """Dual certificate Yᵢ ⪰ 0, Σ(Mᵢ Yᵢ Mᵢᵀ − Yᵢ) ≻ 0 (module doc), verified in numpy."""
    n = Ms[0].shape[0]
    Ys = [cp.Variable((n, n), symmetric=True) for _ in Ms]
    t = cp.Variable()
    S = sum(M @ Y @ M.T - Y for M, Y in zip(Ms, Ys, strict=True))
    cons = [Y >> 0 for Y in Ys] + [sum(cp.trace(Y) for Y in Ys) == 1, 0.5 * (S + S.T) >> t * np.eye(n)]
    cp.Problem(cp.Maximize(t), cons).solve(solver="CLARABEL")
    Yv = [0.5 * (Y.value + Y.value.T) for Y in Ys]
    Yv = [Y - min(0.0, np.linalg.eigvalsh(Y)[0]) * np.eye(n) for Y in Yv]  # exactly PSD
    Sv = sum(M @ Y @ M.T - Y for M, Y in zip(Ms, Yv, strict=True))
    return float(np.linalg.eigvalsh(0.5 * (Sv + Sv.T))[0])


def test_parameter_dependent_lyapunov_proves_a_family_without_common_quadratic_function():
    (a1, b1), (a2, b2) = (0.62, 1.145), (-0.38, -0.473)
    # every member is stable: both ends inside the (convex) Jury triangle |a| < 1, |b| < 1 + a
    for a, b in ((a1, b1), (a2, b2)):
        assert abs(a) < 1 and abs(b) < 1 + a
    Ms = np.array([_companion(a1, b1), _companion(a2, b2)])
    assert _rho(Ms, _dense_grid(2)).max() < 1
    # no common quadratic Lyapunov function (independent dual certificate)
    assert _no_cqlf_certificate(Ms) > 1e-6
    assert not common_quadratic(Ms).proved
    c = certify_vertices(Ms, loop="the companion loop")
    assert c.proved and c.method == "parameter_dependent"
    assert [a["method"] for a in c.attempts] == ["common_quadratic", "parameter_dependent"]
    assert c.min_eig_extended > 0
    assert parameter_dependent(Ms).proved
    # the returned P₁, P₂, G satisfy the extended LMI and decrease along the whole segment
    P1, P2 = c.P
    for M, P in zip(Ms, c.P, strict=True):
        E = np.block([[P, M.T @ c.G.T], [c.G @ M, c.G + c.G.T - P]])
        assert np.linalg.eigvalsh(0.5 * (E + E.T))[0] > 0
    for lam in np.linspace(0, 1, 501):
        M, P = lam * Ms[0] + (1 - lam) * Ms[1], lam * P1 + (1 - lam) * P2
        assert np.linalg.eigvalsh(M.T @ P @ M - P)[-1] < 0
    assert "de Oliveira, Bernussou & Geromel (1999)" in c.statement


def test_result_is_json_ready_and_says_what_was_proved():
    rng = np.random.default_rng(3)
    M0 = 0.6 * np.linalg.qr(rng.normal(size=(4, 4)))[0]
    c = certify_vertices([M0, M0 + 0.05 * rng.normal(size=(4, 4)), M0 - 0.05 * rng.normal(size=(4, 4))],
                         loop="the sampled output-feedback loop (observer, integrator) at dt = 0.01 s",
                         plant_set="plant in the convex hull of the 3 sampled vertex models")
    assert c.proved and c.method == "common_quadratic"
    assert c.statement.startswith("The sampled output-feedback loop (observer, integrator) at dt = 0.01 s "
                                  "is Schur stable for every plant in the convex hull of the 3 sampled "
                                  "vertex models: common quadratic Lyapunov function")
    assert f"{c.min_eig_P:.3g}" in c.statement and f"{c.max_eig_decrease:.3g}" in c.statement
    assert c.max_eig_decrease < 0 < c.min_eig_P
    doc = json.loads(json.dumps(to_jsonable(c.to_dict()), allow_nan=False))
    assert doc["proved"] is True and doc["method"] == "common_quadratic" and len(doc["P"]) == 1


# --------------------------------------------------------------------------------------------
# grids
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("v", "N"), [(2, 7), (3, 5), (4, 3)])
def test_simplex_grid_covering_radius_and_cell_diameter(v, N):
    lam = simplex_grid(v, N)
    assert lam.shape == (comb(N + v - 1, v - 1), v)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0)
    assert len({tuple(np.round(r * N).astype(int)) for r in lam}) == lam.shape[0]
    rng = np.random.default_rng(v)
    pts = _random_simplex(rng, v, 20_000)
    # nearest grid point by rounding with the largest remainders up: within the covering radius
    tv = 0.5 * np.min(np.abs(pts[:, None, :] - lam[None]).sum(axis=2), axis=1)
    radius = grid_covering_radius(v, N)
    assert tv.max() <= radius + 1e-12
    assert tv.max() >= 0.8 * radius  # and the radius is not loose
    # Freudenthal cell of each point: its vertices are grid points within ⌊v/2⌋/N (TV) of it
    for p in pts[:2000]:
        x = N * np.cumsum(p)[:-1]
        base = np.floor(x)
        order = np.argsort(-(x - base))
        verts = [base.copy()]
        for j in order:
            verts.append(verts[-1] + np.eye(v - 1)[j])
        V = np.array([np.diff(np.concatenate([[0.0], xv, [N]])) / N for xv in verts])
        assert np.all(V >= -1e-12)
        mu = np.linalg.lstsq(np.vstack([V.T, np.ones(v)]), np.append(p, 1.0), rcond=None)[0]
        assert np.all(mu >= -1e-9)
        assert np.max(0.5 * np.abs(V - p).sum(axis=1)) <= (v // 2) / N + 1e-12


def _msd(k, c):
    return np.array([[0.0, 1.0], [-k, -c]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])


def _lqg(dt, k=6.0, c=0.7):
    A, B, C = _msd(k, c)
    E = sla.expm(np.block([[A * dt, B * dt], [np.zeros((1, 3))]]))
    Phi, Gam = E[:2, :2], E[:2, 2:]
    K, _, _ = control.dlqr(Phi, Gam, np.diag([10.0, 1.0]), 1.0)
    L, _, _ = control.dlqr(Phi.T, C.T, np.eye(2), 0.01)
    return Phi - Gam @ K - L.T @ C, L.T, -K, np.zeros((1, 1))


VERTICES = [(4.0, 0.4), (9.0, 0.4), (4.0, 1.2)]  # stiffness, damping of a unit mass


@pytest.mark.parametrize("delay", [0, 1])
def test_grid_proof_of_a_zoh_sampled_continuous_polytope(delay):
    dt = 0.01
    plants = [_msd(k, c) for k, c in VERTICES]
    As, Bs, Cs = (np.array([p[i] for p in plants]) for i in range(3))
    ctrl = _lqg(dt)
    fam = sampled_loop_family(As, Bs, Cs, ctrl, dt, delay_samples=delay)
    # the family is the loop of the sampled plants, built independently
    rng = np.random.default_rng(5)
    for lam in _random_simplex(rng, 3, 5):
        A, B, C = (np.tensordot(lam, X, axes=(0, 0)) for X in (As, Bs, Cs))
        sm = SampledModel.from_continuous(A, B, C, [[0.0]], dt, dead_time_s=delay * dt)
        ref = loop_matrices(sm.augmented(), ctrl)["Acl"]
        np.testing.assert_allclose(fam.M_of(lam[None])[0], ref, atol=1e-12)
    c = certify_grid(fam.M_of, 3, lipschitz=fam.lipschitz, curvature=fam.curvature,
                     loop="the LQG loop", plant_set="mass-spring-damper in the triangle of 3 vertices")
    assert c.proved and c.method == "grid", c.statement
    assert c.grid["contraction_bound"] < 1 or c.grid["quadratic_bound"] < 0
    # independent: a much denser grid is stable, and the certified form contracts everywhere
    lam = simplex_grid(3, 60)
    Ml = fam.M_of(lam)
    assert np.max(np.abs(np.linalg.eigvals(Ml))) < 1
    (P,) = c.P
    Q = np.swapaxes(Ml, 1, 2) @ P @ Ml - P
    assert np.all(np.linalg.eigvalsh(0.5 * (Q + np.swapaxes(Q, 1, 2)))[:, -1] < 0)
    assert json.dumps(to_jsonable(c.to_dict()), allow_nan=False)


def test_grid_refuses_a_sampled_polytope_with_an_unstable_member():
    dt = 0.01
    plants = [_msd(k, c) for k, c in [(4.0, 0.4), (400.0, -0.5), (4.0, 1.2)]]
    As, Bs, Cs = (np.array([p[i] for p in plants]) for i in range(3))
    fam = sampled_loop_family(As, Bs, Cs, _lqg(dt), dt)
    c = certify_grid(fam.M_of, 3, curvature=fam.curvature)
    assert not c.proved and c.method == "refuted"
    assert np.max(np.abs(np.linalg.eigvals(fam.M_of(np.array([c.counterexample["weights"]]))))) >= 1


def test_zoh_and_loop_bounds_hold_on_random_points():
    dt = 0.05
    plants = [_msd(k, c) for k, c in VERTICES]
    As, Bs, Cs = (np.array([p[i] for p in plants]) for i in range(3))
    Cs[1] = [[1.0, 0.3]]  # a varying output map too
    L_E, K_E = zoh_bounds(As, Bs, dt)
    fams = [sampled_loop_family(As, Bs, Cs, _lqg(dt), dt, delay_samples=d) for d in (0, 2)]
    ctrl_dc = list(_lqg(dt))
    ctrl_dc[3] = np.array([[-0.4]])  # with feedthrough: Γ Dc C is bilinear in the plant data
    fams.append(sampled_loop_family(As, Bs, Cs, ctrl_dc, dt))
    Z = np.zeros((3, 3, 3))
    Z[:, :2, :2], Z[:, :2, 2:] = As, Bs
    rng = np.random.default_rng(8)
    a, b = _random_simplex(rng, 3, 400), _random_simplex(rng, 3, 400)
    tv = 0.5 * np.abs(a - b).sum(axis=1)
    E = lambda lam: sla.expm(np.tensordot(lam, Z, axes=(1, 0)) * dt)  # noqa: E731
    assert np.all(np.linalg.norm(E(a) - E(b), 2, axis=(1, 2)) <= L_E * tv)
    for fam in fams:
        assert np.all(np.linalg.norm(fam.M_of(a) - fam.M_of(b), 2, axis=(1, 2)) <= fam.lipschitz * tv)
        # second differences along Σd = 0 and interpolation on random small simplices
        d = a - b
        h = 1e-3
        c0 = (a + b) / 2
        second = (fam.M_of(c0 + h * d) - 2 * fam.M_of(c0) + fam.M_of(c0 - h * d)) / h ** 2
        assert np.all(np.linalg.norm(second, 2, axis=(1, 2)) <= fam.curvature * tv ** 2 * (1 + 1e-3) + 1e-6)
        corners = np.array([simplex_grid(3, 1)[i] for i in range(3)])
        mu = _random_simplex(rng, 3, 200)
        interp = np.tensordot(mu, fam.M_of(corners), axes=(1, 0))
        err = np.linalg.norm(fam.M_of(mu @ corners) - interp, 2, axis=(1, 2))
        assert np.all(err <= 0.5 * fam.curvature * 1.0 ** 2)  # cell diameter ⌊3/2⌋/1 = 1


# ---------------------------------------------------------------------------------------
# (c) partition of the simplex
# ---------------------------------------------------------------------------------------
#: Two Schur-stable 2x2 loops (similar to 0.96 and 0.93 rotations in skewed bases) whose
#: segment is stable — its largest spectral radius on a 20001-point grid is below 0.98 — but
#: which share no common quadratic Lyapunov function and no parameter-dependent one of (b).
PARTITION_PAIR = np.array([[[0.958465, -0.104119], [0.423051, 0.937415]],
                           [[-1.458323, -1.635027], [2.313922, 2.011956]]])


def test_partition_proves_a_stable_segment_without_a_common_form():
    from designer.analysis.loop import certify_vertices, common_quadratic, parameter_dependent

    lam = np.linspace(0.0, 1.0, 20001)
    dense = max(np.max(np.abs(np.linalg.eigvals(x * PARTITION_PAIR[0] + (1 - x) * PARTITION_PAIR[1])))
                for x in lam)
    assert dense < 0.98  # the independent reference: every member is stable
    assert not common_quadratic(PARTITION_PAIR).proved
    assert not parameter_dependent(PARTITION_PAIR).proved
    cert = certify_vertices(PARTITION_PAIR)
    assert cert.proved and cert.method == "partition"
    pieces = [np.array(w) for w in cert.grid["pieces"]]
    # the pieces cover the segment: their weight intervals tile [0, 1]
    spans = sorted((min(w[:, 0]), max(w[:, 0])) for w in pieces)
    assert spans[0][0] == 0.0 and spans[-1][1] == 1.0
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:], strict=False))
    # each piece's own form decreases at the piece's vertex loops (re-checked here)
    for W, P in zip(pieces, cert.P, strict=True):
        for M in np.tensordot(W, PARTITION_PAIR, axes=(1, 0)):
            assert np.max(np.linalg.eigvalsh(M.T @ P @ M - P)) < 0


def test_a_segment_with_an_unstable_member_is_refuted_not_partitioned():
    from designer.analysis.loop import certify_vertices

    # both vertices stable, their midpoint not: max |eig(0.5 (M1 + M2))| = 1.45
    M1 = np.array([[0.0, 2.4], [0.0, 0.5]])
    M2 = np.array([[0.5, 0.0], [2.4, 0.0]])
    assert max(np.max(np.abs(np.linalg.eigvals(M))) for M in (M1, M2)) < 1
    cert = certify_vertices(np.array([M1, M2]))
    assert not cert.proved and cert.method == "refuted"
    w = cert.counterexample["weights"]
    assert np.max(np.abs(np.linalg.eigvals(w[0] * M1 + w[1] * M2))) >= 1.0
