"""Subspace identification (PO-MOESP) of a SISO discrete-time model, own numpy/scipy code.

Method (Verhaegen, "Identification of the deterministic part of MIMO state space models given in
innovations form from input-output data", *Automatica* 30(1), 1994; Verhaegen & Verdult,
*Filtering and System Identification*, 2007, sec. 9.5 and 9.6). With ``s`` block rows (the
horizon) and ``M = N − 2s + 1`` columns, the block Hankel matrices of past and future inputs
and outputs are ``U_p, U_f, Y_p, Y_f`` (each ``s × M``). The instrument is the past
``W_p = [U_p; Y_p]``. The LQ factorization ::

    [U_f; W_p; Y_f] = L Qᵀ,   L = [[L11, 0, 0], [L21, L22, 0], [L31, L32, L33]]

(one QR of the ``M × 4s`` transpose) gives ``L32``, whose column space is, in open loop and for
any output noise uncorrelated with the input (white or coloured), asymptotically the column space
of the extended observability matrix ``Γ_s = [C; CA; …; CA^{s−1}]``: the projection on ``W_p``
removes the noise, the one orthogonal to ``U_f`` removes the future inputs. The estimator is
therefore consistent where ARX least squares is biased (output noise). Then

* ``Γ_s = U₁ S₁^{1/2}`` from the SVD ``L32 = U S Vᵀ`` truncated at order ``n``;
  the singular values ``S`` tell the order (:func:`order_hint`);
* ``C`` = first row of ``Γ_s``, ``A`` from the shift invariance ``Γ_s[1:] = Γ_s[:-1] A``
  (least squares);
* ``B, D`` by least squares from ``Γ⊥ᵀ L31 L11⁻¹ = Γ⊥ᵀ H_s`` (``Γ⊥`` the orthogonal complement of
  ``Γ_s``, ``H_s`` the lower block-Toeplitz matrix of ``D, CB, CAB, …``), which is linear in
  ``(B, D)`` and needs no simulation (unstable ``A`` included).

On noise-free data with a persistently exciting input every relation is exact and the Markov
parameters ``D, CB, CAB, …`` are recovered to rounding (``tests/identification/test_subspace.py``).
Under feedback (the input correlates with past noise) PO-MOESP is biased; give the reference
(set point / dither) as ``reference`` to :func:`fit_subspace` and the input is first replaced
by its projection on the reference (two-stage method, Van den Hof & Schrama, *Automatica* 29(6),
1993), which is uncorrelated with the noise.
"""

from __future__ import annotations

import numpy as np

from ._blas import single_threaded
from .arx import ArxModel, _check_orders
from .errors import DimensionError, IdentificationError

__all__ = ["fit_subspace", "subspace_ss", "order_hint", "default_horizon", "REFERENCE_LAGS"]

#: Lags 0 … REFERENCE_LAGS of the FIR that projects the input on the reference (two-stage).
REFERENCE_LAGS = 50
#: Fewest Hankel columns per row of the stacked matrix (``M ≥ MIN_COLUMNS_PER_ROW · 4s``), so the
#: sample correlations behind the LQ factor average over enough data.
MIN_COLUMNS_PER_ROW = 5


def default_horizon(n: int, n_samples: int) -> int:
    """Block rows ``s = max(2n + 2, 10)`` (a longer horizon averages the noise better), reduced
    so that the Hankel matrices keep ``M ≥`` :data:`MIN_COLUMNS_PER_ROW` ``· 4s`` columns."""
    s = max(2 * n + 2, 10)
    while s > n + 1 and n_samples - 2 * s + 1 < MIN_COLUMNS_PER_ROW * 4 * s:
        s -= 1
    return s


def _signals(u, y, label="data"):
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if u.ndim != 1 or y.ndim != 1 or u.size != y.size:
        raise DimensionError(f"{label}: u and y must be 1-D arrays of equal length, got shapes "
                             f"{u.shape} and {y.shape}")
    for nm, v in (("u", u), ("y", y)):
        if not np.all(np.isfinite(v)):
            raise IdentificationError(f"{label}: {nm!r} holds non-finite values (NaN or inf)")
    return u, y


def _hankel(x: np.ndarray, start: int, rows: int, cols: int) -> np.ndarray:
    """``H[i, j] = x[start + i + j]``, shape (rows, cols) (a strided view)."""
    from numpy.lib.stride_tricks import sliding_window_view

    return sliding_window_view(x[start:start + rows + cols - 1], cols)[:rows]


def _lq_blocks(u: np.ndarray, y: np.ndarray, s: int, constant: bool = False):
    """``L11, L31, L32`` of the PO-MOESP LQ factorization (module docstring). With ``constant``
    a row of ones joins the future inputs, so that an output offset is projected out with them
    (``L11``, ``L31`` then have ``s + 1`` columns, the last one the constant's)."""
    M = u.size - 2 * s + 1
    c = int(constant)
    blocks = [_hankel(u, s, s, M)] + ([np.ones((1, M))] if constant else []) + [
        _hankel(u, 0, s, M), _hankel(y, 0, s, M), _hankel(y, s, s, M)]
    R = np.linalg.qr(np.vstack(blocks).T / np.sqrt(M), mode="r")
    L = R.T
    f = s + c
    return L[:f, :f], L[f + 2 * s:, :f], L[f + 2 * s:, f:f + 2 * s]


def order_hint(singular_values, *, max_order: int | None = None) -> int:
    """Model order suggested by the singular values of ``L32``: the ``n`` of the largest ratio
    ``σ_n / σ_{n+1}`` (the largest gap on a log scale), ``1 ≤ n ≤ max_order``.

    Parameters
    ----------
    singular_values : array_like, shape (s,)
        Non-increasing, as returned by :func:`subspace_ss`.
    max_order : int, optional
        Largest order considered (default ``s − 1``).
    """
    sv = np.asarray(singular_values, dtype=float).ravel()
    if sv.size < 2:
        raise IdentificationError(f"singular_values: need at least 2 values, got {sv.size}")
    top = sv.size - 1 if max_order is None else int(min(max_order, sv.size - 1))
    if top < 1:
        raise IdentificationError(f"max_order must be >= 1, got {max_order!r}")
    floor = np.finfo(float).tiny + sv[0] * np.finfo(float).eps
    g = np.log(np.maximum(sv[:top], floor)) - np.log(np.maximum(sv[1:top + 1], floor))
    return int(np.argmax(g)) + 1


def subspace_ss(u, y, n: int, *, horizon: int | None = None):
    """State-space model ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k) + D u(k)`` by PO-MOESP.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples (any units; used as given, no detrending).
    n : int
        State dimension, ``1 ≤ n < horizon``.
    horizon : int, optional
        Block rows ``s`` of the Hankel matrices (default :func:`default_horizon`).

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, 1)
    C : ndarray, shape (1, n)
    D : ndarray, shape (1, 1)
        In output units per input unit (B, D) in the basis ``Γ_s = U₁ S₁^{1/2}``.
    singular_values : ndarray, shape (s,)
        Singular values of ``L32`` (scaled by ``1/√M``), non-increasing; see :func:`order_hint`.

    Raises
    ------
    IdentificationError
        Orders or horizon out of range, too few samples, or an input that does not excite the
        future-input block (``L11`` singular).
    """
    with single_threaded():
        return _subspace(u, y, n, horizon=horizon, constant=False)


def _subspace(u, y, n, *, horizon, constant):
    """:func:`subspace_ss`; with ``constant`` an output offset is projected out (not returned)."""
    u, y = _signals(u, y)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise IdentificationError(f"n must be an integer >= 1, got {n!r}")
    n = int(n)
    s = default_horizon(n, u.size) if horizon is None else horizon
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s <= n:
        raise IdentificationError(f"horizon must be an integer > n = {n}, got {s!r}")
    s = int(s)
    M = u.size - 2 * s + 1
    if M < 4 * s:
        raise IdentificationError(f"too few samples ({u.size}) for order n={n} with horizon {s}: "
                                  f"need at least {6 * s - 1}")
    su, sy = float(np.std(u)), float(np.std(y))
    if su == 0.0 or sy == 0.0:
        raise IdentificationError(f"{'u' if su == 0.0 else 'y'} is constant: nothing to identify")
    L11, L31, L32 = _lq_blocks(u / su, y / sy, s, constant)
    Us, sv, _ = np.linalg.svd(L32)
    if not sv[n - 1] > 0.0:
        raise IdentificationError(f"order n={n} exceeds the rank of the data (singular values "
                                  f"{np.array2string(sv, precision=2)})")
    gam = Us[:, :n] * np.sqrt(sv[:n])
    C = gam[:1, :].copy()
    A = np.linalg.lstsq(gam[:-1], gam[1:], rcond=None)[0]
    # B, D from  Γ⊥ᵀ L31 L11⁻¹ = Γ⊥ᵀ H_s,  H_s[i, j] = h(i − j), h0 = D, h_k = Γ[k−1] B
    perp = Us[:, n:].T                                          # (s − n, s)
    d11 = np.abs(np.diag(L11))
    if not d11.min() > d11.max() * s * np.finfo(float).eps:
        raise IdentificationError(f"u is not persistently exciting of order {s} (horizon): the "
                                  "future-input block is singular; use a richer input or a shorter "
                                  "horizon")
    from scipy.linalg import solve_triangular

    # perp L31 L11⁻¹, (s − n, s); a constant's column (the last) involves only the offset
    Mx = solve_triangular(L11, (perp @ L31).T, trans="T", lower=True).T[:, :s]
    rows, rhs = [], []
    for j in range(s):
        coef_b = np.zeros((perp.shape[0], n))
        for i in range(j + 1, s):
            coef_b += np.outer(perp[:, i], gam[i - j - 1])
        rows.append(np.hstack([perp[:, j:j + 1], coef_b]))
        rhs.append(Mx[:, j])
    sol = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    D = np.array([[sol[0] * sy / su]])
    B = sol[1:].reshape(n, 1) / su
    C = C * sy
    return A, B, C, D, sv


def _project_on_reference(u: np.ndarray, r: np.ndarray, lags: int) -> np.ndarray:
    """Least-squares FIR (lags 0 … ``lags``, with a constant) of ``u`` on ``r``: the part of the
    input the reference explains (first stage of the two-stage method)."""
    N = u.size
    Phi = np.ones((N, lags + 2))
    for j in range(lags + 1):
        Phi[:j, j] = 0.0
        Phi[j:, j] = r[:N - j]
    coef = np.linalg.lstsq(Phi, u, rcond=None)[0]
    return Phi @ coef


def fit_subspace(u, y, *, na: int, nb: int, nk: int, dt: float, estimate_offset: bool = False,
                 reference=None) -> ArxModel:
    """Subspace (PO-MOESP) estimate of ``q^{-nk} B(q) / A(q)`` as a polynomial :class:`ArxModel`.

    The denominator comes from :func:`subspace_ss` of order ``n = na`` on the input shifted by
    ``nk`` (``u(k − nk)``): ``A(q)`` is the characteristic polynomial of ``A``. The numerator
    ``b1 … b_nb`` is then the least-squares solution of ``A(q) y(k) = B(q) u(k − nk) + c + w(k)``
    with ``A`` fixed: only input lags are regressors, so the estimate is consistent for any
    output noise uncorrelated with the input (open loop), and with ``nb = na + 1`` it is the
    transfer function of the state-space estimate on exact data.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output samples (input and output units).
    na : int
        Order (state dimension and denominator degree), ``>= 1``.
    nb : int
        Number of numerator coefficients, ``>= 1``.
    nk : int
        Input delay in samples, ``>= 0`` (``nk = 0``: direct feedthrough).
    dt : float
        Sample time in seconds (stored on the model).
    estimate_offset : bool
        Remove the means before the subspace step and estimate the constant ``c`` of the
        equation ``A(q) y = B(q) u(k − nk) + c`` (as in :func:`~identification.arx.fit_arx`).
    reference : array_like, shape (N,), optional
        Reference (set point, dither) of a closed-loop recording. The input is replaced by its
        projection on lags 0 … :data:`REFERENCE_LAGS` of the reference before both steps
        (two-stage method, module docstring), which keeps the estimate consistent under feedback.

    Returns
    -------
    ArxModel
        With ``estimator = "subspace"``. ``covariance``, ``a_std`` and ``b_std`` are None: the
        SVD step has no parameter covariance this code can give honestly (the numerator's least
        squares covariance would ignore the uncertainty of ``A``). ``noise_variance`` and
        ``loss`` are from the free-run simulation residual ``y − ŷ`` (for an unstable ``A``,
        whose simulation diverges, from the equation residual ``A(q) y − B(q) u − c``);
        ``n_samples`` is the number of residual samples.

    Raises
    ------
    IdentificationError
        Orders out of range, too few samples, an input that does not excite the model.
    DimensionError
        ``u``, ``y`` (and ``reference``) of different lengths.
    """
    with single_threaded():
        return _fit_subspace(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset,
                             reference=reference)


def _fit_subspace(u, y, *, na, nb, nk, dt, estimate_offset, reference):
    from .validation import fir

    _check_orders(na, nb, nk, "data")
    if int(na) < 1:
        raise IdentificationError(f"data: na must be an integer >= 1 for the subspace estimator "
                                  f"(the state dimension), got {na!r}")
    na, nb, nk = int(na), int(nb), int(nk)
    u, y = _signals(u, y)
    if reference is not None:
        r = np.ascontiguousarray(reference, dtype=float)
        if r.shape != u.shape:
            raise DimensionError(f"reference must have the shape of u {u.shape}, got {r.shape}")
        if not np.all(np.isfinite(r)) or np.ptp(r) == 0.0:
            raise IdentificationError("reference must be finite and vary (it is the instrument of "
                                      "the two-stage estimate)")
        lags = int(min(REFERENCE_LAGS, max(1, u.size // 20)))
        u = _project_on_reference(u, r, lags)
    N = u.size
    if N - nk < 10 * (na + nb + 2):
        raise IdentificationError(f"data: too few samples ({N}) for na={na}, nb={nb}, nk={nk}")
    A, _, _, _, _ = _subspace(u[:N - nk], y[nk:], na, horizon=None, constant=estimate_offset)
    a = np.real(np.poly(A))[1:]
    A_poly = np.concatenate([[1.0], a])
    # numerator by least squares with A fixed: A(q) y(k) = Σ b_j u(k − nk − j) + c
    k0 = max(na, nk + nb - 1)
    z = fir(A_poly, y)[k0:]
    cols = [np.concatenate([np.zeros(nk + j), u[:N - nk - j]])[k0:] for j in range(nb)]
    if estimate_offset:
        cols.append(np.ones(N - k0))
    Phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(Phi, z, rcond=None)
    b = theta[:nb].copy()
    c = float(theta[nb]) if estimate_offset else 0.0
    model = ArxModel(a=a, b=b, na=na, nb=nb, nk=nk, dt=float(dt), offset=c,
                     estimate_offset=bool(estimate_offset), estimator="subspace")
    p = na + nb + int(estimate_offset)
    if np.max(np.abs(np.roots(A_poly)), initial=0.0) < 1.0:
        from .validation import simulate_arx

        e = (y - simulate_arx(model, u))[k0:]
    else:
        e = z - Phi @ theta
    loss = float(e @ e)
    from dataclasses import replace

    return replace(model, loss=loss, noise_variance=loss / max(e.size - p, 1), n_samples=int(e.size))
