"""Benchmark plants: the DC motors of chapters 3–4, the rigid arm with LuGre friction and
LTI plants from identified models, each with a sampled-time ``advance`` for the simulator.

Plant interface (used by :func:`designer.simulation.closed_loop.simulate`)::

    plant.reset()                 # initial state
    plant.output(u_prev, t)       # measured vector at t_k (before u[k] is applied)
    plant.advance(u, dt, t)       # integrate over [t, t + dt] with u held (ZOH)
    plant.x                       # current state
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numba
import numpy as np
from scipy.linalg import expm

from designer.runtime import expm as stack_expm
from identification.errors import ConfigError

__all__ = [
    "DCMotorParams",
    "DC_MOTOR_TABLE_3_1",
    "MS150_TABLE_3_2",
    "dc_motor",
    "zoh",
    "zoh_batch",
    "sampled_batch",
    "stack_sampled",
    "LTIPlant",
    "LuGreArmParams",
    "LUGRE_ARM_TABLE_4_1",
    "LuGreArm",
    "lugre_rhs",
]


def zoh(A, B, dt):
    """Exact ZOH discretization ``(Ad, Bd)`` of ``x' = A x + B u`` (scipy ``expm``)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    m = B.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A * dt
    big[:n, n:] = B * dt
    E = expm(big)
    return E[:n, :n], E[:n, n:]


def zoh_batch(A, B, dt):
    """ZOH of a stack of systems: A (S, n, n), B (S, n, m) -> Ad (S, n, n), Bd (S, n, m)
    (one vectorized :func:`designer.runtime.expm` call on the stack)."""
    A = np.asarray(A, dtype=float)
    S, n = A.shape[0], A.shape[1]
    B = np.asarray(B, dtype=float).reshape(S, n, -1)
    m = B.shape[2]
    big = np.zeros((S, n + m, n + m))
    big[:, :n, :n] = A * dt
    big[:, :n, n:] = B * dt
    E = stack_expm(big)
    return E[:, :n, :n].copy(), E[:, :n, n:].copy()


def sampled_batch(A, B, C, D, dt):
    """Continuous SISO plants as strictly proper discrete triples at ``dt`` (runtime timing).

    The controller reads ``y[k]`` before ``u[k]`` acts, so a feedthrough ``D`` reaches the
    sample through ``u[k-1]``: when any ``D != 0`` every plant gets the memory state
    ``u[k-1]`` (the triple of :meth:`identification.sampled.SampledModel.augmented` for zero
    dead time, computed here with one stacked exponential)::

        A_d = [[e^{A dt}, 0], [0, 0]],  B_d = [[∫ e^{A s} ds B], [1]],  C_d = [C, D]

    Parameters
    ----------
    A (S, n, n), B (S, n, 1), C (S, 1, n), D (S, 1, 1) : ndarray
    dt : float

    Returns
    -------
    Ad (S, N, N), Bd (S, N), Cd (S, N) : ndarray
        N = n, or n + 1 with input memory.
    """
    A = np.asarray(A, dtype=float)
    S, n = A.shape[0], A.shape[1]
    Phi, Gam = zoh_batch(A, np.asarray(B, dtype=float).reshape(S, n, 1), dt)
    C = np.asarray(C, dtype=float).reshape(S, n)
    D = np.asarray(D, dtype=float).reshape(S)
    if not np.any(D != 0.0):
        return (np.ascontiguousarray(Phi), np.ascontiguousarray(Gam[:, :, 0]),
                np.ascontiguousarray(C))
    Ad = np.zeros((S, n + 1, n + 1))
    Ad[:, :n, :n] = Phi
    Bd = np.zeros((S, n + 1))
    Bd[:, :n] = Gam[:, :, 0]
    Bd[:, n] = 1.0
    Cd = np.concatenate([C, D[:, None]], axis=1)
    return Ad, Bd, np.ascontiguousarray(Cd)


def stack_sampled(models):
    """Augmented triples of :class:`identification.sampled.SampledModel` s, memory padded to
    the longest: ``A (S, N, N), B (S, N), C (S, N)``.

    Raises
    ------
    DimensionError
        When the models do not share dt or the delay-free order n.
    """
    from identification.errors import DimensionError

    models = list(models)
    if not models:
        raise DimensionError("plants: expected at least one SampledModel")
    dts = {float(m.dt) for m in models}
    ns = {m.n for m in models}
    if len(dts) != 1 or len(ns) != 1:
        raise DimensionError(f"plants: SampledModels must share dt and order n for a batch, got "
                             f"dt {sorted(dts)}, n {sorted(ns)}")
    mem = max(m.memory for m in models)
    trip = [m.padded(mem).augmented() for m in models]
    A = np.stack([t[0] for t in trip])
    B = np.stack([t[1][:, 0] for t in trip])
    C = np.stack([t[2][0] for t in trip])
    return A, B, C


@dataclass(frozen=True)
class DCMotorParams:
    """Armature-controlled DC motor (thesis eq. 3.4.1), SI units.

    ``L0 i' = u − R i − Ke ω``, ``J ω' = Kt i − B ω``.
    """

    J: float
    R: float
    L0: float
    Ke: float
    Kt: float
    B: float

    @property
    def b(self) -> float:
        """Input gain of ``ω'' = … + b u``: ``Kt / (J L0)``."""
        return self.Kt / (self.J * self.L0)


#: Table 3.1 (Utkin et al. 1999 benchmark motor).
DC_MOTOR_TABLE_3_1 = DCMotorParams(J=0.001, R=0.5, L0=1.0e-3, Ke=0.001, Kt=0.008, B=0.01)
#: Table 3.2 (MS-150). The table gives no viscous friction; B = 0 is assumed here.
MS150_TABLE_3_2 = DCMotorParams(J=4.42e-4, R=3.2, L0=8.6e-3, Ke=60e-3, Kt=17e-3, B=0.0)


def dc_motor(params: DCMotorParams = DC_MOTOR_TABLE_3_1) -> control.StateSpace:
    """State space of eq. 3.4.1: state ``[i, ω]``, input u (V), outputs ``[ω, ω']`` (rad/s,
    rad/s²)."""
    p = params
    A = np.array([[-p.R / p.L0, -p.Ke / p.L0], [p.Kt / p.J, -p.B / p.J]])
    B = np.array([[1.0 / p.L0], [0.0]])
    C = np.array([[0.0, 1.0], [p.Kt / p.J, -p.B / p.J]])
    D = np.zeros((2, 1))
    return control.ss(A, B, C, D)


class LTIPlant:
    """Continuous LTI plant, advanced exactly (ZOH) at the controller period.

    Parameters
    ----------
    sys : control.StateSpace
        Nominal plant (p outputs, 1 input).
    x0 : array_like, optional
    schedule : sequence of (t_start, control.StateSpace), optional
        Parameter changes during the run: from ``t_start`` on the given system (same
        state) is used. The nominal system applies before the first entry.
    """

    def __init__(self, sys, *, x0=None, schedule=()):
        self.segments = [(-math.inf, sys)] + sorted(schedule, key=lambda s: s[0])
        n = np.asarray(sys.A).shape[0]
        for _, s in self.segments:
            if np.asarray(s.A).shape != (n, n):
                raise ConfigError("LTIPlant schedule: every system must have the same order")
        self.x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
        self._cache = {}
        self.reset()

    def reset(self):
        self.x = self.x0.copy()

    def _sys(self, t):
        cur = self.segments[0][1]
        for t0, s in self.segments:
            if t >= t0 - 1e-12:
                cur = s
        return cur

    def output(self, u_prev, t):
        s = self._sys(t)
        return (np.asarray(s.C) @ self.x + np.asarray(s.D).reshape(-1) * u_prev).reshape(-1)

    def advance(self, u, dt, t):
        s = self._sys(t)
        key = (id(s), dt)
        if key not in self._cache:
            self._cache[key] = zoh(s.A, s.B, dt)
        Ad, Bd = self._cache[key]
        self.x = Ad @ self.x + Bd[:, 0] * u


@dataclass(frozen=True)
class LuGreArmParams:
    """DC motor with rigid arm and LuGre friction (thesis eqs. 4.4.6–4.4.8, Table 4.1).

    ``J θ'' = kc u − F``, ``F = z + σ1 ε0 z' + σ2 θ'``, ``ε0 z' = θ' − |θ'| z / s(θ')``.
    The thesis prints ``σ2 θ``; σ2 is called the viscous friction, so ``σ2 θ'`` is used.
    Coulomb/static levels are ``F_c± = 0.023/0.021 kc``, ``F_s± = 0.058/0.052 kc``.
    """

    J: float = 0.095
    kc: float = 2.5
    sigma1: float = 1.5
    sigma2: float = 0.004
    eps0: float = 0.01
    Fc_pos: float = 0.023 * 2.5
    Fc_neg: float = 0.021 * 2.5
    Fs_pos: float = 0.058 * 2.5
    Fs_neg: float = 0.052 * 2.5
    vs: float = 0.01

    def array(self) -> np.ndarray:
        return np.array([self.J, self.kc, self.sigma1, self.sigma2, self.eps0, self.Fc_pos,
                         self.Fc_neg, self.Fs_pos, self.Fs_neg, self.vs])


LUGRE_ARM_TABLE_4_1 = LuGreArmParams()


@numba.njit(cache=True)
def lugre_rhs(x, u, p, scale):
    """Right-hand side of the LuGre arm; ``scale`` multiplies the friction force."""
    J, kc, s1, s2, eps0, fcp, fcn, fsp, fsn, vs = (p[0], p[1], p[2], p[3], p[4], p[5], p[6],
                                                   p[7], p[8], p[9])
    v = x[1]
    z = x[2]
    ex = math.exp(-(v / vs) ** 2)
    if v > 0:
        sv = fcp + (fsp - fcp) * ex
    elif v < 0:
        sv = fcn + (fsn - fcn) * ex
    else:
        sv = 0.5 * (fcp + (fsp - fcp) + fcn + (fsn - fcn))
    zdot_eps = v - abs(v) * z / sv  # = eps0 z'
    F = scale * (z + s1 * zdot_eps + s2 * v)
    out = np.empty(3)
    out[0] = v
    out[1] = (kc * u - F) / J
    out[2] = zdot_eps / eps0
    return out


@numba.njit(cache=True)
def _lugre_rk4(x, u, h, nsub, p, scale):
    for _ in range(nsub):
        k1 = lugre_rhs(x, u, p, scale)
        k2 = lugre_rhs(x + 0.5 * h * k1, u, p, scale)
        k3 = lugre_rhs(x + 0.5 * h * k2, u, p, scale)
        k4 = lugre_rhs(x + h * k3, u, p, scale)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class LuGreArm:
    """Rigid arm with LuGre friction, fixed-step RK4 with sub-steps (stiff bristle state).

    The bristle dynamics have the rate ``|θ'| / (ε0 s(θ'))`` (about 1.7e3 1/s at 1 rad/s),
    so the RK4 sub-step is bounded by ``h_max`` (default 2.5e-4 s: ``h·rate ≈ 0.4``, well
    inside RK4's stability interval 2.78 for |θ'| ≤ 1 rad/s; pick smaller for faster arms).

    Parameters
    ----------
    params : LuGreArmParams
    x0 : array_like (3,), optional
        ``[θ, θ', z]``.
    h_max : float
        Largest RK4 sub-step, s.
    friction_schedule : sequence of (t_start, t_end, scale), optional
        Friction force multiplied by ``scale`` on ``[t_start, t_end)`` (e.g. +300 % → 4).
    """

    def __init__(self, params: LuGreArmParams = LUGRE_ARM_TABLE_4_1, *, x0=None,
                 h_max: float = 2.5e-4, friction_schedule=()):
        self.params = params
        self._p = params.array()
        self.x0 = np.zeros(3) if x0 is None else np.asarray(x0, dtype=float).copy()
        self.h_max = float(h_max)
        self.friction_schedule = tuple(friction_schedule)
        self.reset()

    def with_params(self, **kw) -> LuGreArm:
        return LuGreArm(replace(self.params, **kw), x0=self.x0, h_max=self.h_max,
                        friction_schedule=self.friction_schedule)

    def reset(self):
        self.x = self.x0.copy()

    def scale(self, t) -> float:
        for t0, t1, s in self.friction_schedule:
            if t0 <= t < t1:
                return float(s)
        return 1.0

    def output(self, u_prev, t):
        return np.array([self.x[0], self.x[1]])

    def friction(self, t=0.0) -> float:
        """Current friction force F (N m)."""
        d = lugre_rhs(self.x, 0.0, self._p, self.scale(t))
        return -d[1] * self.params.J

    def advance(self, u, dt, t):
        nsub = max(1, int(math.ceil(dt / self.h_max - 1e-9)))
        self.x = _lugre_rk4(self.x, float(u), dt / nsub, nsub, self._p, self.scale(t))
