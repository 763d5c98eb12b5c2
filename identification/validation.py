"""Model validation: free-run simulation, k-step prediction, fit %, residual tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter, lfiltic

from ._blas import single_threaded
from .arx import ArxModel

__all__ = [
    "simulate_arx",
    "simulate_compare",
    "predict_arx",
    "fit_percent",
    "ResidualTest",
    "residual_tests",
    "ValidationResult",
    "validate_model",
    "RESIDUAL_LAGS",
    "CONFIDENCE_Z99",
]

#: Number of lags of the residual auto- and cross-correlation tests (MATLAB ``resid``: 25).
RESIDUAL_LAGS = 25
#: Two-sided 99 % quantile of the standard normal distribution.
CONFIDENCE_Z99 = 2.5758293035489004
#: Default horizon of the k-step prediction fit.
PREDICTION_STEPS = 10


#: Samples per block of the blocked correlation sums (cache-sized).
BLOCK = 8192


def fir(b, x) -> np.ndarray:
    """``Σ_i b_i x(k − i)`` with zeros before the record (``lfilter(b, [1], x)``), by shifted
    in-place accumulation: O(N·len(b)) without the per-call copies of scipy's FIR path."""
    b = np.asarray(b, dtype=float).ravel()
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    n = x.size
    for i, bi in enumerate(b):
        if bi != 0.0 and i < n:
            out[i:] += bi * x[: n - i] if i else bi * x
    return out


def _forced(model: ArxModel, u) -> np.ndarray:
    """``B(q) u(k − nk) + c`` for every k (zero input before the record)."""
    out = fir(model.B_poly, u)
    out += model.offset
    return out


def simulate_arx(model: ArxModel, u, *, y_init=None) -> np.ndarray:
    """Free-run (simulation) output of ``model`` driven by ``u``.

    Parameters
    ----------
    model : ArxModel
    u : ndarray, shape (N,)
    y_init : ndarray, optional
        Measured outputs used as the initial conditions: the first ``na`` samples of the
        returned array equal ``y_init[:na]`` and the simulation runs from there.

    Returns
    -------
    ndarray, shape (N,)
    """
    u = np.asarray(u, dtype=float)
    x = _forced(model, u)
    na = model.na
    with np.errstate(over="ignore", invalid="ignore"):  # unstable candidates may diverge
        if y_init is None or na == 0:
            return lfilter([1.0], model.A_poly, x)
        y_init = np.asarray(y_init, dtype=float)
        out = np.empty_like(x)
        out[:na] = y_init[:na]
        zi = lfiltic([1.0], model.A_poly, y_init[:na][::-1])
        out[na:] = lfilter([1.0], model.A_poly, x[na:], zi=zi)[0]
    return out


def simulate_compare(model: ArxModel, u, y) -> np.ndarray:
    """Free-run output of ``model`` driven by ``u`` from the initial conditions that fit ``y`` best.

    What a simulation fit compares (MATLAB ``compare``, ``InitialCondition = 'e'``): the initial
    state is estimated by least squares over the whole record. Initial conditions taken from
    the first ``na`` noisy samples (``simulate_arx(..., y_init=y)``) excite the slow and lightly
    damped modes of an oversampled model far above the sensor noise: on a 200 Hz conveyor
    recording with 1 % sensor noise they turn an 81 % fit into -25 %.

    The free response of ``1/A`` to an initial state equals its response to an input ``d`` that
    is non-zero on the first ``na`` samples only, so ``y_sim = y_forced + Σ_j d_j h(k − j)``
    with ``h`` the impulse response of ``1/A``; ``d`` solves the ``na × na`` normal equations.
    A model whose impulse response overflows (unstable) falls back to the measured initial
    conditions.

    Parameters
    ----------
    model : ArxModel
    u, y : ndarray, shape (N,)
        Input and measured output (same units and operating point as the fit).

    Returns
    -------
    ndarray, shape (N,)
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    na, n = model.na, y.size
    forced = simulate_arx(model, u)
    if na == 0 or n <= na:
        return forced
    with np.errstate(over="ignore", invalid="ignore"):
        imp = np.zeros(n)
        imp[0] = 1.0
        h = lfilter([1.0], model.A_poly, imp)
        if not (np.all(np.isfinite(h)) and np.all(np.isfinite(forced))):
            return simulate_arx(model, u, y_init=y)
        r = y - forced
        c = np.array([np.dot(r[j:], h[: n - j]) for j in range(na)])
        G = np.empty((na, na))
        for i in range(na):
            for j in range(i, na):
                G[i, j] = G[j, i] = np.dot(h[j - i: n - i], h[: n - j])
        d = np.linalg.lstsq(G, c, rcond=1e-12)[0]
        x = np.zeros(n)
        x[:na] = d
        out = forced + lfilter([1.0], model.A_poly, x)
    return out if np.all(np.isfinite(out)) else simulate_arx(model, u, y_init=y)


def predict_arx(model: ArxModel, u, y, *, steps: int = 1) -> np.ndarray:
    """``steps``-ahead predictions ŷ(k | k − steps) using measured outputs up to k − steps.

    The ARX predictor (Ljung, *System Identification*, 2nd ed., sec. 3.2) with noise model
    ``H = 1/A``: ``ŷ(k|k−s) = H̄_s(q) (B(q) u(k−nk) + c) + (1 − H̄_s(q) A(q)) y(k)``, where
    ``H̄_s`` holds the first ``s`` impulse-response coefficients of ``1/A``. Both filters are
    FIR (``1 − H̄_s A`` starts at lag s), so the cost is two filter passes at any horizon.
    The first ``na + steps − 1`` samples (no full history) are returned as measured.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    x = _forced(model, u)
    na = model.na
    impulse = np.zeros(steps)
    impulse[0] = 1.0
    hbar = lfilter([1.0], model.A_poly, impulse)
    F = -np.convolve(hbar, model.A_poly)
    F[0] += 1.0
    F[:steps] = 0.0  # exactly zero: 1 − H̄_s A = O(q^-s)
    with np.errstate(over="ignore", invalid="ignore"):
        yhat = fir(hbar, x)
        yhat += fir(F, y)
    start = na + steps - 1
    yhat[:start] = y[:start]
    return yhat


def fit_percent(y, yhat) -> float:
    """Normalized fit ``100·(1 − ‖y − ŷ‖ / ‖y − ȳ‖)`` in percent (MATLAB ``compare``)."""
    y = np.asarray(y, dtype=float)
    den = np.linalg.norm(y - y.mean())
    if den == 0:
        return float("nan")
    with np.errstate(over="ignore", invalid="ignore"):
        err = np.linalg.norm(y - yhat)
    if not np.isfinite(err):  # a diverging (unstable) simulation
        return float("-inf")
    return float(100.0 * (1.0 - err / den))


@dataclass(frozen=True)
class ResidualTest:
    """Whiteness and independence tests of one-step prediction residuals.

    ``autocorrelation[i]`` is the normalized autocorrelation at ``lags[i]`` (lags 0…M);
    ``cross_correlation[i]`` the normalized residual–input cross-correlation at
    ``cross_lags[i]`` (−M…M; positive lag = input leads). ``bound`` is the 99 % band
    ``z₀.₉₉₅ / √N``. A test passes when at most ``ceil(1 % of the lags)`` lie outside it and
    none lies beyond 1.5× the band.
    """

    lags: np.ndarray
    autocorrelation: np.ndarray
    cross_lags: np.ndarray
    cross_correlation: np.ndarray
    bound: float
    autocorrelation_ok: bool
    cross_correlation_ok: bool

    def to_dict(self) -> dict:
        return {
            "lags": self.lags.tolist(),
            "autocorrelation": self.autocorrelation.tolist(),
            "cross_lags": self.cross_lags.tolist(),
            "cross_correlation": self.cross_correlation.tolist(),
            "bound": self.bound,
            "autocorrelation_ok": self.autocorrelation_ok,
            "cross_correlation_ok": self.cross_correlation_ok,
        }


def _xcorr(a, b, max_lag):
    """Normalized sum_k a(k) b(k - lag) for lag = -max_lag..max_lag.

    Summed over blocks of :data:`BLOCK` samples so that every lag reuses data in cache
    (the same sums as one dot product per lag, in a different order).
    """
    n = a.size
    out = np.zeros(2 * max_lag + 1)
    with single_threaded():
        _xcorr_blocks(a, b, max_lag, n, out)
        den = np.sqrt((a @ a) * (b @ b))
    return out / den if den > 0 else np.zeros_like(out)  # zero residuals: nothing correlates


def _xcorr_blocks(a, b, max_lag, n, out) -> None:
    for s0 in range(0, n, BLOCK):
        s1 = min(s0 + BLOCK, n)
        for i, lag in enumerate(range(-max_lag, max_lag + 1)):
            # k in [s0, s1) with 0 <= k - lag < n
            k0, k1 = max(s0, lag), min(s1, n + lag)
            if k1 > k0:
                out[i] += a[k0:k1] @ b[k0 - lag : k1 - lag]


def _within_band(r: np.ndarray, bound: float) -> bool:
    """At most ceil(1 %) of the lags outside the 99 % band, none beyond 1.5× the band.

    A single chance exceedance is expected among ~50 lags at 99 %; a lag far outside
    (|r| > 1.5·bound, probability about 1e-4 per lag for white residuals) is not chance.
    """
    outside = np.abs(r) > bound
    return bool(outside.sum() <= np.ceil(0.01 * r.size) and np.all(np.abs(r) <= 1.5 * bound))


def residual_tests(residuals, u, *, max_lag: int = RESIDUAL_LAGS) -> ResidualTest:
    """Residual autocorrelation and residual–input cross-correlation tests (lags ±max_lag)."""
    e = np.asarray(residuals, dtype=float)
    u = np.asarray(u, dtype=float)
    e = e - e.mean()
    u = u - u.mean()
    n = e.size
    max_lag = min(max_lag, n - 2)
    bound = CONFIDENCE_Z99 / np.sqrt(n)
    auto = _xcorr(e, e, max_lag)[max_lag:]
    cross = _xcorr(e, u, max_lag)
    auto_ok = _within_band(auto[1:], bound)
    cross_ok = _within_band(cross, bound)
    return ResidualTest(
        lags=np.arange(max_lag + 1),
        autocorrelation=auto,
        cross_lags=np.arange(-max_lag, max_lag + 1),
        cross_correlation=cross,
        bound=float(bound),
        autocorrelation_ok=bool(auto_ok),
        cross_correlation_ok=bool(cross_ok),
    )


@dataclass(frozen=True)
class ValidationResult:
    """Fit and residual statistics of a model on one data set (operating point removed)."""

    simulation_percent: float
    prediction_percent: float
    prediction_steps: int
    residuals: ResidualTest
    y: np.ndarray
    y_sim: np.ndarray

    def fit_dict(self) -> dict:
        return {
            "simulation_percent": self.simulation_percent,
            "prediction_percent": self.prediction_percent,
            "prediction_steps": self.prediction_steps,
        }


def validate_model(model: ArxModel, u, y, *, steps: int = PREDICTION_STEPS) -> ValidationResult:
    """Simulation fit %, ``steps``-ahead prediction fit % and residual tests on (u, y)."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    start = max(model.na, model.nk + model.nb - 1)
    ysim = simulate_compare(model, u, y)
    ypred = predict_arx(model, u, y, steps=steps)
    e1 = y - predict_arx(model, u, y, steps=1)
    start_k = start + steps - 1
    return ValidationResult(
        simulation_percent=fit_percent(y[start:], ysim[start:]),
        prediction_percent=fit_percent(y[start_k:], ypred[start_k:]),
        prediction_steps=int(steps),
        residuals=residual_tests(e1[start:], u[start:]),
        y=y,
        y_sim=ysim,
    )
