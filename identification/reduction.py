"""Model-order reduction of identified models to the order their data support.

An ARX fit needs a high order to whiten coloured noise (quantization, sensor noise, drift), but
the plant dynamics it carries inside the band the experiment excited are usually of much lower
order: the extra poles lie outside that band or nearly cancel zeros. A controller designed on the
full model inherits its size and its conditioning, and the d2c of spurious poles near z = 0 or
on the negative real axis is ill defined. :func:`reduce_identified` therefore reduces the
**discrete, delay-free** ARX model, where those poles are harmless: the modes that are unstable,
integrating, or slower than one cycle per recording are kept exactly; the stable rest is reduced
by balanced residualization (balanced truncation with the DC gain kept: Moore 1981; Liu &
Anderson 1989), to the lowest order whose frequency response stays within ``tol`` (relative) of
the full model over the excited band, on every payload (one common order). The Tustin model (the
thesis's continuous path), the ZOH-inverse model (the discrete path) and their analyses are then
rebuilt from the reduced model; the ARX fit itself is unchanged.

Frequencies in rad/s, time in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np
import scipy.linalg as sla

from .continuous import analyze, controllable_canonical, delay_free_part, tustin_d2c, zoh_d2c
from .errors import DimensionError

__all__ = ["Reduction", "reduce_discrete", "reduce_identified", "excited_band", "DEFAULT_TOL"]

#: Largest relative frequency-response error over the excited band accepted for a reduced model.
DEFAULT_TOL = 0.05
#: Points of the band grid on which the error is evaluated.
BAND_POINTS = 400
#: The excited band: where the input's power spectral density is within this factor of its peak.
EXCITED_FRACTION = 1e-2
#: Stable modes faster than this multiple of the excited band's upper edge are not informed by
#: the data (noise and aliasing fit them): they are residualized first, their static gain kept.
FAST_FACTOR = 2.0


@dataclass(frozen=True)
class Reduction:
    """How one model was reduced.

    Attributes
    ----------
    full_order, order : int
        States of the delay-free discrete model before and after.
    kept : int
        Unstable, integrating or unresolved slow modes kept exactly.
    hankel : tuple of float
        Hankel singular values of the reduced (stable) part, descending.
    error : float
        Largest relative frequency-response error over ``band``.
    band : (float, float)
        rad/s.
    """

    full_order: int
    order: int
    kept: int
    hankel: tuple
    error: float
    band: tuple
    fast: int = 0
    fast_error: float = 0.0
    method: str = ("modes beyond 2x the excited band residualized (not informed by the data), then balanced "
                   "residualization of the discrete delay-free model (DC gain kept); unstable, integrating "
                   "and unresolved slow modes kept exactly")

    def to_dict(self) -> dict:
        return {"full_order": self.full_order, "order": self.order, "kept_exactly": self.kept,
                "fast_residualized": self.fast, "fast_residualization_error": self.fast_error,
                "hankel_singular_values": list(self.hankel), "max_relative_error": self.error,
                "band_rad_s": list(self.band), "method": self.method}


def excited_band(u, dt: float) -> tuple[float, float]:
    """Band (rad/s) the input excited: where its Welch PSD is within :data:`EXCITED_FRACTION` of
    the peak, within [one cycle per recording, half the Nyquist frequency]."""
    from scipy.signal import welch

    u = np.asarray(u, dtype=float)
    n = u.size
    lo_lim, hi_lim = 2 * math.pi / (n * dt), 0.5 * math.pi / dt
    f, p = welch(u - u.mean(), fs=1.0 / dt, nperseg=min(n, max(256, n // 8)))
    w = 2 * math.pi * f
    ok = (p >= EXCITED_FRACTION * p.max()) & (w > 0)
    if not ok.any():
        return lo_lim, hi_lim
    lo = max(lo_lim, float(w[ok].min()))
    hi = min(hi_lim, float(w[ok].max()))
    return (lo, hi) if hi > lo else (lo_lim, hi_lim)


def _split(A, B, C, keep_exactly):
    """``A = S diag(As, Ak) S⁻¹`` with ``As`` the modes to reduce and ``Ak`` those kept exactly."""
    n = A.shape[0]
    T, Z, k = sla.schur(A, output="real", sort=lambda re, im: not keep_exactly(complex(re, im)))
    Bt, Ct = Z.T @ B, C @ Z
    if k in (0, n):
        return (T[:k, :k], Bt[:k], Ct[:, :k]), (T[k:, k:], Bt[k:], Ct[:, k:])
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = sla.solve_sylvester(T11, -T22, -T12)  # T11 X − X T22 = −T12 decouples the blocks
    Bt = np.vstack([Bt[:k] - X @ Bt[k:], Bt[k:]])
    Ct = np.hstack([Ct[:, :k], Ct[:, :k] @ X + Ct[:, k:]])
    return (T11, Bt[:k], Ct[:, :k]), (T22, Bt[k:], Ct[:, k:])


def _psd_sqrt(W):
    w, V = np.linalg.eigh(0.5 * (W + W.T))
    return V * np.sqrt(np.clip(w, 0, None))


def _balanced(A, B, C):
    """Balanced realization of a Schur-stable triple and its Hankel singular values."""
    Wc = sla.solve_discrete_lyapunov(A, B @ B.T)
    Wo = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    Lc, Lo = _psd_sqrt(Wc), _psd_sqrt(Wo)
    U, s, Vt = np.linalg.svd(Lo.T @ Lc)
    keep = s > (s[0] * 1e-13 if s.size else 0)
    U, s, Vt = U[:, keep], s[keep], Vt[keep]
    si = 1.0 / np.sqrt(s)
    T = Lc @ Vt.T * si
    Ti = (si[:, None] * U.T) @ Lo.T
    return Ti @ A @ T, Ti @ B, C @ T, s


def _residualize(A, B, C, D, r):
    """Discrete singular perturbation of a balanced realization to order r (DC gain kept)."""
    if r >= A.shape[0]:
        return A, B, C, D
    A11, A12, A21, A22 = A[:r, :r], A[:r, r:], A[r:, :r], A[r:, r:]
    B1, B2, C1, C2 = B[:r], B[r:], C[:, :r], C[:, r:]
    M = np.linalg.solve(np.eye(A22.shape[0]) - A22, np.hstack([A21, B2]))
    return A11 + A12 @ M[:, :r], B1 + A12 @ M[:, r:], C1 + C2 @ M[:, :r], D + C2 @ M[:, r:]


def _response(A, B, C, D, z) -> np.ndarray:
    n = A.shape[0]
    if n == 0:
        return np.full(z.shape, complex(D[0, 0]))
    out = np.empty(z.shape, dtype=complex)
    for i, zi in enumerate(z):
        out[i] = (C @ np.linalg.solve(zi * np.eye(n) - A, B))[0, 0] + D[0, 0]
    return out


def reduce_discrete(sys_d, *, band, tol: float = DEFAULT_TOL, order: int | None = None):
    """Reduce a discrete SISO model (``sys_d.dt > 0``).

    Parameters
    ----------
    sys_d : control.StateSpace or control.TransferFunction
    band : (float, float)
        Band (rad/s) over which the relative error ``|G_r − G| / |G|`` is measured (on the unit
        circle, ``z = exp(j w dt)``); modes slower than ``band[0]`` are kept exactly.
    tol : float
        Largest accepted relative error (ignored when ``order`` is given).
    order : int, optional
        Required order, at least the number of modes kept exactly.

    Returns
    -------
    reduced : control.StateSpace (discrete, same dt)
    info : Reduction
    """
    ss = control.ss(sys_d)
    dt = float(ss.dt)
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (ss.A, ss.B, ss.C, ss.D))
    n = A.shape[0]
    lo, hi = band
    w = np.logspace(math.log10(lo), math.log10(hi), BAND_POINTS)
    z = np.exp(1j * w * dt)
    G = _response(A, B, C, D, z)
    floor = 1e-3 * float(np.max(np.abs(G))) if G.size else 1.0

    def keep_exactly(lam: complex) -> bool:  # unstable, integrating, or slower than the band
        return abs(lam) >= 1.0 - 1e-12 or (abs(lam) > 0 and abs(np.log(complex(lam))) / dt < lo)

    def speed(lam: complex) -> float:  # rad/s, inf at z = 0
        return math.inf if abs(lam) < 1e-300 else float(abs(np.log(complex(lam))) / dt)

    # modes far faster than anything the experiment excited are not informed by the data (an ARX
    # fit places poles there to whiten noise and aliasing): residualize them first
    # (x_f = (I - A_f)^-1 B_f u, exact at DC), so that spurious poles near z = 0 or z = -1 never
    # reach the models or the regions
    lams = np.linalg.eigvals(A)
    stable = sorted((speed(lam) for lam in lams if abs(lam) < 1.0 - 1e-12), reverse=True)  # fastest first

    def residualized(factor, at_most=None):
        k = sum(1 for v in stable if v > factor * hi)
        if at_most is not None:
            k = min(k, at_most)
        while 0 < k < len(stable) and stable[k] >= stable[k - 1] * (1 - 1e-9):
            k -= 1  # never split a complex pair (or equal speeds)
        if k == 0:
            return A, B, C, D, 0
        if k == len(stable):
            threshold = 0.5 * stable[-1]
        else:  # halfway (geometrically) to the next slower mode: no eigenvalue lies near it
            threshold = (math.sqrt(stable[k - 1] * stable[k]) if math.isfinite(stable[k - 1])
                         else 2 * stable[k])
        (Ar, Br, Cr), (Af, Bf, Cf) = _split(
            A, B, C, lambda lam: abs(lam) < 1.0 - 1e-12 and speed(lam) > threshold)
        Dr = D + Cf @ np.linalg.solve(np.eye(Af.shape[0]) - Af, Bf)
        return Ar, Br, Cr, Dr, Af.shape[0]

    cap = None if order is None else max(0, n - order)  # a required order keeps enough states
    Ar, Br, Cr, Dr, n_fast = residualized(FAST_FACTOR, cap)
    G_arx = G
    A, B, C, D = Ar, Br, Cr, Dr
    G = _response(A, B, C, D, z)  # the reference from here on: the data do not inform faster modes
    fast_error = float(np.max(np.abs(G - G_arx) / np.maximum(np.abs(G_arx), floor)))
    (As, Bs, Cs), (Ak, Bk, Ck) = _split(A, B, C, keep_exactly)
    nk = Ak.shape[0]
    if As.shape[0] == 0:
        parts = (Ak, Bk, Ck, D)

        err = float(np.max(np.abs(_response(*parts, z) - G) / np.maximum(np.abs(G), floor)))
        return control.ss(*parts, dt), Reduction(n, nk, nk, (), err, (lo, hi), n_fast, fast_error)
    Ab, Bb, Cb, hsv = _balanced(As, Bs, Cs)
    ns = Ab.shape[0]

    def build(r):
        Ar, Br, Cr, Dr = _residualize(Ab, Bb, Cb, D, r)
        return sla.block_diag(Ar, Ak), np.vstack([Br, Bk]), np.hstack([Cr, Ck]), Dr

    def error(parts):
        return float(np.max(np.abs(_response(*parts, z) - G) / np.maximum(np.abs(G), floor)))

    if order is not None:
        r = order - nk
        if r < 0:
            raise DimensionError(f"reduction to order {order}: expected at least {nk} (modes kept exactly)")
        if r > ns:
            raise DimensionError(f"reduction to order {order}: at most {ns + nk} states remain after the "
                                 "fast modes")
        parts = build(r)
        return control.ss(*parts, dt), Reduction(n, order, nk, tuple(hsv.tolist()), error(parts), (lo, hi),
                                                 n_fast, fast_error)
    for r in range(ns + 1):
        parts = build(r)
        err = error(parts)
        if err <= tol:
            return control.ss(*parts, dt), Reduction(n, r + nk, nk, tuple(hsv.tolist()), err, (lo, hi),
                                                     n_fast, fast_error)
    parts = build(ns)
    return control.ss(*parts, dt), Reduction(n, ns + nk, nk, tuple(hsv.tolist()), error(parts), (lo, hi),
                                             n_fast, fast_error)


def reduce_identified(models, *, tol: float = DEFAULT_TOL, order: int | None = None):
    """Reduce every identified model to one common order (the largest any of them needs).

    Each model's discrete delay-free ARX model is reduced over its recording's excited band;
    then ``discrete``, ``continuous`` (Tustin), ``canonical``, ``analysis``, ``delay_free``
    (ZOH inverse) and ``delay_free_analysis`` are rebuilt from the reduced model and the dead
    time. The ARX fit, its validation and the recordings are unchanged.

    Returns
    -------
    models : list of IdentifiedModel
    infos : list of Reduction
    """
    prepared = []
    for m in models:
        free_tf, delay = delay_free_part(m.arx.a, m.arx.b, m.arx.nk, m.arx.dt)
        band = excited_band(m.recording.u, m.recording.dt)
        prepared.append((m, free_tf, delay, band))
    if order is None:  # each model's own lowest order within tol; one common order: the largest
        order = max(reduce_discrete(tf, band=band, tol=tol)[1].order for _, tf, _, band in prepared)
    reduced = [reduce_discrete(tf, band=band, order=order) for _, tf, _, band in prepared]
    out, infos = [], []
    for (m, _tf, delay, _band), (red, info) in zip(prepared, reduced, strict=True):
        red_tf = control.tf(red)
        full = red_tf * control.tf([1.0], np.r_[1.0, np.zeros(delay)], m.arx.dt) if delay else red_tf
        cont = tustin_d2c(full, prewarp=m.prewarp)
        canon = controllable_canonical(cont)
        conv = zoh_d2c(red_tf)
        free = controllable_canonical(conv.system)
        out.append(replace(m, discrete=control.tf(full), continuous=cont, canonical=canon,
                           analysis=analyze(cont), delay_free=free, delay_free_conversion=conv,
                           delay_free_analysis=analyze(free),
                           delay_free_discrete=controllable_canonical(red_tf)))
        infos.append(info)
    return out, infos
