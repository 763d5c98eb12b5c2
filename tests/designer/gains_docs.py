"""Gains documents (schema version 2) for the runtime, deploy and simulator tests.

The LMI controllers here are designed by pole placement (``scipy.signal.place_poles``), a
stand-in for the LMI result that is independent of the code under test.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.signal import place_poles

from designer.control import deploy
from designer.control.laws import chain_gains, rfl_section
from identification.continuous import arx_to_discrete_tf, controllable_canonical, tustin_d2c
from identification.sampled import SampledModel

NO_PAYLOAD = ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0])  # thesis Table C.1
DT = 0.01
#: Operating point and asymmetric limits of the test documents (absolute units).
U0, Y0 = 1.5, 3.0
U_MIN, U_MAX = -2.0, 8.0
Y_MIN, Y_MAX = -200.0, 200.0


def platform():
    """The thesis's no-payload model, continuous (Tustin), controllable canonical form."""
    a, b = NO_PAYLOAD
    return controllable_canonical(tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)))


def matrices(sys):
    return tuple(np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))


def continuous_design(sys, dt=DT, *, integrator=False, sf_poles=(-6, -7, -8, -5),
                      obs_poles=(-20, -22, -24)):
    """(section, pieces): continuous state feedback (+ integrator) and observer by placement."""
    A, B, C, D = matrices(sys)
    n = A.shape[0]
    if integrator:
        Aa, Ba, _, _ = deploy.augment_integrator_continuous(A, B, C, D)
        Ka = -place_poles(Aa, Ba, sf_poles[: n + 1]).gain_matrix
        K, Kq = Ka[:, :n], float(Ka[0, n])
    else:
        K, Kq = -place_poles(A, B, sf_poles[:n]).gain_matrix, None
    L = place_poles(A.T, C.T, obs_poles[:n]).gain_matrix.T
    sec = deploy.continuous_controller(A, B, C, D, L, K, dt, Kq=Kq)
    return sec, {"A": A, "B": B, "C": C, "D": D, "K": K, "Kq": Kq, "L": L}


def discrete_design(model: SampledModel, *, integrator=True, sf_poles_s=None, obs_poles_s=None,
                    anti_windup="conditional"):
    """(section, pieces): discrete design on the augmented SampledModel by placement of the
    z-images of s-plane poles."""
    Aa, Ba, Ca = model.augmented()
    N, n, dt = Aa.shape[0], model.n, model.dt
    if integrator:
        Ai, Bi, _ = deploy.augment_integrator_discrete(Aa, Ba, Ca, dt)
    else:
        Ai, Bi = Aa, Ba
    ns = Ai.shape[0]
    sf = np.asarray(sf_poles_s if sf_poles_s is not None else -3.0 - 0.5 * np.arange(ns))
    ob = np.asarray(obs_poles_s if obs_poles_s is not None else -15.0 - 2.0 * np.arange(n))
    Kall = -place_poles(Ai, Bi, np.exp(sf[:ns] * dt)).gain_matrix
    L = place_poles(model.Phi.T, model.H.T, np.exp(ob[:n] * dt)).gain_matrix.T
    K, Kq = (Kall[:, :N], float(Kall[0, N])) if integrator else (Kall, None)
    sec = deploy.discrete_controller(model, L, K, Kq=Kq, anti_windup=anti_windup)
    return sec, {"Ai": Ai, "Bi": Bi, "Kall": Kall, "L": L, "K": K, "Kq": Kq}


def rfl_design(**observer):
    sec = rfl_section(relative_degree=1, b0=-0.6, k=chain_gains([-8.0]), order=3, L=50.0)
    sec["observer"].update(observer)
    sec["status"] = "uncertified"
    return sec


def document(lmi_controller=None, rfl=None, *, dt=DT, u0=U0, y0=Y0, u_lim=(U_MIN, U_MAX),
             y_lim=(Y_MIN, Y_MAX), lmi_status="certified", verdict=(True, True), seal=True):
    """A complete v2 gains document (sealed unless ``seal=False``)."""
    if lmi_controller is None:
        lmi_controller = continuous_design(platform(), dt)[0]
    doc = {
        "dt": dt,
        "units": {"input": "V", "output": "deg", "time": "s"},
        "operating_point": {"u0": u0, "y0": y0, "rule": "test"},
        "actuator": {"u_min": u_lim[0], "u_max": u_lim[1]},
        "sensor": {"y_min": y_lim[0], "y_max": y_lim[1]},
        "plant_basis": {"description": "controllable canonical form (test)"},
        "lmi": {"status": lmi_status, "domain": "continuous",
                "stages": {"synthesis": lmi_status, "observer": "certified", "deployed_loop": None},
                "bounds": {"synthesis": {"hinf": None, "h2": None}, "deployed": {"hinf": None, "h2": None}},
                "controller": lmi_controller},
        "rfl": rfl if rfl is not None else rfl_design(),
        "verdict": {"lmi": {"pass": verdict[0], "failed": [], "worst": None},
                    "rfl": {"pass": verdict[1], "failed": [], "worst": None}},
        "certificate": {"lmi": None, "rfl": None},
        "provenance": {"tool_version": "test", "created": "2024-01-01T00:00:00+00:00",
                       "config": {}, "recordings": []},
    }
    return deploy.seal_gains(doc) if seal else doc


def resealed(doc, mutate):
    """A deep copy of ``doc`` changed by ``mutate(doc)`` with a matching checksum (kept as is
    when the change makes the document non-JSON, e.g. a float NaN)."""
    from designer.runtime import gains_checksum
    from identification.errors import ConfigError

    d = copy.deepcopy(doc)
    mutate(d)
    try:
        d["checksum"] = {"algorithm": "sha256", "value": gains_checksum(d)}
    except ConfigError:
        pass
    return d
