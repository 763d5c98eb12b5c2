"""Reproductions of the thesis's simulation studies (chapters 3 and 4) and the side-by-side
comparison of RFL + HOSM observer, ADRC and sliding-mode baselines.

Sliding-mode trajectories are not bit-reproducible across discretizations: every check is a
bound or an RMS over a window, never a pointwise sample.
"""

from dataclasses import replace

import numpy as np
import pytest

from designer.control.laws import (
    LinearChainLaw,
    ObserverController,
    SMCLaw,
    SmoothTwistingController,
    SuperTwistingLaw,
    TwistingLaw,
    chain_gains,
    rfl_controller,
)
from designer.control.observers import (
    DriftObserver,
    ExtendedStateObserver,
    StateDisturbanceObserver,
)
from designer.simulation.closed_loop import (
    simulate,
    simulate_lti_batch,
    simulate_smooth_twisting_lti,
)
from designer.simulation.metrics import closed_loop_metrics
from designer.simulation.plants import DC_MOTOR_TABLE_3_1, LTIPlant, LuGreArm, dc_motor

MOTOR = DC_MOTOR_TABLE_3_1
#: The motor's electrical time constant is L0/R = 2 ms and its drift f moves at up to
#: ~2e5 rad/s³ (i' through R): with the control held over a sample the drift mismatch is
#: ~|f'| dt / 2, so the loop is sampled at 100 kHz (1e-4 s leaves ~1 rad/s² of mismatch,
#: comparable to the smooth law's own commands, and a visible tracking error).
DT_MOTOR = 1e-5
L_MOTOR = 1e6
T_FINAL_CH3 = 12.0
#: |f − f̂| / max|f| after convergence
DRIFT_REL_TOL = 1e-5
#: 2nd-order prefiltered speed step (thesis 3.4: "a second order low-pass pre-filter")
STEP_AMP, PREFILTER_WN = 10.0, 5.0
T_PERT = 5.0  # R and B +100 % (thesis Fig. 3.10), ramped in over T_RAMP
T_RAMP = 1.0
N_RAMP = 5000


def _step_ref(t):
    """ω_r = A(1 − (1 + ωn t) e^{−ωn t}) and its derivatives (closed form)."""
    a, w = STEP_AMP, PREFILTER_WN
    ex = np.exp(-w * t)
    return np.array([a * (1 - (1 + w * t) * ex), a * w * w * t * ex,
                     a * w * w * ex * (1 - w * t)])


def _sine_ref(t):
    return np.array([STEP_AMP * np.sin(t), STEP_AMP * np.cos(t), -STEP_AMP * np.sin(t)])


def _smooth_step(s):
    """0 → 1 as a half cosine over s ∈ [0, 1] (continuous first derivative)."""
    s = np.clip(s, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * s))


def _pert_factor(t):
    """1 before T_PERT, 2 after T_PERT + T_RAMP: a half-cosine sampled in N_RAMP segments."""
    j = np.clip(np.floor((t - T_PERT) / T_RAMP * N_RAMP) + 1, 0, N_RAMP)
    return 1.0 + _smooth_step(j / N_RAMP)


def _motor_plant(perturb: bool):
    """Piecewise-LTI motor; R and B doubled smoothly over T_RAMP when perturbed.

    An abrupt doubling is a jump of the drift (|Δf| ≈ b ΔR i ≈ 5e4 rad/s²) and a linear
    ramp a jump of f', both outside the order-2 observer's assumption |f''| ≤ L; they kick
    the error before the observer re-converges. Hence a half-cosine change (a warming
    motor, a brake applied progressively), |f''| ≈ 2.5e5 < L.
    """
    if not perturb:
        return LTIPlant(dc_motor(MOTOR))
    sched = []
    for j in range(N_RAMP):
        k = 1.0 + float(_smooth_step((j + 1) / N_RAMP))
        sched.append((T_PERT + T_RAMP * j / N_RAMP,
                      dc_motor(replace(MOTOR, R=k * MOTOR.R, B=k * MOTOR.B))))
    return LTIPlant(dc_motor(MOTOR), schedule=sched)


def _motor_drift(t, x, u, ref, perturb):
    """True drift of σ'' = f + b u (σ = ω − ω_r) from eq. 3.4.1: f = ω'' − b u − ω_r''."""
    k = _pert_factor(t) if perturb else 1.0
    R, B = k * MOTOR.R, k * MOTOR.B
    i, w = x[:, 0], x[:, 1]
    di = (u - R * i - MOTOR.Ke * w) / MOTOR.L0
    dw = (MOTOR.Kt * i - B * w) / MOTOR.J
    ddw = (MOTOR.Kt * di - B * dw) / MOTOR.J
    return ddw - MOTOR.b * u - ref(t)[2]


def _run_smooth_twisting(ref, perturb, t_final=T_FINAL_CH3):
    obs = DriftObserver(order=2, L=L_MOTOR, dt=DT_MOTOR, b=MOTOR.b)
    ctrl = SmoothTwistingController(b=MOTOR.b, k1=5.0, k2=6.0, p=3.0, observer=obs)
    t = np.arange(int(round(t_final / DT_MOTOR))) * DT_MOTOR
    resp = simulate_smooth_twisting_lti(_motor_plant(perturb), ctrl, dt=DT_MOTOR,
                                        t_final=t_final, reference=ref(t)[:2].T)
    resp.log["f"] = _motor_drift(resp.t, resp.x, resp.u, ref, perturb)
    return resp


# ------------------------------------------------------------------ chapter 3
@pytest.fixture(scope="module", params=["step", "sine"])
def chapter3(request):
    ref = _step_ref if request.param == "step" else _sine_ref
    return request.param, _run_smooth_twisting(ref, False), _run_smooth_twisting(ref, True)


def _drift_error(resp, t0, t1):
    w = (resp.t >= t0) & (resp.t < t1)
    f = resp.log["f"]
    return np.max(np.abs(f[w] - resp.log["f_hat"][w])) / np.max(np.abs(f))


def test_ch3_drift_estimate_converges_within_one_second(chapter3):
    """Thesis Fig. 3.3 / 3.7: the drift is tracked in less than one second."""
    _, nom, _ = chapter3
    assert _drift_error(nom, 0.0, 0.2) > DRIFT_REL_TOL * 100  # not converged from the start
    assert _drift_error(nom, 1.0, nom.t[-1] + 1) < DRIFT_REL_TOL


def test_ch3_tracking_error_bounds(chapter3):
    """Smooth twisting, k1 = 5, k2 = 6, p = 3: the error RMS shrinks window by window and
    ends small; the control is continuous (its total variation is that of a smooth signal:
    at most a few times its range per reference period)."""
    kind, nom, _ = chapter3
    e = np.abs(nom.e)
    rms = [np.sqrt(np.mean(e[(nom.t >= a) & (nom.t < a + 2.0)] ** 2)) for a in (0, 2, 4, 6)]
    assert all(b < a for a, b in zip(rms, rms[1:], strict=False))
    assert np.max(e[nom.t > 8.0]) < (1e-6 if kind == "step" else 1e-3)
    tv = np.abs(np.diff(nom.u)).sum()
    periods = 1.0 if kind == "step" else T_FINAL_CH3 / (2 * np.pi)
    assert tv < 4.0 * (np.max(nom.u) - np.min(nom.u)) * periods + 1.0


def test_ch3_unchanged_performance_under_parameter_change(chapter3):
    """R and B +100 % from 5 s (unknown to the controller, thesis Fig. 3.10): the error
    stays within 10 % of the nominal run's peak and returns to the nominal accuracy."""
    _, nom, pert = chapter3
    assert np.max(np.abs(pert.u)) > 3.0 * np.max(np.abs(nom.u))  # the change is real
    assert np.max(np.abs(nom.e - pert.e)) < 0.1 * np.max(np.abs(nom.e))
    assert np.max(np.abs(pert.e[pert.t > T_PERT + T_RAMP + 4.0])) < 1e-2
    assert _drift_error(pert, T_PERT + T_RAMP + 1.0, pert.t[-1] + 1) < DRIFT_REL_TOL


# ------------------------------------------------------------------ chapter 4, r = n = 2
#: RFL on the DC motor: e = ω − ω_r measured only, observer order 2 on e (eq. 4.4.5, thesis
#: gains λ1..λ3 = 2.1, 4.2, 8.4), poles −3, −3 (k = [9, 6]). With r = m the drift is the
#: observer's last state, whose discrete accuracy is O(L τ): the steady bias ~1.5 rad/s² (out
#: of |f| ≈ 5e4) leaves e_ss ≈ bias / k1 ≈ 0.17 rad/s — the bound asserted below.
L_CH4_MOTOR = 1e4
E_SS_MOTOR = 0.2  # rad/s, 2 % of the step


@pytest.fixture(scope="module")
def chapter4_motor():
    t_final = 6.0
    t = np.arange(int(round(t_final / DT_MOTOR))) * DT_MOTOR
    ref = _step_ref(t)
    ctrl = rfl_controller(dt=DT_MOTOR, u_min=-24.0, u_max=24.0, relative_degree=2,
                          b0=MOTOR.b, k=chain_gains([-3, -3]), order=2, L=L_CH4_MOTOR,
                          lambdas=[2.1, 4.2, 8.4], lambda_form="recursive")
    resp = simulate_lti_batch([dc_motor(MOTOR)[0, 0]], ctrl, kind="rfl", t_final=t_final,
                              reference=ref[0], record_states=True)
    x, z, u = resp.x[0], resp.observer[0], resp.u[0]
    f = _motor_drift(t, x, u, _step_ref, False)
    de = (MOTOR.Kt * x[:, 0] - MOTOR.B * x[:, 1]) / MOTOR.J - ref[1]
    return t, resp, z, f, de


def test_ch4_motor_state_and_drift_estimates_converge(chapter4_motor):
    t, resp, z, f, de = chapter4_motor
    late = t > 2.0
    assert np.max(np.abs(z[t < 0.05, 2] - f[t < 0.05])) > 100.0  # starts far off
    assert np.max(np.abs(z[late, 2] - f[late])) < 1e-4 * np.max(np.abs(f))
    assert np.max(np.abs(z[late, 1] - de[late])) < 1e-3  # ξ̂2 → ė, rad/s²


def test_ch4_motor_tracking(chapter4_motor):
    t, resp, *_ = chapter4_motor
    e = np.abs(resp.e[0])
    assert np.max(e[t > 4.0]) < E_SS_MOTOR
    assert np.max(e[t > 5.0]) <= np.max(e[(t > 3.0) & (t < 4.0)])
    assert resp.stats["max_abs_u"][0] < 24.0  # never saturated


# ------------------------------------------------------------------ chapter 4, r < n
#: Rigid arm with LuGre friction (eqs. 4.4.6-4.4.8, Table 4.1): r = 2 < n = 3, poles −1, −1
#: (k = [1, 2]), observer (4.4.11) with λ1..λ3 = 5, 10, 5. The thesis gives no L; L = 1 is
#: used (the drift's slope exceeds it only at velocity reversals, where the observer
#: re-converges). f̂ chatters with amplitude ~ λ1 L τ, so a small L is the accurate choice.
DT_ARM = 1e-3
L_ARM = 1.0
T_ARM = 20.0


def _arm_ref(t):
    return np.array([np.sin(t), np.cos(t)])


def _arm_log(t, plant, ctrl, u):
    p = plant.params
    state = ctrl.state if hasattr(ctrl, "state") else np.r_[ctrl.observer.z]
    # f = e'' − b0 u = (kc u − F)/J − θ_r'' − b0 u = −F/J + sin t  (b0 = kc/J exactly)
    return {"f": -plant.friction(t) / p.J + np.sin(t), "f_hat": state[2],
            "xi2_hat": state[1], "de": plant.x[1] - np.cos(t)}


def _arm_b0():
    return LuGreArm().params.kc / LuGreArm().params.J


class _ErrorFed:
    """ADRC as in the comparison: its observer runs on the tracking error ``e = y − r``.

    The runtime's LMI kind feeds its observer ``y − y0`` (the reference acts only through an
    integrator), so the ESO + law of the baseline is given the error as its reading (r = 0).
    """

    def __init__(self, ctrl):
        self.ctrl = ctrl
        self.dt = ctrl.dt

    def reset(self):
        self.ctrl.reset()

    def step(self, y, r=0.0):
        return self.ctrl.step(float(y) - float(r))


def _arm_controllers():
    b0 = _arm_b0()
    k = chain_gains([-1.0, -1.0])

    def hosm():
        return StateDisturbanceObserver(order=2, relative_degree=2, L=L_ARM, dt=DT_ARM, b0=b0,
                                        lambdas=[5, 10, 5], lambda_form="recursive")

    eso = ExtendedStateObserver(relative_degree=2, bandwidth=20.0, dt=DT_ARM, b0=b0)
    from designer.runtime import Controller

    adrc = Controller.from_design({"dt": DT_ARM, "actuator": {"u_min": -10.0, "u_max": 10.0},
                                   "lmi": eso.linear_controller(k)}, kind="lmi")
    return {
        "rfl": rfl_controller(dt=DT_ARM, relative_degree=2, b0=b0, k=k, order=2, L=L_ARM,
                              lambdas=[5, 10, 5], lambda_form="recursive"),
        "adrc": _ErrorFed(adrc),
        "smc_sign": ObserverController(hosm(), SMCLaw([1.0], 4.0, b0)),
        "smc_boundary": ObserverController(hosm(), SMCLaw([1.0], 4.0, b0, boundary=0.05)),
        "twisting": ObserverController(hosm(), TwistingLaw(4.0, 2.0, b0)),
        "super_twisting": ObserverController(hosm(), SuperTwistingLaw([1.0], 3.0, 4.0, b0)),
        "rfl_linear_law_only": ObserverController(hosm(), LinearChainLaw(k, b0)),
    }


@pytest.fixture(scope="module")
def arm_runs():
    out = {}
    for name, ctrl in _arm_controllers().items():
        log = _arm_log if name in ("rfl", "rfl_linear_law_only") else None
        out[name] = simulate(LuGreArm(), ctrl, dt=DT_ARM, t_final=T_ARM,
                             reference=lambda t: _arm_ref(t), log=log)
    return out


def test_ch4_arm_state_and_drift_estimates_converge(arm_runs):
    r = arm_runs["rfl"]
    late = r.t > 2.0
    assert np.max(np.abs(r.log["xi2_hat"] - r.log["de"])[late]) < 0.01  # rad/s (of ~1)
    f_err = (r.log["f_hat"] - r.log["f"])[late]
    # the friction reverses within milliseconds at each velocity reversal; in RMS the drift
    # estimate stays within 12 % of the drift's peak (measured ~9 %)
    assert np.sqrt(np.mean(f_err**2)) < 0.12 * np.max(np.abs(r.log["f"]))
    assert np.sqrt(np.mean(f_err**2)) < 0.5 * np.sqrt(np.mean(r.log["f"][late] ** 2))


def test_ch4_arm_tracking(arm_runs):
    r = arm_runs["rfl"]
    late = r.t > 5.0
    assert np.max(np.abs(r.e[late])) < 0.08  # rad, reference amplitude 1 rad
    assert np.sqrt(np.mean(r.e[late] ** 2)) < 0.04
    # the ObserverController path (same observer and law, interpreted) agrees in RMS
    o = arm_runs["rfl_linear_law_only"]
    assert np.sqrt(np.mean(o.e[late] ** 2)) == pytest.approx(
        np.sqrt(np.mean(r.e[late] ** 2)), rel=0.05)


def test_side_by_side_smooth_laws_chatter_far_less(arm_runs):
    """RFL + HOSM vs ADRC vs sliding-mode baselines on the same scenario (issue 4)."""
    t = arm_runs["rfl"].t
    m = {k: closed_loop_metrics(t, v.e, v.u, t_event=5.0) for k, v in arm_runs.items()}
    tv = {k: float(v.tv[0]) for k, v in m.items()}
    late = t > 5.0
    rms = {k: float(np.sqrt(np.mean(v.e[late] ** 2))) for k, v in arm_runs.items()}
    for smooth in ("rfl", "adrc"):
        assert tv[smooth] < 0.1 * tv["smc_sign"], tv
        assert tv[smooth] < 0.1 * tv["twisting"], tv
    for name, val in rms.items():  # every controller holds the arm near the reference
        assert val < 0.2, (name, rms)


def test_arm_friction_plus_300_percent_during_run():
    """Friction load +300 % from 13 s to 33 s (the thesis's magnetic-brake experiment, Figs.
    3.14 / 4.13), unknown to the controller. With L sized for the braked drift (L = 10: the
    drift's slope grows 4x) the tracking RMS under the brake matches the RMS before it; with
    L = 1 (tuned for the nominal arm) it would degrade ~8x — L is the robustness knob."""
    b0 = _arm_b0()
    ctrl = rfl_controller(dt=DT_ARM, relative_degree=2, b0=b0, k=chain_gains([-1.0, -1.0]),
                          order=2, L=10.0, lambdas=[5, 10, 5], lambda_form="recursive")
    arm = LuGreArm(friction_schedule=[(13.0, 33.0, 4.0)])
    r = simulate(arm, ctrl, dt=DT_ARM, t_final=40.0, reference=lambda t: _arm_ref(t))

    def rms(a, b):
        w = (r.t >= a) & (r.t < b)
        return float(np.sqrt(np.mean(r.e[w] ** 2)))

    before, braked, after = rms(5, 13), rms(14, 33), rms(34, 40)
    assert braked < 1.25 * before, (before, braked)
    assert after < 1.25 * before
    assert braked < 0.12  # rad, reference amplitude 1 rad
    w = (r.t >= 14) & (r.t < 33)
    assert np.max(np.abs(r.u[w])) > 1.5 * np.max(np.abs(r.u[(r.t >= 5) & (r.t < 13)]))
