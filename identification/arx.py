"""ARX least squares at full accuracy (QR), and the one-pass Gram matrix for order scoring.

Model (MATLAB's convention, DESIGN.md)::

    A(q) y(k) = B(q) u(k − nk) + c + e(k)
    A(q) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,   B(q) = b1 + b2 q⁻¹ + … + b_nb q⁻⁽ⁿᵇ⁻¹⁾

``c`` is an optional constant (the operating-point offset estimated jointly). ``nk = 0`` is
direct feedthrough.

Accuracy
--------
:func:`fit_arx` solves the regression ``min ‖Φ θ − y‖`` by Householder QR of ``[Φ, y]``
(LAPACK ``dgeqrf``) computed over blocks of rows and re-triangularized after each block (the
"tall-skinny" QR: the triangular factor of a stacked matrix is the triangular factor of the
stacked triangular factors, Golub & Van Loan, *Matrix Computations*, 4th ed., sec. 5.2). It is
backward stable like a dense ``numpy.linalg.lstsq``, so both agree to the conditioning of the
problem (about 1e-12 relative on well-posed data), at any order, while the memory stays one
block of rows (:data:`CHUNK_ROWS` × p), not the N × p regressor. Solving the normal equations
instead loses ``cond(Φ)²`` (1e-6 relative at cond Φ = 1e5, tests/identification/test_arx.py).

Whether the estimate is determined
----------------------------------
With ``Φ_s = Φ D⁻¹`` (unit-norm columns, ``D`` the column norms) and its singular values
``s_1 ≥ … ≥ s_p`` (from the p × p triangular factor):

* *singular*: ``s_p ≤ s_1 · max(N, p) · eps`` (numpy's ``matrix_rank`` tolerance): the
  regressors are linearly dependent up to rounding, least squares has no unique solution and
  :class:`~identification.errors.IdentificationError` is raised, naming the regressors of the
  null direction (an input that is not persistently exciting of order nb when the input lags
  alone are dependent).
* *determination ratio* ``ρ``: write the scaled estimate ``D θ`` in the right singular
  vectors, components ``c_i``, standard errors ``σ / s_i`` (σ the residual standard deviation).
  A direction is *not determined* when its component is not significant (``|c_i| s_i / σ <``
  :data:`DETERMINATION_Z`) and its standard error is at least the size of the better-determined
  part of the estimate (``σ / s_i ≥ ‖(c_1 … c_{i−1})‖``): the data then cannot tell that
  parameter combination from zero nor bound it by the rest of the model. ``ρ`` is the largest
  ``(σ / s_i) / ‖(c_1 … c_{i−1})‖`` over the insignificant directions (0 when there are none);
  ``ρ ≥ 1`` (:data:`DETERMINATION_LIMIT`) means the estimate is well posed numerically but *not
  determined by the data* (typically an input that does not excite the lags against the noise).
  A coefficient that is truly zero (the thesis's ``b2 = 0``) is determined: its direction is
  well excited, its standard error small. The fit is returned with ``determination = ρ`` (the
  caller warns), and the order search never selects such a structure.

Speed of the order search
-------------------------
The normal equations of *every* structure up to given maximum lags are sub-blocks of one Gram
matrix of lagged products. :class:`LaggedProducts` builds that matrix from O(#lags) dot
products over the data plus O(1) edge corrections per entry (the recursion
``G(i+1, j+1) = G(i, j) + x(k0−1−i) z(k0−1−j) − x(N−1−i) z(N−1−j)``), so scoring a grid
costs one pass over the data and tiny dense solves. The scores are checked against exact QR
losses (:class:`QRProducts`) by :mod:`identification.order` before they are trusted.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ._blas import single_threaded
from .errors import DimensionError, IdentificationError

__all__ = ["ArxModel", "LaggedProducts", "QRProducts", "fit_arx", "fit_arx_iv", "qr_factor",
           "stable_polynomial", "settling_samples", "ESTIMATORS", "STABLE_RADIUS", "IV_RTOL",
           "DETERMINATION_LIMIT", "DETERMINATION_Z", "CHUNK_ROWS", "GRAM_RTOL"]

#: The ARX estimators of this module: least squares, and refined instrumental variables
#: (consistent under output noise). Every estimator: :data:`identification.estimators.REGISTRY`.
ESTIMATORS = ("ls", "iv")

#: Determination ratio ρ (module docstring) at or above which an estimate is "not determined".
DETERMINATION_LIMIT = 1.0
#: Significance (in standard errors) of a singular-direction component above which the
#: direction counts as determined whatever its uncertainty.
DETERMINATION_Z = 3.0
#: Rows per block of the blocked QR (a block is CHUNK_ROWS × p floats: 64 KiB per column).
CHUNK_ROWS = 8192
#: Smallest relative eigenvalue of a scaled Gram block for which the Gram (normal-equation)
#: loss is used for scoring; below it the structure is scored by QR (the Gram has lost the
#: information: eigenvalues below ~eps·λ_max are rounding noise).
GRAM_RTOL = 1e-11


class Solution(NamedTuple):
    """Least-squares solution of one structure on a window (parameters ``[a, b, c?]``)."""

    theta: np.ndarray
    loss: float
    determination: float
    cond: float
    singular_values: np.ndarray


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
        Constant term c (0 when not estimated), output units.
    a_std, b_std : ndarray
        Standard errors of the coefficients.
    offset_std : float
    covariance : ndarray, shape (p, p)
        Parameter covariance in the order ``[a, b, offset?]``.
    noise_variance : float
        Residual variance estimate V / (N_eff − p), output units squared.
    n_samples : int
        Number of equations (N_eff) used in the fit.
    loss : float
        Residual sum of squares V.
    determination : float
        Determination ratio ρ (module docstring); ``ρ < 1`` means determined by the data.
    cond : float
        Condition number of the column-scaled regressor ``Φ D⁻¹``.
    estimator : str
        How the model was estimated: ``"ls"``, ``"iv"`` (ARX B/A), ``"oe"``, ``"bj"`` (PEM:
        ``a`` then holds F of ``B/F``, :mod:`identification.pem`), ``"two_stage"`` (closed loop,
        :mod:`identification.feedback`).
    noise_model : identification.pem.NoiseModel or None
        The estimated noise model ``C/D`` of a Box–Jenkins fit (None otherwise).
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
    determination: float = 0.0
    cond: float = 1.0
    noise_model: object | None = None

    @property
    def n_params(self) -> int:
        return self.na + self.nb + int(self.estimate_offset)

    @property
    def determined(self) -> bool:
        """True when the data determine the estimate (ρ below :data:`DETERMINATION_LIMIT`)."""
        return bool(self.determination < DETERMINATION_LIMIT)

    @property
    def A_poly(self) -> np.ndarray:
        """``[1, a1, …, a_na]``."""
        return np.concatenate([[1.0], self.a])

    @property
    def B_poly(self) -> np.ndarray:
        """Coefficients of ``q^{-nk} B(q)`` in powers of q⁻¹: ``[0]*nk + [b1 … b_nb]``."""
        return np.concatenate([np.zeros(self.nk), self.b])

    @property
    def theta(self) -> np.ndarray:
        """Parameter vector ``[a, b, offset?]`` (the order of :attr:`covariance`)."""
        return np.concatenate([self.a, self.b, [self.offset] if self.estimate_offset else []])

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
            "determination": self.determination,
            "cond": self.cond,
            "solver": {"ls": "householder_qr", "iv": "refined_iv",
                       "subspace": "po_moesp_qr_svd"}.get(self.estimator,
                                                                       "levenberg_marquardt"),
            **({} if self.noise_model is None else {"noise_model": self.noise_model.to_dict()}),
        }


# ---------------------------------------------------------------------------------------
# regressor columns
# ---------------------------------------------------------------------------------------
# A column is ("y", i): −y(k−i) (i >= 1), ("u", j): u(k−j), ("1", 0): constant. The target
# y(k) is appended as the last column of every factorization.

def structure_columns(na: int, nb: int, nk: int, offset: bool) -> list[tuple[str, int]]:
    """Columns of structure (na, nb, nk) in parameter order ``[a, b, c?]``."""
    cols = [("y", i) for i in range(1, na + 1)] + [("u", nk + j) for j in range(nb)]
    if offset:
        cols.append(("1", 0))
    return cols


def column_name(col: tuple[str, int], names: tuple[str, str] = ("u", "y")) -> str:
    """``"y(k-2)"``, ``"u(k)"`` or ``"constant"`` for a column (names are the signal names)."""
    sig, lag = col
    if sig == "1":
        return "constant"
    base = names[0] if sig == "u" else names[1]
    return f"{base}(k)" if lag == 0 else f"{base}(k-{lag})"


def _fill(out: np.ndarray, u, y, cols, start: int, stop: int) -> None:
    """Rows ``start..stop-1`` of ``[Φ(cols), y(k)]`` into ``out`` (shape (stop-start, P+1))."""
    for j, (sig, lag) in enumerate(cols):
        if sig == "1":
            out[:, j] = 1.0
        elif sig == "y":
            np.negative(y[start - lag : stop - lag], out=out[:, j])
        else:
            out[:, j] = u[start - lag : stop - lag]
    out[:, len(cols)] = y[start:stop]


def qr_factor(u, y, cols, *, k0: int, chunk: int = CHUNK_ROWS) -> np.ndarray:
    """Triangular factor of ``[Φ, y]`` over the equations ``k = k0 … N−1``, one block at a time.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    cols : list of (str, int)
        Regressor columns (see :func:`structure_columns`); lags must be ``<= k0``.
    k0 : int
        First equation.
    chunk : int
        Rows per block.

    Returns
    -------
    ndarray, shape (P + 1, P + 1)
        Upper triangular ``R`` with ``RᵀR = [Φ, y]ᵀ[Φ, y]``; the loss of the full structure is
        ``R[P, P]²``.
    """
    from scipy.linalg.lapack import dgeqrf

    P1 = len(cols) + 1
    N = y.size
    buf = np.empty((chunk + P1, P1), order="F")
    R = np.zeros((P1, P1))
    have = 0  # rows of R carried into the next block (0 before the first block)
    with single_threaded():
        return _qr_blocks(u, y, cols, k0, chunk, buf, R, have, P1, N, dgeqrf)


def _qr_blocks(u, y, cols, k0, chunk, buf, R, have, P1, N, dgeqrf):
    for start in range(k0, N, chunk):
        stop = min(start + chunk, N)
        m = stop - start
        buf[:have] = R[:have]
        _fill(buf[have : have + m], u, y, cols, start, stop)
        rows = have + m
        qr, _tau, _work, info = dgeqrf(buf if rows == buf.shape[0] else buf[:rows], overwrite_a=True)
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise IdentificationError(f"QR factorization failed (LAPACK info {info})")
        k = min(rows, P1)
        R = np.zeros((P1, P1))
        R[:k] = np.triu(qr[:k])
        have = P1
    return R


def determination_ratio(theta_s: np.ndarray, s: np.ndarray, vt: np.ndarray, sigma: float) -> float:
    """Determination ratio ρ (module docstring) of a scaled estimate.

    Parameters
    ----------
    theta_s : ndarray, shape (p,)
        Scaled estimate ``D θ``.
    s : ndarray, shape (p,)
        Singular values of the scaled regressor, descending.
    vt : ndarray, shape (p, p)
        Right singular vectors (rows), in the order of ``s``.
    sigma : float
        Residual standard deviation.
    """
    if sigma == 0 or s.size == 0:
        return 0.0
    c = vt @ theta_s
    se = sigma / s
    z = np.abs(c) / se
    rest = np.sqrt(np.concatenate([[0.0], np.cumsum(c[:-1] ** 2)]))
    weak = z < DETERMINATION_Z
    if not weak.any():
        return 0.0
    with np.errstate(divide="ignore"):
        r = np.where(rest[weak] > 0, se[weak] / np.where(rest[weak] > 0, rest[weak], 1.0), np.inf)
    return float(np.max(r))


def _solve_factor(R: np.ndarray, n_eq: int) -> tuple[Solution, np.ndarray]:
    """Solution from the triangular factor of ``[Φ, y]`` (``P = R.shape[0] − 1`` parameters).

    Returns the solution (theta in the column order of R) and the scaled right singular
    vectors (rows), for diagnostics. Raises nothing: the caller judges singularity.
    """
    from scipy.linalg import solve_triangular

    p = R.shape[0] - 1
    Rp = R[:p, :p]
    d = np.linalg.norm(Rp, axis=0)
    if p == 0:
        return Solution(np.zeros(0), float(R[0, 0] ** 2), 0.0, 1.0, np.zeros(0)), np.zeros((0, 0))
    safe = np.where(d > 0, d, 1.0)
    _, s, vt = np.linalg.svd(Rp / safe)
    if np.any(d == 0) or not s[-1] > s[0] * max(n_eq, p) * np.finfo(float).eps:
        return Solution(np.full(p, np.nan), np.nan, np.inf, np.inf, s), vt
    theta = solve_triangular(Rp, R[:p, p], check_finite=False)
    loss = float(R[p, p] ** 2)
    sigma = np.sqrt(loss / max(n_eq - p, 1))
    rho = determination_ratio(d * theta, s, vt, sigma)
    return Solution(theta, loss, rho, float(s[0] / s[-1]), s), vt


class QRProducts:
    """Exact (QR) least squares of any subset of a set of lagged columns on one window.

    The triangular factor ``R`` of ``[Φ_all, y]`` is computed once (:func:`qr_factor`); the
    least-squares problem of a column subset ``S`` has the same solution and loss as the small
    problem ``min ‖R[:, S] θ − R[:, y]‖`` (``Q`` is orthogonal), solved by a second small QR.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    cols : list of (str, int)
        All columns any subset will use.
    k0 : int
        First equation of the common window.
    """

    def __init__(self, u, y, cols, *, k0: int):
        self.cols = list(cols)
        self.k0 = int(k0)
        self.n_eq = y.size - self.k0
        self._index = {c: i for i, c in enumerate(self.cols)}
        self.R = qr_factor(u, y, self.cols, k0=self.k0)
        if not np.all(np.isfinite(self.R)):
            raise IdentificationError("the regression overflowed (non-finite QR factor): the data "
                                      "are too large in magnitude; rescale them")

    def solve(self, na: int, nb: int, nk: int, *, offset: bool) -> Solution:
        """Exact solution of structure (na, nb, nk) on this window (θ = ``[a, b, c?]``)."""
        sub = [self._index[c] for c in structure_columns(na, nb, nk, offset)]
        M = self.R[:, sub + [len(self.cols)]]
        r = np.linalg.qr(M, mode="r")
        k = r.shape[0]
        Rs = np.zeros((len(sub) + 1, len(sub) + 1))
        Rs[:k] = r
        return _solve_factor(Rs, self.n_eq)[0]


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
    label : str
        How the data are named in messages.
    """

    def __init__(self, u, y, *, max_ylag: int, max_ulag: int, label: str = "data"):
        u = np.ascontiguousarray(u, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        if u.shape != y.shape or u.ndim != 1:
            raise DimensionError(f"{label}: input and output must be 1-D arrays of equal length, got "
                                 f"shapes {u.shape} and {y.shape}")
        self.N = y.size
        self.max_ylag = int(max_ylag)
        self.max_ulag = int(max_ulag)
        self.k0 = max(self.max_ylag, self.max_ulag)
        self.n_eq = self.N - self.k0
        if self.n_eq <= 0:
            raise IdentificationError(
                f"{label}: only {self.N} samples, too few for lags up to {self.k0}"
            )
        self._signals = [y, u]
        self._lags = [self.max_ylag, self.max_ulag]
        with np.errstate(over="raise", invalid="raise"), single_threaded():
            try:
                self.G = self._build()
            except FloatingPointError:
                raise IdentificationError(f"{label}: lagged products overflow: the data are too large "
                                          "in magnitude; rescale them") from None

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
                # diagonal recursion for the rest, one diagonal at a time (vectorized)
                for off in range(-(La - 1), Lb):
                    i0, j0 = (0, off) if off >= 0 else (-off, 0)
                    n = min(La - i0, Lb - j0)
                    if n <= 0:
                        continue
                    ii = np.arange(i0, i0 + n)
                    jj = np.arange(j0, j0 + n)
                    inc = x[k0 - 1 - ii] * z[k0 - 1 - jj] - x[N - 1 - ii] * z[N - 1 - jj]
                    block[ii + 1, jj + 1] = block[i0, j0] + np.cumsum(inc)
                ia, ib = offsets[a], offsets[b]
                G[ia : ia + La + 1, ib : ib + Lb + 1] = block
                G[ib : ib + Lb + 1, ia : ia + La + 1] = block.T
        # constant column: window sums by prefix sums of the edges
        last = p - 1
        for a in range(2):
            x = sigs[a]
            s = float(np.sum(x[k0:N]))
            L = lags[a]
            G[offsets[a], last] = G[last, offsets[a]] = s
            for i in range(1, L + 1):
                s += x[k0 - i] - x[N - i]
                G[offsets[a] + i, last] = G[last, offsets[a] + i] = s
        G[last, last] = float(self.n_eq)
        return G

    def columns(self, na: int, nb: int, nk: int, offset: bool) -> np.ndarray:
        """Gram indices of structure (na, nb, nk) in parameter order."""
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

    def solve(self, na: int, nb: int, nk: int, *, offset: bool) -> Solution | None:
        """Normal-equation solution (θ = ``[a, b, c?]``), or None when the Gram block is too
        ill-conditioned to be trusted (relative eigenvalue below :data:`GRAM_RTOL`)."""
        cols = self.columns(na, nb, nk, offset)
        R = self.G[np.ix_(cols, cols)]
        g = self.G[cols, 0]
        yy = self.G[0, 0]
        d = np.sqrt(np.diag(R))
        if np.any(d == 0):
            return None
        Rs = R / np.outer(d, d)
        gs = g / d
        ev, V = np.linalg.eigh(Rs)
        if not ev[0] > GRAM_RTOL * ev[-1]:
            return None
        try:
            from scipy.linalg import cho_factor, cho_solve

            ths = cho_solve(cho_factor(Rs, lower=False, check_finite=False), gs, check_finite=False)
        except np.linalg.LinAlgError:
            return None
        theta = ths / d
        loss = max(float(yy - 2 * theta @ g + theta @ R @ theta), 0.0)
        p = cols.size
        sigma = np.sqrt(loss / max(self.n_eq - p, 1))
        s = np.sqrt(ev[::-1])
        rho = determination_ratio(d * theta, s, V[:, ::-1].T, sigma)
        theta = theta.copy()
        theta[:na] *= -1.0  # the Gram holds +y(k−i) columns: θ_y = −a
        return Solution(theta, loss, rho, float(s[0] / s[-1]), s)


def _check_orders(na, nb, nk, label):
    for name, v, lo in (("na", na, 0), ("nb", nb, 1), ("nk", nk, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)) or int(v) != v or v < lo:
            raise IdentificationError(f"{label}: {name} must be an integer >= {lo}, got {v!r}")


def _as_signals(u, y, label, names):
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if u.ndim != 1 or y.ndim != 1 or u.size != y.size:
        raise DimensionError(
            f"{label}: input {names[0]!r} and output {names[1]!r} must be 1-D arrays of equal length, "
            f"got shapes {u.shape} and {y.shape}")
    for nm, v in ((names[0], u), (names[1], y)):
        if not np.all(np.isfinite(v)):
            raise IdentificationError(f"{label}: {nm!r} holds non-finite values (NaN or inf)")
    return u, y


def _assemble(theta, cov, na, nb, nk, dt, offset, n_eq, loss, sigma2, *, rho=0.0, cond=1.0):
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    return ArxModel(
        a=np.asarray(theta[:na], dtype=float).copy(),
        b=np.asarray(theta[na : na + nb], dtype=float).copy(),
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
        determination=float(rho),
        cond=float(cond),
    )


def _null_direction_names(vt_row, cols, names) -> str:
    big = np.abs(vt_row) >= 0.1 * np.max(np.abs(vt_row))
    return ", ".join(column_name(c, names) for c, b in zip(cols, big, strict=True) if b)


def fit_arx(
    u,
    y,
    *,
    na: int,
    nb: int,
    nk: int,
    dt: float,
    estimate_offset: bool = False,
    label: str = "data",
    names: tuple[str, str] = ("u", "y"),
) -> ArxModel:
    """Least-squares ARX fit on the arrays as given (no hidden detrending), by QR.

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
    label : str
        How the data are named in error messages (e.g. ``"recording 'sym.csv'"``).
    names : (str, str)
        Names of the input and output signals (columns) in messages.

    Returns
    -------
    ArxModel
        Coefficients with standard errors ``sqrt(diag(σ² (ΦᵀΦ)⁻¹))`` (from ``R⁻¹``), the
        determination ratio and the scaled condition number.

    Raises
    ------
    IdentificationError
        Too few samples for the structure, a regressor identically zero, or regressors that
        are linearly dependent (the input lags alone: not persistently exciting of order nb).
    """
    from scipy.linalg import solve_triangular

    _check_orders(na, nb, nk, label)
    na, nb, nk = int(na), int(nb), int(nk)
    u, y = _as_signals(u, y, label, names)
    p = na + nb + int(estimate_offset)
    k0 = max(na, nk + nb - 1)
    n_eq = y.size - k0
    if n_eq <= p:
        raise IdentificationError(
            f"{label}: too few samples ({y.size}) for na={na}, nb={nb}, nk={nk}: need more than "
            f"{k0 + p}"
        )
    struct = structure_columns(na, nb, nk, estimate_offset)
    # factor the input block first, so that its own rank (persistent excitation) is visible
    order = list(range(na, p)) + list(range(na))
    cols = [struct[i] for i in order]
    R = qr_factor(u, y, cols, k0=k0)
    if not np.all(np.isfinite(R)):
        raise IdentificationError(f"{label}: the regression overflowed (non-finite QR factor): "
                                  f"{names[0]!r} or {names[1]!r} is too large in magnitude; rescale it")
    d = np.linalg.norm(R[:p, :p], axis=0)
    for c, dj in zip(cols, d, strict=True):
        if dj == 0:
            raise IdentificationError(
                f"{label}: regressor {column_name(c, names)} is identically zero on the equation "
                f"window k = {k0}..{y.size - 1}; expected a signal that varies (check the "
                f"{'input' if c[0] == 'u' else 'output'} column)")
    q = nb + int(estimate_offset)  # input block (with the constant) leads the factor
    sol, vt = _solve_factor(R, n_eq)
    if not np.isfinite(sol.loss):
        sub = R[:q, :q]
        _, s_in, vt_in = np.linalg.svd(sub / np.linalg.norm(sub, axis=0))
        if not s_in[-1] > s_in[0] * max(n_eq, q) * np.finfo(float).eps:
            raise IdentificationError(
                f"{label}: input {names[0]!r} is not persistently exciting of order {nb} (nb={nb}): "
                f"the regressors {_null_direction_names(vt_in[-1], cols[:q], names)} are linearly "
                f"dependent (relative singular value {s_in[-1] / s_in[0]:.1e}); use a richer input "
                "(chirp, PRBS) or a smaller nb")
        raise IdentificationError(
            f"{label}: singular regression for na={na}, nb={nb}, nk={nk}: the regressors "
            f"{_null_direction_names(vt[-1], cols, names)} are linearly dependent (relative singular "
            f"value {sol.singular_values[-1] / sol.singular_values[0]:.1e}); the data cannot separate "
            "these parameters: lower the orders")
    sigma2 = sol.loss / max(n_eq - p, 1)
    Rinv = solve_triangular(R[:p, :p], np.eye(p), check_finite=False)
    cov_r = sigma2 * (Rinv @ Rinv.T)
    inv = np.argsort(order)  # factor order -> parameter order [a, b, c]
    theta = sol.theta[inv]
    cov = cov_r[np.ix_(inv, inv)]
    return _assemble(theta, cov, na, nb, nk, dt, estimate_offset, n_eq, sol.loss, sigma2,
                     rho=sol.determination, cond=sol.cond)


#: Largest pole radius of the auxiliary model that generates the instruments and the prefilter
#: of the refined IV: roots at or outside it are reflected (1/r̄) and pulled inside it, so the
#: filters stay stable (an integrator's root at 1 becomes 0.999: a slow but finite memory).
STABLE_RADIUS = 0.999
#: Parameter change, in standard errors, below which the refined IV iteration has converged
#: (a change far inside the estimate's own uncertainty; relative changes of poorly determined
#: coefficients of an oversampled plant fluctuate by percents without meaning).
IV_RTOL = 1e-2


def stable_polynomial(poly, *, radius: float = STABLE_RADIUS) -> np.ndarray:
    """Monic polynomial in q⁻¹ with every root of modulus ``>= radius`` reflected inside.

    Parameters
    ----------
    poly : array_like, shape (n + 1,)
        ``[1, c1, …, c_n]`` (coefficients of powers of q⁻¹).
    radius : float
        Largest root modulus kept; a root ``r`` with ``|r| >= 1`` becomes ``1/r̄`` and every
        root is then scaled to modulus ``<= radius``.

    Returns
    -------
    ndarray, shape (n + 1,)
        The stable polynomial (the input itself when all its roots are inside ``radius``).
    """
    poly = np.asarray(poly, dtype=float)
    if poly.size <= 1:
        return poly
    r = np.roots(poly)
    mod = np.abs(r)
    if np.all(mod < radius):
        return poly
    r = np.where(mod >= 1.0, 1.0 / np.conj(np.where(mod > 0, r, 1.0)), r)
    mod = np.abs(r)
    r = np.where(mod >= radius, r * (radius / np.where(mod > 0, mod, 1.0)), r)
    return np.real(np.poly(r)) * poly[0]


#: Condition number of the equilibrated instrument matrix ZᵀΦ beyond which it is singular
#: (its smallest singular direction is then rounding: 1e-14 relative, near eps).
IV_COND_LIMIT = 1e14


#: Relative size of the prefilter's impulse response below which its start-up transient is over.
SETTLING_RTOL = 1e-10


def settling_samples(den, *, limit: int, rtol: float = SETTLING_RTOL) -> int:
    """Samples after which the impulse response of ``1/den(q)`` stays below ``rtol`` of its peak.

    Parameters
    ----------
    den : array_like, shape (n + 1,)
        Stable monic denominator in powers of q⁻¹.
    limit : int
        Largest value returned (a very slow filter is cut off there).
    """
    from scipy.signal import lfilter

    den = np.asarray(den, dtype=float)
    if den.size <= 1 or limit <= 0:
        return 0
    imp = np.zeros(int(limit) + 1)
    imp[0] = 1.0
    h = np.abs(lfilter([1.0], den, imp))
    big = np.flatnonzero(h > rtol * h.max())
    return int(min(limit, big[-1] + 1)) if big.size else 0


def _at_rest_filter(den, x, zi_unit=None) -> np.ndarray:
    """``x / den(q)`` started at rest at the first sample: as if ``x(k) = x(0)`` for ``k < 0``.

    The prefilter of a record that starts at its operating point then has no start-up
    transient (filtering from zero state would add ``x(0)/den`` impulse responses, which on a
    slow plant dominate the sums for hundreds of samples). ``zi_unit`` is
    ``lfilter_zi([1], den)`` when the caller has it.
    """
    from scipy.signal import lfilter, lfilter_zi

    den = np.asarray(den, dtype=float)
    if den.size <= 1:
        return np.asarray(x, dtype=float) / den[0]
    if zi_unit is None:
        zi_unit = lfilter_zi([1.0], den)
    return lfilter([1.0], den, x, zi=zi_unit * x[0])[0]


def _fill_signals(out, signals, cols, start: int, stop: int) -> None:
    """Rows ``start..stop-1`` of ``[Φ(cols), target]`` from named signals.

    ``signals`` maps ``"y"``, ``"u"``, ``"1"`` (the, possibly filtered, constant column) and
    ``"target"`` to arrays of shape (N,); a ``"y"`` column is ``−y(k−i)``.
    """
    for j, (sig, lag) in enumerate(cols):
        src = signals[sig]
        if sig == "y":
            np.negative(src[start - lag : stop - lag], out=out[:, j])
        else:
            out[:, j] = src[start - lag : stop - lag]
    out[:, len(cols)] = signals["target"][start:stop]


def _iv_products(phi_sig, z_sig, cols, k0, N, p, buf_phi, buf_z, ZtPhi, Zty, ZtZ, G) -> None:
    """Accumulate ZᵀΦ, Zᵀy, ZᵀZ and the Gram ``[Φ, y]ᵀ[Φ, y]`` over blocks of rows (in place)."""
    for start in range(k0, N, CHUNK_ROWS):
        stop = min(start + CHUNK_ROWS, N)
        m = stop - start
        F, Z = buf_phi[:m], buf_z[:m]
        _fill_signals(F, phi_sig, cols, start, stop)
        _fill_signals(Z, z_sig, cols, start, stop)
        ZtPhi += Z[:, :p].T @ F[:, :p]
        Zty += Z[:, :p].T @ F[:, p]
        ZtZ += Z[:, :p].T @ Z[:, :p]
        G += F.T @ F


def _iv_step(model, work, *, prefilter: bool):
    """One (refined) IV solve from the current model: ``(θ, cov, loss, σ², N_eq)``, or None when
    the instrument matrix is singular (see :func:`fit_arx_iv`)."""
    from scipy.signal import lfilter

    u, y, ones, cols, k0, N, p, buf_phi, buf_z = work
    from scipy.signal import lfilter_zi

    A = stable_polynomial(model.A_poly)
    L = A if prefilter else np.ones(1)
    zi = lfilter_zi([1.0], A) if A.size > 1 else None
    with np.errstate(over="ignore", invalid="ignore"):
        forced = lfilter(model.B_poly, [1.0], u) + model.offset
        x = _at_rest_filter(A, forced, zi)
        uf, yf, xf, cf = (_at_rest_filter(L, s, zi if prefilter else None) for s in (u, y, x, ones))
    if not all(np.all(np.isfinite(s)) for s in (uf, yf, xf, cf)):  # pragma: no cover - A is stable
        return None
    kb = k0 + settling_samples(A, limit=N // 4)  # the start-up transients are left out
    n_eq = N - kb
    ZtPhi = np.zeros((p, p))
    Zty = np.zeros(p)
    ZtZ = np.zeros((p, p))
    G = np.zeros((p + 1, p + 1))
    phi_sig = {"y": yf, "u": uf, "1": cf, "target": yf}
    z_sig = {"y": xf, "u": uf, "1": cf, "target": yf}
    with single_threaded():
        _iv_products(phi_sig, z_sig, cols, kb, N, p, buf_phi, buf_z, ZtPhi, Zty, ZtZ, G)
    # equilibrate before solving (columns of very different scales)
    d = np.sqrt(np.abs(np.diag(ZtZ)))
    d = np.where(d > 0, d, 1.0)
    Ms = ZtPhi / np.outer(d, d)
    if not np.all(np.isfinite(Ms)) or np.linalg.cond(Ms) > IV_COND_LIMIT:
        return None
    theta = np.linalg.solve(Ms, Zty / d) / d
    # residual sum of squares from the Gram: ‖y − Φθ‖² = [−θ; 1]ᵀ G [−θ; 1] (relative rounding
    # eps·cond², far below the statistical spread of σ²)
    t1 = np.concatenate([-theta, [1.0]])
    loss = max(float(t1 @ G @ t1), 0.0)
    sigma2 = loss / max(n_eq - p, 1)
    inv = np.linalg.inv(Ms) / np.outer(d, d)
    cov = sigma2 * inv @ ZtZ @ inv.T
    return theta, cov, loss, sigma2, n_eq


def fit_arx_iv(
    u,
    y,
    *,
    na: int,
    nb: int,
    nk: int,
    dt: float,
    estimate_offset: bool = False,
    iterations: int = 20,
    label: str = "data",
    names: tuple[str, str] = ("u", "y"),
) -> ArxModel:
    """Refined instrumental-variable estimate of ``B/A``, consistent under white sensor noise.

    Least squares is biased when the output carries white sensor noise (the regressors
    ``y(k−i)`` are then correlated with the equation error). This is the simplified refined IV
    (SRIV) of Young (*Recursive Estimation and Time-Series Analysis*, 2nd ed., ch. 7; Söderström
    & Stoica, *System Identification*, ch. 8): starting from least squares, each iteration

    1. makes the current ``Â`` stable (:func:`stable_polynomial`: roots reflected inside the unit
       circle; the *auxiliary model*, so an unstable intermediate estimate can never make the
       instruments diverge, which is what made the basic IV refuse over-damped, noisy records);
    2. simulates the noise-free output ``x = (B̂ u(k−nk) + ĉ)/Â`` (the instruments);
    3. prefilters ``u``, ``y``, ``x`` and the constant by ``1/Â`` (the prefilter turns the output
       error into an approximately white equation error, which is what makes SRIV as accurate as
       output-error PEM under white sensor noise);
    4. solves ``θ = (ZᵀΦ)⁻¹ Zᵀ y_f`` with ``Z`` the filtered instruments;

    until the change of θ is below :data:`IV_RTOL` standard errors or ``iterations`` are done. The
    first :func:`settling_samples` of each filter's start-up are left out of the sums. When the
    prefiltered instrument matrix is singular (a plant with an integrator: ``1/Â`` then has a
    near-infinite DC gain) the iteration continues without the prefilter (basic IV with the
    stable auxiliary model's instruments). The standard errors come from the IV covariance
    ``σ² M⁻¹ ZᵀZ M⁻ᵀ``, ``M = ZᵀΦ`` (``σ²`` the variance of the, filtered, equation error,
    taken as white). The products are accumulated over blocks of rows (memory of a
    few signals and one block, not the N × p regressor).

    Parameters are those of :func:`fit_arx`; ``iterations >= 1`` is the largest number of
    refinements.

    Raises
    ------
    IdentificationError
        As :func:`fit_arx`, or when the instrument matrix is singular (the structure is not
        identifiable from these data).
    """

    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise IdentificationError(f"{label}: iterations must be an integer >= 1, got {iterations!r}")
    model = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset, label=label,
                    names=names)
    u, y = _as_signals(u, y, label, names)
    na, nb, nk = int(na), int(nb), int(nk)
    k0 = max(na, nk + nb - 1)
    cols = structure_columns(na, nb, nk, estimate_offset)
    p = len(cols)
    N = y.size
    n_eq = N - k0
    buf_phi = np.empty((CHUNK_ROWS, p + 1))
    buf_z = np.empty((CHUNK_ROWS, p + 1))
    ones = np.ones(N)
    theta_prev = model.theta
    work = (u, y, ones, cols, k0, N, p, buf_phi, buf_z)
    prefiltered = True
    for _ in range(int(iterations)):
        step_ = _iv_step(model, work, prefilter=prefiltered)
        if step_ is None and prefiltered:  # e.g. an integrator: 1/Â nearly singular at DC
            prefiltered = False
            step_ = _iv_step(model, work, prefilter=False)
        if step_ is None:
            raise IdentificationError(f"{label}: instrumental variables: singular instrument matrix "
                                      f"for na={na}, nb={nb}, nk={nk}: the data cannot separate these "
                                      "parameters; lower the orders")
        theta, cov, loss, sigma2, n_eq = step_
        model = _assemble(theta, cov, na, nb, nk, dt, estimate_offset, n_eq, loss, sigma2,
                          rho=model.determination, cond=model.cond)
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
        step = np.max(np.abs(theta - theta_prev) / np.maximum(se, 1e-9 * np.abs(theta) + 1e-300))
        theta_prev = theta
        if step < IV_RTOL:
            break
    return replace(model, estimator="iv")
