"""Observers: HOSM state-disturbance observer (thesis eq. 4.3.1), drift observer (eq. 3.3.1)
and the linear extended state observer of ADRC (the peer for comparison).

The HOSM arithmetic is the one in :mod:`designer.runtime` (:func:`~designer.runtime.hosm_advance`),
so an observer built here and the deployed controller compute bit-identical estimates.

Form and gains
--------------
For an output y with ``y^{(r)} = f(t, ·) + b0 u`` and ``|f^{(m−r+1)}| ≤ L`` the observer of
order m (m + 1 states, ``r ≤ m``) is, in the non-recursive form with ``σ = ξ̂1 − y``::

    ξ̂_i' = −λ_i L^{i/(m+1)} |σ|^{(m+1−i)/(m+1)} sign σ + ξ̂_{i+1} (+ b0 u if i = r),  i ≤ m
    ξ̂_{m+1}' = −λ_{m+1} L sign σ

so that ``ξ̂_1 … ξ̂_r`` estimate ``y … y^{(r−1)}`` and ``f̂ = ξ̂_{r+1}`` the drift, in finite
time without noise (thesis Theorem 4.1). Default gains come from Levant's recursive sequence
``1.1, 1.5, 2, 3, 5, 8`` converted with :func:`~designer.runtime.recursive_to_nonrecursive`
(m = 2: 2, 2.12, 1.1; m = 3: 3, 4.16, 3.06, 1.1). The thesis prints gains in the recursive
form (eq. 4.4.5, 5.7.2); pass those with ``lambda_form="recursive"`` in the thesis's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from designer.runtime import (
    DEFAULT_DISCRETIZATION,
    DISCRETIZATIONS,
    expm,
    hosm_advance,
    hosm_injection_gains,
    hosm_matrices,
    recursive_to_nonrecursive,
)
from identification.errors import ConfigError

__all__ = [
    "LEVANT_RECURSIVE",
    "default_lambdas",
    "recursive_to_nonrecursive",
    "StateDisturbanceObserver",
    "DriftObserver",
    "ExtendedStateObserver",
    "LipschitzEstimate",
    "estimate_lipschitz",
    "eso_gains",
]

#: Levant's (2003) recursive differentiator gains, innermost (sign term) first.
LEVANT_RECURSIVE = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)


def default_lambdas(order: int) -> np.ndarray:
    """Non-recursive default gains ``[λ_1 … λ_{m+1}]`` for observer order m (1 ≤ m ≤ 5)."""
    if not 1 <= order <= len(LEVANT_RECURSIVE) - 1:
        raise ConfigError(f"observer order: expected 1..{len(LEVANT_RECURSIVE) - 1}, got {order}")
    return recursive_to_nonrecursive(LEVANT_RECURSIVE[: order + 1])


class StateDisturbanceObserver:
    """Robust state-disturbance observer (HOSM, thesis eq. 4.3.1), sampled at ``dt``.

    Parameters
    ----------
    order : int
        m, the observer has m + 1 states; ``relative_degree ≤ order``.
    relative_degree : int
        r, the input ``b0 u`` is injected into ``ξ̂_r'``.
    L : float
        Lipschitz constant: bound on ``|f^{(m−r+1)}|`` (see :func:`estimate_lipschitz`).
    dt : float
        Sample time, s.
    b0 : float
        Nominal input gain (sign included).
    lambdas : sequence of float, optional
        m + 1 gains; default :func:`default_lambdas`.
    lambda_form : {"nonrecursive", "recursive"}
        Form of ``lambdas`` (recursive: thesis order λ_1 … λ_{m+1}).
    discretization : {"taylor", "euler"}
    substeps : int
        Sub-intervals per sample (measurement held).
    """

    def __init__(self, *, order: int, relative_degree: int, L: float, dt: float, b0: float,
                 lambdas=None, lambda_form: str = "nonrecursive",
                 discretization: str = DEFAULT_DISCRETIZATION, substeps: int = 1):
        if not 1 <= relative_degree <= order:
            raise ConfigError(
                f"observer: expected 1 <= relative_degree <= order, got r={relative_degree}, "
                f"order={order}"
            )
        if not (L > 0 and dt > 0 and substeps >= 1):
            raise ConfigError(f"observer: expected L > 0, dt > 0, substeps >= 1, got L={L}, "
                              f"dt={dt}, substeps={substeps}")
        if discretization not in DISCRETIZATIONS:
            raise ConfigError(f"observer discretization: expected one of {DISCRETIZATIONS}, "
                              f"got {discretization!r}")
        if lambdas is None:
            lam = default_lambdas(order)
        else:
            lam = np.asarray(lambdas, dtype=float).reshape(-1)
            if lam.size != order + 1 or np.any(lam <= 0):
                raise ConfigError(f"observer lambdas: expected {order + 1} positive gains, "
                                  f"got {lam.tolist()}")
            if lambda_form == "recursive":
                lam = recursive_to_nonrecursive(lam)
            elif lambda_form != "nonrecursive":
                raise ConfigError(f"observer lambda_form: expected 'nonrecursive' or "
                                  f"'recursive', got {lambda_form!r}")
        self.order = int(order)
        self.relative_degree = int(relative_degree)
        self.L = float(L)
        self.dt = float(dt)
        self.b0 = float(b0)
        self.lambdas = lam
        self.discretization = discretization
        self.substeps = int(substeps)
        self._h = self.dt / self.substeps
        self._T, self._c = hosm_matrices(self.order, self.relative_degree, self.b0, self.dt,
                                         self.substeps, discretization)
        self._g = hosm_injection_gains(lam, self.L)
        self.reset()

    def reset(self, z0=None) -> None:
        """Set the state (default zeros), shape (m + 1,)."""
        self.z = np.zeros(self.order + 1) if z0 is None else np.array(z0, dtype=float)

    @property
    def xi(self) -> np.ndarray:
        """``[ξ̂_1 … ξ̂_r]``: estimates of y … y^{(r−1)}."""
        return self.z[: self.relative_degree].copy()

    @property
    def f(self) -> float:
        """Drift estimate ``f̂ = ξ̂_{r+1}``."""
        return float(self.z[self.relative_degree])

    @property
    def derivatives(self) -> np.ndarray:
        """Estimates of the drift's derivatives ``ξ̂_{r+2} …`` (may be empty)."""
        return self.z[self.relative_degree + 1:].copy()

    def step(self, y: float, u: float) -> tuple[np.ndarray, float]:
        """Advance one period with ``y`` and ``u`` held; returns ``(ξ̂_1..ξ̂_r, f̂)`` after it."""
        hosm_advance(self.z, float(y), float(u), self._T, self._c, self._g, self._h,
                     self.substeps)
        return self.xi, self.f

    def section(self) -> dict:
        """The ``rfl.observer`` sub-document of ``gains.json`` for this observer."""
        return {"order": self.order, "lambda": self.lambdas.tolist(),
                "lambda_form": "nonrecursive", "L": self.L,
                "discretization": self.discretization, "substeps": self.substeps}


class DriftObserver(StateDisturbanceObserver):
    """Robust disturbance observer of chapter 3 (eq. 3.3.1) for ``σ'' = f + b u``.

    σ0 and σ1 = σ' are measured; the observer runs on σ1 with relative degree 1, so that
    ``ŝ1 → σ1`` and ``f̂ → f``, and its order m sets how many derivatives of f are tracked
    (|f^{(m−1)}| ≤ L). The thesis's DC-motor example (eq. 3.4.4) is m = 1.

    Parameters
    ----------
    order : int
        m ≥ 1 (m + 1 states).
    L, dt, b : float
        Lipschitz constant, sample time (s) and input gain.
    lambdas, lambda_form, discretization, substeps
        As in :class:`StateDisturbanceObserver`.
    """

    def __init__(self, *, order: int = 1, L: float, dt: float, b: float, lambdas=None,
                 lambda_form: str = "nonrecursive",
                 discretization: str = DEFAULT_DISCRETIZATION, substeps: int = 1):
        super().__init__(order=order, relative_degree=1, L=L, dt=dt, b0=b, lambdas=lambdas,
                         lambda_form=lambda_form, discretization=discretization,
                         substeps=substeps)

    def step(self, sigma1: float, u: float) -> tuple[float, float]:
        """Advance with the measured σ1 and u; returns ``(σ̂1, f̂)``."""
        hosm_advance(self.z, float(sigma1), float(u), self._T, self._c, self._g, self._h,
                     self.substeps)
        return float(self.z[0]), float(self.z[1])


def eso_gains(relative_degree: int, bandwidth: float) -> np.ndarray:
    """ADRC bandwidth parameterization: observer poles all at ``−ω_o``.

    Returns ``l`` (shape (r + 1,)) with ``s^{r+1} + l_1 s^r + … + l_{r+1} = (s + ω_o)^{r+1}``,
    i.e. ``l_i = C(r+1, i) ω_o^i`` (Gao 2003).
    """
    n1 = relative_degree + 1
    return np.array([math.comb(n1, i) * bandwidth**i for i in range(1, n1 + 1)], dtype=float)


class ExtendedStateObserver:
    """Linear extended state observer (ADRC) for ``y^{(r)} = f + b0 u``, ZOH-discretized.

    ``z' = A z + b0 B u + l (y − z_1)`` on the chain with the extended state ``z_{r+1} = f``,
    gains from :func:`eso_gains`. The same linear form as the LMI observer, so the ESO +
    linear law runs through the ``"lmi"`` runtime kernel (:meth:`linear_controller`).

    Parameters
    ----------
    relative_degree : int
    bandwidth : float
        ω_o, rad/s.
    dt : float
        Sample time, s.
    b0 : float
    """

    def __init__(self, *, relative_degree: int, bandwidth: float, dt: float, b0: float):
        if relative_degree < 1 or bandwidth <= 0 or dt <= 0 or b0 == 0:
            raise ConfigError(
                "ESO: expected relative_degree >= 1, bandwidth > 0, dt > 0, b0 != 0, got "
                f"{relative_degree}, {bandwidth}, {dt}, {b0}"
            )
        self.relative_degree = r = int(relative_degree)
        self.bandwidth = float(bandwidth)
        self.dt = float(dt)
        self.b0 = float(b0)
        n1 = r + 1
        self.l = eso_gains(r, bandwidth)
        A = np.eye(n1, k=1)
        B = np.zeros((n1, 1))
        B[r - 1, 0] = b0
        Lc = self.l.reshape(n1, 1)
        C = np.zeros((1, n1))
        C[0, 0] = 1.0
        self.A, self.B, self.C = A, B, C
        big = np.zeros((n1 + 2, n1 + 2))
        big[:n1, :n1] = (A - Lc @ C) * dt
        big[:n1, n1:] = np.hstack([B, Lc]) * dt
        E = expm(big)
        self.Phi = E[:n1, :n1].copy()
        self.Gamma = E[:n1, n1:].copy()
        self.reset()

    def reset(self, z0=None) -> None:
        self.z = np.zeros(self.relative_degree + 1) if z0 is None else np.array(z0, float)

    xi = StateDisturbanceObserver.xi
    f = StateDisturbanceObserver.f

    def step(self, y: float, u: float) -> tuple[np.ndarray, float]:
        """Advance one period; returns ``(ξ̂_1..ξ̂_r, f̂)``."""
        self.z = self.Phi @ self.z + self.Gamma @ np.array([float(u), float(y)])
        return self.xi, self.f

    def linear_controller(self, k) -> dict:
        """``lmi``-kind section running ``u = (1/b0)(−f̂ − k·ξ̂)`` with this observer (no
        certificate: ``status`` is ``"uncertified"``; the observer runs on ``y − y0``)."""
        k = np.asarray(k, dtype=float).reshape(-1)
        if k.size != self.relative_degree:
            raise ConfigError(f"ESO law: expected {self.relative_degree} gains, got {k.size}")
        K = -np.concatenate([k, [1.0]]) / self.b0
        from designer.control.deploy import observer_form_controller

        return {"status": "uncertified",
                "controller": observer_form_controller(self.Phi, self.Gamma, K.reshape(1, -1))}


@dataclass(frozen=True)
class LipschitzEstimate:
    """Data-based Lipschitz constant for the HOSM observer.

    Attributes
    ----------
    L : float
        ``safety × quantile(|f^{(m−r+1)}|)``.
    raw_max, raw_quantile : float
        Max and quantile of the estimated derivative magnitude (before the safety factor).
    derivative_order : int
        m − r + 1.
    """

    L: float
    raw_max: float
    raw_quantile: float
    derivative_order: int


def estimate_lipschitz(y, u, dt: float, *, order: int, relative_degree: int, b0: float,
                       quantile: float = 0.99, safety: float = 2.0,
                       window_s: float | None = None) -> LipschitzEstimate:
    """Estimate L = bound on ``|f^{(m−r+1)}|`` with ``f = y^{(r)} − b0 u`` from recorded data.

    Derivatives are taken by Savitzky–Golay smoothing differentiation (polynomial degree
    m + 3 over a window of ``window_s`` seconds, default 40 samples), the quantile of the
    magnitude is multiplied by ``safety``. Noise inflates the estimate; that is on the safe
    side for the observer's convergence but costs noise amplification.

    Parameters
    ----------
    y, u : array_like, shape (N,)
        Output and input sampled at dt (same units as the model).
    """
    from scipy.signal import savgol_filter

    y = np.asarray(y, dtype=float).reshape(-1)
    u = np.asarray(u, dtype=float).reshape(-1)
    if y.shape != u.shape:
        raise ConfigError(f"estimate_lipschitz: y and u must have the same length, got "
                          f"{y.size} and {u.size}")
    q = order - relative_degree + 1
    deg = order + 3
    win = int(round(window_s / dt)) if window_s else 40
    win = max(win | 1, deg + 2 | 1)
    if y.size < win:
        raise ConfigError(f"estimate_lipschitz: need at least {win} samples, got {y.size}")
    dy = savgol_filter(y, win, deg, deriv=order + 1, delta=dt)
    du = savgol_filter(u, win, deg, deriv=q, delta=dt) if q > 0 else u
    d = np.abs(dy - b0 * du)
    d = d[win:-win] if d.size > 3 * win else d
    raw_q = float(np.quantile(d, quantile))
    return LipschitzEstimate(L=safety * raw_q, raw_max=float(d.max()), raw_quantile=raw_q,
                             derivative_order=q)
