"""Tests of the deployable controller (designer.runtime): arithmetic, loading, trust checks,
faults, and a property test that no input sequence makes it emit a bad command."""

import json
import math
import os
import re
import shutil
import subprocess
import sys
import warnings

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm as scipy_expm

from designer.control.deploy import observer_form_controller
from designer.runtime import (
    FAULT_READING_NONFINITE,
    FAULT_READING_RANGE,
    FAULT_SETPOINT_NONFINITE,
    FAULT_SETPOINT_RANGE,
    FAULT_STATE,
    MAX_ABS,
    Controller,
    ControllerFault,
    UnverifiedGainsWarning,
    expm,
    gains_checksum,
    hosm_advance,
    hosm_injection_gains,
    hosm_matrices,
    lmi_observer_zoh,
    recursive_to_nonrecursive,
)
from designer.runtime import lmi_step as lmi_step_py
from designer.runtime import rfl_step as rfl_step_py
from designer.simulation import kernels
from designer.simulation.closed_loop import simulate_lti_batch
from designer.simulation.plants import zoh
from identification.errors import ConfigError, DesignerError
from tests.designer import gains_docs as G
from tests.designer.gains_docs import DT, U0, U_MAX, U_MIN, Y0, Y_MAX, Y_MIN

#: Agreement of one controller step with its closed form (a handful of operations on
#: magnitudes of order 10: ~50 ulp).
AGREE_TOL = 1e-12
#: Unit roundoff of float64.
EPS = np.finfo(float).eps
#: Levant's non-recursive gains are printed to 3 significant digits.
GAIN_PRINT_RTOL = 5e-3
#: scipy expm vs our Taylor scaling-and-squaring.
EXPM_RTOL = 1e-12


@pytest.fixture(scope="module")
def doc():
    return G.document()


# ------------------------------------------------------------------ import purity
def test_import_is_pure_numpy():
    code = ("import sys, designer.runtime; bad = [m for m in ('cvxpy', 'numba', 'scipy', "
            "'control', 'pandas') if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""


def test_runtime_file_runs_alone_without_the_toolchain(tmp_path, doc):
    """designer/runtime.py copied alone to a target (numpy only, the project not importable):
    it loads a sealed file, steps, and raises its own ControllerFault / ConfigError."""
    import designer.runtime as rt

    shutil.copy(rt.__file__, tmp_path / "runtime.py")
    (tmp_path / "gains.json").write_text(json.dumps(doc))
    code = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('identification', 'designer', 'scipy', 'control', 'numba'):
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
sys.path.insert(0, '.')
import runtime
c = runtime.Controller.from_json('gains.json', kind='lmi')
u = c.step(3.1)
names = [k.__name__ for k in runtime.ControllerFault.__mro__]
try:
    c.step(float('nan'))
except runtime.ControllerFault as exc:
    caught = exc.code
try:
    runtime.Controller.from_dict({'dt': True}, kind='lmi')
except ValueError as exc:
    err = type(exc).__name__
print(repr(u), caught, err, 'DesignerError' in names)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env={**os.environ, "PYTHONPATH": ""})
    assert out.returncode == 0, out.stderr
    u, code_, err, is_designer_error = out.stdout.split()
    assert U_MIN <= float(u) <= U_MAX
    assert int(code_) == FAULT_READING_NONFINITE and err == "ConfigError"
    assert is_designer_error == "True"
    assert issubclass(ControllerFault, DesignerError)


# ------------------------------------------------------------------ observer arithmetic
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
    A, B, C, D = G.matrices(G.platform())
    _, pieces = G.continuous_design(G.platform())
    L = pieces["L"]
    obs = control.ss(A - L @ C, np.hstack([B - L @ D, L]), np.eye(3), np.zeros((3, 2)))
    ref = control.c2d(obs, DT, method="zoh")
    Phi, Gamma = lmi_observer_zoh(A, B, C, D, L, DT)
    np.testing.assert_allclose(Phi, ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Gamma, ref.B, rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------ the step, by hand
def test_lmi_step_is_the_contract_formula(doc):
    """u = clip(u0 + K xi + Kq q), xi ← F xi + Gu du + Gy dy, q ← q + dt e (SPEC C),
    evaluated independently with numpy on a random state."""
    sec, _ = G.continuous_design(G.platform(), integrator=True)
    ctrl = Controller.from_dict(G.document(sec), kind="lmi")
    F, Gu, Gy, K = (np.asarray(sec[k]) for k in ("F", "Gu", "Gy", "K"))
    Kq = sec["integrator"]["Kq"]
    rng = np.random.default_rng(4)
    xi, q = np.zeros(F.shape[0]), 0.0
    for _ in range(300):
        y, r = Y0 + rng.normal(scale=0.5), Y0 + rng.normal(scale=0.2)
        v = U0 + (K @ xi)[0] + Kq * q
        u_ref = min(max(v, U_MIN), U_MAX)
        frozen = (v > U_MAX and Kq * (y - r) > 0) or (v < U_MIN and Kq * (y - r) < 0)
        xi = F @ xi + Gu[:, 0] * (u_ref - U0) + Gy[:, 0] * (y - Y0)
        q = q if frozen else q + DT * (y - r)
        assert ctrl.step(y, r) == pytest.approx(u_ref, abs=AGREE_TOL)
    np.testing.assert_allclose(ctrl.state, np.r_[xi, q], rtol=1e-12, atol=1e-12)


def test_saturated_input_feeds_the_rfl_observer():
    """u = clip(u0 + (−f̂ − k ξ̂)/b0) and the observer advances with the applied du."""
    d = G.document(u_lim=(1.0, 2.0))  # u0 = 1.5 inside a narrow band: saturates
    ctrl = Controller.from_dict(d, kind="rfl")
    p = ctrl.params
    z = np.zeros(4)
    sat = 0
    for y in np.linspace(Y0, Y0 + 3, 50):
        u = ctrl.step(y)
        u_expected = np.clip(U0 + (-z[1] - 8.0 * z[0]) / -0.6, 1.0, 2.0)
        assert u == pytest.approx(u_expected, abs=AGREE_TOL)
        sat += u in (1.0, 2.0)
        hosm_advance(z, y - Y0, u_expected - U0, p["T"], p["c"], p["g"], p["h"], 1)
        np.testing.assert_allclose(ctrl.state, z, atol=AGREE_TOL)
    assert sat > 10


def test_recursive_lambda_form_is_converted():
    thesis = [10.0, 20.0, 40.0, 10.0]  # eq. 5.7.2, thesis order
    a = Controller.from_dict(G.document(rfl=G.rfl_design(**{"lambda": thesis,
                                                             "lambda_form": "recursive"})),
                             kind="rfl")
    b = Controller.from_dict(G.document(rfl=G.rfl_design(
        **{"lambda": recursive_to_nonrecursive(thesis).tolist()})), kind="rfl")
    np.testing.assert_allclose(a.params["g"], b.params["g"])
    np.testing.assert_allclose(a.params["g"], hosm_injection_gains(
        [10.0, 40 * 10 ** (2 / 3), 20 * (40 * 10 ** (2 / 3)) ** 0.5, 10.0], 50.0))


# ------------------------------------------------------------------ runtime vs simulator
def _ops_per_step(ctrl: Controller, n_plant: int) -> int:
    """Floating-point operations of one sample: the controller's update plus the plant's ZOH
    step (``n_plant`` states; 0 for a replay of recorded outputs).

    LMI kind: ``F ξ + Gu u + Gy e`` and ``K ξ`` (2 n² + 6 n) plus the integrator; RFL kind: the
    command ``−f̂ − k·ξ̂`` (2 r) and, per observer substep, ``T z`` and the injection terms
    (2 m² + 8 m, with m = r + 1 observer states); plant: ``A x + B u`` and ``C x`` (2 n² + 4 n).
    """
    p = ctrl.params
    if ctrl.kind == "lmi":
        n = p["K"].size
        ops = 2 * n * n + 6 * n + 4 * p["nq"]
    else:
        m = p["order"] + 1
        ops = 2 * p["r"] + p["substeps"] * (2 * m * m + 8 * m)
    return ops + 2 * n_plant * n_plant + 4 * n_plant


def _agreement_tol(ctrl: Controller, u, *, n_plant: int) -> float:
    """Largest difference allowed between two implementations of the same loop arithmetic.

    The compiled simulator and the interpreted runtime perform the same operations in another
    order (numba may fuse multiply-adds; the plant's ZOH matrices come from two ``expm``
    implementations), so each sample's command may differ by up to ``ops · eps · |u|max``
    (:func:`_ops_per_step` operations on magnitudes up to the command range). In a stable loop
    such differences are not amplified, but may add up over the run: the bound allows linear
    accumulation over all ``N`` samples. For the platform design (N = 2000, 86-96 operations
    a sample, actuator range ±10 V) that is 3e-10 V, ten orders of magnitude below any
    disagreement a wrong gain or sign would give; measured differences are 1e-14 (LMI) and
    7e-13 to 1e-12 (RFL, whose HOSM terms ``|e|^{1/2}`` amplify rounding near e = 0).
    """
    u = np.asarray(u)
    scale = max(float(np.max(np.abs(u))), abs(ctrl.u_min), abs(ctrl.u_max))
    return u.size * _ops_per_step(ctrl, n_plant) * EPS * scale


def _interpreted_loop(sys_, ctrl, d_out, noise, ref=None):
    """Plant ZOH (scipy) in deviation units + the runtime stepping in plain Python."""
    Ad, Bd = zoh(sys_.A, sys_.B, ctrl.dt)
    C = np.asarray(sys_.C)[0]
    D = float(np.asarray(sys_.D)[0, 0])
    x = np.zeros(Ad.shape[0])
    ctrl.reset()
    du_prev, us = 0.0, []
    for k in range(d_out.size):
        y = ctrl.y0 + C @ x + D * du_prev + d_out[k]
        u = ctrl.step(y + noise[k]) if ref is None else ctrl.step(y + noise[k], ref[k])
        us.append(u)
        x = Ad @ x + Bd[:, 0] * (u - ctrl.u0)
        du_prev = u - ctrl.u0
    return np.array(us)


@pytest.mark.parametrize("kind", ["lmi", "rfl"])
@pytest.mark.parametrize("integrator", [False, True])
def test_interpreted_runtime_agrees_with_compiled_simulator(kind, integrator):
    sys_ = G.platform()
    sec, _ = G.continuous_design(sys_, integrator=integrator)
    d = G.document(sec)
    N = 2000
    t = np.arange(N) * DT
    dist = 5.0 * np.sin(2 * np.pi * 0.055 * t) + 2.0 * (t > 5)
    ref = Y0 + 0.5 * (t > 12)
    noise = np.random.default_rng(7).normal(scale=0.01, size=N)
    resp = simulate_lti_batch([sys_], d, kind=kind, t_final=N * DT, output_disturbance=dist,
                              noise=noise, reference=ref)
    u_ref = _interpreted_loop(sys_, Controller.from_dict(d, kind=kind), dist, noise, ref)
    assert np.ptp(resp.u[0]) > 0.1  # the loop actually does something
    ctrl = Controller.from_dict(d, kind=kind)
    tol = _agreement_tol(ctrl, u_ref, n_plant=sys_.nstates)
    np.testing.assert_allclose(resp.u[0], u_ref, rtol=0, atol=tol)


@pytest.mark.parametrize("kind", ["lmi", "rfl"])
def test_replay_reproduces_recorded_control(tmp_path, kind):
    sys_ = G.platform()
    sec, _ = G.continuous_design(sys_, integrator=True)
    d = G.document(sec, rfl=G.rfl_design(substeps=2))
    N = 1500
    t = np.arange(N) * DT
    resp = simulate_lti_batch([sys_, sys_], d, kind=kind, t_final=N * DT,
                              output_disturbance=3.0 * (t > 1.0), input_disturbance=0.4,
                              noise_std=0.02, seed=3)
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(d, indent=1))
    ctrl = Controller.from_json(path, kind=kind)
    for s in range(2):
        ctrl.reset()
        u = ctrl.run(resp.y_meas[s])
        np.testing.assert_allclose(u, resp.u[s], rtol=0, atol=_agreement_tol(ctrl, u, n_plant=0))


# ------------------------------------------------------------------ loading: field checks
def _set(path, value):
    def mutate(d):
        cur = d
        keys = path.split(".")
        for k in keys[:-1]:
            cur = cur[k]
        cur[keys[-1]] = value
    return mutate


def _set_entry(path, index, value):
    def mutate(d):
        cur = d
        for k in path.split("."):
            cur = cur[k]
        for i in index[:-1]:
            cur = cur[i]
        cur[index[-1]] = value
    return mutate


def _unstable_F(d):
    F = np.asarray(d["lmi"]["controller"]["F"])
    d["lmi"]["controller"]["F"] = (F / max(np.abs(np.linalg.eigvals(F))) * 1.0001).tolist()


FIELD_CASES = [
    # issue 11: huge but finite numbers that used to load and return NaN
    ("lmi", _set_entry("lmi.controller.Gy", (0, 0), 1e300), "lmi.controller.Gy"),
    ("rfl", _set("rfl.observer.lambda", [1e300, 4.16, 3.06, 1.1]), "rfl.observer.lambda"),
    ("rfl", _set("rfl.observer.L", 1e300), "rfl.observer.L"),
    # mistyped: a bool is not a number, a string is not a number / bool
    ("rfl", _set("rfl.b0", True), "rfl.b0"),
    ("lmi", _set("actuator.u_max", True), "actuator.u_max"),
    ("lmi", _set("actuator.u_max", "inf"), "actuator.u_max"),
    ("rfl", _set("actuator.u_min", "-10"), "actuator.u_min"),
    ("lmi", _set("actuator.u_min", None), "actuator.u_min"),
    ("lmi", _set("actuator.u_min", [-1.0]), "actuator.u_min"),
    ("lmi", _set_entry("lmi.controller.K", (0, 1), "0.5"), "lmi.controller.K[0][1]"),
    ("lmi", _set_entry("lmi.controller.F", (1, 1), False), "lmi.controller.F[1][1]"),
    ("lmi", _set("lmi.controller.integrator", {"Kq": True}), "lmi.controller.integrator.Kq"),
    ("lmi", _set("lmi.controller.integrator", 0.3), "lmi.controller.integrator"),
    ("lmi", _set("lmi.controller.anti_windup", True), "lmi.controller.anti_windup"),
    ("rfl", _set("rfl.relative_degree", 1.0), "rfl.relative_degree"),
    ("rfl", _set("rfl.observer.order", True), "rfl.observer.order"),
    # infinite, absurd or inverted limits (the RFL commanded 214 V to a 10 V actuator)
    ("rfl", _set("actuator.u_max", 1e308), "actuator.u_max"),
    ("rfl", _set("actuator.u_min", -1e308), "actuator.u_min"),
    ("lmi", _set("actuator.u_max", math.inf), "actuator.u_max"),
    ("lmi", _set("actuator", {"u_min": 1.0, "u_max": -1.0}), "actuator.u_min"),
    ("lmi", _set("sensor", {"y_min": 5.0, "y_max": 5.0}), "sensor.y_min"),
    ("lmi", _set("sensor.y_max", math.nan), "sensor.y_max"),
    ("rfl", _set("operating_point.u0", 9.0), "operating_point.u0"),
    ("rfl", _set("operating_point.y0", 1e3), "operating_point.y0"),
    ("lmi", lambda d: d.pop("sensor"), "sensor.y_min"),
    ("lmi", lambda d: d.pop("operating_point"), "operating_point.u0"),
    # shapes
    ("lmi", _set("lmi.controller.Gu", [[1.0], [2.0]]), "lmi.controller.Gu"),
    ("lmi", _set("lmi.controller.K", [1.0, 2.0, 3.0, 4.0]), "lmi.controller.K"),
    ("lmi", _set("lmi.controller.F", [[0.5, 0.0], [0.1]]), "lmi.controller.F"),
    ("rfl", _set("rfl.k", [1.0, 2.0]), "rfl.k"),
    ("rfl", _set("rfl.k", None), "rfl.k"),
    ("rfl", _set("rfl.observer.lambda", [1.0, 2.0]), "rfl.observer.lambda"),
    # observer not stable or not finite
    ("lmi", _unstable_F, "lmi.controller.F' is not a stable observer (spectral radius"),
    ("lmi", _set("lmi.controller", None), "lmi.controller"),
    # other fields
    ("lmi", lambda d: d.pop("dt"), "dt"),
    ("lmi", _set("dt", 0.0), "dt"),
    ("rfl", _set("dt", True), "dt"),
    ("rfl", _set("rfl.observer.L", -1.0), "rfl.observer.L"),
    ("rfl", _set("rfl.observer.discretization", "rk4"), "rfl.observer.discretization"),
    ("rfl", _set("rfl.observer.order", 0), "rfl.observer.order"),
    ("rfl", _set("rfl.observer.substeps", 10**9), "rfl.observer.substeps"),
    ("lmi", _set("lmi.certified", True), "lmi.certified"),  # one status per controller
    ("rfl", _set("rfl.certified", "false"), "rfl.certified"),
]


@pytest.mark.parametrize(("kind", "mutate", "field"), FIELD_CASES)
def test_bad_fields_are_refused_naming_the_field(doc, kind, mutate, field):
    bad = G.resealed(doc, mutate)  # sealed again: only the field check can refuse it
    with warnings.catch_warnings():  # a float NaN / inf makes the checksum uncomputable
        warnings.simplefilter("ignore", UnverifiedGainsWarning)
        with pytest.raises(ConfigError, match=re.escape(field)) as info:
            Controller.from_dict(bad, kind=kind, allow_unverified=True)
    assert "\n" not in str(info.value)
    # the field checks hold for designs too (which may omit sensor and operating point)
    if "sensor" in bad and "operating_point" in bad:
        with pytest.raises(ConfigError, match=re.escape(field)):
            Controller.from_design(bad, kind=kind)


def test_field_values_at_the_bound_load(doc):
    d = G.resealed(doc, _set("sensor", {"y_min": -MAX_ABS, "y_max": MAX_ABS}))
    ctrl = Controller.from_dict(d, kind="lmi")
    u = [ctrl.step(MAX_ABS) for _ in range(3)]  # the largest plausible reading
    assert u[0] == U0 and u[-1] in (U_MIN, U_MAX)  # finite, at a limit


# ------------------------------------------------------------------ loading: trust checks
@pytest.mark.parametrize(("kind", "mutate", "field"), [
    ("lmi", _set("lmi.status", "uncertified"), "lmi.status"),
    ("lmi", _set("lmi.status", "infeasible"), "lmi.status"),
    ("lmi", _set("verdict.lmi.pass", False), r"verdict\.lmi\.pass"),
    ("lmi", _set("verdict.lmi.pass", "true"), r"verdict\.lmi\.pass"),  # a string is not a bool
    ("rfl", _set("verdict.rfl.pass", False), r"verdict\.rfl\.pass"),
    ("rfl", lambda d: d.pop("verdict"), r"verdict\.rfl\.pass"),
    ("lmi", _set("schema_version", 1), "schema_version"),
    ("lmi", _set("schema_version", 2.0), "schema_version"),
])
def test_unverified_documents_are_refused_unless_allowed(tmp_path, doc, kind, mutate, field):
    bad = G.resealed(doc, mutate)
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(bad))
    for load in (lambda **kw: Controller.from_json(path, kind=kind, **kw),
                 lambda **kw: Controller.from_dict(bad, kind=kind, **kw)):
        with pytest.raises(ConfigError, match=field):
            load()
        with pytest.warns(UnverifiedGainsWarning, match=field):
            ctrl = load(allow_unverified=True)
        assert ctrl.problems and U_MIN <= ctrl.step(Y0) <= U_MAX


def test_rfl_loads_beside_an_uncertified_lmi(doc):
    """The LMI status gates only the LMI kind; the RFL needs its own verdict."""
    d = G.resealed(doc, _set("lmi.status", "uncertified"))
    assert Controller.from_dict(d, kind="rfl").problems == ()
    with pytest.raises(ConfigError, match="lmi.status"):
        Controller.from_dict(d, kind="lmi")


def test_tampered_file_is_refused(tmp_path, doc):
    """One number changed in the written file (1e-9 relative) breaks the checksum."""
    path = tmp_path / "gains.json"
    text = json.dumps(doc, indent=1)
    F00 = doc["lmi"]["controller"]["F"][0][0]
    tampered = text.replace(repr(F00), repr(F00 * (1 + 1e-9)), 1)
    assert tampered != text
    path.write_text(tampered)
    with pytest.raises(ConfigError, match="checksum' does not match"):
        Controller.from_json(path, kind="lmi")
    with pytest.warns(UnverifiedGainsWarning, match="checksum"):
        Controller.from_json(path, kind="lmi", allow_unverified=True)
    path.write_text(text)  # the original loads, and its checksum is the independent sha256
    assert Controller.from_json(path, kind="lmi").problems == ()
    import hashlib

    body = {k: v for k, v in json.loads(text).items() if k != "checksum"}
    ref = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
                         ).hexdigest()
    assert doc["checksum"]["value"] == ref == gains_checksum(json.loads(text))


def test_missing_checksum_and_unsealed_documents_are_refused(doc):
    d = dict(doc)
    del d["checksum"]
    with pytest.raises(ConfigError, match="checksum"):
        Controller.from_dict(d, kind="lmi")
    raw = G.document(seal=False)  # numpy arrays and no checksum: a design, not a deployment
    raw["lmi"]["controller"]["F"] = np.asarray(raw["lmi"]["controller"]["F"])
    with pytest.raises(ConfigError, match="checksum"):
        Controller.from_dict(raw, kind="lmi")
    assert Controller.from_design(raw, kind="lmi").problems == ()


def test_gains_files_that_are_not_regular_json_are_refused(tmp_path):
    p = tmp_path / "gains.json"
    p.write_text("{not json")
    with pytest.raises(ConfigError, match="gains.json"):
        Controller.from_json(p, kind="rfl")
    with pytest.raises(ConfigError, match="missing.json.*not found"):
        Controller.from_json(tmp_path / "missing.json", kind="rfl")
    with pytest.raises(ConfigError, match="not a regular file"):
        Controller.from_json(tmp_path, kind="rfl")
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)  # opening it for reading would block forever
    with pytest.raises(ConfigError, match="not a regular file"):
        Controller.from_json(fifo, kind="rfl")
    p.write_text('{"dt": NaN}')
    with pytest.raises(ConfigError, match="NaN"):
        Controller.from_json(p, kind="rfl")
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ConfigError, match="gains.json"):
        Controller.from_json(p, kind="rfl")


# ------------------------------------------------------------------ faults
@pytest.mark.parametrize("kind", ["lmi", "rfl"])
@pytest.mark.parametrize(("y", "r", "code"), [
    (1.7e308, None, FAULT_READING_RANGE),  # issue 11: returned nan forever after this
    (float("nan"), None, FAULT_READING_NONFINITE),
    (float("inf"), None, FAULT_READING_NONFINITE),
    (10**400, None, FAULT_READING_NONFINITE),
    ("3.0", None, FAULT_READING_NONFINITE),
    (True, None, FAULT_READING_NONFINITE),
    (Y_MAX + 1.0, None, FAULT_READING_RANGE),
    (Y0, float("nan"), FAULT_SETPOINT_NONFINITE),
    (Y0, -float("inf"), FAULT_SETPOINT_NONFINITE),
    (Y0, Y_MIN - 1.0, FAULT_SETPOINT_RANGE),
])
def test_bad_sample_faults_until_reset(doc, kind, y, r, code):
    ctrl = Controller.from_dict(doc, kind=kind)
    fresh = Controller.from_dict(doc, kind=kind)
    ys = Y0 + 0.3 * np.sin(np.arange(40) / 5)
    for v in ys:
        ctrl.step(v)
    before = ctrl.state
    with pytest.raises(ControllerFault) as info:
        ctrl.step(y, r)
    assert info.value.code == code and info.value.sample == 40
    np.testing.assert_array_equal(ctrl.state, before)  # nothing was half-updated
    assert ctrl.faulted
    with pytest.raises(ControllerFault, match="faulted.*reset"):
        ctrl.step(Y0)  # a good reading does not silently resume
    ctrl.reset()
    assert not ctrl.faulted
    np.testing.assert_array_equal(ctrl.run(ys), fresh.run(ys))


def _exploding_lmi_doc():
    """A stable but highly non-normal F (0.5 I + 1e12 on the superdiagonal, N = 40): ρ = 0.5,
    yet ‖F^k‖ ~ 1e12^k overflows float64 within ~26 samples of a constant reading."""
    N = 40
    F = 0.5 * np.eye(N) + 1e12 * np.eye(N, k=1)
    Gy = np.zeros((N, 1))
    Gy[-1, 0] = 1.0
    sec = observer_form_controller(F, np.hstack([np.zeros((N, 1)), Gy]), np.zeros((1, N)))
    sec["K"][0][0] = 1.0
    return G.document(sec)


def test_internal_state_overflow_faults_and_never_returns_nan():
    ctrl = Controller.from_dict(_exploding_lmi_doc(), kind="lmi")
    us = []
    with pytest.raises(ControllerFault) as info:
        for _ in range(200):
            us.append(ctrl.step(Y0 + 1.0))
    assert info.value.code == FAULT_STATE and 5 < info.value.sample < 60
    assert np.all(np.isfinite(us)) and np.all((np.array(us) >= U_MIN) & (np.array(us) <= U_MAX))
    assert np.all(np.isfinite(ctrl.state))  # the last good state is kept
    ctrl.reset()
    assert U_MIN <= ctrl.step(Y0) <= U_MAX


def test_rfl_state_overflow_faults():
    ctrl = Controller.from_dict(G.document(), kind="rfl")
    ctrl._xi[:] = [1e308, -1e308, 1e308, -1e308]  # a state on the edge of overflow
    with pytest.raises(ControllerFault) as info:
        ctrl.step(Y0)
    assert info.value.code == FAULT_STATE


# ------------------------------------------------------------------ property tests
_readings = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),                 # anything, incl. 1.7e308
    st.floats(min_value=Y_MIN * 1.2, max_value=Y_MAX * 1.2),         # around the range edges
    st.floats(min_value=Y0 - 5.0, max_value=Y0 + 5.0),                # nominal
    st.sampled_from([Y_MIN, Y_MAX, -MAX_ABS, MAX_ABS, 1.7e308, -0.0]),
)
_samples = st.lists(st.tuples(_readings, st.one_of(st.none(), _readings), st.booleans()),
                    min_size=1, max_size=60)
PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _property_docs():
    strong, _ = G.continuous_design(G.platform(), integrator=True)
    return {"lmi": G.document(strong), "rfl": G.document(rfl=G.rfl_design(L=5e3)),
            "lmi_huge": _exploding_lmi_doc()}


DOCS = _property_docs()


@pytest.mark.parametrize("name", sorted(DOCS))
@PROPERTY
@given(samples=_samples)
def test_property_command_always_finite_and_within_limits(name, samples):
    """For any reading / set point sequence (huge, ±inf, NaN included, random resets): every
    command is finite and inside [u_min, u_max], or the step raises ControllerFault; a
    faulted controller keeps raising until reset() and then runs again."""
    kind = name.split("_")[0]
    ctrl = Controller.from_dict(DOCS[name], kind=kind)
    for y, r, reset in samples:
        if reset:
            ctrl.reset()
            u = ctrl.step(Y0)
            assert math.isfinite(u) and U_MIN <= u <= U_MAX
        was_faulted = ctrl.faulted
        try:
            u = ctrl.step(y, r)
        except ControllerFault:
            assert ctrl.faulted
            continue
        assert not was_faulted
        assert isinstance(u, float) and math.isfinite(u) and U_MIN <= u <= U_MAX
        assert np.all(np.isfinite(ctrl.state))


@pytest.mark.parametrize("name", sorted(DOCS))
@PROPERTY
@given(samples=_samples)
def test_property_compiled_kernels_do_the_same_arithmetic(name, samples):
    """The numba-compiled step functions (designer.simulation.kernels) return the same
    (command, fault code) and state as the interpreted runtime functions, sample by sample."""
    kind = name.split("_")[0]
    c = Controller.from_dict(DOCS[name], kind=kind)
    p = c.params
    n = c.state.size
    s_py, s_jit = np.zeros(n), np.zeros(n)
    w_py, w_jit = np.zeros(n), np.zeros(n)
    for y, r, _ in samples:
        y = float(y)
        r = c.y0 if r is None else float(r)
        if kind == "lmi":
            nx = n - p["nq"]
            args = (y, r, p["F"], p["Gu"], p["Gy"], p["K"], p["Kq"], c.u0, c.y0, c.dt, c.u_min,
                    c.u_max, c.y_min, c.y_max, p["aw"])
            with np.errstate(over="ignore", invalid="ignore"):  # overflow is a fault code
                a = lmi_step_py(s_py[:nx], s_py[nx:], *args, w_py[:nx])
            b = kernels.lmi_step(s_jit[:nx], s_jit[nx:], *args, w_jit[:nx])
        else:
            args = (y, r, p["T"], p["c"], p["g"], p["h"], p["substeps"], p["r"], p["k"],
                    p["inv_b0"], c.u0, c.u_min, c.u_max, c.y_min, c.y_max)
            with np.errstate(over="ignore", invalid="ignore"):
                a = rfl_step_py(s_py, *args, w_py)
            b = kernels.rfl_step(s_jit, *args, w_jit)
        assert a[1] == b[1]
        assert a[0] == pytest.approx(b[0], rel=1e-12, abs=1e-12)
        assert math.isfinite(b[0]) and c.u_min <= b[0] <= c.u_max
        np.testing.assert_allclose(s_jit, s_py, rtol=1e-12, atol=0)
        if a[1] != 0:  # a fault: the caller resets
            s_py[:] = 0.0
            s_jit[:] = 0.0
