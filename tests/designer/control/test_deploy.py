"""designer.control.deploy: the deployed LMI controller in both domains, its exact linear
model, the discrete closed loop, separation, integral action and anti-windup.

References: python-control interconnections (``control.feedback``, ``forced_response``) for
the linear models, the separation principle (closed-loop spectrum = state-feedback poles ∪
observer poles ∪ the memory's zeros) with the gains from ``scipy.signal.place_poles``, and
the final-value theorem ``lim e[k] = H(z = 1) d`` for constant disturbances.
"""

import json

import control
import numpy as np
import pytest

from designer.control import deploy
from designer.runtime import Controller, gains_checksum
from designer.simulation.closed_loop import simulate_lti_batch
from identification.sampled import SampledModel
from tests.designer import gains_docs as G

#: Runtime in its linear regime vs the linear model (brief: 1e-12).
LINEAR_TOL = 1e-12
#: Characteristic polynomials (coefficients of order 1..C(N, N/2)) compared to this.
POLY_TOL = 1e-10
#: Final-value theorem: DC gains that must vanish.
FVT_TOL = 1e-9

#: Continuous test plants (A, B, C, D, dead time in samples): the thesis's no-payload model,
#: an open-loop unstable plant and a lightly damped resonance, each with fractional dead time.
PLANTS = {
    "platform": (*G.matrices(G.platform()), 1.4),
    "unstable": (np.array([[0.0, 1.0], [2.0, -1.0]]), np.array([[0.0], [1.0]]),
                 np.array([[1.0, 0.2]]), np.array([[0.0]]), 0.0),
    "resonance": (np.array([[0.0, 1.0], [-64.0, -0.8]]), np.array([[0.0], [64.0]]),
                  np.array([[1.0, 0.0]]), np.array([[0.05]]), 2.6),
}
DT = 0.02


def _model(name, dt=DT):
    A, B, C, D, d = PLANTS[name]
    return SampledModel.from_continuous(A, B, C, D, dt, dead_time_s=d * dt, label=name)


def _wide(sec, dt, u0=1.5, y0=3.0):
    """A document whose limits are not reached (the linear regime)."""
    return G.document(sec, dt=dt, u0=u0, y0=y0, u_lim=(-1e12, 1e12), y_lim=(-1e12, 1e12))


def _section(m, integ):
    sec, _ = G.discrete_design(m, integrator=integ)
    return sec


DESIGNS = {f"discrete-{n}-{i}": (lambda n=n, i=i: (_section(_model(n), i == "int"), _model(n)))
           for n in PLANTS for i in ("int", "noint")}
DESIGNS["continuous-platform-int"] = lambda: (
    G.continuous_design(G.platform(), DT, integrator=True)[0],
    SampledModel.from_continuous(*G.matrices(G.platform()), DT))
DESIGNS["continuous-platform-noint"] = lambda: (
    G.continuous_design(G.platform(), DT, integrator=False)[0],
    SampledModel.from_continuous(*G.matrices(G.platform()), DT))


def test_discrete_controller_is_the_predictor_observer_of_the_augmented_model():
    """F = A − [L; 0] C, Gu = B, Gy = [L; 0] with (A, B, C) = SampledModel.augmented()."""
    m = _model("resonance")
    assert m.memory == 3  # 2.6 samples of dead time: u[k-2] and u[k-3]; D also via u[k-3]
    sec, p = G.discrete_design(m)
    A, B, C = m.augmented()
    L0 = np.vstack([p["L"], np.zeros((m.memory, 1))])
    np.testing.assert_allclose(sec["F"], A - L0 @ C, atol=1e-15)
    np.testing.assert_allclose(sec["Gu"], B, atol=1e-15)
    np.testing.assert_allclose(sec["Gy"], L0, atol=1e-15)
    assert sec["integrator"] == {"Kq": p["Kq"]} and sec["anti_windup"] == "conditional"


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_runtime_in_its_linear_regime_equals_the_linear_model(name):
    """u − u0 from the runtime == forced response of controller_state_space (python-control)
    for random readings and set points, 1e-12."""
    sec, m = DESIGNS[name]()
    ctrl = Controller.from_dict(_wide(sec, m.dt), kind="lmi")
    rng = np.random.default_rng(11)
    Nk = 200  # the controller alone may be unstable (its integrator is): a short horizon
    dy = rng.normal(scale=0.3, size=Nk)
    dr = np.where(np.arange(Nk) > 150, 0.2, 0.0)
    u = np.array([ctrl.step(ctrl.y0 + dy[k], ctrl.y0 + dr[k]) for k in range(Nk)])
    Ac, By, Br, Cc, Dy = deploy.controller_state_space(sec, m.dt)
    lin = control.ss(Ac, np.hstack([By, Br]), Cc, np.hstack([Dy, [[0.0]]]), m.dt)
    ref = np.asarray(control.forced_response(lin, T=np.arange(Nk) * m.dt,
                                             U=np.vstack([dy, dr])).outputs).reshape(-1)
    assert np.ptp(u) > 0.01 and np.max(np.abs(u)) < 1e11  # active, never saturated
    np.testing.assert_allclose(u - ctrl.u0, ref, rtol=0, atol=LINEAR_TOL * max(1, np.abs(ref).max()))


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_closed_loop_matrix_equals_the_python_control_interconnection(name):
    sec, m = DESIGNS[name]()
    A, B, C = m.augmented()
    Ac, By, _, Cc, _ = deploy.controller_state_space(sec, m.dt)
    P = control.ss(A, B, C, 0, m.dt)
    K = control.ss(Ac, By, Cc, 0, m.dt)
    loop = control.feedback(P, K, sign=+1)  # du = K(dy) + d_in
    M = deploy.closed_loop_matrix(m, sec)
    scale = np.abs(np.poly(M)).max()
    np.testing.assert_allclose(np.poly(M), np.poly(loop.A), atol=POLY_TOL * scale)
    # the d_in -> dy transfer agrees at a few frequencies (state orderings may differ)
    Acl, Bcl, Ccl, Dcl = deploy.closed_loop_system(m, sec)
    for w in (0.1, 1.0, 10.0):
        z = np.exp(1j * w * m.dt)
        h = (Ccl[0] @ np.linalg.solve(z * np.eye(M.shape[0]) - Acl, Bcl[:, 0]))
        np.testing.assert_allclose(h, np.squeeze(loop(z)), rtol=1e-9)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_closed_loop_system_reproduces_the_compiled_simulator(name):
    """Propagating closed_loop_system with d_in, d_out, r equals simulate_lti_batch (runtime
    kernels on the SampledModel) in the linear regime, 1e-12."""
    sec, m = DESIGNS[name]()
    d = _wide(sec, m.dt)
    Nk = 600
    t = np.arange(Nk) * m.dt
    din = 0.3 * (t > 1.0)
    dout = -0.2 * np.sin(2.0 * t)
    r = 3.0 + 0.5 * (t > 4.0)
    resp = simulate_lti_batch(m, d, kind="lmi", t_final=Nk * m.dt, input_disturbance=din,
                              output_disturbance=dout, reference=r)
    Acl, Bcl, Ccl, Dcl = deploy.closed_loop_system(m, sec)
    x = np.zeros(Acl.shape[0])
    out = np.empty((Nk, 2))
    for k in range(Nk):
        w = np.array([din[k], dout[k], r[k] - 3.0])
        out[k] = Ccl @ x + Dcl @ w
        x = Acl @ x + Bcl @ w
    np.testing.assert_allclose(resp.e[0], out[:, 0], atol=LINEAR_TOL * 10)
    np.testing.assert_allclose(resp.u[0] - 1.5, out[:, 1], atol=LINEAR_TOL * max(1, np.abs(out).max()))


@pytest.mark.parametrize("plant", sorted(PLANTS))
@pytest.mark.parametrize("integrator", [False, True])
def test_separation_discrete_domain(plant, integrator):
    """Closed-loop spectrum on the nominal plant = placed state-feedback poles (on
    [x; memory; q]) ∪ observer poles (Phi − L H) ∪ m zeros (the memory error), exactly."""
    m = _model(plant)
    sec, p = G.discrete_design(m, integrator=integrator)
    M = deploy.closed_loop_matrix(m, sec)
    sf = np.linalg.eigvals(p["Ai"] + p["Bi"] @ p["Kall"])
    ob = np.linalg.eigvals(m.Phi - p["L"] @ m.H)
    union = np.concatenate([sf, ob, np.zeros(m.memory)])
    assert M.shape[0] == union.size
    np.testing.assert_allclose(np.poly(M), np.poly(union).real,
                               atol=POLY_TOL * np.abs(np.poly(union)).max())
    # and those are the poles that were asked for (z = exp(s dt))
    ns = p["Ai"].shape[0]
    want = np.exp((-3.0 - 0.5 * np.arange(ns)) * m.dt)
    np.testing.assert_allclose(np.sort(sf.real), np.sort(want), atol=1e-7)
    assert np.max(np.abs(sf.imag)) < 1e-7


def _continuous_mismatch(dt):
    """Largest distance (rad/s, s-plane) between the deployed continuous-domain loop's poles
    and the design's: sampled state feedback ∪ exp(eig(A − L C) dt)."""
    from scipy.optimize import linear_sum_assignment

    sec, p = G.continuous_design(G.platform(), dt, integrator=True)
    m = SampledModel.from_continuous(p["A"], p["B"], p["C"], p["D"], dt)
    Aa, Ba, Ca = m.augmented()
    Ai, Bi, _ = deploy.augment_integrator_discrete(Aa, Ba, Ca, dt)
    Kd = np.hstack([p["K"], np.zeros((1, m.memory)), [[p["Kq"]]]])
    design = np.concatenate([np.linalg.eigvals(Ai + Bi @ Kd),
                             np.exp(np.linalg.eigvals(p["A"] - p["L"] @ p["C"]) * dt)])
    got = np.linalg.eigvals(deploy.closed_loop_matrix(m, sec))
    got = got[np.abs(got) > 1e-6]  # the memory states' zeros
    s_got, s_design = np.log(got.astype(complex)) / dt, np.log(design.astype(complex)) / dt
    D = np.abs(s_got[:, None] - s_design[None, :])
    r, c = linear_sum_assignment(D)
    return float(D[r, c].max()), float(np.max(np.abs(got)))


def test_continuous_domain_loop_poles_converge_to_the_design():
    """The continuous observer ZOH-discretized with held samples is not an exact discrete
    observer of the sampled plant: the loop's poles differ from the design's (measured 2.1
    rad/s at dt = 8 ms with observer poles −20, −22, −24 rad/s) and reach them only as
    dt → 0 (0.39 rad/s at 1 ms)."""
    errs = {dt: _continuous_mismatch(dt) for dt in (0.008, 0.004, 0.002, 0.001)}
    e = np.array([errs[dt][0] for dt in sorted(errs, reverse=True)])
    assert e[0] > 0.5  # not separation: the finding this test documents
    assert np.all(np.diff(e) < 0) and e[-1] < 0.25 * e[0], e  # converges as dt -> 0
    assert all(rho < 1 for _, rho in errs.values())  # the deployed loop is stable throughout


@pytest.mark.parametrize("name", [k for k in sorted(DESIGNS) if k.endswith("-int")])
def test_integral_action_final_value_theorem(name):
    """lim e = H_e(1) d = 0 for constant load and output disturbances and set-point steps;
    the steady command cancels the load exactly (du = −d_in − d_out / G(1))."""
    sec, m = DESIGNS[name]()
    Acl, Bcl, Ccl, Dcl = deploy.closed_loop_system(m, sec)
    H1 = Ccl @ np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl) + Dcl
    np.testing.assert_allclose(H1[0], 0.0, atol=FVT_TOL)
    A, B, C = m.augmented()
    G1 = (C @ np.linalg.solve(np.eye(A.shape[0]) - A, B)).item()
    np.testing.assert_allclose(H1[1, :2], [-1.0, -1.0 / G1], rtol=1e-9)
    # the runtime, simulated to steady state with asymmetric limits it never reaches
    d = G.document(sec, dt=m.dt, u0=40.0, y0=25.0, u_lim=(0.0, 100.0), y_lim=(-100.0, 200.0))
    Nk = int(round(60.0 / m.dt))
    t = np.arange(Nk) * m.dt
    resp = simulate_lti_batch(m, d, kind="lmi", t_final=Nk * m.dt,
                              input_disturbance=0.5 * (t > 1.0),
                              output_disturbance=-0.8 * (t > 2.0), reference=25.0 + 1.0 * (t > 3.0))
    assert resp.stats["sat_fraction"][0] == 0.0
    assert abs(resp.e[0, -1]) < 1e-8
    assert resp.u[0, -1] - 40.0 == pytest.approx(-0.5 + 0.8 / G1 + 1.0 / G1, rel=1e-7)


@pytest.mark.parametrize("name", [k for k in sorted(DESIGNS) if k.endswith("-noint")])
def test_without_integrator_a_load_leaves_an_offset(name):
    """The same final-value theorem without the integrator: the error does not vanish."""
    sec, m = DESIGNS[name]()
    Acl, Bcl, Ccl, Dcl = deploy.closed_loop_system(m, sec)
    H1 = Ccl @ np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl) + Dcl
    assert abs(H1[0, 0]) > 1e-3


def _windup_run(anti_windup):
    """First-order thermal-like plant 1/(s + 0.5), 0–100 % actuator around 40 %, a load that
    needs +70 % (more than the 60 % of headroom) for 40 s, then removed."""
    m = SampledModel.from_continuous([[-0.5]], [[0.5]], [[1.0]], [[0.0]], 0.1)
    sec, _ = G.discrete_design(m, integrator=True, sf_poles_s=[-0.8, -1.0],
                               obs_poles_s=[-4.0], anti_windup=anti_windup)
    d = G.document(sec, dt=m.dt, u0=40.0, y0=25.0, u_lim=(0.0, 100.0), y_lim=(-500.0, 500.0))
    Nk = 1200
    t = np.arange(Nk) * m.dt
    load = np.where((t > 5.0) & (t < 45.0), -70.0, 0.0)
    return t, simulate_lti_batch(m, d, kind="lmi", t_final=Nk * m.dt, input_disturbance=load,
                                 record_states=True)


def test_anti_windup_bounds_the_integrator_overshoot():
    t, cond = _windup_run("conditional")
    _, free = _windup_run("none")
    during = (t > 10.0) & (t < 45.0)
    after = t > 45.0
    for r in (cond, free):  # both saturate at 100 % while the load is on
        assert np.mean(r.u[0, during] == 100.0) > 0.95
    q_cond, q_free = cond.observer[0, :, -1], free.observer[0, :, -1]
    # conditional integration: the integrator (nearly) stops while the actuator is saturated
    # (measured: it moves 3.2 vs 352 without anti-windup)
    assert np.ptp(q_cond[during]) < 0.02 * np.ptp(q_free[during])
    peak_cond = np.max(np.abs(cond.e[0, after]))
    peak_free = np.max(np.abs(free.e[0, after]))
    assert peak_cond < 0.3 * peak_free, (peak_cond, peak_free)  # measured 13.5 vs 58.1
    assert abs(cond.e[0, -1]) < 1e-6 and abs(free.e[0, -1]) < 1e-6  # both recover


def test_seal_gains_checksum_round_trip():
    raw = G.document(seal=False)
    raw["lmi"]["controller"]["F"] = np.asarray(raw["lmi"]["controller"]["F"])  # numpy is fine
    raw["lmi"]["bounds"]["synthesis"]["hinf"] = float("inf")
    sealed = deploy.seal_gains(raw)
    assert sealed["schema_version"] == 2 and sealed["lmi"]["bounds"]["synthesis"]["hinf"] == "inf"
    back = json.loads(json.dumps(sealed, indent=3))
    assert gains_checksum(back) == sealed["checksum"]["value"]
    assert deploy.seal_gains(back) == sealed  # idempotent
    back["lmi"]["controller"]["F"][0][0] += 1e-12
    assert gains_checksum(back) != sealed["checksum"]["value"]
