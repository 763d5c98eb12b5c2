"""Random stiff, lightly damped test systems and an independently coded dense frequency sweep.

Used by the norm tests and by ``benchmarks/bench_analysis.py``. Nothing here calls
``designer.analysis``: the sweep is the reference the verified norms are compared with.

Systems: 1–4 lightly damped modes (natural frequency log-uniform in [1e-2, 1e4] rad/s,
damping ratio log-uniform in [1e-5, 1e-1]) and 0–3 real poles (log-uniform in [1e-2, 1e5]
rad/s), so the pole magnitudes span up to 7 decades; residues scaled so that the resonance
peaks have comparable heights (the interesting case for a peak search); then a random
similarity transform with condition number up to ~100 hides the modal form. Discrete systems
are either the exact ZOH of such a system (dt log-uniform in [1e-3, 1e-1] s: lightly damped
poles close to z = 1) or placed directly in the z-plane (1 − |z| log-uniform in [1e-6, 1e-1],
angles log-uniform in [1e-3, 3.1] rad/sample).

Reference: ``sweep_peak`` evaluates σ_max(G) on a log-spaced grid (continuous: 10 000 points,
three decades beyond the poles on each side; discrete: 5 001 linear and 5 000 log-spaced
angles down to 1e-7 rad), plus 401 linear points over ±20 half-widths around
every resonance, then refines the five highest local maxima of the sampled curve by bounded
Brent search between the neighbouring grid points. The result is a *lower* bound of the true
norm (every value is an actual evaluation), tight when the refinement converged.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

#: Family (b) keeps ``cond(T) · ‖A‖₂ / min distance of a pole to the stability boundary`` below
#: this, so that the stored matrices determine the peak to ~1e-10 relative (LU backward error
#: eps·‖A‖ moves a pole by that much times cond(T)).
SENSITIVITY_BUDGET = 1e6


def _random_similarity(rng, n):
    Q1, _ = np.linalg.qr(rng.normal(size=(n, n)))
    Q2, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q1 @ np.diag(10.0 ** rng.uniform(-0.5, 0.5, n)) @ Q2


def _residues(rng, blocks, p, m, dist):
    """B, C for block-diagonal A with residues ~ the pole's distance to the stability boundary,
    so that the resonance peaks have comparable heights (the hard case for a peak search)."""
    n = sum(b.shape[0] for b in blocks)
    B = np.zeros((n, m))
    C = np.zeros((p, n))
    i = 0
    for b in blocks:
        k = b.shape[0]
        w = np.sqrt(2.0 * dist(b)) if k == 2 else 1.0
        B[i:i + k] = rng.normal(size=(k, m)) * np.sqrt(w)
        C[:, i:i + k] = rng.normal(size=(p, k)) * np.sqrt(w)
        i += k
    return B, C


def _finish(rng, blocks, p, m, feedthrough, dist):
    """Family (a) (modal, exactly block diagonal up to a permutation) or (b) (similarity T with
    cond(T) <= 10 inside the sensitivity budget); returns ``(A, B, C, D)``."""
    A = sla.block_diag(*blocks)
    B, C = _residues(rng, blocks, p, m, dist)
    n = A.shape[0]
    if rng.integers(0, 2):  # (b)
        dmin = min(dist(b) for b in blocks)
        T = _random_similarity(rng, n)
        if np.linalg.cond(T) * np.linalg.norm(A, 2) / dmin <= SENSITIVITY_BUDGET:
            Ti = np.linalg.inv(T)
            A, B, C = T @ A @ Ti, T @ B, C @ Ti
    perm = rng.permutation(n)
    A, B, C = A[np.ix_(perm, perm)], B[perm], C[:, perm]
    # physical units: a diagonal state scaling over up to 6 decades (badly scaled realization)
    S = 10.0 ** rng.uniform(-3.0, 3.0, n)
    A, B, C = A * S[:, None] / S[None, :], B * S[:, None], C / S[None, :]
    if feedthrough is None:
        feedthrough = bool(rng.integers(0, 2))
    D = 0.3 * rng.normal(size=(p, m)) if feedthrough else np.zeros((p, m))
    return A, B, C, D


def _dist_c(b):
    return float(-np.max(np.linalg.eigvals(b).real))


def _dist_d(b):
    return float(1.0 - np.max(np.abs(np.linalg.eigvals(b))))


def _continuous_blocks(rng):
    blocks = []
    for _ in range(int(rng.integers(1, 5))):
        wn = 10.0 ** rng.uniform(-2.0, 4.0)
        z = 10.0 ** rng.uniform(-5.0, -1.0)
        s, wd = z * wn, wn * np.sqrt(1.0 - z * z)
        blocks.append(np.array([[-s, wd], [-wd, -s]]))
    for _ in range(int(rng.integers(0, 4))):
        blocks.append(np.array([[-(10.0 ** rng.uniform(-2.0, 5.0))]]))
    return blocks


def stiff_continuous(rng, p=1, m=1, *, feedthrough=None):
    """Random stiff, lightly damped continuous system ``(A, B, C, D)`` (module doc), with a
    random time unit: ``G(s) → G(s / c)``, ``c`` log-uniform in [1e-4, 1e2] (same norm)."""
    A, B, C, D = _finish(rng, _continuous_blocks(rng), p, m, feedthrough, _dist_c)
    c = 10.0 ** rng.uniform(-4.0, 2.0)
    return c * A, c * B, C, D


def stiff_discrete(rng, p=1, m=1, *, feedthrough=None):
    """Random stiff, lightly damped discrete system ``(A, B, C, D)`` (module doc)."""
    if rng.integers(0, 2):  # exact ZOH of a continuous modal system
        blocks = _continuous_blocks(rng)
        dt = 10.0 ** rng.uniform(-3.0, -1.0)
        blocks = [sla.expm(b * dt) for b in blocks]
    else:
        blocks = []
        for _ in range(int(rng.integers(1, 5))):
            r = 1.0 - 10.0 ** rng.uniform(-6.0, -1.0)
            th = 10.0 ** rng.uniform(-3.0, np.log10(3.1))
            blocks.append(r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]))
        for _ in range(int(rng.integers(0, 4))):
            blocks.append(np.array([[rng.uniform(-0.99, 0.999)]]))
    return _finish(rng, blocks, p, m, feedthrough, _dist_d)


# --------------------------------------------------------------------------------------------
# the reference sweep
# --------------------------------------------------------------------------------------------
#: The reference refines every solve with a residual in extended precision (x86 long double).
EXTENDED = np.finfo(np.longdouble).eps < 1e-18


def _gain(A, B, C, D, points, *, refine=True):
    """σ_max(C (zI − A)⁻¹ B + D) at complex points z: dense solves in double precision, then
    (``refine``) two steps of iterative refinement with the residual ``B − (zI − A) x`` and the
    output ``C x + D`` computed in long double (accurate to ~cond·1e-19, not ~cond·1e-16)."""
    n = A.shape[0]
    out = np.empty(len(points))
    Al, Bl, Cl, Dl = (np.asarray(x, dtype=np.clongdouble) for x in (A, B, C, D))
    points = np.asarray(points, dtype=np.clongdouble)
    for k0 in range(0, len(points), 1000):
        zl = points[k0:k0 + 1000]
        z = zl.astype(complex)
        M = z[:, None, None] * np.eye(n)[None] - A[None]
        X = np.linalg.solve(M, np.repeat(B[None], z.size, 0))
        Xl = X.astype(np.clongdouble)
        for _ in range(2 if refine else 0):
            R = Bl[None] - (zl[:, None, None] * Xl - np.einsum("ij,kjl->kil", Al, Xl))
            Xl = Xl + np.linalg.solve(M, R.astype(complex)).astype(np.clongdouble)
        G = (np.einsum("ij,kjl->kil", Cl, Xl) + Dl[None]).astype(complex)
        if 1 in G.shape[1:]:
            out[k0:k0 + z.size] = np.sqrt(np.sum(np.abs(G) ** 2, axis=(1, 2)))
        else:
            out[k0:k0 + z.size] = np.linalg.svd(G, compute_uv=False)[:, 0]
    return out


def sweep_peak(A, B, C, D, *, dt=None):
    """Peak of σ_max over a dense, refined frequency sweep (module doc).

    ``dt=None``: continuous (points jω); otherwise discrete at unit sample time (points
    e^{jθ}, θ in [0, π]; ``dt`` is ignored apart from selecting the discrete case).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, D))
    ev = np.linalg.eigvals(A)
    if dt is None:
        to_point = lambda w: 1j * np.asarray(w, dtype=np.longdouble)  # noqa: E731
        mag = np.abs(ev)
        grid = [np.logspace(np.log10(mag.min()) - 3, np.log10(mag.max()) + 3, 10_000), [0.0]]
        for p in ev[ev.imag > 0]:
            grid.append(p.imag + (-p.real) * np.linspace(-20, 20, 401))
        hi = np.inf
    else:
        # e^{jθ} in long double: a point off the circle by 1e-16 changes |G| by 1e-16/(1 − |p|)
        to_point = lambda th: np.exp(1j * np.asarray(th, dtype=np.longdouble))  # noqa: E731
        grid = [np.linspace(0.0, np.pi, 5_001), np.logspace(-7, np.log10(np.pi), 5_000)]
        for p in ev[ev.imag > 0]:
            grid.append(np.angle(p) + (1.0 - abs(p)) * np.linspace(-20, 20, 401))
        hi = np.pi
    w = np.unique(np.clip(np.concatenate(grid), 0.0, hi))
    v = _gain(A, B, C, D, to_point(w), refine=False)  # locates the peaks
    interior = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1
    top = interior[np.argsort(v[interior])[-5:]]
    ends = [0, w.size - 1]
    best = float(np.max(_gain(A, B, C, D, to_point(w[np.r_[top, ends]]))))  # accurate values
    if dt is None:
        best = max(best, float(np.linalg.norm(D, 2)))
    for k in top:
        c = w[k]

        def neg(t, c=c):
            return -float(_gain(A, B, C, D, [to_point(c + t)])[0])

        res = minimize_scalar(neg, bounds=(w[k - 1] - c, w[k + 1] - c), method="bounded",
                              options={"xatol": 1e-15 * (w[k + 1] - w[k - 1]), "maxiter": 500})
        best = max(best, -float(res.fun))
    return best
