"""An integrating plant recorded in closed loop: direct ARX is biased, the integrating direct PEM
(:func:`identification.pem.fit_integrating`) is not, and the delay interval under feedback.

Reference: a simulated loop with a known truth (no package code in the simulation): the sampled
integrator + first-order lag ``G = q^-nk (b1 + b2 q^-1) / ((1 - q^-1)(1 - p q^-1))``, read by an
operator's P controller ``u(k) = Kc (r(k) - y_meas(k)) + x(k)`` with a PRBS-like dither x and
white sensor noise on the reading, as ``data/families/level_tank`` (whose own check against its
truth.json is ``tests/families/test_closed_loop_identification.py``).
"""

import numpy as np
import pytest
from scipy.signal import freqz

from identification.arx import fit_arx
from identification.delay import closed_loop_delay_interval, delay_interval
from identification.pem import fit_integrating

DT = 0.1
POLE = np.exp(-DT / 1.5)  # pump lag 1.5 s
KI = 1e-3  # m/s per %
NK = 4
KC = 150.0
SENSOR_STD = 0.01
N = 3000
#: Consistent estimate: within this many of its standard errors of the truth (99.7 % two-sided).
SIGMAS = 3.5
#: Frequency band of the comparison (rad/s): the dither's band below Nyquist/15.
BAND = (0.02, 2.0)
#: Largest median relative frequency-response error of the consistent estimate over BAND
#: (measured 0.003-0.019 over seeds 0-4), and the smallest of direct ARX (measured 0.90-0.94;
#: its denominator is off by ~90 of its standard errors).
CONSISTENT_MEDIAN = 0.1
BIASED_MEDIAN = 0.4


def _truth():
    # ZOH of k_i / (s (1.5 s + 1)) with the input delay NK (exact, by partial fractions)
    tau = 1.5
    b1 = KI * (DT - tau * (1 - POLE))
    b2 = KI * (tau * (1 - POLE) - DT * POLE)
    F = np.convolve([1.0, -1.0], [1.0, -POLE])
    return F, np.array([b1, b2])


def _loop(seed):
    rng = np.random.default_rng(seed)
    F, b = _truth()
    B = np.concatenate([np.zeros(NK), b])
    hold = 12
    x = np.repeat(np.sign(rng.standard_normal(N // hold + 1)), hold)[:N] * 5.0
    r = np.where((np.arange(N) // 700) % 2 == 0, 0.0, 0.1)
    v = SENSOR_STD * rng.standard_normal(N)
    y_true = np.zeros(N)
    u = np.zeros(N)
    for k in range(N):
        acc = -F[1] * (y_true[k - 1] if k >= 1 else 0) - F[2] * (y_true[k - 2] if k >= 2 else 0)
        acc += sum(B[j] * u[k - j] for j in range(NK, B.size) if k - j >= 0)
        y_true[k] = acc
        u[k] = KC * (r[k] - (y_true[k] + v[k])) + x[k]
    return u + 40.0, y_true + v + 1.0, r


def _median_rel_error(model):
    F, b = _truth()
    w = np.logspace(np.log10(BAND[0]), np.log10(BAND[1]), 100)
    _, ht = freqz(np.concatenate([np.zeros(NK), b]), F, worN=w * DT)
    _, hm = freqz(model.B_poly, model.A_poly, worN=w * DT)
    return float(np.median(np.abs(hm - ht) / np.abs(ht)))


@pytest.mark.parametrize("seed", [0, 1])
def test_direct_arx_is_biased_in_closed_loop_where_the_integrating_pem_is_not(seed):
    u, y, _ = _loop(seed)
    F, b = _truth()
    arx = fit_arx(u, y, na=2, nb=2, nk=NK, dt=DT, estimate_offset=True)
    pem = fit_integrating(u, y, na=2, nb=2, nk=NK, dt=DT, estimate_offset=True)
    assert abs(np.sum(pem.A_poly)) < 1e-12  # F(1) = 0: the integrator is exact
    # truth within SIGMAS standard errors: the lag's pole (F = (1 - q^-1)(1 - p q^-1): a2 = p)
    # and both B coefficients
    z = np.abs(np.concatenate([[pem.a[1] - POLE], pem.b - b])) / np.concatenate([[pem.a_std[1]], pem.b_std])
    assert np.all(z < SIGMAS), z
    assert _median_rel_error(pem) < CONSISTENT_MEDIAN
    assert _median_rel_error(arx) > BIASED_MEDIAN
    # direct ARX: its denominator is off by many of its own standard errors (the bias)
    zarx = np.abs(arx.a - F[1:]) / arx.a_std
    assert np.max(zarx) > SIGMAS, zarx


def test_under_feedback_the_delay_is_not_read_as_a_feedthrough():
    u, y, _ = _loop(2)
    # the ARX leading-coefficient scan sees the controller's same-sample reaction as nk = 0 ...
    open_loop_rule = delay_interval(u, y, dt=DT)
    assert open_loop_rule.nk_low == 0
    # ... under feedback nk = 0 is not a candidate, and the closed-loop scan contains the truth
    assert delay_interval(u, y, dt=DT, feedback=True).nk_low >= 1
    est = closed_loop_delay_interval(u, y, dt=DT, na=2, nb=2, integrating=True)
    assert 1 <= est.nk_low <= NK <= est.nk_high
    assert "nk = 0 not scanned" in est.rule


def test_increment_fit_is_blind_to_the_level_and_exact_for_the_truth():
    # reference: the simulated truth itself (noise-free output): its increments are matched exactly,
    # and a constant level added to the output (an integrator's initial state) changes nothing
    from identification.arx import ArxModel
    from identification.estimators import increment_fit

    u, _, _ = _loop(3)
    F, b = _truth()
    true = ArxModel(a=F[1:], b=b, na=2, nb=2, nk=NK, dt=DT)
    from scipy.signal import lfilter

    y0 = lfilter(np.concatenate([np.zeros(NK), b]), F, u - 40.0)
    assert increment_fit(true, u - 40.0, y0) == pytest.approx(100.0, abs=1e-6)
    assert increment_fit(true, u - 40.0, y0 + 0.7) == pytest.approx(100.0, abs=1e-6)


def test_auto_choice_on_an_integrating_plant_in_closed_loop_is_a_consistent_method():
    from identification.estimators import REGISTRY, choose_estimator

    u, y, r = _loop(4)
    uv, yv, _ = _loop(5)
    choice = choose_estimator([(u, y, DT)], proposal=(2, 2, NK), estimate_offset=True,
                              validation=[(uv, yv)], references=[r], labels=["tank"])
    assert REGISTRY[choice.method].closed_loop and choice.method != "ls"
    assert choice.integrating and choice.structure[2] >= 1
    assert "increments" in choice.reason and "'tank'" in choice.reason
    d = choice.delays[0]
    assert d.nk_low <= NK <= d.nk_high
    entry = choice.closed_loop_entry(0)
    assert "consistent under feedback" in entry["method"]
