"""designer.analysis: accuracy and speed of the verified norms, the loop certificate, the margins.

1. H∞ on the 300 random stiff, lightly damped systems of the tests (150 continuous, 150
   discrete; ``tests/designer/analysis/stiff_systems.py``, same seeds): the previous
   implementation (the baseline, copied verbatim below) against the verified bracket, both
   compared with the independent dense sweep — worst relative error, cases below the sweep,
   cases more than 1e-6 above it — and the time per call (ratio new / baseline).
2. The same with the level test's eigenvalue problem perturbed by a backward error η (relative,
   in the balanced basis LAPACK works in): how many results fall below the sweep. The verified
   bracket does not trust the eigenvalues; the baseline does.
3. Time of the loop certificate (common quadratic LMI on 3 vertices of a 10-state loop; the grid
   proof of a ZOH-sampled polytope) and of the margins of one loop.

Run: ``python benchmarks/bench_analysis.py [--quick]`` (``--quick``: 60 systems per domain).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from designer.analysis import norms  # noqa: E402
from designer.analysis.loop import certify_grid, certify_vertices, sampled_loop_family  # noqa: E402
from designer.analysis.margins import loop_margins  # noqa: E402
from tests.designer.analysis.stiff_systems import stiff_continuous, stiff_discrete, sweep_peak  # noqa: E402

SHAPES = [(1, 1), (2, 1), (1, 2), (2, 3)]
ETAS = (1e-13, 1e-12, 1e-11, 1e-10)


# --------------------------------------------------------------------------------------------
# the baseline: designer.analysis.norms.hinf_norm before the verified bracket (commit eb747f5),
# with an optional perturbation hook on the Hamiltonian
# --------------------------------------------------------------------------------------------
def _sigma_max(A, B, C, D, w):
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
    return float(np.linalg.norm(G, 2))


def old_hinf_norm(A, B, C, D, *, rtol=1e-9, max_iter=200, perturb=None):
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, D))
    ev = np.linalg.eigvals(A)
    if np.any(ev.real >= 0):
        return float("inf")
    cand = [0.0] + [abs(p) for p in ev] + [abs(p.imag) for p in ev]
    lb = max([float(np.linalg.norm(D, 2))] + [_sigma_max(A, B, C, D, w) for w in cand])
    if lb == 0.0:
        return 0.0
    p, m = C.shape[0], B.shape[1]
    for _ in range(max_iter):
        g = (1.0 + 2.0 * rtol) * lb
        R = D.T @ D - g * g * np.eye(m)
        S = D @ D.T - g * g * np.eye(p)
        Ri = np.linalg.inv(R)
        H = np.block([[A - B @ Ri @ D.T @ C, -g * B @ Ri @ B.T],
                      [g * C.T @ np.linalg.solve(S, C), -A.T + C.T @ D @ Ri @ B.T]])
        if perturb is not None:
            H = perturb(H)
        lam = np.linalg.eigvals(H)
        scale = max(1.0, float(np.max(np.abs(lam))))
        imag = np.sort(lam[(np.abs(lam.real) <= 1e-9 * scale) & (lam.imag >= 0)].imag)
        if imag.size == 0:
            return g
        mids = imag if imag.size == 1 else 0.5 * (imag[:-1] + imag[1:])
        new = max(_sigma_max(A, B, C, D, w) for w in mids)
        if new <= lb * (1.0 + rtol):
            return g
        lb = new
    return (1.0 + 2.0 * rtol) * lb


def old_hinf_norm_discrete(A, B, C, D, **kw):
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    return old_hinf_norm(*norms.bilinear_to_continuous(A, B, C, D), **kw)


# --------------------------------------------------------------------------------------------
def _cases(n_per_domain):
    out = {"continuous": [], "discrete": []}
    rng = np.random.default_rng(2024)
    for i in range(n_per_domain):
        A, B, C, D = stiff_continuous(rng, *SHAPES[i % 4])
        out["continuous"].append(((A, B, C, D), sweep_peak(A, B, C, D)))
    rng = np.random.default_rng(2025)
    for i in range(n_per_domain):
        A, B, C, D = stiff_discrete(rng, *SHAPES[i % 4])
        out["discrete"].append(((A, B, C, D), sweep_peak(A, B, C, D, dt=1.0)))
    return out


def _timed(fn, sys_):
    t = time.perf_counter()
    val = fn(*sys_)
    return val, time.perf_counter() - t


def accuracy_and_speed(cases):
    print("1. H∞ against the dense sweep (relative error (value − sweep)/sweep)")
    print(f"   {'domain':<11}{'method':<10}{'worst low':>12}{'below':>7}{'> 1e-6':>8}{'worst high':>12}"
          f"{'median ms':>11}{'mean ms':>9}")
    for dom, fns in (("continuous", (old_hinf_norm, norms.hinf_norm)),
                     ("discrete", (old_hinf_norm_discrete, norms.hinf_norm_discrete))):
        times = {}
        for name, fn in zip(("baseline", "verified"), fns, strict=True):
            err, ts = [], []
            for sys_, ref in cases[dom]:
                val, dt = _timed(fn, sys_)
                err.append((val - ref) / ref)
                ts.append(dt)
            err = np.array(err)
            times[name] = ts
            print(f"   {dom:<11}{name:<10}{min(err.min(), 0):>12.3g}{int(np.sum(err < 0)):>7}"
                  f"{int(np.sum(err > 1e-6)):>8}{err.max():>12.3g}{1e3 * statistics.median(ts):>11.3f}"
                  f"{1e3 * statistics.mean(ts):>9.3f}")
        print(f"   {dom:<11}time ratio verified / baseline: median "
              f"{statistics.median(times['verified']) / statistics.median(times['baseline']):.2f}, mean "
              f"{statistics.mean(times['verified']) / statistics.mean(times['baseline']):.2f}")


def perturbed(cases, count):
    print(f"\n2. level test perturbed by a balanced backward error η: results below the sweep "
          f"(of {count} per domain)")
    print(f"   {'η':>8}{'baseline c':>12}{'verified c':>12}{'baseline d':>12}{'verified d':>12}")
    exact = norms._hamiltonian
    for eta in ETAS:
        rng = np.random.default_rng(99)

        def perturb(H, eta=eta, rng=rng):
            Hb, (s, _) = sla.matrix_balance(H, permute=False, separate=True)
            E = rng.normal(size=H.shape)
            E *= eta * np.linalg.norm(Hb, 1) / np.linalg.norm(E, 1)
            return H + s[:, None] * E / s[None, :]

        row = []
        for dom, old, new in (("continuous", old_hinf_norm, norms.hinf_norm),
                              ("discrete", old_hinf_norm_discrete, norms.hinf_norm_discrete)):
            sub = cases[dom][:count]
            n_old = sum(old(*s, perturb=perturb) < ref for s, ref in sub)
            norms._hamiltonian = lambda *a, perturb=perturb: perturb(exact(*a))
            try:
                n_new = sum(new(*s) < ref for s, ref in sub)
            finally:
                norms._hamiltonian = exact
            row += [n_old, n_new]
        print(f"   {eta:>8.0e}" + "".join(f"{x:>12d}" for x in row))


def loop_timings():
    print("\n3. loop certificate and margins")
    rng = np.random.default_rng(0)
    n = 10
    M0 = rng.normal(size=(n, n))
    M0 *= 0.97 / np.max(np.abs(np.linalg.eigvals(M0)))
    Ms = np.array([M0 + 0.01 * rng.normal(size=(n, n)) for _ in range(3)])
    certify_vertices(Ms)  # warm-up (imports, cvxpy)
    t = time.perf_counter()
    c = certify_vertices(Ms)
    print(f"   certify_vertices, 3 vertices, n = {n}: {c.method}, {1e3 * (time.perf_counter() - t):.0f} ms")
    import control

    dt = 0.01

    def msd(k, c):
        return np.array([[0.0, 1.0], [-k, -c]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])

    plants = [msd(k, c) for k, c in ((4.0, 0.4), (9.0, 0.4), (4.0, 1.2))]
    As, Bs, Cs = (np.array([p[i] for p in plants]) for i in range(3))
    A, B, C = msd(6.0, 0.7)
    E = sla.expm(np.block([[A * dt, B * dt], [np.zeros((1, 3))]]))
    Phi, Gam = E[:2, :2], E[:2, 2:]
    K, _, _ = control.dlqr(Phi, Gam, np.diag([10.0, 1.0]), 1.0)
    L, _, _ = control.dlqr(Phi.T, C.T, np.eye(2), 0.01)
    ctrl = (Phi - Gam @ K - L.T @ C, L.T, -K, np.zeros((1, 1)))
    fam = sampled_loop_family(As, Bs, Cs, ctrl, dt)
    t = time.perf_counter()
    c = certify_grid(fam.M_of, 3, lipschitz=fam.lipschitz, curvature=fam.curvature)
    print(f"   certify_grid, ZOH mass-spring-damper triangle + LQG: {c.method} "
          f"({c.grid and c.grid['points']} points, {c.grid and c.grid['bound']} bound), "
          f"{1e3 * (time.perf_counter() - t):.0f} ms")
    t = time.perf_counter()
    reps = 10
    for _ in range(reps):
        loop_margins((Phi, Gam, C), ctrl, dt)
    print(f"   loop_margins (4-state loop, curves included): {1e3 * (time.perf_counter() - t) / reps:.1f} ms")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    n = 60 if args.quick else 150
    t = time.perf_counter()
    cases = _cases(n)
    print(f"{2 * n} systems and their reference sweeps in {time.perf_counter() - t:.1f} s\n")
    accuracy_and_speed(cases)
    perturbed(cases, min(n, 100))
    loop_timings()


if __name__ == "__main__":
    main()
