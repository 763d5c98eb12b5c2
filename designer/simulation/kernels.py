"""numba-compiled closed-loop kernels.

The controller arithmetic is *not* re-implemented here: the plain functions of
:mod:`designer.runtime` are compiled unchanged (same code objects) with ``numba.njit``, their
module globals rebound to the compiled versions so that they can call each other in
nopython mode. The batch kernels loop over scenarios with ``numba.prange``.

Sampling convention of one step k (both kernels)::

    y[k]      = C x[k] + D u[k-1] + d_out[k]          (sample, then actuate)
    y_meas[k] = y[k] + noise[k]
    u[k]      = controller(y_meas[k] - r[k])          (runtime step; saturated inside)
    x[k+1]    = Ad x[k] + Bd (u[k] + d_in[k])         (exact ZOH of the plant)
"""

from __future__ import annotations

import types

import numba
import numpy as np
from numba import prange

from designer import runtime as _rt

__all__ = ["hosm_advance", "rfl_law", "rfl_step", "lmi_step", "rfl_batch", "lmi_batch",
           "N_STATS", "STAT_NAMES"]

_RUNTIME_KERNELS = ("hosm_advance", "rfl_law", "rfl_step", "lmi_step")


def _compile_runtime():
    ns = dict(vars(_rt))
    out = {}
    for name in _RUNTIME_KERNELS:
        f = getattr(_rt, name)
        clone = types.FunctionType(f.__code__, ns, name, f.__defaults__, f.__closure__)
        out[name] = ns[name] = numba.njit(cache=True, fastmath=False)(clone)
    return out


_jitted = _compile_runtime()
hosm_advance = _jitted["hosm_advance"]
rfl_law = _jitted["rfl_law"]
rfl_step = _jitted["rfl_step"]
lmi_step = _jitted["lmi_step"]

#: Full-rate per-scenario accumulators stored in ``stats[:, i]``.
STAT_NAMES = ("iae", "ise", "max_abs_e", "tv", "energy", "max_abs_u", "sat_fraction")
N_STATS = len(STAT_NAMES)


@numba.njit(cache=True, inline="always")
def _plant_out(C, D, x, u_prev, n):
    y = D * u_prev
    for i in range(n):
        y += C[i] * x[i]
    return y


@numba.njit(cache=True, inline="always")
def _plant_step(Ad, Bd, x, xn, u, n):
    for i in range(n):
        acc = Bd[i] * u
        for j in range(n):
            acc += Ad[i, j] * x[j]
        xn[i] = acc
    for i in range(n):
        x[i] = xn[i]


@numba.njit(cache=True, inline="always")
def _accumulate(st, e, u, u_prev, k, dt, u_min, u_max):
    ae = abs(e)
    st[0] += ae * dt
    st[1] += e * e * dt
    if ae > st[2]:
        st[2] = ae
    if k > 0:
        st[3] += abs(u - u_prev)
    st[4] += u * u * dt
    if abs(u) > st[5]:
        st[5] = abs(u)
    if u <= u_min or u >= u_max:
        st[6] += 1.0


@numba.njit(parallel=True, cache=True)
def rfl_batch(Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
              T, c, g, h, substeps, r, k, inv_b0, u_min, u_max, z0,
              Y, YM, U, E, stats):
    """Closed loop of S LTI plants with the RFL runtime kernel; fills Y, YM, U, E, stats.

    ``dout``, ``din``, ``ref`` are (S, N) (zero-stride broadcasts are fine); ``noise`` is
    (S, N) or (0, N) (then ``noise_std`` > 0 draws from numba's generator).
    """
    S = Ad.shape[0]
    n = Ad.shape[1]
    N = dout.shape[1]
    use_rng = noise.shape[0] == 0 and noise_std > 0.0
    for s in prange(S):
        if use_rng:
            np.random.seed(seed + s)  # noqa: NPY002 (numba: per-thread legacy state)
        x = x0[s].copy()
        xn = np.zeros(n)
        z = z0.copy()
        st = np.zeros(stats.shape[1])
        u_prev = 0.0
        for kk in range(N):
            y = _plant_out(C[s], D[s], x, u_prev, n) + dout[s, kk]
            if use_rng:
                ym = y + noise_std * np.random.standard_normal()  # noqa: NPY002
            elif noise.shape[0] > 0:
                ym = y + noise[s, kk]
            else:
                ym = y
            rk = ref[s, kk]
            u = rfl_step(z, ym - rk, T, c, g, h, substeps, r, k, inv_b0, u_min, u_max)
            e = y - rk
            _accumulate(st, e, u, u_prev, kk, dt, u_min, u_max)
            if kk % decim == 0:
                j = kk // decim
                Y[s, j] = y
                YM[s, j] = ym
                U[s, j] = u
                E[s, j] = e
            _plant_step(Ad[s], Bd[s], x, xn, u + din[s, kk], n)
            u_prev = u
        st[6] /= N
        for i in range(st.shape[0]):
            stats[s, i] = st[i]


@numba.njit(parallel=True, cache=True)
def lmi_batch(Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
              Phi, Gamma, K, u_min, u_max, z0,
              Y, YM, U, E, stats):
    """Closed loop of S LTI plants with the LMI (linear observer) runtime kernel."""
    S = Ad.shape[0]
    n = Ad.shape[1]
    N = dout.shape[1]
    use_rng = noise.shape[0] == 0 and noise_std > 0.0
    for s in prange(S):
        if use_rng:
            np.random.seed(seed + s)  # noqa: NPY002 (numba: per-thread legacy state)
        x = x0[s].copy()
        xn = np.zeros(n)
        z = z0.copy()
        work = np.zeros(z.shape[0])
        st = np.zeros(stats.shape[1])
        u_prev = 0.0
        for kk in range(N):
            y = _plant_out(C[s], D[s], x, u_prev, n) + dout[s, kk]
            if use_rng:
                ym = y + noise_std * np.random.standard_normal()  # noqa: NPY002
            elif noise.shape[0] > 0:
                ym = y + noise[s, kk]
            else:
                ym = y
            rk = ref[s, kk]
            u = lmi_step(z, ym - rk, Phi, Gamma, K, u_min, u_max, work)
            e = y - rk
            _accumulate(st, e, u, u_prev, kk, dt, u_min, u_max)
            if kk % decim == 0:
                j = kk // decim
                Y[s, j] = y
                YM[s, j] = ym
                U[s, j] = u
                E[s, j] = e
            _plant_step(Ad[s], Bd[s], x, xn, u + din[s, kk], n)
            u_prev = u
        st[6] /= N
        for i in range(st.shape[0]):
            stats[s, i] = st[i]

