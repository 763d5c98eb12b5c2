"""System norms used by certificates, computed so that they are not below the true value.

* :func:`hinf_norm` — continuous H∞ norm: Hamiltonian level test (Boyd, Balakrishnan &
  Kabamba 1989) in the two-step iteration of Bruinsma & Steinbuch (1990), with a *verified
  bracket*: the lower end is always an actual evaluation ``σ_max(G(jω))`` at a witness
  frequency, the upper end (the returned value) is a level at which the Hamiltonian test says
  "no crossing" after every eigenvalue near the imaginary axis has been discharged by
  evaluations around it.
* :func:`hinf_norm_discrete` — discrete H∞ norm through the bilinear map
  ``z = (1 + s)/(1 − s)``, which maps the unit circle onto the imaginary axis and so keeps the
  peak gain exactly (Zhou, Doyle & Glover, *Robust and Optimal Control*, sec. 21.1); the
  witness evaluations are made on the discrete system itself at ``θ = 2 arctan ω``.
* :func:`h2_norm` / :func:`h2_norm_discrete` — from the controllability and the observability
  Gramian (scipy Lyapunov solvers); the larger of the two values is returned.

Why the bracket matters. At a level γ below the peak the Hamiltonian has eigenvalues exactly
on the imaginary axis; in floating point they move off it by up to about
``sqrt(eps · ‖H‖ · …)`` when two of them are close (a level just below a sharp peak), and on a
stiff system ``‖H‖`` is set by the fastest pole while the peak sits at a slow, lightly damped
one. A classification "imaginary iff ``|Re λ| ≤ tol``" with a small tolerance then takes the
level for an upper bound too early (the previous implementation was reported low by up to
1e-3 relative on such systems). Here an eigenvalue counts as *possibly imaginary* whenever
``|Re λ| ≤ AXIS_TOL · ‖H‖₁`` (a wide, conservative band), and a level is accepted only when
the maximum of ``σ_max(G(jω))`` found around every such eigenvalue (a geometric sample around
``Im λ``, then zooming with parabolic steps) stays below it. The result does not rely on the
eigenvalues being accurate, only on a crossing staying inside the band (tested with backward
errors 5e4 times the rounding of LAPACK).

Evaluations. ``σ_max`` is evaluated with one step of iterative refinement whose residual is
formed in long double, and the returned bound is enlarged by an a-posteriori bound of the
evaluation error at the peak (``‖C (zI − A)⁻¹ r‖`` for the residual r, plus the rounding of
forming it): on a lightly damped peak the plain double-precision value can be off by
``eps · cond(zI − A)``, far more than the bracket width.

Module dependencies: numpy and scipy (and the standard-library error types of
``identification.errors``; input errors raise ``DimensionError``, a ``ValueError``).

The H∞ norms run with one BLAS thread (:func:`identification._blas.single_threaded`): they
solve thousands of tiny batched systems, where OpenBLAS threads only add overhead (measured
with numpy 1.26's OpenBLAS on a loaded 2-core machine: 8× slower with two threads).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from identification._blas import single_threaded
from identification.errors import DimensionError  # standard library only

__all__ = [
    "hinf_norm",
    "h2_norm",
    "hinf_norm_discrete",
    "h2_norm_discrete",
    "bilinear_to_continuous",
    "HINF_RTOL",
    "AXIS_TOL",
]

#: Relative gap between the returned upper bound and the best evaluation of σ_max (the
#: lower end of the bracket): ``lower <= ‖G‖∞ <= returned <= (1 + 2·HINF_RTOL)·lower``.
HINF_RTOL = 1e-9
#: Eigenvalues of the Hamiltonian with ``|Re λ| <= AXIS_TOL · ‖H‖₁`` are treated as possibly
#: on the imaginary axis (and discharged by evaluations of σ_max around ``Im λ``).
AXIS_TOL = 1e-6

_CHUNK = 256  # frequencies per batched solve
#: Offsets (relative to the window half-width) of the local search around a candidate.
_OFFSETS = np.logspace(-9.0, 0.0, 19)


# --------------------------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------------------------
def _system(A, B, C, D, where: str):
    """Validate and convert a state-space quadruple; returns float arrays and (n, m, p)."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        A = np.zeros((0, 0))
    A = np.atleast_2d(A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise DimensionError(f"{where}: A must be square, got shape {A.shape}")
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    if D is None:
        if n == 0:
            raise DimensionError(f"{where}: D is required when the system has no states")
        D = np.zeros((C.size // n, B.size // n))
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    fits = ((B.shape == (n, m) or (B.ndim < 2 and B.size == n * m))
            and (C.shape == (p, n) or (C.ndim < 2 and C.size == p * n)))
    if not fits:
        raise DimensionError(f"{where}: shapes do not fit: A {A.shape}, B {B.shape}, C {C.shape}, "
                         f"D {D.shape} (expected (n, n), (n, m), (p, n), (p, m))")
    B, C = B.reshape(n, m), C.reshape(p, n)
    for name, X in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(X)):
            raise DimensionError(f"{where}: {name} has non-finite entries")
    return A, B, C, D


def _balance(A, B, C):
    """Exact diagonal similarity (powers of 2, scipy ``matrix_balance``) that balances A, then
    the power of 2 ``t`` with ``‖B t‖ ≈ ‖C / t‖`` (``G`` unchanged; keeps the Hamiltonian's
    off-diagonal blocks ``B Bᵀ`` and ``Cᵀ C`` of comparable size)."""
    if A.shape[0] == 0:
        return A, B, C
    _, (s, _) = sla.matrix_balance(A, permute=False, separate=True)
    A, B, C = A * (1.0 / s)[:, None] * s[None, :], B / s[:, None], C * s[None, :]
    nb, nc = np.linalg.norm(B), np.linalg.norm(C)
    if nb > 0 and nc > 0:
        t = 2.0 ** np.round(0.5 * np.log2(nc / nb))
        B, C = B * t, C / t
    return A, B, C


# --------------------------------------------------------------------------------------------
# frequency-response evaluation
# --------------------------------------------------------------------------------------------
def _sigma_max(G: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix of a stack ``(k, p, m)``."""
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.sqrt(np.sum(np.abs(G) ** 2, axis=(1, 2)))
    return np.linalg.norm(G, 2, axis=(1, 2))


class _Gain:
    """``ω ↦ σ_max(C (z(ω) I − A)⁻¹ B + D)`` evaluated accurately, vectorized over ω.

    ``z(ω) = jω`` (continuous) or ``z(ω) = exp(2j·arctan ω)`` (discrete, the bilinear image of
    jω; computed in long double so that the point lies on the unit circle to ~1e-19). Each
    solve is a batched LU in double precision followed by one step of iterative refinement
    whose residual ``B − (z I − A) X`` is formed in long double (Higham, *Accuracy and
    Stability of Numerical Algorithms*, ch. 12: mixed-precision refinement gives a solution
    accurate to working precision when ``cond(zI − A) · eps < 1``).
    """

    def __init__(self, A, B, C, D, *, discrete: bool):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.discrete = discrete
        self._Al = A.astype(np.longdouble)
        self._Bl = B.astype(np.clongdouble)
        self._Cl = C.astype(np.clongdouble)
        self._eye = np.eye(A.shape[0])

    def points(self, w: np.ndarray) -> np.ndarray:
        """Evaluation points z(ω), complex long double, shape (k,)."""
        w = np.abs(np.atleast_1d(np.asarray(w, dtype=np.longdouble)))
        if self.discrete:
            return np.exp(2j * np.arctan(w)).astype(np.clongdouble)
        return (1j * w).astype(np.clongdouble)

    def solve(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``X = (z I − A)⁻¹ B`` refined (complex long double, (k, n, m)) and the double
        matrices ``z I − A`` (k, n, n)."""
        M = z.astype(complex)[:, None, None] * self._eye - self.A
        X = np.linalg.solve(M, np.broadcast_to(self.B, (z.size,) + self.B.shape)).astype(np.clongdouble)
        R = self._Bl - (z[:, None, None] * X - np.einsum("ij,kjl->kil", self._Al, X))
        X = X + np.linalg.solve(M, R.astype(complex))
        return X, M

    def __call__(self, w, *, refine: bool = True) -> np.ndarray:
        """σ_max at frequencies ``w`` (rad/s), shape (k,); ``refine=False``: plain double
        precision (only to locate peaks; every value that becomes a bound is refined)."""
        if not refine:
            z = self.points(w).astype(complex)
            out = np.empty(z.size)
            for k0 in range(0, z.size, _CHUNK):
                zk = z[k0:k0 + _CHUNK]
                M = zk[:, None, None] * self._eye - self.A
                X = np.linalg.solve(M, np.broadcast_to(self.B, (zk.size,) + self.B.shape))
                out[k0:k0 + _CHUNK] = _sigma_max(self.C @ X + self.D)
            return out
        z = self.points(w)
        out = np.empty(z.size)
        for k0 in range(0, z.size, _CHUNK):
            X, _ = self.solve(z[k0:k0 + _CHUNK])
            G = np.einsum("ij,kjl->kil", self._Cl, X).astype(complex) + self.D
            out[k0:k0 + _CHUNK] = _sigma_max(G)
        return out

    def rounding(self, w: float) -> float:
        """A-posteriori bound on the relative error of ``self(w)``.

        With the refined ``X`` and its residual ``r = B − (zI − A) X`` (long double), the exact
        ``G − Ĝ = C (zI − A)⁻¹ r``, so ``|σ − σ̂| <= ‖C (zI − A)⁻¹‖ ‖r‖`` plus the rounding
        of forming ``r`` and ``C X`` (``n · eps_ld`` times the sizes involved) and of the
        singular value (a few eps).
        """
        z = self.points(np.array([w]))
        X, M = self.solve(z)
        Xl, M = X[0], M[0]
        R = self._Bl - (z[0] * Xl - self._Al @ Xl)
        X = Xl.astype(complex)
        sig = float(_sigma_max((self.C @ X + self.D)[None])[0])
        if sig == 0.0:
            return 0.0
        CR = np.linalg.solve(M.conj().T, self.C.conj().T).conj().T
        n = self.A.shape[0]
        eps, eps_r = float(np.finfo(float).eps), float(np.finfo(np.longdouble).eps)
        # componentwise: |rounding of r| <= n eps_ld (|zI − A| |X| + |B|), likewise for C X
        r_round = n * eps_r * (np.abs(M) @ np.abs(X) + np.abs(self.B))
        err = (np.linalg.norm(CR @ R.astype(complex), 2)
               + np.linalg.norm(np.abs(CR) @ r_round, 2)
               + np.linalg.norm(n * eps_r * (np.abs(self.C) @ np.abs(X)), 2))
        return float(4.0 * eps + 2.0 * err / sig)


# --------------------------------------------------------------------------------------------
# Hamiltonian level test
# --------------------------------------------------------------------------------------------
def _hamiltonian(A, B, C, D, gamma: float) -> np.ndarray:
    """Hamiltonian of ``G/γ``: has an eigenvalue ``jω`` iff some σ_i(G(jω)) = γ.

    With ``B̃ = B/√γ``, ``C̃ = C/√γ``, ``D̃ = D/γ``, ``R = I − D̃ᵀD̃``, ``S = I − D̃D̃ᵀ``::

        H = [[A + B̃ R⁻¹ D̃ᵀ C̃,   B̃ R⁻¹ B̃ᵀ        ],
             [−C̃ᵀ S⁻¹ C̃,        −(A + B̃ R⁻¹ D̃ᵀ C̃)ᵀ]]
    """
    sg = np.sqrt(gamma)
    Bg, Cg, Dg = B / sg, C / sg, D / gamma
    m, p = Dg.shape[1], Dg.shape[0]
    R = np.eye(m) - Dg.T @ Dg
    S = np.eye(p) - Dg @ Dg.T
    F = A + Bg @ np.linalg.solve(R, Dg.T @ Cg)
    top = np.hstack([F, Bg @ np.linalg.solve(R, Bg.T)])
    bot = np.hstack([-Cg.T @ np.linalg.solve(S, Cg), -F.T])
    return np.vstack([top, bot])


def _near_axis(H: np.ndarray) -> tuple[np.ndarray, float]:
    """Eigenvalues of H with ``Im λ >= 0`` that may lie on the imaginary axis, and ``‖H‖₁``."""
    lam = np.linalg.eigvals(H)
    scale = float(np.linalg.norm(H, 1))
    near = lam[(np.abs(lam.real) <= AXIS_TOL * scale) & (lam.imag >= 0.0)]
    return near, scale


# --------------------------------------------------------------------------------------------
# local maximization around a witness frequency
# --------------------------------------------------------------------------------------------
def _local_max(f, wc, r) -> tuple[np.ndarray, np.ndarray]:
    """Largest σ_max found in ``[wc_i − r_i, wc_i + r_i]`` for each candidate i (ω >= 0; σ is
    even in ω), all candidates batched into the same evaluations.

    A geometric sample of offsets ``±(1e-9 … 1) r`` around ``wc`` (so that a peak of any width
    next to ``wc`` is seen; plain double precision, it only locates), then zooming with refined
    evaluations: 17 points around the current centre, the centre moved to the vertex of the
    parabola through the best sample and its neighbours, the width divided by 8, until the
    samples are flat to 1e-13 (relative) or the width reaches the floating-point spacing of ω.

    Parameters
    ----------
    wc, r : array_like, shape (k,)
        Centres and half-widths, rad/s.

    Returns
    -------
    value, omega : ndarray, shape (k,)
    """
    wc = np.atleast_1d(np.asarray(wc, dtype=float))
    r = np.atleast_1d(np.asarray(r, dtype=float))
    k = wc.size
    base = np.concatenate([-_OFFSETS[::-1], [0.0], _OFFSETS])
    off = r[:, None] * base[None, :]
    v = f((wc[:, None] + off).ravel(), refine=False).reshape(k, -1)  # locate only
    j = np.argmax(v, axis=1)
    rows = np.arange(k)
    c = off[rows, j]
    best = f(wc + c)  # the values that count are refined
    at = c.copy()  # offset of the best value
    h = 0.5 * (off[rows, np.minimum(j + 1, base.size - 1)] - off[rows, np.maximum(j - 1, 0)])
    floor = 4.0 * np.finfo(float).eps * np.maximum(np.abs(wc + c), r)
    grid = np.linspace(-1.0, 1.0, 17)
    active = h > floor
    for _ in range(40):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        t = c[idx, None] + h[idx, None] * grid[None, :]
        vt = f((wc[idx, None] + t).ravel()).reshape(idx.size, -1)
        jj = np.argmax(vt, axis=1)
        sub = np.arange(idx.size)
        vmax = vt[sub, jj]
        up = vmax > best[idx]
        best[idx[up]] = vmax[up]
        at[idx[up]] = t[sub, jj][up]
        flat = (np.max(vt, axis=1) - np.min(vt, axis=1)) <= 1e-13 * np.maximum(best[idx], 1e-300)
        inner = (jj > 0) & (jj < grid.size - 1)
        # parabola through the best sample and its neighbours (inner ones only)
        jm, jp = np.clip(jj - 1, 0, grid.size - 1), np.clip(jj + 1, 0, grid.size - 1)
        y0, y1, y2 = vt[sub, jm], vt[sub, jj], vt[sub, jp]
        den = y0 - 2.0 * y1 + y2
        step = h[idx] * (grid[1] - grid[0])
        use = inner & (den < 0.0)
        vertex = t[sub, jj] + np.where(use, 0.5 * (y0 - y2) / np.where(use, den, -1.0) * step, 0.0)
        c[idx] = vertex  # the centre of the next sample (the best value is kept separately)
        h[idx] = np.where(inner, 0.125 * h[idx], h[idx])  # at an end: slide, keep the width
        active[idx] = ~flat & (h[idx] > floor[idx])
    # the final centres (parabola vertices) have not been evaluated yet
    vc = f(wc + c)
    take = vc > best
    best[take] = vc[take]
    at[take] = c[take]
    return best, np.abs(wc + at)


# --------------------------------------------------------------------------------------------
# the bracketed iteration
# --------------------------------------------------------------------------------------------
def _witness_frequencies(poles: np.ndarray) -> np.ndarray:
    """0, the pole magnitudes and imaginary parts, and a coarse log grid around them, rad/s."""
    mag = np.abs(poles)
    mag = mag[mag > 0]
    w = [np.zeros(1), np.abs(poles.imag), mag]
    if mag.size:
        lo, hi = np.log10(mag.min()) - 1.0, np.log10(mag.max()) + 1.0
        w.append(np.logspace(lo, hi, int(np.clip(4 * (hi - lo), 12, 120))))
    return np.unique(np.concatenate(w))


def _window(lam: complex, scale: float) -> float:
    """Half-width of the local search around a possibly-imaginary eigenvalue λ: a few times
    its distance to the axis, at least the eigenvalue error allowed by the band."""
    return max(8.0 * abs(lam.real), 1e-9 * max(abs(lam.imag), 1e-300), 1e-2 * AXIS_TOL * scale)


def _bracket(f: _Gain, hamiltonian, w0: np.ndarray, d_norm: float, rtol: float, max_iter: int):
    """Verified bracket ``(lower, upper, ω_lower)`` of the peak of ``f`` (see module doc).

    ``f(ω)`` evaluates σ_max at frequencies ω (rad/s, of the continuous problem) and
    ``hamiltonian(γ)`` returns the Hamiltonian matrix at a level γ > ‖D‖.
    """
    v = f(w0)
    k = int(np.argmax(v))
    lower, w_low = float(v[k]), float(w0[k])
    if d_norm > lower:
        lower, w_low = d_norm, float("inf")
    if lower == 0.0:
        # σ_max vanishes at >= 12 + 2n distinct frequencies: the rational G is identically 0
        return 0.0, 0.0, 0.0
    searched: list[tuple[float, float]] = []  # local searches done: (centre, half-width), rad/s
    for _ in range(max_iter):
        gamma = (1.0 + 2.0 * rtol) * lower
        near, scale = _near_axis(hamiltonian(gamma))
        if near.size == 0:
            return lower, gamma, w_low
        wc = np.sort(np.abs(near.imag))
        pts = np.concatenate([wc, 0.5 * (wc[:-1] + wc[1:])])
        vals = f(pts)
        j = int(np.argmax(vals))
        if vals[j] > lower:
            lower, w_low = float(vals[j]), float(pts[j])
            if vals[j] > gamma / (1.0 + rtol):
                continue
        # no progress from the mid-points: maximize around every possibly-imaginary eigenvalue
        # (a search resolves peaks near its centre only — geometric sample — so a candidate is
        # skipped only when an earlier search had the same centre and at least the same width)
        todo_w, todo_r = [], []
        for lam in near:
            w_c, r = abs(lam.imag), _window(lam, scale)
            done = searched + list(zip(todo_w, todo_r, strict=True))
            if any(abs(w_c - c0) <= 1e-12 * max(w_c, 1e-300) and r <= r0 for c0, r0 in done):
                continue
            todo_w.append(w_c)
            todo_r.append(r)
        searched.extend(zip(todo_w, todo_r, strict=True))
        improved = False
        if todo_w:
            vals, ws = _local_max(f, todo_w, todo_r)
            j = int(np.argmax(vals))
            if vals[j] > lower:
                improved = vals[j] > gamma / (1.0 + rtol)
                lower, w_low = float(vals[j]), float(ws[j])
        if not improved:
            return lower, gamma, w_low
    return _fallback(f, hamiltonian, lower, w_low)


def _fallback(f: _Gain, hamiltonian, lower: float, w_low: float):
    """A valid (possibly loose) upper bound when the iteration did not converge: levels
    ``lower · 2^(k/4)`` until every possibly-imaginary eigenvalue is discharged."""
    gamma = lower
    for _ in range(400):
        gamma *= 2.0 ** 0.25
        near, scale = _near_axis(hamiltonian(gamma))
        if near.size == 0:
            return lower, gamma, w_low
        vals, ws = _local_max(f, np.abs(near.imag), [_window(lam, scale) for lam in near])
        j = int(np.argmax(vals))
        if vals[j] > lower:
            lower, w_low = float(vals[j]), float(ws[j])
        if vals[j] < gamma:
            return lower, gamma, w_low
    return lower, float("inf"), w_low


def _with_rounding(f: _Gain, upper: float, w_low: float) -> float:
    """The bracket's upper end enlarged by the rounding bound of the evaluation at the peak."""
    if not np.isfinite(upper) or upper == 0.0 or not np.isfinite(w_low):
        return float(upper)
    return float(upper * (1.0 + f.rounding(w_low)))


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------
@single_threaded()
def hinf_norm(A, B, C, D, *, rtol: float = HINF_RTOL, max_iter: int = 60) -> float:
    """H∞ norm of a continuous system, as a verified upper bound; ``inf`` if not stable.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m), or None (zero)
    rtol : float
        Relative width of the returned bracket (see :data:`HINF_RTOL`).
    max_iter : int
        Bracket iterations before the fallback (a coarser level search) takes over.

    Returns
    -------
    float
        ``γ >= ‖G‖∞`` with ``γ <= (1 + 2 rtol)(1 + e) · σ̂`` where σ̂ is the largest evaluated
        ``σ_max(G(jω))`` and ``e`` the bound of its evaluation error (usually ~1e-15),
        ``G(s) = C (sI − A)⁻¹ B + D``; units those of G. ``inf`` when A has an eigenvalue
        with ``Re λ >= 0``.
    """
    A, B, C, D = _system(A, B, C, D, "hinf_norm")
    d_norm = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if A.shape[0] == 0:
        return d_norm
    poles = np.linalg.eigvals(A)
    if np.any(poles.real >= 0.0):
        return float("inf")
    A, B, C = _balance(A, B, C)
    f = _Gain(A, B, C, D, discrete=False)
    _, upper, w_low = _bracket(f, lambda g: _hamiltonian(A, B, C, D, g),
                               _witness_frequencies(poles), d_norm, rtol, max_iter)
    return _with_rounding(f, upper, w_low)


def bilinear_to_continuous(A, B, C, D):
    """Continuous system with the same frequency response on the imaginary axis as the
    discrete one on the unit circle: ``G_c(s) = G_d((1 + s)/(1 − s))``.

    Needs ``A + I`` invertible (no discrete pole at z = −1). Stable discrete ⇔ stable
    continuous; the H∞ norms are equal, and ``G_c(jω) = G_d(e^{jθ})`` with ``θ = 2 arctan ω``.
    """
    A, B, C, D = _system(A, B, C, D, "bilinear_to_continuous")
    n = A.shape[0]
    M = np.linalg.inv(A + np.eye(n))
    Ac = (A - np.eye(n)) @ M
    Bc = np.sqrt(2.0) * M @ B
    Cc = np.sqrt(2.0) * C @ M
    Dc = D - C @ M @ B
    return Ac, Bc, Cc, Dc


@single_threaded()
def hinf_norm_discrete(A, B, C, D, *, rtol: float = HINF_RTOL, max_iter: int = 60) -> float:
    """H∞ norm ``max_θ σ_max(C (e^{jθ} I − A)⁻¹ B + D)`` of a discrete system, as a verified
    upper bound; ``inf`` if not Schur stable (spectral radius >= 1).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m), or None (zero)

    Returns
    -------
    float
        Upper bound within ``2 rtol`` (relative) of the largest evaluated gain; the
        Hamiltonian test runs on the bilinear image, the witness evaluations on the discrete
        system itself (frequency θ = 2 arctan ω, rad/sample).
    """
    A, B, C, D = _system(A, B, C, D, "hinf_norm_discrete")
    d_norm = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if A.shape[0] == 0:
        return d_norm
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    A, B, C = _balance(A, B, C)
    Ac, Bc, Cc, Dc = bilinear_to_continuous(A, B, C, D)
    Ac, Bc, Cc = _balance(Ac, Bc, Cc)

    f = _Gain(A, B, C, D, discrete=True)
    poles_c = np.linalg.eigvals(Ac)
    w0 = np.concatenate([_witness_frequencies(poles_c), [1e300]])  # 1e300 ↦ θ = π
    _, upper, w_low = _bracket(f, lambda g: _hamiltonian(Ac, Bc, Cc, Dc, g), w0, 0.0, rtol, max_iter)
    return _with_rounding(f, upper, w_low)


def _h2_from_gramians(Wc: np.ndarray, Wo: np.ndarray, B, C, d2: float) -> float:
    a = float(np.trace(C @ Wc @ C.T)) + d2
    b = float(np.trace(B.T @ Wo @ B)) + d2
    return float(np.sqrt(max(a, b, 0.0)))


def h2_norm(A, B, C, D=None) -> float:
    """H2 norm of a continuous system; ``inf`` if not stable or ``D ≠ 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m), or None

    Returns
    -------
    float
        ``max(sqrt(tr(C Wc Cᵀ)), sqrt(tr(Bᵀ Wo B)))`` with ``A Wc + Wc Aᵀ + B Bᵀ = 0`` and
        ``Aᵀ Wo + Wo A + Cᵀ C = 0`` (equal in exact arithmetic; the larger is returned so that
        rounding in one Lyapunov solve cannot lower the value). Units: those of G times s^-1/2.
    """
    A, B, C, D = _system(A, B, C, D, "h2_norm")
    if np.any(D != 0):
        return float("inf")
    if A.shape[0] == 0:
        return 0.0
    if np.any(np.linalg.eigvals(A).real >= 0):
        return float("inf")
    A, B, C = _balance(A, B, C)
    Wc = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Wo = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    return _h2_from_gramians(Wc, Wo, B, C, 0.0)


def h2_norm_discrete(A, B, C, D=None) -> float:
    """H2 norm of a discrete system; ``inf`` if not Schur stable.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m), or None

    Returns
    -------
    float
        ``sqrt(Σ_k ‖g_k‖_F²)`` over the impulse response ``g_0 = D``, ``g_k = C A^{k−1} B``:
        ``max`` of ``sqrt(tr(C Wc Cᵀ + D Dᵀ))`` and ``sqrt(tr(Bᵀ Wo B + Dᵀ D))`` with
        ``Wc = A Wc Aᵀ + B Bᵀ`` and ``Wo = Aᵀ Wo A + Cᵀ C``.
    """
    A, B, C, D = _system(A, B, C, D, "h2_norm_discrete")
    d2 = float(np.sum(D ** 2))
    if A.shape[0] == 0:
        return float(np.sqrt(d2))
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    A, B, C = _balance(A, B, C)
    Wc = sla.solve_discrete_lyapunov(A, B @ B.T)
    Wo = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    return _h2_from_gramians(Wc, Wo, B, C, d2)
