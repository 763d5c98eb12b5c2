"""Infeasibility diagnostics: which constraint family is infeasible, and relaxations that hold.

Every suggestion is *re-solved before it is reported* and reported only when that re-solve is
feasible (solver solution whose LMI certificate, re-evaluated in numpy without margins,
holds). The number of each region piece that can be relaxed is found by bisection between
the requested (infeasible) value and a feasible one found by expanding in the relaxing
direction, keeping the feasible end; it is then rounded *in the safe direction* (3
significant digits, towards a larger region) and re-solved once more. Suggestions name the
config key through ``key_prefix`` (``"lmi.region"`` → ``lmi.region.alpha``,
``"lmi.observer"`` → ``lmi.observer.alpha``) and ``objective_prefix``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .objective import Objective
from .polytope import Polytope
from .problem import SynthesisProblem
from .regions import Region

__all__ = ["diagnose_infeasibility", "Feasibility", "BISECTION_STEPS", "round_safe"]

#: Bisection steps on each relaxed number (each one a solve).
BISECTION_STEPS = 13
#: Expansion steps (doubling) when searching a feasible value of a relaxed number.
EXPAND_STEPS = 9


def round_safe(value: float, direction: int, digits: int = 3) -> float:
    """Round ``value`` to ``digits`` significant digits towards ``direction`` (+1 up, −1 down)."""
    if value == 0 or not math.isfinite(value):
        return value
    e = math.floor(math.log10(abs(value))) - (digits - 1)
    q = 10.0**e
    r = (math.ceil(value / q - 1e-12) if direction > 0 else math.floor(value / q + 1e-12)) * q
    return float(f"{r:.{digits + 2}g}")


class Feasibility:
    """Feasibility tests of (polytope, region, hard constraints) with compiled problems reused.

    ``progress`` is called after each solve. A test is feasible when the solver returns a
    solution and the LMIs hold at it in numpy without margins."""

    def __init__(self, *, solver: str, margin: float, progress=None, label: str = "diagnostics"):
        self.solver, self.margin, self.progress, self.label = solver, margin, progress, label
        self.cache: dict = {}
        self.solves = 0

    def __call__(self, poly: Polytope, region: Region, objective: Objective | None = None) -> bool:
        return self.test(poly, region, objective)[0]

    def test(self, poly: Polytope, region: Region, objective: Objective | None = None) -> tuple[bool, str]:
        """``(feasible, solver status)``; feasible means a solution whose LMIs hold in numpy."""
        obj = (objective or Objective(hinf_weight=0.0, h2_weight=0.0)).feasibility()
        prob_key = None
        try:
            from .problem import problem_pieces

            pieces = problem_pieces(region, poly.dt, obj.performance)
        except ValueError:
            return False, "invalid region"
        prob_key = (id(poly), tuple(p.kind for p in pieces), obj.uses_hinf, obj.uses_h2,
                    obj.hinf_bound is not None, obj.h2_bound is not None, obj.form)
        prob = self.cache.get(prob_key)
        if prob is None:
            prob = SynthesisProblem.for_design(poly, region, obj, margin=self.margin)
            self.cache[prob_key] = (prob, poly)
        else:
            prob = prob[0]
        t0 = time.perf_counter()
        raw = prob.solve(region, obj, solver=self.solver)
        self.solves += 1
        ok = False
        if raw["solution"]:
            try:
                K = np.linalg.solve(raw["X"].T, raw["Y"].T).T
                ok = bool(np.all(np.isfinite(K)) and prob.certificate(raw["X"], K, region)["ok"])
            except np.linalg.LinAlgError:
                ok = False
        if self.progress is not None:
            self.progress(f"{self.label}: feasibility of {region.describe()}"
                          f"{' with hard bounds' if obj.performance else ''} on {len(poly)} vertex(es): "
                          f"{'feasible' if ok else 'infeasible'} ({raw['status']}) "
                          f"in {time.perf_counter() - t0:.2f} s")
        return ok, raw["status"]


def _fmt(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}"


#: Relative distance of a suggested value from the feasibility boundary, on its feasible side.
SUGGESTION_MARGIN = 0.1


def _relax_piece(feasible, poly, region, obj, piece, rel):
    """Boundary value of ``rel`` (feasible end of a bisection) and a verified rounded value."""
    v0 = piece.value(rel.attr)
    d = rel.direction

    def with_value(v):
        try:
            return region.replace(piece.kind, piece.relaxed(rel.attr, v))
        except (ValueError, ArithmeticError):
            return None

    def ok(v):
        r = with_value(v)
        return r is not None and feasible(poly, r, obj)

    def candidate(k):
        if rel.attr == "min_damping":
            return 0.0 if k >= EXPAND_STEPS - 1 else v0 * 2.0 ** (-(k + 1))
        if rel.lower is not None and rel.lower >= 0 and d > 0:  # positive numbers: multiply
            return v0 * 2.0 ** (k + 1)
        return v0 + d * max(abs(v0), 1.0) * 2.0 ** (k - 1)

    good = None
    for k in range(EXPAND_STEPS):
        c = candidate(k)
        if rel.upper is not None and c >= rel.upper or rel.lower is not None and c < rel.lower:
            break
        if ok(c):
            good = c
            break
    if good is None:
        return None
    bad = v0
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    # 10 % inside the feasible side of the boundary (a design on the boundary itself is as
    # ill-conditioned as the solver's tolerance), rounded towards the larger region, verified
    sug = round_safe(good + d * SUGGESTION_MARGIN * max(abs(good), 1e-3 * max(abs(v0), 1.0)), d)
    for _ in range(4):
        if rel.lower is not None and sug < rel.lower:
            sug = rel.lower
        if ok(sug):
            return good, sug
        step = abs(good - v0) * 0.1 or 10.0 ** (math.floor(math.log10(abs(good) or 1.0)) - 2)
        sug = round_safe(sug + d * step, d)
    return good, None


def diagnose_infeasibility(
    poly: Polytope,
    region: Region,
    objective: Objective,
    *,
    solver: str = "CLARABEL",
    margin: float | None = None,
    key_prefix: str = "region",
    objective_prefix: str = "objective",
    progress=None,
) -> dict:
    """Which constraint family is infeasible, and verified relaxations of the request.

    Re-solves each region piece alone over all vertices, each vertex alone with the whole
    region, the region without the hard bounds and the hard bounds without the region (with
    stability only); then, for every relaxable number of every piece (``piece.relaxations``)
    whose removal makes the request feasible, the feasible boundary by bisection and a
    rounded value that is re-solved; for hard bounds ``hinf_bound``/``h2_bound`` the optimal
    value under the region (rounded up, re-solved).

    Returns ``infeasible_families``, ``families`` (each with ``feasible_alone``),
    ``suggestions`` (text, each naming its key), ``relaxations`` (``{key, requested,
    boundary, suggested, verified}`` per relaxed number) and the boundary values under the
    keys ``largest_feasible_<key>`` / ``smallest_feasible_<key>`` (``..._alone`` when the
    other pieces had to be removed).
    """
    from .solve import check_solver, default_margin

    solver = check_solver(solver)
    margin = default_margin(solver) if margin is None else float(margin)
    feasible = Feasibility(solver=solver, margin=margin, progress=progress)
    obj = objective.feasibility()
    has_bounds = obj.hinf_bound is not None or obj.h2_bound is not None
    families = []
    for p in region.pieces:
        ok = feasible(poly, Region((p,)))
        families.append({"family": f"region:{p.kind}", "constraint": p.describe(), "feasible_alone": ok})
    for v in poly.vertices:
        vp = Polytope((v,), basis=poly.basis, dt=poly.dt, layout=poly.layout)
        ok = feasible(vp, region, obj)
        families.append({"family": f"vertex:{v.label}",
                         "constraint": f"vertex '{v.label}' alone, whole region"
                         + (" and hard bounds" if has_bounds else ""), "feasible_alone": ok})
    region_ok = feasible(poly, region)
    families.append({"family": "region:all", "constraint": region.describe() + " on all vertices",
                     "feasible_alone": region_ok})
    all_ok = region_ok
    if has_bounds:
        ok = feasible(poly, Region(()), obj)
        families.append({"family": "bounds", "constraint": "hard H-inf/H2 bounds with stability only",
                         "feasible_alone": ok})
        all_ok = region_ok and feasible(poly, region, obj)
    infeasible = [f["family"] for f in families if not f["feasible_alone"]]
    suggestions: list[str] = []
    found: dict = {}
    relaxations: list[dict] = []
    if all_ok:
        suggestions.append("re-solved, the request is feasible: the failure was numerical (solver accuracy); "
                           "try scale=True/False or another solver")
    elif not region_ok:
        for p in region.pieces:
            rest = region.replace(p.kind, None)
            # relaxing p fully leaves `rest`; when the LMIs of `rest` add no stability piece of
            # their own (a half-plane or a stability-implying piece is in it), an infeasible
            # `rest` proves that no relaxation of p alone helps
            rest_exact = any(q.kind == "half_plane" or q.implies_stability() for q in rest.pieces)
            keep_others = not (rest_exact and not feasible(poly, rest, obj))
            for rel in p.relaxations:
                name = rel.key if len(p.relaxations) == 1 else f"{rel.key}_{rel.attr}"
                res, alone = None, False
                if keep_others:
                    res = _relax_piece(feasible, poly, region, obj, p, rel)
                if res is None and rest.pieces:
                    alone = True
                    res = _relax_piece(feasible, poly, Region((p,)), obj, p, rel)
                if res is None:
                    continue
                tag = (f"{'largest' if rel.direction < 0 else 'smallest'}_feasible_{name}"
                       + ("_alone" if alone else ""))
                good, sug = res
                found[tag] = good
                key = f"{key_prefix}.{rel.key}"
                value = sug
                if p.kind == "vertical_strip" and sug is not None:
                    value = [sug, p.hi] if rel.attr == "lo" else [p.lo, sug]
                relaxations.append({"key": key, "requested": p.to_spec()[rel.key], "boundary": good,
                                    "suggested": value, "verified": sug is not None,
                                    "other_pieces_removed": alone})
                if sug is None:
                    continue
                if alone:
                    removed = ", ".join(f"{key_prefix}.{q.spec_keys[0]}" for q in rest.pieces)
                    suggestions.append(
                        f"set {key} = {_fmt(value)} (requested {_fmt(p.to_spec()[rel.key])}) and remove "
                        f"{removed}: re-solved, feasible (no value of {key} is feasible with the other "
                        f"pieces kept)")
                else:
                    suggestions.append(
                        f"set {key} = {_fmt(value)} (requested {_fmt(p.to_spec()[rel.key])}; feasible "
                        f"boundary about {good:.5g}): re-solved with the other region pieces"
                        f"{' and bounds' if has_bounds else ''} kept, feasible")
        if not suggestions:
            alone_bad = [f for f in infeasible if f.startswith("region:") and f != "region:all"]
            suggestions.append(
                "no single region number can be relaxed to feasibility; the pieces infeasible on "
                f"their own are {alone_bad or 'none (only their intersection)'}")
    else:
        # the region is feasible: the hard bounds are too tight
        for which in ("hinf", "h2"):
            b = getattr(obj, f"{which}_bound")
            if b is None:
                continue
            best = optimal_bound(poly, region, obj, which, solver=solver, margin=margin,
                                 progress=progress)["certified"]
            key = f"{objective_prefix}.{which}_bound"
            if best is None:
                continue
            found[f"smallest_feasible_{which}_bound"] = best
            sug = round_safe(best * (1 + 1e-3), +1)
            test = Objective(hinf_weight=0.0, h2_weight=0.0, form=obj.form,
                             hinf_bound=sug if which == "hinf" else obj.hinf_bound,
                             h2_bound=sug if which == "h2" else obj.h2_bound)
            verified = feasible(poly, region, test)
            relaxations.append({"key": key, "requested": b, "boundary": best, "suggested": sug,
                                "verified": verified, "other_pieces_removed": False})
            if verified:
                suggestions.append(f"set {key} = {sug:g} (requested {b:g}; optimum under the region about "
                                   f"{best:.6g}): re-solved, feasible")
        if not suggestions:
            suggestions.append(f"the region is feasible; the hard bounds {objective_prefix}.hinf_bound / "
                               f"{objective_prefix}.h2_bound are too tight: remove them to obtain the "
                               "optimal bounds, then choose feasible values")
    return {"infeasible_families": infeasible, "families": families, "suggestions": suggestions,
            "relaxations": relaxations, "solves": feasible.solves, **found}


#: A hard bound is proved infeasible by the optimum when the solver's optimal value (status
#: "optimal": primal and dual within the gap tolerance, so the dual value is a lower bound on
#: every feasible bound) exceeds the requested bound by this relative amount.
OPTIMUM_PROOF_RTOL = 1e-4


def optimal_bound(poly, region, obj, which, *, solver, margin, progress, label: str = "diagnostics") -> dict:
    """The optimal ``which`` ("hinf"/"h2") bound under ``region`` and the other hard bound of ``obj``.

    Returns ``certified`` (the bound proved by the returned (X, K), or None), ``value`` (the
    solver's optimal value, or None) and ``status`` (the solver's status)."""
    from .solve import solve_gain

    other = {"hinf_bound": obj.hinf_bound if which == "h2" else None,
             "h2_bound": obj.h2_bound if which == "hinf" else None}
    o = Objective(hinf_weight=1.0 if which == "hinf" else 0.0, h2_weight=1.0 if which == "h2" else 0.0,
                  form=obj.form, minimize_gain=False, **other)
    sol = solve_gain(poly, region, o, solver=solver, margin=margin, progress=progress, label=label)
    ok = sol.cc is not None and sol.cc["ok"]
    return {"certified": sol.cc[which] if ok else None, "value": sol.solver.get(f"{which}_value"),
            "status": sol.status}


def bound_below_optimum(poly, region, obj, *, solver, margin, progress=None,
                        label: str = "diagnostics") -> str | None:
    """Why a hard bound of ``obj`` cannot be met, proved by the optimum under the rest, or None.

    An interior-point solver may fail on the infeasible problem itself near its boundary
    (Clarabel: "NumericalError" as the dual objective diverges); the problem without that bound
    is strictly feasible and its optimum, solved to status "optimal", bounds every feasible
    value from below (duality gap within the solver's tolerance)."""
    for which, name in (("hinf", "H-inf"), ("h2", "H2")):
        b = getattr(obj, f"{which}_bound")
        if b is None:
            continue
        opt = optimal_bound(poly, region, obj, which, solver=solver, margin=margin, progress=progress,
                            label=label)
        v = opt["value"]
        if opt["status"] == "optimal" and v is not None and v > b * (1 + OPTIMUM_PROOF_RTOL):
            rest = "the region and the other hard bound" if obj.hinf_bound and obj.h2_bound else "the region"
            return (f"the smallest {name} bound under {rest} is {v:.6g} (solver optimum), above the "
                    f"required {which}_bound {b:g}")
    return None
