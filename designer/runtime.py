"""The deployable controller: pure numpy, loads ``gains.json`` and runs one step per sample.

Importing this module imports numpy and the standard library only (never cvxpy, numba,
scipy or python-control), so it runs on a target that has numpy alone. The arithmetic of
one controller step lives in plain functions over float64 arrays (:func:`hosm_advance`,
:func:`rfl_step`, :func:`lmi_step`); ``designer.simulation`` compiles *these same
functions* with ``numba.njit``, so what is validated in simulation is what runs here.

Timing of one sample ``k`` (both kinds)
---------------------------------------
The controller is strictly proper: ``u[k]`` is computed from the observer state, which
holds information up to ``e[k-1]``; then the observer is advanced over one period with the
new measurement ``e[k] = y[k] − r[k]`` and the *saturated* ``u[k]`` (held constant over the
period, zero-order hold)::

    u[k]      = sat(law(xhat[k]))
    xhat[k+1] = advance(xhat[k], e[k], u[k])

``gains.json`` (the keys this module reads)
-------------------------------------------
``dt``
    Controller sample time in s.
``actuator.u_min``, ``actuator.u_max``
    Actuator limits in V (default −10 / +10).
``lmi.K``
    State feedback, 1 × n, ``u = sat(K xhat)``. ``lmi.certified`` and ``lmi.bounds`` are
    carried along (``Controller.certified``) but do not change the arithmetic.
``lmi.observer.Phi`` (n × n), ``lmi.observer.Gamma`` (n × 2, columns for ``[u, e]``)
    Discrete observer ``xhat[k+1] = Phi xhat[k] + Gamma [u[k]; e[k]]``, the ZOH
    discretization at ``dt`` of the continuous observer
    ``xhat' = A xhat + B u + L (e − C xhat − D u)`` (:func:`lmi_observer_zoh`).
    When ``lmi.observer.{A, B, C, D, L}`` are present as well, Phi / Gamma are checked
    against them; when Phi / Gamma are absent they are computed from them.
    ``lmi.observer.discretization`` must be ``"zoh"``.
``lmi.observer.input_memory`` (default false)
    True when the loop samples ``e[k]`` before ``u[k]`` is applied (what this runtime does):
    the observer state is augmented with ``u[k−1]`` so that the model's feedthrough
    ``D u[k−1]`` is predicted with the right timing; Phi is then (n+1) × (n+1) and Gamma
    (n+1) × 2 (:func:`lmi_observer_zoh` with ``input_memory=True``).
``rfl.relative_degree`` (r), ``rfl.b0``, ``rfl.k`` ([k1 … kr])
    Law ``u = sat((1/b0)(−f̂ − k1 ξ̂1 − … − kr ξ̂r))`` with ``f̂ = ξ̂_{r+1}``.
``rfl.observer.order`` (m ≥ r), ``rfl.observer.lambda``, ``rfl.observer.L``
    HOSM state-disturbance observer (thesis eq. 4.3.1 / 5.7.2) on e with m + 1 states,
    written in the **non-recursive** form (σ = ξ̂1 − e)::

        ξ̂_i' = −λ_i L^{i/(m+1)} |σ|^{(m+1−i)/(m+1)} sign(σ) + ξ̂_{i+1} (+ b0 u if i = r)
        ξ̂_{m+1}' = −λ_{m+1} L sign(σ)

    ``lambda`` lists λ_1 … λ_{m+1} (outermost first, e.g. m = 3: ``[3, 4.16, 3.06, 1.1]``).
    With ``rfl.observer.lambda_form = "recursive"`` the list is instead the thesis's
    recursive gains in the thesis's order λ_1 (sign term) … λ_{m+1} (outermost), e.g. eq.
    5.7.2 ``[10, 20, 40, 10]``; it is converted by :func:`recursive_to_nonrecursive`.
``rfl.observer.discretization``, ``rfl.observer.substeps``
    ``"taylor"`` (default; homogeneous discrete differentiator: the integrator chain and the
    held input ``b0 u`` are propagated exactly, the output injection is added with one
    Euler term, Livne & Levant 2014) or ``"euler"`` (explicit Euler), each over
    ``substeps`` equal sub-intervals of ``dt`` with the measurement held.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = [
    "Controller",
    "DISCRETIZATIONS",
    "DEFAULT_DISCRETIZATION",
    "DEFAULT_U_MIN",
    "DEFAULT_U_MAX",
    "recursive_to_nonrecursive",
    "hosm_matrices",
    "hosm_injection_gains",
    "hosm_advance",
    "rfl_law",
    "rfl_step",
    "lmi_step",
    "lmi_observer_zoh",
    "expm",
]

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
DEFAULT_U_MIN = -10.0
DEFAULT_U_MAX = 10.0
#: Relative tolerance for Phi / Gamma against the ZOH of the continuous observer.
ZOH_CHECK_RTOL = 1e-6


def _config_error(message: str) -> Exception:
    """A ``ConfigError`` (CLI exit 2) without importing python-control on the happy path."""
    try:
        from identification.errors import ConfigError
    except ImportError:  # deployed without the design toolchain
        return ValueError(message)
    return ConfigError(message)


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
        raise _config_error(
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
        Applied (saturated) input held over the period, V.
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


def rfl_law(z, r, k, inv_b0, u_min, u_max):
    """Robust feedback-linearization law ``sat((1/b0)(−ξ̂_{r+1} − Σ k_i ξ̂_i))`` (V)."""
    v = -z[r]
    for i in range(r):
        v -= k[i] * z[i]
    u = inv_b0 * v
    if u > u_max:
        u = u_max
    elif u < u_min:
        u = u_min
    return u


def rfl_step(z, e, T, c, g, h, substeps, r, k, inv_b0, u_min, u_max):
    """One RFL controller sample: saturated law from the state, then observer advance.

    Returns the applied input u[k] (V); ``z`` is advanced in place to ``xhat[k+1]``.
    """
    u = rfl_law(z, r, k, inv_b0, u_min, u_max)
    hosm_advance(z, e, u, T, c, g, h, substeps)
    return u


def lmi_step(x, e, Phi, Gamma, K, u_min, u_max, work):
    """One LMI output-feedback sample: ``u = sat(K x)``, ``x ← Phi x + Gamma [u; e]``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Observer state, updated in place.
    Phi : ndarray, shape (n, n)
    Gamma : ndarray, shape (n, 2)
    K : ndarray, shape (n,)
    work : ndarray, shape (n,)
        Scratch buffer.
    """
    n = x.shape[0]
    u = 0.0
    for i in range(n):
        u += K[i] * x[i]
    if u > u_max:
        u = u_max
    elif u < u_min:
        u = u_min
    for i in range(n):
        acc = Gamma[i, 0] * u + Gamma[i, 1] * e
        for j in range(n):
            acc += Phi[i, j] * x[j]
        work[i] = acc
    for i in range(n):
        x[i] = work[i]
    return u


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


def _get(doc, path: str, default=None, *, required=True):
    cur = doc
    for key in path.split("."):
        if not isinstance(cur, dict) or key not in cur:
            if required and default is None:
                raise _config_error(f"gains document: missing field '{path}'")
            return default
        cur = cur[key]
    return cur


def _matrix(doc, path, shape, *, required=True):
    val = _get(doc, path, required=required)
    if val is None:
        if required:
            raise _config_error(f"gains document: field '{path}' is null, expected numbers")
        return None
    try:
        arr = np.asarray(val, dtype=float)
    except (TypeError, ValueError):
        raise _config_error(f"gains document: field '{path}' is not numeric") from None
    if shape is not None:
        if arr.size != int(np.prod(shape)):
            raise _config_error(
                f"gains document: field '{path}' expected shape {shape}, got {arr.shape}"
            )
        arr = arr.reshape(shape)
    if not np.all(np.isfinite(arr)):
        raise _config_error(f"gains document: field '{path}' has non-finite entries")
    return arr


def _positive_float(doc, path, default=None):
    val = _get(doc, path, default, required=default is None)
    try:
        val = float(val)
    except (TypeError, ValueError):
        raise _config_error(
            f"gains document: field '{path}' expected a number, got {val!r}"
        ) from None
    if not (math.isfinite(val) and val > 0):
        raise _config_error(f"gains document: field '{path}' expected > 0, got {val!r}")
    return val


def _int(doc, path, default=None, *, minimum=1):
    val = _get(doc, path, default, required=default is None)
    if isinstance(val, bool) or not isinstance(val, (int, float)) or int(val) != val:
        raise _config_error(f"gains document: field '{path}' expected an integer, got {val!r}")
    if int(val) < minimum:
        raise _config_error(f"gains document: field '{path}' expected >= {minimum}, got {val}")
    return int(val)


# --------------------------------------------------------------------------- Controller
class Controller:
    """Deployable discrete controller (LMI output feedback or RFL + HOSM observer).

    Build with :meth:`from_json` / :meth:`from_dict`; call :meth:`step` once per sample
    period :attr:`dt` with the measured output. See the module docstring for the document
    keys and the exact arithmetic.

    Attributes
    ----------
    kind : {"lmi", "rfl"}
    dt : float
        Sample time, s.
    u_min, u_max : float
        Actuator limits, V.
    state : ndarray
        Observer state (a copy is returned; use :meth:`reset` to clear it).
    """

    def __init__(self, kind: str, dt: float, u_min: float, u_max: float, params: dict,
                 *, certified: bool | None = None):
        self.kind = kind
        self.dt = float(dt)
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        self.params = params
        self.certified = certified
        self.reset()

    # ----- construction
    @classmethod
    def from_json(cls, path, *, kind: str = "lmi") -> Controller:
        """Load ``gains.json`` and build the ``kind`` controller (``"lmi"`` or ``"rfl"``)."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise _config_error(f"gains file '{path}': cannot read ({exc.strerror})") from None
        except json.JSONDecodeError as exc:
            raise _config_error(f"gains file '{path}': not valid JSON ({exc.msg}, "
                                f"line {exc.lineno})") from None
        try:
            return cls.from_dict(doc, kind=kind)
        except ValueError as exc:
            raise type(exc)(f"'{path}': {exc}") from None

    @classmethod
    def from_dict(cls, doc: dict, *, kind: str = "lmi") -> Controller:
        """Build the ``kind`` controller from a gains document (a parsed ``gains.json``)."""
        if kind not in ("lmi", "rfl"):
            raise _config_error(f"controller kind: expected 'lmi' or 'rfl', got {kind!r}")
        if not isinstance(doc, dict):
            raise _config_error("gains document: expected a JSON object at top level")
        dt = _positive_float(doc, "dt")
        u_min = float(_get(doc, "actuator.u_min", DEFAULT_U_MIN, required=False))
        u_max = float(_get(doc, "actuator.u_max", DEFAULT_U_MAX, required=False))
        if not u_min < u_max:
            raise _config_error(
                f"gains document: actuator.u_min ({u_min}) must be below actuator.u_max ({u_max})"
            )
        if kind not in doc:
            raise _config_error(f"gains document: missing section '{kind}'")
        if kind == "lmi":
            params = cls._lmi_params(doc, dt)
            certified = bool(_get(doc, "lmi.certified", False, required=False))
        else:
            params = cls._rfl_params(doc, dt)
            certified = None
        return cls(kind, dt, u_min, u_max, params, certified=certified)

    @staticmethod
    def _lmi_params(doc, dt):
        K = _matrix(doc, "lmi.K", None, required=False)
        if K is None:
            raise _config_error("gains document: lmi.K is missing or null (no LMI state "
                                "feedback was designed; use kind='rfl' or re-run the design)")
        K = K.reshape(-1)
        n = K.size
        disc = _get(doc, "lmi.observer.discretization", "zoh", required=False)
        if disc != "zoh":
            raise _config_error(
                f"gains document: lmi.observer.discretization expected 'zoh', got {disc!r}"
            )
        memory = _get(doc, "lmi.observer.input_memory", False, required=False)
        if not isinstance(memory, bool):
            raise _config_error(f"gains document: lmi.observer.input_memory expected true or false, "
                                f"got {memory!r}")
        m = n + int(memory)
        Phi = _matrix(doc, "lmi.observer.Phi", (m, m), required=False)
        Gamma = _matrix(doc, "lmi.observer.Gamma", (m, 2), required=False)
        cont = all(_get(doc, f"lmi.observer.{k}", required=False) is not None
                   for k in ("A", "B", "C", "D", "L"))
        if cont:
            A = _matrix(doc, "lmi.observer.A", (n, n))
            B = _matrix(doc, "lmi.observer.B", (n, 1))
            C = _matrix(doc, "lmi.observer.C", (1, n))
            D = _matrix(doc, "lmi.observer.D", (1, 1))
            L = _matrix(doc, "lmi.observer.L", (n, 1))
            Phi_c, Gamma_c = lmi_observer_zoh(A, B, C, D, L, dt, input_memory=memory)
            if Phi is None or Gamma is None:
                Phi, Gamma = Phi_c, Gamma_c
            else:
                for name, got, want in (("Phi", Phi, Phi_c), ("Gamma", Gamma, Gamma_c)):
                    err = np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))
                    if err > ZOH_CHECK_RTOL:
                        raise _config_error(
                            f"gains document: lmi.observer.{name} is not the ZOH discretization "
                            f"of lmi.observer.{{A,B,C,D,L}} at dt={dt} (relative error {err:.2e})"
                        )
        elif Phi is None or Gamma is None:
            raise _config_error(
                "gains document: lmi.observer needs Phi and Gamma (or A, B, C, D and L)"
            )
        if memory:  # the observer's last state is u[k-1]; the law does not use it
            K = np.concatenate([K, [0.0]])
        return {"K": np.ascontiguousarray(K), "Phi": np.ascontiguousarray(Phi),
                "Gamma": np.ascontiguousarray(Gamma)}

    @staticmethod
    def _rfl_params(doc, dt):
        r = _int(doc, "rfl.relative_degree")
        b0 = float(_get(doc, "rfl.b0"))
        if not (math.isfinite(b0) and b0 != 0.0):
            raise _config_error(f"gains document: rfl.b0 expected a nonzero number, got {b0}")
        k = _matrix(doc, "rfl.k", None).reshape(-1)
        if k.size != r:
            raise _config_error(
                f"gains document: rfl.k expected {r} gains (relative_degree), got {k.size}"
            )
        m = _int(doc, "rfl.observer.order")
        if m < r:
            raise _config_error(
                f"gains document: rfl.observer.order ({m}) must be >= rfl.relative_degree ({r})"
            )
        lam = _matrix(doc, "rfl.observer.lambda", None).reshape(-1)
        if lam.size != m + 1 or np.any(lam <= 0):
            raise _config_error(
                f"gains document: rfl.observer.lambda expected {m + 1} positive gains "
                f"(order + 1), got {lam.tolist()}"
            )
        form = _get(doc, "rfl.observer.lambda_form", "nonrecursive", required=False)
        if form == "recursive":
            lam = recursive_to_nonrecursive(lam)
        elif form != "nonrecursive":
            raise _config_error(
                "gains document: rfl.observer.lambda_form expected 'nonrecursive' or "
                f"'recursive', got {form!r}"
            )
        L = _positive_float(doc, "rfl.observer.L")
        disc = _get(doc, "rfl.observer.discretization", DEFAULT_DISCRETIZATION, required=False)
        substeps = _int(doc, "rfl.observer.substeps", 1)
        T, c = hosm_matrices(m, r, b0, dt, substeps, disc)
        return {
            "r": r, "b0": b0, "inv_b0": 1.0 / b0, "k": np.ascontiguousarray(k), "order": m,
            "lambda": lam, "L": L, "discretization": disc, "substeps": substeps,
            "h": dt / substeps, "T": T, "c": c, "g": hosm_injection_gains(lam, L),
        }

    # ----- running
    def reset(self) -> None:
        """Zero the observer state (call before a new run)."""
        p = self.params
        if self.kind == "lmi":
            n = p["K"].size
            self._x = np.zeros(n)
            self._work = np.zeros(n)
        else:
            self._x = np.zeros(p["order"] + 1)

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def step(self, y: float, r: float = 0.0) -> float:
        """One sample: measured output ``y`` and reference ``r`` in; saturated ``u`` (V) out."""
        e = float(y) - float(r)
        if not math.isfinite(e):
            raise ValueError(f"Controller.step: measurement y={y!r} / reference r={r!r} is not "
                             "finite")
        p = self.params
        if self.kind == "lmi":
            return float(lmi_step(self._x, e, p["Phi"], p["Gamma"], p["K"], self.u_min,
                                  self.u_max, self._work))
        return float(rfl_step(self._x, e, p["T"], p["c"], p["g"], p["h"], p["substeps"],
                              p["r"], p["k"], p["inv_b0"], self.u_min, self.u_max))

    def run(self, y, r=0.0) -> np.ndarray:
        """Feed a whole output sequence (shape (N,)) from the current state; returns u (N,)."""
        y = np.asarray(y, dtype=float).reshape(-1)
        rr = np.broadcast_to(np.asarray(r, dtype=float), y.shape)
        return np.array([self.step(y[i], rr[i]) for i in range(y.size)])

    def __repr__(self) -> str:
        return f"Controller(kind={self.kind!r}, dt={self.dt}, u=[{self.u_min}, {self.u_max}])"
