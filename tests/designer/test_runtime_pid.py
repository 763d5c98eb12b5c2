"""The PID kind of the deployable runtime: the step against the library's ``pid_step``, the
interpreted runtime against the compiled simulator, and a replay of ``gains.json`` against
closed forms (first-order plant under PI control) and python-control."""

from __future__ import annotations

import copy
import json
import math

import control
import numpy as np
import pytest

from designer.control import deploy
from designer.control.pid import ANTI_WINDUP, PidGains, pid_initial_state, pid_step
from designer.runtime import PID_ANTI_WINDUP, Controller, pid_kind_step
from designer.simulation.closed_loop import simulate_lti_batch
from identification.errors import ConfigError
from tests.designer import gains_docs as G
from tests.designer.gains_docs import DT, U0, U_MAX, U_MIN, Y0
from tests.designer.test_runtime import EPS, _interpreted_loop

#: One step of a handful of operations on magnitudes of order 10: ~50 ulp.
AGREE_TOL = 1e-12
#: Floating-point operations of one PID sample (command, derivative, integral update).
PID_OPS = 24


def pid_doc(gains: PidGains, *, anti_windup="conditional", tt=None, verdict=True, **kw):
    d = G.document(seal=False, **kw)
    d["pid"] = {**gains.to_dict(), "anti_windup": anti_windup, "tracking_time_s": tt,
                "status": "certified"}
    d["verdict"]["pid"] = {"pass": verdict, "failed": [], "worst": None}
    return deploy.seal_gains(d)


GAINS = PidGains(kp=-0.8, ki=-2.5, kd=-0.04, tf=0.02, b=0.7, c=0.3)


def test_pid_kind_codes_are_the_library_codes():
    assert {name: PID_ANTI_WINDUP.index(name) for name in PID_ANTI_WINDUP} == ANTI_WINDUP


@pytest.mark.parametrize("aw", ["none", "conditional", "back_calculation"])
def test_runtime_step_equals_library_pid_step(aw):
    """designer.runtime.pid_kind_step against designer.control.pid.pid_step (the reference
    arithmetic), through saturation, on a random reading sequence."""
    rng = np.random.default_rng(11)
    code, tt = ANTI_WINDUP[aw], 0.3
    s = np.zeros(4)
    ref = None
    for k in range(400):
        y = Y0 + rng.normal(scale=3.0)
        r = Y0 + (2.0 if k > 100 else 0.0)
        if ref is None:
            ref = pid_initial_state(y, r, GAINS.c, Y0)
        u_lib = pid_step(ref, y, r, GAINS.kp, GAINS.ki, GAINS.kd, GAINS.tf, GAINS.b, GAINS.c,
                         U0, Y0, DT, U_MIN, U_MAX, code, tt)
        u_rt, fault = pid_kind_step(s, y, r, GAINS.kp, GAINS.ki, GAINS.kd, GAINS.tf, GAINS.b,
                                    GAINS.c, U0, Y0, DT, U_MIN, U_MAX, -200.0, 200.0, code, tt)
        assert fault == 0
        assert abs(u_rt - u_lib) <= AGREE_TOL
        np.testing.assert_allclose(s[:3], ref, rtol=0, atol=AGREE_TOL)


def _tol(ctrl, u, n_plant):
    """The rule of tests/designer/test_runtime.py ``_agreement_tol``: linear accumulation of
    ``ops · eps · |u|max`` over the run."""
    scale = max(float(np.max(np.abs(u))), abs(ctrl.u_min), abs(ctrl.u_max))
    return u.size * (PID_OPS + 2 * n_plant * n_plant + 4 * n_plant) * EPS * scale


@pytest.mark.parametrize("aw", ["conditional", "back_calculation", "none"])
def test_interpreted_runtime_agrees_with_compiled_simulator(aw):
    sys_ = G.platform()
    d = pid_doc(GAINS, anti_windup=aw, tt=0.2 if aw == "back_calculation" else None)
    N = 2000
    t = np.arange(N) * DT
    dist = 5.0 * np.sin(2 * np.pi * 0.055 * t) + 2.0 * (t > 5)
    ref = Y0 + 0.5 * (t > 12)
    noise = np.random.default_rng(7).normal(scale=0.01, size=N)
    resp = simulate_lti_batch([sys_], d, kind="pid", t_final=N * DT, output_disturbance=dist,
                              noise=noise, reference=ref)
    ctrl = Controller.from_dict(d, kind="pid")
    u_ref = _interpreted_loop(sys_, ctrl, dist, noise, ref)
    assert np.ptp(resp.u[0]) > 0.1
    assert np.mean((u_ref <= U_MIN) | (u_ref >= U_MAX)) > 0.0  # the anti-windup is exercised
    np.testing.assert_allclose(resp.u[0], u_ref, rtol=0, atol=_tol(ctrl, u_ref, sys_.nstates))


def test_replay_first_order_pi_matches_closed_form(tmp_path):
    """gains.json pid loaded by Controller.from_json(kind="pid") on x+ = a x + g du, y = y0 + x
    under PI control: the loop is a linear 2-state recursion [x, I] whose step response is
    written in closed form from its eigen-decomposition (x_k = x_ss + V diag(lam^k) c) and
    compared sample by sample; python-control's forced_response of the same discrete loop
    (feedback(P C(z), 1)) is the second, independent reference."""
    a, gain = 0.95, 0.1  # pole 0.95 per sample, static gain gain / (1 - a) = 2
    g = PidGains(kp=1.2, ki=3.0, kd=0.0, tf=0.0)
    d = pid_doc(g, u_lim=(-1e3, 1e3))
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(d))
    ctrl = Controller.from_json(path, kind="pid")
    N, step = 300, 1.0
    x, us, ys = 0.0, [], []
    for _ in range(N):
        y = Y0 + x
        u = ctrl.step(y, Y0 + step)
        us.append(u)
        ys.append(x)
        x = a * x + gain * (u - U0)
    ys = np.array(ys)
    # closed form: with e = step - x and I+ = I + ki dt e, u - u0 = kp (step - x) + I, the
    # state [x, I] evolves as [[a - g kp, g], [-ki dt, 1]] [x, I] + [g kp, ki dt] step, x0 = I0 = 0
    M = np.array([[a - gain * g.kp, gain], [-g.ki * DT, 1.0]])
    bvec = np.array([gain * g.kp, g.ki * DT]) * step
    lam, V = np.linalg.eig(M)
    xs_ss = np.linalg.solve(np.eye(2) - M, bvec)  # steady state: x = step (integral action)
    c0 = np.linalg.solve(V, -xs_ss)
    k = np.arange(N)
    closed = (xs_ss[:, None] + (V * c0) @ (lam[:, None] ** k[None, :])).real[0]
    np.testing.assert_allclose(ys, closed, rtol=0, atol=1e-10)
    assert abs(xs_ss[0] - step) < 1e-12
    # python-control: the same loop as a discrete closed-loop system from r to y
    P = control.ss(a, gain, 1.0, 0.0, DT)
    Cz = g.discrete(DT)
    T = control.feedback(P * Cz, 1)
    _, y_pc = control.forced_response(T, T=np.arange(N) * DT, U=np.full(N, step))
    np.testing.assert_allclose(ys, y_pc, rtol=0, atol=1e-9)


def test_pid_kind_refuses_unverified_and_malformed(tmp_path):
    d = pid_doc(GAINS, verdict=False)
    with pytest.raises(ConfigError, match="verdict.pid.pass"):
        Controller.from_dict(d, kind="pid")
    bad = copy.deepcopy(pid_doc(GAINS))
    bad["pid"]["tf"] = -1.0
    bad = deploy.seal_gains({k: v for k, v in bad.items() if k != "checksum"})
    with pytest.raises(ConfigError, match="pid.tf"):
        Controller.from_dict(bad, kind="pid")
    bc = pid_doc(GAINS, anti_windup="back_calculation", tt=None)
    with pytest.raises(ConfigError, match="pid.tracking_time_s"):
        Controller.from_dict(bc, kind="pid")
    assert math.isfinite(Controller.from_dict(pid_doc(GAINS), kind="pid").step(Y0 + 1.0))
