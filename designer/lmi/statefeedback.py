"""Polytopic mixed H2/H∞ state feedback with an LMI pole region, certified (``msfsyn`` + ``lmireg``).

:func:`synthesize_polytope` solves the LMIs of :mod:`designer.lmi.problem` (continuous or
discrete, after ``polytope.dt``) through :func:`designer.lmi.solve.solve_gain` and certifies
the gain independently (:mod:`designer.lmi.certify`), whatever the solver status said;
:func:`synthesize` does the same from a PLANT.json dictionary.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from identification.errors import ConfigError, DesignerWarning

from .certify import Check, certify_state_feedback
from .diagnostics import Feasibility, bound_below_optimum, diagnose_infeasibility
from .objective import Objective
from .plant_file import validate_plant_spec
from .polytope import Polytope, basis_mismatch
from .regions import Region
from .results import SynthesisResult, VertexReport
from .solve import solve_gain

__all__ = ["synthesize_polytope", "synthesize"]


def _basis_dict(polytope) -> dict:
    out = {"tag": polytope.basis, **polytope.basis_info}
    if polytope.transform is not None:
        out["T"] = np.asarray(polytope.transform).tolist()
    if polytope.layout:
        out["layout"] = [list(b) for b in polytope.layout]
    return out


def synthesize_polytope(
    polytope: Polytope,
    *,
    region: Region | None = None,
    objective: Objective | None = None,
    solver: str = "CLARABEL",
    scale="auto",
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool | str = True,
    fallback: str | None = "SCS",
    warnings_list=None,
    progress=None,
    key_prefix: str = "region",
    objective_prefix: str = "objective",
    solver_options: dict | None = None,
) -> SynthesisResult:
    """Mixed H2/H∞ state feedback with pole region on a :class:`Polytope`.

    Parameters
    ----------
    polytope : Polytope
        Continuous (``dt = 0``) or discrete vertices in one basis.
    region : Region, default stability only
        Exact s-plane specification; discrete designs impose its inner z-plane image
        (:meth:`Region.lmi`) and are certified against the specification itself.
    objective : Objective, default ``a = 1`` and ``b = 1`` (``b = 0`` without z2)
    solver : str
        cvxpy solver name (``"CLARABEL"``, ``"SCS"``, ``"CVXOPT"`` if installed).
    scale : {"auto", True, False}
        Common diagonal balancing before the first solve (undone on K); ``"auto"`` applies
        it only when it lowers the conditioning figure.
    margin : float, optional
        Strictness ε; default ``MARGIN_FACTOR · SOLVER_TOLERANCES[solver]``.
    certify_points : int
        Random convex combinations checked (≤ 300).
    diagnose : bool or "proved"
        On infeasibility, locate the infeasible constraint family and suggest relaxations
        (each re-solved and feasible), naming keys under ``key_prefix`` / ``objective_prefix``.
        ``"proved"``: only when the solver proved the request infeasible; an unproved one
        (``infeasible_inaccurate``: the problem may be feasible but badly conditioned) is
        reported with ``diagnostics.unproved = True`` and no re-solves (each may cost as much as
        the synthesis; the caller has another formulation to try).
    fallback : str or None
        Solver retried (with its own tolerance and margin) when ``solver`` raises an error.
    progress : callable(str) or None
        Called after each solve (and the certification) with what was done and its time.
    key_prefix, objective_prefix : str
        Config key prefixes the diagnostics' suggestions name (``"lmi.region"``).
    solver_options : dict, optional
        Extra options for every solve (e.g. ``{"max_iter": 1000}``).
    """
    region = Region() if region is None else region
    objective = Objective(h2_weight=1.0 if polytope.has_h2 else 0.0) if objective is None else objective
    if objective.uses_h2 and not polytope.has_h2:
        raise ConfigError("objective.h2_weight: an H2 objective needs vertices with C2 (z2 output)")
    warns = list(warnings_list or [])
    lmi_region = region.lmi(polytope.dt)
    sol = solve_gain(polytope, region, objective, solver=solver, fallback=fallback, margin=margin,
                     scale=scale, progress=progress, label="LMI state feedback",
                     solver_options=solver_options)
    warns.extend(sol.warnings)
    if sol.K is None or not sol.cc["ok"]:
        # no certified solution: is the request itself (region and hard bounds) infeasible?
        st = _proved_infeasible(polytope, region, objective, sol, progress)
        proved = bool(st)
        if st:
            warns.append(f"no certified solution of the criterion; {st}")
            sol.K = sol.X = sol.cc = None
            sol.status = "infeasible"
    common = dict(region=region, dt=polytope.dt, stages=tuple(sol.stages), labels=tuple(polytope.labels),
                  lmi_region=lmi_region.to_dict(), objective=objective, scaling=sol.scaling,
                  basis=_basis_dict(polytope))
    if sol.K is None:
        status = "infeasible" if sol.status in ("infeasible", "infeasible_inaccurate") else "solver_error"
        diag = {}
        if sol.status == "infeasible_inaccurate":
            warns.append("solver status 'infeasible_inaccurate': infeasibility was not proved to full "
                         "accuracy; the problem may be feasible but badly conditioned")
        if status == "infeasible" and diagnose == "proved" and not proved:
            diag = {"unproved": True, "suggestions": [
                "the solver did not prove the request infeasible (status "
                f"{sol.status!r}): the failure may be numerical; diagnostics skipped"]}
        elif status == "infeasible" and diagnose:
            base = polytope.transformed(np.diag(sol.scaling["state_scaling"]))
            diag = diagnose_infeasibility(base, region, objective, solver=sol.solver_name, margin=sol.margin,
                                          key_prefix=key_prefix, objective_prefix=objective_prefix,
                                          progress=progress)
            if polytope.basis == "user" and basis_mismatch(polytope.vertices):
                diag["basis_mismatch"] = basis_mismatch(polytope.vertices)
                diag["suggestions"] = diag.get("suggestions", []) + [
                    "the vertices look like different state bases: realize the identified models in one "
                    "common basis (Polytope.from_models: controllable canonical form, then one common "
                    "transform)"]
        elif status == "solver_error":
            diag = {"message": sol.solver.get("error")
                    or f"solver returned status {sol.status!r} without a solution"}
        sol.solver.setdefault("name", sol.solver_name)
        sol.solver.setdefault("status", sol.status)
        sol.solver.setdefault("solve_time_s", sum(s["time_s"] for s in sol.stages))
        return SynthesisResult(status=status, certification=None, solver=sol.solver, diagnostics=diag,
                               warnings=tuple(warns), **common)
    t0 = time.perf_counter()
    K, X, cc = sol.K, sol.X, sol.cc
    hinf_b, h2_b = cc["hinf"], cc["h2"]
    for name, sv, cv in (("hinf", sol.solver.get("hinf_value"), hinf_b),
                         ("h2", sol.solver.get("h2_value"), h2_b)):
        if sv is not None and cv is not None and cv > sv * (1 + 1e-3):
            warns.append(f"{name} bound proved by (X, K) is {cv:.6g}, above the solver's {sv:.6g} "
                         "(solver inaccuracy); the proved value is reported")
    cert = certify_state_feedback(polytope, K, region, hinf_bound=hinf_b, h2_bound=h2_b,
                                  lmi_residual=(cc["ok"], cc["describe"]), random_count=certify_points,
                                  seed=seed)
    extra = []
    if objective.hinf_bound is not None and hinf_b is not None:
        extra.append(Check("hinf_hard_bound", bool(hinf_b < objective.hinf_bound),
                           f"proved H-inf bound {hinf_b:.6g} vs required hinf_bound "
                           f"{objective.hinf_bound:g}"))
    if objective.h2_bound is not None and h2_b is not None:
        extra.append(Check("h2_hard_bound", bool(h2_b < objective.h2_bound),
                           f"proved H2 bound {h2_b:.6g} vs required h2_bound {objective.h2_bound:g}"))
    if objective.gain_bound is not None:
        nk = float(np.linalg.norm(K, 2))
        extra.append(Check("gain_bound", bool(nk <= objective.gain_bound * (1 + 1e-9)),
                           f"||K|| = {nk:.6g} vs required gain_bound {objective.gain_bound:g}"))
    if extra:
        cert = cert.with_checks(extra)
    if sol.status != "optimal":
        warns.append(f"solver status {sol.status!r}: the solution was accepted only after certification")
    status = "certified" if cert.ok else "uncertified"
    if progress is not None:
        progress(f"LMI state feedback: certification ({len(polytope)} vertices, {cert.random_count} interior "
                 f"points) {status} in {time.perf_counter() - t0:.2f} s")
    reports = tuple(VertexReport(v.label, cert.vertex_hinf[i], cert.vertex_h2[i], cert.vertex_poles[i],
                                 cert.vertex_in_region[i]) for i, v in enumerate(polytope.vertices))
    diag = {} if cert.ok else {"failed_checks": cert.failed()}
    optimum = dict(sol.optimum) or {"hinf": hinf_b, "h2": h2_b}
    return SynthesisResult(status=status, certification=cert, solver=sol.solver, diagnostics=diag,
                           warnings=tuple(warns), gain=_gain_info(sol, K), K=K,
                           K_canonical=polytope.canonical_gain(K), X=X, bounds={"hinf": hinf_b, "h2": h2_b},
                           optimum=optimum, vertices=reports, **common)


def _proved_infeasible(polytope, region, objective, sol, progress) -> str | None:
    """Why the hard constraints (region, hard bounds) are infeasible, when the solver proves it."""
    base = polytope.transformed(np.diag(sol.scaling["state_scaling"]))
    feas = Feasibility(solver=sol.solver_name, margin=sol.margin, progress=progress,
                       label="LMI state feedback: feasibility")
    ok, status = feas.test(base, region, objective)
    if ok:
        return None
    if status == "infeasible":
        return "the request alone (region and hard bounds, no criterion) was proved infeasible by the solver"
    return bound_below_optimum(base, region, objective.feasibility(), solver=sol.solver_name,
                               margin=sol.margin, progress=progress,
                               label="LMI state feedback: optimum without the hard bound")


def _gain_info(sol, K) -> dict:
    info = dict(sol.gain) if sol.gain else {"minimized": False}
    info["norm"] = float(np.linalg.norm(K, 2))
    return info


def synthesize(
    spec: dict,
    *,
    solver: str = "CLARABEL",
    scale="auto",
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool = True,
    source: str = "plant",
    progress=None,
) -> SynthesisResult:
    """Synthesize from a PLANT.json dictionary (see :mod:`designer.lmi.plant_file`).

    No ``region`` key means stability only; ``"dt": <s>`` makes the vertices discrete.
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
    objective = Objective.from_spec(spec.get("objective"), has_h2=poly.has_h2,
                                    source=f"{source}: field 'objective'")
    return synthesize_polytope(poly, region=region, objective=objective, solver=solver, scale=scale,
                               margin=margin, certify_points=certify_points, seed=seed, diagnose=diagnose,
                               warnings_list=msgs, progress=progress)
