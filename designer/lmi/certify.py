"""Certification of a state-feedback gain, independent of the LMI solver.

Everything here is recomputed from ``K`` (and, for the Lyapunov certificate, ``X``) with plain
linear algebra: closed-loop eigenvalues, the H∞ norm by Hamiltonian bisection (Boyd,
Balakrishnan & Kabamba 1989; Bruinsma & Steinbuch 1990) and the H2 norm from the
controllability Gramian (Lyapunov equation, scipy).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from designer.analysis.norms import HINF_RTOL, h2_norm, hinf_norm

__all__ = [
    "hinf_norm",
    "h2_norm",
    "closed_loop",
    "Check",
    "Certification",
    "certify_state_feedback",
    "certify_gain_poles",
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


@dataclass(frozen=True)
class Certification:
    """Outcome of all checks.

    Attributes
    ----------
    checks : tuple of Check
    vertex_poles : tuple of ndarray (n,) complex, closed-loop eigenvalues per vertex (rad/s)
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

    def to_dict(self) -> dict:
        return {
            "checks": [c.to_dict() for c in self.checks],
            "random_points": {
                "count": int(self.random_count),
                "all_in_region": bool(self.random_all_in_region),
                "poles": [[float(p.real), float(p.imag)] for p in self.random_poles],
            },
        }


def certify_gain_poles(pairs, K, region, *, random_pairs=None, name="poles") -> tuple:
    """Eigenvalues of ``A_i + B_i K`` for each pair and the region checks (helper)."""
    poles = tuple(np.linalg.eigvals(A + B @ K) for A, B in pairs)
    inside = tuple(bool(np.all(region.contains(p))) for p in poles)
    worst = min(float(np.min(region.margin(p))) for p in poles)
    checks = [
        Check(
            f"{name}_in_region",
            all(inside),
            f"closed-loop eigenvalues of every vertex inside {region.describe()}: "
            f"{sum(inside)}/{len(inside)} vertices, smallest margin {worst:.4g} rad/s",
        )
    ]
    rpoles = np.zeros(0, dtype=complex)
    rall = True
    if random_pairs:
        rp = [np.linalg.eigvals(A + B @ K) for A, B in random_pairs]
        rpoles = np.concatenate(rp)
        margins = region.margin(rpoles)
        rall = bool(np.all(margins > 0))
        checks.append(
            Check(
                f"random_{name}_in_region",
                rall,
                f"{len(rp)} random convex combinations, smallest margin {float(np.min(margins)):.4g} rad/s",
            )
        )
    return poles, inside, checks, rpoles, rall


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
    polytope : Polytope (in the user's state basis)
    K : ndarray (m, n)
    region : Region
    hinf_bound, h2_bound : float or None
        Bounds reported by the LMI; each vertex norm must not exceed them.
    lmi_residual : (bool, str) or None
        Whether the LMIs re-evaluated in numpy at the returned (X, K) hold strictly, and a
        description of the eigenvalues found.
    random_count : int
        Random convex combinations (Dirichlet, ``seed``); capped at MAX_STORED_POINTS.
    """
    K = np.asarray(K, dtype=float)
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
    )
    hinf_vals, h2_vals = [], []
    for v in polytope.vertices:
        cl = closed_loop(v, K)
        hinf_vals.append(hinf_norm(cl["A"], cl["B"], cl["C1"], cl["D11"]))
        h2_vals.append(h2_norm(cl["A"], cl["B"], cl["C2"]) if "C2" in cl else float("nan"))
    if hinf_bound is not None:
        worst = max(hinf_vals)
        checks.append(
            Check(
                "hinf_bound",
                bool(worst <= hinf_bound * (1 + BOUND_RTOL)),
                f"largest vertex H-inf norm {worst:.6g} (Hamiltonian bisection) vs bound {hinf_bound:.6g}",
            )
        )
    if h2_bound is not None:
        worst = max(h2_vals)
        checks.append(
            Check(
                "h2_bound",
                bool(worst <= h2_bound * (1 + BOUND_RTOL)),
                f"largest vertex H2 norm {worst:.6g} (Lyapunov) vs bound {h2_bound:.6g}",
            )
        )
    if lmi_residual is not None:
        ok, what = lmi_residual
        checks.append(Check("lmi_certificate", bool(ok), f"LMIs re-evaluated in numpy at (X, K): {what}"))
    return Certification(tuple(checks), poles, inside, tuple(hinf_vals), tuple(h2_vals), count, rall, rpoles)
