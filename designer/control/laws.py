"""Control laws: integrator-chain gains, the chain fit for identified models, robust feedback
linearization (RFL), smooth real twisting SOSM (thesis eq. 3.3.5) and sliding-mode baselines.

Every law here is a controller object with ``reset()`` and ``step(y, r=0.0) -> u`` (the same
interface as :class:`designer.runtime.Controller`), so the simulator treats all alike.
The RFL controller that ships is :class:`designer.runtime.Controller` itself; build its
``gains.json`` section with :func:`rfl_section`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from designer.control.observers import DriftObserver, default_lambdas
from designer.runtime import DEFAULT_DISCRETIZATION, DEFAULT_U_MAX, DEFAULT_U_MIN, Controller
from identification.errors import ConfigError, DesignerWarning

__all__ = [
    "chain_gains",
    "chain_lqr",
    "ChainFit",
    "ChainFitResult",
    "fit_chain",
    "RelativeDegreeChoice",
    "choose_relative_degree",
    "rfl_section",
    "rfl_controller",
    "ObserverController",
    "SmoothTwistingController",
    "smooth_twisting_law",
    "LinearChainLaw",
    "SMCLaw",
    "TwistingLaw",
    "SuperTwistingLaw",
    "FIT_WARN_ERROR",
    "B0_SPREAD_WARN",
]

#: Relative RMS error of the chain fit above which a warning is raised.
FIT_WARN_ERROR = 0.35
#: Ratio max(b0)/min(b0) across models above which a warning is raised (RFL needs
#: 0 < b/b0 < 2 for the drift-estimation loop to contract, roughly).
B0_SPREAD_WARN = 2.0


# ---------------------------------------------------------------------------- chain gains
def chain_gains(poles) -> np.ndarray:
    """Gains ``[k1 … kr]`` of ``v = −k1 ξ1 − … − kr ξr`` on the chain ``ξ1' = ξ2 … ξr' = v``.

    ``s^r + kr s^{r−1} + … + k1`` has the given roots.

    Parameters
    ----------
    poles : sequence of complex, length r
        Closed-loop poles (conjugate pairs together).

    Returns
    -------
    ndarray, shape (r,)

    Examples
    --------
    >>> chain_gains([-8, -10, -12]).tolist()
    [960.0, 296.0, 30.0]
    """
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if p.size == 0:
        raise ConfigError("chain_gains: expected at least one pole")
    coeffs = np.poly(p)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * max(1.0, np.max(np.abs(coeffs))):
        raise ConfigError(f"chain_gains: poles must come in conjugate pairs, got {p.tolist()}")
    return coeffs.real[1:][::-1].copy()


def _chain(r: int):
    A = np.eye(r, k=1)
    B = np.zeros((r, 1))
    B[-1, 0] = 1.0
    return A, B


def chain_lqr(r: int, *, q=None, rho: float = 1.0) -> np.ndarray:
    """LQR gains on the r-integrator chain: minimise ∫ ξᵀQξ + ρ v² dt.

    Parameters
    ----------
    r : int
    q : sequence of float (r,) or ndarray (r, r), optional
        State weight (diagonal if a vector); default identity.
    rho : float

    Returns
    -------
    ndarray, shape (r,)
        ``[k1 … kr]`` for ``v = −k·ξ`` (python-control ``lqr``).
    """
    A, B = _chain(r)
    Q = np.eye(r) if q is None else np.asarray(q, dtype=float)
    if Q.ndim == 1:
        Q = np.diag(Q)
    K, _, _ = control.lqr(A, B, Q, np.array([[rho]]))
    return np.asarray(K, dtype=float).reshape(-1)


# ---------------------------------------------------------------------------- chain fit
@dataclass(frozen=True)
class ChainFit:
    """Fit of ``y^{(r)} ≈ b0 u`` to a frequency response over a band.

    Attributes
    ----------
    r : int
    b0 : float
        Weighted least-squares real constant fitting ``q(ω) = G(jω)(jω)^r`` with relative
        weights ``1/|q|²`` (sign included).
    error : float
        Relative RMS misfit ``sqrt(mean |q − b0|² / |q|²)`` (0 = a perfect chain).
    max_phase_deg : float
        Largest phase of ``q/b0`` over the band, degrees.
    """

    r: int
    b0: float
    error: float
    max_phase_deg: float

    @property
    def fit_percent(self) -> float:
        return 100.0 * (1.0 - self.error)


@dataclass(frozen=True)
class ChainFitResult:
    """Chain fits for r = 1 … r_max and the chosen relative degree.

    Attributes
    ----------
    fits : tuple of ChainFit
    r : int
        Chosen relative degree (smallest fit error).
    b0 : float
    band : tuple of float
        (w_lo, w_hi), rad/s.
    markov_b0 : float
        ``C A^{r−1} B`` of the chosen r (what the thesis used), for comparison.
    nonminimum_phase_zeros : tuple of complex
    warnings : tuple of str
    """

    fits: tuple
    r: int
    b0: float
    band: tuple
    markov_b0: float
    nonminimum_phase_zeros: tuple
    warnings: tuple = field(default=())

    def fit(self, r: int) -> ChainFit:
        return self.fits[r - 1]

    @property
    def minimum_phase(self) -> bool:
        return len(self.nonminimum_phase_zeros) == 0


def _as_ss(sys) -> control.StateSpace:
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise ConfigError(f"fit_chain: expected a control.StateSpace, got {type(sys).__name__}")
    if not control.isctime(sys, strict=True):
        raise ConfigError("fit_chain: expected a continuous-time model (dt = 0)")
    return sys


def fit_chain(sys, *, band, r_max: int = 3, n_points: int = 200,
              warn: bool = True) -> ChainFitResult:
    """Fit the integrator-chain approximation ``y^{(r)} ≈ b0 u`` over a frequency band.

    Identified Tustin models are biproper (D ≠ 0): their Markov parameters ``C A^{r−1} B``
    describe the response above the Nyquist frequency of the identification, not the band
    the controller acts in, so b0 is fitted to ``Re{G(jω)(jω)^r}`` over ``band`` instead,
    and r is chosen where that fit is best.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous SISO model.
    band : (float, float)
        Intended closed-loop band (w_lo, w_hi), rad/s.
    r_max : int
    n_points : int
        Log-spaced frequencies in the band.
    warn : bool
        Emit :class:`DesignerWarning` for failed assumptions (also listed in ``warnings``).

    Returns
    -------
    ChainFitResult
    """
    sys = _as_ss(sys)
    w_lo, w_hi = (float(b) for b in band)
    if not 0 < w_lo < w_hi:
        raise ConfigError(f"fit_chain: band expected 0 < w_lo < w_hi, got {band}")
    w = np.logspace(np.log10(w_lo), np.log10(w_hi), n_points)
    G = np.asarray(sys(1j * w)).reshape(-1)
    fits = []
    for r in range(1, r_max + 1):
        q = G * (1j * w) ** r
        wts = 1.0 / np.abs(q) ** 2
        b0 = float(np.sum(q.real * wts) / np.sum(wts))
        err = float(np.sqrt(np.mean(np.abs(q - b0) ** 2 * wts)))
        phase = (float(np.max(np.abs(np.angle(q * np.sign(b0), deg=True)))) if b0 != 0
                 else 180.0)
        fits.append(ChainFit(r=r, b0=b0, error=err, max_phase_deg=phase))
    best = min(fits, key=lambda f: f.error)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    markov = float((C @ np.linalg.matrix_power(A, best.r - 1) @ B).item())
    zeros = np.asarray(sys.zeros())
    nmp = tuple(complex(z) for z in zeros if z.real > 0)
    msgs = []
    if nmp:
        msgs.append(
            "model has non-minimum-phase zeros "
            f"{[f'{z.real:.3g}{z.imag:+.3g}j' for z in nmp]} (unstable zero dynamics: "
            "feedback linearization assumption 4.1 fails)"
        )
    if best.error > FIT_WARN_ERROR:
        msgs.append(f"chain fit is poor: best r={best.r} has relative error {best.error:.2f} "
                    f"over {w_lo:g}..{w_hi:g} rad/s (> {FIT_WARN_ERROR})")
    if markov != 0 and np.sign(markov) != np.sign(best.b0):
        msgs.append(f"Markov parameter C A^{best.r - 1} B = {markov:.3g} and the fitted "
                    f"b0 = {best.b0:.3g} have opposite signs")
    if warn:
        for m in msgs:
            warnings.warn(m, DesignerWarning, stacklevel=2)
    return ChainFitResult(fits=tuple(fits), r=best.r, b0=best.b0, band=(w_lo, w_hi),
                          markov_b0=markov, nonminimum_phase_zeros=nmp, warnings=tuple(msgs))


@dataclass(frozen=True)
class RelativeDegreeChoice:
    """One relative degree and one b0 for a set of models (polytope vertices).

    Attributes
    ----------
    r : int
        Minimises the worst chain-fit error over the models.
    b0 : float
        b0 of the nominal model (``nominal`` index), else the median of the per-model b0.
    b0_per_model : ndarray, shape (M,)
        Fitted b0 of each model at the chosen r.
    b0_spread : tuple of float
        (min, max) of ``b0_per_model``.
    errors : ndarray, shape (M, r_max)
        Fit errors per model and r.
    fits : tuple of ChainFitResult
    warnings : tuple of str
    """

    r: int
    b0: float
    b0_per_model: np.ndarray
    b0_spread: tuple
    errors: np.ndarray
    fits: tuple
    warnings: tuple = field(default=())


def choose_relative_degree(models, *, band, r_max: int = 3, nominal: int | None = None,
                           names=None, warn: bool = True) -> RelativeDegreeChoice:
    """Choose one r and one b0 for all ``models`` from their chain fits over ``band``.

    Parameters
    ----------
    models : sequence of control.StateSpace
    band : (float, float)
        rad/s.
    nominal : int, optional
        Index of the nominal model whose b0 is used; default the median b0.
    names : sequence of str, optional
        Model names for the messages.
    """
    models = list(models)
    if not models:
        raise ConfigError("choose_relative_degree: expected at least one model")
    names = list(names) if names is not None else [f"model {i}" for i in range(len(models))]
    fits = tuple(fit_chain(m, band=band, r_max=r_max, warn=False) for m in models)
    errors = np.array([[f.error for f in res.fits] for res in fits])
    r = int(np.argmin(errors.max(axis=0))) + 1
    b0s = np.array([res.fit(r).b0 for res in fits])
    b0 = float(b0s[nominal]) if nominal is not None else float(np.median(b0s))
    msgs = []
    for name, res in zip(names, fits, strict=True):
        if not res.minimum_phase:
            msgs.append(f"{name}: " + res.warnings[0])
        err = res.fit(r).error
        if err > FIT_WARN_ERROR:
            msgs.append(f"{name}: chain fit at r={r} is poor (relative error {err:.2f})")
    if np.any(np.sign(b0s) != np.sign(b0)):
        msgs.append(f"b0 changes sign across models at r={r}: {np.round(b0s, 4).tolist()}")
    elif np.max(np.abs(b0s)) / np.min(np.abs(b0s)) > B0_SPREAD_WARN:
        msgs.append(f"b0 spread across models is large at r={r}: "
                    f"{np.round(b0s, 4).tolist()} (ratio > {B0_SPREAD_WARN})")
    if warn:
        for m in msgs:
            warnings.warn(m, DesignerWarning, stacklevel=2)
    return RelativeDegreeChoice(r=r, b0=b0, b0_per_model=b0s,
                                b0_spread=(float(b0s.min()), float(b0s.max())),
                                errors=errors, fits=fits, warnings=tuple(msgs))


# ---------------------------------------------------------------------------- RFL
def rfl_section(*, relative_degree: int, b0: float, k, order: int, L: float, lambdas=None,
                lambda_form: str = "nonrecursive",
                discretization: str = DEFAULT_DISCRETIZATION, substeps: int = 1) -> dict:
    """The ``rfl`` section of ``gains.json`` (keys as in :mod:`designer.runtime`)."""
    k = np.asarray(k, dtype=float).reshape(-1)
    if k.size != relative_degree:
        raise ConfigError(f"rfl: expected {relative_degree} chain gains, got {k.size}")
    if lambdas is None:
        lam, lambda_form = default_lambdas(order), "nonrecursive"
    else:
        lam = np.asarray(lambdas, dtype=float).reshape(-1)
    return {
        "relative_degree": int(relative_degree), "b0": float(b0), "k": k.tolist(),
        "observer": {"order": int(order), "lambda": lam.tolist(), "lambda_form": lambda_form,
                     "L": float(L), "discretization": discretization,
                     "substeps": int(substeps)},
    }


def rfl_controller(*, dt: float, u_min: float = DEFAULT_U_MIN, u_max: float = DEFAULT_U_MAX,
                   **section) -> Controller:
    """A runtime :class:`~designer.runtime.Controller` (kind "rfl") from :func:`rfl_section`
    arguments."""
    doc = {"dt": dt, "actuator": {"u_min": u_min, "u_max": u_max}, "rfl": rfl_section(**section)}
    return Controller.from_design(doc, kind="rfl")


# ---------------------------------------------------------------------------- laws
def _sat(u, lo, hi):
    return lo if u < lo else hi if u > hi else u


def _sgn(x):
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


class LinearChainLaw:
    """``u = (1/b0)(−f̂ − k·ξ̂)`` (the RFL / ADRC law). Set ``compensate=False`` to drop f̂."""

    def __init__(self, k, b0: float, *, compensate: bool = True):
        self.k = np.asarray(k, dtype=float).reshape(-1)
        self.b0 = float(b0)
        self.compensate = compensate

    def reset(self):
        pass

    def __call__(self, xi, f, dt):
        v = -float(self.k @ xi) - (f if self.compensate else 0.0)
        return v / self.b0


class SMCLaw:
    """First-order SMC on ``s = ξ_r + c_{r−1} ξ_{r−1} + … + c_1 ξ_1``.

    ``u = −(gain/b0) sign(s)`` (``boundary=None``) or ``−(gain/b0) sat(s/φ)`` (boundary
    layer φ). With ``compensate=True`` the drift estimate is subtracted as well.
    """

    def __init__(self, c, gain: float, b0: float, *, boundary: float | None = None,
                 compensate: bool = False):
        self.c = np.asarray(c, dtype=float).reshape(-1)
        self.gain = float(gain)
        self.b0 = float(b0)
        self.boundary = boundary
        self.compensate = compensate

    def reset(self):
        pass

    def __call__(self, xi, f, dt):
        s = float(xi[-1] + self.c @ xi[:-1])
        sw = _sgn(s) if self.boundary is None else _sat(s / self.boundary, -1.0, 1.0)
        return (-self.gain * sw - (f if self.compensate else 0.0)) / self.b0


class TwistingLaw:
    """Twisting algorithm for r = 2: ``u = −(1/b0)(r1 sign ξ1 + r2 sign ξ2)``, r1 > r2 > 0."""

    def __init__(self, r1: float, r2: float, b0: float):
        if not r1 > r2 > 0:
            raise ConfigError(f"twisting: expected r1 > r2 > 0, got {r1}, {r2}")
        self.r1, self.r2, self.b0 = float(r1), float(r2), float(b0)

    def reset(self):
        pass

    def __call__(self, xi, f, dt):
        return -(self.r1 * _sgn(xi[0]) + self.r2 * _sgn(xi[1])) / self.b0


class SuperTwistingLaw:
    """Super-twisting (eq. 2.4.2) on ``s = ξ_r + c·ξ_{1..r−1}``:
    ``u = (1/b0)(−λ|s|^{1/2} sign s + w)``, ``w' = −α sign s`` (w integrated at dt)."""

    def __init__(self, c, lam: float, alpha: float, b0: float):
        self.c = np.asarray(c, dtype=float).reshape(-1)
        self.lam, self.alpha, self.b0 = float(lam), float(alpha), float(b0)
        self.w = 0.0

    def reset(self):
        self.w = 0.0

    def __call__(self, xi, f, dt):
        s = float(xi[-1] + self.c @ xi[:-1])
        u = (-self.lam * math.sqrt(abs(s)) * _sgn(s) + self.w) / self.b0
        self.w -= self.alpha * _sgn(s) * dt
        return u


def smooth_twisting_law(sigma0: float, sigma1: float, *, k1: float, k2: float,
                        p: float) -> float:
    """``−k1 |σ0|^{(p−2)/p} sign σ0 − k2 |σ1|^{(p−2)/(p−1)} sign σ1`` (eq. 3.2.2), p ≥ 2."""
    return (-k1 * abs(sigma0) ** ((p - 2) / p) * _sgn(sigma0)
            - k2 * abs(sigma1) ** ((p - 2) / (p - 1)) * _sgn(sigma1))


class ObserverController:
    """Observer + law + actuator limit with the runtime's timing.

    ``u[k] = sat(law(ξ̂[k], f̂[k]))``, then the observer advances with ``e[k]`` and the
    saturated ``u[k]``. ``observer`` is a :class:`StateDisturbanceObserver` or an
    :class:`ExtendedStateObserver`.
    """

    def __init__(self, observer, law, *, u_min: float = DEFAULT_U_MIN,
                 u_max: float = DEFAULT_U_MAX):
        self.observer = observer
        self.law = law
        self.u_min, self.u_max = float(u_min), float(u_max)
        self.dt = observer.dt

    def reset(self):
        self.observer.reset()
        self.law.reset()

    def step(self, y, r=0.0) -> float:
        e = float(y) - float(r)
        u = _sat(self.law(self.observer.xi, self.observer.f, self.dt), self.u_min, self.u_max)
        self.observer.step(e, u)
        return u


class SmoothTwistingController:
    """Smooth real twisting SOSM with drift compensation (thesis eq. 3.3.5, r = 2).

    Measurements ``y = (y0, y1)`` and references ``r = (r0, r1)`` give σ0 = y0 − r0 and
    σ1 = y1 − r1; the :class:`DriftObserver` runs on σ1 and

    ``u = (1/b)(−f̂ − k1 |σ0|^{(p−2)/p} sign σ0 − k2 |σ̂1|^{(p−2)/(p−1)} sign σ̂1)``.

    Parameters
    ----------
    b : float
        Input gain of ``σ'' = f + b u``.
    k1, k2 : float
        Positive gains (thesis: 5, 6).
    p : float
        ≥ 2 (thesis: p = 3 = m + 2 with the observer order m = 1).
    observer : DriftObserver
    """

    #: the simulator passes the measurement vector (σ0, σ1), not a scalar
    vector_measurement = True

    def __init__(self, *, b: float, k1: float, k2: float, p: float, observer: DriftObserver,
                 u_min: float = -math.inf, u_max: float = math.inf):
        if not (k1 > 0 and k2 > 0 and p >= 2):
            raise ConfigError(f"smooth twisting: expected k1, k2 > 0 and p >= 2, got "
                              f"{k1}, {k2}, {p}")
        self.b, self.k1, self.k2, self.p = float(b), float(k1), float(k2), float(p)
        self.observer = observer
        self.dt = observer.dt
        self.u_min, self.u_max = float(u_min), float(u_max)

    def reset(self):
        self.observer.reset()

    def step(self, y, r=(0.0, 0.0)) -> float:
        s0 = float(y[0]) - float(r[0])
        s1 = float(y[1]) - float(r[1])
        s1_hat = float(self.observer.z[0])
        f_hat = float(self.observer.z[1])
        v = smooth_twisting_law(s0, s1_hat, k1=self.k1, k2=self.k2, p=self.p)
        u = _sat((v - f_hat) / self.b, self.u_min, self.u_max)
        self.observer.step(s1, u)
        return u
