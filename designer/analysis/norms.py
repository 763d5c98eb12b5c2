"""System norms used by certificates (independent of any LMI solver).

* :func:`hinf_norm` — continuous H∞ norm by Hamiltonian bisection (Boyd, Balakrishnan &
  Kabamba 1989; Bruinsma & Steinbuch 1990).
* :func:`hinf_norm_discrete` — discrete H∞ norm through the bilinear map
  ``z = (1 + s)/(1 − s)``, which maps the unit circle onto the imaginary axis and so keeps the
  peak gain exactly (Zhou, Doyle & Glover, *Robust and Optimal Control*, sec. 21.1).
* :func:`h2_norm` / :func:`h2_norm_discrete` — from the controllability Gramian (scipy
  Lyapunov solvers).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["hinf_norm", "h2_norm", "hinf_norm_discrete", "h2_norm_discrete", "HINF_RTOL",
           "bilinear_to_continuous"]

#: Relative accuracy of the H∞ bisection (the returned value is an upper bound).
HINF_RTOL = 1e-9


def _sigma_max(A, B, C, D, w: float) -> float:
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
    return float(np.linalg.norm(G, 2))


def hinf_norm(A, B, C, D, *, rtol: float = HINF_RTOL, max_iter: int = 200) -> float:
    """H∞ norm of a continuous system (upper bound within ``rtol``); ``inf`` if not stable.

    Two-step Hamiltonian iteration (Bruinsma & Steinbuch 1990): the Hamiltonian at level γ
    has imaginary eigenvalues iff γ < ‖G‖∞; the mid-points between them raise the lower
    bound quadratically. Units: those of ``C (sI − A)⁻¹ B + D``.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return float(np.linalg.norm(D, 2))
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
        H = np.block(
            [
                [A - B @ Ri @ D.T @ C, -g * B @ Ri @ B.T],
                [g * C.T @ np.linalg.solve(S, C), -A.T + C.T @ D @ Ri @ B.T],
            ]
        )
        lam = np.linalg.eigvals(H)
        scale = max(1.0, float(np.max(np.abs(lam))))
        imag = np.sort(lam[(np.abs(lam.real) <= 1e-9 * scale) & (lam.imag >= 0)].imag)
        if imag.size == 0:
            return g
        if imag.size == 1:
            mids = imag
        else:
            mids = 0.5 * (imag[:-1] + imag[1:])
        new = max(_sigma_max(A, B, C, D, w) for w in mids)
        if new <= lb * (1.0 + rtol):
            return g
        lb = new
    return (1.0 + 2.0 * rtol) * lb


def h2_norm(A, B, C, D=None) -> float:
    """H2 norm ``sqrt(tr(C P Cᵀ))`` with ``A P + P Aᵀ + B Bᵀ = 0``; ``inf`` if unstable or D ≠ 0."""
    A, B, C = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C))
    if D is not None and np.any(np.asarray(D) != 0):
        return float("inf")
    if A.shape[0] == 0:
        return 0.0
    if np.any(np.linalg.eigvals(A).real >= 0):
        return float("inf")
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(max(np.trace(C @ P @ C.T), 0.0)))


def bilinear_to_continuous(A, B, C, D):
    """Continuous system with the same frequency response on the imaginary axis as the
    discrete one on the unit circle: ``G_c(s) = G_d((1 + s)/(1 − s))``.

    Needs ``A + I`` invertible (no discrete pole at z = −1). Stable discrete ⇔ stable
    continuous; the H∞ norms are equal.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, D))
    n = A.shape[0]
    M = np.linalg.inv(A + np.eye(n))
    Ac = (A - np.eye(n)) @ M
    Bc = np.sqrt(2.0) * M @ B
    Cc = np.sqrt(2.0) * C @ M
    Dc = D - C @ M @ B
    return Ac, Bc, Cc, Dc


def hinf_norm_discrete(A, B, C, D, *, rtol: float = HINF_RTOL) -> float:
    """H∞ norm of a discrete system ``max_θ σ(C (e^{jθ} I − A)⁻¹ B + D)``; ``inf`` if not
    Schur stable (spectral radius >= 1)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.shape[0] and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    if A.shape[0] == 0:
        return float(np.linalg.norm(np.atleast_2d(np.asarray(D, dtype=float)), 2))
    return hinf_norm(*bilinear_to_continuous(A, B, C, D), rtol=rtol)


def h2_norm_discrete(A, B, C, D=None) -> float:
    """H2 norm ``sqrt(tr(C P Cᵀ + D Dᵀ))`` with ``P = A P Aᵀ + B Bᵀ``; ``inf`` if not Schur stable."""
    A, B, C = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C))
    d2 = 0.0 if D is None else float(np.sum(np.asarray(D, dtype=float) ** 2))
    if A.shape[0] == 0:
        return float(np.sqrt(d2))
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    P = sla.solve_discrete_lyapunov(A, B @ B.T)
    return float(np.sqrt(max(np.trace(C @ P @ C.T) + d2, 0.0)))
