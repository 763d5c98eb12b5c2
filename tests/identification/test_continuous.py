"""Tustin d2c, canonical realization and model analysis against independent references."""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification import (
    IdentificationError,
    analyze,
    arx_to_discrete_tf,
    controllable_canonical,
    tustin_d2c,
)
from tests.conftest import TABLE_5_2_DAMPING, TABLE_C1, TABLE_C1_DT

# Appendix C of the thesis: the continuous A matrices of the three identified models.
APPENDIX_C_A = {
    "no_payload": [[17.3100, 22.6900, -22.6900], [-20.0261, -19.9739, 59.9739], [2.7156, -2.7156, -37.2844]],
    "symmetric": [[15.5646, 24.4354, -24.4354], [-20.8593, -19.1407, 59.1407], [5.2933, -5.2933, -34.7067]],
    "asymmetric": [[24.0672, 15.9328, -15.9328], [-37.9951, -2.0049, 42.0049], [13.9261, -13.9261, -26.0739]],
}
POLE_RTOL = 1e-3  # the tolerance; appendix C prints 4 decimals
# The slow real pole sits at |s| < 4e-3 rad/s; Table C.1's 4-decimal coefficients move it by
# about 2e-3 rad/s (the no-payload A(1) rounds to exactly 0), so it is compared absolutely.
SLOW_POLE_ATOL = 2.5e-3
DAMPING_ATOL = 1e-3  # Table 5.2 prints 3 significant digits
ROUND_TRIP_TOL = 1e-9


def _table_model(name):
    a, b = TABLE_C1[name]
    return tustin_d2c(arx_to_discrete_tf(a, b, 0, TABLE_C1_DT))


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_table_c1_poles_match_appendix_c(name):
    poles = np.sort_complex(analyze(_table_model(name)).poles)
    ref = np.sort_complex(np.linalg.eigvals(np.array(APPENDIX_C_A[name])))
    fast = np.abs(ref) > 1.0
    assert_allclose(poles[np.abs(poles) > 1.0], ref[fast], rtol=POLE_RTOL)
    assert_allclose(poles[np.abs(poles) <= 1.0], ref[~fast], atol=SLOW_POLE_ATOL)


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_table_c1_damping_matches_table_5_2(name):
    an = analyze(_table_model(name))
    oscillatory = an.damping[np.abs(an.poles.imag) > 0]
    assert_allclose(oscillatory, TABLE_5_2_DAMPING[name], atol=DAMPING_ATOL)


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_tustin_round_trip_against_python_control(name):
    a, b = TABLE_C1[name]
    sys_d = control.ss(arx_to_discrete_tf(a, b, 0, TABLE_C1_DT))
    back = control.sample_system(tustin_d2c(sys_d), TABLE_C1_DT, method="tustin")
    w = np.logspace(-2, np.log10(0.99 * np.pi / TABLE_C1_DT), 50)
    g0 = control.frequency_response(sys_d, w).complex
    g1 = control.frequency_response(back, w).complex
    assert_allclose(g1, g0, rtol=ROUND_TRIP_TOL)


def test_tustin_inverts_python_control_on_random_systems():
    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 6):
        sys_c = control.rss(n, 1, 1, strictly_proper=False)
        sys_c = control.ss(sys_c.A, sys_c.B, sys_c.C, rng.standard_normal((1, 1)))
        sys_d = control.sample_system(sys_c, 0.1, method="tustin")
        back = tustin_d2c(sys_d)
        w = np.logspace(-2, 1, 40)
        assert_allclose(
            control.frequency_response(back, w).complex,
            control.frequency_response(sys_c, w).complex,
            rtol=1e-8,
            atol=1e-12,
        )


def test_prewarp_matches_continuous_response_at_warp_frequency():
    # reference: a continuous 2nd-order resonance; discretized by python-control with prewarp
    sys_c = control.tf([25.0], [1.0, 1.0, 25.0])
    dt, w0 = 0.2, 5.0
    sys_d = control.sample_system(sys_c, dt, method="tustin", prewarp_frequency=w0)
    back = tustin_d2c(sys_d, prewarp=w0)
    g_c = control.frequency_response(sys_c, [w0]).complex
    g_back = control.frequency_response(back, [w0]).complex
    g_d = control.frequency_response(sys_d, [w0]).complex  # evaluated at z = exp(j w0 dt)
    assert_allclose(g_back, g_c, rtol=1e-9)
    assert_allclose(g_d, g_c, rtol=1e-9)
    # without prewarp the discrete response at w0 is off (frequency warping is real)
    plain = control.sample_system(sys_c, dt, method="tustin")
    assert abs(control.frequency_response(plain, [w0]).complex - g_c).max() > 0.1


def test_pole_at_minus_one_is_refused():
    sys_d = control.tf([1.0], [1.0, 1.0], 0.1)  # pole at z = -1
    with pytest.raises(IdentificationError, match="z = -1"):
        tustin_d2c(sys_d)


@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-6, 1e-3])
def test_poles_near_one_map_near_zero(eps):
    dt = 0.05
    z = 1.0 - eps
    s_ref = (2 / dt) * (z - 1) / (z + 1)  # closed form of the inverse bilinear map
    sc = tustin_d2c(control.tf([1.0, 0.0], [1.0, -z], dt))
    assert_allclose(control.poles(sc), [s_ref], atol=1e-12, rtol=1e-9)


def test_prewarp_out_of_range():
    with pytest.raises(IdentificationError, match="prewarp"):
        tustin_d2c(control.tf([1.0], [1.0, -0.5], 0.1), prewarp=40.0)


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_controllable_canonical_has_same_transfer_function(name):
    sys_c = _table_model(name)
    cc = controllable_canonical(sys_c, order=3)
    assert_allclose(cc.B.ravel(), [0, 0, 1])
    assert_allclose(cc.A[:-1], [[0, 1, 0], [0, 0, 1]])
    w = np.logspace(-2, 2, 40)
    assert_allclose(
        control.frequency_response(cc, w).complex, control.frequency_response(sys_c, w).complex, rtol=1e-8
    )


def test_controllable_canonical_order_check():
    with pytest.raises(ValueError, match="order 2"):
        controllable_canonical(control.tf([1.0], [1.0, 2.0, 3.0]), order=3)


def test_analysis_of_integrator_and_nonminimum_phase():
    # G(s) = (1 - s) / (s (s + 2)): integrator, RHP zero
    an = analyze(control.tf([-1.0, 1.0], [1.0, 2.0, 0.0]))
    assert an.integrator and an.dc_gain == np.inf and not an.minimum_phase
    an2 = analyze(control.tf([1.0, 1.0], [1.0, 3.0, 2.0]))
    assert not an2.integrator and an2.minimum_phase and an2.stable
    assert_allclose(an2.dc_gain, 0.5)
    assert_allclose(np.sort(an2.natural_frequencies), [1.0, 2.0])


def test_arx_to_tf_delays_and_b1_zero():
    # y(k) = 0.5 y(k-1) + 2 u(k-2): G(z) = 2 / (z^2 - 0.5 z)  (DESIGN.md convention)
    g = arx_to_discrete_tf([-0.5], [2.0], 2, 1.0)
    ref = control.tf([2.0], [1.0, -0.5, 0.0], 1.0)
    w = np.linspace(0.1, 3.0, 7)
    assert_allclose(
        control.frequency_response(g, w).complex, control.frequency_response(ref, w).complex, rtol=1e-12
    )
