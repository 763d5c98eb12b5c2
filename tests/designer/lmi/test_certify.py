"""Norm computations used by the certification, against python-control and closed forms."""

import control
import numpy as np
import pytest

from designer.lmi.certify import h2_norm, hinf_norm

#: python-control's scipy L∞ bisection is run with this relative tolerance.
CONTROL_RTOL = 1e-7


def random_stable(rng, n, m, p, feedthrough):
    A = rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.1, 2.0)) * np.eye(n)
    B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
    D = rng.normal(size=(p, m)) if feedthrough else np.zeros((p, m))
    return A, B, C, D


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("feedthrough", [False, True])
def test_hinf_matches_python_control(seed, feedthrough):
    rng = np.random.default_rng(seed)
    m = 1 + seed % 2  # python-control 0.10 handles square systems only (p = m)
    A, B, C, D = random_stable(rng, 2 + seed % 4, m, m, feedthrough)
    ref = control.system_norm(control.ss(A, B, C, D), p="inf", tol=CONTROL_RTOL, method="scipy")
    val = hinf_norm(A, B, C, D)
    np.testing.assert_allclose(val, ref, rtol=10 * CONTROL_RTOL)


def _sigma(A, B, C, D, w):
    return np.linalg.norm(C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B) + D, 2)


@pytest.mark.parametrize("seed", range(4))
def test_hinf_non_square_matches_refined_frequency_sweep(seed):
    from scipy.optimize import minimize_scalar

    rng = np.random.default_rng(20 + seed)
    A, B, C, D = random_stable(rng, 3 + seed, 1 + seed % 2, 3, seed % 2 == 1)
    w = np.logspace(-3, 3, 4000)
    g = np.array([_sigma(A, B, C, D, wi) for wi in w])
    k = int(np.argmax(g))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
    res = minimize_scalar(lambda x: -_sigma(A, B, C, D, x), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-12})
    peak = max(-res.fun, g.max(), np.linalg.norm(D, 2))
    val = hinf_norm(A, B, C, D)
    assert peak <= val * (1 + 1e-9)  # an upper bound ...
    np.testing.assert_allclose(val, peak, rtol=1e-6)  # ... and a tight one


def test_hinf_closed_form_resonance():
    # G(s) = ω² / (s² + 2ζω s + ω²): peak 1 / (2ζ sqrt(1 - ζ²)) for ζ < 1/√2
    zeta, w = 0.05, 3.0
    A = np.array([[0, 1], [-w * w, -2 * zeta * w]])
    B, C = np.array([[0.0], [w * w]]), np.array([[1.0, 0.0]])
    ref = 1 / (2 * zeta * np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(hinf_norm(A, B, C, np.zeros((1, 1))), ref, rtol=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_h2_matches_python_control_and_first_order_closed_form(seed):
    rng = np.random.default_rng(10 + seed)
    A, B, C, _ = random_stable(rng, 3 + seed, 2, 2, False)
    ref = control.system_norm(control.ss(A, B, C, 0), p=2, method="scipy")
    np.testing.assert_allclose(h2_norm(A, B, C), ref, rtol=1e-10)
    # 1/(s + a): H2 norm 1/sqrt(2a)
    a = 0.5 + seed
    np.testing.assert_allclose(h2_norm([[-a]], [[1.0]], [[1.0]]), 1 / np.sqrt(2 * a), rtol=1e-12)


def test_unstable_or_feedthrough_is_infinite():
    assert hinf_norm([[1.0]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    assert h2_norm([[-1.0]], [[1.0]], [[1.0]], [[0.5]]) == np.inf
