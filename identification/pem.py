"""Output-error and Box–Jenkins prediction-error estimation (PEM).

Model (Ljung, *System Identification*, 2nd ed., sec. 4.2)::

    y(k) = B(q)/F(q) u(k − nk) + c/F(q) + C(q)/D(q) e(k)
    F(q) = 1 + f1 q⁻¹ + … + f_nf q⁻ⁿᶠ,  C(q) = 1 + c1 q⁻¹ + …,  D(q) = 1 + d1 q⁻¹ + …

``c`` is the optional constant (the operating-point offset, in the same place as ARX's: the
simulated output is ``(B u + c)/F``, exactly what :func:`identification.validation.simulate_arx`
computes for an :class:`~identification.arx.ArxModel` with ``a = f``). Output error (OE) is
``C = D = 1``; Box–Jenkins (BJ) estimates ``C, D`` of orders ``nc, nd`` too.

The parameters minimize the sum of squared prediction errors
``ε(k) = D/C (y − (B u + c)/F)`` by ``scipy.optimize.least_squares`` (Levenberg–Marquardt)
with the analytic Jacobian (each column one filter pass), started from the refined IV
estimate (:func:`identification.arx.fit_arx_iv`; least squares if IV fails). Stability is
enforced: the start's F and C are made stable (:func:`~identification.arx.stable_polynomial`)
and a trial point whose F or C has a root on or outside the unit circle gets a penalty
residual, which the trust region rejects. The covariance is ``σ² (JᵀJ)⁻¹`` at the optimum
(``σ² = V/(N − p)``). The simulation starts from rest (zero state, the data in deviation from
the operating point); the start model's settling time is left out of the criterion. So the
standard errors are those of the asymptotic PEM theory (Ljung
eq. 9.18). The result is an :class:`~identification.arx.ArxModel` whose ``a`` holds F and ``b``
holds B: every downstream stage (Tustin, ZOH d2c, reduction, bands, validation) reads B/F as it
reads ARX's B/A; a BJ noise model is kept in :attr:`~identification.arx.ArxModel.noise_model`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .arx import (
    ArxModel,
    _as_signals,
    _check_orders,
    determination_ratio,
    fit_arx,
    fit_arx_iv,
    settling_samples,
    stable_polynomial,
)
from .errors import DesignerError, IdentificationError

__all__ = ["NoiseModel", "fit_oe", "fit_bj", "fit_integrating", "prediction_errors", "predict", "PENALTY",
           "MAX_NFEV", "INTEGRATOR"]

#: Residual given to every sample at a trial point with an unstable F or C (the step is then
#: rejected by the trust region): far above any real residual of scaled data.
PENALTY = 1e8
#: Largest number of residual evaluations of one fit.
MAX_NFEV = 200


@dataclass(frozen=True)
class NoiseModel:
    """The estimated noise model ``H = C(q)/D(q)`` of a Box–Jenkins fit.

    Attributes
    ----------
    c, d : ndarray, shapes (nc,), (nd,)
        c1 … c_nc and d1 … d_nd (leading 1s implicit).
    c_std, d_std : ndarray
        Their standard errors.
    """

    c: np.ndarray
    d: np.ndarray
    c_std: np.ndarray
    d_std: np.ndarray

    @property
    def C_poly(self) -> np.ndarray:
        return np.concatenate([[1.0], self.c])

    @property
    def D_poly(self) -> np.ndarray:
        return np.concatenate([[1.0], self.d])

    def to_dict(self) -> dict:
        return {"c": self.c.tolist(), "d": self.d.tolist(), "c_std": self.c_std.tolist(),
                "d_std": self.d_std.tolist(), "form": "H(q) = C(q)/D(q)"}


def _stable(poly) -> bool:
    return poly.size <= 1 or bool(np.all(np.abs(np.roots(poly)) < 1.0))


class _Problem:
    """Residuals and Jacobian of the PEM criterion for θ = [f, b, c0?, c, d]."""

    def __init__(self, u, y, na, nb, nk, nc, nd, offset, burn_in):
        self.u, self.y = u, y
        self.na, self.nb, self.nk, self.nc, self.nd = na, nb, nk, nc, nd
        self.offset = offset
        self.k0 = max(na, nk + nb - 1, nc, nd) + burn_in
        self.ones = np.ones(u.size)

    def split(self, th):
        na, nb, nc = self.na, self.nb, self.nc
        i = na + nb
        F = np.concatenate([[1.0], th[:na]])
        B = np.concatenate([np.zeros(self.nk), th[na:i]])
        c0 = th[i] if self.offset else 0.0
        i += int(self.offset)
        C = np.concatenate([[1.0], th[i:i + nc]])
        D = np.concatenate([[1.0], th[i + nc:]])
        return F, B, c0, C, D

    def _signals(self, th):
        from scipy.signal import lfilter

        F, B, c0, C, D = self.split(th)
        w = lfilter(B, F, self.u)
        if self.offset:
            w = w + lfilter([1.0], F, c0 * self.ones)
        v = self.y - w
        e = lfilter(D, C, v) if (self.nc or self.nd) else v
        return F, B, C, D, w, v, e

    def residuals(self, th):
        F, _, _, C, _ = self.split(th)
        if not (_stable(F) and _stable(C)):
            return np.full(self.y.size - self.k0, PENALTY)
        with np.errstate(over="ignore", invalid="ignore"):
            e = self._signals(th)[-1][self.k0:]
        if not np.all(np.isfinite(e)):
            return np.full(self.y.size - self.k0, PENALTY)
        return e

    def jacobian(self, th):
        from scipy.signal import lfilter

        F, B, C, D, w, v, e = self._signals(th)
        noise = bool(self.nc or self.nd)

        def dc(x):  # the noise filter D/C applied to a column
            return lfilter(D, C, x) if noise else x

        def lag(x, i):
            out = np.zeros_like(x)
            out[i:] = x[: x.size - i] if i else x
            return out

        cols = []
        wf = dc(lfilter([1.0], F, w))
        cols += [lag(wf, i) for i in range(1, self.na + 1)]           # ∂ε/∂f_i = D/C q⁻ⁱ w/F
        uf = dc(lfilter([1.0], F, self.u))
        cols += [-lag(uf, self.nk + j) for j in range(self.nb)]        # ∂ε/∂b_j
        if self.offset:
            cols.append(-dc(lfilter([1.0], F, self.ones)))             # ∂ε/∂c0
        if noise:
            ec = lfilter([1.0], C, e)
            vc = lfilter([1.0], C, v)
            cols += [-lag(ec, i) for i in range(1, self.nc + 1)]       # ∂ε/∂c_i = −q⁻ⁱ ε/C
            cols += [lag(vc, i) for i in range(1, self.nd + 1)]        # ∂ε/∂d_i = q⁻ⁱ v/C
        return np.column_stack(cols)[self.k0:]


def _start(u, y, na, nb, nk, dt, offset, label, names) -> ArxModel:
    """Refined IV start, least squares when IV cannot be had; F made stable."""
    try:
        m = fit_arx_iv(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset, label=label, names=names)
    except DesignerError:
        m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=offset, label=label, names=names)
    F = stable_polynomial(m.A_poly)
    return replace(m, a=F[1:])


def _fit(u, y, *, na, nb, nk, dt, estimate_offset, nc, nd, label, names, start, max_nfev=MAX_NFEV):
    from scipy.optimize import least_squares

    _check_orders(na, nb, nk, label)
    for nm, v in (("nc", nc), ("nd", nd)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise IdentificationError(f"{label}: {nm} must be an integer >= 0, got {v!r}")
    na, nb, nk, nc, nd = int(na), int(nb), int(nk), int(nc), int(nd)
    u, y = _as_signals(u, y, label, names)
    p = na + nb + int(estimate_offset) + nc + nd
    if y.size - max(na, nk + nb - 1, nc, nd) <= 2 * p:
        raise IdentificationError(f"{label}: too few samples ({y.size}) for the PEM structure "
                                  f"na={na}, nb={nb}, nk={nk}, nc={nc}, nd={nd}")
    m0 = start if start is not None else _start(u, y, na, nb, nk, dt, estimate_offset, label, names)
    # the simulation starts from rest: its start-up transient (the start model's settling time,
    # at most a quarter of the record) is left out of the criterion
    burn = settling_samples(stable_polynomial(m0.A_poly), limit=y.size // 4)
    prob = _Problem(u, y, na, nb, nk, nc, nd, estimate_offset, burn)
    n_eq = y.size - prob.k0
    th0 = np.concatenate([stable_polynomial(m0.A_poly)[1:], m0.b,
                          [m0.offset] if estimate_offset else [], np.zeros(nc + nd)])
    with np.errstate(over="ignore", invalid="ignore"):
        res = least_squares(prob.residuals, th0, jac=prob.jacobian, method="lm", x_scale="jac",
                            max_nfev=int(max_nfev))
    th = res.x
    F, _, _, C, _ = prob.split(th)
    if not (_stable(F) and _stable(C)) or not np.all(np.isfinite(res.fun)) or res.fun[0] == PENALTY:
        raise IdentificationError(f"{label}: prediction-error fit na={na}, nb={nb}, nk={nk} found no "
                                  "stable model; use the least-squares or IV estimator")
    loss = float(res.fun @ res.fun)
    sigma2 = loss / max(n_eq - p, 1)
    J = prob.jacobian(th)
    dcol = np.linalg.norm(J, axis=0)
    dcol = np.where(dcol > 0, dcol, 1.0)
    _, s, vt = np.linalg.svd(np.linalg.qr(J / dcol, mode="r"))
    tol = s[0] * max(n_eq, p) * np.finfo(float).eps
    s_inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
    cov = sigma2 * ((vt.T * s_inv**2) @ vt) / np.outer(dcol, dcol)
    rho = determination_ratio(dcol * th, s, vt, np.sqrt(sigma2))
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    q = na + nb + int(estimate_offset)
    noise = None
    if nc or nd:
        noise = NoiseModel(c=th[q:q + nc].copy(), d=th[q + nc:].copy(), c_std=std[q:q + nc].copy(),
                           d_std=std[q + nc:].copy())
    return ArxModel(
        a=th[:na].copy(), b=th[na:na + nb].copy(), na=na, nb=nb, nk=nk, dt=float(dt),
        offset=float(th[na + nb]) if estimate_offset else 0.0,
        a_std=std[:na].copy(), b_std=std[na:na + nb].copy(),
        offset_std=float(std[na + nb]) if estimate_offset else 0.0,
        covariance=cov[:q, :q].copy(), noise_variance=float(sigma2), n_samples=int(n_eq),
        loss=loss, estimate_offset=bool(estimate_offset), estimator="bj" if noise else "oe",
        determination=float(rho), cond=float(s[0] / s[-1]) if s[-1] > 0 else np.inf,
        noise_model=noise,
    )


def fit_oe(u, y, *, na: int, nb: int, nk: int, dt: float, estimate_offset: bool = False,
           start: ArxModel | None = None, label: str = "data",
           names: tuple[str, str] = ("u", "y"), max_nfev: int = MAX_NFEV) -> ArxModel:
    """Output-error model ``y = B/F u(k − nk) + c/F + e`` by PEM (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples (operating point removed, or ``estimate_offset``).
    na : int
        Order of F (stored as the model's ``a``), ``>= 0``.
    nb, nk : int
        B coefficients (``>= 1``) and input delay in samples (``>= 0``).
    dt : float
        Sample time, s.
    estimate_offset : bool
        Also estimate the constant ``c``.
    start : ArxModel, optional
        Initial B/F (default: the refined IV estimate of the same structure).
    max_nfev : int
        Largest number of residual evaluations.
    label, names
        As :func:`identification.arx.fit_arx`.

    Returns
    -------
    ArxModel
        ``a`` = F, ``b`` = B, standard errors from ``σ² (JᵀJ)⁻¹``, ``noise_variance`` the output
        error variance, ``estimator = "oe"``.

    Raises
    ------
    IdentificationError
        Orders not valid, too few samples, or no stable model found.
    """
    return _fit(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, nc=0, nd=0,
                label=label, names=names, start=start, max_nfev=max_nfev)


def fit_bj(u, y, *, na: int, nb: int, nk: int, dt: float, estimate_offset: bool = False,
           nc: int = 1, nd: int = 1, start: ArxModel | None = None, label: str = "data",
           names: tuple[str, str] = ("u", "y")) -> ArxModel:
    """Box–Jenkins model ``y = B/F u(k − nk) + c/F + C/D e`` by PEM (module docstring).

    The noise model makes direct PEM consistent in closed loop when it is flexible enough
    (Ljung sec. 13.4). Parameters as :func:`fit_oe`, plus ``nc, nd >= 0`` (orders of C, D).
    The returned model's ``noise_model`` holds C and D; ``estimator = "bj"``.
    """
    return _fit(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, nc=nc, nd=nd,
                label=label, names=names, start=start)


def prediction_errors(model: ArxModel, u, y) -> np.ndarray:
    """One-step prediction errors of ``model`` with its own noise model, shape (N,).

    ARX (``noise_model`` None and estimator ``ls``/``iv``): ``A y − B u − c``; OE: the output
    error ``y − (B u + c)/F``; BJ: ``D/C`` of the output error.
    """
    from scipy.signal import lfilter

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    forced = lfilter(model.B_poly, [1.0], u) + model.offset
    with np.errstate(over="ignore", invalid="ignore"):
        if model.estimator in ("ls", "iv"):
            return lfilter(model.A_poly, [1.0], y) - forced
        v = y - lfilter([1.0], model.A_poly, forced)
        nm = model.noise_model
        return v if nm is None else lfilter(nm.D_poly, nm.C_poly, v)


def predict(model: ArxModel, u, y, *, steps: int = 1) -> np.ndarray:
    """``steps``-ahead predictions of an OE/BJ model with its own noise model ``H``.

    ``ŷ(k|k−s) = y − H̄_s H⁻¹ (y − G u)`` (Ljung eq. 3.31), ``H̄_s`` the first ``s`` impulse-
    response coefficients of H; for OE (``H = 1``) the prediction is the simulation.
    """
    from scipy.signal import lfilter

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    forced = lfilter(model.B_poly, [1.0], u) + model.offset
    with np.errstate(over="ignore", invalid="ignore"):
        w = lfilter([1.0], model.A_poly, forced)
        nm = model.noise_model
        if nm is None:
            return w
        imp = np.zeros(steps)
        imp[0] = 1.0
        hbar = lfilter(nm.C_poly, nm.D_poly, imp)
        return y - lfilter(np.convolve(hbar, nm.D_poly), nm.C_poly, y - w)


# ---------------------------------------------------------------------------------------
# integrating plants
# ---------------------------------------------------------------------------------------
#: The factor ``1 − q⁻¹`` of an integrating F.
INTEGRATOR = np.array([1.0, -1.0])


def fit_integrating(u, y, *, na: int, nb: int, nk: int, dt: float, estimate_offset: bool = False,
                    nc: int = 0, nd: int = 0, label: str = "data", names: tuple[str, str] = ("u", "y"),
                    max_nfev: int = MAX_NFEV) -> ArxModel:
    """Prediction-error fit of an integrating ``B/F`` with ``F = (1 − q⁻¹) F̃``, ``F̃`` stable.

    The output-error and Box–Jenkins fits above simulate from rest and enforce a stable F: an
    integrator's initial level then never decays, and the fit bends the integrator inwards to
    explain it (on ``data/families/level_tank`` the OE poles come out at 0.9997 and 0.996 for
    the true 1 and 0.9355). Here the model is::

        y(k) = ℓ + B(q)/F(q) (u(k − nk) − ū) + s/F(q) + C(q)/D(q) e(k)

    with the integrator fixed in ``F``, the initial level ``ℓ`` and (``estimate_offset``) the
    input imbalance ``s`` (a ramp through the integrator) estimated with B and F̃; ``ū`` is the
    record's mean input (removed for conditioning only). Minimized by Levenberg–Marquardt
    (``scipy.optimize.least_squares``, forward-difference Jacobian: at most ~8 parameters),
    started from ``F̃`` of the least-squares ARX fit of the differenced output (made stable)
    and ``B`` of that fit. With ``nc = nd = 0`` this is output error (consistent under white
    sensor noise, also in closed loop: the noise model is then right); with a noise model it is
    Box–Jenkins (direct PEM in closed loop, Ljung sec. 13.4).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples (absolute units or deviations).
    na : int
        Order of F including the integrator, ``>= 1``.
    nb, nk : int
        B coefficients (``>= 1``) and input delay (samples, ``>= 0``).
    dt : float
        Sample time, s.
    estimate_offset : bool
        Estimate the input imbalance ``s`` (the ARX constant of the equation form).
    nc, nd : int
        Orders of the noise model C/D (0: output error).
    label, names, max_nfev
        As :func:`fit_oe`.

    Returns
    -------
    ArxModel
        ``a`` = F (with the root at exactly 1), ``b`` = B, ``offset`` the equation-form constant
        ``c = s − B(1) ū`` (``F y = B u + c`` up to the level, which ``F(1) = 0`` removes);
        covariance ``σ² (JᵀJ)⁻¹`` of ``[F̃, B, s]`` mapped to ``[F, B, c]`` (rank ``na − 1`` in F);
        ``estimator`` ``"oe"`` or ``"bj"``; ``noise_model`` as :func:`fit_bj`.

    Raises
    ------
    IdentificationError
        Orders not valid (``na < 1``), too few samples, or no stable ``F̃`` found.
    """
    from scipy.optimize import least_squares
    from scipy.signal import lfilter

    _check_orders(na, nb, nk, label)
    if int(na) < 1:
        raise IdentificationError(f"{label}: an integrating model needs na >= 1 (the integrator), got {na}")
    for nm, v in (("nc", nc), ("nd", nd)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise IdentificationError(f"{label}: {nm} must be an integer >= 0, got {v!r}")
    na, nb, nk, nc, nd = int(na), int(nb), int(nk), int(nc), int(nd)
    u, y = _as_signals(u, y, label, names)
    nf = na - 1
    off = bool(estimate_offset)
    p = nf + nb + int(off) + 1 + nc + nd
    k0 = max(na, nk + nb - 1, nc, nd)
    if y.size - k0 <= 2 * p:
        raise IdentificationError(f"{label}: too few samples ({y.size}) for the integrating PEM structure "
                                  f"na={na}, nb={nb}, nk={nk}")
    ubar = float(u.mean()) if off else 0.0  # removed for conditioning; returns in c
    ud = u - ubar
    # start: least squares of the differenced output, Δy = B/F̃ u (F̃ stable) + constant
    dy = np.diff(y, prepend=y[0])
    if nf:
        s0 = fit_arx(ud, dy, na=nf, nb=nb, nk=nk, dt=dt, estimate_offset=True, label=label, names=names)
        f0 = stable_polynomial(s0.A_poly)[1:]
        b0 = s0.b
    else:
        s0 = fit_arx(ud, dy, na=0, nb=nb, nk=nk, dt=dt, estimate_offset=True, label=label, names=names)
        f0 = np.zeros(0)
        b0 = s0.b
    burn = settling_samples(np.concatenate([[1.0], f0]), limit=y.size // 4) if nf else 0
    start = k0 + burn
    ones = np.ones(y.size)
    ramp = np.arange(y.size, dtype=float)

    def split(th):
        Ft = np.concatenate([[1.0], th[:nf]])
        B = np.concatenate([np.zeros(nk), th[nf:nf + nb]])
        i = nf + nb
        s = th[i] if off else 0.0
        i += int(off)
        lev = th[i]
        C = np.concatenate([[1.0], th[i + 1:i + 1 + nc]])
        D = np.concatenate([[1.0], th[i + 1 + nc:]])
        return Ft, B, s, lev, C, D

    def residuals(th):
        Ft, B, s, lev, C, D = split(th)
        if not (_stable(Ft) and _stable(C)):
            return np.full(y.size - start, PENALTY)
        F = np.convolve(INTEGRATOR, Ft)
        with np.errstate(over="ignore", invalid="ignore"):
            w = lfilter(B, F, ud) + lev * ones
            if off:
                w = w + s * lfilter([1.0], Ft, ramp + 1.0)  # s/F applied to a unit constant
            v = y - w
            e = lfilter(D, C, v) if (nc or nd) else v
            e = e[start:]
        if not np.all(np.isfinite(e)):
            return np.full(y.size - start, PENALTY)
        return e

    th0 = np.concatenate([f0, b0, [0.0] if off else [], [float(np.mean(y[: max(k0, 1) + 1]))],
                          np.zeros(nc + nd)])
    with np.errstate(over="ignore", invalid="ignore"):
        res = least_squares(residuals, th0, method="lm", x_scale="jac", max_nfev=int(max_nfev) * p)
    th = res.x
    Ft, B, s, lev, C, D = split(th)
    if not (_stable(Ft) and _stable(C)) or not np.all(np.isfinite(res.fun)) or res.fun[0] == PENALTY:
        raise IdentificationError(f"{label}: integrating prediction-error fit na={na}, nb={nb}, nk={nk} "
                                  "found no stable F̃; use the least-squares estimator")
    n_eq = res.fun.size
    loss = float(res.fun @ res.fun)
    sigma2 = loss / max(n_eq - p, 1)
    J = res.jac
    dcol = np.linalg.norm(J, axis=0)
    dcol = np.where(dcol > 0, dcol, 1.0)
    _, sv, vt = np.linalg.svd(np.linalg.qr(J / dcol, mode="r"))
    tol = sv[0] * max(n_eq, p) * np.finfo(float).eps
    s_inv = np.where(sv > tol, 1.0 / np.where(sv > tol, sv, 1.0), 0.0)
    cov_th = sigma2 * ((vt.T * s_inv**2) @ vt) / np.outer(dcol, dcol)
    rho = determination_ratio(dcol * th, sv, vt, np.sqrt(sigma2))
    # [F̃, B, s] -> [F, B, c]: f = conv([1, -1], [1, f̃])[1:] is affine in f̃; c = s − B(1) ū
    q_in = nf + nb + int(off)
    M = np.zeros((na + nb + int(off), q_in))
    for j in range(nf):  # ∂f_i/∂f̃_j: f_i = f̃_i − f̃_{i−1} (f̃_0 = 1, f̃_na = 0)
        M[j, j] = 1.0
        M[j + 1, j] = -1.0
    M[na:na + nb, nf:nf + nb] = np.eye(nb)
    if off:
        M[na + nb, nf:nf + nb] = -ubar
        M[na + nb, nf + nb] = 1.0
    cov = M @ cov_th[:q_in, :q_in] @ M.T
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    F = np.convolve(INTEGRATOR, Ft)
    b = th[nf:nf + nb].copy()
    c = s - float(b.sum()) * ubar
    noise = None
    if nc or nd:
        i = q_in + 1
        sd = np.sqrt(np.clip(np.diag(cov_th), 0, None))
        noise = NoiseModel(c=th[i:i + nc].copy(), d=th[i + nc:].copy(), c_std=sd[i:i + nc].copy(),
                           d_std=sd[i + nc:].copy())
    return ArxModel(
        a=F[1:].copy(), b=b, na=na, nb=nb, nk=nk, dt=float(dt),
        offset=float(c) if off else 0.0, a_std=std[:na].copy(), b_std=std[na:na + nb].copy(),
        offset_std=float(std[na + nb]) if off else 0.0, covariance=cov, noise_variance=float(sigma2),
        n_samples=int(n_eq), loss=loss, estimate_offset=off, estimator="bj" if noise else "oe",
        determination=float(rho), cond=float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf,
        noise_model=noise,
    )
