"""Polytopic mixed H2/H∞ state feedback with LMI pole regions (``msfsyn`` + ``lmireg``), certified.

For every vertex ``i`` of the polytope, with one common ``X ≻ 0`` and ``Y = K X``
(Chilali & Gahinet 1996; Khargonekar & Rotea 1991; thesis appendix D), writing
``Φ_i = A_i X + B2_i Y + (A_i X + B2_i Y)ᵀ``:

* pole region:   ``L ⊗ X + M ⊗ (A_i X + B2_i Y) + Mᵀ ⊗ (A_i X + B2_i Y)ᵀ ≺ 0``
* H∞ (squared):  ``[[Φ_i, B1, (C1 X + D12 Y)ᵀ], [B1ᵀ, −I, D11ᵀ], [C1 X + D12 Y, D11, −g I]] ≺ 0``
  gives ``‖T∞‖² < g`` (``form="linear"``: ``−γ I`` in both diagonal blocks, ``‖T∞‖ < γ``)
* H2:            ``[[Φ_i, B1], [B1ᵀ, −I]] ≺ 0``, ``[[Q, C2 X + D22 Y], [·ᵀ, X]] ≻ 0`` gives
  ``‖T2‖² < tr Q``

Objective: ``a·g + b·tr Q`` (``squared``: a‖T∞‖² + b‖T2‖² as ``msfsyn``; ``linear``:
a‖T∞‖ + b‖T2‖²), optional hard bounds ``γ0, ν0``; pure pole placement when a = b = 0.
Every LMI is built exactly symmetric and "≺ 0" is imposed as "⪯ −ε I" with ``ε`` a fixed
multiple of the solver's feasibility tolerance. The vertices are first put in a common
diagonally scaled state (balancing); ``K`` is mapped back. After the solve, the result is
certified in :mod:`designer.lmi.certify`, whatever the solver status said.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from identification.errors import ConfigError, DesignerWarning

from .certify import Certification, Check, certify_gain_poles, certify_state_feedback
from .plant_file import load_plant_spec, validate_plant_spec
from .polytope import Polytope, basis_mismatch
from .regions import Region

__all__ = [
    "load_plant_spec",
    "validate_plant_spec",
    "Objective",
    "SynthesisProblem",
    "SynthesisResult",
    "synthesize",
    "synthesize_polytope",
    "ObserverResult",
    "synthesize_observer",
    "default_observer_region",
    "OBSERVER_REGION_SPEC",
    "diagnose_infeasibility",
    "SOLVER_TOLERANCES",
    "MARGIN_FACTOR",
]

#: Feasibility tolerance each solver is run with (also passed as its options).
SOLVER_TOLERANCES = {"CLARABEL": 1e-8, "SCS": 1e-6, "CVXOPT": 1e-8}
#: Strictness margin ε = MARGIN_FACTOR · tolerance (so that a solution that violates an LMI by
#: the solver's tolerance still satisfies the strict inequality).
MARGIN_FACTOR = 10.0


def _solver_options(solver: str) -> dict:
    tol = SOLVER_TOLERANCES.get(solver)
    if solver == "CLARABEL":
        return {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "max_iter": 500}
    if solver == "SCS":
        return {"eps_abs": tol, "eps_rel": tol, "max_iters": 50_000}
    if solver == "CVXOPT":
        return {"abstol": tol, "reltol": tol, "feastol": tol}
    return {}


# ---------------------------------------------------------------------------------------
# objective
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Objective:
    """Weights and hard bounds of the mixed criterion.

    Attributes
    ----------
    hinf_weight, h2_weight : float >= 0
        ``a`` and ``b`` of ``a‖T∞‖² + b‖T2‖²`` (``form="squared"``) or ``a‖T∞‖ + b‖T2‖²``
        (``form="linear"``). Both zero: pure pole placement.
    hinf_bound, h2_bound : float or None
        Hard constraints ``‖T∞‖ < γ0``, ``‖T2‖ < ν0``.
    """

    hinf_weight: float = 1.0
    h2_weight: float = 1.0
    form: str = "squared"
    hinf_bound: float | None = None
    h2_bound: float | None = None

    @classmethod
    def from_spec(cls, spec: dict | None, *, has_h2: bool) -> Objective:
        spec = dict(spec or {})
        b_default = 1.0 if has_h2 else 0.0
        hw = spec.get("hinf_weight")
        bw = spec.get("h2_weight")
        return cls(
            hinf_weight=1.0 if hw is None else float(hw),
            h2_weight=b_default if bw is None else float(bw),
            form=spec.get("form") or "squared",
            hinf_bound=None if spec.get("hinf_bound") is None else float(spec["hinf_bound"]),
            h2_bound=None if spec.get("h2_bound") is None else float(spec["h2_bound"]),
        )

    @property
    def uses_hinf(self) -> bool:
        return self.hinf_weight > 0 or self.hinf_bound is not None

    @property
    def uses_h2(self) -> bool:
        return self.h2_weight > 0 or self.h2_bound is not None

    def to_spec(self) -> dict:
        return {
            "hinf_weight": self.hinf_weight,
            "h2_weight": self.h2_weight,
            "form": self.form,
            "hinf_bound": self.hinf_bound,
            "h2_bound": self.h2_bound,
        }


# ---------------------------------------------------------------------------------------
# the parameterized cvxpy problem
# ---------------------------------------------------------------------------------------
def _sym(M):
    return 0.5 * (M + M.T)


class SynthesisProblem:
    """cvxpy problem for a fixed polytope and constraint structure, re-solvable via Parameters.

    The structure (which region pieces, which performance channels, which hard bounds) is
    fixed at construction; the numbers (α, disk radius/centre, sector angle, strip edges,
    weights a/b, bounds γ0/ν0) are cvxpy Parameters, so :meth:`solve` with new values reuses
    the compiled problem (DPP).

    Parameters
    ----------
    polytope : Polytope
        Already in the (scaled) basis in which the LMIs are solved.
    kinds : tuple of str
        Region piece kinds in order (``Region.pieces[i].kind``).
    hinf, h2 : bool
        Include the H∞ / H2 LMIs.
    form : {"squared", "linear"}
    hinf_bound, h2_bound : bool
        Include the hard-bound constraints.
    margin : float
        Strictness margin ε (≺ 0 is imposed as ⪯ −ε I).
    """

    def __init__(
        self,
        polytope: Polytope,
        kinds: tuple,
        *,
        hinf: bool,
        h2: bool,
        form: str = "squared",
        hinf_bound: bool = False,
        h2_bound: bool = False,
        margin: float = 1e-7,
    ):
        import cvxpy as cp

        self.polytope = polytope
        self.kinds = tuple(kinds)
        self.hinf, self.h2, self.form = bool(hinf), bool(h2), form
        self.margin = float(margin)
        n, m = polytope.n, polytope.m
        eps = self.margin
        X = cp.Variable((n, n), symmetric=True, name="X")
        Y = cp.Variable((m, n), name="Y")
        self.X, self.Y = X, Y
        self.params: dict[str, cp.Parameter] = {}
        cons = []
        I_n = np.eye(n)
        perf = self.hinf or self.h2
        cons.append(X >> (eps if perf else 1.0) * I_n)

        def par(name, **kw):
            p = cp.Parameter(name=name, **kw)
            self.params[name] = p
            return p

        for idx, kind in enumerate(self.kinds):
            if kind == "half_plane":
                alpha = par(f"alpha{idx}")
            elif kind == "disk":
                r, c = par(f"radius{idx}", nonneg=True), par(f"center{idx}")
            elif kind == "sector":
                sn, cs = par(f"sin{idx}", nonneg=True), par(f"cos{idx}", nonneg=True)
            elif kind == "vertical_strip":
                lo, hi = par(f"lo{idx}"), par(f"hi{idx}")
            for v in polytope.vertices:
                AX = v.A @ X + v.B2 @ Y
                if kind == "half_plane":
                    F = _sym(2 * alpha * X + AX + AX.T)
                elif kind == "disk":
                    F = _sym(cp.bmat([[-r * X, AX - c * X], [AX.T - c * X, -r * X]]))
                elif kind == "sector":
                    F = _sym(
                        cp.bmat(
                            [
                                [sn * (AX + AX.T), cs * (AX - AX.T)],
                                [cs * (AX.T - AX), sn * (AX + AX.T)],
                            ]
                        )
                    )
                elif kind == "vertical_strip":
                    F = _sym(
                        cp.bmat(
                            [
                                [2 * lo * X - AX - AX.T, np.zeros((n, n))],
                                [np.zeros((n, n)), AX + AX.T - 2 * hi * X],
                            ]
                        )
                    )
                else:
                    raise ValueError(f"unknown region piece kind {kind!r}")
                cons.append(F << -eps * np.eye(F.shape[0]))
        self.gam = cp.Variable(name="gamma", nonneg=True) if self.hinf else None
        self.Q = None
        if self.hinf:
            for v in polytope.vertices:
                AX = v.A @ X + v.B2 @ Y
                nw, p1 = v.B1.shape[1], v.C1.shape[0]
                CX = v.C1 @ X + v.D12 @ Y
                w_block = -np.eye(nw) if form == "squared" else -self.gam * np.eye(nw)
                H = cp.bmat(
                    [
                        [AX + AX.T, v.B1, CX.T],
                        [v.B1.T, w_block, v.D11.T],
                        [CX, v.D11, -self.gam * np.eye(p1)],
                    ]
                )
                cons.append(_sym(H) << -eps * np.eye(H.shape[0]))
        if self.h2:
            p2 = polytope.vertices[0].C2.shape[0]
            self.Q = cp.Variable((p2, p2), symmetric=True, name="Q")
            for v in polytope.vertices:
                AX = v.A @ X + v.B2 @ Y
                nw = v.B1.shape[1]
                L1 = cp.bmat([[AX + AX.T, v.B1], [v.B1.T, -np.eye(nw)]])
                cons.append(_sym(L1) << -eps * np.eye(L1.shape[0]))
                CX = v.C2 @ X + v.D22 @ Y
                L2 = cp.bmat([[self.Q, CX], [CX.T, X]])
                cons.append(_sym(L2) >> eps * np.eye(L2.shape[0]))
        obj = 0
        if self.hinf:
            a = par("hinf_weight", nonneg=True)
            obj = obj + a * self.gam
            if hinf_bound:
                cons.append(self.gam <= par("hinf_bound_param", nonneg=True))
        if self.h2:
            b = par("h2_weight", nonneg=True)
            obj = obj + b * cp.trace(self.Q)
            if h2_bound:
                cons.append(cp.trace(self.Q) <= par("h2_bound_param", nonneg=True))
        self.has_hinf_bound, self.has_h2_bound = bool(hinf_bound), bool(h2_bound)
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        self._last_solver = None

    @classmethod
    def for_design(cls, polytope, region: Region, objective: Objective, *, margin: float) -> SynthesisProblem:
        return cls(
            polytope,
            tuple(p.kind for p in region.pieces),
            hinf=objective.uses_hinf,
            h2=objective.uses_h2,
            form=objective.form,
            hinf_bound=objective.hinf_bound is not None,
            h2_bound=objective.h2_bound is not None,
            margin=margin,
        )

    def set_values(self, region: Region, objective: Objective | None = None):
        kinds = tuple(p.kind for p in region.pieces)
        if kinds != self.kinds:
            raise ValueError(f"region pieces {kinds} differ from the compiled structure {self.kinds}")
        P = self.params
        for idx, p in enumerate(region.pieces):
            if p.kind == "half_plane":
                P[f"alpha{idx}"].value = p.alpha
            elif p.kind == "disk":
                P[f"radius{idx}"].value, P[f"center{idx}"].value = p.radius, p.center
            elif p.kind == "sector":
                P[f"sin{idx}"].value = math.sin(p.theta)
                P[f"cos{idx}"].value = math.cos(p.theta)
            else:
                P[f"lo{idx}"].value, P[f"hi{idx}"].value = p.lo, p.hi
        if objective is not None:
            if self.hinf:
                P["hinf_weight"].value = objective.hinf_weight
                if self.has_hinf_bound:
                    g0 = objective.hinf_bound
                    P["hinf_bound_param"].value = g0 * g0 if self.form == "squared" else g0
            if self.h2:
                P["h2_weight"].value = objective.h2_weight
                if self.has_h2_bound:
                    P["h2_bound_param"].value = objective.h2_bound**2

    def solve(
        self,
        region: Region,
        objective: Objective | None = None,
        *,
        solver: str = "CLARABEL",
        **solver_opts,
    ) -> dict:
        """Solve with the given numbers; returns a dict of raw results (scaled basis)."""
        import cvxpy as cp

        self.set_values(region, objective)
        opts = {**_solver_options(solver), **solver_opts}
        if solver == "SCS" and self._last_solver == "SCS" and self.X.value is not None:
            opts.setdefault("warm_start", True)  # SCS re-solves start from the last point
        self._last_solver = solver
        t0 = time.perf_counter()
        error = None
        try:
            self.problem.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            error = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        wall = time.perf_counter() - t0
        stats = self.problem.solver_stats if error is None else None
        solve_time = getattr(stats, "solve_time", None) if stats is not None else None
        if solve_time is None:
            solve_time = wall
        status = self.problem.status if error is None else "solver_error"
        comp = getattr(self.problem, "compilation_time", None) if error is None else None
        out = {
            "status": status,
            "error": error,
            "solve_time_s": float(solve_time),
            "wall_time_s": float(wall),
            # cvxpy canonicalization (full on the first solve, parameter update afterwards)
            "compile_time_s": float(comp if comp is not None else max(wall - solve_time, 0.0)),
        }
        if error is None and status in cp.settings.SOLUTION_PRESENT and self.X.value is not None:
            X = np.asarray(self.X.value, dtype=float)
            out["X"] = 0.5 * (X + X.T)
            out["Y"] = np.asarray(self.Y.value, dtype=float)
            out["gam"] = float(self.gam.value) if self.hinf else None
            out["trQ"] = float(np.trace(self.Q.value)) if self.h2 else None
        return out

    def certificate(self, X: np.ndarray, K: np.ndarray, region: Region) -> dict:
        """LMIs re-evaluated in numpy at fixed ``(X, Y = K X)``, no margins; the bounds proved.

        Returns ``x_min_eig`` (must be > 0), ``region_max_eig`` and ``lyap_max_eig`` (largest
        eigenvalue over vertices of the region LMI and of ``[[Φ, B1], [B1ᵀ, −I]]``, must be
        < 0), and the smallest bounds this ``(X, K)`` proves over the whole polytope:
        ``hinf`` from the Schur complement of the H∞ LMI (``g ≥ λmax(−Z W⁻¹ Zᵀ)``, maximized
        over vertices; for ``form="linear"`` by bisection on γ) and ``h2 = sqrt(max_i
        tr(C_i X C_iᵀ))`` with ``C_i = C2_i + D22_i K`` (convex in the vertex weights, so the
        vertex maximum bounds every convex combination).
        """
        Xs = 0.5 * (X + X.T)
        Y = K @ Xs
        out = {
            "x_min_eig": float(np.min(np.linalg.eigvalsh(Xs))),
            "region_max_eig": -np.inf,
            "lyap_max_eig": -np.inf,
            "hinf": None,
            "h2": None,
        }
        L, M = region.LM()
        gs, h2s = [], []
        for v in self.polytope.vertices:
            AX = v.A @ Xs + v.B2 @ Y
            if L.size:
                F = np.kron(L, Xs) + np.kron(M, AX) + np.kron(M.T, AX.T)
                out["region_max_eig"] = max(
                    out["region_max_eig"], float(np.max(np.linalg.eigvalsh(0.5 * (F + F.T))))
                )
            if not (self.hinf or self.h2):
                continue
            nw = v.B1.shape[1]
            W = np.block([[AX + AX.T, v.B1], [v.B1.T, -np.eye(nw)]])
            W = 0.5 * (W + W.T)
            if self.h2 or (self.hinf and self.form == "squared"):
                lw = float(np.max(np.linalg.eigvalsh(W)))
                out["lyap_max_eig"] = max(out["lyap_max_eig"], lw)
            if self.hinf:
                Z = np.hstack([v.C1 @ Xs + v.D12 @ Y, v.D11])
                if self.form == "squared":
                    G = -Z @ np.linalg.solve(W, Z.T)
                    gs.append(float(np.max(np.linalg.eigvalsh(0.5 * (G + G.T)))))
                else:
                    level, lam = _linear_hinf_level(AX, v.B1, Z, v.D11.shape[0])
                    gs.append(level)
                    out["lyap_max_eig"] = max(out["lyap_max_eig"], lam)
            if self.h2:
                Ccl = v.C2 + v.D22 @ K
                h2s.append(float(np.trace(Ccl @ Xs @ Ccl.T)))
        if self.hinf and gs:
            g = max(gs)
            out["hinf"] = math.sqrt(max(g, 0.0)) if self.form == "squared" else g
        if self.h2 and h2s:
            out["h2"] = math.sqrt(max(max(h2s), 0.0))
        return out


def _linear_hinf_level(AX, B1, Z, p1, *, rtol=1e-12) -> tuple[float, float]:
    """Smallest γ with [[Φ, B1, ·], [B1ᵀ, −γI, D11ᵀ], [Z₁, D11, −γI]] ≺ 0 (monotone; bisection).

    Returns ``(γ, λmax of the LMI at γ)`` (the latter < 0 when γ is finite)."""
    n, nw = AX.shape[0], B1.shape[1]
    CX, D11 = Z[:, :n], Z[:, n:]

    def lam(g):
        H = np.block([[AX + AX.T, B1, CX.T], [B1.T, -g * np.eye(nw), D11.T], [CX, D11, -g * np.eye(p1)]])
        return float(np.max(np.linalg.eigvalsh(0.5 * (H + H.T))))

    hi = 1.0
    k = 0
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


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VertexReport:
    """Per-vertex certified figures: norms of the closed loop and its eigenvalues (rad/s)."""

    label: str
    hinf: float
    h2: float
    poles: np.ndarray
    in_region: bool

    def to_dict(self):
        return {
            "label": self.label,
            "hinf": _f(self.hinf),
            "h2": _f(self.h2),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "in_region": bool(self.in_region),
        }


def _f(x):
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    return x if math.isfinite(x) else "inf"


@dataclass(frozen=True)
class SynthesisResult:
    """Result of :func:`synthesize` (frozen; ``to_dict()`` is the synthesis.json document).

    Attributes
    ----------
    status : {"certified", "infeasible", "uncertified", "solver_error"}
    K : ndarray (m, n) or None
        State feedback ``u = K x`` in the basis of the given vertices (closed loop A + B2 K).
    X : ndarray (n, n) or None
        Common Lyapunov matrix (vertex basis).
    bounds : dict  ``{"hinf": γ or None, "h2": ν or None}`` guaranteed over the polytope.
    vertices : tuple of VertexReport
    solver : dict  ``{"name", "status", "solve_time_s", "compile_time_s"}``
    region : Region ; objective : Objective
    certification : Certification or None
    diagnostics : dict ; scaling : dict ; warnings : tuple of str
    """

    status: str
    K: np.ndarray | None
    X: np.ndarray | None
    bounds: dict
    vertices: tuple
    solver: dict
    region: Region
    objective: Objective
    certification: Certification | None
    diagnostics: dict = field(default_factory=dict)
    scaling: dict = field(default_factory=dict)
    warnings: tuple = ()

    @property
    def certified(self) -> bool:
        return self.status == "certified"

    def to_dict(self) -> dict:
        cert = (
            self.certification.to_dict()
            if self.certification is not None
            else {"checks": [], "random_points": {"count": 0, "all_in_region": False, "poles": []}}
        )
        return {
            "status": self.status,
            "K": None if self.K is None else np.asarray(self.K).tolist(),
            "bounds": {"hinf": _f(self.bounds.get("hinf")), "h2": _f(self.bounds.get("h2"))},
            "vertices": [v.to_dict() for v in self.vertices],
            "solver": dict(self.solver),
            "region": self.region.to_spec(),
            "objective": self.objective.to_spec(),
            "certification": cert,
            "diagnostics": self.diagnostics,
            "scaling": self.scaling,
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------------------------------
# synthesis
# ---------------------------------------------------------------------------------------
def _scaling_for(polytope: Polytope, scale: bool):
    n = polytope.n
    t = polytope.balancing_scaling() if scale else np.ones(n)
    T = np.diag(t)
    sp = polytope.transformed(T) if scale else polytope

    def spread(p):
        # max over vertices of the ratio of the largest to the smallest row/column norm of A
        out = 1.0
        for v in p.vertices:
            r = np.linalg.norm(v.A, axis=1) + np.linalg.norm(v.A, axis=0)
            out = max(out, float(r.max() / max(r.min(), 1e-300)))
        return out

    info = {
        "applied": bool(scale),
        "method": "common diagonal balancing (scipy matrix_balance of the bordered "
        "sum of |A_i|, |B_i|, |C_i|); x = diag(state_scaling) x_scaled; "
        "K = K_scaled diag(state_scaling)^-1",
        "state_scaling": t.tolist(),
        "row_col_norm_ratio_before": spread(polytope),
        "row_col_norm_ratio_after": spread(sp),
    }
    return sp, T, info


def _check_solver(solver: str) -> str:
    import cvxpy as cp

    name = str(solver).upper()
    installed = cp.installed_solvers()
    if name not in installed:
        raise ConfigError(f"solver: expected one of the installed cvxpy solvers {installed}, got {solver!r}")
    return name


def synthesize_polytope(
    polytope: Polytope,
    *,
    region: Region | None = None,
    objective: Objective | None = None,
    solver: str = "CLARABEL",
    scale: bool = True,
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool = True,
    fallback: str | None = "SCS",
    warnings_list=None,
) -> SynthesisResult:
    """Mixed H2/H∞ state feedback with pole region on a :class:`Polytope` (see module doc).

    Parameters
    ----------
    polytope : Polytope
    region : Region, default the thesis region (α = 10, r = 200, ζ = 0.707)
    objective : Objective, default ``a = 1`` and ``b = 1`` (``b = 0`` without z2)
    solver : str
        cvxpy solver name (``"CLARABEL"``, ``"SCS"``, ``"CVXOPT"`` if installed).
    scale : bool
        Common diagonal balancing before the solve (undone on K).
    margin : float, optional
        Strictness ε; default ``MARGIN_FACTOR · SOLVER_TOLERANCES[solver]``.
    certify_points : int
        Random convex combinations checked (≤ 300).
    diagnose : bool
        On infeasibility, locate the infeasible constraint family and suggest a relaxation.
    fallback : str or None
        Solver retried (with its own tolerance and margin) when ``solver`` raises an error
        instead of returning a status; the retry is reported in ``solver`` and ``warnings``.
    """
    region = Region.from_spec(None) if region is None else region
    objective = Objective(h2_weight=1.0 if polytope.has_h2 else 0.0) if objective is None else objective
    if objective.uses_h2 and not polytope.has_h2:
        raise ConfigError("objective.h2_weight: an H2 objective needs vertices with C2 (z2 output)")
    solver = _check_solver(solver)
    tol = SOLVER_TOLERANCES.get(solver, 1e-7)
    eps = MARGIN_FACTOR * tol if margin is None else float(margin)
    warns = list(warnings_list or [])
    sp, T, scaling = _scaling_for(polytope, scale)
    t_build = time.perf_counter()
    prob = SynthesisProblem.for_design(sp, region, objective, margin=eps)
    build_time = time.perf_counter() - t_build
    raw = prob.solve(region, objective, solver=solver)
    solver_info = {
        "name": solver,
        "status": raw["status"],
        "solve_time_s": raw["solve_time_s"],
        "compile_time_s": raw["compile_time_s"] + build_time,
        "margin": eps,
        "tolerance": tol,
    }
    if raw.get("error"):
        solver_info["error"] = raw["error"]
        fb = None if fallback is None else str(fallback).upper()
        if fb and fb != solver and margin is None:
            import cvxpy as cp

            if fb in cp.installed_solvers():
                eps_fb = MARGIN_FACTOR * SOLVER_TOLERANCES.get(fb, 1e-6)
                prob = SynthesisProblem.for_design(sp, region, objective, margin=eps_fb)
                raw = prob.solve(region, objective, solver=fb)
                warns.append(
                    f"solver {solver} failed ({solver_info['error']}); retried with {fb}, "
                    f"which returned {raw['status']!r}"
                )
                solver_info.update(
                    name=fb,
                    status=raw["status"],
                    solve_time_s=raw["solve_time_s"],
                    margin=eps_fb,
                    tolerance=SOLVER_TOLERANCES.get(fb),
                    fallback_from=solver,
                )
                solver, eps = fb, eps_fb
    if "X" not in raw:
        status = "infeasible" if raw["status"] in ("infeasible", "infeasible_inaccurate") else "solver_error"
        diag = {}
        if raw["status"] == "infeasible_inaccurate":
            warns.append(
                "solver status 'infeasible_inaccurate': infeasibility was not proved to full "
                "accuracy; the problem may be feasible but badly conditioned"
            )
        if status == "infeasible" and diagnose:
            diag = diagnose_infeasibility(sp, region, objective, solver=solver, margin=eps)
            if polytope.basis != "controllable_canonical" and basis_mismatch(polytope.vertices):
                diag["basis_mismatch"] = basis_mismatch(polytope.vertices)
                diag["suggestions"] = diag.get("suggestions", []) + [
                    "the vertices look like different state bases: realize the identified "
                    "models in one "
                    "common basis (Polytope.from_models, controllable canonical form)"
                ]
        elif status == "solver_error":
            diag = {
                "message": raw.get("error") or f"solver returned status {raw['status']!r} without a solution"
            }
        return SynthesisResult(
            status,
            None,
            None,
            {"hinf": None, "h2": None},
            (),
            solver_info,
            region,
            objective,
            None,
            diag,
            scaling,
            tuple(warns),
        )
    Xs, Ys = raw["X"], raw["Y"]
    Ks = np.linalg.solve(Xs.T, Ys.T).T  # Y X⁻¹
    Tinv = np.linalg.inv(T)
    K = Ks @ Tinv
    X = T @ Xs @ T.T
    gam, trQ = raw["gam"], raw["trQ"]
    solver_info["hinf_value"] = (
        None if gam is None else (math.sqrt(gam) if objective.form == "squared" else gam)
    )
    solver_info["h2_value"] = None if trQ is None else math.sqrt(max(trQ, 0.0))
    # certificate: LMIs re-evaluated in numpy at (X, Y = K X) exactly; the bounds are the ones
    # this (X, K) proves over the whole polytope, not the solver's objective values
    cc = prob.certificate(Xs, Ks, region)
    hinf_b, h2_b = cc["hinf"], cc["h2"]
    lmi_ok = cc["x_min_eig"] > 0 and cc["region_max_eig"] < 0 and cc["lyap_max_eig"] < 0
    resid = (
        lmi_ok,
        f"X min eigenvalue {cc['x_min_eig']:.3g} (> 0), region LMI max eigenvalue "
        f"{cc['region_max_eig']:.3g} "
        f"(< 0), Lyapunov block max eigenvalue {cc['lyap_max_eig']:.3g} (< 0), "
        "common X over all vertices",
    )
    for name, sv, cv in (
        ("hinf", solver_info["hinf_value"], hinf_b),
        ("h2", solver_info["h2_value"], h2_b),
    ):
        if sv is not None and cv is not None and cv > sv * (1 + 1e-3):
            warns.append(
                f"{name} bound proved by (X, K) is {cv:.6g}, above the solver's {sv:.6g} "
                "(solver inaccuracy); the proved value is reported"
            )
    cert = certify_state_feedback(
        polytope,
        K,
        region,
        hinf_bound=hinf_b,
        h2_bound=h2_b,
        lmi_residual=resid,
        random_count=certify_points,
        seed=seed,
    )
    extra = []
    if objective.hinf_bound is not None and hinf_b is not None:
        extra.append(
            Check(
                "hinf_hard_bound",
                bool(hinf_b < objective.hinf_bound),
                f"proved H-inf bound {hinf_b:.6g} vs required hinf_bound {objective.hinf_bound:g}",
            )
        )
    if objective.h2_bound is not None and h2_b is not None:
        extra.append(
            Check(
                "h2_hard_bound",
                bool(h2_b < objective.h2_bound),
                f"proved H2 bound {h2_b:.6g} vs required h2_bound {objective.h2_bound:g}",
            )
        )
    if extra:
        cert = replace(cert, checks=cert.checks + tuple(extra))
    if raw["status"] != "optimal":
        warns.append(f"solver status {raw['status']!r}: the solution was accepted only after certification")
    status = "certified" if cert.ok else "uncertified"
    reports = tuple(
        VertexReport(
            v.label,
            cert.vertex_hinf[i],
            cert.vertex_h2[i],
            cert.vertex_poles[i],
            cert.vertex_in_region[i],
        )
        for i, v in enumerate(polytope.vertices)
    )
    diag = {} if cert.ok else {"failed_checks": cert.failed()}
    return SynthesisResult(
        status,
        K,
        X,
        {"hinf": hinf_b, "h2": h2_b},
        reports,
        solver_info,
        region,
        objective,
        cert,
        diag,
        scaling,
        tuple(warns),
    )


def synthesize(
    spec: dict,
    *,
    solver: str = "CLARABEL",
    scale: bool = True,
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool = True,
    source: str = "plant",
) -> SynthesisResult:
    """Synthesize from a PLANT.json dictionary (see :mod:`designer.lmi.plant_file`).

    Returns a :class:`SynthesisResult`; ``result.to_dict()`` is the synthesis.json document.
    Raises :class:`ConfigError` for a malformed spec. User vertices that look like
    different state bases give a :class:`DesignerWarning` (also listed in ``warnings``).
    """
    spec = validate_plant_spec(spec, source=source)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DesignerWarning)
        poly = Polytope.from_spec(spec, source=source)
    msgs = []
    for w in caught:
        msgs.append(str(w.message))
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    region = Region.from_spec(spec.get("region"), source=f"{source}: field 'region'")
    objective = Objective.from_spec(spec.get("objective"), has_h2=poly.has_h2)
    return synthesize_polytope(
        poly,
        region=region,
        objective=objective,
        solver=solver,
        scale=scale,
        margin=margin,
        certify_points=certify_points,
        seed=seed,
        diagnose=diagnose,
        warnings_list=msgs,
    )


# ---------------------------------------------------------------------------------------
# infeasibility diagnostics
# ---------------------------------------------------------------------------------------
def _feasible(poly, region, *, solver, margin, objective=None, cache=None) -> bool:
    import cvxpy as cp

    obj = objective if objective is not None else Objective(hinf_weight=0.0, h2_weight=0.0)
    key = (
        id(poly),
        tuple(p.kind for p in region.pieces),
        obj.uses_hinf,
        obj.uses_h2,
        obj.hinf_bound is not None,
        obj.h2_bound is not None,
    )
    prob = None if cache is None else cache.get(key)
    if prob is None:
        prob = SynthesisProblem.for_design(poly, region, obj, margin=margin)
        if cache is not None:
            cache[key] = prob
    if not region.pieces and not obj.uses_hinf and not obj.uses_h2:
        return True
    raw = prob.solve(region, obj, solver=solver)
    return raw["status"] in cp.settings.SOLUTION_PRESENT


def _bisect(feasible_at, good: float, bad: float, *, iters: int = 18) -> float:
    for _ in range(iters):
        mid = 0.5 * (good + bad)
        if feasible_at(mid):
            good = mid
        else:
            bad = mid
    return good


def _largest_alpha(poly, base: Region, hp, *, solver, margin, cache, max_steps: int = 12):
    """Largest α with ``base`` (whose half-plane is replaced) feasible; None if none found."""

    def ok(alpha):
        return _feasible(
            poly,
            base.replace("half_plane", type(hp)(alpha)),
            solver=solver,
            margin=margin,
            cache=cache,
        )

    step = max(1.0, abs(hp.alpha))
    lo = hp.alpha - step
    for _ in range(max_steps):
        if ok(lo):
            return _bisect(ok, lo, hp.alpha)
        step *= 2.0
        lo = hp.alpha - step
    return None


def diagnose_infeasibility(
    poly: Polytope, region: Region, objective: Objective, *, solver="CLARABEL", margin=1e-7
) -> dict:
    """Which constraint family is infeasible, and the nearest feasible relaxation.

    Re-solves (with the same compiled Parameter problems) each region piece alone over all
    vertices, each vertex alone with the whole region, and the hard performance bounds alone;
    then bisects the requested α (largest feasible), ζ (largest feasible) and disk radius
    (smallest feasible) with the other pieces kept.
    """
    cache: dict = {}
    families = []
    for p in region.pieces:
        ok = _feasible(poly, Region((p,)), solver=solver, margin=margin, cache=cache)
        families.append({"family": f"region:{p.kind}", "constraint": p.describe(), "feasible_alone": ok})
    vertex_polys = [Polytope((v,), basis=poly.basis) for v in poly.vertices]
    for v, vp in zip(poly.vertices, vertex_polys, strict=False):
        ok = _feasible(vp, region, solver=solver, margin=margin, cache=cache)
        families.append(
            {
                "family": f"vertex:{v.label}",
                "constraint": f"vertex '{v.label}' alone, whole region",
                "feasible_alone": ok,
            }
        )
    region_ok = _feasible(poly, region, solver=solver, margin=margin, cache=cache)
    families.append(
        {
            "family": "region:all",
            "constraint": region.describe() + " on all vertices",
            "feasible_alone": region_ok,
        }
    )
    if objective.hinf_bound is not None or objective.h2_bound is not None:
        bo = Objective(
            hinf_weight=0.0,
            h2_weight=0.0,
            form=objective.form,
            hinf_bound=objective.hinf_bound,
            h2_bound=objective.h2_bound,
        )
        ok = _feasible(poly, Region(()), solver=solver, margin=margin, objective=bo, cache=cache)
        families.append(
            {
                "family": "bounds",
                "constraint": "hard H-inf/H2 bounds without region",
                "feasible_alone": ok,
            }
        )
    infeasible = [f["family"] for f in families if not f["feasible_alone"]]
    suggestions = []
    found = {}
    if not region_ok:
        hp = region.piece("half_plane")
        if hp is not None:
            rest = region.replace("half_plane", None)
            base, what = (region, "other pieces kept")
            if not _feasible(poly, rest, solver=solver, margin=margin, cache=cache):
                base, what = (Region((hp,)), "half-plane alone, other pieces removed")
            a = _largest_alpha(poly, base, hp, solver=solver, margin=margin, cache=cache)
            if a is not None:
                key = "largest_feasible_alpha" if base is region else "largest_feasible_alpha_alone"
                found[key] = a
                suggestions.append(
                    f"largest feasible alpha is about {a:.4g} ({what}; requested {hp.alpha:g}): "
                    f"relax region.alpha to {math.floor(a * 100) / 100:g}"
                )
        sec = region.piece("sector")
        if sec is not None:
            rest = region.replace("sector", None)
            if _feasible(poly, rest, solver=solver, margin=margin, cache=cache):
                z = _bisect(
                    lambda x: _feasible(
                        poly,
                        region.replace("sector", type(sec)(x)),
                        solver=solver,
                        margin=margin,
                        cache=cache,
                    ),
                    0.0,
                    sec.min_damping,
                )
                if _feasible(
                    poly,
                    region.replace("sector", type(sec)(z)),
                    solver=solver,
                    margin=margin,
                    cache=cache,
                ):
                    found["largest_feasible_min_damping"] = z
                    suggestions.append(
                        f"largest feasible min_damping is about {z:.4g} (requested {sec.min_damping:g})"
                    )
        dk = region.piece("disk")
        if dk is not None:
            rest = region.replace("disk", None)
            if _feasible(poly, rest, solver=solver, margin=margin, cache=cache):
                hi = dk.radius * 2.0
                k = 0
                while (
                    not _feasible(
                        poly,
                        region.replace("disk", type(dk)(hi, dk.center)),
                        solver=solver,
                        margin=margin,
                        cache=cache,
                    )
                    and k < 12
                ):
                    hi *= 2.0
                    k += 1
                if k < 12:
                    r = -_bisect(
                        lambda x: _feasible(
                            poly,
                            region.replace("disk", type(dk)(-x, dk.center)),
                            solver=solver,
                            margin=margin,
                            cache=cache,
                        ),
                        -hi,
                        -dk.radius,
                    )
                    found["smallest_feasible_disk_radius"] = r
                    suggestions.append(
                        f"smallest feasible disk_radius is about {r:.4g} (requested {dk.radius:g})"
                    )
        if not suggestions:
            suggestions.append(
                "no single region piece can be relaxed to feasibility; the pieces "
                f"infeasible on their own are {infeasible or 'none (only their intersection)'}"
            )
    elif objective.hinf_bound is not None or objective.h2_bound is not None:
        suggestions.append(
            "the region is feasible; the hard bounds hinf_bound/h2_bound are too tight: "
            "remove them "
            "to obtain the optimal bounds, then choose feasible values"
        )
    return {
        "infeasible_families": infeasible,
        "families": families,
        "suggestions": suggestions,
        **found,
    }


# ---------------------------------------------------------------------------------------
# observer (dual LMI)
# ---------------------------------------------------------------------------------------
#: Default observer region: faster decay than the thesis controller region (α = 15 > 10) and a
#: 3× larger disk. A common observer gain for the thesis polytope cannot reach ζ = 0.707
#: (largest feasible ≈ 0.57) nor α = 20 (largest ≈ 20.4 with the half-plane alone), hence ζ = 0.5.
OBSERVER_REGION_SPEC = {"alpha": 15.0, "disk_radius": 600.0, "disk_center": 0.0, "min_damping": 0.5}


def default_observer_region() -> Region:
    """Observer region ``Re s < −15, |s| < 600, ζ ≥ 0.5`` (see OBSERVER_REGION_SPEC)."""
    return Region.from_spec(OBSERVER_REGION_SPEC)


@dataclass(frozen=True)
class ObserverResult:
    """Observer gain ``L`` (n × p) with ``A_i − L C_i`` in ``region`` for every vertex.

    Attributes
    ----------
    status : {"certified", "infeasible", "uncertified", "solver_error"}
    L : ndarray (n, p) or None
    poles : tuple of ndarray (n,) complex -- eigenvalues of A_i − L C_i per vertex (rad/s)
    labels : tuple of str ; region : Region ; checks : tuple of Check ; solver : dict
    random_poles : ndarray complex -- eigenvalues at random convex combinations
    """

    status: str
    L: np.ndarray | None
    poles: tuple
    labels: tuple
    region: Region
    checks: tuple
    solver: dict
    random_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    diagnostics: dict = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        return self.status == "certified"

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "L": None if self.L is None else np.asarray(self.L).tolist(),
            "region": self.region.to_spec(),
            "vertices": [
                {
                    "label": lab,
                    "poles": [[float(p.real), float(p.imag)] for p in ps],
                    "in_region": bool(np.all(self.region.contains(ps))),
                }
                for lab, ps in zip(self.labels, self.poles, strict=False)
            ],
            "certification": {
                "checks": [c.to_dict() for c in self.checks],
                "random_points": {
                    "count": int(self.random_poles.size // max(len(self.poles) and self.poles[0].size, 1)),
                    "all_in_region": bool(np.all(self.region.contains(self.random_poles))),
                    "poles": [[float(p.real), float(p.imag)] for p in self.random_poles],
                },
            },
            "solver": dict(self.solver),
            "diagnostics": self.diagnostics,
        }


def synthesize_observer(
    plant,
    *,
    region: Region | dict | None = None,
    solver: str = "CLARABEL",
    scale: bool = True,
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool = True,
) -> ObserverResult:
    """Robust observer gain by the dual LMI: ``A_i − L C_i`` in ``region`` for every vertex.

    Parameters
    ----------
    plant : Polytope or sequence of (A, C)
        For a Polytope, ``C`` is each vertex's measured output ``Cy`` (default ``C1``).
    region : Region or region dict, default :func:`default_observer_region`
    Other parameters as :func:`synthesize_polytope`.

    The eigenvalues of ``A − L C`` are those of ``Aᵀ + Cᵀ K`` with ``K = −Lᵀ``; the
    regions are symmetric about the real axis, so the state-feedback region LMI on the
    dual polytope ``(Aᵢᵀ, Cᵢᵀ)`` with a common ``X`` gives ``L``.
    """
    from .polytope import Vertex

    if isinstance(region, dict):
        region = Region.from_spec(region, source="observer_region")
    region = default_observer_region() if region is None else region
    if isinstance(plant, Polytope):
        pairs = [(v.A, v.measurement) for v in plant.vertices]
        labels = plant.labels
    else:
        pairs = [
            (np.atleast_2d(np.asarray(A, dtype=float)), np.atleast_2d(np.asarray(C, dtype=float)))
            for A, C in plant
        ]
        labels = [f"vertex {i}" for i in range(len(pairs))]
    n = pairs[0][0].shape[0]
    dual = Polytope(
        tuple(
            Vertex(
                A=A.T,
                B1=np.zeros((n, 1)),
                B2=C.T,
                C1=np.zeros((1, n)),
                D11=np.zeros((1, 1)),
                D12=np.zeros((1, C.shape[0])),
                label=lab,
            )
            for (A, C), lab in zip(pairs, labels, strict=False)
        ),
        basis="dual",
    )
    solver = _check_solver(solver)
    eps = MARGIN_FACTOR * SOLVER_TOLERANCES.get(solver, 1e-7) if margin is None else float(margin)
    sp, T, _ = _scaling_for(dual, scale)
    pure = Objective(hinf_weight=0.0, h2_weight=0.0)
    prob = SynthesisProblem.for_design(sp, region, pure, margin=eps)
    raw = prob.solve(region, pure, solver=solver)
    info = {
        "name": solver,
        "status": raw["status"],
        "solve_time_s": raw["solve_time_s"],
        "margin": eps,
    }
    if "X" not in raw:
        status = "infeasible" if raw["status"] in ("infeasible", "infeasible_inaccurate") else "solver_error"
        diag = (
            diagnose_infeasibility(sp, region, pure, solver=solver, margin=eps)
            if (diagnose and status == "infeasible")
            else {}
        )
        return ObserverResult(status, None, (), tuple(labels), region, (), info, diagnostics=diag)
    Kd = np.linalg.solve(raw["X"].T, raw["Y"].T).T @ np.linalg.inv(T)
    L = -Kd.T
    rng = np.random.default_rng(seed)
    count = int(min(max(certify_points, 0), 300))
    W = rng.dirichlet(np.ones(len(pairs)), size=count) if count else np.zeros((0, len(pairs)))
    rand = [
        (
            sum(w * A for w, (A, _) in zip(wt, pairs, strict=False)),
            sum(w * C for w, (_, C) in zip(wt, pairs, strict=False)),
        )
        for wt in W
    ]
    # eig(A - L C) = eig(Aᵀ + Cᵀ Kd)
    poles, _inside, checks, rpoles, _ = certify_gain_poles(
        [(A.T, C.T) for A, C in pairs],
        Kd,
        region,
        random_pairs=[(A.T, C.T) for A, C in rand],
        name="observer_poles",
    )
    direct = [np.linalg.eigvals(A - L @ C) for A, C in pairs]
    poles = tuple(direct)
    Ks = np.linalg.solve(raw["X"].T, raw["Y"].T).T
    cc = prob.certificate(raw["X"], Ks, region)
    checks = list(checks) + [
        Check(
            "lmi_certificate",
            bool(cc["x_min_eig"] > 0 and cc["region_max_eig"] < 0),
            f"dual region LMI at (X, L): X min eigenvalue {cc['x_min_eig']:.3g} (> 0), "
            f"region LMI max eigenvalue {cc['region_max_eig']:.3g} (< 0)",
        )
    ]
    ok = all(c.ok for c in checks)
    return ObserverResult(
        "certified" if ok else "uncertified",
        L,
        poles,
        tuple(labels),
        region,
        tuple(checks),
        info,
        rpoles,
        {} if ok else {"failed_checks": [c.name for c in checks if not c.ok]},
    )
