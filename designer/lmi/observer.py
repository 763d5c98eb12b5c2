"""Robust observer gain by duality: ``A_i − L C_i`` in a pole region for every vertex.

The eigenvalues of ``A − L C`` are those of ``Aᵀ + Cᵀ K`` with ``K = −Lᵀ``; the regions are
symmetric about the real axis, so the state-feedback region LMI (continuous or discrete, the
same code path :func:`designer.lmi.solve.solve_gain`) on the dual polytope ``(Aᵢᵀ, Cᵢᵀ)``
with a common ``X`` gives ``L``. For a :class:`Polytope` only the delay-free plant part is
estimated (:meth:`Polytope.observer_pairs`); memory and integrator states are known.
"""

from __future__ import annotations

import time

import numpy as np

from .certify import Certification, Check, certify_gain_poles
from .diagnostics import diagnose_infeasibility
from .objective import Objective
from .polytope import Polytope, Vertex
from .regions import Region
from .results import ObserverResult
from .solve import solve_gain

__all__ = ["synthesize_observer", "default_observer_region", "OBSERVER_REGION_SPEC", "dual_polytope"]

#: Observer region of the bundled thesis example (faster decay than the thesis controller
#: region, α = 15 > 10, and a 3× larger disk; a common observer gain for the thesis polytope
#: cannot reach ζ = 0.707, hence ζ = 0.5). Not a library default: without a region the
#: observer is designed for stability only.
OBSERVER_REGION_SPEC = {"alpha": 15.0, "disk_radius": 600.0, "disk_center": 0.0, "min_damping": 0.5}


def default_observer_region() -> Region:
    """The thesis example's observer region ``Re s < −15, |s| < 600, ζ ≥ 0.5``."""
    return Region.from_spec(OBSERVER_REGION_SPEC)


def dual_polytope(pairs, labels, dt: float = 0.0) -> Polytope:
    """Polytope of the duals ``(Aᵢᵀ, Cᵢᵀ)`` (state feedback on it gives ``K = −Lᵀ``)."""
    n = pairs[0][0].shape[0]
    return Polytope(
        tuple(
            Vertex(A=A.T, B1=np.zeros((n, 1)), B2=C.T, C1=np.zeros((1, n)), D11=np.zeros((1, 1)),
                   D12=np.zeros((1, C.shape[0])), label=lab)
            for (A, C), lab in zip(pairs, labels, strict=True)
        ),
        basis="dual",
        dt=dt,
    )


def synthesize_observer(
    plant,
    *,
    region: Region | dict | None = None,
    solver: str = "CLARABEL",
    scale="auto",
    margin: float | None = None,
    certify_points: int = 200,
    seed: int = 0,
    diagnose: bool = True,
    fallback: str | None = "SCS",
    gain_bound: float | None = None,
    minimize_gain: bool = False,
    dt: float | None = None,
    progress=None,
    key_prefix: str = "observer_region",
) -> ObserverResult:
    """Robust observer gain: ``A_i − L C_i`` in ``region`` for every vertex.

    Parameters
    ----------
    plant : Polytope or sequence of (A, C)
        For a Polytope, the delay-free part (:meth:`Polytope.observer_pairs`) and its ``dt``.
    region : Region or region dict, default stability only
    gain_bound : float, optional
        ``‖L‖₂ <= gain_bound`` (convex-concave LMI iterations, see :mod:`designer.lmi.solve`).
    minimize_gain : bool
        Minimize ``‖L‖`` subject to the region.
    dt : float, optional
        Sample time of the pairs (default ``plant.dt`` for a Polytope, else 0: continuous).
    key_prefix : str
        Config key prefix used by the diagnostics' suggestions (``"lmi.observer"``).
    Other parameters as :func:`designer.lmi.synthesis.synthesize_polytope`.
    """
    if isinstance(region, dict):
        region = Region.from_spec(region, source=key_prefix)
    region = Region() if region is None else region
    if isinstance(plant, Polytope):
        pairs = plant.observer_pairs()
        labels = plant.labels
        dt = plant.dt if dt is None else float(dt)
    else:
        pairs = [(np.atleast_2d(np.asarray(A, dtype=float)), np.atleast_2d(np.asarray(C, dtype=float)))
                 for A, C in plant]
        labels = [f"vertex {i}" for i in range(len(pairs))]
        dt = 0.0 if dt is None else float(dt)
    dual = dual_polytope(pairs, labels, dt)
    objective = Objective(hinf_weight=0.0, h2_weight=0.0, gain_bound=gain_bound,
                          minimize_gain=bool(minimize_gain))
    sol = solve_gain(dual, region, objective, solver=solver, fallback=fallback, margin=margin, scale=scale,
                     progress=progress, label="LMI observer")
    common = dict(region=region, dt=dt, stages=tuple(sol.stages), labels=tuple(labels),
                  lmi_region=region.lmi(dt).to_dict(), warnings=tuple(sol.warnings))
    sol.solver.setdefault("name", sol.solver_name)
    sol.solver.setdefault("status", sol.status)
    sol.solver.setdefault("solve_time_s", sum(s["time_s"] for s in sol.stages))
    if sol.K is None:
        status = "infeasible" if sol.status in ("infeasible", "infeasible_inaccurate") else "solver_error"
        diag = {}
        if diagnose and status == "infeasible":
            base = dual.transformed(np.diag(sol.scaling["state_scaling"]))
            diag = diagnose_infeasibility(base, region, objective, solver=sol.solver_name, margin=sol.margin,
                                          key_prefix=key_prefix, progress=progress)
        return ObserverResult(status=status, certification=None, solver=sol.solver, diagnostics=diag,
                              **common)
    t0 = time.perf_counter()
    Kd = sol.K
    L = -Kd.T
    rng = np.random.default_rng(seed)
    count = int(min(max(certify_points, 0), 300))
    W = rng.dirichlet(np.ones(len(pairs)), size=count) if count else np.zeros((0, len(pairs)))
    rand = [(sum(w * A for w, (A, _) in zip(wt, pairs, strict=True)),
             sum(w * C for w, (_, C) in zip(wt, pairs, strict=True))) for wt in W]
    # eig(A − L C) = eig(Aᵀ + Cᵀ Kd)
    _p, inside, checks, rpoles, rall = certify_gain_poles([(A.T, C.T) for A, C in pairs], Kd, region,
                                                          random_pairs=[(A.T, C.T) for A, C in rand],
                                                          name="observer_poles", dt=dt)
    poles = tuple(np.linalg.eigvals(A - L @ C) for A, C in pairs)
    checks = list(checks) + [Check("lmi_certificate", bool(sol.cc["ok"]),
                                   f"dual region LMI at (X, L): {sol.cc['describe']}")]
    if gain_bound is not None:
        nl = float(np.linalg.norm(L, 2))
        checks.append(Check("gain_bound", bool(nl <= gain_bound * (1 + 1e-9)),
                            f"||L|| = {nl:.6g} vs required gain_bound {gain_bound:g}"))
    cert = Certification(tuple(checks), poles, inside, random_count=count, random_all_in_region=rall,
                         random_poles=rpoles)
    ok = cert.ok
    status = "certified" if ok else "uncertified"
    if progress is not None:
        progress(f"LMI observer: certification {status} in {time.perf_counter() - t0:.2f} s")
    warns = list(sol.warnings)
    if sol.status != "optimal":
        warns.append(f"solver status {sol.status!r}: the solution was accepted only after certification")
    common["warnings"] = tuple(warns)
    gain = dict(sol.gain) if sol.gain else {"minimized": False}
    gain["norm"] = float(np.linalg.norm(L, 2))
    return ObserverResult(status=status, certification=cert, solver=sol.solver,
                          diagnostics={} if ok else {"failed_checks": cert.failed()}, gain=gain, L=L,
                          poles=poles,
                          **common)
