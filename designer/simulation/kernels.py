"""numba-compiled closed-loop kernels.

The controller arithmetic is *not* re-implemented here: the plain functions of
:mod:`designer.runtime` are compiled unchanged (same code objects) with ``numba.njit``, their
module globals rebound to the compiled versions so that they can call each other in
nopython mode. The batch kernel loops over scenarios with ``numba.prange``.

Sampling convention of one step k (plants are strictly proper discrete triples at the
controller dt, in deviation units around the operating point ``(u0, y0)``)::

    y[k]      = y0 + C x[k] + d_out[k]                  (sample, then actuate)
    y_meas[k] = y[k] + noise[k]
    u[k]      = controller(y_meas[k], r[k])             (runtime step: clipped, or a fault)
    x[k+1]    = A x[k] + B (u[k] − u0 + d_in[k])

A fault of the runtime (reading or set point refused, non-finite state) stops the scenario:
its code and sample are stored in ``faults[s]`` and the remaining stored samples are NaN.

The runtime's functions are inlined into the kernels (``inline="always"``: no call overhead
and no reference counting of the shared parameter arrays per step). numba's on-disk cache
only watches the file that defines a function, so a kernel cached with an older runtime would
keep running the old arithmetic: :func:`_refresh_cache` drops the cached kernels whenever the
SHA-256 of ``designer/runtime.py`` changes.
"""

from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path

import numba
import numpy as np
from numba import prange

from designer import runtime as _rt

__all__ = ["input_fault", "hosm_advance", "rfl_step", "lmi_step", "pid_kind_step", "batch", "KIND_RFL",
           "KIND_LMI", "KIND_PID", "N_PID", "N_STATS", "STAT_NAMES", "sosm_lti_loop"]

_RUNTIME_KERNELS = ("input_fault", "hosm_advance", "rfl_step", "lmi_step", "pid_kind_step")


def _compile_runtime():
    ns = dict(vars(_rt))
    out = {}
    for name in _RUNTIME_KERNELS:
        f = getattr(_rt, name)
        clone = types.FunctionType(f.__code__, ns, name, f.__defaults__, f.__closure__)
        out[name] = ns[name] = numba.njit(cache=True, fastmath=False, inline="always")(clone)
    return out


_jitted = _compile_runtime()
input_fault = _jitted["input_fault"]
hosm_advance = _jitted["hosm_advance"]
rfl_step = _jitted["rfl_step"]
lmi_step = _jitted["lmi_step"]
pid_kind_step = _jitted["pid_kind_step"]

#: Full-rate per-scenario accumulators stored in ``stats[:, i]`` (up to a fault).
STAT_NAMES = ("iae", "ise", "max_abs_e", "tv", "energy", "max_abs_u", "sat_fraction")
N_STATS = len(STAT_NAMES)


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
def _accumulate(st, e, u, u_prev, u0, k, dt, u_min, u_max):
    ae = abs(e)
    st[0] += ae * dt
    st[1] += e * e * dt
    if ae > st[2]:
        st[2] = ae
    if k > 0:
        st[3] += abs(u - u_prev)
    du = u - u0
    st[4] += du * du * dt
    if abs(u) > st[5]:
        st[5] = abs(u)
    if u <= u_min or u >= u_max:
        st[6] += 1.0


#: Controller kinds of :func:`batch`.
KIND_RFL, KIND_LMI, KIND_PID = 0, 1, 2
#: Length of the PID parameter vector of :func:`batch`: ``[kp, ki, kd, tf, b, c, aw, tt]``.
N_PID = 8


@numba.njit(parallel=True, cache=True)
def batch(kind, A, B, C, x0, dout, din, ref, noise, noise_std, seed, dt, decim,
          F, Gu, Gy, K, Kq, nq, aw,
          T, c, g, h, substeps, rdeg, k, inv_b0, pidp,
          u0, y0, u_min, u_max, y_min, y_max, nc,
          Y, YM, U, E, stats, faults, XR, ZR):
    """Closed loop of S strictly proper discrete plants with one runtime controller kind.

    Parameters
    ----------
    kind : int
        :data:`KIND_LMI` uses ``F, Gu, Gy, K, Kq, nq, aw`` (:func:`lmi_step`), :data:`KIND_RFL`
        uses ``T, c, g, h, substeps, rdeg, k, inv_b0`` (:func:`rfl_step`), :data:`KIND_PID`
        uses ``pidp`` (:data:`N_PID`,) ``[kp, ki, kd, tf, b, c, aw, tt]`` (:func:`pid_kind_step`);
        the other sets are ignored.
    A (S, n, n), B (S, n), C (S, n)
        Plants at the controller dt, deviation units.
    x0 : (S, n)
    dout, din, ref : (S, N)
        Output disturbance (output units), input disturbance (actuator units), set point
        (absolute, sensor units); zero-stride broadcasts are fine.
    noise : (S, N) or (0, N)
        Explicit sensor noise; with shape (0, N) and ``noise_std`` > 0 the noise is drawn from
        numba's generator seeded with ``seed + s``.
    nc : int
        Controller state size (N for LMI, m + 1 for RFL, 4 for PID), without the integrator.
    Y, YM, U, E : (S, N')
        Outputs at every ``decim``-th sample: y, y_meas, u, e = y − r.
    stats : (S, N_STATS)
    faults : (S, 2) int64
        ``[code, sample]`` of the first runtime fault (``[0, -1]`` without one).
    XR (S, N', n), ZR (S, N', nc + nq)
        Plant and controller states at the stored samples (before the update) unless their
        first dimension is 0.
    """
    S = A.shape[0]
    n = A.shape[1]
    N = dout.shape[1]
    Nd = Y.shape[1]
    use_rng = noise.shape[0] == 0 and noise_std > 0.0
    record = XR.shape[0] > 0
    for s in prange(S):
        if use_rng:
            np.random.seed(seed + s)  # noqa: NPY002 (numba: per-thread legacy state)
        x = x0[s].copy()
        xn = np.zeros(n)
        xs = np.zeros(nc)
        q = np.zeros(nq)
        work = np.zeros(nc)
        st = np.zeros(stats.shape[1])
        faults[s, 0] = 0
        faults[s, 1] = -1
        u_prev = u0
        cnt = 0
        spare = 0.0
        have_spare = False
        ran = N
        for kk in range(N):
            yd = 0.0
            for i in range(n):
                yd += C[s, i] * x[i]
            y = y0 + yd + dout[s, kk]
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
            if record and cnt == 0:
                j = kk // decim
                for i in range(n):
                    XR[s, j, i] = x[i]
                for i in range(nc):
                    ZR[s, j, i] = xs[i]
                for i in range(nq):
                    ZR[s, j, nc + i] = q[i]
            if kind == KIND_RFL:
                u, code = rfl_step(xs, ym, rk, T, c, g, h, substeps, rdeg, k, inv_b0, u0,
                                   u_min, u_max, y_min, y_max, work)
            elif kind == KIND_PID:
                u, code = pid_kind_step(xs, ym, rk, pidp[0], pidp[1], pidp[2], pidp[3], pidp[4],
                                        pidp[5], u0, y0, dt, u_min, u_max, y_min, y_max,
                                        int(pidp[6]), pidp[7])
            else:
                u, code = lmi_step(xs, q, ym, rk, F, Gu, Gy, K, Kq, u0, y0, dt, u_min, u_max,
                                   y_min, y_max, aw, work)
            if code != 0:
                faults[s, 0] = code
                faults[s, 1] = kk
                ran = kk
                first = (kk + decim - 1) // decim
                if cnt == 0:  # this sample is stored: keep what was seen, no command
                    j = kk // decim
                    Y[s, j] = y
                    YM[s, j] = ym
                    U[s, j] = math.nan
                    E[s, j] = y - rk
                    first = j + 1
                for j in range(first, Nd):
                    Y[s, j] = math.nan
                    YM[s, j] = math.nan
                    U[s, j] = math.nan
                    E[s, j] = math.nan
                    if record:
                        for i in range(n):
                            XR[s, j, i] = math.nan
                        for i in range(nc + nq):
                            ZR[s, j, i] = math.nan
                break
            e = y - rk
            _accumulate(st, e, u, u_prev, u0, kk, dt, u_min, u_max)
            if cnt == 0:
                j = kk // decim
                Y[s, j] = y
                YM[s, j] = ym
                U[s, j] = u
                E[s, j] = e
            ud = u - u0 + din[s, kk]
            for i in range(n):
                acc = B[s, i] * ud
                for jj in range(n):
                    acc += A[s, i, jj] * x[jj]
                xn[i] = acc
            for i in range(n):
                x[i] = xn[i]
            u_prev = u
            cnt += 1
            if cnt == decim:
                cnt = 0
        st[6] = st[6] / ran if ran > 0 else 0.0
        for i in range(st.shape[0]):
            stats[s, i] = st[i]


@numba.njit(cache=True, inline="always")
def _plant_step(Ad, Bd, x, xn, u, n):
    for i in range(n):
        acc = Bd[i] * u
        for j in range(n):
            acc += Ad[i, j] * x[j]
        xn[i] = acc
    for i in range(n):
        x[i] = xn[i]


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


#: Kernels whose compiled code embeds the runtime's functions.
_RUNTIME_USERS = (batch, sosm_lti_loop)


def _refresh_cache() -> None:
    """Drop numba's cached kernels when ``designer/runtime.py`` changed since they were cached
    (numba would otherwise load kernels compiled with the old runtime arithmetic)."""
    digest = hashlib.sha256(Path(_rt.__file__).read_bytes()).hexdigest()
    try:
        stamp = Path(batch._cache._cache_path) / "kernels.runtime.sha256"
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return
        for disp in _RUNTIME_USERS:
            disp._cache.flush()
        stamp.write_text(digest + "\n")
    except (AttributeError, OSError):  # no usable cache: compile in this process, never load
        from numba.core.caching import NullCache

        for disp in _RUNTIME_USERS:
            disp._cache = NullCache()


_refresh_cache()
