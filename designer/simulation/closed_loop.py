"""Closed-loop simulation: a compiled batch simulator for LTI plants with the deployable
controllers, and a general (interpreted) loop for nonlinear / time-varying plants.

:func:`simulate_lti_batch` runs the runtime's controller arithmetic compiled by numba
(:mod:`designer.simulation.kernels`), one scenario per ``prange`` iteration. Plants are
strictly proper discrete triples at the controller dt (given as such, as
:class:`~identification.sampled.SampledModel` s, or as continuous models that are sampled
here with the same timing, :func:`~designer.simulation.plants.sampled_batch`). They work in
deviation units around the controller's operating point ``(u0, y0)``; the controller sees
absolute readings. The measured output at sample k is taken before u[k] is applied::

    y[k] = y0 + C x[k] + d_out[k],   y_meas[k] = y[k] + noise[k]
    u[k] = Controller.step(y_meas[k], r[k]),   x[k+1] = A x[k] + B (u[k] − u0 + d_in[k])

``e = y − r`` in :class:`Response` is the noise-free regulated error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from designer.runtime import Controller
from designer.simulation.plants import sampled_batch, stack_sampled, zoh_batch
from identification.errors import ConfigError, DimensionError

__all__ = ["Response", "simulate_lti_batch", "discrete_plants", "simulate", "LoopResponse",
           "simulate_smooth_twisting_lti"]


@dataclass(frozen=True)
class Response:
    """Batch closed-loop response (S scenarios, N samples at dt, stored every ``decimate``).

    Attributes
    ----------
    t : ndarray (N',)
        Sample times, s (N' = ceil(N / decimate)).
    y : ndarray (S, N')
        Plant output incl. output disturbance, without noise, sensor units (absolute).
    y_meas : ndarray (S, N')
        What the controller saw (``y`` + noise).
    u : ndarray (S, N')
        Applied (clipped) command, actuator units (absolute).
    e : ndarray (S, N')
        ``y − r``.
    stats : dict of ndarray (S,)
        Full-rate accumulators up to a fault, independent of ``decimate``: ``iae``, ``ise``,
        ``max_abs_e``, ``tv`` (Σ|Δu|), ``energy`` (∫(u − u0)² dt), ``max_abs_u`` (max |u|),
        ``sat_fraction`` (fraction of the samples run with u at a limit).
    kind : str
    dt : float
    decimate : int
    fault_code : ndarray (S,) int
        Runtime fault that stopped the scenario (``designer.runtime.FAULT_*``), 0 if none.
        After a fault the stored samples are NaN (the faulted sample keeps y, not u).
    fault_sample : ndarray (S,) int
        Sample index of the fault, −1 if none.
    u0, y0 : float
        Operating point of the controller (the plants' deviation origin).
    x : ndarray (S, N', n) or None
        Plant state (discrete, deviation units) at the stored samples (``record_states``).
    observer : ndarray (S, N', nz) or None
        Controller state used for u at the stored samples (``[xi, q]`` for the LMI kind).
    """

    t: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    e: np.ndarray
    stats: dict
    kind: str
    dt: float
    decimate: int
    fault_code: np.ndarray
    fault_sample: np.ndarray
    u0: float = 0.0
    y0: float = 0.0
    x: np.ndarray | None = None
    observer: np.ndarray | None = None

    @property
    def faulted(self) -> np.ndarray:
        """True where the runtime refused a sample (the scenario stopped)."""
        return self.fault_code != 0

    @property
    def diverged(self) -> np.ndarray:
        """True where the runtime faulted, the error is non-finite or max |e| exceeds 1e6."""
        m = self.stats["max_abs_e"]
        return self.faulted | ~np.isfinite(m) | (m > 1e6)


def _triple_arrays(A, B, C):
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        A = A[None]
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise DimensionError(f"plants: A expected shape (S, N, N) or (N, N), got {A.shape}")
    S, n = A.shape[0], A.shape[1]
    try:
        B = np.asarray(B, dtype=float).reshape(S, n)
        C = np.asarray(C, dtype=float).reshape(S, n)
    except ValueError:
        raise DimensionError(f"plants: B, C expected {S} x {n} entries (SISO, strictly proper), "
                             f"got shapes {np.shape(B)}, {np.shape(C)}") from None
    return np.ascontiguousarray(A), np.ascontiguousarray(B), np.ascontiguousarray(C)


def _continuous_arrays(A, B, C, D):
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        A = A[None]
    S, n = A.shape[0], A.shape[1]
    try:
        return (A, np.asarray(B, dtype=float).reshape(S, n, 1),
                np.asarray(C, dtype=float).reshape(S, 1, n),
                np.asarray(D, dtype=float).reshape(S, 1, 1))
    except ValueError:
        raise DimensionError(f"plants: (A, B, C, D) expected SISO stacks for {S} plants of order "
                             f"{n}, got shapes {[np.shape(m) for m in (B, C, D)]}") from None


def discrete_plants(plants, dt: float):
    """The plants of :func:`simulate_lti_batch` as strictly proper triples at ``dt``.

    Parameters
    ----------
    plants
        * ``(A, B, C)``: discrete strictly proper triples at ``dt`` (stacks ``A (S,N,N)``,
          ``B (S,N,1)``, ``C (S,1,N)`` or one plant), e.g. ``SampledModel.augmented()`` or
          convex combinations of such vertices;
        * ``(A, B, C, D)``: continuous SISO stacks (or one plant), sampled here by exact ZOH
          with the runtime's timing (:func:`~designer.simulation.plants.sampled_batch`);
        * a :class:`~identification.sampled.SampledModel` or a list of them (memory padded);
        * a ``control.StateSpace`` or a list of them: all continuous (sampled here) or all
          discrete with ``dt`` equal to the controller's and ``D = 0``.

    Returns
    -------
    A (S, N, N), B (S, N), C (S, N) : ndarray
    """
    from identification.sampled import SampledModel

    if isinstance(plants, (SampledModel, control.StateSpace)):
        plants = [plants]
    items = list(plants) if isinstance(plants, (list, tuple)) else None
    if items is None:
        raise ConfigError(f"plants: expected arrays, SampledModels or control.StateSpace, got "
                          f"{type(plants).__name__}")
    if items and all(isinstance(p, SampledModel) for p in items):
        bad = [p.label or i for i, p in enumerate(items) if not math.isclose(p.dt, dt, rel_tol=1e-12)]
        if bad:
            raise ConfigError(f"plants: SampledModel {bad[0]!r} has dt={items[0].dt}, the controller "
                              f"dt={dt}")
        return stack_sampled(items)
    if items and all(isinstance(p, control.StateSpace) for p in items):
        for i, p in enumerate(items):
            if p.ninputs != 1 or p.noutputs != 1:
                raise DimensionError(f"plants[{i}]: expected SISO, got {p.noutputs}x{p.ninputs}")
        cont = [bool(p.isctime()) for p in items]
        mats = [tuple(np.asarray(m, dtype=float) for m in (p.A, p.B, p.C, p.D)) for p in items]
        n = mats[0][0].shape[0]
        if any(m[0].shape != (n, n) for m in mats):
            raise DimensionError("plants: every plant must have the same order for a batch")
        stack = [np.stack([m[j] for m in mats]) for j in range(4)]
        if all(cont):
            return sampled_batch(*stack, dt)
        if any(cont):
            raise ConfigError("plants: mix of continuous and discrete control.StateSpace; give "
                              "one kind")
        for i, p in enumerate(items):
            if not math.isclose(float(p.dt), dt, rel_tol=1e-12):
                raise ConfigError(f"plants[{i}]: discrete with dt={p.dt}, the controller dt={dt}")
            if np.any(np.asarray(p.D) != 0):
                raise ConfigError(f"plants[{i}]: discrete plants must be strictly proper (D = 0: the "
                                  "sample is taken before u[k] acts)")
        return _triple_arrays(*stack[:3])
    if len(items) == 4:
        return sampled_batch(*_continuous_arrays(*items), dt)
    if len(items) == 3:
        return _triple_arrays(*items)
    raise ConfigError("plants: expected (A, B, C) discrete triples, (A, B, C, D) continuous "
                      f"stacks, SampledModels or control.StateSpace, got a sequence of {len(items)}")


def _rows(x, S, N, name, default=0.0):
    if x is None:
        return np.full((1, N), float(default))
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return np.full((1, N), float(a))
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != N or a.shape[0] not in (1, S):
        raise DimensionError(f"{name}: expected shape ({S}, {N}) or ({N},), got {a.shape}")
    return np.ascontiguousarray(a)


def simulate_lti_batch(plants, gains_doc, *, kind: str, dt: float | None = None,
                       t_final: float, output_disturbance=None, input_disturbance=None,
                       reference=None, noise_std: float = 0.0, noise=None, seed: int = 0,
                       substeps: int | None = None, x0=None, decimate: int = 1,
                       record_states: bool = False) -> Response:
    """Simulate S LTI plants in closed loop with the deployable controller (compiled).

    Parameters
    ----------
    plants
        See :func:`discrete_plants`: discrete triples ``(A, B, C)`` at the controller dt,
        continuous ``(A, B, C, D)`` stacks, SampledModels or ``control.StateSpace``. The
        plants work in deviation units around the controller's operating point.
    gains_doc : dict or Controller
        A gains document (:meth:`designer.runtime.Controller.from_design` is used: a design
        can be simulated before it is sealed), or a :class:`Controller`.
    kind : {"lmi", "rfl", "pid"}
    dt : float, optional
        Controller period, s; must equal the gains' ``dt`` (default: that value).
    t_final : float
        Duration, s; ``N = round(t_final / dt)`` samples.
    output_disturbance : array (S, N) or (N,) or scalar, optional
        Added to the plant output (sensor units).
    input_disturbance : array (S, N) or (N,) or scalar, optional
        Load disturbance added to the applied command at the plant input (actuator units).
    reference : array (S, N) or (N,) or scalar, optional
        Set point in sensor units (absolute); default the operating point ``y0``.
    noise_std : float
        Std of white sensor noise (numba's generator seeded with ``seed + s`` per scenario).
    noise : array (S, N) or (N,), optional
        Explicit sensor noise (overrides ``noise_std``).
    substeps : int, optional
        Override of the RFL observer's sub-steps per sample.
    x0 : array (S, n) or (n,), optional
        Initial plant states (deviation units); missing trailing entries (the input memory
        of sampled continuous plants) are zero.
    decimate : int
        Store every ``decimate``-th sample (statistics are full rate).
    record_states : bool
        Also store the plant and controller states (``Response.x``, ``Response.observer``).

    Returns
    -------
    Response
    """
    from designer.simulation import kernels

    if kind not in ("lmi", "rfl", "pid"):
        raise ConfigError(f"simulate_lti_batch: kind expected 'lmi', 'rfl' or 'pid', got {kind!r}")
    if isinstance(gains_doc, Controller):
        ctrl = gains_doc
        if ctrl.kind != kind:
            raise ConfigError(f"simulate_lti_batch: controller is {ctrl.kind!r}, kind={kind!r}")
    else:
        doc = gains_doc
        if substeps is not None and kind == "rfl":
            doc = {**gains_doc, "rfl": {**gains_doc["rfl"], "observer": {
                **gains_doc["rfl"]["observer"], "substeps": int(substeps)}}}
        ctrl = Controller.from_design(doc, kind=kind)
    if dt is None:
        dt = ctrl.dt
    if not math.isclose(dt, ctrl.dt, rel_tol=1e-12):
        raise ConfigError(f"simulate_lti_batch: dt={dt} differs from the gains' dt={ctrl.dt}")
    A, B, C = discrete_plants(plants, dt)
    S, n = A.shape[0], A.shape[1]
    N = int(round(t_final / dt))
    if N < 1:
        raise ConfigError(f"simulate_lti_batch: t_final={t_final} shorter than dt={dt}")
    dout = np.broadcast_to(_rows(output_disturbance, S, N, "output_disturbance"), (S, N))
    din = np.broadcast_to(_rows(input_disturbance, S, N, "input_disturbance"), (S, N))
    ref = np.broadcast_to(_rows(reference, S, N, "reference", ctrl.y0), (S, N))
    nz = (np.zeros((0, N)) if noise is None
          else np.broadcast_to(_rows(noise, S, N, "noise"), (S, N)))
    X0 = np.zeros((S, n))
    if x0 is not None:
        x0a = np.asarray(x0, dtype=float)
        x0a = x0a.reshape(1, -1) if x0a.ndim == 1 else x0a
        if x0a.ndim != 2 or x0a.shape[1] > n or x0a.shape[0] not in (1, S):
            raise DimensionError(f"x0: expected shape ({S}, <= {n}) or (<= {n},), got "
                                 f"{np.shape(x0)}")
        X0[:, :x0a.shape[1]] = x0a
    decimate = max(1, int(decimate))
    Nd = (N + decimate - 1) // decimate
    Y, YM, U, E = (np.empty((S, Nd)) for _ in range(4))
    stats = np.empty((S, kernels.N_STATS))
    faults = np.empty((S, 2), dtype=np.int64)
    p = ctrl.params
    if kind == "lmi":
        nc, nq = p["K"].size, p["nq"]
        lmi_args = (p["F"], p["Gu"], p["Gy"], p["K"], float(p["Kq"]), nq, p["aw"])
        rfl_args = (_NO_MATRIX, _NO_VECTOR, _NO_VECTOR, 1.0, 1, 1, _NO_VECTOR, 1.0)
        pid_args = _NO_PID
        code = kernels.KIND_LMI
    elif kind == "pid":
        nc, nq = 4, 0
        lmi_args = (_NO_MATRIX, _NO_VECTOR, _NO_VECTOR, _NO_VECTOR, 0.0, 0, 0)
        rfl_args = (_NO_MATRIX, _NO_VECTOR, _NO_VECTOR, 1.0, 1, 1, _NO_VECTOR, 1.0)
        pid_args = np.array([p["kp"], p["ki"], p["kd"], p["tf"], p["b"], p["c"], float(p["aw"]), p["tt"]])
        code = kernels.KIND_PID
    else:
        nc, nq = p["order"] + 1, 0
        lmi_args = (_NO_MATRIX, _NO_VECTOR, _NO_VECTOR, _NO_VECTOR, 0.0, 0, 0)
        rfl_args = (p["T"], p["c"], p["g"], p["h"], p["substeps"], p["r"], p["k"], p["inv_b0"])
        pid_args = _NO_PID
        code = kernels.KIND_RFL
    XR = np.empty((S, Nd, n)) if record_states else np.empty((0, 1, 1))
    ZR = np.empty((S, Nd, nc + nq)) if record_states else np.empty((0, 1, 1))
    kernels.batch(code, A, B, C, X0, dout, din, ref, nz, float(noise_std), int(seed), float(dt),
                  decimate, *lmi_args, *rfl_args, pid_args, ctrl.u0, ctrl.y0, ctrl.u_min, ctrl.u_max,
                  ctrl.y_min, ctrl.y_max, nc, Y, YM, U, E, stats, faults, XR, ZR)
    t = np.arange(Nd) * dt * decimate
    return Response(t=t, y=Y, y_meas=YM, u=U, e=E,
                    stats={name: stats[:, i].copy() for i, name in enumerate(kernels.STAT_NAMES)},
                    kind=kind, dt=float(dt), decimate=decimate, fault_code=faults[:, 0].copy(),
                    fault_sample=faults[:, 1].copy(), u0=ctrl.u0, y0=ctrl.y0,
                    x=XR if record_states else None, observer=ZR if record_states else None)


_NO_MATRIX = np.zeros((1, 1))
_NO_VECTOR = np.zeros(1)
_NO_PID = np.zeros(8)


@dataclass(frozen=True)
class LoopResponse:
    """Response of :func:`simulate` (one scenario).

    Attributes
    ----------
    t : ndarray (N,)
    y : ndarray (N, p)
        Plant outputs (noise-free, incl. output disturbance).
    y_meas : ndarray (N, p)
    r : ndarray (N, p)
    u : ndarray (N,)
        Applied input (after saturation), V.
    e : ndarray (N,)
        ``y[:, 0] − r[:, 0]``.
    x : ndarray (N, n)
        Plant state at each sample.
    log : dict of ndarray
        Whatever ``log`` returned per sample (observer estimates, true drift, …).
    """

    t: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    r: np.ndarray
    u: np.ndarray
    e: np.ndarray
    x: np.ndarray
    log: dict


def simulate(plant, controller, *, dt: float, t_final: float, reference=None,
             output_disturbance=None, input_disturbance=None, noise_std: float = 0.0,
             seed: int = 0, u_min: float = -math.inf, u_max: float = math.inf,
             log=None) -> LoopResponse:
    """Interpreted closed loop for any plant with the interface of
    :mod:`designer.simulation.plants` and any controller with ``step(y, r) -> u``.

    Parameters
    ----------
    reference : callable t -> array (p,) or array (N, p) / (N,), optional
        Reference per measured output (default: zeros in ``LoopResponse.r``, and a scalar
        controller is called without a set point, i.e. with its own default). A controller that takes one
        measurement receives ``y[0]`` and ``r[0]``; one that takes a vector (e.g.
        :class:`~designer.control.laws.SmoothTwistingController`) receives the vectors.
    output_disturbance, input_disturbance : array (N,) or callable t -> float, optional
    noise_std : float
        White noise on every measured output (``numpy.random.default_rng(seed)``).
    u_min, u_max : float
        Actuator limit applied by the simulator (in addition to the controller's own).
    log : callable (t, plant, controller, u) -> dict of float, optional
        Called after each controller step.
    """
    N = int(round(t_final / dt))
    t = np.arange(N) * dt
    rng = np.random.default_rng(seed)

    def _series(x, name):
        if x is None:
            return np.zeros(N)
        if callable(x):
            return np.array([x(tk) for tk in t], dtype=float)
        a = np.asarray(x, dtype=float).reshape(-1)
        if a.size != N:
            raise DimensionError(f"{name}: expected {N} samples, got {a.size}")
        return a

    dout = _series(output_disturbance, "output_disturbance")
    din = _series(input_disturbance, "input_disturbance")
    plant.reset()
    controller.reset()
    p = np.atleast_1d(plant.output(0.0, 0.0)).size
    if reference is None:
        R = np.zeros((N, p))
    elif callable(reference):
        R = np.array([np.broadcast_to(np.atleast_1d(reference(tk)), (p,)) for tk in t], float)
    else:
        R = np.asarray(reference, dtype=float).reshape(N, -1)
        if R.shape[1] != p:
            R = np.hstack([R, np.zeros((N, p - R.shape[1]))])
    vector_ctrl = bool(getattr(controller, "vector_measurement", False))
    Y = np.empty((N, p))
    YM = np.empty((N, p))
    U = np.empty(N)
    X = np.empty((N, plant.x.size))
    logs = {}
    u_prev = 0.0
    for k in range(N):
        y = np.atleast_1d(plant.output(u_prev, t[k])).astype(float)
        y = y.copy()
        y[0] += dout[k]
        ym = y + (noise_std * rng.standard_normal(p) if noise_std > 0 else 0.0)
        X[k] = plant.x
        if vector_ctrl:
            u = controller.step(ym, R[k])
        elif reference is None:  # the controller's own default set point (its operating point)
            u = controller.step(ym[0])
        else:
            u = controller.step(ym[0], R[k, 0])
        u = min(max(float(u), u_min), u_max)
        Y[k], YM[k], U[k] = y, ym, u
        if log is not None:
            for key, val in log(t[k], plant, controller, u).items():
                logs.setdefault(key, np.empty(N))[k] = val
        plant.advance(u + din[k], dt, t[k])
        u_prev = u
    return LoopResponse(t=t, y=Y, y_meas=YM, r=R, u=U, e=Y[:, 0] - R[:, 0], x=X, log=logs)


def simulate_smooth_twisting_lti(plant, controller, *, dt: float, t_final: float,
                                 reference) -> LoopResponse:
    """Compiled loop of :class:`~designer.control.laws.SmoothTwistingController` on a
    (piecewise) LTI plant with two measured outputs ``[y, y']`` (e.g. the DC motor's speed
    and acceleration, :func:`~designer.simulation.plants.dc_motor`).

    The arithmetic is the controller's (observer kernel compiled from
    :mod:`designer.runtime`, eq. 3.3.5 law), the plant is advanced exactly (ZOH); same
    timing as :func:`simulate`. ``log["f_hat"]`` holds the drift estimate and
    ``log["sigma1_hat"]`` the estimate of σ1 at each sample.

    Parameters
    ----------
    plant : designer.simulation.plants.LTIPlant
        Its ``schedule`` (parameter changes) is honoured; outputs 0 and 1 must be y, y'.
    controller : SmoothTwistingController
    reference : array (N, 2) or callable t -> (r, r')
        Reference and its derivative at the samples.
    """
    from designer.simulation import kernels

    N = int(round(t_final / dt))
    t = np.arange(N) * dt
    if callable(reference):
        R = np.array([np.asarray(reference(tk), dtype=float)[:2] for tk in t])
    else:
        R = np.ascontiguousarray(np.asarray(reference, dtype=float).reshape(N, 2))
    segs = plant.segments
    starts = np.array([0] + [int(np.ceil(t0 / dt - 1e-9)) for t0, _ in segs[1:]], dtype=np.int64)
    Ads, Bds = zoh_batch(np.array([np.asarray(s.A, float) for _, s in segs]),
                         np.array([np.asarray(s.B, float) for _, s in segs]), dt)
    Ads, Bds = np.ascontiguousarray(Ads), np.ascontiguousarray(Bds[:, :, 0])
    Cs = np.array([np.asarray(s.C, dtype=float)[:2] for _, s in segs])
    obs = controller.observer
    n = plant.x0.size
    X = np.empty((N, n))
    U = np.empty(N)
    Z = np.empty((N, obs.order + 1))
    kernels.sosm_lti_loop(Ads, Bds, starts, Cs, plant.x0.astype(float), R,
                          float(dt), obs._T, obs._c, obs._g, obs._h, obs.substeps,
                          controller.b, controller.k1, controller.k2, controller.p,
                          max(controller.u_min, -1e300), min(controller.u_max, 1e300), X, U, Z)
    seg_of = np.searchsorted(starts, np.arange(N), side="right") - 1
    Y = np.einsum("kij,kj->ki", Cs[seg_of], X)
    return LoopResponse(t=t, y=Y, y_meas=Y.copy(), r=R, u=U, e=Y[:, 0] - R[:, 0], x=X,
                        log={"f_hat": Z[:, 1].copy(), "sigma1_hat": Z[:, 0].copy()})
