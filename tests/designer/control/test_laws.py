"""Chain gains, chain fit for identified models, RFL on the stabilized-platform models."""

import warnings

import control
import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from designer.control.laws import (
    SMCLaw,
    SuperTwistingLaw,
    TwistingLaw,
    chain_gains,
    chain_lqr,
    choose_relative_degree,
    fit_chain,
    rfl_section,
    smooth_twisting_law,
)
from designer.simulation.closed_loop import simulate_lti_batch
from identification.continuous import arx_to_discrete_tf, controllable_canonical, tustin_d2c
from identification.errors import ConfigError, DesignerWarning

#: thesis Table C.1 (dt = 0.05 s, nk = 0)
TABLE_C1 = {
    "no payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}
BAND = (0.3, 30.0)  # rad/s, around the 0.055 Hz disturbance up to past the observer poles
#: issue 4: "r = 1 with b0 ≈ −0.6 (sign included)"
B0_TRIAL = -0.6
B0_TOL = 0.1
#: Tolerance of exact chain fits (closed form G = b/s^r).
EXACT_TOL = 1e-10


def _model(name):
    a, b = TABLE_C1[name]
    return controllable_canonical(tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)))


def test_chain_gains_thesis_poles():
    # DESIGN.md / issue 4 (the thesis prints the labels swapped)
    np.testing.assert_allclose(chain_gains([-8, -10, -12]), [960, 296, 30])
    np.testing.assert_allclose(chain_gains([-3, -3]), [9, 6])  # thesis 4.4.1
    np.testing.assert_allclose(chain_gains([-1, -1]), [1, 2])  # thesis 4.4.2


@pytest.mark.parametrize("seed", range(4))
def test_chain_gains_roots(seed):
    rng = np.random.default_rng(seed)
    r = int(rng.integers(1, 5))
    poles = -rng.uniform(0.5, 20, size=r)
    k = chain_gains(poles)
    A = np.eye(r, k=1)
    A[-1, :] = -k  # closed-loop companion matrix of s^r + k_r s^{r-1} + ... + k_1
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A).real), np.sort(poles), rtol=1e-6)


def test_chain_gains_rejects_unpaired_complex():
    with pytest.raises(ConfigError, match="conjugate"):
        chain_gains([-1 + 1j, -2])


@pytest.mark.parametrize("r, rho", [(1, 1.0), (2, 0.1), (3, 2.0)])
def test_chain_lqr_matches_riccati(r, rho):
    A = np.eye(r, k=1)
    B = np.zeros((r, 1))
    B[-1] = 1
    P = solve_continuous_are(A, B, np.eye(r), np.array([[rho]]))
    np.testing.assert_allclose(chain_lqr(r, rho=rho), (B.T @ P / rho).ravel(), rtol=1e-8)


@pytest.mark.parametrize("r", [1, 2, 3])
@pytest.mark.parametrize("b", [-2.5, 0.7])
def test_fit_chain_exact_chain(r, b):
    sys = control.ss(control.tf([b], [1] + [0] * r))
    res = fit_chain(sys, band=(0.1, 100), r_max=3, warn=False)
    assert res.r == r
    assert res.b0 == pytest.approx(b, rel=EXACT_TOL)
    assert res.fit(r).error < EXACT_TOL
    assert res.markov_b0 == pytest.approx(b, rel=1e-9)


@pytest.mark.parametrize("name, b0_trial", [("no payload", B0_TRIAL), ("symmetric", B0_TRIAL)])
def test_platform_models_prefer_r1_with_negative_b0(name, b0_trial):
    res = fit_chain(_model(name), band=BAND, warn=False)
    assert res.r == 1
    assert res.b0 == pytest.approx(b0_trial, abs=B0_TOL)
    assert res.minimum_phase
    assert res.fit(1).error < res.fit(3).error


def test_asymmetric_model_warns_non_minimum_phase():
    with pytest.warns(DesignerWarning) as rec:
        res = fit_chain(_model("asymmetric"), band=BAND)
    assert any("non-minimum-phase" in str(w.message) for w in rec)
    assert any("opposite signs" in str(w.message) for w in rec)  # C B > 0 but b0 < 0
    # nk = 0 with b1 = 0 is a one-sample delay: Tustin maps it to a zero at s = +2/dt = +40
    assert any(abs(z - 40.0) < 1e-6 for z in res.nonminimum_phase_zeros)


def test_choose_relative_degree_for_polytope():
    models = [_model(n) for n in TABLE_C1]
    with pytest.warns(DesignerWarning):
        ch = choose_relative_degree(models, band=BAND, names=list(TABLE_C1), nominal=0)
    assert ch.r == 1
    assert ch.b0 == pytest.approx(ch.b0_per_model[0])
    assert ch.b0_spread[0] < ch.b0_spread[1] < 0
    assert any("asymmetric" in w for w in ch.warnings)


def _sine_run(models, section, t_final=60.0, dt=0.01):
    N = int(t_final / dt)
    t = np.arange(N) * dt
    d = 5.0 * np.sin(2 * np.pi * 0.055 * t)  # thesis 5.7.3: 5 deg at 0.055 Hz
    return t, simulate_lti_batch(models, {"dt": dt, "rfl": section}, kind="rfl",
                                 t_final=t_final, output_disturbance=d)


def test_thesis_r3_design_fails_on_its_own_model():
    """Issue 4: r = 3, b0 = C A² B (Markov), poles −8, −10, −12, eq. 5.7.2 gains at 100 Hz:
    the no-payload loop does not hold the 5° sine (worse than no control at all)."""
    sys = _model("no payload")
    A, B, C = (np.asarray(m) for m in (sys.A, sys.B, sys.C))
    b0 = float((C @ A @ A @ B).item())
    assert b0 == pytest.approx(74.77, rel=1e-3)
    sec = rfl_section(relative_degree=3, b0=b0, k=chain_gains([-8, -10, -12]), order=3, L=1.0,
                      lambdas=[10, 20, 40, 10], lambda_form="recursive")
    t, resp = _sine_run([sys], sec)
    late = t > 20
    assert np.sqrt(np.mean(resp.e[0, late] ** 2)) > 5.0 / np.sqrt(2)


def test_r1_design_holds_no_payload_and_symmetric():
    """Issue 4 quick trial: r = 1, b0 ≈ −0.6 keeps the 5° sine to ~0.01°."""
    models = [_model("no payload"), _model("symmetric")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DesignerWarning)
        ch = choose_relative_degree(models, band=BAND)
    sec = rfl_section(relative_degree=ch.r, b0=ch.b0, k=chain_gains([-8.0]), order=2, L=5.0)
    t, resp = _sine_run(models, sec)
    late = t > 10
    assert np.all(np.max(np.abs(resp.e[:, late]), axis=1) < 0.01)
    assert np.all(resp.stats["max_abs_u"] < 10.0)


def test_smooth_twisting_law_closed_form():
    # p = 3: −k1 |σ0|^{1/3} sign σ0 − k2 |σ1|^{1/2} sign σ1 (thesis eq. 3.4.5)
    assert smooth_twisting_law(8.0, -4.0, k1=5, k2=6, p=3) == pytest.approx(-5 * 2 + 6 * 2)
    assert smooth_twisting_law(0.0, 0.0, k1=5, k2=6, p=3) == 0.0


def test_baseline_laws():
    xi = np.array([0.5, -2.0])
    assert SMCLaw([1.0], 3.0, 2.0)(xi, 0.0, 0.01) == pytest.approx(1.5)  # s = −1.5 < 0
    assert SMCLaw([1.0], 3.0, 2.0, boundary=3.0)(xi, 0.0, 0.01) == pytest.approx(0.75)
    assert TwistingLaw(3.0, 1.0, 1.0)(xi, 0.0, 0.01) == pytest.approx(-2.0)
    st = SuperTwistingLaw([1.0], 2.0, 4.0, 1.0)
    assert st(xi, 0.0, 0.01) == pytest.approx(2.0 * np.sqrt(1.5))
    assert st.w == pytest.approx(0.04)
    with pytest.raises(ConfigError):
        TwistingLaw(1.0, 2.0, 1.0)
