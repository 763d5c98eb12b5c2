"""Tests of the deployable controller (designer.runtime)."""

import json
import subprocess
import sys

import control
import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from designer.runtime import (
    Controller,
    expm,
    hosm_advance,
    hosm_injection_gains,
    hosm_matrices,
    lmi_observer_zoh,
    recursive_to_nonrecursive,
)
from designer.simulation.closed_loop import simulate_lti_batch
from designer.simulation.plants import zoh
from identification.continuous import arx_to_discrete_tf, controllable_canonical, tustin_d2c
from identification.errors import ConfigError

#: Replay / compiled-vs-interpreted agreement required by the brief.
AGREE_TOL = 1e-12
#: Levant's non-recursive gains are printed to 3 significant digits.
GAIN_PRINT_RTOL = 5e-3
#: scipy expm vs our Taylor scaling-and-squaring.
EXPM_RTOL = 1e-12

NO_PAYLOAD = ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0])  # thesis Table C.1
DT = 0.01


def _platform():
    a, b = NO_PAYLOAD
    return controllable_canonical(tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)))


def _lmi_doc(sys, dt=DT):
    """An output-feedback design by pole placement (stands in for the LMI result)."""
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    K = -control.place(A, B, [-6, -7, -8])  # u = K x
    L = control.place(A.T, C.T, [-20, -22, -24]).T
    Phi, Gamma = lmi_observer_zoh(A, B, C, D, L, dt)
    return {"dt": dt, "actuator": {"u_min": -10.0, "u_max": 10.0},
            "lmi": {"certified": True, "K": K.tolist(), "bounds": {},
                    "observer": {"L": L.tolist(), "A": A.tolist(), "B": B.tolist(),
                                 "C": C.tolist(), "D": D.tolist(), "Phi": Phi.tolist(),
                                 "Gamma": Gamma.tolist(), "discretization": "zoh"}}}


def _rfl_doc(dt=DT, **kw):
    sec = {"relative_degree": 1, "b0": -0.6, "k": [8.0],
           "observer": {"order": 3, "lambda": [3.0, 4.16, 3.06, 1.1], "L": 50.0,
                        "discretization": "taylor", "substeps": 1}}
    sec["observer"].update(kw)
    return {"dt": dt, "actuator": {"u_min": -10.0, "u_max": 10.0}, "rfl": sec}


def test_import_is_pure_numpy():
    code = ("import sys, designer.runtime; bad = [m for m in ('cvxpy', 'numba', 'scipy', "
            "'control') if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("recursive, expected", [
    ([1.1, 1.5], [1.5, 1.1]),                      # Levant 2003, m = 1
    ([1.1, 1.5, 2.0], [2.0, 2.12, 1.1]),            # issue 4 / Levant 2005, m = 2
    ([1.1, 1.5, 2.0, 3.0], [3.0, 4.16, 3.06, 1.1]),  # issue 4 / Levant 2005, m = 3
    ([1.1, 1.5, 2.0, 3.0, 5.0], [5.0, 10.03, 9.30, 4.57, 1.1]),  # Levant 2005, m = 4
])
def test_recursive_to_nonrecursive_matches_levant(recursive, expected):
    np.testing.assert_allclose(recursive_to_nonrecursive(recursive), expected,
                               rtol=GAIN_PRINT_RTOL)


@pytest.mark.parametrize("order, r", [(1, 1), (2, 1), (3, 1), (3, 2), (3, 3), (4, 2)])
def test_taylor_matrices_are_exact_chain_zoh(order, r):
    """T = expm(hN) and c = ∫ expm(Nτ) dτ b0 e_r (reference: scipy expm on the augmented
    matrix)."""
    b0, dt, sub = -0.7, 0.02, 2
    T, c = hosm_matrices(order, r, b0, dt, sub, "taylor")
    n1 = order + 1
    N = np.eye(n1, k=1)
    Bv = np.zeros((n1, 1))
    Bv[r - 1] = b0
    Ad, Bd = zoh(N, Bv, dt / sub)
    np.testing.assert_allclose(T, Ad, rtol=EXPM_RTOL, atol=1e-15)
    np.testing.assert_allclose(c, Bd[:, 0], rtol=EXPM_RTOL, atol=1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expm_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(5, 5)) * (seed + 1) * 3
    np.testing.assert_allclose(expm(M), scipy_expm(M), rtol=1e-11, atol=1e-11)


def test_lmi_observer_zoh_matches_python_control():
    sys = _platform()
    doc = _lmi_doc(sys)
    ob = doc["lmi"]["observer"]
    A, B, C, D, L = (np.asarray(ob[k]) for k in ("A", "B", "C", "D", "L"))
    obs = control.ss(A - L @ C, np.hstack([B - L @ D, L]), np.eye(3), np.zeros((3, 2)))
    ref = control.c2d(obs, DT, method="zoh")
    Phi, Gamma = lmi_observer_zoh(A, B, C, D, L, DT)
    np.testing.assert_allclose(Phi, ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Gamma, ref.B, rtol=1e-10, atol=1e-12)


def _interpreted_loop(sys, ctrl, d_out, noise):
    """Plant ZOH (scipy) + the runtime stepping in plain Python (timing of kernels.py)."""
    Ad, Bd = zoh(sys.A, sys.B, ctrl.dt)
    C = np.asarray(sys.C)[0]
    D = float(np.asarray(sys.D)[0, 0])
    x = np.zeros(Ad.shape[0])
    ctrl.reset()
    u_prev, us = 0.0, []
    for k in range(d_out.size):
        y = C @ x + D * u_prev + d_out[k]
        u = ctrl.step(y + noise[k])
        us.append(u)
        x = Ad @ x + Bd[:, 0] * u
        u_prev = u
    return np.array(us)


@pytest.mark.parametrize("kind", ["lmi", "rfl"])
def test_interpreted_runtime_agrees_with_compiled_simulator(kind):
    sys = _platform()
    doc = _lmi_doc(sys) if kind == "lmi" else _rfl_doc()
    N = 2000
    t = np.arange(N) * DT
    d = 5.0 * np.sin(2 * np.pi * 0.055 * t) + 2.0 * (t > 5)
    noise = np.random.default_rng(7).normal(scale=0.01, size=N)
    resp = simulate_lti_batch([sys], doc, kind=kind, t_final=N * DT, output_disturbance=d,
                              noise=noise)
    u_ref = _interpreted_loop(sys, Controller.from_dict(doc, kind=kind), d, noise)
    assert np.max(np.abs(resp.u[0])) > 0.1  # the loop actually does something
    np.testing.assert_allclose(resp.u[0], u_ref, rtol=0, atol=AGREE_TOL)


@pytest.mark.parametrize("kind", ["lmi", "rfl"])
def test_replay_reproduces_recorded_control(tmp_path, kind):
    sys = _platform()
    doc = _lmi_doc(sys) if kind == "lmi" else _rfl_doc(substeps=2)
    N = 1500
    t = np.arange(N) * DT
    resp = simulate_lti_batch([sys, sys], doc, kind=kind, t_final=N * DT,
                              output_disturbance=3.0 * (t > 1.0), noise_std=0.02, seed=3)
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(doc))
    ctrl = Controller.from_json(path, kind=kind)
    for s in range(2):
        ctrl.reset()
        u = ctrl.run(resp.y_meas[s])
        np.testing.assert_allclose(u, resp.u[s], rtol=0, atol=AGREE_TOL)


def test_saturated_input_feeds_the_observer():
    doc = _rfl_doc()
    doc["actuator"] = {"u_min": -0.5, "u_max": 0.5}
    ctrl = Controller.from_dict(doc, kind="rfl")
    p = ctrl.params
    z = np.zeros(4)
    for y in np.linspace(0, 3, 50):
        u = ctrl.step(y)
        assert -0.5 <= u <= 0.5
        u_expected = np.clip(-(z[1] + 8.0 * z[0]) / -0.6, -0.5, 0.5)
        assert u == pytest.approx(u_expected, abs=AGREE_TOL)
        hosm_advance(z, y, u_expected, p["T"], p["c"], p["g"], p["h"], 1)
        np.testing.assert_allclose(ctrl.state, z, atol=AGREE_TOL)
    assert u == 0.5 or u == -0.5


def test_recursive_lambda_form_is_converted():
    thesis = [10.0, 20.0, 40.0, 10.0]  # eq. 5.7.2, thesis order
    a = Controller.from_dict(_rfl_doc(**{"lambda": thesis, "lambda_form": "recursive"}),
                             kind="rfl")
    b = Controller.from_dict(_rfl_doc(**{"lambda": recursive_to_nonrecursive(thesis).tolist()}),
                             kind="rfl")
    np.testing.assert_allclose(a.params["g"], b.params["g"])
    np.testing.assert_allclose(a.params["g"], hosm_injection_gains(
        [10.0, 40 * 10 ** (2 / 3), 20 * (40 * 10 ** (2 / 3)) ** 0.5, 10.0], 50.0))


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("dt"), "dt"),
    (lambda d: d["rfl"].pop("b0"), "rfl.b0"),
    (lambda d: d["rfl"].__setitem__("k", [1.0, 2.0]), "rfl.k"),
    (lambda d: d["rfl"].__setitem__("k", None), "rfl.k"),
    (lambda d: d["rfl"]["observer"].__setitem__("L", -1.0), "rfl.observer.L"),
    (lambda d: d["rfl"]["observer"].__setitem__("lambda", [1.0, 2.0]), "rfl.observer.lambda"),
    (lambda d: d["rfl"]["observer"].__setitem__("discretization", "rk4"),
     "rfl.observer.discretization"),
    (lambda d: d["rfl"]["observer"].__setitem__("order", 0), "rfl.observer.order"),
    (lambda d: d.__setitem__("actuator", {"u_min": 1.0, "u_max": -1.0}), "actuator.u_min"),
])
def test_bad_rfl_documents_name_the_field(mutate, field):
    doc = _rfl_doc()
    mutate(doc)
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        Controller.from_dict(doc, kind="rfl")


def test_null_lmi_gain_is_refused():
    doc = _lmi_doc(_platform())
    doc["lmi"]["K"] = None  # the schema allows null when no LMI design exists
    with pytest.raises(ConfigError, match=r"lmi\.K"):
        Controller.from_dict(doc, kind="lmi")


def test_inconsistent_phi_is_refused():
    doc = _lmi_doc(_platform())
    doc["lmi"]["observer"]["Phi"][0][0] += 1e-3
    with pytest.raises(ConfigError, match=r"lmi\.observer\.Phi"):
        Controller.from_dict(doc, kind="lmi")


def test_phi_gamma_computed_when_absent():
    doc = _lmi_doc(_platform())
    full = Controller.from_dict(doc, kind="lmi")
    del doc["lmi"]["observer"]["Phi"], doc["lmi"]["observer"]["Gamma"]
    derived = Controller.from_dict(doc, kind="lmi")
    np.testing.assert_allclose(derived.params["Phi"], full.params["Phi"], atol=1e-14)
    assert derived.certified is True


def test_bad_json_file(tmp_path):
    p = tmp_path / "gains.json"
    p.write_text("{not json")
    with pytest.raises(ConfigError, match="gains.json"):
        Controller.from_json(p, kind="rfl")
    with pytest.raises(ConfigError, match="missing.json"):
        Controller.from_json(tmp_path / "missing.json", kind="rfl")


def test_non_finite_measurement_is_refused():
    ctrl = Controller.from_dict(_rfl_doc(), kind="rfl")
    with pytest.raises(ValueError, match="not finite"):
        ctrl.step(float("nan"))


def test_diverged_scenarios_are_flagged():
    """An unstable loop (b0 with the wrong sign) must show up in Response.diverged."""
    sys = _platform()
    doc = _rfl_doc()
    doc["rfl"]["b0"] = 0.6  # sign flipped: positive feedback
    doc["actuator"] = {"u_min": -1e12, "u_max": 1e12}
    resp = simulate_lti_batch([sys], doc, kind="rfl", t_final=200.0,
                              output_disturbance=np.ones(20000))
    assert resp.diverged[0]
