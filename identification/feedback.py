"""Closed-loop recordings: detecting feedback, and an estimator that stays consistent under it.

Detection (Ljung, *System Identification*, 2nd ed., sec. 16.6, "testing for feedback")
-------------------------------------------------------------------------------------
A high-order ARX model (:data:`DETECTION_ORDER`, the plant's delay nk) whitens the output: its
residuals ``ε`` approximate the innovations. In open loop the input is independent of the
noise, so ``ε(k)`` is uncorrelated with every *later* input ``u(k + τ)``, ``τ ≥ 1``. Under
feedback the controller turns the noise into later inputs. The normalized cross-correlations
``r(τ) = Σ ε(k) u(k + τ) / (‖ε‖ ‖u‖)``, ``τ = 1 … M``, are compared with the 99 % band
``z₀.₉₉₅/√N`` (valid whatever the input's colour because ``ε`` is white) by the rule of the
residual tests (:func:`identification.validation.residual_tests`): feedback is detected when
more than ``ceil(1 % of M)`` lags lie outside the band or any lies beyond 1.5× the band.
Only lags ``τ ≥ 1`` are tested (at lag 0 a feedthrough plant and a static controller look alike).

Consistent estimation
---------------------
* with a reference (set point or dither) recorded beside u and y: the **two-stage method**
  (Van den Hof & Schrama, *Automatica* 29 (1993)): stage 1 fits ``u = S(q) r`` (FIR of
  :data:`TWO_STAGE_LAGS` coefficients, least squares), whose output ``û`` is the part of the
  input that the noise did not cause; stage 2 fits the output-error model ``y = B/F û``
  (:func:`identification.pem.fit_oe`). Consistent for ``B/F`` whatever the noise (the reference
  is independent of it);
* without a reference: **direct PEM with a noise model** (Box–Jenkins,
  :func:`identification.pem.fit_bj`), consistent when the noise model can describe the noise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .arx import ArxModel, fit_arx
from .errors import DimensionError, IdentificationError
from .validation import CONFIDENCE_Z99, RESIDUAL_LAGS, _within_band, _xcorr

__all__ = ["FeedbackTest", "detect_feedback", "fit_two_stage", "DETECTION_ORDER", "TWO_STAGE_LAGS"]

#: (na, nb) of the whitening ARX model of the feedback test (its nk is the plant's).
DETECTION_ORDER = (10, 10)
#: FIR length of the first stage u = S(q) r of the two-stage method.
TWO_STAGE_LAGS = 30


@dataclass(frozen=True)
class FeedbackTest:
    """Result of :func:`detect_feedback`.

    Attributes
    ----------
    detected : bool
    lags : ndarray, shape (M,)
        Tested lags τ = 1 … M (the input *after* the residual).
    correlation : ndarray, shape (M,)
        Normalized cross-correlation of ``ε(k)`` and ``u(k + τ)``.
    bound : float
        99 % band ``z₀.₉₉₅/√N``.
    reference : bool
        Whether a reference column was given.
    """

    detected: bool
    lags: np.ndarray
    correlation: np.ndarray
    bound: float
    reference: bool = False

    @property
    def peak(self) -> tuple[int, float]:
        """(lag, |correlation|) of the largest correlation."""
        i = int(np.argmax(np.abs(self.correlation)))
        return int(self.lags[i]), float(abs(self.correlation[i]))

    def evidence(self) -> dict:
        lag, val = self.peak
        return {
            "test": "cross-correlation of the whitened residual e(k) with later inputs u(k+tau), "
                    f"tau = 1..{int(self.lags[-1])}, against the 99 % band",
            "max_abs_correlation": val,
            "at_lag": lag,
            "bound": self.bound,
            "lags_outside": int(np.sum(np.abs(self.correlation) > self.bound)),
            "reference_given": self.reference,
        }


def detect_feedback(u, y, *, dt: float = 1.0, nk: int = 1, reference=None,
                    max_lag: int = RESIDUAL_LAGS, estimate_offset: bool = True,
                    label: str = "data") -> FeedbackTest:
    """Test a recording for feedback from the output to the input (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output.
    dt : float
        Sample time, s.
    nk : int
        Input delay of the whitening model: the plant's (the structure's nk). With ``nk = 0`` a
        static controller ``u(k) = −K y(k) + …`` cannot be told from an inverse plant, so use
        0 only for a plant with direct feedthrough in the data.
    reference : array_like, shape (N,), optional
        Recorded reference; only noted in the result (the test needs u and y alone).
    max_lag : int
        Largest lag τ tested.
    estimate_offset : bool
        Whether the whitening model carries a constant.
    label : str
        How the data are named in messages.

    Returns
    -------
    FeedbackTest
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    na, nb = DETECTION_ORDER
    n = y.size
    na = min(na, max(1, n // 40))
    nb = min(nb, max(1, n // 40))
    nk = int(nk)
    m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, label=label)
    from .pem import prediction_errors

    k0 = max(na, nk + nb - 1)
    e = prediction_errors(m, u, y)[k0:]
    uu = u[k0:]
    e = e - e.mean()
    uu = uu - uu.mean()
    M = int(min(max_lag, e.size - 2))
    # _xcorr(a, b) at lag L is sum a(k) b(k − L): u(k + τ) is lag −τ
    r = _xcorr(e, uu, M)[:M][::-1]
    bound = CONFIDENCE_Z99 / np.sqrt(e.size)
    return FeedbackTest(detected=not _within_band(r, bound), lags=np.arange(1, M + 1), correlation=r,
                        bound=float(bound), reference=reference is not None)


def fit_two_stage(u, y, *, na: int, nb: int, nk: int, dt: float, estimate_offset: bool = False,
                  reference=None, label: str = "data", integrating: bool = False) -> ArxModel:
    """Two-stage closed-loop estimate of ``B/F`` with the reference as instrument.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output (closed loop).
    na, nb, nk : int
        Structure of ``B/F`` (``na`` is the order of F).
    dt : float
        Sample time, s.
    estimate_offset : bool
        Also estimate the constant of both stages.
    reference : array_like, shape (N,)
        The recorded reference (set point or dither): required.
    label : str
    integrating : bool
        Stage 2 with an integrator in F (:func:`identification.pem.fit_integrating`).

    Returns
    -------
    ArxModel
        ``estimator = "two_stage"``; standard errors of the second stage given ``û``: they
        leave out the first stage's estimation error and are optimistic (on the simulated
        loop of ``tests/identification/test_feedback.py`` the error is up to ~9 of them).

    Raises
    ------
    IdentificationError
        No reference, or the reference does not excite the input.
    """
    from .pem import fit_integrating, fit_oe

    if reference is None:
        raise IdentificationError(f"{label}: the two-stage estimator needs a reference column "
                                  "(set point or dither recorded beside u and y)")
    r = np.asarray(reference, dtype=float)
    u = np.asarray(u, dtype=float)
    if r.shape != u.shape:
        raise DimensionError(f"{label}: reference has shape {r.shape}, input {u.shape}; expected equal")
    if np.ptp(r) == 0:
        raise IdentificationError(f"{label}: the reference is constant, it cannot serve as instrument")
    L = int(min(TWO_STAGE_LAGS, max(1, u.size // 20)))
    # stage 1 always carries a constant: the reference is not in deviation from the operating point
    s1 = fit_arx(r, u, na=0, nb=L, nk=0, dt=dt, estimate_offset=True, label=label,
                 names=("reference", "u"))
    from scipy.signal import lfilter

    u_hat = lfilter(s1.b, [1.0], r) + s1.offset
    fit = fit_integrating if integrating else fit_oe
    model = fit(u_hat, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, label=label)
    return replace(model, estimator="two_stage")
