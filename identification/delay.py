"""Input delay (dead time) estimated from the data, to bound the order search.

Method (the loss scan of MATLAB's ``delayest``): a low-order ARX model ``(na, nb) = (4, 4)`` with a
constant is fitted for every delay ``nk = 0 … max_lag``; a delay shorter than the true one only
adds coefficients the fit sets near zero, a longer one drops the first informative lags and the
loss rises, so the delay is the ``nk`` of the smallest loss. With the runtime's timing (y[k] read
before u[k] acts) a plant without dead time has ``nk = 1``, a dead time of d samples ``nk = d + 1``,
a logger that samples after actuating ``nk = 0``. The estimate only bounds the order search
(``nk_max = max(3, nk + 2)``); the search picks ``nk`` itself.

That point estimate is not a confidence statement, and noise biases it upward: under white
sensor noise the shifted ARX fits prefer later lags (a 200 Hz third-order conveyor with 1 %
sensor noise gives nk = 5–6 for a plant without dead time). :func:`delay_interval` gives the
interval the data support instead, from the same scan:

* **upper end** ``nk_high``: the first ``nk`` whose fit the loss scan does not reject
  (``N ln(V(nk) / V_min) ≤`` :data:`LOSS_CHI2`) and whose leading coefficient ``b1`` (the
  response at lag ``nk``) is significant, ``|b1| ≥`` :data:`SIGNIFICANCE_Z` standard errors: the
  data show a response at that lag, so the dead time is not longer (a significant coefficient in
  a rejected fit is the misfit of a low-order model and is not counted);
* **lower end** ``nk_low``: the smallest delay the data do not contradict. Noise can hide a
  small early response but never prove it absent, so every delay up to ``nk_high`` is
  consistent; the smallest physical one is ``nk = 1`` (y[k] read before u[k] acts), and
  ``nk = 0`` only when the data show a direct feedthrough: a significant ``b1`` at ``nk = 0``
  that is also the (near-)best of the loss scan (``N ln(V0 / Vmin) ≤`` :data:`LOSS_CHI2`; a
  significant lag-0 coefficient in a fit much worse than the best is the misfit of a low-order
  model, not a feedthrough).

The delay to use is the lower end, ``nk = nk_low``: noise can only widen the interval upward,
never add dead time to the model.

Under feedback (``feedback=True``: detected, or a recorded reference)
--------------------------------------------------------------------
A controller that reads y(k) and sets u(k) at once makes u(k) a function of the sensor noise
v(k): least squares then finds a strong "direct feedthrough" that is the controller's
same-sample reaction, not the plant's (on ``data/families/level_tank`` ``t = −43`` at
``nk = 0`` against a true nk of 4). Physical rule: a sampled plant behind a zero-order hold
has ``nk >= 1`` (y[k] is read before u[k] acts), and under feedback the data cannot show
otherwise (a feedthrough plant and a static controller look alike at lag 0). So ``nk = 0``
is left out of the scan (and of the loss minimum). For an estimate that the feedback does
not bias, :func:`closed_loop_delay_interval` scans the loss over ``nk`` of a closed-loop
consistent model (direct prediction-error fit with the right noise model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["estimate_delay", "delay_interval", "delay_grid", "closed_loop_delay_interval", "DelayEstimate",
           "SCAN_ORDERS", "SIGNIFICANCE_Z", "LOSS_CHI2", "CLOSED_LOOP_NK_MAX"]

#: (na, nb) of the scanned ARX models.
SCAN_ORDERS = (4, 4)
#: Standard errors at which a leading coefficient counts as a response: the two-sided 0.1 %
#: normal quantile (about 3 % family-wise over the 30 scanned lags).
SIGNIFICANCE_Z = 3.29
#: Largest ``N ln(V(0) / V_min)`` for which nk = 0 fits as well as the best delay: the 99 %
#: quantile of chi-square with one degree of freedom.
LOSS_CHI2 = 6.63
#: Largest delay scanned by :func:`closed_loop_delay_interval` (samples).
CLOSED_LOOP_NK_MAX = 8


@dataclass(frozen=True)
class DelayEstimate:
    """Input delay of one recording with the interval the data support (module docstring).

    Attributes
    ----------
    nk : int
        The delay to use, samples: the lower end ``nk_low``.
    nk_low, nk_high : int
        Interval of delays consistent with the data, samples (``nk_low ≤ nk_high``).
    method : str
        ``"leading-coefficient scan"``, or ``"loss scan"`` when no lag shows a significant
        response (``nk_high`` is then the loss scan's minimum, at least ``nk_low``).
    rule : str
        The rule, with the numbers of this recording.
    loss_argmin : int or None
        The loss scan's ``nk`` (:func:`estimate_delay`).
    t_values : tuple of float
        ``b1 / std(b1)`` of ARX ``(4, 4, nk)`` for ``nk = 0 … max_lag`` (nan where no fit).
    """

    nk: int
    nk_low: int
    nk_high: int
    method: str
    rule: str
    loss_argmin: int | None = None
    t_values: tuple = ()

    def to_dict(self) -> dict:
        return {"nk": self.nk, "nk_low": self.nk_low, "nk_high": self.nk_high, "method": self.method,
                "rule": self.rule, "loss_argmin": self.loss_argmin}


def _scan(u, y, dt, max_lag):
    """Per-sample losses and leading t-values of ARX ``(4, 4, nk)``, ``nk = 0 … L``, and N."""
    from .arx import fit_arx
    from .errors import DesignerError

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    na, nb = SCAN_ORDERS
    L = int(min(max_lag, max(0, u.size // 20 - na - nb)))
    losses, tvals, n_eq = [], [], []
    for nk in range(L + 1):
        try:
            m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=True)
        except DesignerError:
            losses.append(np.inf)
            tvals.append(np.nan)
            n_eq.append(0)
            continue
        losses.append(m.loss / max(m.n_samples, 1))
        sd = float(m.b_std[0])
        tvals.append(float(m.b[0]) / sd if sd > 0 else (np.inf if m.b[0] else 0.0))
        n_eq.append(m.n_samples)
    return np.array(losses), np.array(tvals), np.array(n_eq)


def estimate_delay(u, y, *, dt: float = 1.0, max_lag: int = 30) -> int | None:
    """The ``nk`` of the smallest loss of ARX ``(4, 4, nk)``, ``nk = 0 … max_lag`` (None when no
    fit is possible: a record too short or an input that excites nothing)."""
    losses, _, _ = _scan(u, y, dt, max_lag)
    return _argmin(losses)


def _argmin(losses):
    if not losses.size or not np.isfinite(np.min(losses)):
        return None
    return int(np.argmin(losses))


def delay_interval(u, y, *, dt: float = 1.0, max_lag: int = 30,
                   feedback: bool = False) -> DelayEstimate | None:
    """The delay interval the data support and the delay to use (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples (absolute units; a constant is fitted).
    dt : float
        Sample time, s (stored on the scanned models only).
    max_lag : int
        Largest delay scanned, samples (fewer on short records: ``N/20 − 8``).
    feedback : bool
        The recording is closed loop: ``nk = 0`` is not a candidate (module docstring).

    Returns
    -------
    DelayEstimate or None
        None when no fit is possible (a record too short or an input that excites nothing).
    """
    losses, t, n_eq = _scan(u, y, dt, max_lag)
    if feedback and losses.size > 1:
        losses[0] = np.inf  # the controller's same-sample reaction, not a plant feedthrough
        t[0] = np.nan
    best = _argmin(losses)
    if best is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.where(np.isfinite(losses), n_eq * np.log(losses / losses[best]), np.inf)
    sig = np.flatnonzero((np.abs(np.nan_to_num(t)) >= SIGNIFICANCE_Z) & (lr <= LOSS_CHI2))
    feedthrough = bool(sig.size and sig[0] == 0)
    low = 0 if feedthrough else min(1, losses.size - 1)
    later = sig[sig >= low]
    if later.size:
        high, method = int(later[0]), "leading-coefficient scan"
    else:
        high, method = max(best, low), "loss scan"
    shown = ", ".join(f"{v:.1f}" for v in t[: high + 2])
    rule = (f"delays {low}..{high} consistent with the data: upper end the first nk whose leading "
            f"coefficient of ARX (4, 4, nk) is significant (|t| >= {SIGNIFICANCE_Z}; t = {shown} for "
            f"nk = 0, 1, ...) in a fit the loss scan does not reject (N ln(V/Vmin) <= {LOSS_CHI2})"
            f"{'' if later.size else ' (none: the loss scan minimum)'}; lower end "
            + ("0: a significant direct feedthrough that fits as well as the best delay"
               if feedthrough else
               ("1: closed loop, nk = 0 not scanned (a controller reacting to y[k] at once looks like a "
                "feedthrough; a sampled plant behind a ZOH has nk >= 1)" if feedback else
                "1: no direct feedthrough shown (y[k] read before u[k] acts)"))
            + f"; used: nk = {low} (the smallest consistent; the loss scan minimum is {best})")
    return DelayEstimate(nk=low, nk_low=low, nk_high=high, method=method, rule=rule,
                         loss_argmin=best, t_values=tuple(float(v) for v in t))


def delay_grid(recordings, *, limit: int = 30, feedback=None) -> tuple[int, int, str, list]:
    """``(nk_min, nk_max, rule, estimates)`` for the order search: ``nk_min`` the smallest lower end
    of the recordings' delay intervals (:func:`delay_interval`), ``nk_max`` two beyond the
    largest loss-scan delay, at least 3 and at least ``nk_min + 2``; ``estimates`` one
    :class:`DelayEstimate` (or None) per recording. ``feedback``: one bool per recording
    (closed loop: ``nk = 0`` not scanned, :func:`delay_interval`)."""
    fbs = [False] * len(recordings) if feedback is None else [bool(f) for f in feedback]
    est = [delay_interval(r.u, r.y, dt=r.dt, max_lag=limit, feedback=f)
           for r, f in zip(recordings, fbs, strict=True)]
    known = [e for e in est if e is not None]
    nk_min = min((e.nk_low for e in known), default=0)
    best = [e.loss_argmin for e in known]
    nk_max = int(min(limit, max(3, nk_min + 2, (max(best) + 2) if best else 3)))
    shown = ", ".join(
        f"{r.name}: " + ("-" if e is None else f"{e.nk_low}..{e.nk_high} (loss scan {e.loss_argmin})")
        for r, e in zip(recordings, est, strict=True))
    rule = (f"nk {nk_min}..{nk_max}: from the smallest lower end of the delay intervals the data support "
            f"to max(3, largest loss-scan delay + 2); per recording {shown}")
    return nk_min, nk_max, rule, est



def closed_loop_delay_interval(u, y, *, dt: float, na: int, nb: int, estimate_offset: bool = True,
                               integrating: bool = False, nk_max: int = CLOSED_LOOP_NK_MAX,
                               losses: dict | None = None) -> DelayEstimate | None:
    """Delay interval of a closed-loop recording from the loss of a closed-loop consistent model.

    The direct prediction-error fit with the right noise model is consistent under feedback
    (Ljung, *System Identification*, 2nd ed., sec. 13.4); under white sensor noise that is the
    output-error model (:func:`identification.pem.fit_oe`, or
    :func:`identification.pem.fit_integrating` for an integrating plant). It is fitted at the
    structure ``(na, nb)`` for every ``nk = 1 … nk_max`` (``nk = 0`` is the controller's
    same-sample reaction, module docstring); the delays whose loss the likelihood-ratio test
    does not reject, ``N ln(V(nk) / V_min) <=`` :data:`LOSS_CHI2`, are consistent with the
    data. The interval is their hull ``nk_low … nk_high``; the delay to use is ``nk_low``, the
    smallest consistent one (noise must not add dead time).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output (closed loop).
    dt : float
        Sample time, s.
    na, nb : int
        Structure of ``B/F`` (na the order of F, integrator included).
    estimate_offset, integrating : bool
    nk_max : int
        Largest delay scanned, samples.
    losses : dict, optional
        ``{nk: (loss, n_samples)}`` already computed (reused, and filled in).

    Returns
    -------
    DelayEstimate or None
        None when no fit succeeds.
    """
    from .errors import DesignerError
    from .pem import fit_integrating, fit_oe

    fit = fit_integrating if integrating else fit_oe
    table = {} if losses is None else losses
    for nk in range(1, int(nk_max) + 1):
        if nk in table:
            continue
        try:
            m = fit(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)
            table[nk] = (float(m.loss), int(m.n_samples))
        except DesignerError:
            table[nk] = (np.inf, 0)
    nks = np.array(sorted(k for k in table if 1 <= k <= nk_max))
    V = np.array([table[k][0] for k in nks])
    N = np.array([table[k][1] for k in nks])
    if not nks.size or not np.isfinite(V.min()):
        return None
    # per-sample losses: the fits drop slightly different start-up samples
    v = V / np.maximum(N, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.where(np.isfinite(v), N * np.log(v / v.min()), np.inf)
    ok = nks[lr <= LOSS_CHI2]
    low, high = int(ok.min()), int(ok.max())
    best = int(nks[int(np.argmin(v))])
    shown = ", ".join(f"{k}: {x:.1f}" for k, x in zip(nks, lr, strict=True))
    model = "integrating output-error" if integrating else "output-error"
    rule = (f"closed loop: delays {low}..{high} consistent with the data: the nk = 1..{int(nk_max)} whose "
            f"{model} fit ({na}, {nb}, nk) (direct PEM, consistent under feedback with white sensor noise) "
            f"the likelihood-ratio test does not reject (N ln(V/Vmin) <= {LOSS_CHI2}; {shown}); nk = 0 "
            "not scanned (a controller reacting to y[k] at once looks like a feedthrough; a sampled plant "
            f"behind a ZOH has nk >= 1); used: nk = {low} (the smallest consistent; loss minimum {best})")
    return DelayEstimate(nk=low, nk_low=low, nk_high=high, method="closed-loop output-error loss scan",
                         rule=rule, loss_argmin=best)
