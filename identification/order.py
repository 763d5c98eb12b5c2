"""ARX order and delay selection over a grid of structures.

All structures are solved from one :class:`~identification.arx.LaggedProducts` Gram matrix
(one pass over the data) on a common equation window, so their losses are comparable and
the search costs little more than one fit.

Criteria (``N`` equations, ``p`` parameters, ``V`` residual sum of squares):

* ``"aic"``:  ``N·ln(V/N) + 2p`` (Akaike)
* ``"bic"``:  ``N·ln(V/N) + p·ln N`` (Rissanen's MDL / Schwarz BIC); the default, since it is
  consistent: with enough data it does not over-fit.
* ``"validation"``: largest simulation fit % on the validation data (needs ``u_val, y_val``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arx import PE_TOL, ArxModel, LaggedProducts, _assemble
from .errors import ConfigError, IdentificationError
from .validation import fit_percent, simulate_arx

__all__ = ["OrderCandidate", "OrderSearch", "select_order", "CRITERIA"]

CRITERIA = ("bic", "aic", "validation")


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
        }


@dataclass(frozen=True)
class OrderSearch:
    """Result of :func:`select_order`: the ranked candidate table and the best model."""

    criterion: str
    candidates: tuple[OrderCandidate, ...]
    best: ArxModel
    n_equations: int

    def to_dict(self, *, max_rows: int = 30) -> dict:
        return {
            "criterion": self.criterion,
            "n_structures": len(self.candidates),
            "n_equations": self.n_equations,
            "candidates": [c.to_dict() for c in self.candidates[:max_rows]],
            "selected": {"na": self.best.na, "nb": self.best.nb, "nk": self.best.nk},
        }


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
) -> OrderSearch:
    """Grid search over ``na``, ``nb``, ``nk``; the best structure refitted on its own window.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
        Estimation data (operating point already handled by the caller).
    dt : float
        Sample time in seconds.
    na_max, nb_max, nk_max, na_min, nb_min, nk_min : int
        Grid bounds (inclusive).
    criterion : {"bic", "aic", "validation"}
    estimate_offset : bool
        Include the constant term in every structure.
    u_val, y_val : ndarray, optional
        Validation data; when given the simulation fit % of every candidate is reported
        (and used for ranking with ``criterion="validation"``).

    Returns
    -------
    OrderSearch
        Candidates sorted best first.
    """
    if criterion not in CRITERIA:
        raise ConfigError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if criterion == "validation" and (u_val is None or y_val is None):
        raise ConfigError("criterion 'validation' needs validation data (u_val, y_val)")
    if na_min > na_max or nb_min > nb_max or nk_min > nk_max or nb_min < 1 or na_min < 0:
        raise ConfigError(
            f"empty order grid: na {na_min}..{na_max}, nb {nb_min}..{nb_max}, nk {nk_min}..{nk_max}"
        )
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    lp = LaggedProducts(u, y, max_ylag=na_max, max_ulag=nk_max + nb_max - 1)
    N = lp.n_eq
    excitation = {nb: lp.input_excitation(nb) for nb in range(nb_min, nb_max + 1)}
    rows: list[tuple[float, OrderCandidate]] = []
    for na in range(na_min, na_max + 1):
        for nb in range(nb_min, nb_max + 1):
            if excitation[nb] < PE_TOL:
                continue
            for nk in range(nk_min, nk_max + 1):
                p = na + nb + int(estimate_offset)
                if N <= p:
                    continue
                theta, loss, _cond, R = lp.solve(na, nb, nk, offset=estimate_offset)
                if theta is None or not loss > 0:
                    continue
                logv = np.log(loss / N)
                aic = N * logv + 2 * p
                bic = N * logv + p * np.log(N)
                fit = None
                if u_val is not None and y_val is not None:
                    sigma2 = loss / (N - p)
                    m = _assemble(theta, sigma2 * np.linalg.inv(R), na, nb, nk, dt,
                                  estimate_offset, N, loss, sigma2)
                    fit = fit_percent(y_val, simulate_arx(m, u_val, y_init=y_val))
                cand = OrderCandidate(na, nb, nk, p, float(loss), float(aic), float(bic), fit)
                score = {"aic": aic, "bic": bic}.get(criterion)
                if score is None:
                    score = -fit if fit is not None and np.isfinite(fit) else np.inf
                rows.append((float(score), cand))
    if not rows:
        raise IdentificationError(
            "no ARX structure in the grid can be estimated from these data (too few samples "
            "or an input that is not persistently exciting)"
        )
    rows.sort(key=lambda r: (r[0], r[1].n_params))
    best = rows[0][1]
    from .arx import fit_arx

    model = fit_arx(u, y, na=best.na, nb=best.nb, nk=best.nk, dt=dt,
                    estimate_offset=estimate_offset)
    return OrderSearch(criterion, tuple(c for _, c in rows), model, int(N))
