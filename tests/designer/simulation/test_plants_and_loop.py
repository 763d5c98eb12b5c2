"""Plants, the batch simulator and the metrics against independent references."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designer.control.observers import ExtendedStateObserver
from designer.simulation.closed_loop import simulate, simulate_lti_batch
from designer.simulation.metrics import closed_loop_metrics
from designer.simulation.plants import (
    DC_MOTOR_TABLE_3_1,
    MS150_TABLE_3_2,
    LTIPlant,
    LuGreArm,
    dc_motor,
    lugre_rhs,
)
from identification.errors import DimensionError

#: RK4 (h = 2.5e-4) vs scipy LSODA (stiff BDF switching, rtol 1e-10) on the LuGre arm.
LUGRE_TOL = 1e-5
#: Batch simulator vs python-control's discrete closed loop (both exact ZOH).
LINEAR_TOL = 1e-9


@pytest.mark.parametrize("p", [DC_MOTOR_TABLE_3_1, MS150_TABLE_3_2])
def test_dc_motor_dc_gain_closed_form(p):
    """Steady state of eq. 3.4.1: ω/u = Kt / (R B + Kt Ke)."""
    sys = dc_motor(p)
    g = control.dcgain(sys)
    assert g[0] == pytest.approx(p.Kt / (p.R * p.B + p.Kt * p.Ke), rel=1e-10)
    assert g[1] == pytest.approx(0.0, abs=1e-9)  # no steady acceleration


@pytest.mark.parametrize("scale", [1e-3, 1.0, 50.0])
def test_zoh_batch_matches_scipy(scale):
    from scipy.linalg import expm as scipy_expm

    from designer.simulation.plants import zoh_batch

    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 3, 3)) * scale
    B = rng.normal(size=(6, 3, 1))
    Ad, Bd = zoh_batch(A, B, 0.1)
    for s in range(6):
        big = np.zeros((4, 4))
        big[:3, :3], big[:3, 3:] = A[s] * 0.1, B[s] * 0.1
        E = scipy_expm(big)
        np.testing.assert_allclose(Ad[s], E[:3, :3], rtol=1e-10, atol=1e-12 * np.abs(E).max())
        np.testing.assert_allclose(Bd[s], E[:3, 3:], rtol=1e-10, atol=1e-12 * np.abs(E).max())


def test_lti_plant_matches_python_control_forced_response():
    sys = dc_motor(MS150_TABLE_3_2)
    dt = 1e-3
    t = np.arange(500) * dt
    u = np.sin(7 * t) + 0.5
    ref = control.forced_response(control.c2d(sys, dt, "zoh"), T=t, U=u).outputs[0]
    plant = LTIPlant(sys)
    y = []
    for k in range(t.size):
        y.append(plant.output(0.0, t[k])[0])
        plant.advance(u[k], dt, t[k])
    np.testing.assert_allclose(y, ref, rtol=1e-10, atol=1e-12)


def test_lugre_arm_rk4_matches_lsoda():
    arm = LuGreArm(x0=[0.0, 0.0, 0.0])
    p = arm.params.array()
    dt = 1e-3
    t = np.arange(1500) * dt

    def u_of(tt):
        return 0.12 * np.sin(2 * tt) + 0.02

    xs = []
    for k in range(t.size):
        xs.append(arm.x.copy())
        arm.advance(u_of(t[k] + 0.5 * dt), dt, t[k])  # ZOH at the midpoint value
    xs = np.array(xs)

    def rhs(tt, x):
        k = min(int(tt / dt + 1e-9), t.size - 1)
        return lugre_rhs(x, u_of(t[k] + 0.5 * dt), p, 1.0)

    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(3), method="LSODA", t_eval=t, rtol=1e-10,
                    atol=1e-12, max_step=dt)
    assert np.max(np.abs(xs[:, 1])) > 0.1  # the arm moves through stick-slip
    np.testing.assert_allclose(xs[:, :2], sol.y[:2].T, atol=LUGRE_TOL)


def test_lugre_friction_schedule_scales_force():
    arm = LuGreArm(x0=[0.0, 0.5, 0.05], friction_schedule=[(13.0, 33.0, 4.0)])
    assert arm.friction(20.0) == pytest.approx(4.0 * arm.friction(5.0))


def test_batch_matches_python_control_linear_loop():
    """ESO + linear law (lmi kernel) on a strictly proper plant, far from saturation, is a
    linear discrete loop: compare with python-control feedback + forced_response."""
    dt = 0.01
    P = control.ss(control.tf([2.0], [1.0, 0.5, 0.0]))  # y'' = -0.5 y' + 2 u
    eso = ExtendedStateObserver(relative_degree=2, bandwidth=20.0, dt=dt, b0=2.0)
    sec = eso.linear_controller([4.0, 4.0])
    doc = {"dt": dt, "actuator": {"u_min": -1e6, "u_max": 1e6}, "lmi": sec}
    c = sec["controller"]
    N = 800
    t = np.arange(N) * dt
    d_in = 0.3 * np.sin(3 * t)
    resp = simulate_lti_batch([P], doc, kind="lmi", t_final=N * dt, input_disturbance=d_in)
    # reference: controller z+ = (F + Gu K) z + Gy y, u = K z ; plant x+ = Ad x + Bd (u + d)
    K, F, Gu, Gy = (np.asarray(c[key]) for key in ("K", "F", "Gu", "Gy"))
    Cd = control.ss(F + Gu @ K, Gy, K, 0, dt)
    Pd = control.c2d(P, dt, "zoh")
    loop = control.feedback(Pd, Cd, sign=+1)  # u = Cd y + d
    y_ref = control.forced_response(loop, T=t, U=d_in).outputs
    np.testing.assert_allclose(resp.y[0], y_ref, atol=LINEAR_TOL)


def test_batch_shapes_and_decimation():
    sys = control.ss(control.tf([1.0], [1.0, 1.0]))
    eso = ExtendedStateObserver(relative_degree=1, bandwidth=10.0, dt=0.01, b0=1.0)
    doc = {"dt": 0.01, "actuator": {"u_min": -10.0, "u_max": 10.0},
           "lmi": eso.linear_controller([2.0])}
    full = simulate_lti_batch([sys] * 3, doc, kind="lmi", t_final=2.0,
                              output_disturbance=np.ones((3, 200)), noise_std=0.01, seed=1)
    dec = simulate_lti_batch([sys] * 3, doc, kind="lmi", t_final=2.0,
                             output_disturbance=np.ones((3, 200)), noise_std=0.01, seed=1,
                             decimate=10)
    assert full.y.shape == (3, 200) and dec.y.shape == (3, 20)
    np.testing.assert_array_equal(dec.u, full.u[:, ::10])
    np.testing.assert_allclose(dec.stats["tv"], np.abs(np.diff(full.u, axis=1)).sum(axis=1))
    # per-scenario seeds: different noise per scenario, reproducible per seed
    assert not np.allclose(full.y_meas[0], full.y_meas[1])
    with pytest.raises(DimensionError):
        simulate_lti_batch([sys], doc, kind="lmi", t_final=2.0, output_disturbance=np.ones(7))


def test_generic_simulate_matches_batch():
    sys = control.ss(control.tf([1.0], [1.0, 1.0, 0.0]))
    eso = ExtendedStateObserver(relative_degree=2, bandwidth=15.0, dt=0.01, b0=1.0)
    doc = {"dt": 0.01, "actuator": {"u_min": -10.0, "u_max": 10.0},
           "lmi": eso.linear_controller([4.0, 4.0])}
    from designer.runtime import Controller

    t = np.arange(300) * 0.01
    d = np.where(t > 0.5, 1.0, 0.0)
    a = simulate(LTIPlant(sys), Controller.from_design(doc, kind="lmi"), dt=0.01, t_final=3.0,
                 output_disturbance=d)
    b = simulate_lti_batch([sys], doc, kind="lmi", t_final=3.0, output_disturbance=d)
    np.testing.assert_allclose(a.u, b.u[0], atol=1e-12)


# ---------------------------------------------------------------- metrics
TAU = 0.5


def test_metrics_first_order_decay_closed_form():
    dt = 1e-3
    t = np.arange(0, 10, dt)
    e = np.vstack([np.exp(-t / TAU), -2 * np.exp(-t / TAU)])
    u = np.vstack([np.sin(2 * np.pi * t), np.zeros_like(t)])
    m = closed_loop_metrics(t, e, u)
    # IAE = Σ e dt: geometric sum dt (1 − q^N) / (1 − q), q = exp(−dt/τ) (≈ τ);
    # settling 2 %: τ ln 50
    q, n = np.exp(-dt / TAU), t.size
    np.testing.assert_allclose(m.iae, np.array([1, 2]) * dt * (1 - q**n) / (1 - q), rtol=1e-10)
    np.testing.assert_allclose(m.ise, np.array([1, 4]) * dt * (1 - q ** (2 * n)) / (1 - q**2),
                               rtol=1e-10)
    np.testing.assert_allclose(m.settling_time, TAU * np.log(50), atol=dt)
    np.testing.assert_allclose(m.overshoot_percent, 0.0)
    np.testing.assert_allclose(m.max_abs_e, [1, 2])
    # total variation of sin over 10 periods = 40 (closed form), energy = ∫ sin² = 5
    assert m.tv[0] == pytest.approx(40.0, rel=1e-3)
    assert m.energy[0] == pytest.approx(5.0, rel=1e-3)


@pytest.mark.parametrize("zeta", [0.2, 0.5])
def test_metrics_overshoot_second_order_closed_form(zeta):
    """Error of a 2nd-order step response: e = e^{−σt}(cos ωd t + σ/ωd sin ωd t);
    overshoot = exp(−ζπ/√(1−ζ²))."""
    wn = 2.0
    s, wd = zeta * wn, wn * np.sqrt(1 - zeta**2)
    t = np.arange(0, 30, 1e-4)
    e = np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t))
    m = closed_loop_metrics(t, e, np.zeros_like(t))
    assert m.overshoot_percent[0] == pytest.approx(
        100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)), rel=1e-4)


def test_metrics_never_settles_and_event_time():
    t = np.arange(0, 5, 0.01)
    e = np.where(t < 1.0, 0.0, np.sin(3 * t))
    m = closed_loop_metrics(t, e, np.zeros_like(t), t_event=1.0)
    assert np.isinf(m.settling_time[0])
    with pytest.raises(DimensionError):
        closed_loop_metrics(t, e[:-1], e[:-1])


# ---------------------------------------------------------------- sampled plants, units, faults
@pytest.mark.parametrize("D", [0.0, 0.3])
def test_sampled_batch_equals_sampled_model(D):
    """The simulator's own sampling of continuous plants is SampledModel's exact ZOH with the
    runtime timing (Franklin–Powell), 1e-12."""
    from designer.simulation.plants import sampled_batch
    from identification.sampled import SampledModel

    rng = np.random.default_rng(5)
    A = rng.normal(size=(4, 3, 3)) - 2 * np.eye(3)
    B = rng.normal(size=(4, 3, 1))
    C = rng.normal(size=(4, 1, 3))
    Dm = np.full((4, 1, 1), D)
    Ad, Bd, Cd = sampled_batch(A, B, C, Dm, 0.05)
    for s in range(4):
        a, b, c = SampledModel.from_continuous(A[s], B[s], C[s], Dm[s], 0.05).augmented()
        np.testing.assert_allclose(Ad[s], a, atol=1e-12)
        np.testing.assert_allclose(Bd[s], b[:, 0], atol=1e-12)
        np.testing.assert_allclose(Cd[s], c[0], atol=1e-12)


def test_batch_takes_discrete_triples_sampled_models_and_their_convex_combinations():
    from designer.control.deploy import observer_form_controller
    from identification.sampled import SampledModel

    dt = 0.01
    sys = control.ss(control.tf([2.0, 1.0], [1.0, 0.9, 4.0]))
    eso = ExtendedStateObserver(relative_degree=1, bandwidth=15.0, dt=dt, b0=2.0)
    sec = observer_form_controller(eso.Phi, eso.Gamma, [[-2.0, -0.5]])
    doc = {"dt": dt, "actuator": {"u_min": -50.0, "u_max": 50.0}, "lmi": {"controller": sec}}
    d = 0.5 * (np.arange(500) > 50)
    kw = dict(kind="lmi", t_final=5.0, output_disturbance=d, input_disturbance=0.1)
    cont = simulate_lti_batch([sys], doc, **kw)
    m = SampledModel.from_continuous(sys.A, sys.B, sys.C, sys.D, dt)
    disc = simulate_lti_batch(m.augmented(), doc, **kw)
    sm = simulate_lti_batch([m], doc, **kw)
    np.testing.assert_allclose(disc.u, cont.u, atol=1e-12)
    np.testing.assert_allclose(sm.u, cont.u, atol=1e-12)
    # vertices with different dead times share one padded state; an interior point is the
    # convex combination of the vertex triples (the polytope's meaning)
    m1 = SampledModel.from_continuous(sys.A, sys.B, sys.C, sys.D, dt, dead_time_s=2.5 * dt)
    both = simulate_lti_batch([m, m1], doc, **kw)
    assert both.fault_code.tolist() == [0, 0]
    np.testing.assert_allclose(both.u[0], cont.u[0], atol=1e-12)
    A, B, C = (np.stack(x) for x in zip(m.padded(m1.memory).augmented(), m1.augmented(),
                                         strict=True))
    mid = simulate_lti_batch((0.5 * (A[0] + A[1]), 0.5 * (B[0] + B[1]), 0.5 * (C[0] + C[1])),
                             doc, **kw)
    assert np.all(np.isfinite(mid.u))
    with pytest.raises(DimensionError):
        simulate_lti_batch((A, B[:, :2], C), doc, **kw)


def test_batch_fault_stops_the_scenario_as_the_runtime_does():
    """An unstable loop leaves the sensor range: the compiled scenario stops at the sample
    where the runtime raises ControllerFault (replayed in plain Python); other scenarios go on."""
    from designer.runtime import FAULT_READING_RANGE, Controller, ControllerFault

    dt = 0.01
    sys = control.ss(control.tf([1.0], [1.0, 1.0]))
    eso = ExtendedStateObserver(relative_degree=1, bandwidth=10.0, dt=dt, b0=1.0)
    doc = {"dt": dt, "actuator": {"u_min": -10.0, "u_max": 10.0},
           "sensor": {"y_min": -5.0, "y_max": 5.0},
           "operating_point": {"u0": 0.0, "y0": 0.0}, "lmi": eso.linear_controller([2.0])}
    bad = control.ss(control.tf([-1.0], [1.0, -0.5]))  # wrong-sign gain, unstable
    resp = simulate_lti_batch([sys, bad], doc, kind="lmi", t_final=30.0,
                              output_disturbance=0.5, decimate=7)
    assert resp.fault_code.tolist() == [0, FAULT_READING_RANGE]
    assert resp.diverged.tolist() == [False, True]
    k = int(resp.fault_sample[1])
    j = -(-k // 7)
    assert np.all(np.isnan(resp.u[1, j:])) and np.all(np.isfinite(resp.u[1, :j]))
    assert np.all(np.isfinite(resp.u[0]))
    ctrl = Controller.from_design(doc, kind="lmi")
    full = simulate_lti_batch([bad], doc, kind="lmi", t_final=30.0, output_disturbance=0.5)
    with pytest.raises(ControllerFault) as info:
        for y in full.y_meas[0]:
            ctrl.step(y)
    assert info.value.sample == k == int(full.fault_sample[0])


def test_batch_works_in_absolute_units_around_the_operating_point():
    """Plant in deviation units around (u0, y0): shifting the operating point shifts y and u
    by exactly (y0, u0) and changes nothing else."""
    dt = 0.01
    sys = control.ss(control.tf([1.0], [1.0, 1.0, 1.0]))
    eso = ExtendedStateObserver(relative_degree=2, bandwidth=12.0, dt=dt, b0=1.0)
    base = {"dt": dt, "lmi": eso.linear_controller([4.0, 4.0])}
    a = simulate_lti_batch([sys], {**base, "actuator": {"u_min": -10.0, "u_max": 10.0}},
                           kind="lmi", t_final=4.0, input_disturbance=0.3)
    doc = {**base, "actuator": {"u_min": 30.0, "u_max": 50.0},
           "operating_point": {"u0": 40.0, "y0": 25.0}, "sensor": {"y_min": 0.0, "y_max": 100.0}}
    b = simulate_lti_batch([sys], doc, kind="lmi", t_final=4.0, input_disturbance=0.3)
    np.testing.assert_allclose(b.y, a.y + 25.0, atol=1e-12)
    np.testing.assert_allclose(b.u, a.u + 40.0, atol=1e-12)
    np.testing.assert_allclose(b.e, a.e, atol=1e-12)  # r defaults to y0


def test_kernel_cache_is_dropped_when_the_runtime_changes(monkeypatch):
    """numba's cache watches only the defining file: a changed designer/runtime.py must flush
    the cached kernels that inline it (the stamp holds the runtime's SHA-256)."""
    import hashlib
    from pathlib import Path

    from designer import runtime
    from designer.simulation import kernels

    stamp = Path(kernels.batch._cache._cache_path) / "kernels.runtime.sha256"
    flushed = []
    for disp in kernels._RUNTIME_USERS:
        monkeypatch.setattr(disp._cache, "flush", lambda d=disp: flushed.append(d))
    stamp.write_text("an older runtime\n")
    kernels._refresh_cache()
    digest = hashlib.sha256(Path(runtime.__file__).read_bytes()).hexdigest()
    assert stamp.read_text().strip() == digest
    assert flushed == list(kernels._RUNTIME_USERS)
    kernels._refresh_cache()  # unchanged runtime: nothing dropped
    assert len(flushed) == len(kernels._RUNTIME_USERS)
