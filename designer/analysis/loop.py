"""Robust Schur stability of a sampled closed loop over a polytope of plants.

The loop is given by its closed-loop state matrices. Two kinds of families:

* **Affine in the vertex weights** — ``M(λ) = Σ λᵢ Mᵢ`` for λ in the unit simplex. This is the
  deployed loop of the runtime contract when the plant data ``(Φ, Γ, H)`` of the sampled model
  range over the convex hull of the vertex models: the controller is strictly proper
  (``u = u0 + K ξ``), so every block of the closed-loop matrix is affine in the plant data.
  :func:`certify_vertices` proves stability of the whole family by

  (a) a common quadratic Lyapunov function: ``P ≻ 0``, ``MᵢᵀPMᵢ − P ≺ 0`` at every vertex (an
      LMI, cvxpy + Clarabel; by convexity it holds on the hull), else
  (b) a parameter-dependent one, ``P(λ) = Σ λᵢ Pᵢ``, from the extended LMI of de Oliveira,
      Bernussou & Geromel (1999, *Syst. Control Lett.* 37:261–265) with a common slack G::

          Eᵢ = [[Pᵢ, MᵢᵀGᵀ], [G Mᵢ, G + Gᵀ − Pᵢ]] ≻ 0      (i = 1 … v);

      E(λ) = Σ λᵢ Eᵢ ≻ 0 gives ``G + Gᵀ − P(λ) ≻ 0`` (so G is invertible and
      ``GᵀP⁻¹G ⪰ G + Gᵀ − P``) and then, by a congruence with ``diag(I, G⁻¹)``,
      ``M(λ)ᵀ P(λ) M(λ) − P(λ) ≺ 0``.

  (c) else a **partition** of the simplex: it is split along its longest edge (measured by
      ``‖Mₐ − M_b‖_F``) into two sub-simplices, recursively, until each piece has a common
      quadratic Lyapunov function of its own (:data:`PARTITION_MAX_PIECES` solves at most).
      Every member of the family lies in a piece, and a piece's members are the convex
      combinations of its vertex loops (M is affine in λ), so the pieces' verified forms prove
      the whole simplex. A piece vertex with spectral radius ≥ 1 refutes the family.

* **Not affine** — e.g. a continuous polytope sampled by ZOH, ``M(λ) = f(e^{A(λ) dt}, …)``.
  :func:`certify_grid` finds one quadratic form P on a barycentric grid of the simplex and
  covers the space between grid points with an explicit bound: if
  ``‖M(λ) − M(λ_g)‖ ≤ δ`` then ``M(λ)ᵀPM(λ) − P ⪯ M_gᵀPM_g − P + ‖P‖(2‖M_g‖δ + δ²) I``, so
  ``λ_max(M_gᵀPM_g − P) + ‖P‖(2‖M_g‖δ + δ²) < 0`` at every grid point proves the cell around
  it. ``δ = L · ρ_N`` with L a Lipschitz constant of M with respect to the total-variation
  distance ``½‖λ − λ'‖₁`` of the weights and ``ρ_N`` the covering radius of the grid
  (:func:`grid_covering_radius`). :func:`zoh_lipschitz` and :func:`sampled_loop_family`
  compute L for ZOH-sampled loops: ``‖e^{Z(λ)dt} − e^{Z(λ')dt}‖ <= dt ‖Z(λ) − Z(λ')‖
  e^{dt · max_i μ₂(Zᵢ)}`` for ``Z = [[A, B], [0, 0]]`` (μ₂ the logarithmic norm).

Every proof is **verified in numpy after the solve**, never taken from the solver status: the
eigenvalues of P (or Pᵢ), of the Lyapunov differences (for (b) of the extended matrices), with
an explicit rounding allowance (``n·eps`` times the sizes of the products formed), all in the
state basis balanced by an exact power-of-two diagonal similarity. The figures reported are
relative to ``‖P‖₂`` (largest ``‖Pᵢ‖₂``). A family with an unstable member found on a grid is
*refuted* (``proved=False``, ``method="refuted"``, with the counterexample).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from itertools import combinations
from math import comb

import numpy as np
import scipy.linalg as sla

from identification.errors import DimensionError

__all__ = [
    "LoopCertificate",
    "certify_vertices",
    "sampled_feedthrough_family",
    "certify_grid",
    "common_quadratic",
    "parameter_dependent",
    "simplex_grid",
    "grid_covering_radius",
    "zoh_lipschitz",
    "zoh_bounds",
    "SampledFamily",
    "sampled_loop_family",
    "spectral_radius_on_grid",
]

#: A verified inequality ``λ < 0`` must hold with ``−λ`` at least this (relative to ‖P‖)
#: beyond the rounding allowance.
VERIFY_MARGIN = 1e-9
#: Points of the simplex grid used to look for an unstable member (refutation) and to check
#: a proof against the spectral radius.
CHECK_POINTS = 2000
#: Largest number of common-quadratic solves the partition method (c) may spend.
PARTITION_MAX_PIECES = 64
_EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopCertificate:
    """Outcome of a robust-stability proof of a sampled loop over a polytope.

    Attributes
    ----------
    proved : bool
        True only when the verified inequalities hold (see ``statement``).
    method : str
        ``"common_quadratic"``, ``"parameter_dependent"``, ``"partition"`` (one common form per
        sub-simplex), ``"grid"`` (explicit bound),
        ``"refuted"`` (an unstable member was found) or ``"none"`` (neither proved nor refuted).
    statement : str
        One English sentence: which loop, which set of plants, what was proved and the numbers.
    loop, plant_set : str
        The descriptions used in the statement.
    n_vertices, order : int
        Number of vertices (weights) and closed-loop state dimension.
    vertex_spectral_radius : tuple of float
    check_max_spectral_radius : float
        Largest spectral radius on the check grid (``check_points`` members of the family).
    check_points : int
    min_eig_P : float
        Smallest eigenvalue of P (min over Pᵢ), relative to ‖P‖ (``nan`` if no candidate).
    max_eig_decrease : float
        Largest eigenvalue of ``MᵀPM − P`` over the vertices / grid points (for the grid
        method including the between-points bound), relative to ‖P‖; < 0 when proved.
    min_eig_extended : float
        (b) only: smallest eigenvalue of the extended matrices Eᵢ relative to max ‖Eᵢ‖.
    P : tuple of ndarray
        Lyapunov matrices in the caller's state basis, normalized to ‖P‖₂ = 1 (one matrix, or
        one per vertex for (b)).
    G : ndarray or None
        The slack matrix of (b), same normalization.
    counterexample : dict or None
        ``{"weights": [...], "spectral_radius": ρ}`` of an unstable member.
    grid : dict or None
        Grid method: ``{"resolution", "points", "covering_radius", "lipschitz", "delta"}``.
    attempts : tuple of dict
        Every method tried: ``{"method", "status", "detail"}``.
    warnings : tuple of str
        Warnings raised by the libraries below (cvxpy, numpy), as text.
    solve_time_s : float
    """

    proved: bool
    method: str
    statement: str
    loop: str
    plant_set: str
    n_vertices: int
    order: int
    vertex_spectral_radius: tuple = ()
    check_max_spectral_radius: float = float("nan")
    check_points: int = 0
    min_eig_P: float = float("nan")
    max_eig_decrease: float = float("nan")
    min_eig_extended: float = float("nan")
    P: tuple = ()
    G: np.ndarray | None = None
    counterexample: dict | None = None
    grid: dict | None = None
    attempts: tuple = ()
    warnings: tuple = ()
    solve_time_s: float = 0.0

    def to_dict(self, *, matrices: bool = True) -> dict:
        """JSON-ready dictionary (non-finite floats are left to ``designer.artifacts``)."""
        out = {
            "proved": bool(self.proved),
            "method": self.method,
            "statement": self.statement,
            "loop": self.loop,
            "plant_set": self.plant_set,
            "n_vertices": int(self.n_vertices),
            "order": int(self.order),
            "vertex_spectral_radius": [float(x) for x in self.vertex_spectral_radius],
            "check_max_spectral_radius": float(self.check_max_spectral_radius),
            "check_points": int(self.check_points),
            "min_eig_P": float(self.min_eig_P),
            "max_eig_decrease": float(self.max_eig_decrease),
            "min_eig_extended": float(self.min_eig_extended),
            "counterexample": self.counterexample,
            "grid": self.grid,
            "attempts": [dict(a) for a in self.attempts],
            "warnings": list(self.warnings),
            "solve_time_s": float(self.solve_time_s),
        }
        if matrices:
            out["P"] = [np.asarray(p).tolist() for p in self.P]
            out["G"] = None if self.G is None else np.asarray(self.G).tolist()
        return out


# --------------------------------------------------------------------------------------------
# helpers: input, scaling, grids
# --------------------------------------------------------------------------------------------
def _vertices(M_vertices) -> np.ndarray:
    Ms = np.asarray(M_vertices, dtype=float)
    if Ms.ndim == 2:
        Ms = Ms[None]
    if Ms.ndim != 3 or Ms.shape[1] != Ms.shape[2] or Ms.shape[0] < 1:
        raise DimensionError(f"loop certificate: expected a stack of square closed-loop matrices "
                             f"(v, n, n), got shape {Ms.shape}")
    if not np.all(np.isfinite(Ms)):
        raise DimensionError("loop certificate: closed-loop matrices have non-finite entries")
    return Ms


def _balancing(Ms: np.ndarray) -> np.ndarray:
    """Power-of-two diagonal ``s`` balancing ``Σ|Mᵢ|`` (``M̃ = diag(s)⁻¹ M diag(s)``, exact)."""
    _, (s, _) = sla.matrix_balance(np.sum(np.abs(Ms), axis=0), permute=False, separate=True)
    return s


def _scaled(Ms: np.ndarray, s: np.ndarray) -> np.ndarray:
    return Ms * (1.0 / s)[None, :, None] * s[None, None, :]


def _unscale_P(P: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``xᵀ P x`` in the caller's basis for ``x̃ᵀ P̃ x̃`` with ``x̃ = diag(s)⁻¹ x``."""
    return P * (1.0 / s)[:, None] * (1.0 / s)[None, :]


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + np.swapaxes(X, -1, -2))


def _radius(Ms: np.ndarray) -> np.ndarray:
    return np.max(np.abs(np.linalg.eigvals(Ms)), axis=-1)


def simplex_grid(n_vertices: int, resolution: int) -> np.ndarray:
    """Barycentric grid ``{k / N : k ∈ ℕᵛ, Σk = N}`` of the unit simplex.

    Returns
    -------
    ndarray, shape (C(N + v − 1, v − 1), v)
    """
    v, N = int(n_vertices), int(resolution)
    if v < 1 or N < 1:
        raise DimensionError(f"simplex_grid: need n_vertices >= 1 and resolution >= 1, got {v}, {N}")
    if v == 1:
        return np.ones((1, 1))
    pts = []
    for bars in combinations(range(N + v - 1), v - 1):  # stars and bars
        prev, k = -1, []
        for b in bars:
            k.append(b - prev - 1)
            prev = b
        k.append(N + v - 2 - prev)
        pts.append(k)
    return np.asarray(pts, dtype=float) / N


def grid_covering_radius(n_vertices: int, resolution: int) -> float:
    """Largest total-variation distance ``½‖λ − λ_g‖₁`` from a point of the simplex to the
    nearest point of :func:`simplex_grid` (rounding ``λN`` with the largest remainders up).

    With ``λᵢN = kᵢ + fᵢ`` and ``r = Σfᵢ`` remainders rounded up, the distance is
    ``(1/N) Σ_up (1 − fᵢ) <= r (v − r) / (v N)``, maximal at ``r = ⌊v/2⌋``.
    """
    v, N = int(n_vertices), int(resolution)
    if v == 1:
        return 0.0
    r = v // 2
    return r * (v - r) / (v * N)


def spectral_radius_on_grid(M_of, n_vertices: int, points: int = CHECK_POINTS):
    """Largest spectral radius of ``M_of(λ)`` on the finest simplex grid with at most
    ``points`` points; returns ``(ρ_max, weights of the worst point, number of points)``."""
    N = _resolution_for(n_vertices, points)
    lam = simplex_grid(n_vertices, N)
    rho = _radius(M_of(lam))
    k = int(np.argmax(rho))
    return float(rho[k]), lam[k], lam.shape[0]


def _resolution_for(v: int, points: int) -> int:
    """Largest resolution N whose simplex grid has at most ``points`` points (1 for v = 1)."""
    if v <= 1:
        return 1
    N = 1
    while comb(N + 1 + v - 1, v - 1) <= points:
        N += 1
    return N


def _affine(Ms: np.ndarray):
    def M_of(lam):
        lam = np.asarray(lam, dtype=float)
        return np.tensordot(lam, Ms, axes=(-1, 0))
    return M_of


# --------------------------------------------------------------------------------------------
# solving (cvxpy) — the results are only candidates, verified below
# --------------------------------------------------------------------------------------------
def _solve(problem, solver: str, caught: list) -> tuple[str, str]:
    import cvxpy as cp

    opts = {"CLARABEL": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 500},
            "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 50_000}}.get(solver, {})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            caught.extend(str(w.message) for w in rec)
            return "solver_error", f"{solver}: {exc}"
    caught.extend(f"{w.category.__name__}: {w.message}" for w in rec)
    status = str(problem.status)
    return status, f"{solver} status {status}"


def _cqlf_candidate(Ms: np.ndarray, extra: np.ndarray | None, solver: str, caught: list):
    """``min t`` s.t. ``I ⪯ P ⪯ tI``, ``MᵢᵀPMᵢ − P + t·extraᵢ·I ⪯ −I`` (extra: the grid
    method's between-points term, 0 for the vertex LMI). Returns ``(P or None, status, detail)``."""
    import cvxpy as cp

    v, n, _ = Ms.shape
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    eye = np.eye(n)
    cons = [P >> eye, P << t * eye]
    for i in range(v):
        Q = Ms[i].T @ P @ Ms[i] - P
        c = 0.0 if extra is None else float(extra[i])
        cons.append(0.5 * (Q + Q.T) + (c * t) * eye << -eye)
    prob = cp.Problem(cp.Minimize(t), cons)
    status, detail = _solve(prob, solver, caught)
    if status in cp.settings.SOLUTION_PRESENT and P.value is not None:
        return _sym(np.asarray(P.value)), status, detail
    return None, status, detail


def _pdlf_candidate(Ms: np.ndarray, solver: str, caught: list):
    """Extended LMI (b): ``Eᵢ ⪰ I``, ``Pᵢ ⪯ tI``, ``‖G‖ <= t``, ``min t``."""
    import cvxpy as cp

    v, n, _ = Ms.shape
    Ps = [cp.Variable((n, n), symmetric=True) for _ in range(v)]
    G = cp.Variable((n, n))
    t = cp.Variable()
    eye, eye2 = np.eye(n), np.eye(2 * n)
    cons = [cp.bmat([[t * eye, G], [G.T, t * eye]]) >> 0]
    for i in range(v):
        GM = G @ Ms[i]
        E = cp.bmat([[Ps[i], GM.T], [GM, G + G.T - Ps[i]]])
        cons += [0.5 * (E + E.T) >> eye2, Ps[i] << t * eye]
    prob = cp.Problem(cp.Minimize(t), cons)
    status, detail = _solve(prob, solver, caught)
    if status in cp.settings.SOLUTION_PRESENT and G.value is not None:
        return [_sym(np.asarray(p.value)) for p in Ps], np.asarray(G.value), status, detail
    return None, None, status, detail


# --------------------------------------------------------------------------------------------
# verification (numpy) — the proof
# --------------------------------------------------------------------------------------------
def _verify_cqlf(Ms: np.ndarray, P: np.ndarray, extra: np.ndarray | None = None):
    """Verified figures of a common quadratic form (relative to ‖P‖₂).

    Returns ``(ok, min_eig_P_rel, max_eig_decrease_rel, worst index)``, where the decrease
    includes ``extraᵢ · ‖P‖`` (the grid method's between-points term) and every inequality
    must hold beyond its rounding allowance and :data:`VERIFY_MARGIN`: the rounding of
    ``MᵀPM − P`` formed in floating point is bounded by ``γ_{2n} (|M|ᵀ|P||M| + |P|)`` (2-norm),
    the symmetric eigensolver's backward error by ``n·eps·‖·‖``.
    """
    nP = float(np.linalg.norm(P, 2))
    if not np.isfinite(nP) or nP == 0.0:
        return False, float("nan"), float("nan"), 0
    n = P.shape[0]
    lam_P = float(np.linalg.eigvalsh(P)[0])
    q = _decrease(Ms, P)
    if extra is not None:
        q = q + np.asarray(extra, dtype=float) * nP
    absM = np.abs(Ms)
    allowance = 2.0 * (n + 2) * _EPS * (
        np.linalg.norm(np.swapaxes(absM, 1, 2) @ np.abs(P) @ absM, 2, axis=(1, 2)) + nP)
    ok = lam_P > (2 * n * _EPS + VERIFY_MARGIN) * nP and bool(np.all(q + allowance < -VERIFY_MARGIN * nP))
    k = int(np.argmax(q))
    return bool(ok), lam_P / nP, float(q[k] / nP), k


def _decrease(Ms: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``λ_max(MᵢᵀPMᵢ − P)`` for a stack of matrices, shape (k,)."""
    Q = _sym(np.swapaxes(Ms, 1, 2) @ P @ Ms - P)
    return np.linalg.eigvalsh(Q)[:, -1]


def _verify_pdlf(Ms: np.ndarray, Ps, G: np.ndarray):
    """Verified figures of the extended LMI (b): every ``Eᵢ`` positive definite beyond its
    rounding allowance. Returns ``(ok, min_eig_E_rel, min_eig_P_rel, max_eig_decrease_rel)``."""
    n = G.shape[0]
    nE = 0.0
    mins, ok = [], True
    for M, P in zip(Ms, Ps, strict=True):
        GM = G @ M
        E = _sym(np.block([[P, GM.T], [GM, G + G.T - P]]))
        e = float(np.linalg.eigvalsh(E)[0])
        nEi = float(np.linalg.norm(E, 2))
        nE = max(nE, nEi)
        allowance = 2.0 * (n + 2) * _EPS * (np.linalg.norm(np.abs(G) @ np.abs(M), 2) + 2 * nEi)
        ok = ok and e > allowance + VERIFY_MARGIN * nEi
        mins.append(e)
    nP = max(float(np.linalg.norm(P, 2)) for P in Ps)
    lamP = min(float(np.linalg.eigvalsh(P)[0]) for P in Ps) / nP
    dec = max(float(np.linalg.eigvalsh(_sym(M.T @ P @ M - P))[-1]) for M, P in zip(Ms, Ps, strict=True)) / nP
    return bool(ok), float(min(mins) / nE), float(lamP), float(dec)


# --------------------------------------------------------------------------------------------
# statements
# --------------------------------------------------------------------------------------------
def _default_plant_set(v: int) -> str:
    return f"closed-loop matrix in the convex hull of the {v} vertex loops"


def _basis_note(s: np.ndarray) -> str:
    return ("" if np.all(s == 1.0) else
            " (computed in the state basis balanced by an exact power-of-two diagonal similarity)")


def common_quadratic(M_vertices, *, loop: str = "the sampled closed loop", plant_set: str | None = None,
                     solver: str = "CLARABEL") -> LoopCertificate:
    """Method (a) alone: a common quadratic Lyapunov function of the vertex loops.

    Parameters
    ----------
    M_vertices : array_like, shape (v, n, n)
        Closed-loop state matrices (discrete time) at the vertices; the family is
        ``M(λ) = Σ λᵢ Mᵢ``.
    loop, plant_set : str
        Descriptions for the statement ("{loop} is Schur stable for every {plant_set}: …").
    solver : str
        cvxpy solver name.
    """
    return _certify_affine(_vertices(M_vertices), loop, plant_set, solver, methods=("a",))


def parameter_dependent(M_vertices, *, loop: str = "the sampled closed loop", plant_set: str | None = None,
                        solver: str = "CLARABEL") -> LoopCertificate:
    """Method (b) alone: the extended LMI of de Oliveira, Bernussou & Geromel (1999)."""
    return _certify_affine(_vertices(M_vertices), loop, plant_set, solver, methods=("b",))


def certify_vertices(M_vertices, *, loop: str = "the sampled closed loop", plant_set: str | None = None,
                     solver: str = "CLARABEL", check_points: int = CHECK_POINTS) -> LoopCertificate:
    """Prove Schur stability of ``M(λ) = Σ λᵢ Mᵢ`` for every λ in the simplex: (a), then (b),
    then (c) (module docstring); an unstable member found on a grid or at a piece vertex refutes.

    Parameters
    ----------
    M_vertices : array_like, shape (v, n, n)
        Closed-loop state matrices of the loop at the vertices (discrete time).
    loop : str
        What loop this is, e.g. ``"the sampled output-feedback loop (observer, integrator,
        input memory; runtime arithmetic, saturation-free) at dt = 0.05 s"``.
    plant_set : str, optional
        Which plants, e.g. ``"plant in the convex hull of the 3 sampled vertex models"``;
        default: the convex hull of the vertex loops.
    solver : str
        cvxpy solver (default Clarabel).
    check_points : int
        Size of the simplex grid used for the refutation search and the consistency check.

    Returns
    -------
    LoopCertificate
    """
    return _certify_affine(_vertices(M_vertices), loop, plant_set, solver, methods=("a", "b", "c"),
                           check_points=check_points)


def _certify_affine(Ms, loop, plant_set, solver, *, methods, check_points=CHECK_POINTS) -> LoopCertificate:
    t0 = time.perf_counter()
    v = Ms.shape[0]
    plant_set = plant_set or _default_plant_set(v)
    base, refuted = _screen(_affine(Ms), Ms, loop, plant_set, check_points, t0)
    if refuted is not None:
        return refuted
    rho_chk, n_chk = base["check_max_spectral_radius"], base["check_points"]
    caught: list[str] = []
    attempts: list[dict] = []
    s = _balancing(Ms)
    Mt = _scaled(Ms, s)
    if "a" in methods:
        P, status, detail = _cqlf_candidate(Mt, None, solver, caught)
        if P is not None:
            ok, lamP, dec, _ = _verify_cqlf(Mt, P)
            attempts.append({"method": "common_quadratic", "status": "verified" if ok else "not verified",
                             "detail": f"{detail}; min eig(P)/‖P‖ = {lamP:.3g}, "
                                       f"max eig(MᵢᵀPMᵢ − P)/‖P‖ = {dec:.3g}"})
            if ok:
                Pu = _unscale_P(P, s)
                stmt = (f"{loop} is Schur stable for every {plant_set}: common quadratic Lyapunov "
                        f"function V(x) = xᵀPx{_basis_note(s)}, min eig(P) = {lamP:.3g}·‖P‖, "
                        f"max eig(MᵢᵀPMᵢ − P) = {dec:.3g}·‖P‖ < 0 at all {v} vertices, verified in "
                        f"numpy after the solve (the inequality is affine in M, so it holds on the "
                        f"convex hull).")
                return LoopCertificate(proved=True, method="common_quadratic", statement=_sentence(stmt),
                                       min_eig_P=lamP, max_eig_decrease=dec,
                                       P=(Pu / np.linalg.norm(Pu, 2),), attempts=tuple(attempts),
                                       warnings=tuple(caught), solve_time_s=time.perf_counter() - t0, **base)
        else:
            attempts.append({"method": "common_quadratic", "status": "infeasible or failed",
                             "detail": detail})
    if "b" in methods:
        Ps, G, status, detail = _pdlf_candidate(Mt, solver, caught)
        if Ps is not None:
            ok, lamE, lamP, dec = _verify_pdlf(Mt, Ps, G)
            attempts.append({"method": "parameter_dependent", "status": "verified" if ok else "not verified",
                             "detail": f"{detail}; min eig(Eᵢ)/max‖Eᵢ‖ = {lamE:.3g}"})
            if ok:
                nP = max(float(np.linalg.norm(_unscale_P(P, s), 2)) for P in Ps)
                Pu = tuple(_unscale_P(P, s) / nP for P in Ps)
                Gu = _unscale_P(G, s) / nP  # congruence diag(S⁻¹, S⁻¹) maps Ẽᵢ to Eᵢ
                stmt = (f"{loop} is Schur stable for every {plant_set}: parameter-dependent Lyapunov "
                        f"function V(x) = xᵀ(Σ λᵢ Pᵢ)x from the extended LMI of de Oliveira, "
                        f"Bernussou & Geromel (1999) with a common slack G{_basis_note(s)}: "
                        f"min eig([[Pᵢ, MᵢᵀGᵀ], [GMᵢ, G + Gᵀ − Pᵢ]]) = {lamE:.3g}·max‖Eᵢ‖ > 0 at all "
                        f"{v} vertices (affine in λ, so positive on the simplex), min eig(Pᵢ) = "
                        f"{lamP:.3g}·max‖Pᵢ‖, max eig(MᵢᵀPᵢMᵢ − Pᵢ) = {dec:.3g}·max‖Pᵢ‖, verified in "
                        f"numpy after the solve.")
                return LoopCertificate(proved=True, method="parameter_dependent", statement=_sentence(stmt),
                                       min_eig_P=lamP, max_eig_decrease=dec, min_eig_extended=lamE,
                                       P=Pu, G=Gu, attempts=tuple(attempts), warnings=tuple(caught),
                                       solve_time_s=time.perf_counter() - t0, **base)
        else:
            attempts.append({"method": "parameter_dependent", "status": "infeasible or failed",
                             "detail": detail})
    if "c" in methods:
        part = _partition(Mt, solver, caught)
        attempts.append({"method": "partition", "status": part["status"], "detail": part["detail"]})
        if part["status"] == "refuted":
            lam, rho = part["counterexample"]
            return _refuted(base, lam, rho, attempts, caught, t0)
        if part["status"] == "verified":
            pieces = part["pieces"]
            dec = max(p[2] for p in pieces)
            lamP = min(p[1] for p in pieces)
            stmt = (f"{loop} is Schur stable for every {plant_set}: the simplex of vertex weights is "
                    f"covered by {len(pieces)} sub-simplices (longest-edge bisection), each with a common "
                    f"quadratic Lyapunov function of its own{_basis_note(s)}: min eig(P) = {lamP:.3g}·‖P‖, "
                    f"max eig(MᵀPM − P) = {dec:.3g}·‖P‖ < 0 at every piece vertex, verified in numpy "
                    f"after the solve (M is affine in the weights, so each piece's form holds on the "
                    f"piece).")
            Ps = tuple(_unscale_P(p[0], s) for p in pieces)
            return LoopCertificate(proved=True, method="partition", statement=_sentence(stmt),
                                   min_eig_P=lamP, max_eig_decrease=dec,
                                   P=tuple(P / np.linalg.norm(P, 2) for P in Ps), attempts=tuple(attempts),
                                   warnings=tuple(caught), solve_time_s=time.perf_counter() - t0,
                                   grid={"pieces": [p[3].tolist() for p in pieces]}, **base)
    tried = " and ".join(a["method"].replace("_", " ") + f" ({a['status']})" for a in attempts)
    stmt = (f"Schur stability of {loop} for every {plant_set} was not proved: {tried}; no unstable "
            f"member on a grid of {n_chk} points (largest spectral radius {rho_chk:.6g}).")
    return LoopCertificate(proved=False, method="none", statement=_sentence(stmt), attempts=tuple(attempts),
                           warnings=tuple(caught), solve_time_s=time.perf_counter() - t0, **base)


def _partition(Ms: np.ndarray, solver: str, caught: list, max_pieces: int = PARTITION_MAX_PIECES) -> dict:
    """Method (c): longest-edge bisection of the weight simplex until every piece has a verified
    common quadratic form.

    Returns ``{"status": "verified" | "refuted" | "not verified", "detail", "pieces":
    [(P, min_eig_rel, max_decrease_rel, weights (k, v))], "counterexample": (λ, ρ)}``.
    """
    v = Ms.shape[0]
    M_of = _affine(Ms)
    queue = [np.eye(v)]
    done: list = []
    solves = 0
    while queue:
        W = queue.pop(0)
        Mp = M_of(W)
        if solves >= max_pieces:
            return {"status": "not verified", "pieces": done,
                    "detail": f"{solves} pieces solved, {len(queue) + 1} still open (budget {max_pieces})"}
        solves += 1
        P, _status, _detail = _cqlf_candidate(Mp, None, solver, caught)
        if P is not None:
            ok, lamP, dec, _ = _verify_cqlf(Mp, P)
            if ok:
                done.append((P, lamP, dec, W))
                continue
        if v == 1:
            return {"status": "not verified", "pieces": done, "detail": "a single vertex without a form"}
        d = [(np.linalg.norm(Mp[a] - Mp[b]), a, b) for a, b in combinations(range(W.shape[0]), 2)]
        _, a, b = max(d)
        mid = 0.5 * (W[a] + W[b])
        rho = float(_radius(M_of(mid)))
        if rho >= 1.0:
            return {"status": "refuted", "pieces": done, "counterexample": (mid, rho),
                    "detail": f"the member at weights {np.round(mid, 6).tolist()} has spectral radius "
                              f"{rho:.6g}"}
        Wa, Wb = W.copy(), W.copy()
        Wa[a], Wb[b] = mid, mid
        queue += [Wa, Wb]
    return {"status": "verified", "pieces": done, "detail": f"{len(done)} pieces, {solves} solves"}


def _screen(M_of, Mv: np.ndarray, loop: str, plant_set: str, check_points: int, t0: float):
    """Spectral radii of the vertices ``Mv`` (v, n, n) and of a check grid of ``M_of``:
    ``(base, refuted)`` — the fields every certificate shares, and the refutation when a member
    has spectral radius >= 1 (else None)."""
    v, n = Mv.shape[0], Mv.shape[-1]
    rho_v = tuple(float(x) for x in _radius(Mv))
    rho_chk, lam_chk, n_chk = spectral_radius_on_grid(M_of, v, check_points)
    base = dict(loop=loop, plant_set=plant_set, n_vertices=v, order=n, vertex_spectral_radius=rho_v,
                check_max_spectral_radius=rho_chk, check_points=n_chk)
    if max(rho_v) < 1.0 and rho_chk < 1.0:
        return base, None
    lam = np.eye(v)[int(np.argmax(rho_v))] if max(rho_v) >= rho_chk else lam_chk
    return base, _refuted(base, lam, max(max(rho_v), rho_chk), [], [], t0)


def _refuted(base, lam, rho, attempts, caught, t0) -> LoopCertificate:
    w = [float(x) for x in np.round(lam, 6)]
    stmt = (f"{base['loop']} is not Schur stable for every {base['plant_set']}: the member with "
            f"vertex weights λ = {w} has spectral radius {rho:.6g} >= 1.")
    return LoopCertificate(proved=False, method="refuted", statement=_sentence(stmt),
                           counterexample={"weights": w, "spectral_radius": float(rho)},
                           attempts=tuple(attempts), warnings=tuple(caught),
                           solve_time_s=time.perf_counter() - t0, **base)


# --------------------------------------------------------------------------------------------
# (d) non-affine families: grid + explicit bound
# --------------------------------------------------------------------------------------------
def _contraction_candidate(Ms: np.ndarray, nu2: float, solver: str, caught: list):
    """For a fixed contraction ν²: ``min κ`` s.t. ``I ⪯ P ⪯ κI``, ``MᵢᵀPMᵢ ⪯ ν² P``."""
    import cvxpy as cp

    v, n, _ = Ms.shape
    P = cp.Variable((n, n), symmetric=True)
    kappa = cp.Variable()
    eye = np.eye(n)
    cons = [P >> eye, P << kappa * eye]
    for i in range(v):
        Q = Ms[i].T @ P @ Ms[i] - nu2 * P
        cons.append(0.5 * (Q + Q.T) << 0)
    prob = cp.Problem(cp.Minimize(kappa), cons)
    status, detail = _solve(prob, solver, caught)
    if status in cp.settings.SOLUTION_PRESENT and P.value is not None:
        return _sym(np.asarray(P.value)), detail
    return None, detail


@dataclass(frozen=True)
class _GridFigures:
    """Verified per-grid-point figures of a candidate P (see :func:`_grid_figures`)."""

    ok_P: bool
    contraction: np.ndarray   # ‖R M_g R⁻¹‖ upper bounds, (K,)
    quadratic: np.ndarray     # (λ_max(M_gᵀP̂M_g − P̂) + allowance)/‖P̂‖, (K,)
    normM: np.ndarray         # ‖M_g‖₂, (K,)
    kappa_R: float            # >= ‖R‖‖R⁻¹‖ = κ(P̂^½)
    min_eig_P: float          # relative to ‖P̂‖
    P: np.ndarray             # P̂ = RᵀR, the form actually certified


def _grid_figures(Mg: np.ndarray, P: np.ndarray) -> _GridFigures | None:
    """Upper bounds, with rounding allowances, of the contraction ``‖R M_g R⁻¹‖`` and of the
    Lyapunov difference of ``P̂ = RᵀR`` (R the computed Cholesky factor of the candidate; the
    certified form is P̂ itself) at every grid point.

    ``S`` = computed ``R⁻¹`` (triangular): ``‖S − R⁻¹‖ <= (n+2) eps κ(R) ‖S‖``; the product
    ``R M S`` is formed with an error below ``γ_{2n} ‖|R||M||S|‖``.
    """
    n = P.shape[0]
    try:
        R = np.linalg.cholesky(P).T  # upper: P ≈ RᵀR
    except np.linalg.LinAlgError:
        return None
    Pc = R.T @ R
    S = sla.solve_triangular(R, np.eye(n))
    nR, nS = float(np.linalg.norm(R, 2)), float(np.linalg.norm(S, 2))
    err_S = (n + 2) * _EPS * nR * nS * nS
    kappa_R = nR * (nS + err_S)
    normM = np.linalg.norm(Mg, 2, axis=(1, 2))
    a = 2.0 * (n + 2) * _EPS * np.linalg.norm(np.abs(R)[None] @ np.abs(Mg) @ np.abs(S)[None], 2, axis=(1, 2))
    a += nR * normM * err_S
    contraction = np.linalg.norm(R[None] @ Mg @ S[None], 2, axis=(1, 2)) * (1 + 4 * n * _EPS) + a
    nP = float(np.linalg.norm(Pc, 2))
    absM = np.abs(Mg)
    allowance = 2.0 * (n + 2) * _EPS * (
        np.linalg.norm(np.swapaxes(absM, 1, 2) @ np.abs(Pc) @ absM, 2, axis=(1, 2)) + nP)
    quadratic = (_decrease(Mg, Pc) + allowance) / nP
    lam_P = float(np.linalg.eigvalsh(Pc)[0])
    return _GridFigures(ok_P=lam_P > (2 * n * _EPS + VERIFY_MARGIN) * nP, contraction=contraction,
                        quadratic=quadratic, normM=normM, kappa_R=kappa_R, min_eig_P=lam_P / nP, P=Pc)


def _grid_tests(fig: _GridFigures, delta_g: np.ndarray, eps_cell: float | None):
    """Both proofs of the grid method for one candidate.

    * nearest point (Lipschitz): every cell around a grid point passes
      ``ν_g + κ_R δ_g < 1`` or ``q_g + 2‖M_g‖δ_g + δ_g² < 0``;
    * interpolation (curvature): on every grid simplex ``M(λ) = Σ μ_j M(λ_j) + Δ`` with
      ``‖Δ‖ <= ε``, so ``max_g ν_g + κ_R ε < 1`` or ``max_g q_g + 2 max‖M_g‖ε + ε² < 0``
      (``(Σ μ_j M_j)ᵀP(Σ μ_j M_j) ⪯ Σ μ_j M_jᵀPM_j``).

    Returns ``(proved, how, figure)`` with ``figure`` the margin to compare with 0 (the largest
    ``bound − 1`` for the contraction forms, the largest quadratic expression otherwise).
    """
    m = VERIFY_MARGIN
    con_l = fig.contraction + fig.kappa_R * delta_g - 1.0
    quad_l = fig.quadratic + 2.0 * fig.normM * delta_g + delta_g ** 2
    cell_l = np.minimum(con_l, quad_l)
    results = [(float(np.max(cell_l)), "lipschitz")]
    if eps_cell is not None:
        con_c = float(np.max(fig.contraction)) + fig.kappa_R * eps_cell - 1.0
        quad_c = float(np.max(fig.quadratic)) + 2.0 * float(np.max(fig.normM)) * eps_cell + eps_cell ** 2
        results.append((min(con_c, quad_c), "curvature"))
    score, how = min(results)
    return bool(fig.ok_P and score < -m), how, score


def _nu_levels(Ms, rho: float, solver: str, caught: list, steps: int = 10):
    """Contraction levels to try: bisection for the smallest feasible ``ν²`` in ``[ρ², 1)``
    on the active matrices, then a few levels above it (better conditioned P)."""
    lo, hi = 0.0, 1.0  # fractions s of ν² = ρ² + s (1 − ρ²)
    best = None
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        P, _ = _contraction_candidate(Ms, rho ** 2 + mid * (1 - rho ** 2), solver, caught)
        if P is None:
            lo = mid
        else:
            hi, best = mid, P
    if best is None:
        P, _ = _contraction_candidate(Ms, rho ** 2 + (1.0 - 1e-6) * (1 - rho ** 2), solver, caught)
        if P is None:
            return []
        hi, best = 1.0 - 1e-6, P
    out = [best]
    for frac in (0.1, 0.3, 0.6):
        s = hi + frac * (1.0 - hi)
        P, _ = _contraction_candidate(Ms, rho ** 2 + s * (1 - rho ** 2), solver, caught)
        if P is not None:
            out.append(P)
    return out


def certify_grid(M_of, n_vertices: int, *, lipschitz: float | None = None, curvature: float | None = None,
                 loop: str = "the sampled closed loop", plant_set: str | None = None,
                 solver: str = "CLARABEL", resolution: int | None = None, max_points: int = 20_000,
                 max_rounds: int = 3) -> LoopCertificate:
    """Prove Schur stability of a family ``M(λ)`` that is not affine in λ (module doc, (d)).

    One quadratic form ``V(x) = xᵀPx`` is found on grid points (contraction LMIs
    ``M_gᵀPM_g ⪯ ν²P`` with the conditioning of P minimized, cutting planes over the grid) and
    the space between grid points is covered by an explicit bound, either

    * ``lipschitz`` L: ``‖M(λ) − M(λ')‖₂ <= L · ½‖λ − λ'‖₁``; every λ is within the covering
      radius ρ_N (:func:`grid_covering_radius`) of a grid point, so ``δ = L ρ_N`` and each cell
      needs ``‖P^½ M_g P^-½‖ + κ(P^½) δ < 1`` (or ``λ_max(M_gᵀPM_g − P) + ‖P‖(2‖M_g‖δ + δ²)
      < 0``); or
    * ``curvature`` K: ``‖D²M(λ)[d, d]‖₂ <= K (½‖d‖₁)²`` for directions d with Σd = 0; on each
      simplex of the grid's Freudenthal triangulation (total-variation diameter ⌊v/2⌋/N) the
      linear interpolation error is at most ``ε = ½ K (⌊v/2⌋/N)²``, so
      ``max_g ‖P^½ M_g P^-½‖ + κ(P^½) ε < 1`` (or the quadratic form) proves the family.
      Second order: far fewer points than the Lipschitz route for ZOH families.

    Parameters
    ----------
    M_of : callable
        ``M_of(lam)`` with ``lam`` of shape (k, v) (rows in the simplex) returns the closed-loop
        matrices, shape (k, n, n).
    n_vertices : int
        v, the number of weights.
    lipschitz, curvature : float, optional
        The bounds above (at least one); e.g. from :func:`sampled_loop_family`. The proof is
        only as good as these bounds.
    loop, plant_set : str
        Descriptions for the statement; ``plant_set`` default: "plant of the family M(λ), λ in
        the simplex of the {v} vertices".
    resolution : int, optional
        Grid resolution N to start from (default: estimated from the bounds).
    max_points : int
        Largest grid tried.
    max_rounds : int
        Cutting-plane rounds per grid (grid points that fail are added to the LMI).

    Returns
    -------
    LoopCertificate
        ``method="grid"`` when proved; the grid figures in ``grid``.
    """
    t0 = time.perf_counter()
    v = int(n_vertices)
    for name, val in (("lipschitz", lipschitz), ("curvature", curvature)):
        if val is not None and not (np.isfinite(val) and val >= 0):
            raise DimensionError(f"certify_grid: {name} must be a finite number >= 0, got {val!r}")
    if lipschitz is None and curvature is None:
        raise DimensionError("certify_grid: give a lipschitz or a curvature bound of M(λ)")
    plant_set = plant_set or f"plant of the family M(λ), λ in the simplex of the {v} vertices"
    Mv = np.asarray(M_of(np.eye(v)), dtype=float)
    n = Mv.shape[-1]
    base, refuted = _screen(M_of, Mv, loop, plant_set, min(CHECK_POINTS, max_points), t0)
    if refuted is not None:
        return refuted
    rho_chk, n_chk = base["check_max_spectral_radius"], base["check_points"]
    caught: list[str] = []
    attempts: list[dict] = []
    diam1 = float(v // 2)  # TV diameter of a grid simplex at N = 1
    gap = max(0.25 * (1.0 - rho_chk), 1e-12)
    if resolution:
        N = int(resolution)
    else:  # the coarsest grid whose bound is below a quarter of 1 − ρ (with κ(P^½) = 1)
        cands = []
        if lipschitz is not None:
            cands.append(lipschitz * grid_covering_radius(v, 1) / gap)
        if curvature is not None:
            cands.append(np.sqrt(0.5 * curvature * diam1 ** 2 / gap))
        N = max(2, int(np.ceil(min(cands))))
    N = min(N, _resolution_for(v, max_points))
    best = None  # (score, N, how, figures)
    tried = set()
    while N not in tried and comb(N + v - 1, v - 1) <= max_points:
        tried.add(N)
        lam = simplex_grid(v, N)
        Mg = np.asarray(M_of(lam), dtype=float)
        normM = np.linalg.norm(Mg, 2, axis=(1, 2))
        # allowance for the rounding of M_of itself (matrix exponentials): relative 64 n eps
        round_g = 64 * n * _EPS * np.maximum(normM, 1.0)
        rad = grid_covering_radius(v, N)
        delta = (lipschitz if lipschitz is not None else np.inf) * rad
        delta_g = delta + round_g
        eps_cell = None if curvature is None else 0.5 * curvature * (diam1 / N) ** 2 + float(np.max(round_g))
        rho_g = float(np.max(_radius(Mg)))
        active = [int(np.argmin(np.sum(np.abs(lam - c), axis=1))) for c in simplex_grid(v, min(N, 3))]
        found = None
        for _ in range(max_rounds):
            scored = []
            for P in _nu_levels(Mg[active], rho_g, solver, caught):
                fig = _grid_figures(Mg, P)
                if fig is None:
                    continue
                ok, how, score = _grid_tests(fig, delta_g, eps_cell)
                scored.append((score, ok, how, fig))
            if not scored:
                break
            scored.sort(key=lambda c: c[0])
            score, ok, how, fig = scored[0]
            if best is None or score < best[0]:
                best = (score, N, how, fig)
            if ok:
                found = (how, fig)
                break
            # cutting plane: the grid points where the contraction is worst
            worst = np.argsort(-fig.contraction)
            new = [int(k) for k in worst[:8 * v] if int(k) not in active]
            if not new:
                break
            active.extend(new[:4 * v])
        detail = f"N = {N}, {lam.shape[0]} points"
        if found is not None:
            how, fig = found
            attempts.append({"method": "grid", "status": "verified", "detail": detail})
            return _grid_proof(base, loop, plant_set, lam, N, how, fig, lipschitz, curvature, rad,
                               delta, eps_cell, diam1 / N, attempts, caught, t0)
        if best is not None:
            detail += f"; best margin {best[0]:.3g} ({best[2]} bound)"
        attempts.append({"method": "grid", "status": "not verified", "detail": detail})
        # next resolution: what the best candidate would need (at least twice finer)
        factor = 2.0
        if best is not None:
            fig = best[3]
            slack = 1.0 - float(np.max(fig.contraction))
            if slack > 0:
                if best[2] == "curvature" and eps_cell is not None:
                    factor = max(2.0, 1.3 * np.sqrt(fig.kappa_R * eps_cell / slack))
                elif np.isfinite(delta):
                    factor = max(2.0, 1.3 * fig.kappa_R * delta / slack)
        N_next = int(np.ceil(N * min(factor, 1e6)))
        N = min(N_next, _resolution_for(v, max_points))
    extra_txt = "" if best is None else f" (finest grid spacing 1/{best[1]}: margin {best[0]:.3g} >= 0)"
    stmt = (f"Schur stability of {loop} for every {plant_set} was not proved: no quadratic Lyapunov "
            f"function covers the grid with the explicit bound up to {max_points} points{extra_txt}; no "
            f"unstable member on a grid of {n_chk} points (largest spectral radius {rho_chk:.6g}).")
    return LoopCertificate(proved=False, method="none", statement=_sentence(stmt), attempts=tuple(attempts),
                           warnings=tuple(caught), solve_time_s=time.perf_counter() - t0, **base)


def _grid_proof(base, loop, plant_set, lam, N, how, fig, lipschitz, curvature, rad, delta, eps_cell, diam,
                attempts, caught, t0) -> LoopCertificate:
    K = lam.shape[0]
    nu = float(np.max(fig.contraction))
    if how == "lipschitz":
        bound = (f"the explicit bound ‖M(λ) − M(λ_g)‖ <= δ = {delta:.3g} between any point and its "
                 f"nearest grid point (Lipschitz constant {lipschitz:.3g} per unit total-variation "
                 f"distance of the weights, covering radius {rad:.3g})")
        dg = delta + 0.0
        con = float(np.max(fig.contraction + fig.kappa_R * dg))
        quad = float(np.max(fig.quadratic + 2 * fig.normM * dg + dg * dg))
        test = (f"max over the grid of ‖P^½ M_g P^-½‖ + κ(P^½)·δ = {con:.6g} < 1" if con < 1 else
                f"every grid cell satisfies ‖P^½ M_g P^-½‖ + κ(P^½)·δ < 1 or eig(M_gᵀPM_g − P) + "
                f"‖P‖(2‖M_g‖δ + δ²) < 0 (worst of the latter {quad:.3g}·‖P‖)")
    else:
        bound = (f"the explicit bound ‖M(λ) − Σ μ_j M(λ_j)‖ <= ε = {eps_cell:.3g} on every simplex of the "
                 f"grid (second-derivative bound {curvature:.3g} per unit total-variation distance "
                 f"squared, cell diameter {diam:.3g})")
        con = nu + fig.kappa_R * eps_cell
        quad = float(np.max(fig.quadratic)) + 2 * float(np.max(fig.normM)) * eps_cell + eps_cell ** 2
        test = (f"max over the grid of ‖P^½ M_g P^-½‖ + κ(P^½)·ε = {con:.6g} < 1" if con < 1 else
                f"max over the grid of eig(M_gᵀPM_g − P) + ‖P‖(2‖M_g‖ε + ε²) = {quad:.3g}·‖P‖ < 0")
    stmt = (f"{loop} is Schur stable for every {plant_set}: quadratic Lyapunov function V(x) = xᵀPx "
            f"checked on a barycentric grid of {K} points (spacing 1/{N}) with {bound}: {test} "
            f"(κ(P^½) = {fig.kappa_R:.3g}), min eig(P) = {fig.min_eig_P:.3g}·‖P‖, verified in numpy after "
            f"the solve.")
    Pn = fig.P / np.linalg.norm(fig.P, 2)
    grid = {"resolution": int(N), "points": int(K), "bound": how, "lipschitz": lipschitz,
            "curvature": curvature, "covering_radius": float(rad), "delta": float(delta),
            "cell_error": eps_cell, "contraction_max": nu, "kappa_sqrt_P": float(fig.kappa_R),
            "contraction_bound": float(con), "quadratic_bound": float(quad)}
    return LoopCertificate(proved=True, method="grid", statement=_sentence(stmt),
                           min_eig_P=fig.min_eig_P, max_eig_decrease=float(np.max(fig.quadratic)), P=(Pn,),
                           grid=grid, attempts=tuple(attempts), warnings=tuple(caught),
                           solve_time_s=time.perf_counter() - t0, **base)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


# --------------------------------------------------------------------------------------------
# ZOH-sampled families
# --------------------------------------------------------------------------------------------
def _lognorm(Z: np.ndarray) -> float:
    """Logarithmic 2-norm μ₂(Z) = λ_max((Z + Zᵀ)/2): ‖e^{Zt}‖₂ <= e^{μ₂(Z) t}."""
    return float(np.linalg.eigvalsh(_sym(Z))[-1])


def _zoh_blocks(A_vertices, B_vertices):
    As = np.asarray(A_vertices, dtype=float)
    if As.ndim != 3 or As.shape[1] != As.shape[2]:
        raise DimensionError(f"ZOH family: A vertices must have shape (v, n, n), got {As.shape}")
    v, n, _ = As.shape
    Bs = np.asarray(B_vertices, dtype=float).reshape(v, n, -1)
    m = Bs.shape[2]
    Z = np.zeros((v, n + m, n + m))
    Z[:, :n, :n] = As
    Z[:, :n, n:] = Bs
    return Z, n, m


def _spread(X: np.ndarray) -> float:
    """``max_{i,j} ‖Xᵢ − Xⱼ‖₂``: ``‖Σ dᵢ Xᵢ‖ <= ½‖d‖₁ · spread`` when ``Σ dᵢ = 0``."""
    v = X.shape[0]
    return max((float(np.linalg.norm(X[i] - X[j], 2)) for i in range(v) for j in range(i + 1, v)),
               default=0.0)


def zoh_bounds(A_vertices, B_vertices, dt: float) -> tuple[float, float]:
    """Lipschitz and second-derivative bounds of the exact ZOH of a continuous polytope.

    With ``(A, B)(λ) = Σ λᵢ (Aᵢ, Bᵢ)``, ``Z = [[A, B], [0, 0]]`` and ``E(λ) = e^{Z(λ) dt} =
    [[Φ, Γ], [0, I]]``, the k-th derivative along a direction Y is a k-fold Dyson integral,
    ``‖d^k/dh^k e^{(X + hY)dt}‖ <= dt^k ‖Y‖^k e^{dt · μ_max}`` with ``μ_max = max_i μ₂(Zᵢ)``
    (μ₂ is convex, so its maximum over the polytope is at a vertex), and
    ``‖Σ dᵢ Zᵢ‖ <= ½‖d‖₁ · max_{i,j} ‖Zᵢ − Zⱼ‖`` for Σd = 0.

    Returns
    -------
    lipschitz, curvature : float
        ``‖E(λ) − E(λ')‖ <= lipschitz · ½‖λ − λ'‖₁`` and
        ``‖D²E(λ)[d, d]‖ <= curvature · (½‖d‖₁)²``.
    """
    Z, _, _ = _zoh_blocks(A_vertices, B_vertices)
    spread = _spread(Z)
    growth = float(np.exp(dt * max(_lognorm(Zi) for Zi in Z)))
    return float(dt * spread * growth), float((dt * spread) ** 2 * growth)


def zoh_lipschitz(A_vertices, B_vertices, dt: float) -> float:
    """L with ``‖[Φ Γ](λ) − [Φ Γ](λ')‖₂ <= L · ½‖λ − λ'‖₁`` for the exact ZOH of the continuous
    polytope ``(A(λ), B(λ)) = Σ λᵢ (Aᵢ, Bᵢ)`` at sample time ``dt`` (:func:`zoh_bounds`):
    ``L = dt · max_{i,j}‖Zᵢ − Zⱼ‖ · e^{dt · max_i μ₂(Zᵢ)}``.
    """
    return zoh_bounds(A_vertices, B_vertices, dt)[0]


@dataclass(frozen=True)
class SampledFamily:
    """A ZOH-sampled polytope in closed loop with a fixed discrete controller.

    Attributes
    ----------
    M_of : callable
        ``M_of(lam)``, ``lam`` shape (k, v) → closed-loop matrices (k, N, N).
    n_vertices : int
    lipschitz : float
        ``‖M(λ) − M(λ')‖₂ <= lipschitz · ½‖λ − λ'‖₁``.
    curvature : float
        ``‖D²M(λ)[d, d]‖₂ <= curvature · (½‖d‖₁)²``.
    """

    M_of: object
    n_vertices: int
    lipschitz: float
    curvature: float


def sampled_loop_family(A_vertices, B_vertices, C_vertices, controller, dt: float, *,
                        delay_samples: int = 0) -> SampledFamily:
    """The closed loop of a ZOH-sampled continuous polytope and a fixed discrete controller,
    with rigorous Lipschitz and curvature bounds for :func:`certify_grid`.

    Plant at weights λ: ``x' = A(λ) x + B(λ) u(t − d·dt)``, ``y = C(λ) x`` with
    ``(A, B, C)(λ) = Σ λᵢ (Aᵢ, Bᵢ, Cᵢ)``, sampled exactly (ZOH) with the runtime timing
    (y[k] sampled before u[k] acts: state ``[x; u[k−1]; …; u[k−d]]``, as
    ``SampledModel.augmented()``); controller ``ξ+ = Ac ξ + Bc y``, ``u = Cc ξ + Dc y``; loop
    state ``[x; u-memory; ξ]``.

    Parameters
    ----------
    A_vertices, B_vertices, C_vertices : array_like, shapes (v, n, n), (v, n, 1), (v, 1, n)
    controller : (Ac, Bc, Cc, Dc)
        Shapes (nc, nc), (nc, 1), (1, nc), (1, 1).
    dt : float
        Sample time, s.
    delay_samples : int
        Whole samples of input delay d.

    Returns
    -------
    SampledFamily
        The bounds combine :func:`zoh_bounds` (``E = [[Φ, Γ], [0, I]]``) and
        ``max_{i,j} ‖Cᵢ − Cⱼ‖`` (C affine) through the blocks they enter: for d = 0,
        ``ΔM = [[I], [0]] Δ[Φ Γ] W(C) + [[Γ Dc], [Bc]] ΔC`` with ``W = [[I, 0], [Dc C, Cc]]``
        and ``D²M = [[I], [0]] D²[Φ Γ] W + 2 [[DΓ Dc DC, 0], [0, 0]]``; for d >= 1, Φ and Γ only
        fill the plant rows (a selection of norm 1) and C the ``u[k−1]`` and ξ rows.
    """
    Z, n, m = _zoh_blocks(A_vertices, B_vertices)
    if m != 1:
        raise DimensionError(f"sampled_loop_family: SISO plants expected, got {m} inputs")
    if not (np.isfinite(dt) and dt > 0):
        raise DimensionError(f"sampled_loop_family: dt must be a finite number > 0 s, got {dt!r}")
    v = Z.shape[0]
    Cs = np.asarray(C_vertices, dtype=float).reshape(v, 1, n)
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in controller)
    nc = int(round(np.sqrt(Ac.size)))
    Ac = Ac.reshape(nc, nc)
    Bc, Cc, Dc = Bc.reshape(nc, 1), Cc.reshape(1, nc), Dc.reshape(1, 1)
    d = int(delay_samples)
    N = n + d + nc

    def M_of(lam):
        lam = np.atleast_2d(np.asarray(lam, dtype=float))
        E = sla.expm(np.tensordot(lam, Z, axes=(1, 0)) * dt)  # (k, n+1, n+1), batched
        Phi, Gam = E[:, :n, :n], E[:, :n, n:]
        C = np.tensordot(lam, Cs, axes=(1, 0))                 # (k, 1, n)
        M = np.zeros((lam.shape[0], N, N))
        M[:, :n, :n] = Phi
        if d == 0:
            M[:, :n, :n] += Gam @ Dc @ C
            M[:, :n, n:] = Gam @ Cc
        else:
            M[:, :n, n + d - 1:n + d] = Gam                    # u[k−d] drives the plant
            M[:, n, :n] = (Dc @ C)[:, 0, :]                    # the u[k−1] slot takes u[k]
            M[:, n, n + d:] = Cc[0]
            for j in range(1, d):
                M[:, n + j, n + j - 1] = 1.0
        M[:, n + d:, :n] = Bc @ C
        M[:, n + d:, n + d:] = Ac
        return M

    L_E, K_E = zoh_bounds(Z[:, :n, :n], Z[:, :n, n:], dt)
    D_C = _spread(Cs)
    gam_max = float(np.exp(dt * max(_lognorm(Zi) for Zi in Z)))   # ‖Γ(λ)‖ <= ‖e^{Z dt}‖
    dc = abs(float(Dc[0, 0]))
    if d == 0:
        w_E = max(float(np.linalg.norm(np.block([[np.eye(n), np.zeros((n, nc))], [Dc @ Ci, Cc]]), 2))
                  for Ci in Cs)  # ‖W(C)‖ is convex in C: its maximum is at a vertex
        w_C = gam_max * dc + float(np.linalg.norm(Bc, 2))
        lipschitz = L_E * w_E + D_C * w_C
        curvature = K_E * w_E + 2.0 * dc * L_E * D_C
    else:
        lipschitz = L_E + D_C * float(np.linalg.norm(np.vstack([Dc, Bc]), 2))
        curvature = K_E
    return SampledFamily(M_of=M_of, n_vertices=v, lipschitz=float(lipschitz), curvature=float(curvature))


def sampled_feedthrough_family(A_vertices, B_vertices, C_vertices, D_vertices, controller,
                               dt: float) -> SampledFamily:
    """Like :func:`sampled_loop_family` for continuous plants with a feedthrough ``D`` and a
    strictly proper controller (``Dc = 0``, as the runtime's: u[k] uses the state before the
    sample's update).

    Plant at weights λ: ``x' = A(λ) x + B(λ) u``, ``y(t) = C(λ) x + D(λ) u``, sampled with the
    runtime timing, so the sample carries the held previous input: ``y[k] = C x[k] + D u[k−1]``
    (``SampledModel.from_continuous(...).augmented()``). Loop state ``[x; u[k−1]; ξ]``::

        M(λ) = [[Φ, 0, Γ Cc], [0, 0, Cc], [Bc C, Bc D, Ac]]

    ``M`` is affine in ``(Φ, Γ)`` and ``(C, D)`` and the controller enters no product with
    them, so ``‖ΔM‖ <= max(1, ‖Cc‖) ‖Δ[Φ Γ]‖ + ‖Bc‖ ‖Δ[C D]‖`` and only ``E = e^{Z dt}`` curves:
    ``lipschitz = max(1, ‖Cc‖) L_E + ‖Bc‖ · max_ij ‖[C D]_i − [C D]_j‖``,
    ``curvature = max(1, ‖Cc‖) K_E`` with ``(L_E, K_E)`` from :func:`zoh_bounds`.
    """
    Z, n, m = _zoh_blocks(A_vertices, B_vertices)
    if m != 1:
        raise DimensionError(f"sampled_feedthrough_family: SISO plants expected, got {m} inputs")
    if not (np.isfinite(dt) and dt > 0):
        raise DimensionError(f"sampled_feedthrough_family: dt must be a finite number > 0 s, got {dt!r}")
    v = Z.shape[0]
    CD = np.concatenate([np.asarray(C_vertices, dtype=float).reshape(v, 1, n),
                         np.asarray(D_vertices, dtype=float).reshape(v, 1, 1)], axis=2)
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in controller)
    nc = int(round(np.sqrt(Ac.size)))
    Ac, Bc, Cc, Dc = Ac.reshape(nc, nc), Bc.reshape(nc, 1), Cc.reshape(1, nc), Dc.reshape(1, 1)
    if Dc[0, 0] != 0.0:
        raise DimensionError("sampled_feedthrough_family: the controller must be strictly proper (Dc = 0)")
    N = n + 1 + nc

    def M_of(lam):
        lam = np.atleast_2d(np.asarray(lam, dtype=float))
        E = sla.expm(np.tensordot(lam, Z, axes=(1, 0)) * dt)
        Phi, Gam = E[:, :n, :n], E[:, :n, n:]
        cd = np.tensordot(lam, CD, axes=(1, 0))                 # (k, 1, n + 1)
        M = np.zeros((lam.shape[0], N, N))
        M[:, :n, :n] = Phi
        M[:, :n, n + 1:] = Gam @ Cc
        M[:, n, n + 1:] = Cc[0]
        M[:, n + 1:, :n + 1] = Bc @ cd
        M[:, n + 1:, n + 1:] = Ac
        return M

    L_E, K_E = zoh_bounds(Z[:, :n, :n], Z[:, :n, n:], dt)
    w = max(1.0, float(np.linalg.norm(Cc, 2)))
    lipschitz = w * L_E + float(np.linalg.norm(Bc, 2)) * _spread(CD)
    return SampledFamily(M_of=M_of, n_vertices=v, lipschitz=float(lipschitz), curvature=float(w * K_E))
