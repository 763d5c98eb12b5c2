"""The deployable LMI controller: ``gains.json`` ``lmi.controller`` from design pieces, and the
exact linear model of what the runtime executes.

Every design domain maps to the one generic form that :mod:`designer.runtime` executes
(deviation variables ``du = u − u0``, ``dy = y − y0``, ``e = y − r``)::

    du[k]   = K xi[k] + Kq q[k]                       (then clipped to the actuator limits)
    xi[k+1] = F xi[k] + Gu du[k] + Gy dy[k]
    q[k+1]  = q[k] + dt e[k]                          (frozen by the anti-windup)

* **Discrete domain** (:func:`discrete_controller`): the plant is an
  :class:`identification.sampled.SampledModel` (``x[k+1] = Phi x + Gamma [u[k] … u[k−m]]``,
  ``y[k] = H x + J [u[k] … u[k−m]]``, ``J[0] = 0``). The controller knows its own past
  commands, so the observer (gain ``L``, n × 1, designed on ``(Phi, H)``) estimates only the
  delay-free state and ``xi = [x̂; du[k−1]; …; du[k−m]]``::

      F  = [[Phi − L H, Gamma[:, 1:] − L J[1:]], [0, shift]]
      Gu = [Gamma[:, 0]; 1; 0 …],   Gy = [L; 0],   K = [Kx, Km]

  where ``shift`` moves ``du[k−j]`` to ``du[k−j−1]``. The state feedback ``[Kx, Km, Kq]`` is
  designed on the augmented plant ``[x; u[k−1..k−m]; q]`` (:func:`augment_integrator_discrete`).
  This is the predictor observer of the augmented model ``SampledModel.augmented()`` with gain
  ``[L; 0]``, so the separation principle holds exactly on the nominal plant.
* **Continuous domain** (:func:`continuous_controller`): the continuous observer
  ``x̂' = A x̂ + B u + L (y − C x̂ − D u)`` discretized by ZOH with the input-memory timing
  (:func:`designer.runtime.lmi_observer_zoh` with ``input_memory=True``): ``xi = [x̂; du[k−1]]``,
  ``K = [Kc, 0]``; the continuous integrator ``q' = e`` of the design becomes
  ``q ← q + dt e``. A continuous observer driven by samples held over a period is *not* an
  exact discrete observer of the sampled plant: the loop poles approach the design's
  (sampled state feedback ∪ ``exp(eig(A − L C) dt)``) only as ``dt → 0``; the deployed loop
  is certified on its own (:func:`closed_loop_matrix`).

The linear model of the deployed controller (saturation-free, anti-windup inactive) is
:func:`controller_state_space`; the discrete closed loop with a strictly proper sampled plant
is :func:`closed_loop_matrix` / :func:`closed_loop_system`.
"""

from __future__ import annotations

import numpy as np

from designer.runtime import (
    ANTI_WINDUP,
    SCHEMA_VERSION,
    gains_checksum,
    lmi_observer_zoh,
)
from identification.errors import ConfigError, DimensionError

__all__ = [
    "discrete_controller",
    "continuous_controller",
    "observer_form_controller",
    "augment_integrator_discrete",
    "augment_integrator_continuous",
    "controller_state_space",
    "closed_loop_matrix",
    "closed_loop_system",
    "seal_gains",
]


def _mat(x, shape, name) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    try:
        a = a.reshape(shape)
    except ValueError:
        raise DimensionError(f"{name}: expected shape {shape}, got {np.shape(x)}") from None
    if not np.all(np.isfinite(a)):
        raise DimensionError(f"{name}: non-finite entries")
    return a


def _section(F, Gu, Gy, K, Kq, anti_windup) -> dict:
    if anti_windup not in ANTI_WINDUP:
        raise ConfigError(f"anti_windup: expected one of {ANTI_WINDUP}, got {anti_windup!r}")
    N = F.shape[0]
    integrator = None
    if Kq is not None:
        kq = float(np.asarray(Kq, dtype=float).reshape(-1)[0]) if np.size(Kq) == 1 else None
        if kq is None or not np.isfinite(kq):
            raise DimensionError(f"Kq: expected one finite number, got {Kq!r}")
        integrator = {"Kq": kq}
    return {"F": F.tolist(), "Gu": Gu.reshape(N, 1).tolist(), "Gy": Gy.reshape(N, 1).tolist(),
            "K": K.reshape(1, N).tolist(), "integrator": integrator, "anti_windup": anti_windup}


def discrete_controller(model, L, K, *, Kq=None, anti_windup: str = "conditional") -> dict:
    """``lmi.controller`` for a design in the discrete domain.

    Parameters
    ----------
    model : identification.sampled.SampledModel
        The (nominal) plant at the controller dt, in the design basis: ``Phi (n, n)``,
        ``Gamma (n, m+1)``, ``H (1, n)``, ``J (1, m+1)``.
    L : array_like, shape (n, 1)
        Observer gain on ``(Phi, H)`` (predictor form: ``Phi − L H`` stable).
    K : array_like, shape (1, n + m)
        State feedback on ``[x; u[k−1]; …; u[k−m]]`` (deviation units, ``du = K X``).
    Kq : float, optional
        Gain on the output-error integrator ``q[k+1] = q[k] + dt (y[k] − r)``; None: no
        integrator.
    anti_windup : {"conditional", "none"}

    Returns
    -------
    dict
        ``{F, Gu, Gy, K, integrator: {Kq} | None, anti_windup}`` as JSON lists,
        ``N = n + m`` controller states.
    """
    n, m = model.n, model.memory
    N = n + m
    L = _mat(L, (n, 1), "L")
    K = _mat(K, (1, N), "K")
    Phi, Gamma, H, J = model.Phi, model.Gamma, model.H, model.J
    F = np.zeros((N, N))
    F[:n, :n] = Phi - L @ H
    F[:n, n:] = Gamma[:, 1:] - L @ J[:, 1:]
    for j in range(1, m):
        F[n + j, n + j - 1] = 1.0
    Gu = np.zeros(N)
    Gu[:n] = Gamma[:, 0]
    if m:
        Gu[n] = 1.0
    Gy = np.zeros(N)
    Gy[:n] = L[:, 0]
    return _section(F, Gu, Gy, K, Kq, anti_windup)


def continuous_controller(A, B, C, D, L, K, dt: float, *, Kq=None,
                          anti_windup: str = "conditional") -> dict:
    """``lmi.controller`` for a design in the continuous domain.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, 1), (1, n), (1, 1)
        Observer model (continuous, design basis).
    L : array_like, shape (n, 1)
        Continuous observer gain (``A − L C`` Hurwitz).
    K : array_like, shape (1, n)
        Continuous state feedback ``du = K x`` (+ ``Kq q`` with ``q' = y − r``).
    dt : float
        Controller sample time, s.
    Kq : float, optional
        Integrator gain; None: no integrator.
    anti_windup : {"conditional", "none"}

    Returns
    -------
    dict
        As :func:`discrete_controller`, ``N = n + 1`` (``xi = [x̂; du[k−1]]``).
    """
    A = _mat(A, np.shape(A), "A")
    n = A.shape[0]
    K = _mat(K, (1, n), "K")
    Phi, Gamma = lmi_observer_zoh(A, _mat(B, (n, 1), "B"), _mat(C, (1, n), "C"),
                                  _mat(D, (1, 1), "D"), _mat(L, (n, 1), "L"), dt,
                                  input_memory=True)
    Kxi = np.hstack([K, np.zeros((1, 1))])
    return _section(Phi, Gamma[:, 0], Gamma[:, 1], Kxi, Kq, anti_windup)


def observer_form_controller(Phi, Gamma, K, *, Kq=None, anti_windup: str = "conditional") -> dict:
    """``lmi.controller`` of a discrete observer ``z ← Phi z + Gamma [du; dy]`` with the law
    ``du = K z`` (e.g. an extended state observer): ``F = Phi``, ``Gu, Gy`` the columns of
    ``Gamma``."""
    Phi = _mat(Phi, np.shape(Phi), "Phi")
    N = Phi.shape[0]
    Gamma = _mat(Gamma, (N, 2), "Gamma")
    return _section(Phi, Gamma[:, 0], Gamma[:, 1], _mat(K, (1, N), "K"), Kq, anti_windup)


def augment_integrator_discrete(A, B, C, dt: float):
    """Plant ``(A, B, C)`` (strictly proper, at dt) with the runtime's integrator
    ``q[k+1] = q[k] + dt C X[k]`` (set point 0): state ``[X; q]``.

    Returns
    -------
    Aa (N+1, N+1), Ba (N+1, 1), Ca (1, N+1) : ndarray
    """
    A = _mat(A, np.shape(A), "A")
    N = A.shape[0]
    B, C = _mat(B, (N, 1), "B"), _mat(C, (1, N), "C")
    Aa = np.block([[A, np.zeros((N, 1))], [dt * C, np.ones((1, 1))]])
    return Aa, np.vstack([B, [[0.0]]]), np.hstack([C, [[0.0]]])


def augment_integrator_continuous(A, B, C, D):
    """Continuous plant with the integrator ``q' = C x + D u`` (set point 0): state ``[x; q]``.

    Returns
    -------
    Aa (n+1, n+1), Ba (n+1, 1), Ca (1, n+1), Da (1, 1) : ndarray
    """
    A = _mat(A, np.shape(A), "A")
    n = A.shape[0]
    B, C, D = _mat(B, (n, 1), "B"), _mat(C, (1, n), "C"), _mat(D, (1, 1), "D")
    Aa = np.block([[A, np.zeros((n, 1))], [C, np.zeros((1, 1))]])
    return Aa, np.vstack([B, D]), np.hstack([C, [[0.0]]]), D


def _parts(section: dict):
    try:
        F = np.asarray(section["F"], dtype=float)
        N = F.shape[0]
        Gu = np.asarray(section["Gu"], dtype=float).reshape(N, 1)
        Gy = np.asarray(section["Gy"], dtype=float).reshape(N, 1)
        K = np.asarray(section["K"], dtype=float).reshape(1, N)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise DimensionError(f"lmi.controller: expected F (N, N), Gu (N, 1), Gy (N, 1), K (1, N) "
                             f"({exc})") from None
    integ = section.get("integrator")
    Kq = None if integ is None else float(integ["Kq"])
    return F, Gu, Gy, K, Kq


def controller_state_space(section: dict, dt: float):
    """Linear model of the deployed controller from ``(dy, dr)`` to ``du`` (saturation-free,
    anti-windup inactive), deviation units: ``dr = r − y0``.

    With the integrator the state is ``[xi; q]``::

        Ac = [[F + Gu K, Gu Kq], [0, 1]],  By = [Gy; dt],  Br = [0; −dt],  Cc = [K, Kq]

    without it ``Ac = F + Gu K``, ``By = Gy``, ``Br = 0``, ``Cc = K``; ``Dy = 0`` (strictly
    proper: u[k] uses the state before the sample's update).

    Returns
    -------
    Ac (Nc, Nc), By (Nc, 1), Br (Nc, 1), Cc (1, Nc), Dy (1, 1) : ndarray
    """
    F, Gu, Gy, K, Kq = _parts(section)
    N = F.shape[0]
    if Kq is None:
        return F + Gu @ K, Gy.copy(), np.zeros((N, 1)), K.copy(), np.zeros((1, 1))
    Ac = np.block([[F + Gu @ K, Gu * Kq], [np.zeros((1, N)), np.ones((1, 1))]])
    By = np.vstack([Gy, [[dt]]])
    Br = np.vstack([np.zeros((N, 1)), [[-dt]]])
    Cc = np.hstack([K, [[Kq]]])
    return Ac, By, Br, Cc, np.zeros((1, 1))


def _plant_and_dt(plant, dt):
    from identification.sampled import SampledModel

    if isinstance(plant, SampledModel):
        if dt is not None and not np.isclose(dt, plant.dt, rtol=1e-12, atol=0):
            raise ConfigError(f"closed loop: dt={dt} differs from the plant's dt={plant.dt}")
        return plant.augmented(), plant.dt
    try:
        A, B, C = plant
    except (TypeError, ValueError):
        raise DimensionError("closed loop: plant expected a SampledModel or a strictly proper "
                             "triple (A, B, C)") from None
    A = _mat(A, np.shape(A), "plant A")
    N = A.shape[0]
    return (A, _mat(B, (N, 1), "plant B"), _mat(C, (1, N), "plant C")), dt


def closed_loop_system(plant, section: dict, dt: float | None = None):
    """The discrete closed loop of a strictly proper sampled plant and the deployed controller.

    State ``[x; xi; q]`` (plant, controller, integrator when present); inputs
    ``[d_in, d_out, dr]`` (load disturbance at the plant input, actuator units; output
    disturbance, sensor units; set point deviation ``r − y0``); outputs ``[e, du]``::

        x+ = A x + B (du + d_in),   y − y0 = C x + d_out,   e = y − r

    Parameters
    ----------
    plant : SampledModel or (A (N, N), B (N, 1), C (1, N))
        At the controller dt (e.g. ``SampledModel.augmented()``), deviation units.
    section : dict
        ``lmi.controller``.
    dt : float, optional
        Controller sample time; taken from a SampledModel, required with an integrator.

    Returns
    -------
    Acl, Bcl (., 3), Ccl (2, .), Dcl (2, 3) : ndarray
    """
    (A, B, C), dt = _plant_and_dt(plant, dt)
    if section.get("integrator") is not None and dt is None:
        raise ConfigError("closed loop: the controller has an integrator; give dt (or a "
                          "SampledModel, which carries it)")
    Ac, By, Br, Cc, _ = controller_state_space(section, 1.0 if dt is None else dt)
    N, Nc = A.shape[0], Ac.shape[0]
    Acl = np.block([[A, B @ Cc], [By @ C, Ac]])
    Bcl = np.block([[B, np.zeros((N, 1)), np.zeros((N, 1))],
                    [np.zeros((Nc, 1)), By, Br]])
    Ccl = np.block([[C, np.zeros((1, Nc))], [np.zeros((1, N)), Cc]])
    Dcl = np.array([[0.0, 1.0, -1.0], [0.0, 0.0, 0.0]])
    return Acl, Bcl, Ccl, Dcl


def closed_loop_matrix(plant, section: dict, dt: float | None = None) -> np.ndarray:
    """State matrix of :func:`closed_loop_system` (state ``[x; xi; q]``), for the loop
    certificate and the margins.

    Parameters
    ----------
    plant : SampledModel or (A, B, C)
        Strictly proper, at the controller dt.
    section : dict
        ``lmi.controller``.
    dt : float, optional
        Required with an integrator unless ``plant`` is a SampledModel.
    """
    return closed_loop_system(plant, section, dt)[0]


def seal_gains(doc: dict) -> dict:
    """A gains document ready to write: plain JSON (``designer.artifacts.to_jsonable``),
    ``schema_version`` 2 and its ``checksum`` (:func:`designer.runtime.gains_checksum`).

    Any later change of the returned document (or of the file written from it) makes
    :meth:`designer.runtime.Controller.from_json` refuse it.
    """
    from designer.artifacts import to_jsonable

    out = to_jsonable({k: v for k, v in doc.items() if k != "checksum"})
    out["schema_version"] = SCHEMA_VERSION
    out["checksum"] = {"algorithm": "sha256", "value": gains_checksum(out)}
    return out
