"""Certification of a gain, independent of the LMI solver (both domains).

Everything here is recomputed from ``K`` (and, for the Lyapunov certificate, ``X``) with plain
linear algebra: closed-loop eigenvalues judged against the exact s-plane specification
(discrete eigenvalues mapped back by ``s = log(z)/dt``), stability, the H∞ norm by
Hamiltonian bisection (continuous; discrete through the bilinear map) and the H2 norm from
the controllability Gramian (:mod:`designer.analysis.norms`), and the LMIs re-evaluated in
numpy at the returned ``(X, Y = K X)`` without any margin, which give the bounds that hold on
the whole polytope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from designer.analysis.norms import HINF_RTOL, h2_norm, h2_norm_discrete, hinf_norm, hinf_norm_discrete

__all__ = [
    "hinf_norm",
    "h2_norm",
    "hinf_norm_discrete",
    "h2_norm_discrete",
    "closed_loop",
    "Check",
    "Certification",
    "certify_state_feedback",
    "certify_gain_poles",
    "lmi_certificate",
    "HINF_RTOL",
    "BOUND_RTOL",
    "MAX_STORED_POINTS",
]

#: A norm counts as "not above the bound" when norm <= bound · (1 + BOUND_RTOL).
BOUND_RTOL = 1e-6
#: At most this many random convex combinations are checked and stored.
MAX_STORED_POINTS = 300


def closed_loop(vertex, K: np.ndarray) -> dict:
    """Closed-loop matrices of thesis (5.5.4) for ``u = K x``."""
    Acl = vertex.A + vertex.B2 @ K
    out = {"A": Acl, "B": vertex.B1, "C1": vertex.C1 + vertex.D12 @ K, "D11": vertex.D11}
    if vertex.C2 is not None:
        out["C2"] = vertex.C2 + vertex.D22 @ K
    return out


@dataclass(frozen=True)
class Check:
    """One certification check: ``name``, pass/fail ``ok``, human-readable ``detail``."""

    name: str
    ok: bool
    detail: str

    def to_dict(self):
        return {"name": self.name, "ok": bool(self.ok), "detail": self.detail}


def _pairs(ps):
    return [[float(p.real), float(p.imag)] for p in np.ravel(ps)]


@dataclass(frozen=True)
class Certification:
    """Outcome of all checks.

    Attributes
    ----------
    checks : tuple of Check
    vertex_poles : tuple of ndarray (n,) complex, closed-loop eigenvalues per vertex (rad/s for
        continuous designs, z for discrete ones)
    vertex_in_region : tuple of bool
    vertex_hinf, vertex_h2 : tuple of float (``nan`` when the channel is absent)
    random_count : int ; random_all_in_region : bool ; random_poles : ndarray complex (count·n,)
    """

    checks: tuple
    vertex_poles: tuple
    vertex_in_region: tuple
    vertex_hinf: tuple = ()
    vertex_h2: tuple = ()
    random_count: int = 0
    random_all_in_region: bool = True
    random_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def failed(self) -> list[str]:
        return [c.name for c in self.checks if not c.ok]

    def with_checks(self, extra) -> Certification:
        from dataclasses import replace

        return replace(self, checks=self.checks + tuple(extra))

    def to_dict(self) -> dict:
        return {
            "checks": [c.to_dict() for c in self.checks],
            "random_points": {
                "count": int(self.random_count),
                "all_in_region": bool(self.random_all_in_region),
                "poles": _pairs(self.random_poles),
            },
        }


EMPTY_CERTIFICATION_DICT = {"checks": [], "random_points": {"count": 0, "all_in_region": False, "poles": []}}


def _stable_margin(eigs, dt):
    eigs = np.asarray(eigs, dtype=complex)
    return -eigs.real if dt == 0 else 1.0 - np.abs(eigs)


def certify_gain_poles(pairs, K, region, *, random_pairs=None, name="poles", dt: float = 0.0) -> tuple:
    """Eigenvalues of ``A_i + B_i K`` for each pair and the region and stability checks.

    The region is the exact s-plane specification; discrete eigenvalues (``dt > 0``) are
    mapped back by ``log(z)/dt``. Returns ``(poles, inside, checks, random_poles, all_inside)``.
    """
    poles = tuple(np.linalg.eigvals(A + B @ K) for A, B in pairs)
    inside = tuple(bool(np.all(region.eig_margin(p, dt) > 0)) for p in poles)
    worst = min(float(np.min(region.eig_margin(p, dt))) for p in poles)
    where = "" if dt == 0 else f" (z mapped back by log(z)/dt, dt = {dt:g} s)"
    checks = [
        Check(
            f"{name}_in_region",
            all(inside),
            f"closed-loop eigenvalues of every vertex inside {region.describe()}{where}: "
            f"{sum(inside)}/{len(inside)} vertices, smallest margin {worst:.4g} rad/s",
        )
    ]
    stab = min(float(np.min(_stable_margin(p, dt))) for p in poles)
    rpoles = np.zeros(0, dtype=complex)
    rall = True
    if random_pairs:
        rp = [np.linalg.eigvals(A + B @ K) for A, B in random_pairs]
        rpoles = np.concatenate(rp)
        margins = region.eig_margin(rpoles, dt)
        rall = bool(np.all(margins > 0))
        stab = min(stab, float(np.min(_stable_margin(rpoles, dt))))
        checks.append(
            Check(
                f"random_{name}_in_region",
                rall,
                f"{len(rp)} random convex combinations, smallest margin {float(np.min(margins)):.4g} rad/s",
            )
        )
    what = "max Re" if dt == 0 else "max |z|"
    val = -stab if dt == 0 else 1.0 - stab
    checks.append(Check(f"{name}_stable", bool(stab > 0),
                        f"closed loop stable at every vertex and random point: {what} {val:.6g} "
                        f"(must be < {0 if dt == 0 else 1})"))
    return poles, inside, checks, rpoles, rall


def vertex_norms(polytope, K) -> tuple[list, list]:
    """Actual H∞ and H2 norms of the closed loop at every vertex (discrete norms if dt > 0)."""
    hinf_f, h2_f = (hinf_norm, h2_norm) if polytope.dt == 0 else (hinf_norm_discrete, h2_norm_discrete)
    hinf_vals, h2_vals = [], []
    for v in polytope.vertices:
        cl = closed_loop(v, K)
        hinf_vals.append(hinf_f(cl["A"], cl["B"], cl["C1"], cl["D11"]))
        h2_vals.append(h2_f(cl["A"], cl["B"], cl["C2"]) if "C2" in cl else float("nan"))
    return hinf_vals, h2_vals


def certify_state_feedback(
    polytope,
    K,
    region,
    *,
    hinf_bound=None,
    h2_bound=None,
    lmi_residual=None,
    random_count: int = 200,
    seed: int = 0,
) -> Certification:
    """Independent checks of ``u = K x`` on every vertex and random interior points.

    Parameters
    ----------
    polytope : Polytope (in the user's state basis; ``polytope.dt`` selects the domain)
    K : ndarray (m, n)
    region : Region (exact s-plane specification)
    hinf_bound, h2_bound : float or None
        Bounds reported by the LMI; each vertex norm must not exceed them.
    lmi_residual : (bool, str) or None
        Whether the LMIs re-evaluated in numpy at the returned (X, K) hold strictly, and a
        description of the eigenvalues found.
    random_count : int
        Random convex combinations (Dirichlet, ``seed``); capped at MAX_STORED_POINTS.
    """
    K = np.asarray(K, dtype=float)
    dt = polytope.dt
    count = int(min(max(random_count, 0), MAX_STORED_POINTS))
    rng = np.random.default_rng(seed)
    W = polytope.random_weights(count, rng) if count else np.zeros((0, len(polytope)))
    rand = [polytope.at(w) for w in W]
    poles, inside, checks, rpoles, rall = certify_gain_poles(
        [(v.A, v.B2) for v in polytope.vertices],
        K,
        region,
        random_pairs=[(v.A, v.B2) for v in rand],
        name="poles",
        dt=dt,
    )
    hinf_vals, h2_vals = vertex_norms(polytope, K)
    kind = "Hamiltonian bisection" if dt == 0 else "bilinear map + Hamiltonian bisection"
    if hinf_bound is not None:
        worst = max(hinf_vals)
        checks.append(
            Check(
                "hinf_bound",
                bool(worst <= hinf_bound * (1 + BOUND_RTOL)),
                f"largest vertex H-inf norm {worst:.6g} ({kind}) vs bound {hinf_bound:.6g}",
            )
        )
    if h2_bound is not None:
        worst = max(h2_vals)
        checks.append(
            Check(
                "h2_bound",
                bool(worst <= h2_bound * (1 + BOUND_RTOL)),
                f"largest vertex H2 norm {worst:.6g} ({'Lyapunov' if dt == 0 else 'Stein'}) "
                f"vs bound {h2_bound:.6g}",
            )
        )
    if lmi_residual is not None:
        ok, what = lmi_residual
        checks.append(Check("lmi_certificate", bool(ok), f"LMIs re-evaluated in numpy at (X, K): {what}"))
    return Certification(tuple(checks), poles, inside, tuple(hinf_vals), tuple(h2_vals), count, rall, rpoles)


# ---------------------------------------------------------------------------------------
# the LMIs re-evaluated in numpy at a fixed (X, K)
# ---------------------------------------------------------------------------------------
def _sym(M):
    return 0.5 * (M + M.T)


def _maxeig(M) -> float:
    return float(np.max(np.linalg.eigvalsh(_sym(M))))


def _level_bisection(lam, *, rtol=1e-12) -> tuple[float, float]:
    """Smallest γ with ``lam(γ) < 0`` for a decreasing ``lam`` (bisection); ``(γ, lam(γ))``."""
    hi, k = 1.0, 0
    while lam(hi) >= 0 and k < 200:
        hi *= 2.0
        k += 1
    if lam(hi) >= 0:
        return float("inf"), lam(hi)
    lo = 0.0
    for _ in range(200):
        if hi - lo <= rtol * hi:
            break
        mid = 0.5 * (lo + hi)
        if lam(mid) < 0:
            hi = mid
        else:
            lo = mid
    return hi, lam(hi)


def lmi_certificate(polytope, X, K, pieces, *, hinf: bool, h2: bool, form: str = "squared") -> dict:
    """The synthesis LMIs at fixed ``(X, Y = K X)``, no margins; the bounds they prove.

    Parameters
    ----------
    polytope : Polytope (the basis ``X`` and ``K`` are written in; ``dt`` selects the domain)
    X : (n, n) ; K : (m, n)
    pieces : sequence of region pieces (the LMI region, in the plane of the domain)
    hinf, h2 : bool ; form : {"squared", "linear"}

    Returns ``x_min_eig`` (> 0), ``region_max_eig`` and ``lyap_max_eig`` (< 0; for discrete
    designs the latter is ``−λmin`` of ``[[X, A X, B1], [·, X, 0], [·, 0, I]]``), ``hinf``
    (smallest γ the LMI proves at this X, over all vertices: Schur complement for the squared
    form, bisection for the linear one), ``h2 = sqrt(max_i tr(C_i X C_iᵀ))`` with
    ``C_i = C2_i + D22_i K`` (convex in the vertex weights, so the vertex maximum bounds the
    polytope), and ``ok``. Every LMI is affine in the vertex data at fixed ``(X, Y)``, so
    holding at the vertices means holding on the polytope.
    """
    Xs = _sym(np.asarray(X, dtype=float))
    K = np.asarray(K, dtype=float)
    Y = K @ Xs
    discrete = polytope.dt > 0
    n = Xs.shape[0]
    out = {"x_min_eig": float(np.min(np.linalg.eigvalsh(Xs))), "region_max_eig": -np.inf,
           "lyap_max_eig": -np.inf, "hinf": None, "h2": None}
    Ls = [p.LM() for p in pieces]
    gs, h2s = [], []
    for v in polytope.vertices:
        AX = v.A @ Xs + v.B2 @ Y
        for L, M in Ls:
            F = np.kron(L, Xs) + np.kron(M, AX) + np.kron(M.T, AX.T)
            out["region_max_eig"] = max(out["region_max_eig"], _maxeig(F))
        if not (hinf or h2):
            continue
        nw = v.B1.shape[1]
        if discrete:
            W = np.block([[Xs, AX, v.B1], [AX.T, Xs, np.zeros((n, nw))],
                          [v.B1.T, np.zeros((nw, n)), np.eye(nw)]])
            W = _sym(W)
            lyap = -float(np.min(np.linalg.eigvalsh(W)))
        else:
            W = _sym(np.block([[AX + AX.T, v.B1], [v.B1.T, -np.eye(nw)]]))
            lyap = float(np.max(np.linalg.eigvalsh(W)))
        if h2 or (hinf and form == "squared"):
            out["lyap_max_eig"] = max(out["lyap_max_eig"], lyap)
        if hinf:
            CX = v.C1 @ Xs + v.D12 @ Y
            p1 = CX.shape[0]
            if form == "squared":
                Z = np.hstack([np.zeros((p1, n)), CX, v.D11]) if discrete else np.hstack([CX, v.D11])
                G = Z @ np.linalg.solve(W, Z.T)
                gs.append(_maxeig(G if discrete else -G))
            else:
                if discrete:
                    def lam(g, AX=AX, CX=CX, v=v, nw=nw, p1=p1):
                        H = np.block([[Xs, AX, v.B1, np.zeros((n, p1))],
                                      [AX.T, Xs, np.zeros((n, nw)), CX.T],
                                      [v.B1.T, np.zeros((nw, n)), g * np.eye(nw), v.D11.T],
                                      [np.zeros((p1, n)), CX, v.D11, g * np.eye(p1)]])
                        return -float(np.min(np.linalg.eigvalsh(_sym(H))))
                else:
                    def lam(g, AX=AX, CX=CX, v=v, nw=nw, p1=p1):
                        H = np.block([[AX + AX.T, v.B1, CX.T], [v.B1.T, -g * np.eye(nw), v.D11.T],
                                      [CX, v.D11, -g * np.eye(p1)]])
                        return _maxeig(H)
                level, lv = _level_bisection(lam)
                gs.append(level)
                out["lyap_max_eig"] = max(out["lyap_max_eig"], lv)
        if h2:
            Ccl = v.C2 + v.D22 @ K
            h2s.append(float(np.trace(Ccl @ Xs @ Ccl.T)))
    if hinf and gs:
        g = max(gs)
        out["hinf"] = math.sqrt(max(g, 0.0)) if form == "squared" else g
    if h2 and h2s:
        out["h2"] = math.sqrt(max(max(h2s), 0.0))
    lyap_ok = out["lyap_max_eig"] < 0 or not (hinf or h2)
    out["ok"] = bool(out["x_min_eig"] > 0 and out["region_max_eig"] < 0 and lyap_ok
                     and (out["hinf"] is None or math.isfinite(out["hinf"])))
    out["describe"] = (f"X min eigenvalue {out['x_min_eig']:.3g} (> 0), region LMI max eigenvalue "
                       f"{out['region_max_eig']:.3g} (< 0)"
                       + (f", {'Stein' if discrete else 'Lyapunov'} block max eigenvalue "
                          f"{out['lyap_max_eig']:.3g} (< 0)" if (hinf or h2) else "")
                       + ", common X over all vertices")
    return out
