"""What the data support: the deployed loop checked beyond the hull of the control models.

The loop certificate (:mod:`designer.analysis.loop`) proves the deployed sampled loop on the
convex hull of the *control* models (the reduced models the design works on). The data say more
than those models, and less: the identification gave full-order models, and its covariance, the
non-parametric estimate and the reduction bound how far the true plant may lie from each
control model (:mod:`identification.uncertainty`). :func:`data_certificate` joins three sets:

(a) **hull** — the :class:`~designer.analysis.loop.LoopCertificate` of the control models;
(b) **full models** — :func:`full_model_stability`: the closed-loop spectral radius of the
    deployed controller with every full-order identified model, sampled at the controller rate
    (``IdentifiedModel.sampled``), below ``1 −`` :data:`RADIUS_MARGIN`;
(c) **uncertainty** — :func:`robust_stability`: every plant ``G = G_c (1 + Δ W)``, ``Δ`` stable
    with ``‖Δ‖∞ <= 1``, around every control model ``G_c`` (multiplicative uncertainty at the
    plant input; SISO, so the same set at the output). By the small-gain theorem the loop is
    stable for all of them when it is stable with ``G_c`` and

        ``|W(ω)| · |M(e^{jω dt})| < 1``   for all ω in [0, π/dt],

    with ``M`` the transfer from an input added at the plant input (``d_in``) to the command
    (``du``) of the deployed loop (:func:`designer.control.deploy.closed_loop_system`): the
    complementary sensitivity seen at the uncertainty's entry point, ``−T_i``.

The frequency test is verified on a grid, with an explicit bound between grid points
(:func:`weighted_peak`): for ``M(z) = C (zI − A)⁻¹ B + D`` and ``R_k = (z_k I − A)⁻¹``, the
resolvent identity ``R(z) = R_k + (z_k − z) R_k R(z)`` gives, for ``|z − z_k| <= δ`` with
``δ ‖R_k‖₂ < 1`` (applied twice: ``R(z) = R_k + (z_k − z) R_k² + (z_k − z)² R_k² R(z)``),

    ``|M(z) − M(z_k)| <= δ |C R_k² B| + δ² ‖C R_k‖₂ ‖R_k‖₂ ‖R_k B‖₂ / (1 − δ ‖R_k‖₂)``.

The norms are taken in the state basis balanced by an exact power-of-two diagonal similarity
(``M`` does not change). Where the loop is far from normal the resolvent norms are large and
this bound is poor; then the global Lipschitz bound ``|M(θ) − M(θ_k)| <= L |θ − θ_k|`` with
``L = ‖C (zI − A)⁻² B‖∞`` (the verified H∞ norm of the cascade,
:func:`designer.analysis.norms.hinf_norm_discrete`) is used where it is smaller. Each cell
between neighbouring grid angles is covered from both ends (``δ = 2 sin(h/4)`` for a
cell of width ``h`` rad); ``|W|`` is interpolated log-linearly between its table points, which
are grid points, so its largest value on a cell is at one of the cell's ends. Cells whose bound
reaches 1 are bisected, up to :data:`MAX_GRID_POINTS` points; a grid point with ``|W M| >= 1``
refutes the test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from identification.errors import DimensionError

__all__ = ["SetResult", "DataCertificate", "WeightedPeak", "weighted_peak", "full_model_stability",
           "robust_stability", "data_certificate", "RADIUS_MARGIN", "GRID_POINTS", "MAX_GRID_POINTS"]

#: A closed loop counts as stable when its spectral radius is below ``1 − RADIUS_MARGIN`` (an
#: allowance for the eigenvalue error of a non-normal closed-loop matrix).
RADIUS_MARGIN = 1e-6
#: Initial points of the frequency grid (log-spaced, plus ω = 0, π/dt and the weight's table).
GRID_POINTS = 400
#: Largest grid the bisection may reach before the test is declared inconclusive.
MAX_GRID_POINTS = 20000
#: Relative inflation of the computed bound for the rounding of the resolvent norms.
ROUNDING = 1e-9


@dataclass(frozen=True)
class SetResult:
    """One set of plants of the certificate.

    Attributes
    ----------
    name : {"hull", "full_models", "uncertainty"}
    plant_set : str
        Which plants (names the models and the bound).
    proved : bool
    method : str
    worst : float
        Hull and full models: the largest closed-loop spectral radius; uncertainty: the largest
        verified upper bound of ``|W M|`` (< 1 when proved).
    worst_at : str
        The model (and frequency) of ``worst``.
    statement : str
    rows : tuple of dict
        Per model: ``{"model", "value", "proved", …}``.
    """

    name: str
    plant_set: str
    proved: bool
    method: str
    worst: float
    worst_at: str
    statement: str
    rows: tuple = ()

    def to_dict(self) -> dict:
        return {"name": self.name, "plant_set": self.plant_set, "proved": bool(self.proved),
                "method": self.method, "worst": float(self.worst), "worst_at": self.worst_at,
                "statement": self.statement, "rows": [dict(r) for r in self.rows]}


@dataclass(frozen=True)
class WeightedPeak:
    """Verified upper bound of ``max_ω |W(ω) M(e^{jω dt})|`` on ``[0, π/dt]`` (module docstring).

    Attributes
    ----------
    upper : float
        Upper bound over the whole interval (inf when a cell could not be bounded).
    sampled : float
        Largest value at a grid point (a lower bound of the true peak).
    at_rad_s : float
        Frequency of ``sampled``.
    points : int
        Final grid size.
    verified : bool
        ``upper < 1``.
    refuted : bool
        ``sampled >= 1`` (a grid point violates the test).
    """

    upper: float
    sampled: float
    at_rad_s: float
    points: int
    verified: bool
    refuted: bool


@dataclass(frozen=True)
class DataCertificate:
    """The deployed loop on the hull, the full models and the uncertainty set (module docstring).

    Duck-types the :class:`~designer.analysis.loop.LoopCertificate` fields the pipeline reads
    (``proved``, ``method``, ``statement``, ``warnings``, ``vertex_spectral_radius``,
    :meth:`to_dict`), the hull's figures kept.
    """

    hull: object
    sets: tuple
    proved: bool
    method: str
    statement: str
    warnings: tuple = field(default=())

    @property
    def vertex_spectral_radius(self) -> tuple:
        return tuple(self.hull.vertex_spectral_radius)

    def to_dict(self, *, matrices: bool = True) -> dict:
        out = self.hull.to_dict(matrices=matrices)
        out.update({"proved": bool(self.proved), "method": self.method, "statement": self.statement,
                    "hull_method": self.hull.method, "sets": [s.to_dict() for s in self.sets],
                    "warnings": list(self.warnings)})
        return out

    def sets_dicts(self) -> list[dict]:
        """``certificate.<controller>.sets[]`` without the per-model rows' detail."""
        return [{k: v for k, v in s.to_dict().items() if k != "rows"} for s in self.sets]


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


def _loop(plant, section, dt):
    """``(Acl, B_din, C_du)``: the closed loop of ``plant`` and the deployed controller, with the
    load-disturbance input and the command output. ``section`` is ``lmi.controller`` or any
    linear controller ``(Ac, Bc, Cc, Dc)`` from the measurement to the command
    (:func:`designer.analysis.margins.loop_matrices`, e.g. the PID's)."""
    if isinstance(section, dict):
        from designer.control.deploy import closed_loop_system

        Acl, Bcl, Ccl, _ = closed_loop_system(plant, section, dt)
        return Acl, Bcl[:, :1], Ccl[1:2]
    from designer.analysis.margins import loop_matrices

    Acl, Bd, Cu, _ = loop_matrices(plant, section)["S"]  # u from a load disturbance d
    return Acl, Bd, Cu


def full_model_stability(section, plants, dt: float) -> SetResult:
    """Set (b): the deployed controller with every full-order model at the controller rate.

    Parameters
    ----------
    section : dict or (Ac, Bc, Cc, Dc)
        ``lmi.controller`` (physical deviation units), or a linear controller from the
        measurement to the command (deviation units).
    plants : sequence of (str, SampledModel or (A, B, C))
        Each full-order identified model sampled at ``dt`` (``IdentifiedModel.sampled(dt)``).
    dt : float
        Controller sample time, s.
    """
    if not plants:
        raise DimensionError("full-model stability: expected at least one (name, plant) pair, got none")
    rows = []
    for name, plant in plants:
        rho = _radius(_loop(plant, section, dt)[0])
        rows.append({"model": name, "value": rho, "proved": bool(rho < 1.0 - RADIUS_MARGIN)})
    worst = max(rows, key=lambda r: r["value"])
    ok = all(r["proved"] for r in rows)
    names = ", ".join(r["model"] for r in rows)
    plant_set = f"each of the {len(rows)} full-order identified models ({names}) sampled at dt = {dt:g} s"
    if ok:
        st = (f"stable with {plant_set}: largest closed-loop spectral radius {worst['value']:.4f} "
              f"({worst['model']}) < 1")
    else:
        bad = [r for r in rows if not r["proved"]]
        st = ("NOT stable with " + ", ".join(f"full-order model '{r['model']}' (closed-loop spectral radius "
                                              f"{r['value']:.4f})" for r in bad)
              + f" of {plant_set}")
    return SetResult("full_models", plant_set, ok, "eigenvalues", float(worst["value"]), worst["model"], st,
                     tuple(rows))


def _resolvent_data(A, B, C, D, theta):
    """``M(e^{jθ})``, ``|C R² B|``, ``‖C R‖₂ ‖R B‖₂``, ``‖R‖₂`` at the angles ``theta`` (rad/sample)."""
    n = A.shape[0]
    z = np.exp(1j * np.asarray(theta))
    Z = z[:, None, None] * np.eye(n)[None] - A[None]
    RB = np.linalg.solve(Z, np.broadcast_to(B.astype(complex), (z.size, n, 1)))[..., 0]
    CR = np.linalg.solve(np.swapaxes(Z, 1, 2), np.broadcast_to(C.T.astype(complex), (z.size, n, 1)))[..., 0]
    M = RB @ C[0] + D[0, 0]
    smin = np.linalg.svd(Z, compute_uv=False)[:, -1]
    with np.errstate(divide="ignore"):
        Rn = np.where(smin > 0, 1.0 / smin, np.inf)
    d1 = np.abs(np.sum(CR * RB, axis=1))  # C R (R B): the derivative's magnitude
    return M, d1, np.linalg.norm(CR, axis=1) * np.linalg.norm(RB, axis=1), Rn


def weighted_peak(A, B, C, D, weight, dt: float, *, breaks=(), points: int = GRID_POINTS,
                  max_points: int = MAX_GRID_POINTS, w_min: float | None = None) -> WeightedPeak:
    """Verified ``max_{ω in [0, π/dt]} |W(ω) M(e^{jω dt})|`` for a stable discrete SISO ``M``.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, 1), (1, n), (1, 1)
        ``M(z) = C (zI − A)⁻¹ B + D``; A Schur stable (not checked here).
    weight : callable
        ``|W|`` at an array of frequencies (rad/s), monotone between consecutive ``breaks``
        (e.g. :meth:`identification.uncertainty.UncertaintyBound.at`).
    dt : float
        Sample time, s.
    breaks : array_like
        Frequencies (rad/s) between which ``weight`` is monotone (its table points).
    points : int
        Initial log-spaced grid points in ``[w_min, π/dt]`` (ω = 0 added).
    max_points : int
        Largest grid before the bisection stops.
    w_min : float, optional
        Lowest log-spaced frequency (default ``1e-4 π/dt``).

    Returns
    -------
    WeightedPeak
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, 1)
    C = np.asarray(C, dtype=float).reshape(1, n)
    D = np.asarray(D, dtype=float).reshape(1, 1)
    if not (np.isfinite(dt) and dt > 0):
        raise DimensionError(f"weighted peak: dt must be a finite number > 0 s, got {dt!r}")
    # M is invariant under a state similarity; the resolvent norms of the bound are not: an exact
    # power-of-two diagonal balancing keeps them small for the loops of physical units
    _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
    A, B, C = A * (1.0 / sc)[:, None] * sc[None, :], B / sc[:, None], C * sc[None, :]
    nyq = math.pi / dt
    lo = 1e-4 * nyq if w_min is None else float(w_min)
    br = np.asarray(breaks, dtype=float).ravel()
    w = np.unique(np.r_[0.0, np.logspace(math.log10(lo), math.log10(nyq), int(points)),
                        br[(br > 0) & (br < nyq)], nyq])
    def evaluate(ws):
        M, d1, g, rn = _resolvent_data(A, B, C, D, ws * dt)
        return np.abs(M), d1, g, rn, np.asarray(weight(ws), dtype=float).reshape(ws.shape)

    m, d1, g, rn, W = evaluate(w)
    # a global Lipschitz constant of θ ↦ M(e^{jθ}): |dM/dθ| = |C R(z)² B| <= ‖C R² B‖∞, the
    # verified H∞ norm of the cascade (zI − A)⁻¹ (zI − A)⁻¹ B (robust to a non-normal A, where the
    # resolvent norms are large)
    from designer.analysis.norms import hinf_norm_discrete

    A2 = np.block([[A, np.eye(n)], [np.zeros((n, n)), A]])
    lip = float(hinf_norm_discrete(A2, np.vstack([np.zeros((n, 1)), B]), np.hstack([C, np.zeros((1, n))]),
                                   np.zeros((1, 1))))
    while True:
        sampled = W * m
        k_max = int(np.argmax(sampled))
        if sampled[k_max] >= 1.0:
            return WeightedPeak(math.inf, float(sampled[k_max]), float(w[k_max]), w.size, False, True)
        h = np.diff(w) * dt
        delta = 2.0 * np.sin(h / 4.0)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            lo, hi = slice(None, -1), slice(1, None)
            cell_m = np.maximum(_cell_side(m[lo], d1[lo], g[lo], rn[lo], delta),
                                _cell_side(m[hi], d1[hi], g[hi], rn[hi], delta))
            cell_m = np.minimum(cell_m, np.maximum(m[:-1], m[1:]) + lip * h / 2.0) * (1.0 + ROUNDING)
        cell = np.maximum(W[:-1], W[1:]) * cell_m
        bad = np.flatnonzero(~(cell < 1.0))
        if bad.size == 0:
            return WeightedPeak(float(max(cell.max(), sampled.max())), float(sampled[k_max]), float(w[k_max]),
                                w.size, True, False)
        if w.size + bad.size > max_points:
            return WeightedPeak(float(cell.max()), float(sampled[k_max]), float(w[k_max]), w.size,
                                False, False)
        wn = 0.5 * (w[bad] + w[bad + 1])
        new = evaluate(wn)
        order = np.argsort(np.r_[w, wn], kind="stable")
        w = np.r_[w, wn][order]
        m, d1, g, rn, W = (np.r_[old, add][order] for old, add in zip((m, d1, g, rn, W), new, strict=True))


def _cell_side(m, d1, g, rn, delta):
    """Bound of |T| over a cell from one of its ends (the resolvent bound of the module
    docstring; infinite where ``delta · rn >= 1``)."""
    den = 1.0 - delta * rn
    ok = den > 0
    return np.where(ok, m + delta * d1 + delta**2 * g * rn / np.where(ok, den, 1.0), np.inf)


def robust_stability(section, plants, bounds, dt: float) -> SetResult:
    """Set (c): small-gain test of the deployed loop against each control model's uncertainty.

    Parameters
    ----------
    section : dict or (Ac, Bc, Cc, Dc)
        As :func:`full_model_stability`.
    plants : sequence of (str, SampledModel or (A, B, C))
        Each control model ``G_c`` sampled at ``dt``.
    bounds : sequence of UncertaintyBound
        :mod:`identification.uncertainty`, same order (``|W|`` in rad/s).
    dt : float
        Controller sample time, s.
    """
    if len(plants) != len(bounds) or not plants:
        raise DimensionError(f"robust stability: expected one uncertainty bound per control model, got "
                             f"{len(bounds)} bound(s) for {len(plants)} model(s)")
    rows = []
    for (name, plant), b in zip(plants, bounds, strict=True):
        Acl, Bd, Cu = _loop(plant, section, dt)
        rho = _radius(Acl)
        if not rho < 1.0 - RADIUS_MARGIN:
            rows.append({"model": name, "value": math.inf, "proved": False, "nominal_spectral_radius": rho,
                         "at_rad_s": None, "grid_points": 0})
            continue
        pk = weighted_peak(Acl, Bd, Cu, np.zeros((1, 1)), b.at, dt, breaks=b.frequency_rad_s,
                           w_min=min(float(b.frequency_rad_s[0]), 1e-4 * math.pi / dt))
        rows.append({"model": name, "value": pk.sampled if pk.refuted else pk.upper,
                     "proved": bool(pk.verified), "refuted": bool(pk.refuted), "sampled_peak": pk.sampled,
                     "at_rad_s": pk.at_rad_s, "grid_points": pk.points, "nominal_spectral_radius": rho})
    ok = all(r["proved"] for r in rows)
    worst = max(rows, key=lambda r: r["value"])
    names = ", ".join(r["model"] for r in rows)
    plant_set = (f"every G = G_c (1 + Delta W), Delta stable with |Delta| <= 1, around each of the "
                 f"{len(rows)} "
                 f"control models ({names}), W = the model's uncertainty bound (models.json "
                 "models[i].uncertainty)")
    at = "" if worst.get("at_rad_s") is None else f" at {worst['at_rad_s']:.4g} rad/s"
    if ok:
        st = (f"robustly stable for {plant_set}: max |W T| {worst['sampled_peak']:.4g} on the grid, "
              "verified <= "
              f"{worst['value']:.6g} < 1 on [0, pi/dt] with an inter-sample bound ({worst['model']}{at})")
    else:
        bad = [r for r in rows if not r["proved"]]
        st = ("NOT proved robustly stable for " + plant_set + ": "
              + "; ".join(f"'{r['model']}' " + ("is unstable nominally" if r.get("at_rad_s") is None and
                                                 not math.isfinite(r["value"]) else
                                                 f"|W T| reaches {r['value']:.4g}"
                                                 + ("" if r.get("refuted") else " (bound inconclusive)")
                                                 + (f" at {r['at_rad_s']:.4g} rad/s"
                                                    if r.get('at_rad_s') else ""))
                          for r in bad))
    return SetResult("uncertainty", plant_set, ok, "small gain |W T| < 1 on a verified frequency grid",
                     float(worst["value"]), worst["model"] + at, st, tuple(rows))


def _hull_set(cert) -> SetResult:
    worst = max(list(cert.vertex_spectral_radius) + [cert.check_max_spectral_radius], default=math.nan)
    if not math.isfinite(worst):
        worst = max(cert.vertex_spectral_radius, default=math.nan)
    return SetResult("hull", cert.plant_set, bool(cert.proved), cert.method, float(worst), "hull",
                     cert.statement)


def data_certificate(hull, full: SetResult | None, robust: SetResult | None, *,
                     require_robust: bool = True) -> DataCertificate:
    """Join the hull's certificate with sets (b) and (c); proved only when all of them hold.

    Parameters
    ----------
    hull : LoopCertificate
    full, robust : SetResult or None
        None when the set was not available (then it is not claimed, and the statement says so).
    require_robust : bool
        False: set (c) is reported (in ``sets`` and the statement) but not required
        (config ``certificate.uncertainty = "reported"``).
    """
    sets = [_hull_set(hull)] + [s for s in (full, robust) if s is not None]
    proved = all(s.proved for s in sets if require_robust or s.name != "uncertainty")
    missing = [n for n, s in (("full-order models", full), ("uncertainty bound", robust)) if s is None]
    letter = {"hull": "a", "full_models": "b", "uncertainty": "c"}
    parts = [f"({letter.get(s.name, '-')}) {s.statement}" for s in sets]
    failed = [s.name for s in sets if not s.proved]
    head = "The deployed loop is " + (("certified on every set below" if not failed else
                                       "certified on the required sets below")
                                      if proved else "NOT certified: " + ", ".join(failed) + " failed") + ". "
    statement = head + " ".join(p if p.endswith(".") else p + "." for p in parts)
    if missing:
        statement += " Not checked (not available): " + ", ".join(missing) + "."
    if robust is not None and not require_robust:
        statement += (" Set (c) is reported, not required (certificate.uncertainty = \"reported\")"
                      + ("; it does NOT hold." if not robust.proved else "."))
    if proved:
        method = hull.method + "".join(f" + {s.name}" for s in sets[1:] if s.proved)
    else:
        method = "refuted" if hull.method == "refuted" else "not proved"
    return DataCertificate(hull, tuple(sets), proved, method, statement, tuple(hull.warnings))
