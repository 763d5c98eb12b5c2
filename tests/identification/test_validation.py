"""Simulation / prediction fit and residual tests against closed forms and brute force."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification.arx import ArxModel
from identification.validation import (
    CONFIDENCE_Z99,
    fit_percent,
    predict_arx,
    residual_tests,
    simulate_arx,
    simulate_compare,
    validate_model,
)

MODEL = ArxModel(
    a=np.array([-1.5, 0.7]),
    b=np.array([0.5, 0.3]),
    na=2,
    nb=2,
    nk=1,
    dt=1.0,
    offset=0.2,
    estimate_offset=True,
)


def _brute_force_prediction(m, u, y, k, steps):
    """Iterate the difference equation from measured outputs up to k - steps."""
    yy = list(y[: k - steps + 1])
    for j in range(k - steps + 1, k + 1):
        acc = m.offset + sum(m.b[i] * u[j - m.nk - i] for i in range(m.nb) if j - m.nk - i >= 0)
        acc -= sum(m.a[i] * yy[j - 1 - i] for i in range(m.na))
        yy.append(acc)
    return yy[k]


@pytest.mark.parametrize("steps", [1, 2, 5])
def test_k_step_prediction_equals_brute_force(steps):
    rng = np.random.default_rng(0)
    u = rng.standard_normal(60)
    y = rng.standard_normal(60)
    p = predict_arx(MODEL, u, y, steps=steps)
    for k in range(10, 60, 7):
        assert_allclose(p[k], _brute_force_prediction(MODEL, u, y, k, steps), rtol=1e-12)


def test_long_horizon_prediction_tends_to_simulation():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(300)
    y = simulate_arx(MODEL, u) + 0.0
    assert_allclose(predict_arx(MODEL, u, y, steps=40)[100:], y[100:], rtol=1e-9, atol=1e-9)


def test_simulation_equals_difference_equation():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(50)
    y0 = np.array([0.3, -0.2])
    ys = simulate_arx(MODEL, u, y_init=y0)
    ref = list(y0)
    for k in range(2, 50):
        ref.append(0.2 + 0.5 * u[k - 1] + 0.3 * u[k - 2] + 1.5 * ref[k - 1] - 0.7 * ref[k - 2])
    assert_allclose(ys, ref, rtol=1e-12)


def test_compare_recovers_an_unknown_initial_state_exactly():
    # reference: the difference equation run from initial outputs the function is not given;
    # noise-free data, so the least-squares initial state reproduces y to rounding
    rng = np.random.default_rng(3)
    u = rng.standard_normal(200)
    y0 = np.array([2.0, -1.5])
    ref = list(y0)
    for k in range(2, 200):
        ref.append(0.2 + 0.5 * u[k - 1] + 0.3 * u[k - 2] + 1.5 * ref[k - 1] - 0.7 * ref[k - 2])
    assert_allclose(simulate_compare(MODEL, u, np.array(ref)), ref, rtol=1e-9, atol=1e-9)


def test_compare_is_not_thrown_off_by_noisy_first_samples():
    # an oversampled lightly damped plant (poles 0.94 +- 0.14j, 0.977: the 200 Hz conveyor of
    # data/families) with 1 % white sensor noise, at rest before the record: the known truth
    # simulated from rest fits the noisy output to the noise level; the measured-first-samples
    # start excites the slow modes, the estimated start does not
    a = np.array([-2.86163548801, 2.75023278912, -0.888049963183])
    b = np.array([2.25668650877e-05, 8.75283394746e-05, 2.12658976291e-05])
    m = ArxModel(a=a, b=b, na=3, nb=3, nk=1, dt=0.005)
    rng = np.random.default_rng(4)
    u = np.repeat(rng.choice([-3.0, 3.0], 150), 20)
    clean = simulate_arx(m, u)
    y = clean + 0.01 * np.ptp(clean) * rng.standard_normal(u.size)
    from_rest = fit_percent(y, clean)
    assert fit_percent(y, simulate_compare(m, u, y)) >= from_rest - 0.5
    assert fit_percent(y, simulate_arx(m, u, y_init=y)) < from_rest - 10.0


def test_compare_falls_back_to_measured_start_for_a_diverging_model():
    m = ArxModel(a=np.array([-2.5]), b=np.array([1.0]), na=1, nb=1, nk=1, dt=1.0)
    u = np.zeros(2000)
    y = np.ones(2000)
    assert_allclose(simulate_compare(m, u, y)[:3], simulate_arx(m, u, y_init=y)[:3])


def test_fit_percent_closed_forms():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    assert fit_percent(y, y) == 100.0
    assert_allclose(fit_percent(y, np.full(4, y.mean())), 0.0)
    assert_allclose(fit_percent(y, y + 0.5), 100 * (1 - 1.0 / np.sqrt(5.0)))


def test_residual_band_and_white_noise_passes():
    rng = np.random.default_rng(4)
    e, u = rng.standard_normal(4000), rng.standard_normal(4000)
    r = residual_tests(e, u)
    assert_allclose(r.bound, CONFIDENCE_Z99 / np.sqrt(4000))
    assert r.autocorrelation[0] == pytest.approx(1.0)
    assert r.autocorrelation_ok and r.cross_correlation_ok
    assert r.lags.size == 26 and r.cross_lags.size == 51


def test_coloured_and_correlated_residuals_fail():
    rng = np.random.default_rng(5)
    u = rng.standard_normal(4000)
    coloured = lfilter([1.0], [1.0, -0.6], rng.standard_normal(4000))
    assert not residual_tests(coloured, u).autocorrelation_ok
    leaked = rng.standard_normal(4000) + 0.3 * np.concatenate([[0, 0], u[:-2]])
    r = residual_tests(leaked, u)
    assert not r.cross_correlation_ok
    assert r.cross_lags[np.argmax(np.abs(r.cross_correlation))] == 2  # e(k) depends on u(k-2)


def test_validate_model_on_exact_data():
    rng = np.random.default_rng(6)
    u = rng.standard_normal(500)
    y = simulate_arx(MODEL, u)
    v = validate_model(MODEL, u, y)
    assert_allclose([v.simulation_percent, v.prediction_percent], 100.0, atol=1e-9)


def test_fir_and_blocked_correlations_equal_the_direct_forms():
    # scipy.signal.lfilter(b, [1], x) and one dot product per lag as the references
    import identification.validation as v

    rng = np.random.default_rng(8)
    x = rng.standard_normal(30000)
    e = rng.standard_normal(30000)
    b = [0.0, 0.5, -0.25, 0.125]
    assert_allclose(v.fir(b, x), lfilter(b, [1.0], x), rtol=1e-12, atol=1e-12)
    ref = np.array([e[lag:] @ x[: x.size - lag] if lag >= 0 else e[: e.size + lag] @ x[-lag:]
                    for lag in range(-25, 26)]) / np.sqrt((e @ e) * (x @ x))
    assert_allclose(v._xcorr(e, x, 25), ref, rtol=1e-10, atol=1e-14)
