"""The deployable controller: pure numpy, loads ``gains.json`` (schema version 2) and runs one
step per sample, in the sensor's and the actuator's own units.

Importing this module imports numpy and the standard library only (never cvxpy, numba, scipy
or python-control; the project's error classes are used when the toolchain is installed and
replaced by local equivalents when this file is deployed alone), so it runs on a target that
has numpy alone. The arithmetic of one controller step lives in plain functions over float64
arrays (:func:`input_fault`, :func:`hosm_advance`, :func:`lmi_step`, :func:`rfl_step`);
``designer.simulation.kernels`` compiles *these same functions* with ``numba.njit``, so what
is validated in simulation is what runs here.

Contract of one sample ``k`` (both kinds)
-----------------------------------------
The controller reads the measured output ``y[k]`` (sensor units) and the set point ``r[k]``
(sensor units, default the operating point ``y0``), returns the actuator command ``u[k]``
(actuator units) and only then updates its state, so the law uses the state *before* this
sample's update (the controller is strictly proper). Deviation variables are
``du = u − u0``, ``dy = y − y0``; ``e = y − r``.

LMI kind (generic linear output feedback, any design domain)::

    u_unsat = u0 + K @ xi + Kq * q                 (Kq, q only with an integrator)
    u       = clip(u_unsat, u_min, u_max)
    xi      = F @ xi + Gu * (u − u0) + Gy * (y − y0)
    q       = q + dt * (y − r)    unless the anti-windup freezes it:
              (u_unsat > u_max and Kq*(y−r) > 0) or (u_unsat < u_min and Kq*(y−r) < 0)

RFL kind (robust feedback linearization with the HOSM observer on ``e``)::

    u = clip(u0 + (−f̂ − k·ξ̂) / b0, u_min, u_max),   then the observer advances with e and du

PID kind (parallel PID with derivative filter and set-point weights, :mod:`designer.control.pid`;
state ``[I, D, e_d_prev, primed]``)::

    e_d     = c (r − y0) − (y − y0)          (e_d_prev := e_d at the first sample: no kick)
    D       = tf/(tf+dt) D + kd/(tf+dt) (e_d − e_d_prev)
    u_unsat = u0 + kp (b (r − y0) − (y − y0)) + I + D,     u = clip(u_unsat, u_min, u_max)
    I       = I + ki dt (r − y)   unless frozen (conditional: u_unsat beyond a limit and the
              increment pushes further out), or + dt/tt (u − u_unsat) (back-calculation)

The PID has a direct feedthrough (the proportional term acts on this sample's reading).

Protection of the actuator
--------------------------
Every command returned is finite and inside ``[u_min, u_max]``. A reading that is not a finite
real number or lies outside ``sensor.{y_min, y_max}``, a set point that is not finite or lies
outside that range, or an update that would make the internal state (or the unsaturated
command) non-finite raises :class:`ControllerFault`; the state is left as it was before the
sample, and the controller stays faulted (every later :meth:`Controller.step` raises) until
:meth:`Controller.reset`.

Loading refuses (:class:`ConfigError`, one line naming the field) non-finite numbers, numbers
with ``|x| > MAX_ABS`` (1e12), mistyped fields (a bool is not a number, a string is not a
number or a bool, a number is not an integer unless it is one), wrong shapes, infinite or
inverted limits, an operating point outside the limits, and an LMI controller whose ``F`` is
not stable (spectral radius >= 1). :meth:`Controller.from_json` / :meth:`Controller.from_dict`
also refuse, unless ``allow_unverified=True`` (then they warn), a document whose
``schema_version`` is not 2, whose ``checksum`` does not match :func:`gains_checksum`, whose
``lmi.status`` is not ``"certified"`` (LMI kind) or whose ``verdict.<kind>.pass`` is not true.
:meth:`Controller.from_design` builds a controller from a design document that has not been
sealed yet (no checksum, verdict or status needed; every field check still applies): the
design toolchain's path for simulating a candidate before its verdict exists.

``gains.json`` (the keys this module reads)
-------------------------------------------
``schema_version`` (2), ``checksum.{algorithm ("sha256"), value}``, ``verdict.<kind>.pass``
    Trust checks (above).
``dt``
    Controller sample time, s.
``actuator.u_min`` < ``actuator.u_max``
    Actuator limits, actuator units (possibly asymmetric, e.g. 0 and 100 %).
``sensor.y_min`` < ``sensor.y_max``
    Plausible reading range, sensor units; a reading outside is a fault.
``operating_point.u0``, ``operating_point.y0``
    Operating point (inside the limits and the sensor range).
``lmi.status``
    ``"certified" | "uncertified" | "infeasible" | "solver_error"`` (one status; a v1
    ``lmi.certified`` boolean beside it is refused).
``lmi.controller.{F (N, N), Gu (N, 1), Gy (N, 1), K (1, N), integrator {Kq} | null, anti_windup}``
    The LMI law above; ``anti_windup`` is ``"conditional"`` (default of the designs) or
    ``"none"`` (integrator never frozen; for analysis). Built by
    :mod:`designer.control.deploy`.
``rfl.relative_degree`` (r), ``rfl.b0``, ``rfl.k`` ([k1 … kr])
    Law ``u = clip(u0 + (−f̂ − k1 ξ̂1 − … − kr ξ̂r)/b0)`` with ``f̂ = ξ̂_{r+1}``.
``rfl.observer.order`` (m ≥ r), ``rfl.observer.lambda``, ``rfl.observer.L``
    HOSM state-disturbance observer (thesis eq. 4.3.1 / 5.7.2) on e with m + 1 states,
    written in the **non-recursive** form (σ = ξ̂1 − e)::

        ξ̂_i' = −λ_i L^{i/(m+1)} |σ|^{(m+1−i)/(m+1)} sign(σ) + ξ̂_{i+1} (+ b0 du if i = r)
        ξ̂_{m+1}' = −λ_{m+1} L sign(σ)

    ``lambda`` lists λ_1 … λ_{m+1} (outermost first, e.g. m = 3: ``[3, 4.16, 3.06, 1.1]``).
    With ``rfl.observer.lambda_form = "recursive"`` the list is instead the thesis's
    recursive gains in the thesis's order λ_1 (sign term) … λ_{m+1} (outermost), e.g. eq.
    5.7.2 ``[10, 20, 40, 10]``; it is converted by :func:`recursive_to_nonrecursive`.
``pid.{kp, ki, kd, tf, b, c}``, ``pid.anti_windup``, ``pid.tracking_time_s``
    The PID law above (``tf >= 0`` s; ``anti_windup`` ``"conditional"`` (default of the
    designs), ``"back_calculation"`` (then ``tracking_time_s > 0``) or ``"none"``).
``rfl.observer.discretization``, ``rfl.observer.substeps``
    ``"taylor"`` (default; homogeneous discrete differentiator: the integrator chain and the
    held input ``b0 du`` are propagated exactly, the output injection is added with one
    Euler term, Livne & Levant 2014) or ``"euler"`` (explicit Euler), each over
    ``substeps`` equal sub-intervals of ``dt`` with the measurement held.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import warnings
from pathlib import Path

import numpy as np

try:  # the project's error family when the toolchain is installed
    from identification.errors import ConfigError, DesignerError, DesignerWarning
except ImportError:  # deployed alone on a target: local equivalents with the same bases
    class DesignerError(Exception):
        """Base class of every error the toolchain raises on purpose."""

    class ConfigError(ValueError, DesignerError):
        """A configuration or gains file has a missing, malformed or out-of-range field."""

    class DesignerWarning(UserWarning):
        """A result was produced but an assumption behind it is doubtful."""

__all__ = [
    "Controller",
    "ControllerFault",
    "UnverifiedGainsWarning",
    "gains_checksum",
    "SCHEMA_VERSION",
    "MAX_ABS",
    "DISCRETIZATIONS",
    "DEFAULT_DISCRETIZATION",
    "DEFAULT_U_MIN",
    "DEFAULT_U_MAX",
    "FAULT_MESSAGES",
    "recursive_to_nonrecursive",
    "hosm_matrices",
    "hosm_injection_gains",
    "hosm_advance",
    "input_fault",
    "rfl_step",
    "lmi_step",
    "pid_kind_step",
    "PID_ANTI_WINDUP",
    "lmi_observer_zoh",
    "expm",
]

#: ``gains.json`` schema version this runtime executes.
SCHEMA_VERSION = 2
#: Largest magnitude accepted for any number of a gains document (larger is refused as absurd).
MAX_ABS = 1e12
#: Largest LMI controller state dimension N and HOSM observer order m accepted.
MAX_STATES = 256
MAX_OBSERVER_ORDER = 10
#: Largest number of HOSM sub-steps per sample (bounded work per step on the target).
MAX_SUBSTEPS = 1000
#: Largest gains file read (bytes).
MAX_FILE_BYTES = 64 * 2**20
#: Observer discretization schemes understood by :func:`hosm_matrices`.
DISCRETIZATIONS = ("taylor", "euler")
#: Default scheme, chosen by ``benchmarks/bench_observers.py`` (dt 1–20 ms, noise 0–1e-2):
#: at the same cost per step, for r >= 2 ``"taylor"`` estimates ξ̂_r (used by the law)
#: 2–6000x more accurately than explicit Euler without noise (median 8x for m = r = 2, 260x
#: for m = 3, r = 2: Euler lags by ~dt) and equally with noise; for r = 1 it estimates f̂
#: 1.55x better (median; ξ̂_1 is the output itself, both errors < 1e-5 of it), for r = m f̂
#: is within 3 %. Sub-steps with the measurement held make the estimates 1.7–2.8x worse
#: (they lag), hence the default of 1.
DEFAULT_DISCRETIZATION = "taylor"
#: Actuator limits of the design helpers (``designer.control.laws``) and of
#: :meth:`Controller.from_design` when a design document has none; a deployed document must
#: state its limits.
DEFAULT_U_MIN = -10.0
DEFAULT_U_MAX = 10.0
ANTI_WINDUP = ("conditional", "none")
#: Anti-windup methods of the PID kind, in the order of their codes in :func:`pid_kind_step`
#: (the codes of ``designer.control.pid.ANTI_WINDUP``).
PID_ANTI_WINDUP = ("none", "conditional", "back_calculation")
#: Controller kinds :class:`Controller` builds.
KINDS = ("lmi", "rfl", "pid")
LMI_STATUSES = ("certified", "uncertified", "infeasible", "solver_error")

#: Fault codes returned by the step functions (0 = no fault).
FAULT_READING_NONFINITE = 1
FAULT_READING_RANGE = 2
FAULT_SETPOINT_NONFINITE = 3
FAULT_SETPOINT_RANGE = 4
FAULT_STATE = 5
FAULT_MESSAGES = {
    FAULT_READING_NONFINITE: "the measured output is not a finite real number",
    FAULT_READING_RANGE: "the measured output is outside the plausible sensor range",
    FAULT_SETPOINT_NONFINITE: "the set point is not a finite real number",
    FAULT_SETPOINT_RANGE: "the set point is outside the sensor range",
    FAULT_STATE: "the controller state (or its unsaturated command) stopped being finite",
}


class ControllerFault(RuntimeError, DesignerError):
    """The controller refused a sample; no command was produced for it.

    The controller stays faulted (every later ``step`` raises) until ``reset()``.

    Attributes
    ----------
    code : int
        One of the ``FAULT_*`` codes (:data:`FAULT_MESSAGES`).
    sample : int
        Index of the refused sample since the last reset.
    """

    def __init__(self, message: str, *, code: int, sample: int):
        super().__init__(message)
        self.code = int(code)
        self.sample = int(sample)


class UnverifiedGainsWarning(DesignerWarning):
    """A gains document was loaded with ``allow_unverified=True`` despite failed trust checks."""


# --------------------------------------------------------------------------- pure helpers
def recursive_to_nonrecursive(lambdas_recursive) -> np.ndarray:
    """Convert recursive (thesis-printed) differentiator gains to the non-recursive form.

    Substituting each recursive correction into the next (Levant 2003, 2005) gives the
    non-recursive gains ``κ_1 = λ_{m+1}``, ``κ_j = λ_{m+2−j} κ_{j−1}^{(m+1−j)/(m+2−j)}``.

    Parameters
    ----------
    lambdas_recursive : sequence of float, length m + 1
        Thesis order: λ_1 multiplies the sign term, λ_{m+1} the ``|σ|^{m/(m+1)}`` term
        (eq. 4.3.1 / 5.7.2).

    Returns
    -------
    ndarray, shape (m + 1,)
        Non-recursive gains, outermost first (``[κ_1, …, κ_{m+1}]``).

    Examples
    --------
    Levant's standard recursive sequence 1.1, 1.5, 2, 3 gives 3, 4.16, 3.06, 1.1.
    """
    lam = np.asarray(lambdas_recursive, dtype=float)[::-1]  # outermost first
    kappa = np.empty_like(lam)
    n1 = lam.size  # m + 1
    for j in range(n1):
        if j == 0:
            kappa[j] = lam[0]
        else:
            kappa[j] = lam[j] * kappa[j - 1] ** ((n1 - j - 1) / (n1 - j))
    return kappa


def hosm_matrices(order: int, relative_degree: int, b0: float, dt: float, substeps: int,
                  discretization: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-substep transition matrix and input vector of the HOSM observer's linear part.

    One substep of length ``h = dt / substeps`` is ``z ← T z + h w(σ) + c u``, where
    ``w`` is the output injection. For ``"euler"``: ``T = I + h N``, ``c = h b0 e_r``; for
    ``"taylor"``: ``T = exp(h N)`` and ``c = b0 ∫_0^h exp(N τ) dτ e_r`` (exact for the
    chain with u held), ``N`` being the (m+1) × (m+1) upper shift matrix.

    Returns
    -------
    T : ndarray, shape (m + 1, m + 1)
        Upper triangular.
    c : ndarray, shape (m + 1,)
    """
    n1 = order + 1
    h = dt / substeps
    T = np.zeros((n1, n1))
    c = np.zeros(n1)
    ridx = relative_degree - 1
    if discretization == "euler":
        for i in range(n1):
            T[i, i] = 1.0
            if i + 1 < n1:
                T[i, i + 1] = h
        c[ridx] = h * b0
    elif discretization == "taylor":
        for i in range(n1):
            for j in range(i, n1):
                T[i, j] = h ** (j - i) / math.factorial(j - i)
        for i in range(ridx + 1):
            c[i] = b0 * h ** (ridx - i + 1) / math.factorial(ridx - i + 1)
    else:
        raise ConfigError(
            f"rfl.observer.discretization: expected one of {DISCRETIZATIONS}, "
            f"got {discretization!r}"
        )
    return T, c


def hosm_injection_gains(lambdas, L: float) -> np.ndarray:
    """Output-injection gains ``g_i = λ_i L^{i/(m+1)}``, shape (m + 1,)."""
    lam = np.asarray(lambdas, dtype=float)
    n1 = lam.size
    return np.array([lam[i] * L ** ((i + 1) / n1) for i in range(n1)])


def hosm_advance(z, e, u, T, c, g, h, substeps):
    """Advance the HOSM observer state in place over one controller period.

    Parameters
    ----------
    z : ndarray, shape (m + 1,)
        ``[ξ̂_1 … ξ̂_r, ξ̂_{r+1} (= f̂), …]``, updated in place.
    e : float
        Measured regulated output held over the period.
    u : float
        Applied (saturated) input held over the period, as a deviation from the operating
        point (``u − u0``), actuator units.
    T, c : ndarray
        From :func:`hosm_matrices` (upper-triangular T, so the update runs in place).
    g : ndarray, shape (m + 1,)
        From :func:`hosm_injection_gains`.
    h : float
        Substep length ``dt / substeps``, s.
    substeps : int
    """
    n1 = z.shape[0]
    for _ in range(substeps):
        s = z[0] - e
        a = abs(s)
        if a > 0.0:
            # q = |σ|^{1/n1}; |σ|^{(n1-1-i)/n1} = q^{n1-1-i}: one root per substep
            if n1 == 2:
                q = math.sqrt(a)
            elif n1 == 4:
                q = math.sqrt(math.sqrt(a))
            else:
                q = a ** (1.0 / n1)
            hs = h if s > 0.0 else -h
            iq = 1.0 / q
        else:
            q = 0.0
            hs = 0.0
            iq = 0.0
        p = 1.0
        for _k in range(n1 - 1):
            p *= q
        for i in range(n1):
            acc = c[i] * u - hs * g[i] * p
            for j in range(i, n1):
                acc += T[i, j] * z[j]
            z[i] = acc
            p *= iq


def expm(M) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a degree-20 Taylor series (numpy).

    ``M`` is one matrix (k, k) or a stack (S, k, k) (vectorized with ``matmul``; the stack
    shares one scaling). Accurate to ~1e-14 relative for the small, moderately scaled
    matrices met here (checked against ``scipy.linalg.expm`` in the tests).
    """
    M = np.asarray(M, dtype=float)
    nrm = float(np.max(np.sum(np.abs(M), axis=-2))) if M.size else 0.0  # 1-norm (max over stack)
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0 else 0
    A = M / 2.0**s
    E = np.broadcast_to(np.eye(M.shape[-1]), M.shape).copy()
    term = E.copy()
    for kk in range(1, 21):
        term = term @ A / kk
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def lmi_observer_zoh(A, B, C, D, L, dt, *, input_memory: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization of ``xhat' = A xhat + B u + L (e − C xhat − D u)`` at ``dt``.

    With ``input_memory=True`` the observer is written for a loop that samples ``e[k]``
    *before* ``u[k]`` is applied, so the measurement carries the feedthrough of the held
    previous input, ``e[k] = C x[k] + D u[k−1]``: the state is augmented with ``u[k−1]`` and
    the continuous observer is fed ``e[k] − D u[k−1] + D u[k]``, which makes its innovation
    exactly ``e[k] − C xhat[k] − D u[k−1]``. The augmented matrices are::

        Phi_m   = [[Phi, −Γe D], [0, 0]]      Gamma_m = [[Γu + Γe D, Γe], [1, 0]]

    and the law uses ``K_m = [K, 0]``.

    Returns
    -------
    Phi : ndarray, shape (n, n) (or (n + 1, n + 1) with input memory)
    Gamma : ndarray, shape (n, 2) (or (n + 1, 2))
        Columns for ``[u, e]``.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, 1)
    C = np.asarray(C, dtype=float).reshape(1, n)
    D = float(np.asarray(D, dtype=float).reshape(-1)[0])
    L = np.asarray(L, dtype=float).reshape(n, 1)
    Ao = A - L @ C
    Bo = np.hstack([B - L * D, L])
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = Ao * dt
    big[:n, n:] = Bo * dt
    E = expm(big)
    Phi, Gamma = E[:n, :n].copy(), E[:n, n:].copy()
    if not input_memory:
        return Phi, Gamma
    Gu, Ge = Gamma[:, :1], Gamma[:, 1:]
    Phi_m = np.zeros((n + 1, n + 1))
    Phi_m[:n, :n] = Phi
    Phi_m[:n, n:] = -Ge * D
    Gamma_m = np.zeros((n + 1, 2))
    Gamma_m[:n, :1] = Gu + Ge * D
    Gamma_m[:n, 1:] = Ge
    Gamma_m[n, 0] = 1.0
    return Phi_m, Gamma_m


# --------------------------------------------------------------------------- step arithmetic
def input_fault(y, r, y_min, y_max):
    """Fault code of a sample's inputs (0 when the reading and the set point are acceptable).

    Parameters
    ----------
    y, r : float
        Measured output and set point, sensor units.
    y_min, y_max : float
        Plausible reading range, sensor units.

    Returns
    -------
    int
        0, or one of ``FAULT_READING_NONFINITE``, ``FAULT_READING_RANGE``,
        ``FAULT_SETPOINT_NONFINITE``, ``FAULT_SETPOINT_RANGE``.
    """
    if not math.isfinite(y):
        return FAULT_READING_NONFINITE
    if y < y_min or y > y_max:
        return FAULT_READING_RANGE
    if not math.isfinite(r):
        return FAULT_SETPOINT_NONFINITE
    if r < y_min or r > y_max:
        return FAULT_SETPOINT_RANGE
    return 0


def lmi_step(xi, q, y, r, F, Gu, Gy, K, Kq, u0, y0, dt, u_min, u_max, y_min, y_max, aw, work):
    """One LMI-kind sample (module docstring): command from the state, then the update.

    Parameters
    ----------
    xi : ndarray, shape (N,)
        Controller state (observer estimate and input memory), deviation units; updated in
        place unless a fault is returned.
    q : ndarray, shape (1,) or (0,)
        Integrator state (output units × s), or empty without an integrator.
    y, r : float
        Measured output and set point, sensor units.
    F : ndarray, shape (N, N)
    Gu, Gy, K : ndarray, shape (N,)
    Kq : float
        Integrator gain (ignored when ``q`` is empty).
    u0, y0 : float
        Operating point, actuator and sensor units.
    dt : float
        Sample time, s.
    u_min, u_max, y_min, y_max : float
        Actuator limits and plausible reading range.
    aw : int
        1: conditional-integration anti-windup; 0: the integrator is never frozen.
    work : ndarray, shape (N,)
        Scratch buffer.

    Returns
    -------
    u : float
        Command, inside ``[u_min, u_max]`` (``u0`` when a fault is returned).
    code : int
        0, or a ``FAULT_*`` code; on a fault the state is left unchanged.
    """
    code = input_fault(y, r, y_min, y_max)
    if code != 0:
        return u0, code
    n = xi.shape[0]
    nq = q.shape[0]
    v = u0
    for i in range(n):
        v += K[i] * xi[i]
    if nq > 0:
        v += Kq * q[0]
    if not math.isfinite(v):
        return u0, FAULT_STATE
    u = v
    if u > u_max:
        u = u_max
    elif u < u_min:
        u = u_min
    du = u - u0
    dy = y - y0
    for i in range(n):
        acc = Gu[i] * du + Gy[i] * dy
        for j in range(n):
            acc += F[i, j] * xi[j]
        if not math.isfinite(acc):
            return u0, FAULT_STATE
        work[i] = acc
    qn = 0.0
    if nq > 0:
        e = y - r
        inc = Kq * e
        qn = q[0]
        if aw == 0 or not ((v > u_max and inc > 0.0) or (v < u_min and inc < 0.0)):
            qn = q[0] + dt * e
        if not math.isfinite(qn):
            return u0, FAULT_STATE
        q[0] = qn
    for i in range(n):
        xi[i] = work[i]
    return u, 0


def rfl_step(z, y, r, T, c, g, h, substeps, rdeg, k, inv_b0, u0, u_min, u_max, y_min, y_max,
             work):
    """One RFL-kind sample: ``u = clip(u0 + (−f̂ − k·ξ̂)/b0)``, then the HOSM observer advances
    over the period with ``e = y − r`` and the applied ``du = u − u0``.

    Parameters
    ----------
    z : ndarray, shape (m + 1,)
        Observer state ``[ξ̂_1 … ξ̂_r, f̂, …]``; updated in place unless a fault is returned.
    T, c, g, h, substeps
        From :func:`hosm_matrices` / :func:`hosm_injection_gains` (:func:`hosm_advance`).
    rdeg : int
        Relative degree r.
    k : ndarray, shape (r,)
    inv_b0 : float
        ``1 / b0``.
    work : ndarray, shape (m + 1,)
        Scratch buffer.

    Returns
    -------
    u : float
    code : int
        As :func:`lmi_step`.
    """
    code = input_fault(y, r, y_min, y_max)
    if code != 0:
        return u0, code
    v = -z[rdeg]
    for i in range(rdeg):
        v -= k[i] * z[i]
    ua = u0 + inv_b0 * v
    if not math.isfinite(ua):
        return u0, FAULT_STATE
    u = ua
    if u > u_max:
        u = u_max
    elif u < u_min:
        u = u_min
    n1 = z.shape[0]
    for i in range(n1):
        work[i] = z[i]
    hosm_advance(work, y - r, u - u0, T, c, g, h, substeps)
    for i in range(n1):
        if not math.isfinite(work[i]):
            return u0, FAULT_STATE
    for i in range(n1):
        z[i] = work[i]
    return u, 0


def pid_kind_step(s, y, r, kp, ki, kd, tf, b, c, u0, y0, dt, u_min, u_max, y_min, y_max, aw, tt):
    """One PID-kind sample (module docstring): command from the state and this reading, then
    the state update. The arithmetic is that of ``designer.control.pid.pid_step`` (a test
    checks that both agree), with the runtime's fault checks.

    Parameters
    ----------
    s : ndarray, shape (4,)
        ``[I, D_prev, e_d_prev, primed]`` (actuator, actuator, sensor units; ``primed`` 0
        before the first sample); updated in place unless a fault is returned.
    y, r : float
        Measured output and set point, sensor units.
    kp, ki, kd, tf, b, c : float
        Gains (``designer.control.pid.PidGains`` units).
    u0, y0, dt, u_min, u_max, y_min, y_max : float
        As :func:`lmi_step`.
    aw : int
        0 none, 1 conditional integration, 2 back-calculation (:data:`PID_ANTI_WINDUP`).
    tt : float
        Back-calculation tracking time, s (used only with ``aw = 2``).

    Returns
    -------
    u : float
    code : int
        As :func:`lmi_step`.
    """
    code = input_fault(y, r, y_min, y_max)
    if code != 0:
        return u0, code
    e = r - y
    ed = c * (r - y0) - (y - y0)
    edp = s[2] if s[3] != 0.0 else ed
    a = tf / (tf + dt)
    d = a * s[1] + kd / (tf + dt) * (ed - edp)
    v = u0 + kp * (b * (r - y0) - (y - y0)) + s[0] + d
    if not math.isfinite(v):
        return u0, FAULT_STATE
    u = min(max(v, u_min), u_max)
    di = ki * dt * e
    if aw == 1:
        if (v > u_max and di > 0.0) or (v < u_min and di < 0.0):
            di = 0.0
    elif aw == 2:
        di += dt / tt * (u - v)
    i_new = s[0] + di
    if not (math.isfinite(i_new) and math.isfinite(d)):
        return u0, FAULT_STATE
    s[0] = i_new
    s[1] = d
    s[2] = ed
    s[3] = 1.0
    return u, 0


# --------------------------------------------------------------------------- checksum
def gains_checksum(doc: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of a gains document without its ``checksum`` key.

    Canonical JSON is ``json.dumps(doc, sort_keys=True, separators=(",", ":"),
    allow_nan=False)`` (ASCII); the writer (:func:`designer.control.deploy.seal_gains`) and
    the reader (:meth:`Controller.from_json`) both call this function.

    Parameters
    ----------
    doc : dict
        A plain-JSON document (dicts, lists, str, int, float, bool, None; non-finite numbers
        must already be encoded, e.g. as ``"inf"`` strings).

    Raises
    ------
    ConfigError
        When the document is not plain JSON (numpy arrays, NaN, …).
    """
    if not isinstance(doc, dict):
        raise ConfigError(f"gains document: expected a JSON object, got {type(doc).__name__}")
    body = {k: v for k, v in doc.items() if k != "checksum"}
    try:
        text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                          allow_nan=False)
    except (TypeError, ValueError, RecursionError) as exc:
        raise ConfigError(f"gains document: not plain JSON, no checksum can be computed ({exc})"
                          ) from None
    return hashlib.sha256(text.encode("ascii")).hexdigest()


# --------------------------------------------------------------------------- strict fields
_WHERE = "gains document"


def _show(v) -> str:
    text = repr(v)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(v).__name__})"


def _get(doc, path: str, *, required: bool = True, default=None):
    cur = doc
    parts = path.split(".")
    for i, key in enumerate(parts):
        if not isinstance(cur, dict):
            where = ".".join(parts[:i])
            raise ConfigError(f"{_WHERE}: field '{where}' expected an object, got {_show(cur)}")
        if key not in cur:
            if required:
                raise ConfigError(f"{_WHERE}: missing field '{path}'")
            return default
        cur = cur[key]
    return cur


def _is_number(v) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating))
            and not isinstance(v, (bool, np.bool_)))


def _number(v, path: str, *, positive: bool = False, nonzero: bool = False) -> float:
    if not _is_number(v):
        raise ConfigError(f"{_WHERE}: field '{path}' expected a number, got {_show(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise ConfigError(f"{_WHERE}: field '{path}' expected a finite number, got {_show(v)}")
    if abs(x) > MAX_ABS:
        raise ConfigError(f"{_WHERE}: field '{path}' expected |value| <= {MAX_ABS:g}, got {x:g}")
    if positive and not x > 0:
        raise ConfigError(f"{_WHERE}: field '{path}' expected a number > 0, got {x:g}")
    if nonzero and x == 0:
        raise ConfigError(f"{_WHERE}: field '{path}' expected a nonzero number, got 0")
    return x


def _integer(v, path: str, lo: int, hi: int) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise ConfigError(f"{_WHERE}: field '{path}' expected an integer, got {_show(v)}")
    if not lo <= int(v) <= hi:
        raise ConfigError(f"{_WHERE}: field '{path}' expected an integer in [{lo}, {hi}], "
                          f"got {int(v)}")
    return int(v)


def _choice(v, path: str, choices) -> str:
    if not isinstance(v, str) or v not in choices:
        raise ConfigError(f"{_WHERE}: field '{path}' expected one of "
                          f"{', '.join(repr(c) for c in choices)}, got {_show(v)}")
    return v


def _checked_array(a: np.ndarray, path: str) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{_WHERE}: field '{path}' has non-finite entries")
    big = float(np.max(np.abs(a))) if a.size else 0.0
    if big > MAX_ABS:
        raise ConfigError(f"{_WHERE}: field '{path}' expected entries with |value| <= "
                          f"{MAX_ABS:g}, got {big:g}")
    return np.ascontiguousarray(a, dtype=float)


def _from_ndarray(v: np.ndarray, path: str, ndim: int) -> np.ndarray:
    if v.dtype.kind not in "iuf":
        raise ConfigError(f"{_WHERE}: field '{path}' expected numbers, got an array of dtype "
                          f"{v.dtype}")
    if v.ndim != ndim:
        raise ConfigError(f"{_WHERE}: field '{path}' expected a {ndim}-D array, got shape "
                          f"{v.shape}")
    return v.astype(float)


def _vector(v, path: str, n: int | None = None, *, max_len: int = MAX_STATES) -> np.ndarray:
    """A flat list of numbers (exactly ``n`` when given)."""
    if isinstance(v, np.ndarray):
        a = _from_ndarray(v, path, 1)
    else:
        if not isinstance(v, (list, tuple)) or len(v) == 0:
            raise ConfigError(f"{_WHERE}: field '{path}' expected a non-empty list of numbers, "
                              f"got {_show(v)}")
        if len(v) > max_len:
            raise ConfigError(f"{_WHERE}: field '{path}' expected at most {max_len} numbers, "
                              f"got {len(v)}")
        for i, x in enumerate(v):
            if not _is_number(x):
                raise ConfigError(f"{_WHERE}: field '{path}[{i}]' expected a number, got {_show(x)}")
        try:
            a = np.array([float(x) for x in v])
        except OverflowError:
            raise ConfigError(f"{_WHERE}: field '{path}' has non-finite entries") from None
    if n is not None and a.size != n:
        raise ConfigError(f"{_WHERE}: field '{path}' expected {n} numbers, got {a.size}")
    return _checked_array(a, path)


def _matrix(v, path: str, rows: int | None, cols: int | None) -> np.ndarray:
    """A list of rows of numbers with the given shape (None: any size up to MAX_STATES)."""
    if isinstance(v, np.ndarray):
        a = _from_ndarray(v, path, 2)
    else:
        if not isinstance(v, (list, tuple)) or len(v) == 0:
            raise ConfigError(f"{_WHERE}: field '{path}' expected a matrix (a non-empty list of "
                              f"rows), got {_show(v)}")
        if len(v) > MAX_STATES:
            raise ConfigError(f"{_WHERE}: field '{path}' expected at most {MAX_STATES} rows, "
                              f"got {len(v)}")
        width = None
        for i, row in enumerate(v):
            if not isinstance(row, (list, tuple)):
                raise ConfigError(f"{_WHERE}: field '{path}[{i}]' expected a row (a list of "
                                  f"numbers), got {_show(row)}")
            if width is None:
                width = len(row)
            if len(row) != width or width == 0 or width > MAX_STATES:
                raise ConfigError(f"{_WHERE}: field '{path}' expected rows of equal length "
                                  f"(1..{MAX_STATES}), row {i} has {len(row)}")
            for j, x in enumerate(row):
                if not _is_number(x):
                    raise ConfigError(f"{_WHERE}: field '{path}[{i}][{j}]' expected a number, "
                                      f"got {_show(x)}")
        try:
            a = np.array([[float(x) for x in row] for row in v])
        except OverflowError:
            raise ConfigError(f"{_WHERE}: field '{path}' has non-finite entries") from None
    want = (a.shape[0] if rows is None else rows, a.shape[1] if cols is None else cols)
    if a.shape != want:
        raise ConfigError(f"{_WHERE}: field '{path}' expected shape {want}, got {a.shape}")
    return _checked_array(a, path)


def _common(doc: dict, *, design: bool) -> dict:
    """dt, limits and operating point (``design``: actuator / sensor / operating point may be
    absent)."""
    dt = _number(_get(doc, "dt"), "dt", positive=True)
    if design and "actuator" not in doc:
        u_min, u_max = DEFAULT_U_MIN, DEFAULT_U_MAX
    else:
        u_min = _number(_get(doc, "actuator.u_min"), "actuator.u_min")
        u_max = _number(_get(doc, "actuator.u_max"), "actuator.u_max")
    if not u_min < u_max:
        raise ConfigError(f"{_WHERE}: field 'actuator.u_min' ({u_min:g}) must be below "
                          f"'actuator.u_max' ({u_max:g})")
    if design and "sensor" not in doc:
        y_min, y_max = -MAX_ABS, MAX_ABS
    else:
        y_min = _number(_get(doc, "sensor.y_min"), "sensor.y_min")
        y_max = _number(_get(doc, "sensor.y_max"), "sensor.y_max")
        if not y_min < y_max:
            raise ConfigError(f"{_WHERE}: field 'sensor.y_min' ({y_min:g}) must be below "
                              f"'sensor.y_max' ({y_max:g})")
    if design and "operating_point" not in doc:
        u0, y0 = min(max(0.0, u_min), u_max), min(max(0.0, y_min), y_max)
    else:
        u0 = _number(_get(doc, "operating_point.u0"), "operating_point.u0")
        y0 = _number(_get(doc, "operating_point.y0"), "operating_point.y0")
        if not u_min <= u0 <= u_max:
            raise ConfigError(f"{_WHERE}: field 'operating_point.u0' ({u0:g}) expected inside the "
                              f"actuator limits [{u_min:g}, {u_max:g}]")
        if not y_min <= y0 <= y_max:
            raise ConfigError(f"{_WHERE}: field 'operating_point.y0' ({y0:g}) expected inside the "
                              f"sensor range [{y_min:g}, {y_max:g}]")
    return {"dt": dt, "u_min": u_min, "u_max": u_max, "y_min": y_min, "y_max": y_max,
            "u0": u0, "y0": y0}


def _section(doc: dict, kind: str) -> dict:
    sec = doc.get(kind)
    if sec is None:
        raise ConfigError(f"{_WHERE}: missing section '{kind}' (no {kind.upper()} design in "
                          "this document)")
    if not isinstance(sec, dict):
        raise ConfigError(f"{_WHERE}: field '{kind}' expected an object, got {_show(sec)}")
    return sec


def _lmi_params(doc: dict, dt: float) -> dict:
    sec = _section(doc, "lmi")
    if "certified" in sec:
        raise ConfigError(f"{_WHERE}: field 'lmi.certified' is not part of schema version "
                          f"{SCHEMA_VERSION} (one status per controller: 'lmi.status')")
    ctrl = _get(doc, "lmi.controller")
    if ctrl is None:
        raise ConfigError(f"{_WHERE}: field 'lmi.controller' is null (no deployable LMI controller "
                          "was designed; use kind='rfl' or re-run the design)")
    if not isinstance(ctrl, dict):
        raise ConfigError(f"{_WHERE}: field 'lmi.controller' expected an object, got {_show(ctrl)}")
    F = _matrix(_get(doc, "lmi.controller.F"), "lmi.controller.F", None, None)
    n = F.shape[0]
    if F.shape != (n, n):
        raise ConfigError(f"{_WHERE}: field 'lmi.controller.F' expected a square matrix, got "
                          f"shape {F.shape}")
    Gu = _matrix(_get(doc, "lmi.controller.Gu"), "lmi.controller.Gu", n, 1)
    Gy = _matrix(_get(doc, "lmi.controller.Gy"), "lmi.controller.Gy", n, 1)
    K = _matrix(_get(doc, "lmi.controller.K"), "lmi.controller.K", 1, n)
    integ = _get(doc, "lmi.controller.integrator")
    if integ is None:
        Kq, nq = 0.0, 0
    elif isinstance(integ, dict):
        Kq, nq = _number(_get(doc, "lmi.controller.integrator.Kq"),
                         "lmi.controller.integrator.Kq"), 1
    else:
        raise ConfigError(f"{_WHERE}: field 'lmi.controller.integrator' expected an object "
                          f"{{Kq}} or null, got {_show(integ)}")
    aw = _choice(_get(doc, "lmi.controller.anti_windup"), "lmi.controller.anti_windup",
                 ANTI_WINDUP)
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvals(F)
    rho = float(np.max(np.abs(eig)))
    if not (math.isfinite(rho) and rho < 1.0):
        raise ConfigError(f"{_WHERE}: field 'lmi.controller.F' is not a stable observer "
                          f"(spectral radius {rho:.6g}, expected < 1)")
    return {"F": F, "Gu": np.ascontiguousarray(Gu[:, 0]), "Gy": np.ascontiguousarray(Gy[:, 0]),
            "K": np.ascontiguousarray(K[0]), "Kq": Kq, "nq": nq,
            "aw": 1 if aw == "conditional" else 0, "anti_windup": aw,
            "spectral_radius_F": rho}


def _rfl_params(doc: dict, dt: float) -> dict:
    if "certified" in _section(doc, "rfl"):
        raise ConfigError(f"{_WHERE}: field 'rfl.certified' is not part of schema version "
                          f"{SCHEMA_VERSION} (one status per controller: 'rfl.status')")
    r = _integer(_get(doc, "rfl.relative_degree"), "rfl.relative_degree", 1, MAX_OBSERVER_ORDER)
    b0 = _number(_get(doc, "rfl.b0"), "rfl.b0", nonzero=True)
    k = _vector(_get(doc, "rfl.k"), "rfl.k", max_len=MAX_OBSERVER_ORDER)
    if k.size != r:
        raise ConfigError(f"{_WHERE}: field 'rfl.k' expected {r} gains (rfl.relative_degree), "
                          f"got {k.size}")
    m = _integer(_get(doc, "rfl.observer.order"), "rfl.observer.order", 1, MAX_OBSERVER_ORDER)
    if m < r:
        raise ConfigError(f"{_WHERE}: field 'rfl.observer.order' ({m}) must be >= "
                          f"'rfl.relative_degree' ({r})")
    lam = _vector(_get(doc, "rfl.observer.lambda"), "rfl.observer.lambda",
                  max_len=MAX_OBSERVER_ORDER + 1)
    if lam.size != m + 1 or np.any(lam <= 0):
        raise ConfigError(f"{_WHERE}: field 'rfl.observer.lambda' expected {m + 1} positive "
                          f"gains (order + 1), got {lam.tolist()}")
    form = _choice(_get(doc, "rfl.observer.lambda_form", required=False, default="nonrecursive"),
                   "rfl.observer.lambda_form", ("nonrecursive", "recursive"))
    if form == "recursive":
        lam = recursive_to_nonrecursive(lam)
    L = _number(_get(doc, "rfl.observer.L"), "rfl.observer.L", positive=True)
    disc = _choice(_get(doc, "rfl.observer.discretization", required=False,
                        default=DEFAULT_DISCRETIZATION), "rfl.observer.discretization",
                   DISCRETIZATIONS)
    substeps = _integer(_get(doc, "rfl.observer.substeps", required=False, default=1),
                        "rfl.observer.substeps", 1, MAX_SUBSTEPS)
    T, c = hosm_matrices(m, r, b0, dt, substeps, disc)
    with np.errstate(all="ignore"):
        g = hosm_injection_gains(lam, L)
    for name, arr in (("rfl.observer.lambda", lam), ("rfl.observer (matrices)", T),
                      ("rfl.observer (input vector)", c), ("rfl.observer (injection gains)", g)):
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{_WHERE}: field '{name}' gives non-finite observer coefficients")
    return {
        "r": r, "b0": b0, "inv_b0": 1.0 / b0, "k": np.ascontiguousarray(k), "order": m,
        "lambda": lam, "L": L, "discretization": disc, "substeps": substeps,
        "h": dt / substeps, "T": np.ascontiguousarray(T), "c": np.ascontiguousarray(c),
        "g": np.ascontiguousarray(g),
    }


def _pid_params(doc: dict, dt: float) -> dict:
    _section(doc, "pid")
    g = {name: _number(_get(doc, f"pid.{name}"), f"pid.{name}")
         for name in ("kp", "ki", "kd", "tf", "b", "c")}
    if g["tf"] < 0:
        raise ConfigError(f"{_WHERE}: field 'pid.tf' expected >= 0 s, got {g['tf']:g}")
    aw = _choice(_get(doc, "pid.anti_windup", required=False, default="conditional"),
                 "pid.anti_windup", PID_ANTI_WINDUP)
    tt = 1.0
    if aw == "back_calculation":
        tt = _number(_get(doc, "pid.tracking_time_s"), "pid.tracking_time_s", positive=True)
    return {**g, "aw": PID_ANTI_WINDUP.index(aw), "anti_windup": aw, "tt": tt}


def _trust_problems(doc: dict, kind: str) -> list[str]:
    """Why a document is not a verified deployment of ``kind`` (empty list: it is)."""
    out = []
    sv = doc.get("schema_version")
    if isinstance(sv, bool) or not isinstance(sv, int) or sv != SCHEMA_VERSION:
        out.append(f"field 'schema_version' is {_show(sv)}, expected {SCHEMA_VERSION}")
    cs = doc.get("checksum")
    if not (isinstance(cs, dict) and cs.get("algorithm") == "sha256"
            and isinstance(cs.get("value"), str)):
        out.append("field 'checksum' is missing or malformed (expected {algorithm: 'sha256', "
                   "value})")
    else:
        try:
            actual = gains_checksum(doc)
        except ConfigError as exc:
            out.append(str(exc).removeprefix(f"{_WHERE}: "))
        else:
            if actual != cs["value"]:
                out.append("field 'checksum' does not match the content (the file was altered "
                           "after it was written)")
    sec = doc.get(kind)
    if kind == "lmi":
        st = sec.get("status") if isinstance(sec, dict) else None
        if not (isinstance(st, str) and st == "certified"):
            out.append(f"field 'lmi.status' is {_show(st)}, expected 'certified'")
    verdict = doc.get("verdict")
    ok = (verdict.get(kind) if isinstance(verdict, dict) else None)
    ok = ok.get("pass") if isinstance(ok, dict) else None
    if ok is not True:
        out.append(f"field 'verdict.{kind}.pass' is {_show(ok)}, expected true (the "
                   "controller did not pass its validation)")
    return out


def _read_gains_file(path: Path) -> dict:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"gains file '{path}': file not found") from None
    except OSError as exc:
        raise ConfigError(f"gains file '{path}': cannot read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"gains file '{path}': not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"gains file '{path}': {st.st_size} bytes, expected at most "
                          f"{MAX_FILE_BYTES}")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"gains file '{path}': cannot read ({exc.strerror})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"gains file '{path}': larger than {MAX_FILE_BYTES} bytes")

    def _no_constant(name):
        raise ValueError(f"non-standard JSON constant {name}")

    try:
        doc = json.loads(raw.decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError:
        raise ConfigError(f"gains file '{path}': not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"gains file '{path}': not valid JSON ({exc.msg}, line {exc.lineno})"
                          ) from None
    except (ValueError, RecursionError) as exc:
        raise ConfigError(f"gains file '{path}': not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"gains file '{path}': expected a JSON object at top level, got "
                          f"{type(doc).__name__}")
    return doc


def _scalar(x) -> float | None:
    """A real scalar reading as float (inf for overflowing integers), None if not a number."""
    if isinstance(x, np.ndarray) and x.size == 1 and x.dtype.kind in "iuf":
        x = x.reshape(-1)[0]
    if not _is_number(x):
        return None
    try:
        return float(x)
    except OverflowError:
        return math.inf


# --------------------------------------------------------------------------- Controller
class Controller:
    """Deployable discrete controller (LMI output feedback or RFL + HOSM observer).

    Build with :meth:`from_json` / :meth:`from_dict` (deployment: trust checks) or
    :meth:`from_design` (simulation of a design before it is sealed); call :meth:`step` once
    per sample period :attr:`dt`. See the module docstring for the document keys and the
    exact arithmetic.

    Attributes
    ----------
    kind : {"lmi", "rfl", "pid"}
    dt : float
        Sample time, s.
    u_min, u_max : float
        Actuator limits, actuator units.
    y_min, y_max : float
        Plausible reading range, sensor units.
    u0, y0 : float
        Operating point.
    status : str or None
        ``lmi.status`` / ``rfl.status`` of the document.
    problems : tuple of str
        Failed trust checks accepted with ``allow_unverified=True`` (empty when verified or
        built by :meth:`from_design`).
    params : dict
        The arrays the step functions use.
    """

    def __init__(self, kind: str, common: dict, params: dict, *, status=None, problems=()):
        self.kind = kind
        self.dt = common["dt"]
        self.u_min, self.u_max = common["u_min"], common["u_max"]
        self.y_min, self.y_max = common["y_min"], common["y_max"]
        self.u0, self.y0 = common["u0"], common["y0"]
        self.params = params
        self.status = status
        self.problems = tuple(problems)
        self.reset()

    # ----- construction
    @classmethod
    def from_json(cls, path, *, kind: str = "lmi", allow_unverified: bool = False) -> Controller:
        """Load ``gains.json`` and build the ``kind`` controller (``"lmi"``, ``"rfl"`` or ``"pid"``).

        Refuses (:class:`ConfigError`) a file that is not a regular file of bounded size, is
        not strict JSON, fails a field check, or fails a trust check (schema version,
        checksum, LMI status, verdict) unless ``allow_unverified=True`` (then it emits an
        :class:`UnverifiedGainsWarning`).
        """
        path = Path(path)
        doc = _read_gains_file(path)
        try:
            return cls._build(doc, kind, verify=True, allow_unverified=allow_unverified,
                              source=f"gains file '{path}'", stacklevel=3)
        except ConfigError as exc:
            raise ConfigError(f"'{path}': {exc}") from None

    @classmethod
    def from_dict(cls, doc: dict, *, kind: str = "lmi",
                  allow_unverified: bool = False) -> Controller:
        """Build the ``kind`` controller from a parsed gains document (same checks as
        :meth:`from_json`)."""
        return cls._build(doc, kind, verify=True, allow_unverified=allow_unverified,
                          source="gains document", stacklevel=3)

    @classmethod
    def from_design(cls, doc: dict, *, kind: str = "lmi") -> Controller:
        """Build the ``kind`` controller from a design document that is not sealed yet.

        Every field check of :meth:`from_dict` applies; the trust checks (schema version,
        checksum, status, verdict) do not, and ``actuator`` / ``sensor`` / ``operating_point``
        may be absent (then the limits are the design helpers' ``DEFAULT_U_MIN`` /
        ``DEFAULT_U_MAX``, the reading range ``±MAX_ABS`` and the operating point 0, clipped
        into the limits). This is the toolchain's path for simulating a candidate design; a target
        loads with :meth:`from_json`.
        """
        return cls._build(doc, kind, verify=False, allow_unverified=False, source="", stacklevel=3)

    @classmethod
    def _build(cls, doc, kind, *, verify, allow_unverified, source, stacklevel):
        if kind not in KINDS:
            raise ConfigError(f"controller kind: expected one of {', '.join(map(repr, KINDS))}, got {kind!r}")
        if not isinstance(doc, dict):
            raise ConfigError(f"{_WHERE}: expected a JSON object at top level, got "
                              f"{type(doc).__name__}")
        problems = []
        if verify:
            problems = _trust_problems(doc, kind)
            if problems and not allow_unverified:
                raise ConfigError(f"{_WHERE}: refused for deployment: " + "; ".join(problems)
                                  + " (pass allow_unverified=True to load it anyway)")
        common = _common(doc, design=not verify)
        if kind == "lmi":
            params = _lmi_params(doc, common["dt"])
        elif kind == "pid":
            params = _pid_params(doc, common["dt"])
        else:
            params = _rfl_params(doc, common["dt"])
        status = doc[kind].get("status")
        if problems:
            warnings.warn(f"{source or _WHERE}: loaded the {kind.upper()} controller although it is "
                          "not verified: " + "; ".join(problems), UnverifiedGainsWarning,
                          stacklevel=stacklevel)
        return cls(kind, common, params, status=status if isinstance(status, str) else None,
                   problems=problems)

    # ----- running
    def reset(self) -> None:
        """Zero the controller state and clear a fault (call before a new run)."""
        p = self.params
        if self.kind == "lmi":
            n = p["K"].size
            self._xi = np.zeros(n)
            self._q = np.zeros(p["nq"])
            self._work = np.zeros(n)
        elif self.kind == "pid":
            self._xi = np.zeros(4)
            self._q = np.zeros(0)
            self._work = np.zeros(0)
        else:
            self._xi = np.zeros(p["order"] + 1)
            self._q = np.zeros(0)
            self._work = np.zeros(p["order"] + 1)
        self._fault = None
        self._k = 0

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller state: ``[xi, q]`` (LMI), the observer state (RFL) or
        ``[I, D, e_d_prev, primed]`` (PID)."""
        return np.concatenate([self._xi, self._q])

    @property
    def faulted(self) -> bool:
        """True after a :class:`ControllerFault` until :meth:`reset`."""
        return self._fault is not None

    @property
    def fault(self) -> str | None:
        """The message of the fault that stopped the controller, or None."""
        return self._fault

    def step(self, y, r=None) -> float:
        """One sample: measured output ``y`` and set point ``r`` (default ``y0``), sensor units,
        in; the actuator command (finite, inside ``[u_min, u_max]``) out.

        Raises
        ------
        ControllerFault
            The reading or the set point is refused, or the state would stop being finite;
            also on every call after a fault until :meth:`reset`.
        """
        if self._fault is not None:
            raise ControllerFault(f"controller is faulted since sample {self._fault_sample} "
                                  f"({self._fault}); call reset()", code=self._fault_code,
                                  sample=self._k)
        yv = _scalar(y)
        rv = self.y0 if r is None else _scalar(r)
        if yv is None:
            return self._raise(FAULT_READING_NONFINITE, y, r)
        if rv is None:
            return self._raise(FAULT_SETPOINT_NONFINITE, y, r)
        p = self.params
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is detected: FAULT_STATE
            u, code = self._step(p, yv, rv)
        if code != 0:
            return self._raise(code, y, r)
        self._k += 1
        return float(u)

    def _step(self, p, yv, rv):
        if self.kind == "lmi":
            return lmi_step(self._xi, self._q, yv, rv, p["F"], p["Gu"], p["Gy"], p["K"],
                            p["Kq"], self.u0, self.y0, self.dt, self.u_min, self.u_max,
                            self.y_min, self.y_max, p["aw"], self._work)
        if self.kind == "pid":
            return pid_kind_step(self._xi, yv, rv, p["kp"], p["ki"], p["kd"], p["tf"], p["b"], p["c"],
                                 self.u0, self.y0, self.dt, self.u_min, self.u_max, self.y_min,
                                 self.y_max, p["aw"], p["tt"])
        return rfl_step(self._xi, yv, rv, p["T"], p["c"], p["g"], p["h"], p["substeps"],
                        p["r"], p["k"], p["inv_b0"], self.u0, self.u_min, self.u_max,
                        self.y_min, self.y_max, self._work)

    def _raise(self, code, y, r):
        what = FAULT_MESSAGES[code]
        detail = f"y={y!r}" if code in (FAULT_READING_NONFINITE, FAULT_READING_RANGE) else \
            f"r={r!r}" if code in (FAULT_SETPOINT_NONFINITE, FAULT_SETPOINT_RANGE) else \
            f"y={y!r}, r={r!r}"
        if code in (FAULT_READING_RANGE, FAULT_SETPOINT_RANGE):
            detail += f", sensor range [{self.y_min:g}, {self.y_max:g}]"
        self._fault = f"{what}: {detail}"
        self._fault_code, self._fault_sample = code, self._k
        raise ControllerFault(f"Controller.step (sample {self._k}): {self._fault}", code=code,
                              sample=self._k)

    def run(self, y, r=None) -> np.ndarray:
        """Feed a whole output sequence (shape (N,)) from the current state; returns u (N,).

        ``r`` is None (the operating point), a scalar or an array of shape (N,).
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        if r is None:
            return np.array([self.step(y[i]) for i in range(y.size)])
        rr = np.broadcast_to(np.asarray(r, dtype=float), y.shape)
        return np.array([self.step(y[i], rr[i]) for i in range(y.size)])

    def __repr__(self) -> str:
        return (f"Controller(kind={self.kind!r}, dt={self.dt}, u=[{self.u_min}, {self.u_max}], "
                f"operating point ({self.u0}, {self.y0}), status={self.status!r})")
