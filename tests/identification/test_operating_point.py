"""Operating-point handling on the near-integrating thesis model (the issue's evidence)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import ConfigError, analyze, arx_to_discrete_tf, tustin_d2c
from identification.arx import fit_arx
from identification.operating_point import estimate_operating_point
from identification.signals import chirp
from tests.conftest import TABLE_C1, TABLE_C1_DT


def _damping(a, b):
    an = analyze(tustin_d2c(arx_to_discrete_tf(a, b, 0, TABLE_C1_DT)))
    return float(an.damping[np.abs(an.poles.imag) > 0][0])


def test_joint_offset_does_not_bias_near_integrator():
    # Symmetric payload of Table C.1 (pole at z = 0.99987), noise-free chirp response of
    # eq. C.3 plus a 2 degree output offset. Reference: the damping of Table C.1 itself.
    a, b = (np.array(v) for v in TABLE_C1["symmetric"])
    t = TABLE_C1_DT * np.arange(6000)
    u = chirp(t, amplitude=3.0, f0_hz=0.04, f1_hz=2.0)
    y = lfilter(b, np.concatenate([[1.0], a]), u) + 2.0
    truth = _damping(a, b)
    assert_allclose(truth, 0.6862, atol=1e-4)

    op = estimate_operating_point(t, u, y, method="offset")
    m = fit_arx(*op.remove(t, u, y), na=3, nb=2, nk=0, dt=TABLE_C1_DT, estimate_offset=True)
    assert_allclose(_damping(m.a, m.b), truth, atol=1e-6)

    op = estimate_operating_point(t, u, y, method="mean")
    m = fit_arx(*op.remove(t, u, y), na=3, nb=2, nk=0, dt=TABLE_C1_DT)
    assert abs(_damping(m.a, m.b) - truth) > 1e-3  # mean removal biases the model


def test_stored_operating_point_is_reapplied_not_reestimated():
    t = np.arange(100.0)
    op = estimate_operating_point(t, t * 0 + 1.0 + np.sin(t), 3.0 + 0.1 * t, method="linear")
    assert_allclose(op.y_slope, 0.1)
    u2, y2 = op.remove(t, np.full(100, 5.0), np.zeros(100))
    assert_allclose(y2, -(3.0 + 0.1 * t))  # the estimation trend, not the new data's
    assert_allclose(u2, 5.0 - op.u0 - op.u_slope * (t - op.t_ref))


def test_unknown_method():
    with pytest.raises(ConfigError, match="operating point method"):
        estimate_operating_point([0, 1], [0, 1], [0, 1], method="median")


# ---------------------------------------------------------------------------------------
# the operating point (u0, y0) of the identified model, absolute units
# ---------------------------------------------------------------------------------------
from identification.operating_point import model_operating_point  # noqa: E402

STEADY_RTOL = 1e-6


def _arx_data(a, b, nk, *, u_level, c, n=4000, seed=0, noise=1e-3):
    rng = np.random.default_rng(seed)
    u = u_level + rng.standard_normal(n)
    A = np.concatenate([[1.0], a])
    e = c + noise * rng.standard_normal(n)
    y = lfilter(np.concatenate([np.zeros(nk), b]), A, u) + lfilter([1.0], A, e)
    return np.arange(n) * 0.1, u, y


def _steady_output(m, u0, n=20000):
    """Independent: simulate the fitted difference equation from rest at the constant input."""
    x = lfilter(m.B_poly, [1.0], np.full(n, u0)) + m.offset
    return lfilter([1.0], m.A_poly, x)


def test_offset_method_gives_the_models_equilibrium_at_the_mean_input():
    a, b = np.array([-1.2, 0.5]), np.array([0.3, 0.1])
    t, u, y = _arx_data(a, b, 1, u_level=4.0, c=0.7)
    op = estimate_operating_point(t, u, y, method="offset")
    m = fit_arx(u, y, na=2, nb=2, nk=1, dt=0.1, estimate_offset=True)
    eq = model_operating_point(op, m, u, y)
    assert not eq.integrating
    assert eq.u0 == pytest.approx(u.mean())
    assert_allclose(eq.y0, _steady_output(m, eq.u0)[-1], rtol=STEADY_RTOL)
    # close to the true plant's equilibrium (B(1) u0 + c) / A(1)
    assert eq.y0 == pytest.approx((b.sum() * u.mean() + 0.7) / (1 + a.sum()), rel=1e-2)


def test_integrating_model_holds_its_output_at_u0():
    # A(1) = 0: y0 is not determined by u0; u0 = -c/B(1) keeps the output still
    a, b = np.array([-1.5, 0.5]), np.array([0.2])  # poles 1 and 0.5
    t, u, y = _arx_data(a, b, 1, u_level=0.0, c=0.05, noise=0.0)
    op = estimate_operating_point(t, u, y, method="offset")
    m = fit_arx(u, y, na=2, nb=1, nk=1, dt=0.1, estimate_offset=True)
    eq = model_operating_point(op, m, u, y)
    assert eq.integrating and "integrating" in eq.rule
    assert eq.y0 == pytest.approx(y.mean())
    sim = _steady_output(m, eq.u0, n=2000)
    assert np.ptp(sim[-500:]) < 1e-6 * max(1.0, abs(sim[-1]))  # the output stays still at u0
    assert eq.u0 == pytest.approx(-0.05 / 0.2, rel=1e-6)


@pytest.mark.parametrize("method", ["mean", "linear", "none"])
def test_other_methods(method):
    a, b = np.array([-0.8]), np.array([0.5])
    t, u, y = _arx_data(a, b, 1, u_level=2.0, c=0.0)
    op = estimate_operating_point(t, u, y, method=method)
    ud, yd = op.remove(t, u, y)
    m = fit_arx(ud, yd, na=1, nb=1, nk=1, dt=0.1)
    eq = model_operating_point(op, m, u, y)
    if method == "none":
        assert (eq.u0, eq.y0) == (0.0, 0.0)
    else:
        assert eq.u0 == pytest.approx(u.mean()) and eq.y0 == pytest.approx(y.mean())
    assert eq.rule
