"""Robust PID(F) baseline: rules, realization, anti-windup and the convex-concave tuner.

References: the published SIMC (Skogestad 2003, Table 1) and AMIGO (Åström & Hägglund 2006,
§7.6 – 7.7) formulas evaluated by hand; Skogestad's half rule by hand; python-control's ``c2d``
of the continuous PID terms; python-control closed loops (``control.feedback``) evaluated on a
dense grid for |S|, |T|, |K S| and poles; closed-form anti-windup recursions; the closed-form
integrated error ``IE = 1/ki`` of a load step.
"""

import math

import control
import numpy as np
import pytest

from designer.control.pid import (
    ANTI_WINDUP,
    FopdtModel,
    PidGains,
    amigo,
    half_rule,
    loop_margins,
    pid_initial_state,
    pid_step,
    simc,
    tune_pid,
)
from identification.errors import ConfigError, DimensionError, IdentificationError

DT = 0.05  # s; 20 samples of the unit delay of the benchmark plants
#: Rule formulas evaluated by hand to 4-5 significant digits.
HAND_TOL = 1e-4
#: Exact algebra (realizations, recursions) up to rounding.
EXACT_TOL = 1e-9
#: A peak between the design grid's points (400 log points) may exceed the bound by this much.
GRID_TOL = 0.01
#: Dense, independent evaluation grid of the references (not the tuner's grid).
W_DENSE = np.geomspace(1e-3, math.pi / DT, 6000)


def _fotd(K, T, L, dt=DT):
    """ZOH sampling of ``K e^{-Ls}/(Ts + 1)`` (delay a whole number of samples)."""
    n = int(round(L / dt))
    return control.c2d(control.tf([K], [T, 1]), dt) * control.tf([1], [1] + [0] * n, dt)


def _integrating(Kv, L, dt=DT):
    """ZOH sampling of ``Kv e^{-Ls}/s``."""
    n = int(round(L / dt))
    return control.tf([Kv * dt], [1, -1], dt) * control.tf([1], [1] + [0] * n, dt)


def _peaks(plant, gains, dt=DT):
    """|S|, |T|, |KS| peaks and the closed-loop spectral radius, by python-control only."""
    c = control.tf(*_c_poly(gains, dt), dt)  # built from the formula, not from PidGains.discrete
    loop = control.tf(plant) * c
    s = control.feedback(control.tf([1], [1], dt), loop)
    t = control.feedback(loop, 1)
    ks = control.feedback(c, control.tf(plant))
    z = np.exp(1j * W_DENSE * dt)
    rho = np.max(np.abs(control.ss(t).poles()))
    return (np.max(np.abs(s(z))), np.max(np.abs(t(z))), np.max(np.abs(ks(z))), rho)


def _c_poly(g, dt):
    """``kp + ki dt/(z-1) + kd (z-1)/((tf+dt) z - tf)`` with numpy polynomial algebra."""
    d1, d2 = np.array([1.0, -1.0]), np.array([g.tf + dt, -g.tf])
    den = np.polymul(d1, d2)
    num = g.kp * den + np.concatenate([[0.0], g.ki * dt * d2]) + g.kd * np.polymul(d1, d1)
    return num, den


# -------------------------------------------------------------------------- rules
# Åström & Hägglund 2006 test batch: FOTD e^{-s}/(Ts+1) and the integrating e^{-s}/s.
# Hand values: SIMC with tau_c = theta; AMIGO PI / PID (see the docstring of amigo).
RULES = [
    # model, rule, structure, (kp, ki, kd)
    (FopdtModel(1.0, 1.0, 1.0), simc, "pi", (0.5, 0.5, 0.0)),
    (FopdtModel(1.0, 10.0, 1.0), simc, "pi", (5.0, 0.625, 0.0)),          # tauI = 4(tc+θ) = 8
    (FopdtModel(1.0, math.inf, 1.0, integrating=True), simc, "pi", (0.5, 0.0625, 0.0)),
    (FopdtModel(1.0, 1.0, 1.0, tau2=0.5), simc, "pid", (0.75, 0.5, 0.25)),  # series -> parallel
    (FopdtModel(1.0, 1.0, 1.0), amigo, "pi", (0.25, 0.25, 0.0)),           # Ti = 0.35 + 0.65
    (FopdtModel(1.0, 10.0, 1.0), amigo, "pi", (2.823554, 2.823554 / 6.076872, 0.0)),
    (FopdtModel(1.0, 1.0, 1.0), amigo, "pid", (0.65, 0.65 * 1.1 / 1.2, 0.65 * 0.5 / 1.3)),
    (FopdtModel(1.0, math.inf, 1.0, integrating=True), amigo, "pi", (0.35, 0.35 / 13.4, 0.0)),
    (FopdtModel(1.0, math.inf, 1.0, integrating=True), amigo, "pid", (0.45, 0.45 / 8, 0.225)),
]


@pytest.mark.parametrize(("model", "rule", "structure", "expected"), RULES)
def test_rules_reproduce_published_formulas(model, rule, structure, expected):
    g = rule(model, structure=structure)
    np.testing.assert_allclose([g.kp, g.ki, g.kd], expected, rtol=HAND_TOL)
    assert (g.tf > 0) == (g.kd > 0)


def test_simc_gain_scales_inversely_with_plant_gain():
    # Skogestad 2003: Kc ∝ 1/k; a negative plant gain gives negative gains
    g1 = simc(FopdtModel(2.0, 1.0, 1.0))
    g2 = simc(FopdtModel(-4.0, 1.0, 1.0))
    np.testing.assert_allclose([g2.kp, g2.ki], [-g1.kp / 2, -g1.ki / 2], rtol=EXACT_TOL)


def test_half_rule_continuous_by_hand():
    # Skogestad 2003 §3.1: 1/((s+1)(0.2s+1)(0.1s+1)) e^{-0.5s}
    p = control.tf([1], np.polymul(np.polymul([1, 1], [0.2, 1]), [0.1, 1]))
    m1 = half_rule(p, delay=0.5)
    assert (m1.k, m1.tau, m1.theta) == pytest.approx((1.0, 1.1, 0.7), rel=EXACT_TOL)
    m2 = half_rule(p, order=2, delay=0.5)
    assert (m2.tau, m2.tau2, m2.theta) == pytest.approx((1.0, 0.25, 0.55), rel=EXACT_TOL)
    # a RHP zero (-0.5 s + 1) adds its inverse-response time to the delay
    m3 = half_rule(control.tf([-0.5, 1], np.polymul([2, 1], [0.3, 1])))
    assert (m3.tau, m3.theta) == pytest.approx((2.15, 0.65), rel=EXACT_TOL)


def test_half_rule_discrete_recovers_sampled_fotd():
    # ZOH sampling of e^{-s}/(2s+1): tau exact, delay plus half a sample for the hold
    m = half_rule(_fotd(1.5, 2.0, 1.0))
    assert (m.k, m.tau, m.theta) == pytest.approx((1.5, 2.0, 1.0 + DT / 2), rel=1e-9)
    mi = half_rule(_integrating(0.7, 1.0))
    assert mi.integrating and (mi.k, mi.theta) == pytest.approx((0.7, 1.0 + DT / 2), rel=1e-9)


def test_half_rule_discrete_triple_lag_and_rhp_zero():
    # ZOH of 1/(s+1)^3: tau = 1 + 1/2, theta = 1/2 + 1 + dt/2 (the sampling zeros ignored)
    m = half_rule(BATCH["lag3"])
    # rel 2e-4: numpy.roots splits the triple pole by ~6e-6, which moves tau by ~1e-4
    assert (m.k, m.tau, m.theta) == pytest.approx((1.0, 1.5, 1.5 + DT / 2), rel=2e-4)
    # (1 - 0.5 s): the sampled zero outside the unit circle adds about 0.5 s to the delay
    m2 = half_rule(BATCH["nmp"])
    assert m2.theta == pytest.approx(2.0 + DT / 2, rel=0.02)  # the sampled zero moves slightly


def test_half_rule_refuses_oscillating_plant():
    with pytest.raises(IdentificationError, match="complex poles"):
        half_rule(control.tf([1], [1, 0.2, 1]))


# -------------------------------------------------------------------- realization
GAINS = [PidGains(1.3, 0.7, 0.25, 0.04), PidGains(0.8, 2.0, 0.0, 0.0), PidGains(2.0, 0.5, 0.4, 0.0)]


@pytest.mark.parametrize("g", GAINS)
def test_discrete_matches_c2d_of_continuous_terms(g):
    # reference: python-control c2d — forward Euler of ki/s, backward difference of the filter
    ref = g.kp + control.c2d(control.tf([g.ki], [1, 0]), DT, "euler")
    if g.kd:
        if g.tf > 0:
            ref = ref + control.c2d(control.tf([g.kd, 0], [g.tf, 1]), DT, "backward_diff")
        else:  # pure backward difference kd (z - 1)/(z dt)
            ref = ref + control.tf([g.kd, -g.kd], [DT, 0], DT)
    z = np.exp(1j * W_DENSE * DT)
    np.testing.assert_allclose(g.discrete(DT)(z), ref(z), rtol=EXACT_TOL)


def test_two_dof_realization_and_step_function_agree():
    # the state-space (r, y) -> u realization, its transfer functions, and pid_step unsaturated
    g = PidGains(1.3, 0.7, 0.25, 0.04, b=0.6, c=0.3)
    sys = g.discrete_2dof(DT)
    z = np.exp(1j * W_DENSE[::50] * DT)
    resp = np.array([sys(zi) for zi in z])  # (n, 1, 2)
    ref_y = -g.discrete(DT)(z)
    ref_r = (g.kp * g.b + control.tf([g.ki * DT], [1, -1], DT)(z)
             + g.c * control.tf([g.kd, -g.kd], [g.tf + DT, -g.tf], DT)(z))
    np.testing.assert_allclose(resp[:, 0, 1], ref_y, rtol=EXACT_TOL)
    np.testing.assert_allclose(resp[:, 0, 0], ref_r, rtol=EXACT_TOL)

    rng = np.random.default_rng(7)
    n = 200
    r, y = rng.normal(size=n), rng.normal(size=n)
    u_ss = control.forced_response(sys, np.arange(n) * DT, np.vstack([r, y]),
                                   X0=[0.0, 0.0, g.c * r[0] - y[0]]).outputs.reshape(-1)
    state = pid_initial_state(y[0], r[0], g.c)
    u_step = [pid_step(state, y[k], r[k], g.kp, g.ki, g.kd, g.tf, g.b, g.c, 0.0, 0.0, DT,
                       -1e9, 1e9, ANTI_WINDUP["conditional"], 1.0) for k in range(n)]
    np.testing.assert_allclose(u_step, u_ss, atol=1e-10)


# ---------------------------------------------------------------------- anti-windup
@pytest.mark.parametrize("aw", ["none", "conditional", "back_calculation"])
def test_anti_windup_closed_form_under_saturation(aw):
    # constant error e = 1 (r = 1, y = 0), kp = ki = 1, kd = 0, u_max = 0.5: always saturated
    kp, ki, dt, u_max, tt = 1.0, 1.0, 0.1, 0.5, 1.0
    state = pid_initial_state(0.0, 1.0)
    integ = []
    for _ in range(60):
        u = pid_step(state, 0.0, 1.0, kp, ki, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, dt, -u_max, u_max,
                     ANTI_WINDUP[aw], tt)
        assert u == u_max
        integ.append(state[0])
    k = np.arange(1, 61)
    if aw == "none":
        ref = k * ki * dt  # I(k) = k ki dt e: winds up linearly
    elif aw == "conditional":
        ref = np.zeros(60)  # frozen at 0: u_unsat = 1 > u_max and ki e > 0
    else:
        # I(k+1) = I + ki dt e + dt/tt (u_max - kp e - I): I* = u_max - kp e + tt ki e
        i_star = u_max - kp + tt * ki
        ref = i_star * (1 - (1 - dt / tt) ** k)
    np.testing.assert_allclose(integ, ref, atol=EXACT_TOL)


def test_conditional_integration_leaves_saturation_at_once():
    # after a long saturated stretch the error reverses: with conditional integration the
    # command leaves the limit on the first sample (the integral did not wind up)
    kp, ki, dt = 1.0, 1.0, 0.1
    out = {}
    for aw in ("none", "conditional"):
        state = pid_initial_state(0.0, 1.0)
        for _ in range(100):
            pid_step(state, 0.0, 1.0, kp, ki, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, dt, -0.5, 0.5,
                     ANTI_WINDUP[aw], 1.0)
        out[aw] = pid_step(state, 1.2, 1.0, kp, ki, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, dt, -0.5, 0.5,
                           ANTI_WINDUP[aw], 1.0)
    assert out["conditional"] == pytest.approx(-0.2, abs=EXACT_TOL)  # kp e + I = -0.2 + 0
    assert out["none"] == 0.5  # I = 10 keeps it saturated


@pytest.mark.parametrize("seed", range(3))
def test_loop_margins_against_python_control(seed):
    # random stable plants with feedthrough; peaks and poles of control.feedback loops
    rng = np.random.default_rng(seed)
    plant = control.drss(4, 1, 1)
    plant.dt = DT
    plant.D[:] = rng.uniform(-0.3, 0.3)
    g = PidGains(*rng.uniform(0.05, 0.5, 3), tf=rng.uniform(0, 0.1))
    m = loop_margins(plant, g, DT, w=W_DENSE)
    ms, mt, ks, rho = _peaks(plant, g)
    np.testing.assert_allclose([m.ms, m.mt, m.ks, m.spectral_radius], [ms, mt, ks, rho], rtol=1e-8)
    assert m.stable == (rho < 1)


# --------------------------------------------------------------------------- tuner
BENCH = {"fotd_T1": _fotd(1.0, 1.0, 1.0), "fotd_T10": _fotd(1.0, 10.0, 1.0),
         "integrating": _integrating(1.0, 1.0)}
#: more of the test batch: multiple lag 1/(s+1)^3 and non-minimum phase (1-0.5s)/(s+1)^3
BATCH = {**BENCH,
         "lag3": control.c2d(control.tf([1], np.poly([-1, -1, -1])), DT),
         "nmp": control.c2d(control.tf([-0.5, 1], np.poly([-1, -1, -1])), DT)}


@pytest.mark.parametrize("name", ["fotd_T1", "integrating", "lag3", "nmp"])
def test_tuned_pid_meets_ms_target_single_plant(name):
    plant = BATCH[name]
    d = tune_pid([plant], dt=DT, ms=1.4, mt=1.4, tf=2 * DT)
    assert d.status == "converged", d.reason
    ms, mt, _, rho = _peaks(plant, d.gains)
    assert rho < 1
    assert ms <= 1.4 * (1 + GRID_TOL) and mt <= 1.4 * (1 + GRID_TOL)
    assert ms >= 1.4 * (1 - GRID_TOL)  # the bound is active at the maximal ki
    assert d.ms == pytest.approx(ms, rel=GRID_TOL)  # the design's own report agrees
    # ki increased monotonically along the iterations (convex-concave procedure)
    kis = [h.ki for h in d.history]
    assert all(b >= a * (1 - 1e-9) for a, b in zip(kis, kis[1:], strict=False))


@pytest.mark.parametrize("name", list(BENCH))
@pytest.mark.parametrize("rule", [simc, amigo])
def test_tuned_pi_at_least_the_rule_ki_at_equal_robustness(name, rule):
    # at the rule's own Ms and Mt (python-control), the tuned PI has ki >= the rule's
    plant = BENCH[name]
    g0 = rule(plant)
    ms0, mt0, _, _ = _peaks(plant, g0)
    d = tune_pid([plant], dt=DT, ms=ms0 * (1 + GRID_TOL), mt=max(mt0, 1.05) * (1 + GRID_TOL),
                 structure="pi", start=g0)
    assert d.status == "converged", d.reason
    assert d.start == PidGains(g0.kp, g0.ki, 0.0, g0.tf)  # the rule itself was feasible
    assert d.gains.ki >= g0.ki
    ms, _, _, rho = _peaks(plant, d.gains)
    assert rho < 1 and ms <= ms0 * (1 + 2 * GRID_TOL)


def test_tuned_pi_matches_brute_force_optimum():
    # independent reference: max ki over a (kp, ki) search (kp grid, bisection on ki) with
    # |S| <= 1.4 on a dense grid of python-control's response of the plant
    plant, ms = BENCH["fotd_T1"], 1.4
    w = np.geomspace(1e-2, math.pi / DT, 1500)
    z = np.exp(1j * w * DT)
    pz = control.tf(plant)(z)

    def ok(kp, ki):
        return np.max(np.abs(1.0 / (1.0 + pz * (kp + ki * DT / (z - 1))))) <= ms

    best = 0.0
    for kp in np.arange(0.0, 1.2, 0.02):
        if not ok(kp, 1e-9):
            continue
        lo, hi = 0.0, 3.0
        for _ in range(25):
            lo, hi = ((lo + hi) / 2, hi) if ok(kp, (lo + hi) / 2) else (lo, (lo + hi) / 2)
        best = max(best, lo)
    d = tune_pid([plant], dt=DT, ms=ms, mt=None, structure="pi")
    assert d.status == "converged", d.reason
    # the search is a lower bound up to its kp step (ki_max(kp) is flat at the optimum)
    assert d.gains.ki == pytest.approx(best, rel=0.01)
    assert d.gains.ki >= best * (1 - 1e-3)


FAMILY = [_fotd(1.0, 1.0, 1.0), _fotd(1.5, 2.0, 0.8), _fotd(0.7, 0.6, 1.2), _fotd(1.2, 3.0, 1.0)]


def test_several_plants_ms_mt_within_targets():
    d = tune_pid(FAMILY, dt=DT, ms=1.4, mt=1.3, tf=2 * DT)
    assert d.status == "converged", d.reason
    peaks = [_peaks(p, d.gains) for p in FAMILY]
    for ms, mt, _, rho in peaks:
        assert rho < 1
        assert ms <= 1.4 * (1 + GRID_TOL) and mt <= 1.3 * (1 + GRID_TOL)
    assert max(p[0] for p in peaks) >= 1.4 * (1 - GRID_TOL)  # one plant sets the bound
    np.testing.assert_allclose([m.ms for m in d.margins], [p[0] for p in peaks], rtol=GRID_TOL)
    np.testing.assert_allclose([m.mt for m in d.margins], [p[1] for p in peaks], rtol=GRID_TOL)
    np.testing.assert_allclose([m.spectral_radius for m in d.margins], [p[3] for p in peaks],
                               rtol=1e-8)  # closed-loop poles: python-control feedback
    # the shared design is no better on any plant than a design for that plant alone
    alone = tune_pid([FAMILY[2]], dt=DT, ms=1.4, mt=1.3, tf=2 * DT)
    assert d.gains.ki <= alone.gains.ki * (1 + 1e-6)


def test_noise_to_control_bound_holds():
    limit = 1.5
    free = tune_pid(FAMILY[:2], dt=DT, ms=1.4, mt=1.4, tf=2 * DT)
    d = tune_pid(FAMILY[:2], dt=DT, ms=1.4, mt=1.4, tf=2 * DT, noise_to_control=limit)
    assert d.status == "converged", d.reason
    assert max(_peaks(p, free.gains)[2] for p in FAMILY[:2]) > limit  # the bound matters
    for p in FAMILY[:2]:
        ms, _, ks, rho = _peaks(p, d.gains)
        assert rho < 1 and ms <= 1.4 * (1 + GRID_TOL) and ks <= limit * (1 + GRID_TOL)
    assert d.gains.ki < free.gains.ki


def test_design_section_for_gains_json():
    d = tune_pid([FAMILY[0]], dt=DT, tf=2 * DT, max_iter=3)
    sec = d.section()
    assert {"kp", "ki", "kd", "tf", "b", "c", "anti_windup", "status"} <= set(sec)  # DESIGN.md
    assert (sec["kp"], sec["ki"], sec["kd"]) == (d.gains.kp, d.gains.ki, d.gains.kd)
    assert sec["achieved"]["ms"] == d.ms and sec["tracking_time_s"] is None
    bc = d.section("back_calculation")
    g = d.gains
    assert bc["tracking_time_s"] == pytest.approx(math.sqrt((g.kp / g.ki) * (g.kd / g.kp)),
                                                  rel=EXACT_TOL)  # sqrt(Ti Td)
    with pytest.raises(ConfigError, match="anti_windup"):
        d.section("clamp")


def test_integrated_error_of_load_step_is_one_over_ki():
    # closed form IE = 1/ki (forward-Euler integral), python-control simulation as reference
    plant = BENCH["fotd_T1"]
    d = tune_pid([plant], dt=DT, tf=2 * DT)
    g = d.gains
    c = control.tf(*_c_poly(g, DT), DT)
    n = int(60 / DT)
    y = control.forced_response(control.feedback(plant, c), np.arange(n) * DT, np.ones(n)).outputs
    assert np.sum(y) * DT == pytest.approx(1.0 / g.ki, rel=1e-3)  # e = -y


def test_iae_load_objective_improves_iae_and_keeps_constraints():
    # the IAE stage starts from the maximal-ki design and may only lower the worst IAE
    plants = FAMILY[:2]
    d_ki = tune_pid(plants, dt=DT, tf=2 * DT)
    d = tune_pid(plants, dt=DT, tf=2 * DT, objective="iae_load", iae_horizon_s=15.0)
    assert d.status == "converged", d.reason
    n = int(round(15.0 / DT))

    def iae(g):  # python-control simulation of a unit load step at the plant input
        c = control.tf(*_c_poly(g, DT), DT)
        return max(np.sum(np.abs(control.forced_response(
            control.feedback(p, c), np.arange(n) * DT, np.ones(n)).outputs)) * DT for p in plants)

    # a real improvement (1.7 % here: for a well-damped loop IE = 1/ki is close to the IAE,
    # Åström & Hägglund 2006 §4.4), far above the solver's 1e-8
    assert iae(d.gains) < iae(d_ki.gains) * (1 - 0.005)
    assert d.history[-1].objective == pytest.approx(iae(d.gains), rel=1e-6)
    for p in plants:
        ms, mt, _, rho = _peaks(p, d.gains)
        assert rho < 1 and ms <= 1.4 * (1 + GRID_TOL) and mt <= 1.4 * (1 + GRID_TOL)


def test_impossible_target_is_infeasible():
    # e^{-s}/(s - 1): an unstable pole p and a delay L force max|T| >= e^{pL} = 2.72
    # (Skogestad & Postlethwaite 2005, §5.8); Mt = 1.4 cannot be met by any controller
    plant = _fotd(1.0, -1.0, 1.0)
    d = tune_pid([plant], dt=DT, ms=1.4, mt=1.4, tf=2 * DT)
    assert d.status == "infeasible" and d.gains is None
    assert "meets" in d.reason


@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"plants": [control.tf([1], [1, 1])]}, ConfigError, r"plants\[0\]"),
    ({"plants": [control.tf([1], [1, -0.5], 0.1)]}, ConfigError, r"plants\[0\]: sample time"),
    ({"plants": [control.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), 0, DT)]}, DimensionError, "SISO"),
    ({"ms": 1.0}, ConfigError, "ms must be > 1"),
    ({"mt": 0.9}, ConfigError, "mt must be > 1"),
    ({"objective": "ise"}, ConfigError, "objective"),
    ({"max_iter": 0}, ConfigError, "max_iter"),
    ({"objective": "iae_load", "iae_horizon_s": 1e4}, ConfigError, "iae_horizon_s"),
    ({"w": [1.0, 1e4]}, ConfigError, "w must"),
    ({"tf": -0.1}, ConfigError, "tf must"),
    ({"noise_to_control": 1.0, "noise_from_rad_s": 1e5}, ConfigError, "noise_from_rad_s"),
    ({"start": PidGains(1.0, 0.0, 0.0, 0.0)}, ConfigError, "start: ki"),
])
def test_tune_pid_errors_name_their_parameter(kwargs, exc, match):
    args = {"plants": [FAMILY[0]], "dt": DT, **kwargs}
    with pytest.raises(exc, match=match):
        tune_pid(args.pop("plants"), **args)


def test_gains_validation():
    with pytest.raises(ConfigError, match="tf must be >= 0"):
        PidGains(1.0, 1.0, 0.1, -1.0)
    with pytest.raises(ConfigError, match="kp must be finite"):
        PidGains(float("nan"), 1.0, 0.0, 0.0)
    assert PidGains(1, 2, 0, 0).to_dict() == {"kp": 1.0, "ki": 2.0, "kd": 0.0, "tf": 0.0,
                                              "b": 1.0, "c": 0.0}
