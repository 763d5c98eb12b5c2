"""Frozen results of the state-feedback synthesis and the observer, and their JSON documents.

:class:`SynthesisResult` (``to_dict()`` is the synthesis.json document) and
:class:`ObserverResult` (its ``observer`` entry) share one base, :class:`GainResult`, which
holds the common fields (status, certification, region, solver, stages, warnings, gain
information, domain) and writes the common part of both documents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .certify import EMPTY_CERTIFICATION_DICT, Certification
from .objective import Objective
from .regions import Region, z_to_s

__all__ = ["VertexReport", "GainResult", "SynthesisResult", "ObserverResult", "num", "complex_pairs"]


def num(x):
    """JSON number: None for None/nan, ``"inf"``/``"-inf"`` for infinities."""
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    if math.isfinite(x):
        return x
    return "inf" if x > 0 else "-inf"


def complex_pairs(ps) -> list:
    """``[[re, im], ...]`` with infinities as strings."""
    return [[num(p.real), num(p.imag)] for p in np.ravel(np.asarray(ps, dtype=complex))]


def _matrix(M):
    return None if M is None else np.asarray(M, dtype=float).tolist()


@dataclass(frozen=True)
class VertexReport:
    """Per-vertex certified figures: norms of the closed loop and its eigenvalues.

    ``poles`` are in the plane of the design (s in rad/s, or z for discrete designs)."""

    label: str
    hinf: float
    h2: float
    poles: np.ndarray
    in_region: bool

    def to_dict(self, dt: float = 0.0):
        out = {
            "label": self.label,
            "hinf": num(self.hinf),
            "h2": num(self.h2),
            "poles": complex_pairs(self.poles),
            "in_region": bool(self.in_region),
        }
        if dt > 0:
            out["poles_s"] = complex_pairs(z_to_s(self.poles, dt))
        return out


@dataclass(frozen=True)
class GainResult:
    """Fields and document parts shared by :class:`SynthesisResult` and :class:`ObserverResult`.

    Attributes
    ----------
    status : {"certified", "infeasible", "uncertified", "solver_error"}
    region : Region (exact s-plane specification)
    certification : Certification or None
    solver : dict ``{"name", "status", "solve_time_s", "compile_time_s", ...}``
    diagnostics : dict
    warnings : tuple of str (every warning of the solve, cvxpy's and the solver's included)
    dt : float (0 = continuous design)
    stages : tuple of dict (every solve: stage, solver, basis, status, time_s)
    gain : dict or None (gain stage: norm before/after, γ given up, iterations)
    lmi_region : dict or None (the LMI region actually imposed, with how it was obtained)
    labels : tuple of str
    """

    status: str
    region: Region
    certification: Certification | None
    solver: dict
    diagnostics: dict = field(default_factory=dict)
    warnings: tuple = ()
    dt: float = 0.0
    stages: tuple = ()
    gain: dict | None = None
    lmi_region: dict | None = None
    labels: tuple = ()

    @property
    def certified(self) -> bool:
        return self.status == "certified"

    @property
    def domain(self) -> str:
        return "continuous" if self.dt == 0 else "discrete"

    def _common_dict(self, vertices: list) -> dict:
        cert = (self.certification.to_dict() if self.certification is not None
                else dict(EMPTY_CERTIFICATION_DICT))
        if self.dt > 0 and self.certification is not None:
            cert["random_points"]["poles_s"] = complex_pairs(z_to_s(self.certification.random_poles, self.dt))
        return {
            "status": self.status,
            "domain": self.domain,
            "dt": self.dt,
            "region": self.region.to_spec(),
            "lmi_region": self.lmi_region,
            "vertices": vertices,
            "certification": cert,
            "solver": dict(self.solver),
            "stages": [dict(s) for s in self.stages],
            "gain": None if self.gain is None else {k: (num(v) if isinstance(v, float) else v)
                                                    for k, v in self.gain.items()},
            "diagnostics": self.diagnostics,
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class SynthesisResult(GainResult):
    """Result of the state-feedback synthesis (``to_dict()`` is the synthesis.json document).

    Attributes (besides :class:`GainResult`)
    ----------------------------------------
    K : ndarray (m, n) or None
        State feedback ``u = K x`` in the basis of the polytope (closed loop A + B2 K).
    K_canonical : ndarray (m, n) or None
        The same gain in the canonical basis (``K T⁻¹``; equal to K for user vertices).
    X : ndarray (n, n) or None
        Common Lyapunov matrix (polytope basis).
    bounds : dict ``{"hinf": γ or None, "h2": ν or None}`` guaranteed over the polytope for K
        (the state feedback, in the polytope's normalized units; synthesis.json
        ``bounds.synthesis``).
    optimum : dict ``{"hinf", "h2"}`` bounds of the first (optimal) stage before any gain stage.
    vertices : tuple of VertexReport
    objective : Objective
    scaling : dict (solve basis of the first solve)
    basis : dict (``{"tag", "description", ...}`` of the polytope's state)
    """

    K: np.ndarray | None = None
    K_canonical: np.ndarray | None = None
    X: np.ndarray | None = None
    bounds: dict = field(default_factory=lambda: {"hinf": None, "h2": None})
    optimum: dict = field(default_factory=dict)
    vertices: tuple = ()
    objective: Objective = field(default_factory=Objective)
    scaling: dict = field(default_factory=dict)
    basis: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = self._common_dict([v.to_dict(self.dt) for v in self.vertices])
        out.update({
            "K": _matrix(self.K),
            "K_canonical": _matrix(self.K_canonical),
            # named for what they bound: the state feedback on the polytope, in its normalized units
            "bounds": {"synthesis": {"hinf": num(self.bounds.get("hinf")), "h2": num(self.bounds.get("h2"))}},
            "optimum": {k: num(v) for k, v in self.optimum.items()},
            "objective": self.objective.to_spec(),
            "scaling": self.scaling,
            "basis": self.basis,
        })
        return out


@dataclass(frozen=True)
class ObserverResult(GainResult):
    """Observer gain ``L`` (n × p) with ``A_i − L C_i`` in ``region`` for every vertex.

    Attributes (besides :class:`GainResult`)
    ----------------------------------------
    L : ndarray (n, p) or None (basis of the polytope's delay-free part)
    poles : tuple of ndarray complex -- eigenvalues of ``A_i − L C_i`` per vertex (s in rad/s,
        or z for discrete designs)
    """

    L: np.ndarray | None = None
    poles: tuple = ()

    @property
    def checks(self) -> tuple:
        return () if self.certification is None else self.certification.checks

    @property
    def random_poles(self) -> np.ndarray:
        return np.zeros(0, dtype=complex) if self.certification is None else self.certification.random_poles

    def to_dict(self) -> dict:
        """The synthesis.json ``observer`` entry: one vertex row per label. A gain that was not
        found (infeasible, solver error) has no poles: its rows carry ``poles: []`` and
        ``in_region: false`` rather than being left out."""
        n = len(self.labels)
        poles = tuple(self.poles) if len(self.poles) == n else (np.zeros(0, dtype=complex),) * n
        inside = (tuple(self.certification.vertex_in_region) if self.certification is not None
                  else ())
        if len(inside) != n:
            inside = (False,) * n
        verts = [VertexReport(lab, float("nan"), float("nan"), ps, ok).to_dict(self.dt)
                 for lab, ps, ok in zip(self.labels, poles, inside, strict=True)]
        for v in verts:
            v.pop("hinf")
            v.pop("h2")
        out = self._common_dict(verts)
        out["L"] = _matrix(self.L)
        return out
