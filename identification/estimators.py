"""The estimators behind one interface, and the automatic choice among them on held-out data.

Every estimator is an :class:`Estimator` in :data:`REGISTRY` whose ``fit`` has one signature::

    fit(u, y, *, na, nb, nk, dt, estimate_offset, reference=None) -> ArxModel

(those in :data:`INTEGRATING_FITS` also take ``integrating=True``, passed only for an
integrating plant in closed loop), so a new one is registered with one line, e.g.::

    register(Estimator("subspace", fit_subspace, "N4SID / MOESP", "noise independent of u"))

(then add its name to ``identification.estimator`` in ``designer/config.py`` and to the CLI's
``--estimator`` choices: ``tests/identification/test_estimator_choice.py`` checks the config).
The returned model's deterministic part is ``B/A`` (ARX) or ``B/F`` (PEM, subspace): the same
polynomial form, which every downstream stage reads.

Automatic choice (``identification.estimator = "auto"``)
--------------------------------------------------------
0. *Integrating or unstable plant*: when the least-squares ARX model of a recording has a pole
   of modulus ``>=`` :data:`UNSTABLE_RADIUS`, least squares is kept in open loop: the B/F
   estimators enforce a stable F and a simulation fit of such a model means little. In closed
   loop with an integrating plant (every such pole of modulus ``<= 1/UNSTABLE_RADIUS``) least
   squares is biased (the controller feeds the sensor noise back into u), so the closed-loop
   estimators are compared instead, the B/F ones with the integrator fixed in F
   (:func:`identification.pem.fit_integrating`; ``bj`` then is the direct PEM with a noise
   model, ``two_stage`` has an integrating second stage), their structure by
   :func:`refine_integrating_structure`, their delay from the closed-loop loss scan
   (:func:`identification.delay.closed_loop_delay_interval`), and they are scored by the
   held-out fit of the output increments over ``N/40`` samples (:func:`increment_fit`: an
   integrating model's simulation fit is ill-posed), with the rule of step 4
   (:func:`_choose_integrating_closed_loop`).
1. *Feedback*: each recording is tested (:func:`identification.feedback.detect_feedback`); a
   recorded reference marks a closed-loop experiment too. Open loop: the candidates are the
   registered estimators marked ``open_loop``; closed loop: those marked ``closed_loop``
   (consistent under feedback, the two-stage one only with a reference).
2. *Structure*: ARX least squares keeps the structure of the ARX order search. For the B/F
   estimators a structure is chosen among small ones (:func:`refine_structure`): under white
   sensor noise least squares inflates the order and invents dead time, B/F estimators do not.
3. *Held-out data*: every candidate is fitted on the estimation data and scored on data not
   used for fitting: the validation recording when given, otherwise the last
   :data:`HOLDOUT_FRACTION` of the recording (the candidates are then fitted on the first
   part). Scores: the simulation fit %, the whiteness of the candidate's own one-step
   prediction errors, and their cross-correlation with past inputs (a correlation with later
   inputs is feedback, not a model error).
4. *Rule*: least squares is scored first; when its residuals pass both tests on every
   recording it is chosen at once (the ARX noise model holds: least squares is then the
   efficient estimator, and nothing else is fitted). Otherwise candidates whose residuals
   pass both tests on every recording (their noise
   assumption holds) rank first, then by the mean held-out simulation fit; within
   :data:`SIMULATION_TIE` points of the best of its group the earlier (simpler) estimator of
   the registry wins (least squares first). The chosen one is refitted on all the data.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .arx import ArxModel, fit_arx, fit_arx_iv, settling_samples, stable_polynomial
from .errors import ConfigError, DesignerError
from .validation import fit_percent, residual_tests, simulate_compare

__all__ = ["Estimator", "REGISTRY", "register", "estimator_names", "CandidateScore", "EstimatorChoice",
           "score_model", "refine_structure", "choose_estimator", "HOLDOUT_FRACTION", "SIMULATION_TIE",
           "REFINE_NA_MAX", "AUTO"]

#: The automatic choice's name.
AUTO = "auto"
#: Final fraction of a recording held back for the comparison when no validation recording is given.
HOLDOUT_FRACTION = 0.3
#: Held-out simulation fits (percentage points) closer than this count as a tie, broken for
#: the simpler estimator (the fit's sampling spread on a few thousand samples is of this size).
SIMULATION_TIE = 1.0
#: Largest order of F searched by :func:`refine_structure`.
REFINE_NA_MAX = 4
#: BIC difference within which a structure of smaller delay is preferred (2: "not worth more
#: than a bare mention" on Kass & Raftery's scale).
DELAY_TIE = 2.0
#: Refined-IV iterations of the start, and residual evaluations of the output-error fit, used to
#: score a structure (the ranking, not the final estimate).
SCORING_ITERATIONS = 3
SCORING_NFEV = 40
#: Largest delay scanned by :func:`refine_structure` (samples).
REFINE_NK_MAX = 8
#: Pole modulus of the least-squares ARX model from which the plant is taken as integrating or
#: unstable (an integrator's estimate lies within ~1e-3 of 1; the slowest stable families here
#: have poles at 0.9945-0.9967 per sample).
UNSTABLE_RADIUS = 0.999
#: Relative size below which the initial-condition transient of a held-out residual is over.
TRANSIENT_RTOL = 1e-3
#: Lag of the output increments ``y(k) − y(k − s)`` that score integrating candidates, as a
#: fraction of the held-out record (``s = N/40``: 50 samples of a 2000-sample record; long enough
#: that the increments rise above white sensor noise, whose increments have std ``√2 σ`` at any s).
INCREMENT_FRACTION = 1.0 / 40.0
#: |F(1)| / ‖F‖₁ below which a B/F model carries an exact integrator (fit_integrating: rounding).
INTEGRATOR_RTOL = 1e-12
#: Orders of F (integrator included) scanned for an integrating plant in closed loop.
INTEGRATING_NA_MAX = 3


@dataclass(frozen=True)
class Estimator:
    """One estimator of the registry.

    Attributes
    ----------
    name : str
        What ``identification.estimator`` names it.
    fit : callable
        ``fit(u, y, *, na, nb, nk, dt, estimate_offset, reference=None) -> ArxModel``.
    description : str
        One line for the artifacts and the docs.
    noise : str
        The noise assumption under which it is consistent.
    open_loop, closed_loop : bool
        Whether the automatic choice tries it on open-loop / closed-loop recordings.
    needs_reference : bool
        Whether it needs a recorded reference.
    bf_structure : bool
        Whether its structure is chosen by :func:`refine_structure` (B/F estimators) rather
        than by the ARX order search.
    """

    name: str
    fit: Callable[..., ArxModel]
    description: str
    noise: str
    open_loop: bool = True
    closed_loop: bool = False
    needs_reference: bool = False
    bf_structure: bool = True


#: name -> Estimator, in the order of preference on ties (simplest first).
REGISTRY: dict[str, Estimator] = {}


def register(estimator: Estimator) -> Estimator:
    """Add (or replace) an estimator of the registry; returns it."""
    if not isinstance(estimator, Estimator):
        raise TypeError(f"register: expected an Estimator, got {type(estimator).__name__}")
    if estimator.name == AUTO:
        raise ConfigError(f"register: the name {AUTO!r} is the automatic choice")
    REGISTRY[estimator.name] = estimator
    return estimator


def estimator_names(*, with_auto: bool = True) -> tuple[str, ...]:
    """Valid values of ``identification.estimator``."""
    return ((AUTO,) if with_auto else ()) + tuple(REGISTRY)


def _ls(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None):
    return fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)


def _iv(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None):
    return fit_arx_iv(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)


def _oe(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None, integrating=False):
    from .pem import fit_integrating, fit_oe

    if integrating:
        return fit_integrating(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)
    return fit_oe(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)


def _subspace(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None):
    from .subspace import fit_subspace

    return fit_subspace(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset,
                        reference=reference)


def _bj(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None, integrating=False):
    from .pem import fit_bj, fit_integrating

    if integrating:
        return fit_integrating(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, nc=1, nd=1)
    return fit_bj(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)


def _two_stage(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None, integrating=False):
    from .feedback import fit_two_stage

    return fit_two_stage(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset,
                         reference=reference, integrating=integrating)


#: Estimators whose fit takes ``integrating=True`` (F = (1 − q⁻¹) F̃,
#: :func:`identification.pem.fit_integrating`).
INTEGRATING_FITS = ("oe", "bj", "two_stage")


register(Estimator("ls", _ls, "ARX least squares (the thesis's method)", "equation error (noise 1/A)",
                   open_loop=True, closed_loop=True, bf_structure=False))
register(Estimator("iv", _iv, "refined instrumental variables (SRIV) of B/A", "any noise independent of u",
                   open_loop=True, closed_loop=False))
register(Estimator("oe", _oe, "output-error prediction-error method, B/F", "white output (sensor) noise",
                   open_loop=True, closed_loop=False))
register(Estimator("subspace", _subspace, "PO-MOESP subspace state space, as B/F",
                   "any noise independent of u (no parameter covariance)", open_loop=True, closed_loop=False))
register(Estimator("bj", _bj, "Box-Jenkins prediction-error method, B/F with noise model C/D",
                   "noise C/D e (first order)", open_loop=False, closed_loop=True))
register(Estimator("two_stage", _two_stage, "two-stage closed-loop method: u = S r, then OE on S r",
                   "any noise (the reference is the instrument)", open_loop=False, closed_loop=True,
                   needs_reference=True))


# ---------------------------------------------------------------------------------------
# scoring
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CandidateScore:
    """One candidate estimator scored on held-out data of one recording."""

    method: str
    na: int
    nb: int
    nk: int
    simulation_percent: float
    whiteness_ok: bool
    cross_ok: bool
    error: str | None = None
    increment_percent: float | None = None

    @property
    def consistent(self) -> bool:
        """Its residuals pass both tests: the noise assumption of the estimator holds."""
        return bool(self.error is None and self.whiteness_ok and self.cross_ok)

    def to_dict(self) -> dict:
        return {"method": self.method, "na": self.na, "nb": self.nb, "nk": self.nk,
                "simulation_percent": self.simulation_percent, "whiteness_ok": self.whiteness_ok,
                "cross_ok": self.cross_ok, "error": self.error,
                **({} if self.increment_percent is None else {"increment_percent": self.increment_percent})}


def _residuals_start(model: ArxModel, n: int) -> int:
    k0 = max(model.na, model.nk + model.nb - 1)
    if model.estimator == "ls":
        return k0
    return k0 + settling_samples(stable_polynomial(model.A_poly), limit=n // 4, rtol=TRANSIENT_RTOL)


def held_out_residuals(model: ArxModel, u, y) -> tuple[np.ndarray, int]:
    """The model's own one-step prediction errors on data it was not fitted to, and the first
    sample after the initial-condition transient.

    ARX (``ls``, ``iv``): the equation error ``A y − B u − c``. B/F models: the output error
    ``y − (B u + c)/F`` simulated from rest, filtered by ``D/C`` when there is a noise model
    (:func:`identification.pem.prediction_errors`); the start-up transient (settling of
    ``1/F`` to :data:`TRANSIENT_RTOL`) is left out. A B/F model with an exact integrator
    (:func:`identification.pem.fit_integrating`) is simulated from the least-squares initial
    state instead (its initial level would never decay from rest).
    """
    from .pem import prediction_errors

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if model.estimator not in ("ls", "iv") and _exact_integrator(model):
        # an integrating B/F fit (identification.pem.fit_integrating): from rest its initial
        # level would never decay; the simulation starts from the least-squares initial state
        return _integrating_output_error(model, u, y), max(model.na, model.nk + model.nb - 1)
    if model.estimator in ("ls", "iv"):
        e = prediction_errors(model, u, y)
    else:
        # from rest (deviation variables), as the fit: initial conditions taken from noisy
        # outputs would excite the slow modes of an oversampled model far above the noise
        e = prediction_errors(model, u, y)
    return e, _residuals_start(model, y.size)


def _exact_integrator(model: ArxModel) -> bool:
    """F(1) = 0 to rounding: the integrator of :func:`identification.pem.fit_integrating`."""
    F = model.A_poly
    return bool(F.size > 1 and abs(np.sum(F)) <= INTEGRATOR_RTOL * np.sum(np.abs(F)))


def _integrating_output_error(model: ArxModel, u, y) -> np.ndarray:
    """``y − ŷ`` with ŷ the simulation from the least-squares initial state
    (:func:`~identification.validation.simulate_compare`), filtered by ``D/C`` with a noise model."""
    from scipy.signal import lfilter

    with np.errstate(over="ignore", invalid="ignore"):
        e = y - simulate_compare(model, u, y)
        nm = model.noise_model
        return e if nm is None else lfilter(nm.D_poly, nm.C_poly, e)


def score_model(model: ArxModel, u, y, *, method: str | None = None) -> CandidateScore:
    """Held-out scores of a fitted model (module docstring, step 3).

    The cross-correlation test uses the lags at which the input leads the residual (``>= 0``).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    k0 = max(model.na, model.nk + model.nb - 1)
    sim = simulate_compare(model, u, y)
    pct = fit_percent(y[k0:], sim[k0:])
    e, s = held_out_residuals(model, u, y)
    with np.errstate(over="ignore", invalid="ignore"):
        ok = np.all(np.isfinite(e[s:])) and e.size - s > 10
    if not ok:
        return CandidateScore(method or model.estimator, model.na, model.nb, model.nk, pct, False, False,
                              "the model's residuals diverge on the held-out data")
    t = residual_tests(e[s:], u[s:])
    # only past inputs (lags >= 0) reveal unmodelled dynamics; a correlation with later inputs
    # is feedback (even when too weak for the feedback test), not a fault of the model
    from .validation import _within_band

    cross = _within_band(t.cross_correlation[t.cross_lags >= 0], t.bound)
    return CandidateScore(method or model.estimator, model.na, model.nb, model.nk, float(pct),
                          bool(t.autocorrelation_ok), bool(cross))


def increment_lag(n: int) -> int:
    """The lag ``s`` of the output increments scoring integrating candidates (:data:`INCREMENT_FRACTION`)."""
    return max(1, int(round(n * INCREMENT_FRACTION)))


def increment_fit(model: ArxModel, u, y) -> float:
    """Fit % of the model's ``s``-sample output increments ``y(k) − y(k − s)`` (means removed).

    An integrating model's simulation fit is ill-posed: an error of the initial level never
    decays, and a small error of the input balance grows into a ramp. The increments of the
    simulation (:func:`identification.validation.simulate_compare`, initial state by least
    squares) do not see the level, and with their mean removed not the ramp either; what is
    left is the model's dynamics over ``s`` samples (:func:`increment_lag`), compared with the
    measured increments by :func:`~identification.validation.fit_percent`.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    s = increment_lag(y.size)
    k0 = max(model.na, model.nk + model.nb - 1)
    sim = simulate_compare(model, u, y)
    dy = (y[s:] - y[:-s])[k0:]
    ds = (sim[s:] - sim[:-s])[k0:]
    if dy.size < 2 or not np.all(np.isfinite(ds)):
        return float("-inf")
    return float(fit_percent(dy - dy.mean(), ds - ds.mean()))


def score_integrating(model: ArxModel, u, y, *, method: str | None = None) -> CandidateScore:
    """Held-out scores of a model of an integrating plant (:func:`choose_estimator`, closed loop).

    The ranking score is :func:`increment_fit` (``increment_percent``); the simulation fit is
    kept for the table. Residuals: least squares its equation error; a B/F model the output
    error of the least-squares-initialized simulation (the level is then not a residual),
    filtered by ``D/C`` when it has a noise model. The cross-correlation test uses the lags at
    which the input leads the residual by at least one sample (closed loop: at lag 0 the input
    holds the controller's same-sample reaction to the noise of the output).
    """
    from .pem import prediction_errors
    from .validation import _within_band

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    k0 = max(model.na, model.nk + model.nb - 1)
    sim = simulate_compare(model, u, y)
    pct = fit_percent(y[k0:], sim[k0:])
    inc = increment_fit(model, u, y)
    with np.errstate(over="ignore", invalid="ignore"):
        if model.estimator in ("ls", "iv"):
            e = prediction_errors(model, u, y)
        else:
            e = _integrating_output_error(model, u, y)
        ok = np.all(np.isfinite(e[k0:])) and e.size - k0 > 10
    if not ok or not np.isfinite(inc):
        return CandidateScore(method or model.estimator, model.na, model.nb, model.nk, pct, False, False,
                              "the model's residuals diverge on the held-out data", increment_percent=inc)
    t = residual_tests(e[k0:], u[k0:])
    # closed loop: lags >= 1 only; at lag 0 u(k) holds the controller's reaction to the noise of y(k)
    cross = _within_band(t.cross_correlation[t.cross_lags >= 1], t.bound)
    return CandidateScore(method or model.estimator, model.na, model.nb, model.nk, float(pct),
                          bool(t.autocorrelation_ok), bool(cross), increment_percent=float(inc))


# ---------------------------------------------------------------------------------------
# structure of the B/F estimators
# ---------------------------------------------------------------------------------------
def _simulation_bic(u, y, na, nb, nk, dt, offset) -> float:
    """BIC of the output-error criterion of one structure (inf on failure): the OE fit, started
    from a short refined IV (IV alone is erratic on over-parametrized structures)."""
    from .pem import fit_oe

    try:
        try:
            start = fit_arx_iv(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset,
                               iterations=SCORING_ITERATIONS)
        except DesignerError:
            start = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset)
        m = fit_oe(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset, start=start,
                   max_nfev=SCORING_NFEV)
    except DesignerError:
        return np.inf
    F = m.A_poly
    if F.size > 1 and np.any(np.abs(np.roots(F)) >= 1.0):
        return np.inf
    k0 = max(na, nk + nb - 1) + settling_samples(F, limit=y.size // 4, rtol=TRANSIENT_RTOL)
    from scipy.signal import lfilter

    w = lfilter([1.0], F, lfilter(m.B_poly, [1.0], u) + m.offset)
    e = y[k0:] - w[k0:]
    N = e.size
    V = float(e @ e)
    if not (np.isfinite(V) and V > 0 and N > 0):
        return np.inf
    p = na + nb + int(offset)
    return float(N * np.log(V / N) + p * np.log(N))


def _smallest_delay(rows) -> tuple[int, int, int]:
    """The best-scoring structure among those of the smallest delay ``nk >= 1`` that scores
    within :data:`DELAY_TIE` of the best; ``nk = 0`` (direct feedthrough: a logger that samples
    after actuating) only when it beats every ``nk >= 1`` by more than that."""
    best = min(v for _, v in rows)
    pos = [r for r in rows if r[0][2] >= 1]
    if pos and min(v for _, v in pos) <= best + DELAY_TIE:
        best_pos = min(v for _, v in pos)
        near = [r for r in pos if r[1] <= best_pos + DELAY_TIE]
        k = min(r[0][2] for r in near)
        return min((r for r in near if r[0][2] == k), key=lambda r: r[1])[0]
    return min(rows, key=lambda r: r[1])[0]


@dataclass(frozen=True)
class StructureSearch:
    """Result of :func:`refine_structure`: the chosen B/F structure and the scored table."""

    selected: tuple[int, int, int]
    proposal: tuple[int, int, int]
    table: tuple[tuple[tuple[int, int, int], float], ...]

    def to_dict(self) -> dict:
        na, nb, nk = self.selected
        return {"criterion": "bic of the simulation (output) error of OE fits on the first recording",
                "proposal": dict(zip(("na", "nb", "nk"), self.proposal, strict=True)),
                "selected": {"na": na, "nb": nb, "nk": nk},
                "candidates": [{"na": s[0], "nb": s[1], "nk": s[2], "score": v}
                               for s, v in sorted(self.table, key=lambda r: r[1])]}


def refine_structure(datasets: Sequence[tuple], proposal, *, estimate_offset: bool = False,
                     na_max: int = 10, nb_max: int = 10) -> StructureSearch:
    """A small B/F structure for every recording, scored by the simulation error.

    Under white sensor noise the ARX order search inflates the order and the delay (the
    equation error is then coloured); an output-error criterion does not. Scored: ``nb = na``
    for ``na = 1 … min(proposal na,`` :data:`REFINE_NA_MAX` ``)`` and every delay
    ``nk = 0 … min(proposal nk,`` :data:`REFINE_NK_MAX` ``)``, then one more B coefficient at
    the chosen order (at its delay and one less), each by ``N ln(V/N) + p ln N`` of its
    output-error fit's simulation error on the first recording (the structure is common to the
    family; scoring one recording bounds the cost). Among the structures within
    :data:`DELAY_TIE` of the best score, those of the smallest delay are kept (noise must not
    add dead time; ``nk = 0``, direct feedthrough, only when clearly better), and the best of
    them is chosen (:func:`_smallest_delay`). Cost: at most ``4 (REFINE_NK_MAX + 1) + 2``
    short output-error fits.

    Parameters
    ----------
    datasets : sequence of (u, y, dt)
    proposal : (int, int, int)
        The ARX order search's structure.
    estimate_offset : bool
    na_max, nb_max : int
        Grid bounds of the order search.
    """
    pna, pnb, pnk = (int(v) for v in proposal)

    scored = datasets[:1]  # the structure is common: scored on the first recording (bounded cost)

    def total(na, nb, nk):
        return float(sum(_simulation_bic(u, y, na, nb, nk, dt, estimate_offset) for u, y, dt in scored))

    table = [((na, na, nk), total(na, na, nk))
             for na in range(1, max(1, min(pna, na_max, nb_max, REFINE_NA_MAX)) + 1)
             for nk in range(0, min(pnk, REFINE_NK_MAX) + 1)]
    finite = [t for t in table if np.isfinite(t[1])]
    if finite:  # one more B coefficient at the chosen order and delay
        na0, _, nk0 = _smallest_delay(finite)
        if na0 + 1 <= nb_max:
            table.append(((na0, na0 + 1, nk0), total(na0, na0 + 1, nk0)))
        if nk0 >= 1 and na0 + 1 <= nb_max:
            table.append(((na0, na0 + 1, nk0 - 1), total(na0, na0 + 1, nk0 - 1)))
    finite = [t for t in table if np.isfinite(t[1])]
    sel = _smallest_delay(finite) if finite else (pna, pnb, pnk)
    return StructureSearch(selected=sel, proposal=(pna, pnb, pnk), table=tuple(table))


# ---------------------------------------------------------------------------------------
# the automatic choice
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EstimatorChoice:
    """Result of :func:`choose_estimator` (one for a family of recordings).

    Attributes
    ----------
    method : str
        The chosen estimator.
    structure : (int, int, int)
        Its (na, nb, nk).
    reason : str
    requested : str
        What the configuration asked for (``"auto"`` or a name).
    candidates : tuple of tuple of CandidateScore
        Per recording, every candidate's held-out scores.
    feedback : tuple of FeedbackTest
        Per recording.
    holdout : str
        What the held-out data were.
    structure_search : StructureSearch or None
    """

    method: str
    structure: tuple[int, int, int]
    reason: str
    requested: str
    candidates: tuple[tuple[CandidateScore, ...], ...] = ()
    feedback: tuple = ()
    holdout: str = ""
    structure_search: StructureSearch | None = None
    closed_loop_method: str = field(default="")
    integrating: bool = False
    delays: tuple = ()

    def entry(self, i: int) -> dict:
        """``models[i].estimator`` of recording ``i``."""
        na, nb, nk = self.structure
        return {"method": self.method, "requested": self.requested, "reason": self.reason,
                "structure": {"na": na, "nb": nb, "nk": nk},
                "holdout": self.holdout,
                "candidates": [c.to_dict() for c in (self.candidates[i] if self.candidates else ())],
                "structure_search": (None if self.structure_search is None
                                     else self.structure_search.to_dict()),
                **({} if not self.delays else
                   {"delay_interval": None if self.delays[i] is None else self.delays[i].to_dict()}),
                **({"integrating": True} if self.integrating else {})}

    def closed_loop_entry(self, i: int) -> dict:
        """``models[i].closed_loop`` of recording ``i``."""
        fb = self.feedback[i] if self.feedback else None
        detected = bool(fb is not None and fb.detected)
        with_ref = bool(fb is not None and fb.reference)
        est = REGISTRY.get(self.method)
        if detected or with_ref:
            consistent = bool(est is not None and est.closed_loop)
            method = (f"{self.method}: " + ("consistent under feedback" if consistent else
                                             "NOT consistent under feedback (no closed-loop candidate "
                                             "was usable)"))
            if not detected:
                method += (" (a closed-loop experiment: a reference was recorded; the feedback test did "
                           "not fire)")
        else:
            method = f"{self.method}: open-loop recording"
        return {"detected": detected, "evidence": None if fb is None else fb.evidence(), "method": method,
                "reference_given": with_ref}


def _unstable_arx(datasets, proposal, offset, labels, radii=None) -> str:
    """Names of the recordings whose least-squares ARX model at ``proposal`` is integrating or
    unstable (:data:`UNSTABLE_RADIUS`); ``radii`` (a list) receives their largest pole moduli."""
    na, nb, nk = proposal
    bad = []
    for i, (u, y, dt) in enumerate(datasets):
        try:
            m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset)
        except DesignerError:
            continue
        rad = float(np.max(np.abs(np.roots(m.A_poly)))) if na else 0.0
        if na and rad >= UNSTABLE_RADIUS:
            bad.append(f"'{labels[i]}'")
            if radii is not None:
                radii.append(rad)
    return ", ".join(bad)


def _split(u, y, r, frac):
    n = u.size
    cut = int(round(n * (1 - frac)))
    rr = (None, None) if r is None else (r[:cut], r[cut:])
    return (u[:cut], y[:cut], rr[0]), (u[cut:], y[cut:], rr[1])


def choose_estimator(
    datasets: Sequence[tuple],
    *,
    proposal,
    requested: str = AUTO,
    estimate_offset: bool = False,
    validation: Sequence[tuple] | None = None,
    references: Sequence | None = None,
    fixed_structure: bool = False,
    na_max: int = 10,
    nb_max: int = 10,
    labels: Sequence[str] | None = None,
) -> EstimatorChoice:
    """Choose the estimator (and the structure of B/F estimators) for a family (module docstring).

    Parameters
    ----------
    datasets : sequence of (u, y, dt)
        Estimation data of each recording (operating point removed).
    proposal : (int, int, int)
        The ARX order search's (or the user's) structure.
    requested : str
        ``"auto"`` or an estimator name: a name skips the comparison (the structure is still
        refined for B/F estimators unless ``fixed_structure``).
    estimate_offset : bool
    validation : sequence of (u_val, y_val) or (None, None), optional
        Validation data per recording; otherwise the last :data:`HOLDOUT_FRACTION` is held back.
    references : sequence of ndarray or None, optional
        Recorded reference per recording (estimation data).
    fixed_structure : bool
        The user fixed (na, nb, nk): no structure search.
    na_max, nb_max : int
    labels : sequence of str, optional
        Recording names for the reason.

    Returns
    -------
    EstimatorChoice
    """
    from .feedback import detect_feedback

    if requested != AUTO and requested not in REGISTRY:
        raise ConfigError(f"identification.estimator: expected one of {', '.join(estimator_names())}, "
                          f"got {requested!r}")
    n = len(datasets)
    refs = list(references) if references is not None else [None] * n
    vals = list(validation) if validation is not None else [(None, None)] * n
    proposal = tuple(int(v) for v in proposal)
    fb = []
    for (u, y, dt), r in zip(datasets, refs, strict=True):
        # tested at the structure's delay (at most 1) and, when that does not fire, at the other
        # of 0 and 1: the delay grid of identification.io tests both, and the two must agree
        test = None
        for nk_t in dict.fromkeys((min(proposal[2], 1), 1 - min(proposal[2], 1))):
            try:
                t = detect_feedback(u, y, dt=dt, nk=nk_t, reference=r, estimate_offset=estimate_offset)
            except DesignerError:
                continue
            if test is None or (t.detected and not test.detected):
                test = t
            if test.detected:
                break
        fb.append(test)
    has_ref = all(r is not None for r in refs)
    # a recorded reference means a closed-loop experiment, detected or not
    closed = any(t is not None and t.detected for t in fb) or has_ref
    lab = list(labels) if labels is not None else [f"recording {i + 1}" for i in range(n)]
    radii: list[float] = []
    unstable = _unstable_arx(datasets, proposal, estimate_offset, lab, radii)
    if closed and not unstable:
        # under feedback least squares at a small structure pulls an integrator inside the unit
        # circle (the sensor noise fed back through the controller); a long ARX model does not
        from .feedback import DETECTION_ORDER

        long_radii: list[float] = []
        long = _unstable_arx(datasets, (*DETECTION_ORDER, max(1, proposal[2])), estimate_offset, lab,
                             long_radii)
        if long and max(long_radii) <= 1.0 / UNSTABLE_RADIUS:
            unstable, radii = long, long_radii
    # integrating (not unstable): every such pole within the band UNSTABLE_RADIUS .. 1/UNSTABLE_RADIUS
    integrating = bool(unstable) and max(radii) <= 1.0 / UNSTABLE_RADIUS
    if requested != AUTO:
        est = REGISTRY[requested]
        if est.needs_reference and not has_ref:
            raise ConfigError(f"identification.estimator: {requested!r} needs a reference column in "
                              "every recording (columns.reference)")
        search = None
        structure = proposal
        integ = bool(closed and integrating and requested in INTEGRATING_FITS)
        if est.bf_structure and not fixed_structure:
            if integ:
                search = refine_integrating_structure(datasets, estimate_offset=estimate_offset)
            else:
                search = refine_structure(datasets, proposal, estimate_offset=estimate_offset, na_max=na_max,
                                          nb_max=nb_max)
            structure = search.selected
        reason = f"configured (identification.estimator = {requested!r})"
        if integ:
            reason += ("; closed loop with an integrating plant: F carries the integrator (1 - q^-1) "
                       "(identification.pem.fit_integrating)")
        if closed and not est.closed_loop:
            reason += "; feedback was detected, and this estimator is not consistent in closed loop"
        return EstimatorChoice(requested, structure, reason, requested, feedback=tuple(fb),
                               structure_search=search, integrating=integ)
    names = [e.name for e in REGISTRY.values()
             if (e.closed_loop if closed else e.open_loop) and (has_ref or not e.needs_reference)]
    if unstable and closed and integrating:
        return _choose_integrating_closed_loop(datasets, vals, refs, fb, names, proposal, estimate_offset,
                                               fixed_structure, unstable)
    if unstable:
        # B/F estimators simulate the model and enforce a stable F: not for an unstable plant
        reason = (f"the ARX model of {unstable} is integrating or unstable (a pole of modulus "
                  f">= {UNSTABLE_RADIUS}): the B/F estimators (output error, IV, Box-Jenkins) "
                  "enforce a stable F and a simulation fit of such a model means little; least "
                  "squares (one-step prediction) is kept")
        return EstimatorChoice("ls", proposal, reason, AUTO, feedback=tuple(fb), holdout="not used")
    fits, tests, holdout = _holdout(datasets, vals, refs)
    if names and names[0] == "ls":
        # least squares first: when its residuals pass both tests on the held-out data of every
        # recording, the ARX noise model holds, least squares is then the efficient estimator,
        # and the others are not fitted (the cost of the comparison is paid only when needed)
        ls_row = [_fit_and_score("ls", proposal, f, t, estimate_offset)
                  for f, t in zip(fits, tests, strict=True)]
        if all(c.consistent for c in ls_row):
            fitp = ", ".join(f"{c.simulation_percent:.1f} %" for c in ls_row)
            reason = (f"{'closed-loop (feedback detected)' if closed else 'open-loop'} data; ls's "
                      "residuals are white and independent of the input on the held-out data of "
                      f"every recording (held-out simulation fit {fitp}): the ARX noise model holds "
                      "and least squares is its efficient estimator, so the others were not fitted")
            return EstimatorChoice("ls", proposal, reason, AUTO, candidates=tuple((c,) for c in ls_row),
                                   feedback=tuple(fb), holdout=holdout)
    search = None
    if not fixed_structure and any(REGISTRY[m].bf_structure for m in names):
        search = refine_structure([(u, y, dt) for u, y, _, dt in fits], proposal,
                                  estimate_offset=estimate_offset, na_max=na_max, nb_max=nb_max)
    structures = {m: (search.selected if (search is not None and REGISTRY[m].bf_structure) else proposal)
                  for m in names}
    table = [[_fit_and_score(m, structures[m], f, t, estimate_offset) for m in names]
             for f, t in zip(fits, tests, strict=True)]
    method, reason = _rank(names, table, closed)
    return EstimatorChoice(method, structures[method], reason, AUTO,
                           candidates=tuple(tuple(r) for r in table), feedback=tuple(fb), holdout=holdout,
                           structure_search=search)


def _fit_and_score(method, structure, fit_data, test_data, offset) -> CandidateScore:
    """Fit ``method`` on ``fit_data = (u, y, r, dt)``, score it on ``test_data = (u, y)``."""
    u, y, r, dt = fit_data
    na, nb, nk = structure
    try:
        model = REGISTRY[method].fit(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset, reference=r)
        return score_model(model, *test_data, method=method)
    except DesignerError as exc:
        return CandidateScore(method, na, nb, nk, float("-inf"), False, False, str(exc))


def _rank(names, table, closed, *, key: str = "simulation",
          score_name: str = "held-out simulation fit") -> tuple[str, str]:
    """The choice rule (module docstring, step 4) and its reason; ``key`` ``"increment"`` ranks by
    :attr:`CandidateScore.increment_percent` (integrating plants)."""
    stats = {}
    for j, m in enumerate(names):
        scores = [row[j] for row in table]
        sims = [(s.increment_percent if s.increment_percent is not None else float("-inf"))
                if key == "increment" else s.simulation_percent for s in scores]
        mean = float(np.mean(sims)) if all(np.isfinite(sims)) else float("-inf")
        stats[m] = (all(s.consistent for s in scores), mean, all(s.error is None for s in scores))
    usable = [m for m in names if stats[m][2]] or list(names)
    group = [m for m in usable if stats[m][0]]
    consistent = bool(group)
    if not group:
        group = usable
    best = max(stats[m][1] for m in group)
    chosen = next(m for m in group if stats[m][1] >= best - SIMULATION_TIE)  # registry order: simplest first
    loop = "closed-loop (feedback detected)" if closed else "open-loop"
    fits = ", ".join(f"{m} {stats[m][1]:.1f} %" for m in names)
    if consistent:
        reason = (f"{loop} data; {chosen}'s residuals are white and independent of the input on the "
                  f"held-out data of every recording")
        others = [m for m in names if m not in group]
        if others:
            reason += f" (not so for {', '.join(others)})"
    else:
        reason = (f"{loop} data; no candidate's residuals pass both tests on every recording, so the "
                  f"best {score_name} decides")
    reason += f"; {score_name} (mean): {fits}"
    if chosen != max(group, key=lambda m: stats[m][1]):
        reason += f"; within {SIMULATION_TIE} points of the best, the simpler estimator is kept"
    return chosen, reason



# ---------------------------------------------------------------------------------------
# integrating plants in closed loop
# ---------------------------------------------------------------------------------------
def _holdout(datasets, vals, refs):
    """``(fits, tests, description)``: the fit data ``(u, y, r, dt)`` and held-out ``(u, y)``."""
    use_val = all(v[0] is not None for v in vals)
    fits, tests = [], []
    for (u, y, dt), (uv, yv), r in zip(datasets, vals, refs, strict=True):
        if use_val:
            fits.append((u, y, r, dt))
            tests.append((uv, yv))
        else:
            (uf, yf, rf), (ut, yt, _) = _split(np.asarray(u), np.asarray(y),
                                                None if r is None else np.asarray(r), HOLDOUT_FRACTION)
            fits.append((uf, yf, rf, dt))
            tests.append((ut, yt))
    holdout = ("the validation recordings" if use_val else
               f"the last {HOLDOUT_FRACTION:.0%} of each recording (the candidates fitted on the rest)")
    return fits, tests, holdout


def _integrating_bic(u, y, na, nb, nk, dt, offset, losses=None) -> float:
    """BIC ``N ln(V/N) + p ln N`` of the integrating output-error fit (inf on failure); the
    loss is recorded in ``losses[(na, nb, nk)]``."""
    from .pem import fit_integrating

    try:
        m = fit_integrating(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset, max_nfev=SCORING_NFEV)
    except DesignerError:
        return np.inf
    N, V = m.n_samples, m.loss
    if losses is not None:
        losses[(na, nb, nk)] = (float(V), int(N))
    if not (np.isfinite(V) and V > 0 and N > 0):
        return np.inf
    p = (na - 1) + nb + int(offset) + 1
    return float(N * np.log(V / N) + p * np.log(N))


def refine_integrating_structure(datasets: Sequence[tuple], *, estimate_offset: bool = False,
                                 losses: dict | None = None) -> StructureSearch:
    """A small integrating B/F structure for closed-loop data of an integrating plant.

    Scored on the first recording (the structure is common; bounded cost): ``nb = na`` for
    ``na = 1 …`` :data:`INTEGRATING_NA_MAX` (F includes the integrator) and ``nk = 1 …``
    :data:`REFINE_NK_MAX` (``nk = 0`` is the controller's same-sample reaction under feedback,
    :mod:`identification.delay`), each by the BIC of its integrating output-error fit
    (:func:`identification.pem.fit_integrating`: direct PEM, consistent under feedback with white
    sensor noise). Chosen by :func:`_smallest_delay`. Cost: ``3 × 8`` short fits.
    """
    u, y, dt = datasets[0][:3]
    table = [((na, na, nk), _integrating_bic(u, y, na, na, nk, dt, estimate_offset, losses))
             for na in range(1, INTEGRATING_NA_MAX + 1) for nk in range(1, REFINE_NK_MAX + 1)]
    finite = [t for t in table if np.isfinite(t[1])]
    sel = _smallest_delay(finite) if finite else (2, 2, 1)
    return StructureSearch(selected=sel, proposal=sel, table=tuple(table))


def _choose_integrating_closed_loop(datasets, vals, refs, fb, names, proposal, offset, fixed_structure,
                                    unstable) -> EstimatorChoice:
    """The automatic choice for closed-loop recordings of an integrating plant.

    Candidates: the closed-loop estimators (``names``), the B/F ones with the integrator in F
    (:data:`INTEGRATING_FITS`), least squares at the order search's structure. Structure of the
    B/F ones: :func:`refine_integrating_structure` (unless fixed), then per recording the delay
    interval of :func:`identification.delay.closed_loop_delay_interval` at that (na, nb); the
    delay used is the smallest one inside every recording's interval (the largest lower end),
    or the structure search's when the intervals do not overlap. Scores on held-out data:
    :func:`score_integrating`, ranked by the increment fit (:func:`increment_fit`) with the
    rule of :func:`_rank`.
    """
    from .delay import closed_loop_delay_interval

    fits, tests, holdout = _holdout(datasets, vals, refs)
    losses: dict = {}
    search = None
    if fixed_structure:
        bf = proposal
    else:
        search = refine_integrating_structure([(u, y, dt) for u, y, _, dt in fits], estimate_offset=offset,
                                              losses=losses)
        bf = search.selected
    na, nb, nk_bic = bf
    delays = []
    for i, (u, y, dt) in enumerate(datasets):
        # the first recording's structure scan reused when it ran on the same data
        known = ({k[2]: v for k, v in losses.items() if k[:2] == (na, nb)}
                 if (i == 0 and fits[0][0] is u) else None)
        delays.append(closed_loop_delay_interval(u, y, dt=dt, na=na, nb=nb, estimate_offset=offset,
                                                 integrating=True, losses=known))
    known = [d for d in delays if d is not None]
    delay_note = ""
    if not fixed_structure and known:
        lo, hi = max(d.nk_low for d in known), min(d.nk_high for d in known)
        if lo <= hi:
            bf = (na, nb, lo)
            delay_note = (f"nk = {lo}: the smallest delay inside every recording's closed-loop delay "
                          f"interval ({', '.join(f'{d.nk_low}..{d.nk_high}' for d in known)})")
        else:
            delay_note = (f"nk = {nk_bic} (structure search): the recordings' closed-loop delay intervals "
                          f"({', '.join(f'{d.nk_low}..{d.nk_high}' for d in known)}) do not overlap")
    # under feedback nk = 0 is the controller's same-sample reaction (identification.delay)
    ls_structure = (proposal[0], proposal[1], max(1, proposal[2]))
    structures = {m: (bf if REGISTRY[m].bf_structure else ls_structure) for m in names}
    table = []
    for f, t in zip(fits, tests, strict=True):
        u, y, r, dt = f
        row = []
        for m in names:
            s_na, s_nb, s_nk = structures[m]
            kw = {"integrating": True} if m in INTEGRATING_FITS else {}
            try:
                model = REGISTRY[m].fit(u, y, na=s_na, nb=s_nb, nk=s_nk, dt=dt,
                                        estimate_offset=offset, reference=r, **kw)
                row.append(score_integrating(model, *t, method=m))
            except DesignerError as exc:
                row.append(CandidateScore(m, s_na, s_nb, s_nk, float("-inf"), False, False, str(exc)))
        table.append(row)
    lag = increment_lag(tests[0][1].size)
    method, reason = _rank(names, table, True, key="increment",
                           score_name=f"held-out fit of the {lag}-sample output increments")
    reason = (f"the ARX model of {unstable} is integrating (a pole of modulus >= {UNSTABLE_RADIUS}), "
              "recorded in closed loop: the candidates are the closed-loop estimators, the B/F ones with "
              "the integrator fixed in F; an integrating model's simulation fit is ill-posed (the initial "
              "level never decays, an input imbalance ramps), so they are scored by the fit of the "
              f"{lag}-sample increments y(k) - y(k-{lag}) of the simulation (means removed) on the held-out "
              "data; " + reason + (f"; {delay_note}" if delay_note else ""))
    return EstimatorChoice(method, structures[method], reason, AUTO,
                           candidates=tuple(tuple(r) for r in table), feedback=tuple(fb), holdout=holdout,
                           structure_search=search,
                           integrating=method in INTEGRATING_FITS, delays=tuple(delays))
