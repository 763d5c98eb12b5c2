"""ARX least squares from lagged products computed once.

Model (MATLAB's convention, DESIGN.md)::

    A(q) y(k) = B(q) u(k − nk) + c + e(k)
    A(q) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,   B(q) = b1 + b2 q⁻¹ + … + b_nb q⁻⁽ⁿᵇ⁻¹⁾

``c`` is an optional constant (the operating-point offset estimated jointly). ``nk = 0`` is
direct feedthrough.

Speed: the normal equations of *every* structure up to given maximum lags are sub-blocks of
one Gram matrix of lagged products. :class:`LaggedProducts` builds that matrix from
O(#lags) dot products over the data plus O(1) edge corrections per entry (the recursion
``G(i+1, j+1) = G(i, j) + x(k0−1−i) z(k0−1−j) − x(N−1−i) z(N−1−j)``), so a fit costs one pass
over the data and an order search costs the same pass plus tiny dense solves.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .errors import IdentificationError

__all__ = ["ArxModel", "LaggedProducts", "fit_arx", "fit_arx_iv", "ESTIMATORS", "PE_TOL"]

#: ARX estimators: least squares, and instrumental variables (consistent under output noise).
ESTIMATORS = ("ls", "iv")

#: Relative eigenvalue of the (scaled) input-lag Gram block below which the input is
#: declared not persistently exciting for the requested number of input lags.
PE_TOL = 1e-9
#: Condition number of the scaled normal matrix above which the solve falls back to QR.
COND_FALLBACK = 1e10


@dataclass(frozen=True)
class ArxModel:
    """An estimated ARX model.

    Attributes
    ----------
    a : ndarray, shape (na,)
        a1 … a_na (the leading 1 of A(q) is implicit).
    b : ndarray, shape (nb,)
        b1 … b_nb.
    na, nb, nk : int
    dt : float
        Sample time in seconds.
    offset : float
        Constant term c (0 when not estimated).
    a_std, b_std : ndarray
        Standard errors of the coefficients.
    offset_std : float
    covariance : ndarray, shape (p, p)
        Parameter covariance in the order ``[a, b, offset?]``.
    noise_variance : float
        Residual variance estimate V / (N_eff − p).
    n_samples : int
        Number of equations (N_eff) used in the fit.
    loss : float
        Residual sum of squares V.
    """

    a: np.ndarray
    b: np.ndarray
    na: int
    nb: int
    nk: int
    dt: float
    offset: float = 0.0
    a_std: np.ndarray | None = None
    b_std: np.ndarray | None = None
    offset_std: float = 0.0
    covariance: np.ndarray | None = None
    noise_variance: float = 0.0
    n_samples: int = 0
    loss: float = 0.0
    estimate_offset: bool = False
    estimator: str = "ls"

    @property
    def n_params(self) -> int:
        return self.na + self.nb + int(self.estimate_offset)

    @property
    def A_poly(self) -> np.ndarray:
        """``[1, a1, …, a_na]``."""
        return np.concatenate([[1.0], self.a])

    @property
    def B_poly(self) -> np.ndarray:
        """Coefficients of ``q^{-nk} B(q)`` in powers of q⁻¹: ``[0]*nk + [b1 … b_nb]``."""
        return np.concatenate([np.zeros(self.nk), self.b])

    def to_dict(self) -> dict:
        return {
            "na": self.na,
            "nb": self.nb,
            "nk": self.nk,
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "a_std": None if self.a_std is None else self.a_std.tolist(),
            "b_std": None if self.b_std is None else self.b_std.tolist(),
            "offset": self.offset,
            "offset_std": self.offset_std,
            "estimate_offset": self.estimate_offset,
            "estimator": self.estimator,
            "noise_variance": self.noise_variance,
            "n_samples": self.n_samples,
        }


class LaggedProducts:
    """Gram matrix of all lagged regressors up to maximum lags, built in one pass.

    Columns are ``y(k), y(k−1), …, y(k−max_ylag), u(k), …, u(k−max_ulag), 1`` over the common
    equation window ``k = k0 … N−1`` with ``k0 = max(max_ylag, max_ulag)``.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    max_ylag : int
        Largest output lag (na_max).
    max_ulag : int
        Largest input lag (nk_max + nb_max − 1).
    """

    def __init__(self, u, y, *, max_ylag: int, max_ulag: int):
        u = np.ascontiguousarray(u, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        if u.shape != y.shape or u.ndim != 1:
            raise IdentificationError(f"u and y must be 1-D of equal length, got {u.shape}, {y.shape}")
        self.N = y.size
        self.max_ylag = int(max_ylag)
        self.max_ulag = int(max_ulag)
        self.k0 = max(self.max_ylag, self.max_ulag)
        self.n_eq = self.N - self.k0
        if self.n_eq <= 0:
            raise IdentificationError(
                f"only {self.N} samples: too few for lags up to {self.k0}"
            )
        self._signals = [y, u]
        self._lags = [self.max_ylag, self.max_ulag]
        self.G = self._build()

    def index(self, signal: str, lag: int) -> int:
        """Column of ``signal(k − lag)``; ``signal`` is ``"y"``, ``"u"`` or ``"1"``."""
        if signal == "y":
            return lag
        if signal == "u":
            return self.max_ylag + 1 + lag
        return self.max_ylag + self.max_ulag + 2

    def _build(self) -> np.ndarray:
        k0, N = self.k0, self.N
        sigs, lags = self._signals, self._lags
        offsets = [0, lags[0] + 1]
        p = lags[0] + lags[1] + 3
        G = np.empty((p, p))
        for a in range(2):
            for b in range(a, 2):
                x, z = sigs[a], sigs[b]
                La, Lb = lags[a], lags[b]
                block = np.empty((La + 1, Lb + 1))
                # first row (i = 0) and first column (j = 0) by dot products
                xs = x[k0:N]
                for j in range(Lb + 1):
                    block[0, j] = xs @ z[k0 - j : N - j]
                zs = z[k0:N]
                for i in range(1, La + 1):
                    block[i, 0] = x[k0 - i : N - i] @ zs
                # diagonal recursion for the rest
                for i in range(La):
                    for j in range(Lb):
                        block[i + 1, j + 1] = (
                            block[i, j]
                            + x[k0 - 1 - i] * z[k0 - 1 - j]
                            - x[N - 1 - i] * z[N - 1 - j]
                        )
                ia, ib = offsets[a], offsets[b]
                G[ia : ia + La + 1, ib : ib + Lb + 1] = block
                G[ib : ib + Lb + 1, ia : ia + La + 1] = block.T
        # constant column: window sums by prefix sums
        last = p - 1
        for a in range(2):
            x = sigs[a]
            cs = np.concatenate([[0.0], np.cumsum(x)])
            for i in range(lags[a] + 1):
                s = cs[N - i] - cs[k0 - i]
                G[offsets[a] + i, last] = G[last, offsets[a] + i] = s
        G[last, last] = float(self.n_eq)
        return G

    def columns(self, na: int, nb: int, nk: int, offset: bool) -> np.ndarray:
        """Regressor column indices of structure (na, nb, nk) in parameter order."""
        if na > self.max_ylag or nk + nb - 1 > self.max_ulag:
            raise IdentificationError(
                f"structure na={na}, nb={nb}, nk={nk} exceeds the built lags "
                f"({self.max_ylag}, {self.max_ulag})"
            )
        cols = [self.index("y", i) for i in range(1, na + 1)]
        cols += [self.index("u", nk + j) for j in range(nb)]
        if offset:
            cols.append(self.index("1", 0))
        return np.asarray(cols, dtype=int)

    def solve(self, na: int, nb: int, nk: int, *, offset: bool):
        """Least-squares parameters, loss V, the scaled normal matrix's condition number."""
        cols = self.columns(na, nb, nk, offset)
        R = self.G[np.ix_(cols, cols)]
        g = self.G[cols, self.index("y", 0)]
        yy = self.G[0, 0]
        d = np.sqrt(np.diag(R))
        if np.any(d == 0):
            raise IdentificationError("a regressor column is identically zero")
        Rs = R / np.outer(d, d)
        gs = g / d
        try:
            c, low = _cho_factor(Rs)
            ths = _cho_solve((c, low), gs)
            cond = _cond_from_cholesky(c)
        except np.linalg.LinAlgError:
            cond = np.inf
            ths = None
        if ths is None or cond > COND_FALLBACK:
            return None, np.nan, cond, R
        theta = ths / d
        loss = float(yy - 2 * theta @ g + theta @ R @ theta)
        return theta, max(loss, 0.0), cond, R

    def input_excitation(self, n_lags: int) -> float:
        """Smallest / largest eigenvalue of the scaled Gram block of ``n_lags`` input lags."""
        idx = [self.index("u", j) for j in range(n_lags)]
        U = self.G[np.ix_(idx, idx)]
        # remove the mean contribution so that an offset is not taken as excitation
        s = self.G[idx, self.index("1", 0)]
        U = U - np.outer(s, s) / self.n_eq
        ev = np.linalg.eigvalsh(U)
        return float(ev[0] / ev[-1]) if ev[-1] > 0 else 0.0


def _cho_factor(R):
    from scipy.linalg import cho_factor

    return cho_factor(R, lower=False, check_finite=False)


def _cho_solve(cf, b):
    from scipy.linalg import cho_solve

    return cho_solve(cf, b, check_finite=False)


def _cond_from_cholesky(c) -> float:
    diag = np.abs(np.diag(c))
    return float((diag.max() / diag.min()) ** 2) if diag.min() > 0 else np.inf


def _regressor(u, y, na, nb, nk, k0, offset):
    N = y.size
    cols = [-y[k0 - i : N - i] for i in range(1, na + 1)]
    cols += [u[k0 - nk - j : N - nk - j] for j in range(nb)]
    if offset:
        cols.append(np.ones(N - k0))
    return np.column_stack(cols), y[k0:]


def _check_orders(na, nb, nk):
    for name, v, lo in (("na", na, 0), ("nb", nb, 1), ("nk", nk, 0)):
        if int(v) != v or v < lo:
            raise IdentificationError(f"{name} must be an integer >= {lo}, got {v!r}")


def _assemble(theta, cov, na, nb, nk, dt, offset, n_eq, loss, sigma2):
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    a = -theta[:na]
    return ArxModel(
        a=a,
        b=theta[na : na + nb].copy(),
        na=na,
        nb=nb,
        nk=nk,
        dt=float(dt),
        offset=float(theta[-1]) if offset else 0.0,
        a_std=std[:na].copy(),
        b_std=std[na : na + nb].copy(),
        offset_std=float(std[-1]) if offset else 0.0,
        covariance=cov,
        noise_variance=float(sigma2),
        n_samples=int(n_eq),
        loss=float(loss),
        estimate_offset=bool(offset),
    )


def fit_arx(
    u,
    y,
    *,
    na: int,
    nb: int,
    nk: int,
    dt: float,
    estimate_offset: bool = False,
    products: LaggedProducts | None = None,
) -> ArxModel:
    """Least-squares ARX fit on the arrays as given (no hidden detrending).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples.
    na, nb, nk : int
        Orders: ``na >= 0`` output lags, ``nb >= 1`` input coefficients, ``nk >= 0`` delay.
    dt : float
        Sample time in seconds (stored on the model).
    estimate_offset : bool
        Also estimate the constant ``c`` (joint operating-point offset).
    products : LaggedProducts, optional
        Pre-built lagged products (from :func:`identification.order.select_order`).

    Returns
    -------
    ArxModel
        Coefficients with standard errors ``sqrt(diag(σ² (ΦᵀΦ)⁻¹))``.

    Raises
    ------
    IdentificationError
        Too few samples for the structure, input not persistently exciting of order
        ``nb`` (+1 with an offset), or singular regression.
    """
    _check_orders(na, nb, nk)
    na, nb, nk = int(na), int(nb), int(nk)
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    p = na + nb + int(estimate_offset)
    k0 = max(na, nk + nb - 1)
    if y.size - k0 <= p:
        raise IdentificationError(
            f"too few samples ({y.size}) for na={na}, nb={nb}, nk={nk}: need more than {k0 + p}"
        )
    lp = products or LaggedProducts(u, y, max_ylag=na, max_ulag=nk + nb - 1)
    if lp.input_excitation(nb) < PE_TOL:
        raise IdentificationError(
            f"input is not persistently exciting of order {nb} (nb={nb}): the lagged input "
            "columns are linearly dependent; use a richer input (chirp, PRBS) or a smaller nb"
        )
    theta, loss, cond, R = lp.solve(na, nb, nk, offset=estimate_offset)
    n_eq = lp.n_eq
    if theta is None:
        # badly conditioned normal equations: solve the explicit regression by QR instead
        k0 = lp.k0
        Phi, target = _regressor(u, y, na, nb, nk, k0, estimate_offset)
        Phi = Phi.copy()
        Phi[:, :na] *= -1.0  # back to +y lags, matching the Gram parameterization
        theta, *_ = np.linalg.lstsq(Phi, target, rcond=None)
        resid = target - Phi @ theta
        loss = float(resid @ resid)
        R = Phi.T @ Phi
        if np.linalg.matrix_rank(Phi) < p:
            raise IdentificationError(
                f"singular regression for na={na}, nb={nb}, nk={nk}: the data cannot "
                "separate these parameters"
            )
    # the Gram parameterization uses +y(k-i) columns: theta_y = -a
    sigma2 = loss / max(n_eq - p, 1)
    cov = sigma2 * np.linalg.inv(R)
    return _assemble(theta, cov, na, nb, nk, dt, estimate_offset, n_eq, loss, sigma2)


def fit_arx_iv(
    u,
    y,
    *,
    na: int,
    nb: int,
    nk: int,
    dt: float,
    estimate_offset: bool = False,
    iterations: int = 3,
) -> ArxModel:
    """Instrumental-variable ARX estimate, consistent when the noise is not equation error.

    Least squares is biased when the output carries white sensor noise (the regressors
    ``y(k−i)`` are then correlated with the equation error). The IV estimate replaces them, as
    instruments, by the noise-free simulated output ``x = B(q)/A(q) u`` of the current model
    (Söderström & Stoica, *System Identification*, ch. 8): start from least squares, then
    ``iterations`` refinements ``θ = (ZᵀΦ)⁻¹ Zᵀy``. Standard errors from the IV covariance
    ``σ² (ZᵀΦ)⁻¹ ZᵀZ (ZᵀΦ)⁻ᵀ`` (white-noise approximation).

    Parameters are those of :func:`fit_arx`; ``iterations >= 1``.
    """
    from scipy.signal import lfilter

    if iterations < 1:
        raise IdentificationError(f"iterations must be >= 1, got {iterations}")
    model = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    k0 = max(na, nk + nb - 1)
    Phi, target = _regressor(u, y, na, nb, nk, k0, estimate_offset)
    p = Phi.shape[1]
    for _ in range(iterations):
        with np.errstate(over="ignore", invalid="ignore"):
            x = lfilter(model.B_poly, model.A_poly, u)
            if estimate_offset:
                x = x + lfilter([1.0], model.A_poly, np.full(u.size, model.offset))
        if not np.all(np.isfinite(x)):
            raise IdentificationError(
                f"instrumental variables: the model simulated from na={na}, nb={nb}, nk={nk} "
                "diverges, so it cannot provide instruments; use the least-squares estimator")
        Z, _ = _regressor(u, x, na, nb, nk, k0, estimate_offset)
        ZtPhi = Z.T @ Phi
        try:
            theta = np.linalg.solve(ZtPhi, Z.T @ target)
        except np.linalg.LinAlgError:
            raise IdentificationError("instrumental variables: singular instrument matrix") from None
        resid = target - Phi @ theta
        loss = float(resid @ resid)
        sigma2 = loss / max(target.size - p, 1)
        inv = np.linalg.inv(ZtPhi)
        cov = sigma2 * inv @ (Z.T @ Z) @ inv.T
        # _regressor uses -y columns: theta[:na] is +a; _assemble expects the +y convention
        theta_g = theta.copy()
        theta_g[:na] *= -1.0
        model = _assemble(theta_g, cov, na, nb, nk, dt, estimate_offset, target.size, loss, sigma2)
    return replace(model, estimator="iv")
