"""ARX order and delay selection over a grid of structures, per recording and jointly.

Every structure of a recording is scored on one common equation window from one
:class:`~identification.arx.LaggedProducts` Gram matrix (one pass over the data), so their
losses are comparable and scoring costs little more than one fit.

Criteria (``N`` equations, ``p`` parameters, ``V`` residual sum of squares):

* ``"aic"``:  ``N·ln(V/N) + 2p`` (Akaike)
* ``"bic"``:  ``N·ln(V/N) + p·ln N`` (Rissanen's MDL / Schwarz BIC); the default, since it is
  consistent: with enough data it does not over-fit.
* ``"validation"``: largest simulation fit % on the validation data (needs ``u_val, y_val``).

Scores are checked, not trusted
-------------------------------
The Gram (normal-equation) loss is accurate to about ``eps·cond(Φ)²`` relative, enough to rank
well-conditioned structures but not ill-conditioned ones. So (1) a structure whose scaled Gram
block has a relative eigenvalue below :data:`~identification.arx.GRAM_RTOL` is scored by QR
instead; (2) the leading candidates (the best :data:`VERIFY_TOP`, and every candidate within
:data:`VERIFY_MARGIN` of the best, at most :data:`VERIFY_MAX`) are re-scored exactly by QR
(:class:`~identification.arx.QRProducts`, one more pass) and ranked by their exact scores; (3) the
largest relative Gram-vs-QR loss difference seen among them, turned into a score error
``N·δ``, must be smaller than the gap to the best unverified candidate, otherwise every
structure is re-scored by QR. What was done is recorded in ``OrderSearch.scoring``.

Structures that the data do not determine (``ρ ≥ 1``, :mod:`identification.arx`) are listed
but never selected.

One structure for all recordings
--------------------------------
A polytope needs every operating condition identified with the same structure.
:func:`select_common_order` scores the same grid on every recording (each on its own data) and
ranks structures by the *sum* of the per-recording criteria (the joint criterion of independent
experiments), among the structures that contain every recording's own best structure: ``na ≥
na_i`` and the input lags ``nk … nk+nb−1`` covering ``nk_i … nk_i+nb_i−1``, so the common
structure is never smaller than what a recording needs. Recordings for which the common choice
is far from their own best (more than :data:`FAR_EXTRA_PARAMS` extra parameters) are reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .arx import (
    DETERMINATION_LIMIT,
    ArxModel,
    LaggedProducts,
    QRProducts,
    Solution,
    fit_arx,
    structure_columns,
)
from .errors import ConfigError, IdentificationError
from .validation import fit_percent, simulate_compare

__all__ = ["OrderCandidate", "OrderSearch", "JointCandidate", "JointOrderSearch", "select_order",
           "select_common_order", "check_grid", "CRITERIA", "MAX_NA", "MAX_NB", "MAX_NK",
           "MAX_SEARCH_FLOPS", "MIN_EQUATIONS_PER_PARAMETER"]

CRITERIA = ("bic", "aic", "validation")

#: Largest number of output lags identified (continuous conversion of higher orders is not
#: numerically meaningful: polynomial coefficients of degree > 40 carry no digits).
MAX_NA = 40
#: Largest number of input coefficients (long FIR-like models).
MAX_NB = 100
#: Largest input delay searched or fixed, samples.
MAX_NK = 200
#: Work budget of one order search (floating-point operations of the per-structure solves).
MAX_SEARCH_FLOPS = 2e9
#: Fewest equations per parameter of the largest structure of a grid (Ljung's rule of thumb).
MIN_EQUATIONS_PER_PARAMETER = 10
#: Leading candidates always re-scored exactly, and the score margin within which candidates
#: are re-scored too (criterion units; 10 is "very strong" evidence on the BIC scale).
VERIFY_TOP = 5
VERIFY_MARGIN = 10.0
VERIFY_MAX = 12
#: Extra parameters of the common structure over a recording's own best beyond which the
#: recording is reported as far from its own choice.
FAR_EXTRA_PARAMS = 2
#: Rows of a ranked table stored in an artifact.
MAX_ROWS = 30


@dataclass(frozen=True)
class OrderCandidate:
    """One structure of the grid with its scores (lower criterion is better)."""

    na: int
    nb: int
    nk: int
    n_params: int
    loss: float
    aic: float
    bic: float
    fit_percent: float | None
    determination: float = 0.0
    exact: bool = False

    @property
    def structure(self) -> tuple[int, int, int]:
        return (self.na, self.nb, self.nk)

    @property
    def determined(self) -> bool:
        return bool(self.determination < DETERMINATION_LIMIT)

    def to_dict(self) -> dict:
        return {
            "na": self.na,
            "nb": self.nb,
            "nk": self.nk,
            "n_params": self.n_params,
            "loss": self.loss,
            "aic": self.aic,
            "bic": self.bic,
            "fit_percent": self.fit_percent,
            "determination": self.determination,
            "determined": self.determined,
            "exact": self.exact,
        }


@dataclass(frozen=True)
class OrderSearch:
    """Result of :func:`select_order`: the ranked candidate table and the best model.

    ``best`` is the selected structure refitted on its own window (None when the search was
    run only to score, e.g. as part of a joint selection). ``scoring`` says how the scores were
    obtained and checked (module docstring).
    """

    criterion: str
    candidates: tuple[OrderCandidate, ...]
    best: ArxModel | None
    n_equations: int
    scoring: dict = field(default_factory=dict)

    @property
    def selected(self) -> tuple[int, int, int]:
        """The best determined structure of this recording."""
        return self.candidates[0].structure

    def candidate(self, structure) -> OrderCandidate | None:
        for c in self.candidates:
            if c.structure == tuple(structure):
                return c
        return None

    def to_dict(self, *, max_rows: int = MAX_ROWS) -> dict:
        na, nb, nk = self.selected
        return {
            "criterion": self.criterion,
            "n_structures": len(self.candidates),
            "n_equations": self.n_equations,
            "candidates": [c.to_dict() for c in self.candidates[:max_rows]],
            "selected": {"na": na, "nb": nb, "nk": nk},
            "scoring": dict(self.scoring),
        }


@dataclass(frozen=True)
class JointCandidate:
    """One structure scored on every recording: ``score`` is the sum of their criteria."""

    na: int
    nb: int
    nk: int
    n_params: int
    score: float
    scores: tuple[float, ...]
    covers: bool

    @property
    def structure(self) -> tuple[int, int, int]:
        return (self.na, self.nb, self.nk)

    def to_dict(self) -> dict:
        return {"na": self.na, "nb": self.nb, "nk": self.nk, "n_params": self.n_params,
                "score": self.score, "scores": list(self.scores), "covers_every_recording": self.covers}


@dataclass(frozen=True)
class JointOrderSearch:
    """Result of :func:`select_common_order`.

    Attributes
    ----------
    criterion : str
    labels : tuple of str
        Recording names, in the order of ``searches``.
    searches : tuple of OrderSearch
        Each recording's own search (its own table and best structure).
    candidates : tuple of JointCandidate
        Structures ranked by the summed criterion; covering structures first.
    selected : (int, int, int)
        The common (na, nb, nk).
    far : tuple of dict
        Recordings for which the common structure is far from their own best:
        ``{recording, own, extra_params, delta_score}``.
    """

    criterion: str
    labels: tuple[str, ...]
    searches: tuple[OrderSearch, ...]
    candidates: tuple[JointCandidate, ...]
    selected: tuple[int, int, int]
    far: tuple[dict, ...] = ()
    grid_rule: str | None = None

    def notes(self) -> list[str]:
        """One line per recording far from its own best (for the warnings)."""
        out = []
        for f in self.far:
            na, nb, nk = self.selected
            out.append(
                f"the common structure (na={na}, nb={nb}, nk={nk}) has {f['extra_params']} more "
                f"parameters than recording '{f['recording']}' needs by itself (its own best: "
                f"na={f['own'][0]}, nb={f['own'][1]}, nk={f['own'][2]}; {self.criterion} worse by "
                f"{f['delta_score']:.3g}): the other recordings require them")
        return out

    def to_dict(self, *, max_rows: int = MAX_ROWS) -> dict:
        na, nb, nk = self.selected
        return {
            "criterion": self.criterion,
            "rule": (f"sum of the per-recording {self.criterion} over a common grid, each on its own "
                     "data, among the structures containing every recording's own best"),
            "recordings": list(self.labels),
            "own": [dict(zip(("na", "nb", "nk"), s.selected, strict=True)) for s in self.searches],
            "selected": {"na": na, "nb": nb, "nk": nk},
            "n_structures": len(self.candidates),
            "candidates": [c.to_dict() for c in self.candidates[:max_rows]],
            "far": [dict(f, own=dict(zip(("na", "nb", "nk"), f["own"], strict=True))) for f in self.far],
            "grid_rule": self.grid_rule,
        }


# ---------------------------------------------------------------------------------------
# grid checks
# ---------------------------------------------------------------------------------------
def _grid(na_min, na_max, nb_min, nb_max, nk_min, nk_max):
    return [(na, nb, nk) for na in range(na_min, na_max + 1) for nb in range(nb_min, nb_max + 1)
            for nk in range(nk_min, nk_max + 1)]


def search_flops(*, na_min=1, na_max=10, nb_min=1, nb_max=10, nk_min=0, nk_max=3,
                 offset=True) -> float:
    """Estimated floating-point work of scoring a grid (per recording): ~10 p³ per structure."""
    na = np.arange(na_min, na_max + 1, dtype=float)
    nb = np.arange(nb_min, nb_max + 1, dtype=float)
    p = na[:, None] + nb[None, :] + float(offset)
    return float(10.0 * (nk_max - nk_min + 1) * np.sum(p**3))


def check_grid(n_samples: int, *, na_max: int, nb_max: int, nk_max: int, na_min: int = 1,
               nb_min: int = 1, nk_min: int = 0, offset: bool = True, label: str = "data",
               key_prefix: str = "identification.") -> None:
    """Refuse, before any work, an order-search grid that the data or the budget cannot carry.

    Checks, in order: integer bounds, a non-empty grid, at least
    :data:`MIN_EQUATIONS_PER_PARAMETER` equations per parameter of the largest structure, the
    estimated work (:func:`search_flops`) within :data:`MAX_SEARCH_FLOPS`, and the bounds within
    the supported ranges (:data:`MAX_NA`, :data:`MAX_NB`, :data:`MAX_NK`). Costs O(1): nothing
    is computed from the data.

    Raises
    ------
    ConfigError
        Naming the key (``identification.na_max`` …) and the estimate.
    """
    vals = {"na_min": na_min, "na_max": na_max, "nb_min": nb_min, "nb_max": nb_max,
            "nk_min": nk_min, "nk_max": nk_max}
    for key, v in vals.items():
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ConfigError(f"{key_prefix}{key}: expected an integer, got {v!r}")
    for key, lo in (("na_min", 0), ("na_max", 0), ("nb_min", 1), ("nb_max", 1), ("nk_min", 0),
                    ("nk_max", 0)):
        if vals[key] < lo:
            raise ConfigError(f"{key_prefix}{key} = {vals[key]}: expected an integer >= {lo}")
    if na_min > na_max or nb_min > nb_max or nk_min > nk_max:
        raise ConfigError(
            f"{key_prefix}na/nb/nk bounds give an empty order grid: na {na_min}..{na_max}, "
            f"nb {nb_min}..{nb_max}, nk {nk_min}..{nk_max}")
    p_max = na_max + nb_max + int(offset)
    n_eq = n_samples - max(na_max, nk_max + nb_max - 1)
    need = MIN_EQUATIONS_PER_PARAMETER * p_max
    if n_eq < need:
        key = max(("na_max", na_max), ("nb_max", nb_max), key=lambda kv: kv[1])[0]
        raise ConfigError(
            f"{label}: {key_prefix}{key} = {vals[key]}: the largest structure of the order grid has "
            f"{p_max} parameters and needs at least {need} equations ({MIN_EQUATIONS_PER_PARAMETER} "
            f"per parameter), the recording gives {max(n_eq, 0)} ({n_samples} samples); lower "
            f"{key_prefix}na_max / nb_max")
    flops = search_flops(na_min=na_min, na_max=na_max, nb_min=nb_min, nb_max=nb_max,
                         nk_min=nk_min, nk_max=nk_max, offset=offset)
    if flops > MAX_SEARCH_FLOPS:
        n = (na_max - na_min + 1) * (nb_max - nb_min + 1) * (nk_max - nk_min + 1)
        key = max(("na_max", na_max), ("nb_max", nb_max), ("nk_max", nk_max), key=lambda kv: kv[1])[0]
        raise ConfigError(
            f"{key_prefix}{key} = {vals[key]}: an order search over {n:,} structures of up to {p_max} "
            f"parameters needs about {flops:.1e} floating-point operations per recording, more "
            f"than the {MAX_SEARCH_FLOPS:.0e} budget; lower {key_prefix}na_max / nb_max / nk_max "
            "or fix the orders (na, nb, nk)")
    limits = {"na_max": (0, MAX_NA), "nb_max": (1, MAX_NB), "nk_max": (0, MAX_NK),
              "na_min": (0, MAX_NA), "nb_min": (1, MAX_NB), "nk_min": (0, MAX_NK)}
    for key, (lo, hi) in limits.items():
        v = vals[key]
        if not lo <= v <= hi:
            raise ConfigError(f"{key_prefix}{key} = {v}: expected an integer in {lo}..{hi} "
                              "(the supported range of the order search)")


def check_orders(n_samples: int, *, na, nb, nk, offset: bool = True, label: str = "data",
                 key_prefix: str = "identification.") -> None:
    """Refuse fixed orders outside the supported ranges or beyond what the data can carry."""
    for key, v, lo, hi in (("na", na, 0, MAX_NA), ("nb", nb, 1, MAX_NB), ("nk", nk, 0, MAX_NK)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise ConfigError(f"{key_prefix}{key} = {v!r}: expected an integer in {lo}..{hi}")
    p = na + nb + int(offset)
    n_eq = n_samples - max(na, nk + nb - 1)
    if n_eq <= p:
        raise IdentificationError(
            f"{label}: too few samples ({n_samples}) for na={na}, nb={nb}, nk={nk}: need more than "
            f"{max(na, nk + nb - 1) + p}")


# ---------------------------------------------------------------------------------------
# scoring
# ---------------------------------------------------------------------------------------
class _Scorer:
    """Scores of one recording's grid, Gram first, QR where needed (memoized)."""

    def __init__(self, u, y, *, grid, dt, offset, criterion, u_val, y_val, label):
        self.u = np.ascontiguousarray(u, dtype=float)
        self.y = np.ascontiguousarray(y, dtype=float)
        self.dt = dt
        self.offset = offset
        self.criterion = criterion
        self.u_val, self.y_val = u_val, y_val
        self.label = label
        self.max_ylag = max(s[0] for s in grid)
        self.max_ulag = max(s[2] + s[1] - 1 for s in grid)
        self.lp = LaggedProducts(self.u, self.y, max_ylag=self.max_ylag, max_ulag=self.max_ulag,
                                 label=label)
        self.N = self.lp.n_eq
        self.grid = [s for s in grid if self.N > s[0] + s[1] + int(offset)]
        self.gram: dict[tuple, Solution | None] = {}
        self.exact: dict[tuple, Solution] = {}
        self.unscorable = 0
        for s in self.grid:
            self.gram[s] = self.lp.solve(*s, offset=offset)
        missing = [s for s, sol in self.gram.items() if sol is None]
        self.unscorable = len(missing)
        if missing:
            self.ensure_exact(missing)
        self.full_exact = False
        self.max_rel_error = 0.0

    def ensure_exact(self, structs) -> None:
        todo = [s for s in structs if s not in self.exact]
        if not todo:
            return
        cols: list = []
        seen = set()
        for s in todo:
            for c in structure_columns(*s, self.offset):
                if c not in seen:
                    seen.add(c)
                    cols.append(c)
        qp = QRProducts(self.u, self.y, cols, k0=self.lp.k0)
        for s in todo:
            sol = qp.solve(*s, offset=self.offset)
            self.exact[s] = sol
            g = self.gram.get(s)
            if g is not None and np.isfinite(sol.loss) and sol.loss > 0:
                self.max_rel_error = max(self.max_rel_error, abs(g.loss - sol.loss) / sol.loss)

    def solution(self, s) -> Solution | None:
        sol = self.exact.get(s) or self.gram.get(s)
        if sol is None or not np.isfinite(sol.loss) or not sol.loss > 0:
            return None
        return sol

    def candidate(self, s, *, with_fit: bool) -> OrderCandidate | None:
        sol = self.solution(s)
        if sol is None:
            return None
        na, nb, nk = s
        p = na + nb + int(self.offset)
        N = self.N
        logv = np.log(sol.loss / N)
        fit = None
        if with_fit and self.u_val is not None and self.y_val is not None:
            m = ArxModel(a=sol.theta[:na], b=sol.theta[na:na + nb], na=na, nb=nb, nk=nk, dt=self.dt,
                         offset=float(sol.theta[-1]) if self.offset else 0.0,
                         estimate_offset=self.offset)
            fit = fit_percent(self.y_val, simulate_compare(m, self.u_val, self.y_val))
        return OrderCandidate(na, nb, nk, p, float(sol.loss), float(N * logv + 2 * p),
                              float(N * logv + p * np.log(N)), fit, float(sol.determination),
                              s in self.exact)

    def score_error(self) -> float:
        """Bound on the error of a Gram score (criterion units) from the measured loss error."""
        if self.criterion == "validation":
            return 0.0
        return 2.0 * self.N * self.max_rel_error


def _score(c: OrderCandidate, criterion: str) -> float:
    if criterion == "aic":
        return c.aic
    if criterion == "bic":
        return c.bic
    return -c.fit_percent if c.fit_percent is not None and np.isfinite(c.fit_percent) else np.inf


def _covers(s, own) -> bool:
    na, nb, nk = s
    na_i, nb_i, nk_i = own
    return na >= na_i and nk <= nk_i and nk + nb - 1 >= nk_i + nb_i - 1


def _rank(scorers: Sequence[_Scorer], criterion: str, owns=None):
    """Ranked (score, structure, per-recording candidates) rows, verified against QR."""
    common = set(scorers[0].grid)
    for sc in scorers[1:]:
        common &= set(sc.grid)
    structs = sorted(common)

    def table(with_fit_for=None):
        rows = []
        for s in structs:
            cands = []
            for sc in scorers:
                fit = criterion == "validation" or (with_fit_for is not None and s in with_fit_for)
                cands.append(sc.candidate(s, with_fit=fit))
            if any(c is None for c in cands):
                continue
            scores = [_score(c, criterion) for c in cands]
            ok = all(c.determined for c in cands) and all(np.isfinite(scores))
            cover = owns is None or all(_covers(s, o) for o in owns)
            rows.append((0 if ok and cover else (1 if ok else 2), float(sum(scores)),
                         sum(c.n_params for c in cands), s, cands))
        rows.sort(key=lambda r: (r[0], r[1], r[2]))
        return rows

    rows = table()
    if not rows or rows[0][0] == 2:
        raise IdentificationError(
            "no ARX structure in the grid is determined by "
            + ("these data" if len(scorers) == 1 else "every recording")
            + " (too few samples, or an input that does not excite the lags against the noise); "
            "lower the order bounds or use a richer input")
    best = rows[0][1]
    verify = [r[3] for r in rows[:VERIFY_TOP]]
    verify += [r[3] for r in rows if r[0] == rows[0][0] and r[1] - best <= VERIFY_MARGIN]
    verify = list(dict.fromkeys(verify))[:VERIFY_MAX]
    for sc in scorers:
        sc.ensure_exact(verify)
    rows = table()
    err = sum(sc.score_error() for sc in scorers)
    unverified = [r for r in rows if r[3] not in set(verify) and r[0] == rows[0][0]]
    if unverified and unverified[0][1] - err <= rows[0][1] and err > 0:
        for sc in scorers:  # the Gram scores cannot separate the leaders: score all by QR
            sc.ensure_exact(structs)
            sc.full_exact = True
        rows = table()
    return rows


def _search_of(scorer: _Scorer, rows, criterion, best_model, n_verified) -> OrderSearch:
    top = {r[3] for r in rows[:MAX_ROWS]}
    cands = []
    for r in rows:
        c = r[4][0]
        if criterion != "validation" and r[3] in top and scorer.u_val is not None:
            c = scorer.candidate(r[3], with_fit=True)
        cands.append(c)
    scoring = {
        "method": "qr" if scorer.full_exact else "gram, leaders re-scored by qr",
        "structures_scored_by_qr": len(scorer.exact),
        "unscorable_by_gram": scorer.unscorable,
        "gram_loss_rel_error_max": scorer.max_rel_error,
        "leaders_verified": n_verified,
    }
    return OrderSearch(criterion, tuple(cands), best_model, int(scorer.N), scoring)


def _validate_args(criterion, u_val, y_val):
    if criterion not in CRITERIA:
        raise ConfigError(f"identification.criterion: expected one of {', '.join(CRITERIA)}, "
                          f"got {criterion!r}")
    if criterion == "validation" and (u_val is None or y_val is None):
        raise ConfigError("identification.criterion = 'validation' needs validation data "
                          "(a validation recording for every recording)")


def select_order(
    u,
    y,
    *,
    dt: float,
    na_max: int = 10,
    nb_max: int = 10,
    nk_max: int = 3,
    na_min: int = 1,
    nb_min: int = 1,
    nk_min: int = 0,
    criterion: str = "bic",
    estimate_offset: bool = False,
    u_val=None,
    y_val=None,
    fit_best: bool = True,
    label: str = "data",
    names: tuple[str, str] = ("u", "y"),
) -> OrderSearch:
    """Grid search over ``na``, ``nb``, ``nk``; the best structure refitted on its own window.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
        Estimation data (operating point already handled by the caller).
    dt : float
        Sample time in seconds.
    na_max, nb_max, nk_max, na_min, nb_min, nk_min : int
        Grid bounds (inclusive); checked first by :func:`check_grid`.
    criterion : {"bic", "aic", "validation"}
    estimate_offset : bool
        Include the constant term in every structure.
    u_val, y_val : ndarray, optional
        Validation data; when given the simulation fit % of the listed candidates is reported
        (and used for ranking with ``criterion="validation"``).
    fit_best : bool
        Refit the best structure on its own window (``OrderSearch.best``); False: scores only.
    label, names
        How the data and the signals are named in messages.

    Returns
    -------
    OrderSearch
        Candidates sorted best first (determined structures first).
    """
    _validate_args(criterion, u_val, y_val)
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    check_grid(y.size, na_max=na_max, nb_max=nb_max, nk_max=nk_max, na_min=na_min, nb_min=nb_min,
               nk_min=nk_min, offset=estimate_offset, label=label)
    grid = _grid(na_min, na_max, nb_min, nb_max, nk_min, nk_max)
    scorer = _Scorer(u, y, grid=grid, dt=dt, offset=estimate_offset, criterion=criterion,
                     u_val=u_val, y_val=y_val, label=label)
    rows = _rank([scorer], criterion)
    model = None
    if fit_best:
        na, nb, nk = rows[0][3]
        model = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset,
                        label=label, names=names)
    n_ver = sum(1 for r in rows if r[4][0].exact)
    return _search_of(scorer, rows, criterion, model, n_ver)


def select_common_order(
    datasets: Sequence[tuple],
    *,
    labels: Sequence[str] | None = None,
    na_max: int = 10,
    nb_max: int = 10,
    nk_max: int = 3,
    na_min: int = 1,
    nb_min: int = 1,
    nk_min: int = 0,
    criterion: str = "bic",
    estimate_offset: bool = False,
    validation: Sequence[tuple] | None = None,
) -> JointOrderSearch:
    """One ARX structure for several recordings (module docstring, "One structure …").

    Parameters
    ----------
    datasets : sequence of (u, y, dt)
        Estimation data of each recording (operating point handled by the caller).
    labels : sequence of str, optional
        Recording names for messages and the table.
    na_max, nb_max, nk_max, na_min, nb_min, nk_min : int
        The common grid.
    criterion : {"bic", "aic", "validation"}
        Summed over the recordings (``"validation"``: the sum of minus the fit %).
    estimate_offset : bool
    validation : sequence of (u_val, y_val), optional
        One per recording (needed for ``criterion="validation"``).

    Returns
    -------
    JointOrderSearch
    """
    n = len(datasets)
    if n == 0:
        raise ConfigError("select_common_order needs at least one recording")
    labels = list(labels) if labels is not None else [f"recording {i + 1}" for i in range(n)]
    vals = list(validation) if validation is not None else [(None, None)] * n
    if criterion not in CRITERIA:
        _validate_args(criterion, None, None)
    if criterion == "validation" and any(v[0] is None for v in vals):
        _validate_args(criterion, None, None)
    grid = _grid(na_min, na_max, nb_min, nb_max, nk_min, nk_max)
    for (_u, y, _dt), lab in zip(datasets, labels, strict=True):
        check_grid(np.asarray(y).size, na_max=na_max, nb_max=nb_max, nk_max=nk_max, na_min=na_min,
                   nb_min=nb_min, nk_min=nk_min, offset=estimate_offset, label=f"recording '{lab}'")
    scorers = []
    searches = []
    for (u, y, dt), (uv, yv), lab in zip(datasets, vals, labels, strict=True):
        sc = _Scorer(u, y, grid=grid, dt=dt, offset=estimate_offset, criterion=criterion,
                     u_val=uv, y_val=yv, label=f"recording '{lab}'")
        try:
            rows = _rank([sc], criterion)
        except IdentificationError as exc:
            raise IdentificationError(f"recording '{lab}': {exc}") from None
        scorers.append(sc)
        searches.append(_search_of(sc, rows, criterion, None, sum(1 for r in rows if r[4][0].exact)))
    owns = [s.selected for s in searches]
    rows = _rank(scorers, criterion, owns=owns)
    sel = rows[0][3]
    cands = tuple(JointCandidate(*r[3], n_params=r[3][0] + r[3][1] + int(estimate_offset), score=r[1],
                                 scores=tuple(_score(c, criterion) for c in r[4]), covers=r[0] == 0)
                  for r in rows)
    far = []
    p_sel = sel[0] + sel[1]
    for lab, srch, cand in zip(labels, searches, rows[0][4], strict=True):
        own = srch.selected
        extra = p_sel - (own[0] + own[1])
        if extra > FAR_EXTRA_PARAMS:
            own_c = srch.candidates[0]
            far.append({"recording": lab, "own": own, "extra_params": int(extra),
                        "delta_score": float(_score(cand, criterion) - _score(own_c, criterion))})
    return JointOrderSearch(criterion, tuple(labels), tuple(searches), cands, sel, tuple(far))
