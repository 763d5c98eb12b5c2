"""LMI synthesis with certification against a plain cvxpy + Clarabel formulation (issue 8).

For random plant families of n = 3..20 states and 3..30 vertices, in both domains
(continuous: controllable canonical form → common balanced basis, ``Polytope.from_models``;
discrete: exact ZOH at the controller rate, ``Polytope.from_sampled``), the mixed H2/H∞
synthesis with a decay region is timed two ways in the same process:

* **plain**: the same LMIs written directly with cvxpy (no Parameters, no basis choice, no
  re-solves, no certification) in the polytope's well-conditioned basis, one Clarabel solve;
* **ours**: ``synthesize_polytope`` — basis choice, Parameter problem, solve(s), the numpy LMI
  certificate and the independent certification (eigenvalues of every vertex and of 200
  interior points, H∞ / H2 norms of every vertex).

Targets: ours ≤ 2 × plain on every row; no row where ours fails (not certified with Clarabel)
while the plain formulation succeeds (status optimal and its LMIs hold in numpy).
A thesis-polytope row (continuous, the thesis region) is printed first.

Times are medians of alternating runs (fast rows are repeated within a few seconds' budget).
Run: ``python benchmarks/bench_lmi.py [--quick]`` (``--quick``: n ≤ 10, ≤ 10 vertices).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings

import control
import cvxpy as cp
import numpy as np

from designer.lmi.certify import lmi_certificate
from designer.lmi.polytope import Polytope
from designer.lmi.regions import Region, thesis_region
from designer.lmi.synthesis import Objective, synthesize_polytope
from identification.continuous import arx_to_discrete_tf, controllable_canonical, tustin_d2c
from identification.sampled import SampledModel

TARGET_RATIO = 2.0
MARGIN = 1e-7
#: Extra alternating repeats of a row while they fit in this budget (medians are printed).
REPEAT_BUDGET_S = 4.0
MAX_REPEATS = 8
TABLE_C1 = [
    ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
]


def random_family(n: int, nv: int, seed: int, spread: float = 0.05):
    """``nv`` SISO models of order ``n``: lightly to well damped poles over 1.5 decades,
    complex zeros, poles and damping perturbed by ±spread per vertex (the payload)."""
    rng = np.random.default_rng(seed)
    k = n // 2
    wn = np.logspace(-0.5, 1.0, k) * rng.uniform(0.8, 1.2, k)
    zeta = rng.uniform(0.05, 0.6, k)
    zw = np.logspace(-0.3, 1.2, max(k - 1, 1))
    out = []
    for _ in range(nv):
        f = 1 + spread * rng.uniform(-1, 1, k)
        g = 1 + spread * rng.uniform(-1, 1, k)
        z, w = np.clip(zeta * g, 0.01, 0.95), wn * f
        poles = np.concatenate([-z * w + 1j * w * np.sqrt(1 - z * z), -z * w - 1j * w * np.sqrt(1 - z * z)])
        if n % 2:
            poles = np.append(poles, -rng.uniform(0.5, 5.0))
        zeros = np.concatenate([-0.3 * zw + 1j * zw, -0.3 * zw - 1j * zw])[: n - 1]
        num, den = np.real(np.poly(zeros)), np.real(np.poly(poles))
        out.append(control.tf(num * den[-1] / num[-1], den))
    return out


def family_polytope(n, nv, domain, seed=1, dt=0.02):
    models = random_family(n, nv, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (controllability warnings are not what is timed)
        if domain == "continuous":
            return Polytope.from_models(models, rho=0.1)
        sms = []
        for m in models:
            c = controllable_canonical(m)
            sms.append(SampledModel.from_continuous(c.A, c.B, c.C, c.D, dt))
        return Polytope.from_sampled(sms, rho=0.1)


def plain_cvxpy(poly: Polytope, region: Region):
    """The same mixed LMIs, written the obvious way (one Clarabel solve, no re-solves)."""
    n, m = poly.n, poly.m
    disc = poly.dt > 0
    pieces = region.lmi(poly.dt).all_pieces(with_stability=False)
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    g = cp.Variable(nonneg=True)
    p2 = poly.vertices[0].C2.shape[0]
    Q = cp.Variable((p2, p2), symmetric=True)
    cons = [] if disc else [X >> MARGIN * np.eye(n)]
    for v in poly.vertices:
        AX = v.A @ X + v.B2 @ Y
        for piece in pieces:
            L, M = piece.LM()
            F = cp.kron(L, X) + cp.kron(M, AX) + cp.kron(M.T, AX.T)
            cons.append(0.5 * (F + F.T) << -MARGIN * np.eye(F.shape[0]))
        nw, p1 = v.B1.shape[1], v.C1.shape[0]
        CX = v.C1 @ X + v.D12 @ Y
        if disc:
            H = cp.bmat([[X, AX, v.B1, np.zeros((n, p1))], [AX.T, X, np.zeros((n, nw)), CX.T],
                         [v.B1.T, np.zeros((nw, n)), np.eye(nw), v.D11.T],
                         [np.zeros((p1, n)), CX, v.D11, g * np.eye(p1)]])
            cons.append(0.5 * (H + H.T) >> MARGIN * np.eye(H.shape[0]))
        else:
            H = cp.bmat([[AX + AX.T, v.B1, CX.T], [v.B1.T, -np.eye(nw), v.D11.T], [CX, v.D11, -g * np.eye(p1)]])
            cons.append(0.5 * (H + H.T) << -MARGIN * np.eye(H.shape[0]))
        C2X = v.C2 @ X + v.D22 @ Y
        L2 = cp.bmat([[Q, C2X], [C2X.T, X]])
        cons.append(0.5 * (L2 + L2.T) >> MARGIN * np.eye(L2.shape[0]))
    prob = cp.Problem(cp.Minimize(g + cp.trace(Q)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ("Solution may be inaccurate" is read from the status)
        try:
            prob.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return "solver_error", False
    ok = False
    if prob.status in cp.settings.SOLUTION_PRESENT and X.value is not None:
        Xv = 0.5 * (X.value + X.value.T)
        K = np.linalg.solve(Xv.T, Y.value.T).T
        ok = lmi_certificate(poly, Xv, K, pieces, hinf=True, h2=True)["ok"] and prob.status == "optimal"
    return prob.status, ok


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def row(label, poly, region, rows):
    """One table row: medians of alternating runs (more repeats for fast rows: the machine
    is shared, single runs of 0.1 s vary by ±50 %)."""
    obj = Objective(hinf_weight=1.0, h2_weight=1.0)
    t_plain, (st, plain_ok) = timed(lambda: plain_cvxpy(poly, region))
    t_ours, res = timed(lambda: synthesize_polytope(poly, region=region, objective=obj))
    reps = int(min(MAX_REPEATS, max(0, REPEAT_BUDGET_S // max(t_plain + t_ours, 1e-3))))
    tp, to = [t_plain], [t_ours]
    for _ in range(reps):
        tp.append(timed(lambda: plain_cvxpy(poly, region))[0])
        to.append(timed(lambda: synthesize_polytope(poly, region=region, objective=obj))[0])
    t_plain, t_ours = statistics.median(tp), statistics.median(to)
    ours_ok = res.status == "certified" and res.solver["name"] == "CLARABEL"
    ratio = t_ours / t_plain
    rows.append((ratio, plain_ok, ours_ok))
    print(f"   {label:<28} {poly.n:>3} {len(poly):>3} {t_plain:9.2f} {st:>18} {'yes' if plain_ok else 'no':>4} "
          f"{t_ours:9.2f} {res.status:>12} {len(res.stages):>6} {ratio:7.2f} {len(tp):>5}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    sizes = [3, 6, 10] if args.quick else [3, 6, 10, 20]
    counts = [3, 10] if args.quick else [3, 10, 30]
    region = Region.from_spec({"alpha": 0.05})
    print("LMI synthesis with certification vs a plain cvxpy + Clarabel formulation of the same LMIs")
    print("(mixed H2/Hinf, decay region alpha = 0.05 1/s, random families, dt = 0.02 s for discrete)")
    print(f"   {'case':<28} {'n':>3} {'N':>3} {'plain s':>9} {'plain status':>18} {'ok':>4} "
          f"{'ours s':>9} {'ours':>12} {'solves':>6} {'ratio':>7} {'runs':>5}")
    rows: list = []
    thesis = Polytope.from_models([tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)) for a, b in TABLE_C1])
    plain_cvxpy(thesis, thesis_region())  # warm-up (imports, first-call caches) for both
    synthesize_polytope(thesis, region=thesis_region())
    row("thesis polytope, thesis region", thesis, thesis_region(), rows)
    for domain in ("continuous", "discrete"):
        for n in sizes:
            for nv in counts:
                row(f"random family, {domain}", family_polytope(n, nv, domain), region, rows)
    worst = max(r[0] for r in rows)
    regress = [i for i, (_, p, o) in enumerate(rows) if p and not o]
    print(f"\n   largest ratio {worst:.2f} (target <= {TARGET_RATIO}): {'PASS' if worst <= TARGET_RATIO else 'FAIL'}")
    print(f"   rows where the plain formulation succeeds and ours does not: {len(regress)} "
          f"({'PASS' if not regress else 'FAIL'})")
    ok = worst <= TARGET_RATIO and not regress
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
