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

import math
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
def _gauss_pair():
    """Two independent standard normals by Box–Muller from numba's per-thread generator
    (cheaper than drawing ``standard_normal`` twice)."""
    u1 = np.random.random()  # noqa: NPY002
    u2 = np.random.random()  # noqa: NPY002
    rad = math.sqrt(-2.0 * math.log(1.0 - u1))
    ang = 2.0 * math.pi * u2
    return rad * math.cos(ang), rad * math.sin(ang)


@numba.njit(cache=True, inline="always")
def _accumulate(st, e, u, u_prev, k, dt, u_min, u_max):
    ae = abs(e)
    st[0] += ae * dt
    st[1] += e * e * dt
    if math.isnan(ae):
        st[2] = math.inf  # diverged: keep it visible in max_abs_e
    elif ae > st[2]:
        st[2] = ae
    if k > 0:
        st[3] += abs(u - u_prev)
    st[4] += u * u * dt
    if abs(u) > st[5]:
        st[5] = abs(u)
    if u <= u_min or u >= u_max:
        st[6] += 1.0


#: Controller kinds of :func:`_batch`.
KIND_RFL, KIND_LMI = 0, 1


@numba.njit(parallel=True, cache=True)
def _batch(kind, Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
           T, c, g, h, substeps, r, k, inv_b0, Phi, Gamma, K, u_min, u_max, z0,
           Y, YM, U, E, stats, XR, ZR):
    """Closed loop of S LTI plants with one runtime controller kernel; fills Y, YM, U, E, stats.

    ``kind`` selects the controller: :data:`KIND_RFL` uses ``T, c, g, h, substeps, r, k,
    inv_b0`` (:func:`rfl_step`), :data:`KIND_LMI` uses ``Phi, Gamma, K`` (:func:`lmi_step`);
    the other set is ignored. ``dout``, ``din``, ``ref`` are (S, N) (zero-stride broadcasts are
    fine); ``noise`` is (S, N) or (0, N) (then ``noise_std`` > 0 draws from numba's generator).
    ``XR`` (S, N', n) and ``ZR`` (S, N', nz) receive the plant and observer states at the stored
    samples (before the update) unless their first dimension is 0.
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
        nz = z.shape[0]
        zprev = np.zeros(nz)
        work = np.zeros(nz)
        st = np.zeros(stats.shape[1])
        u_prev = 0.0
        cnt = 0
        spare = 0.0
        have_spare = False
        for kk in range(N):
            y = _plant_out(C[s], D[s], x, u_prev, n) + dout[s, kk]
            if use_rng:
                if have_spare:
                    gz = spare
                    have_spare = False
                else:
                    gz, spare = _gauss_pair()
                    have_spare = True
                ym = y + noise_std * gz
            elif noise.shape[0] > 0:
                ym = y + noise[s, kk]
            else:
                ym = y
            rk = ref[s, kk]
            if XR.shape[0] > 0:
                for i in range(nz):
                    zprev[i] = z[i]
            if kind == KIND_RFL:
                u = rfl_step(z, ym - rk, T, c, g, h, substeps, r, k, inv_b0, u_min, u_max)
            else:
                u = lmi_step(z, ym - rk, Phi, Gamma, K, u_min, u_max, work)
            e = y - rk
            _accumulate(st, e, u, u_prev, kk, dt, u_min, u_max)
            if cnt == 0:
                j = kk // decim
                Y[s, j] = y
                YM[s, j] = ym
                U[s, j] = u
                E[s, j] = e
                if XR.shape[0] > 0:
                    for i in range(n):
                        XR[s, j, i] = x[i]
                    for i in range(nz):
                        ZR[s, j, i] = zprev[i]
            _plant_step(Ad[s], Bd[s], x, xn, u + din[s, kk], n)
            u_prev = u
            cnt += 1
            if cnt == decim:
                cnt = 0
        st[6] /= N
        for i in range(st.shape[0]):
            stats[s, i] = st[i]


_NO_MATRIX = np.zeros((1, 1))
_NO_VECTOR = np.zeros(1)


def rfl_batch(Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
              T, c, g, h, substeps, r, k, inv_b0, u_min, u_max, z0,
              Y, YM, U, E, stats, XR, ZR):
    """Closed loop of S LTI plants with the RFL runtime kernel (see :func:`_batch`)."""
    _batch(KIND_RFL, Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
           T, c, g, h, substeps, r, k, inv_b0, _NO_MATRIX, np.zeros((1, 2)), _NO_VECTOR,
           u_min, u_max, z0, Y, YM, U, E, stats, XR, ZR)


def lmi_batch(Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
              Phi, Gamma, K, u_min, u_max, z0,
              Y, YM, U, E, stats, XR, ZR):
    """Closed loop of S LTI plants with the LMI (linear observer) runtime kernel."""
    _batch(KIND_LMI, Ad, Bd, C, D, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
           _NO_MATRIX, _NO_VECTOR, _NO_VECTOR, 0.0, 1, 1, _NO_VECTOR, 1.0, Phi, Gamma, K,
           u_min, u_max, z0, Y, YM, U, E, stats, XR, ZR)


@numba.njit(cache=True)
def sosm_lti_loop(Ads, Bds, seg_start, C, x0, R, dt, T, c, g, h, substeps, b, k1, k2, p,
                  u_min, u_max, X, U, Z):
    """Smooth real twisting (eq. 3.3.5) + drift observer on a piecewise-LTI plant.

    Outputs ``C[j, 0] x`` (σ0 + r0) and ``C[j, 1] x`` (σ1 + r1) are measured (D = 0);
    segment j (``Ads[j], Bds[j], C[j]``) applies from sample ``seg_start[j]`` on. Fills X (N, n), U (N,),
    Z (N, m+1) (observer state at each sample, before its update).
    """
    N = R.shape[0]
    n = x0.shape[0]
    x = x0.copy()
    xn = np.zeros(n)
    z = np.zeros(T.shape[0])
    seg = 0
    e0 = (p - 2.0) / p
    e1 = (p - 2.0) / (p - 1.0)
    for kk in range(N):
        while seg + 1 < seg_start.shape[0] and kk >= seg_start[seg + 1]:
            seg += 1
        y0 = 0.0
        y1 = 0.0
        for i in range(n):
            y0 += C[seg, 0, i] * x[i]
            y1 += C[seg, 1, i] * x[i]
        s0 = y0 - R[kk, 0]
        s1 = y1 - R[kk, 1]
        v = 0.0
        if s0 != 0.0:
            v -= k1 * abs(s0) ** e0 * (1.0 if s0 > 0 else -1.0)
        if z[0] != 0.0:
            v -= k2 * abs(z[0]) ** e1 * (1.0 if z[0] > 0 else -1.0)
        u = (v - z[1]) / b
        if u > u_max:
            u = u_max
        elif u < u_min:
            u = u_min
        for i in range(n):
            X[kk, i] = x[i]
        for i in range(z.shape[0]):
            Z[kk, i] = z[i]
        U[kk] = u
        hosm_advance(z, s1, u, T, c, g, h, substeps)
        _plant_step(Ads[seg], Bds[seg], x, xn, u, n)
