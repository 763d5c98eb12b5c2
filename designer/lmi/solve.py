"""Solving the LMI problems: solver runs, status handling, fallbacks, solve bases, gain stage.

:func:`run_solver` runs one cvxpy solve and records every warning raised on the way (cvxpy's
"Solution may be inaccurate", numpy RuntimeWarnings, …) as text, so it reaches the result's
``warnings`` instead of Python's warning machinery. :func:`solve_gain` is the one design
routine shared by the state-feedback synthesis and the (dual) observer. A change of state
basis is a congruence of every LMI and a scaling of the disturbance scales both norms, so
neither changes the problem — only how well the solver's absolute tolerances and the
strictness margins ε fit it:

1. the first basis: the polytope's own, or a common diagonal scaling of it when that lowers
   the conditioning figure (:func:`designer.lmi.polytope.row_col_norm_ratio`); for H2
   criteria then the basis in which the closed-loop Gramian of the centre's LQR gain (on the
   decay-shifted plant) is the identity, with the disturbance scaled to a level of 1; from
   :data:`PRESOLVE_MIN_VERTICES` vertices on, the basis in which the solution ``X`` of the
   centre vertex alone (a problem that many times smaller) is the identity;
2. a solver error or an unproved infeasibility is retried in another basis, then with the
   fallback solver;
3. a solution whose numpy LMI certificate fails only in the blocks with constant terms is
   rescaled (``X, Y → t X, t Y``: the same ``K``); one that still fails, whose ``X`` is badly
   conditioned or whose level is far from 1 is re-solved in the basis in which its own ``X``
   is the identity (:data:`RECENTER` times, kept only when better);
4. optionally the gain stage: ``‖K‖`` minimized subject to the first stage's criteria relaxed
   by ``(1 + δ)``, and/or a hard bound on ``‖K‖`` (:func:`_gain_stage`).

One-shot problems are built with constants; problems re-solved with new numbers (the gain
iterations, the diagnostics' bisections) keep cvxpy Parameters. Each solve calls
``progress(text)`` with what was solved, its status, certificate, bounds and elapsed time.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from identification.errors import ConfigError

from .objective import Objective
from .polytope import Polytope, row_col_norm_ratio
from .problem import SynthesisProblem, hinf_optimum_eliminated

__all__ = [
    "SOLVER_TOLERANCES",
    "MARGIN_FACTOR",
    "solver_options",
    "check_solver",
    "run_solver",
    "solve_basis",
    "solve_gain",
    "GainSolution",
    "GAIN_ITERATIONS",
]

#: Feasibility tolerance each solver is run with (also passed as its options).
SOLVER_TOLERANCES = {"CLARABEL": 1e-8, "SCS": 1e-6, "CVXOPT": 1e-8}
#: Strictness margin ε = MARGIN_FACTOR · tolerance (so that a solution that violates an LMI by
#: the solver's tolerance still satisfies the strict inequality).
MARGIN_FACTOR = 3.0
#: Re-solves in the basis of the previous solution's X (step 3 above).
RECENTER = 2
#: When only the H∞/H2 blocks of a certificate fail (they have constant terms), these scalings
#: of (X, Y) — the same K — are tried before re-solving.
CERTIFICATE_SCALES = (1 + 1e-6, 1 + 1e-5, 1 + 1e-4, 1 + 1e-3)
#: The centre vertex is solved first (for the solve basis) from this many vertices on; below,
#: it would cost a large part of the full problem.
PRESOLVE_MIN_VERTICES = 4
#: Convex-concave iterations of the gain stage, and their relative stopping decrease.
GAIN_ITERATIONS = 8
GAIN_RTOL = 1e-3
#: Eigenvalues of X below this fraction of the largest are floored when re-centering.
RECENTER_FLOOR = 1e-8
#: An accepted solution whose X (solve basis) has a larger condition number is re-solved in
#: its own basis: the absolute margins ε then act uniformly (tight bounds).
RECENTER_COND = 1e4
#: Solves whose proved level (H∞, else H2) times the disturbance scale lies outside this range
#: are re-solved with the disturbance scaled to a level of 1.
LEVEL_RANGE = (0.1, 10.0)


def solver_options(solver: str) -> dict:
    tol = SOLVER_TOLERANCES.get(solver)
    if solver == "CLARABEL":
        return {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "max_iter": 500}
    if solver == "SCS":
        return {"eps_abs": tol, "eps_rel": tol, "max_iters": 50_000}
    if solver == "CVXOPT":
        return {"abstol": tol, "reltol": tol, "feastol": tol}
    return {}


def check_solver(solver: str) -> str:
    import cvxpy as cp

    name = str(solver).upper()
    installed = cp.installed_solvers()
    if name not in installed:
        raise ConfigError(f"solver: expected one of the installed cvxpy solvers {installed}, got {solver!r}")
    return name


def default_margin(solver: str) -> float:
    return MARGIN_FACTOR * SOLVER_TOLERANCES.get(solver, 1e-7)


def run_solver(problem, solver: str, opts: dict | None = None, *, warm_start: bool = False) -> dict:
    """Solve a cvxpy problem; never raise for solver failures, never drop a warning.

    Returns ``status`` (cvxpy's, or ``"solver_error"``), ``error`` (first line of the solver
    error or None), ``solution`` (a solution is present: status in ``SOLUTION_PRESENT``),
    ``solve_time_s`` (solver), ``wall_time_s``, ``compile_time_s`` (cvxpy canonicalization) and
    ``warnings`` (list of str: every warning raised during the solve).
    """
    import cvxpy as cp

    opts = {**solver_options(solver), **(opts or {})}
    if warm_start:
        opts.setdefault("warm_start", True)
    error = None
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            error = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # numerical failures
            error = f"{exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    wall = time.perf_counter() - t0
    stats = problem.solver_stats if error is None else None
    solve_time = getattr(stats, "solve_time", None) if stats is not None else None
    if solve_time is None:
        solve_time = wall
    status = problem.status if error is None else "solver_error"
    comp = getattr(problem, "compilation_time", None) if error is None else None
    msgs = []
    for w in caught:
        text = f"{solver} via cvxpy: {w.category.__name__}: {str(w.message).splitlines()[0]}"
        if text not in msgs:
            msgs.append(text)
    return {
        "status": status,
        "error": error,
        "solution": bool(error is None and status in cp.settings.SOLUTION_PRESENT),
        "solve_time_s": float(solve_time),
        "wall_time_s": float(wall),
        "compile_time_s": float(comp if comp is not None else max(wall - solve_time, 0.0)),
        "warnings": msgs,
    }


# ---------------------------------------------------------------------------------------
# solve bases
# ---------------------------------------------------------------------------------------
def solve_basis(polytope, scale) -> tuple[np.ndarray, dict]:
    """Initial solve basis ``T`` (``x_polytope = T x_solve``) and its description.

    ``scale``: ``"auto"`` applies the common diagonal balancing
    (:meth:`Polytope.balancing_scaling`) only when it lowers the conditioning figure,
    ``True`` always, ``False`` never."""
    n = polytope.n
    before = row_col_norm_ratio(polytope.vertices)
    t = polytope.balancing_scaling()
    after = row_col_norm_ratio(polytope.transformed(np.diag(t)).vertices) if scale is not False else before
    if scale == "auto":
        apply = after < before
    elif scale in (True, False):
        apply = bool(scale)
    else:
        raise ConfigError(f"scale: expected 'auto', True or False, got {scale!r}")
    info = {
        "applied": bool(apply),
        "rule": {"auto": "applied only when it lowers the row/column norm ratio",
                 True: "always applied", False: "never applied"}[scale],
        "method": "common diagonal balancing (scipy matrix_balance of the bordered "
        "sum of |A_i|, |B_i|, |C_i|); x = diag(state_scaling) x_scaled; "
        "K = K_scaled diag(state_scaling)^-1",
        "state_scaling": (t if apply else np.ones(n)).tolist(),
        "row_col_norm_ratio_before": before,
        "row_col_norm_ratio_after": after if apply else before,
        "row_col_norm_ratio_if_scaled": after,
    }
    return (np.diag(t) if apply else np.eye(n)), info


def _sqrt_psd(X, scale: float = 1.0):
    """``S`` with ``S Sᵀ = scale · X`` (eigenvalues floored at RECENTER_FLOOR of the largest):
    in the basis ``x = S x̃`` the matrix ``scale · X`` becomes (about) the identity."""
    X = 0.5 * (X + X.T) * scale
    lam, U = np.linalg.eigh(X)
    top = max(float(np.max(np.abs(lam))), 1e-300)
    lam = np.maximum(lam, RECENTER_FLOOR * top)
    return U * np.sqrt(lam)[None, :]


# ---------------------------------------------------------------------------------------
# the design routine
# ---------------------------------------------------------------------------------------
@dataclass
class GainSolution:
    """What :func:`solve_gain` found (mutable working record; results are frozen elsewhere).

    ``K``/``X`` in the polytope's basis; ``cc`` the numpy LMI certificate (solve basis);
    ``status`` cvxpy's status of the accepted solve (or "solver_error"/"infeasible…")."""

    status: str
    K: np.ndarray | None = None
    X: np.ndarray | None = None
    cc: dict | None = None
    raw: dict | None = None
    solver: dict = field(default_factory=dict)
    stages: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    scaling: dict = field(default_factory=dict)
    gain: dict | None = None
    optimum: dict = field(default_factory=dict)
    T: np.ndarray | None = None
    margin: float = 0.0
    solver_name: str = "CLARABEL"
    problem: SynthesisProblem | None = None

    @property
    def has_solution(self) -> bool:
        return self.K is not None


def _rank(att) -> int:
    if att is None or "X" not in att:
        return 0
    if not att["cc"]["ok"]:
        return 1
    return 3 if att["status"] == "optimal" else 2


def _level(v):
    return None if v is None else float(v)


def _wscaled(poly, c: float):
    """The polytope with the disturbance scaled: ``w = c w̃`` enters as ``c B1``, ``c D11``.

    Both norms from ``w`` scale by ``c`` (``γ̃ = c γ``, ``ν̃ = c ν``), the LMIs' ``X`` by
    ``c²``; choosing ``c ≈ 1/γ`` puts the levels near 1, where the solver's absolute
    tolerances and the margins ε are relative ones."""
    if c == 1.0:
        return poly
    from dataclasses import replace

    return replace(poly, vertices=tuple(replace(v, B1=c * v.B1, D11=c * v.D11) for v in poly.vertices))


def _scaled_objective(obj: Objective, c: float) -> Objective:
    """The objective in the units of :func:`_wscaled` (same minimizer)."""
    if c == 1.0:
        return obj
    from dataclasses import replace

    return replace(obj,
                   hinf_weight=obj.hinf_weight * (c if obj.form == "linear" else 1.0),
                   hinf_bound=None if obj.hinf_bound is None else obj.hinf_bound * c,
                   h2_bound=None if obj.h2_bound is None else obj.h2_bound * c)


def _unscaled_cc(cc: dict, c: float) -> dict:
    out = dict(cc)
    for k in ("hinf", "h2"):
        if out.get(k) is not None:
            out[k] = out[k] / c
    return out


def _level(att, objective: Objective):
    """The proved level (H∞ if present, else H2) of an attempt, true units."""
    cc = att.get("cc")
    if cc is None:
        return None
    v = cc["hinf"] if objective.uses_hinf else cc["h2"]
    return v if (v is not None and math.isfinite(v) and v > 0) else None


def solve_gain(
    polytope,
    region,
    objective: Objective,
    *,
    solver: str = "CLARABEL",
    fallback: str | None = "SCS",
    margin: float | None = None,
    scale="auto",
    progress=None,
    label: str = "LMI",
    recenter: int = RECENTER,
    presolve: bool = True,
    solver_options: dict | None = None,
) -> GainSolution:
    """Solve the LMI problem of ``objective`` on ``polytope`` and ``region``; see module doc.

    ``solver_options`` are passed to every solve (over the defaults of :func:`solver_options`)."""
    import cvxpy as cp

    solver = check_solver(solver)
    eps = default_margin(solver) if margin is None else float(margin)
    T0, scaling = solve_basis(polytope, scale)
    out = GainSolution(status="solver_error", scaling=scaling, margin=eps, solver_name=solver)
    perf = objective.performance

    def attempt(T, slv, eps_, basis_name, *, c=1.0, gain=None, X0=None, mu_max=None, mu_ref=1.0, t0=None,
                prob=None, stage=label, obj=objective, poly=polytope, reuse=False):
        obj_s = _scaled_objective(obj, c)
        t_build = time.perf_counter()
        if prob is None:
            sp = _wscaled(poly.transformed(T), c)
            # one-shot problems are built with constants (faster to canonicalize); those that
            # are re-solved with new numbers (the gain iterations) keep cvxpy Parameters
            frozen = None if reuse else {"X0": None if X0 is None else X0 * c * c, "mu_max": mu_max,
                                         "mu_ref": mu_ref, "t0": t0}
            prob = SynthesisProblem.for_design(sp, region, obj_s, margin=eps_, gain=gain, gain_basis=T,
                                               frozen=frozen)
        build = time.perf_counter() - t_build
        raw = prob.solve(region, obj_s, solver=slv, X0=None if X0 is None else X0 * c * c, mu_max=mu_max,
                         mu_ref=mu_ref, t0=t0, **(solver_options or {}))
        raw["build_time_s"] = build
        att = {"status": raw["status"], "raw": raw, "T": T, "prob": prob, "solver": slv, "basis": basis_name,
               "margin": eps_, "c": c}
        if raw["solution"]:
            Xs, Ys = raw["X"], raw["Y"]
            try:
                Ks = np.linalg.solve(Xs.T, Ys.T).T
            except np.linalg.LinAlgError:
                Ks = None
            if Ks is not None and np.all(np.isfinite(Ks)):
                cc = prob.certificate(Xs, Ks, region)
                if not cc["ok"] and cc["x_min_eig"] > 0 and cc["region_max_eig"] < 0:
                    # only the blocks with constant terms (B1, I) fail: they gain from a slightly
                    # larger X (with Y = K X: the same K; the region LMIs are homogeneous)
                    for t in CERTIFICATE_SCALES:
                        cct = prob.certificate(t * Xs, Ks, region)
                        if cct["ok"]:
                            Xs, cc = t * Xs, cct
                            cc["describe"] += f" (X scaled by {t:.6g} for the certificate)"
                            break
                att["Xs"], att["Ks"] = Xs, Ks
                att["X"] = T @ Xs @ T.T / (c * c)
                att["K"] = np.linalg.solve(T.T, Ks.T).T
                att["cc"] = _unscaled_cc(cc, c)
        wall = raw["wall_time_s"] + build
        out.stages.append({"stage": stage, "solver": slv, "basis": basis_name, "disturbance_scale": c,
                           "status": raw["status"], "time_s": wall,
                           "lmi_certificate": None if "cc" not in att else bool(att["cc"]["ok"])})
        for w in raw["warnings"]:
            msg = f"{stage} ({basis_name} basis): {w}"
            if msg not in out.warnings:
                out.warnings.append(msg)
        if progress is not None:
            cert = ""
            if "cc" in att:
                cc = att["cc"]
                cert = ", LMI certificate " + ("holds" if cc["ok"] else
                                               f"fails (X min eig {cc['x_min_eig']:.2g}, region max eig "
                                               f"{cc['region_max_eig']:.2g}, Lyapunov max eig "
                                               f"{cc['lyap_max_eig']:.2g})")
                for k, nm in (("hinf", "H-inf"), ("h2", "H2")):
                    if att["cc"].get(k) is not None:
                        cert += f", {nm} bound {att['cc'][k]:.6g}"
            progress(f"{stage}: {slv} {raw['status']} in {wall:.2f} s ({basis_name} basis{cert})")
        return att

    def next_scale(att, c):
        lev = _level(att, objective) if perf else None
        return c if lev is None else 1.0 / lev

    def refine(att) -> bool:
        if "X" not in att:
            return True
        if not gain_mode and (_rank(att) < 2 or np.linalg.cond(att["Xs"]) > RECENTER_COND):
            return True  # (an inaccurate status whose certificate holds is not a reason)
        # (with a gain stage the first stage only gives the optimal level: an H∞ optimum
        # reached as ‖K‖ → ∞ has a nearly singular X in any basis, only the scale matters)
        lev = _level(att, objective) if perf else None
        return lev is not None and not (LEVEL_RANGE[0] <= lev * att["c"] <= LEVEL_RANGE[1])

    name0 = "scaled" if scaling["applied"] else "given"
    T1, name1, c1 = T0, name0, 1.0
    gain_mode = objective.gain_stage
    if presolve and objective.uses_h2 and not gain_mode:
        # an H2 criterion has an attained optimum near the LQR's (an H∞-only optimum may be
        # reached only as ‖K‖ → ∞, far from any Riccati guess): the centre's LQR closed-loop
        # Gramian gives a first basis and disturbance scale, for free
        guess = _riccati_guess(polytope.transformed(T0), objective, region)
        if guess is not None:
            c1 = 1.0 if guess[1] is None else 1.0 / guess[1]
            T1, name1 = T0 @ _sqrt_psd(guess[0], c1 * c1), "Riccati-normalized"
    if presolve and len(polytope) >= PRESOLVE_MIN_VERTICES and not gain_mode:
        # the centre vertex alone (a problem len(polytope) times smaller) gives the solve basis
        # in which the polytope's X is close to the identity, and the disturbance scale (not
        # for H∞-only designs: their optimum may leave X nearly singular, the gain stage
        # chooses its own basis)
        centre = Polytope((polytope.centre(),), basis=polytope.basis, dt=polytope.dt, layout=polytope.layout)
        att_c = attempt(T1, solver, eps, name1, c=c1, poly=centre,
                        stage=f"{label} (centre vertex, for the solve basis)")
        if "Xs" in att_c and _rank(att_c) >= 2:
            cn = next_scale(att_c, c1)
            T1, name1, c1 = T1 @ _sqrt_psd(att_c["Xs"], (cn / c1) ** 2), "centre-normalized", cn
    first = attempt(T1, solver, eps, name1, c=c1)
    if first["raw"]["error"] or first["status"] == "infeasible_inaccurate":
        # no answer or no proof: try another basis with the same solver, then the fallback solver
        other = scaling["applied"] or name1 != name0
        alt = np.eye(polytope.n) if other else np.diag(polytope.balancing_scaling())
        second = attempt(alt, solver, eps, "given" if other else "scaled", c=c1)
        if _rank(second) > _rank(first) or second["status"] == "infeasible":
            first = second
    if first["raw"]["error"]:
        out.solver["error"] = first["raw"]["error"]
        fb = None if fallback is None else str(fallback).upper()
        if fb and fb != solver and fb in cp.installed_solvers():
            eps_fb = default_margin(fb) if margin is None else eps
            first2 = attempt(T1, fb, eps_fb, name1, c=c1)
            out.warnings.append(f"{label}: solver {solver} failed ({first['raw']['error']}); "
                                f"retried with {fb}, "
                                f"which returned {first2['status']!r}")
            first2["fallback_from"] = solver
            first = first2
    best = first
    for k in range(recenter):
        if "X" not in best or not refine(best):
            break
        cn = next_scale(best, best["c"])
        Tn = best["T"] @ _sqrt_psd(best["Xs"], (cn / best["c"]) ** 2)
        # the re-centred basis is solved with the primary solver again (its basis came from the
        # fallback's solution when the primary failed)
        att = attempt(Tn, solver, eps, f"re-centred {k + 1}", c=cn)
        if att["raw"]["error"] and best["solver"] != solver:
            att = attempt(Tn, best["solver"], best["margin"], f"re-centred {k + 1}", c=cn)
        improved = _better_level(att, best, objective) if gain_mode else _better(att, best, objective)
        if improved:
            best = att
        if not improved or not refine(best):
            break
    _accept(out, best)
    if ("X" in best and gain_mode and objective.uses_hinf and not objective.uses_h2 and len(polytope) == 1
            and polytope.dt == 0 and not region.lmi(0.0).pieces):
        # the H∞ optimum of this (X, Y) problem may be reached only as ‖K‖ → ∞, where the
        # solver stops early; the problem with Y eliminated has a bounded optimum
        t0 = time.perf_counter()
        c = next_scale(best, best["c"])
        el = hinf_optimum_eliminated(_wscaled(polytope.transformed(best["T"]), c), form=objective.form,
                                     solver=best["solver"], margin=best["margin"])
        if el["hinf"] is not None:
            el["hinf"] = el["hinf"] / c
        out.stages.append({"stage": f"{label} (H-inf optimum, Y eliminated)", "solver": best["solver"],
                           "basis": best["basis"], "disturbance_scale": c, "status": el["status"],
                           "time_s": el["wall_time_s"], "lmi_certificate": None})
        out.warnings.extend(f"{label} (H-inf optimum, Y eliminated): {w}" for w in el["warnings"])
        if progress is not None:
            progress(f"{label} (H-inf optimum, Y eliminated): {best['solver']} {el['status']} in "
                     f"{time.perf_counter() - t0:.2f} s")
        g_std = _stage_values(best, objective)[0]
        if el["status"] == "optimal" and el["hinf"] is not None and g_std is not None and (
                g_std * (1 - 1e-3) <= el["hinf"] <= g_std * (1 + 1e-9)):
            best["g_eliminated"] = el["hinf"]
    if "X" in best and (best["cc"]["ok"] or gain_mode):
        if gain_mode or objective.gain_bound is not None:
            _gain_stage(out, best, polytope, region, objective, attempt, label)
    return out


def _riccati_guess(poly, objective: Objective, region=None):
    """``(X, level)``: a guess of the LMIs' ``X`` from the centre vertex — the closed-loop
    Gramian of the LQR gain (z2 weights, else z∞; slightly regularized; on ``A + α I`` or
    ``A / ρ`` when the region bounds the decay rate, so that the guess decays as asked) — or
    None. One Riccati equation and one Lyapunov equation (scipy), used only to choose the
    first solve basis."""
    from dataclasses import replace as _replace

    import scipy.linalg as sla

    v = poly.centre()
    hp = None if region is None else region.piece("half_plane")
    if hp is not None and hp.alpha > 0:
        v = _replace(v, A=(v.A + hp.alpha * np.eye(v.n) if poly.dt == 0
                           else v.A * math.exp(hp.alpha * poly.dt)))
    if v.C2 is not None and objective.uses_h2:
        C, D = v.C2, v.D22
    else:
        C, D = v.C1, v.D12
    n, m = v.n, v.B2.shape[1]
    R = D.T @ D
    R = R + (1e-6 * max(float(np.trace(R)) / m, 0.0) + 1e-12) * np.eye(m)
    Q = C.T @ C
    Q = Q + (1e-6 * max(float(np.trace(Q)) / n, 0.0) + 1e-12) * np.eye(n)
    S = C.T @ D
    W = v.B1 @ v.B1.T
    W = W + (1e-6 * max(float(np.trace(W)) / n, 0.0) + 1e-300) * np.eye(n)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a failed guess is no guess (nothing to report)
            if poly.dt == 0:
                P = sla.solve_continuous_are(v.A, v.B2, Q, R, s=S)
                K = -np.linalg.solve(R, v.B2.T @ P + S.T)
                Acl = v.A + v.B2 @ K
                if np.max(np.linalg.eigvals(Acl).real) >= 0:
                    return None
                X = sla.solve_continuous_lyapunov(Acl, -W)
            else:
                P = sla.solve_discrete_are(v.A, v.B2, Q, R, s=S)
                K = -np.linalg.solve(R + v.B2.T @ P @ v.B2, v.B2.T @ P @ v.A + S.T)
                Acl = v.A + v.B2 @ K
                if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1:
                    return None
                X = sla.solve_discrete_lyapunov(Acl, W)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError, Warning):
        return None
    X = 0.5 * (X + X.T)
    if not (np.all(np.isfinite(X)) and np.min(np.linalg.eigvalsh(X)) > 0):
        return None
    if objective.uses_hinf:  # the level the disturbance scale normalizes (as _level)
        from designer.analysis.norms import hinf_norm, hinf_norm_discrete

        w = poly.centre()
        f = hinf_norm if poly.dt == 0 else hinf_norm_discrete
        level = f(w.A + w.B2 @ K, w.B1, w.C1 + w.D12 @ K, w.D11)
    else:
        Ccl = C + D @ K
        level = float(np.sqrt(max(np.trace(Ccl @ X @ Ccl.T), 0.0)))
    return X, (level if level > 0 and math.isfinite(level) else None)


def _criterion(att, objective: Objective) -> float:
    """The criterion proved by an attempt's certificate (smaller is better)."""
    cc = att["cc"]
    sq = objective.form == "squared"
    val = 0.0
    if cc["hinf"] is not None:
        val += objective.hinf_weight * (cc["hinf"] ** 2 if sq else cc["hinf"])
    if cc["h2"] is not None:
        val += objective.h2_weight * cc["h2"] ** 2
    return val


def _better(att, best, objective: Objective) -> bool:
    """Is ``att`` preferable to ``best``: a better rank (certified, optimal), or the same rank
    and a smaller proved criterion (a larger certificate slack for uncertified ones)?"""
    ra, rb = _rank(att), _rank(best)
    if ra != rb:
        return ra > rb
    if ra == 0:
        return False
    if ra == 1:
        return _certificate_slack(att) > _certificate_slack(best)
    ca, cb = _criterion(att, objective), _criterion(best, objective)
    return ca < cb * (1 - 1e-9) if cb > 0 else False


def _better_level(att, best, objective: Objective) -> bool:
    """First stage of a gain-stage design: the smaller optimal level wins (any solution)."""
    if "X" not in att:
        return False
    if "X" not in best:
        return True
    ga, gb = _stage_values(att, objective)[0], _stage_values(best, objective)[0]
    return ga is not None and (gb is None or ga < gb)


def _certificate_slack(att) -> float:
    cc = att["cc"]
    lyap = -cc["lyap_max_eig"] if math.isfinite(cc["lyap_max_eig"]) else np.inf
    return min(cc["x_min_eig"], -cc["region_max_eig"], lyap)


def _accept(out: GainSolution, att):
    raw = att["raw"]
    out.status = att["status"]
    out.raw = raw
    out.T = att["T"]
    out.margin = att["margin"]
    out.solver_name = att["solver"]
    out.problem = att["prob"]
    out.solver.update({
        "name": att["solver"],
        "status": att["status"],
        "solve_time_s": sum(s["time_s"] for s in out.stages),
        "compile_time_s": raw["compile_time_s"] + raw.get("build_time_s", 0.0),
        "margin": att["margin"],
        "tolerance": SOLVER_TOLERANCES.get(att["solver"]),
        "basis": att["basis"],
        "solves": len(out.stages),
    })
    if "fallback_from" in att:
        out.solver["fallback_from"] = att["fallback_from"]
    if "X" in att:
        out.K, out.X, out.cc = att["K"], att["X"], att["cc"]
        c = att.get("c", 1.0)
        out.solver["hinf_value"] = (None if raw["gam"] is None
                                    else (math.sqrt(max(raw["gam"], 0.0)) if att["prob"].form == "squared"
                                          else raw["gam"]) / c)
        out.solver["h2_value"] = None if raw["trQ"] is None else math.sqrt(max(raw["trQ"], 0.0)) / c
        out.solver["disturbance_scale"] = c
    else:
        out.K = out.X = out.cc = None


def _stage_values(att, objective: Objective) -> tuple:
    """(γ*, ν*) of a first-stage solve: the certificate's bounds when it holds, else the
    solver's values (an H∞ optimum reached only as ‖K‖ → ∞ leaves X nearly singular, so the
    certificate of the optimal point itself may fail; the gain stage then certifies)."""
    cc, raw, c = att.get("cc"), att["raw"], att.get("c", 1.0)
    if cc is not None and cc["ok"]:
        return cc["hinf"], cc["h2"]
    sq = att["prob"].form == "squared"
    g = None if raw.get("gam") is None else (math.sqrt(max(raw["gam"], 0.0)) if sq else raw["gam"]) / c
    h = None if raw.get("trQ") is None else math.sqrt(max(raw["trQ"], 0.0)) / c
    return g, h


def _gain_stage(out: GainSolution, base, polytope, region, objective: Objective, attempt, label):
    """Minimize ‖K‖ with the criteria of the first stage relaxed by (1 + δ), and/or enforce
    ``objective.gain_bound``.

    1. A feasibility solve with ``γ <= (1 + δ) γ*`` (and ``ν <= (1 + δ) ν*`` when H2 is
       optimized; the user's hard bounds stay hard) gives an interior, well-conditioned
       point ``X_f``; the next solves are done in the basis in which ``X_f`` is the identity.
    2. Convex-concave iterations minimize ``μ >= ‖K‖²`` with the gain LMI linearized at the
       previous ``X`` (each iterate is feasible for the next, so ``‖K‖`` decreases).
    3. With a hard ``gain_bound`` (and no minimization asked), once ``‖K‖`` is below it the
       criterion is re-optimized subject to the linearized bound.
    """
    from dataclasses import replace as _replace

    delta = objective.suboptimality
    g_star, h_star = _stage_values(base, objective)
    if base.get("g_eliminated") is not None:
        g_star = base["g_eliminated"]
    base_ok = bool(base["cc"]["ok"])
    norm0 = float(np.linalg.norm(base["K"], 2))
    bound = objective.gain_bound
    info = {"norm_before": norm0, "norm": norm0, "iterations": 0, "bound": bound,
            "minimized": bool(objective.gain_stage), "suboptimality": delta,
            "hinf_optimal": g_star, "h2_optimal": h_star, "first_stage_certified": base_ok}
    out.optimum = {"hinf": g_star, "h2": h_star}
    minimize = objective.gain_stage or (bound is not None and norm0 > bound)
    if not minimize:
        out.gain = info
        return
    hl, h2l = objective.hinf_bound, objective.h2_bound
    if objective.gain_stage:
        # the optimized criteria are relaxed by (1 + δ); hard bounds stay hard
        if objective.hinf_weight > 0 and g_star is not None:
            hl = (1.0 + delta) * g_star if hl is None else min((1.0 + delta) * g_star, hl * (1 - 1e-6))
        if objective.h2_weight > 0 and h_star is not None:
            h2l = (1.0 + delta) * h_star if h2l is None else min((1.0 + delta) * h_star, h2l * (1 - 1e-6))
    info["hinf_level"], info["h2_level"] = hl, h2l

    def within(att):
        return ("X" in att and att["cc"]["ok"] and (hl is None or att["cc"]["hinf"] <= hl * (1 + 1e-6))
                and (h2l is None or att["cc"]["h2"] <= h2l * (1 + 1e-6)))

    lev = hl if hl is not None else h2l
    c = base.get("c", 1.0) if not lev else 1.0 / lev
    T = base["T"] * (c / base.get("c", 1.0))  # X scales with c²: keep X about the identity
    best = base if (base_ok and within(base)) else None
    best_norm = norm0 if best is not None else np.inf
    start = best
    obj_f = Objective(hinf_weight=0.0, h2_weight=0.0, form=objective.form, hinf_bound=hl, h2_bound=h2l,
                      minimize_gain=False)
    t0 = None
    if objective.performance:
        # the most interior point of the relaxed set (X ⪰ t I with t maximal), then the solves
        # in the basis where it is the identity
        att = attempt(T, base["solver"], base["margin"], base["basis"], obj=obj_f, c=c, gain="center",
                      stage=f"{label} gain stage (interior point)")
        if within(att):
            t0 = 0.5 * att["raw"]["t"]
            start = att
            T = T @ _sqrt_psd(att["Xs"])  # same disturbance scale c: X_f becomes the identity
            nrm = float(np.linalg.norm(att["K"], 2))
            if nrm < best_norm:
                best, best_norm = att, nrm
    elif best is not None:
        lam = np.linalg.eigvalsh(best["X"] * c * c)
        t0 = 0.5 * float(lam.min())
    if t0 is not None and t0 > 0:
        # convex surrogate: K Xp Kᵀ ⪯ μ I with Xp ⪰ t0 I, a starting point of moderate gain
        ref = best_norm if math.isfinite(best_norm) else 1.0
        att = attempt(T, base["solver"], base["margin"], "gain", obj=obj_f, c=c, gain="surrogate", t0=t0,
                      mu_ref=(ref ** 2) * t0, stage=f"{label} gain stage (surrogate)")
        if within(att):
            start = att
            nrm = float(np.linalg.norm(att["K"], 2))
            if nrm < best_norm:
                best, best_norm = att, nrm
    if start is None:
        info["failed"] = "no certified point with the relaxed bounds was found"
        out.gain = info
        return
    obj_min = _replace(objective, hinf_bound=hl, h2_bound=h2l, gain_bound=None, minimize_gain=False)
    prob, X0 = None, start["X"]
    cur_norm = float(np.linalg.norm(start["K"], 2))
    it = 0
    for it in range(GAIN_ITERATIONS):
        att = attempt(T, base["solver"], base["margin"], "gain", gain="minimize", X0=X0, prob=prob,
                      mu_ref=cur_norm ** 2, stage=f"{label} gain stage {it + 1}", obj=obj_min, c=c,
                      reuse=True)
        prob = att["prob"]
        if not within(att):
            break
        nrm = float(np.linalg.norm(att["K"], 2))
        if not nrm < best_norm:
            break
        improvement = (best_norm - nrm) / best_norm if math.isfinite(best_norm) else 1.0
        best, best_norm, X0, cur_norm = att, nrm, att["X"], nrm
        if improvement < GAIN_RTOL or (bound is not None and not objective.gain_stage and nrm <= bound):
            break
    info["iterations"] = it + 1
    if bound is not None and not objective.gain_stage and best_norm <= bound and objective.performance:
        # re-optimize the criterion under the (linearized) bound, from the feasible point found
        prob_b = None
        for k in range(3):
            att = attempt(T, base["solver"], base["margin"], "gain", gain="bound", X0=X0,
                          mu_max=bound * bound, mu_ref=bound * bound, prob=prob_b,
                          stage=f"{label} gain bound {k + 1}", c=c, reuse=True)
            prob_b = att["prob"]
            if "X" not in att or not att["cc"]["ok"]:
                break
            nrm = float(np.linalg.norm(att["K"], 2))
            if nrm > bound * (1 + 1e-9):
                break
            best, best_norm, X0 = att, nrm, att["X"]
            info["iterations"] += 1
    if best is not base and best is not None:
        _accept(out, best)
    info["norm"] = best_norm
    info["hinf"] = out.cc["hinf"] if out.cc else None
    info["h2"] = out.cc["h2"] if out.cc else None
    if g_star is not None and info["hinf"] is not None:
        info["hinf_given_up"] = info["hinf"] - g_star
        info["hinf_given_up_relative"] = info["hinf"] / g_star - 1.0 if g_star > 0 else None
    out.gain = info
