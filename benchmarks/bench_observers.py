"""HOSM observer discretization study: estimation error vs sample time and sensor noise.

Picks the default ``rfl.observer.discretization`` of the runtime. For each configuration
(order m, relative degree r) an analytic signal ``y = Σ a_i sin(w_i t)`` with the known input
``u = cos 2t`` defines ``f = y^{(r)} − b0 u`` exactly; the observer runs on ``y + noise`` (white,
uniform, amplitude ε) and the RMS errors of ``ξ̂_r`` (the highest state derivative used by the
law) and ``f̂`` after convergence are compared for

* ``euler``  — explicit Euler,
* ``taylor`` — homogeneous discrete differentiator (chain and held input propagated exactly,
  output injection with one Euler term, Livne & Levant 2014),

each with 1 and 4 sub-steps (measurement held), at dt ∈ {1, 2, 5, 10, 20} ms and
ε ∈ {0, 1e-4, 1e-3, 1e-2}. The arithmetic is the runtime's (``designer.runtime.hosm_advance``
compiled by numba); the cost per call is measured too, against the interpreted function.

Run: ``python benchmarks/bench_observers.py``
"""

from __future__ import annotations

import time

import numba
import numpy as np

from designer.control.observers import default_lambdas
from designer.runtime import hosm_advance as hosm_advance_py
from designer.runtime import hosm_injection_gains, hosm_matrices
from designer.simulation.kernels import hosm_advance

AMPS = np.array([1.0, 0.3])
FREQS = np.array([1.0, 3.0])
B0 = -0.6
T_FINAL, T_CONVERGED = 12.0, 6.0


def _derivative(t, k):
    """k-th derivative of Σ a sin(w t) (closed form)."""
    out = np.zeros_like(t)
    for a, w in zip(AMPS, FREQS, strict=True):
        out += a * w**k * np.sin(w * t + k * np.pi / 2)
    return out


def _u_derivative(t, k):
    return 2.0**k * np.cos(2 * t + k * np.pi / 2)


@numba.njit(cache=True)
def _run(z, y, u, T, c, g, h, sub, out_xi, out_f, r):
    for k in range(y.shape[0]):
        hosm_advance(z, y[k], u[k], T, c, g, h, sub)
        out_xi[k] = z[r - 1]
        out_f[k] = z[r]


def study(order, r, rng):
    L = float(np.sum(AMPS * FREQS ** (order + 1)) + abs(B0) * 2.0 ** (order - r + 1))
    lam = default_lambdas(order)
    rows = []
    for dt in (1e-3, 2e-3, 5e-3, 1e-2, 2e-2):
        t = np.arange(0, T_FINAL, dt)
        u = _u_derivative(t, 0)
        # estimates after the update at step k refer to t[k] + dt
        xi_true = _derivative(t + dt, r - 1)
        f_true = _derivative(t + dt, r) - B0 * _u_derivative(t + dt, 0)
        late = t > T_CONVERGED
        base = rng.uniform(-1, 1, size=t.size)
        for eps in (0.0, 1e-4, 1e-3, 1e-2):
            y = _derivative(t, 0) + eps * base
            for disc in ("euler", "taylor"):
                for sub in (1, 4):
                    T, c = hosm_matrices(order, r, B0, dt, sub, disc)
                    g = hosm_injection_gains(lam, L)
                    z = np.zeros(order + 1)
                    xi, f = np.empty(t.size), np.empty(t.size)
                    _run(z, y, u, T, c, g, dt / sub, sub, xi, f, r)
                    e_xi = np.sqrt(np.mean((xi - xi_true)[late] ** 2))
                    e_f = np.sqrt(np.mean((f - f_true)[late] ** 2))
                    rows.append((dt, eps, disc, sub, e_xi, e_f))
    return L, rows


def main():
    rng = np.random.default_rng(0)
    wins = {}
    for order, r in ((3, 1), (2, 2), (3, 2)):
        L, rows = study(order, r, rng)
        print(f"\norder m={order}, relative degree r={r}, L={L:.1f} (analytic bound), "
              f"RMS errors after {T_CONVERGED:g} s")
        print(f"{'dt':>6} {'noise':>7} | " + " | ".join(
            f"{d:>6}/{s}: xi_r      f" for d in ("euler", "taylor") for s in (1, 4)))
        for dt in sorted({row[0] for row in rows}):
            for eps in sorted({row[1] for row in rows}):
                sel = [row for row in rows if row[0] == dt and row[1] == eps]
                cells = []
                best = min(sel, key=lambda row: row[5])
                wins[(best[2], best[3])] = wins.get((best[2], best[3]), 0) + 1
                for d in ("euler", "taylor"):
                    for s in (1, 4):
                        (row,) = [x for x in sel if x[2] == d and x[3] == s]
                        cells.append(f"{row[4]:9.2e} {row[5]:8.2e}")
                print(f"{dt:6.3f} {eps:7.0e} | " + " | ".join(cells))
        # ratio euler/taylor at one substep (same cost per step)
        ratios = [e[5] / t_[5] for e in rows for t_ in rows
                  if e[2] == "euler" and t_[2] == "taylor" and e[3] == t_[3] == 1
                  and e[0] == t_[0] and e[1] == t_[1]]
        print(f"f error ratio euler/taylor (1 substep): median {np.median(ratios):.2f}, "
              f"min {np.min(ratios):.2f}, max {np.max(ratios):.2f}")
        for noise_free in (True, False):
            rx = [e[4] / t_[4] for e in rows for t_ in rows
                  if e[2] == "euler" and t_[2] == "taylor" and e[3] == t_[3] == 1
                  and e[0] == t_[0] and e[1] == t_[1] and (e[1] == 0.0) == noise_free]
            print(f"xi_r error ratio euler/taylor (1 substep, "
                  f"{'noise-free' if noise_free else 'with noise'}): median {np.median(rx):.2f},"
                  f" min {np.min(rx):.2f}, max {np.max(rx):.2f}")
        sub = [s4[5] / s1[5] for s4 in rows for s1 in rows if s4[3] == 4 and s1[3] == 1
               and s4[2] == s1[2] and s4[0] == s1[0] and s4[1] == s1[1]]
        print(f"f error ratio 4 substeps / 1 substep: median {np.median(sub):.2f}")
    print("\nbest f-estimate (scheme, substeps) counts over all (config, dt, noise):", wins)

    # cost per call: compiled vs interpreted, same function
    T, c = hosm_matrices(3, 1, B0, 0.01, 1, "taylor")
    g = hosm_injection_gains(default_lambdas(3), 50.0)
    n = 200_000
    y = np.sin(np.arange(n) * 0.01)
    u = np.zeros(n)
    xi, f = np.empty(n), np.empty(n)
    _run(np.zeros(4), y[:10], u[:10], T, c, g, 0.01, 1, xi, f, 1)
    t0 = time.perf_counter()
    _run(np.zeros(4), y, u, T, c, g, 0.01, 1, xi, f, 1)
    t_jit = (time.perf_counter() - t0) / n
    z = np.zeros(4)
    m = 20_000
    t0 = time.perf_counter()
    for k in range(m):
        hosm_advance_py(z, y[k], 0.0, T, c, g, 0.01, 1)
    t_py = (time.perf_counter() - t0) / m
    print(f"hosm_advance (m=3, 1 substep): compiled {t_jit * 1e9:.0f} ns/call, interpreted "
          f"{t_py * 1e9:.0f} ns/call, ratio {t_py / t_jit:.0f}x")


if __name__ == "__main__":
    main()
