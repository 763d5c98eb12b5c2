"""PO-MOESP subspace estimator against a known simulated truth.

References: the true system's impulse response (Markov parameters ``D, CB, CAB, …``) computed
by ``scipy.signal.lfilter`` of its own transfer function; ARX least squares
(``identification.arx.fit_arx``) as the estimator known to be biased under output noise.
"""

import numpy as np
import pytest
from scipy.signal import lfilter

from identification.arx import fit_arx
from identification.errors import DimensionError, IdentificationError
from identification.subspace import fit_subspace, order_hint, subspace_ss

#: Noise-free data: the relations are exact, only rounding separates estimate and truth.
MARKOV_ATOL = 1e-8
#: White output noise (30 % of the output's standard deviation) on 20 000 samples: the subspace
#: estimate's coefficient error is well below this, ARX least squares' is several times above.
NOISY_ATOL = 0.05


def random_plant(n, rng):
    """A random stable n-th order SISO plant (pole radii 0.5–0.9, one complex pair per two
    states) with direct feedthrough: ``(num, den)`` in powers of q⁻¹."""
    pairs = n // 2
    r = rng.uniform(0.5, 0.9, pairs)
    th = rng.uniform(0.2, 1.5, pairs)
    poles = np.r_[r * np.exp(1j * th), r * np.exp(-1j * th), rng.uniform(-0.5, 0.9, n - 2 * pairs)]
    return rng.standard_normal(n + 1), np.real(np.poly(poles))


def markov(A, B, C, D, k):
    out, x = [D[0, 0]], B
    for _ in range(k - 1):
        out.append((C @ x)[0, 0])
        x = A @ x
    return np.array(out)


@pytest.mark.parametrize(("n", "seed"), [(3, 1), (4, 2), (4, 7)])
def test_markov_parameters_of_noise_free_data_are_the_truth(n, seed):
    rng = np.random.default_rng(seed)
    num, den = random_plant(n, rng)
    u = rng.standard_normal(3000)
    y = lfilter(num, den, u)
    A, B, C, D, sv = subspace_ss(u, y, n)
    truth = lfilter(num, den, np.r_[1.0, np.zeros(59)])  # impulse response of the truth
    np.testing.assert_allclose(markov(A, B, C, D, 60), truth, rtol=0, atol=MARKOV_ATOL)
    assert order_hint(sv) == n
    # the polynomial model: the truth's own coefficients
    m = fit_subspace(u, y, na=n, nb=n + 1, nk=0, dt=0.01)
    np.testing.assert_allclose(m.a, den[1:], atol=MARKOV_ATOL)
    np.testing.assert_allclose(m.b, num, atol=MARKOV_ATOL)
    assert m.estimator == "subspace" and m.covariance is None and m.noise_variance < 1e-20


def test_delay_and_offset_are_handled_by_the_shift():
    rng = np.random.default_rng(3)
    num, den = random_plant(3, rng)
    num[0] = 0.0  # strictly proper plant, then three more samples of dead time: nk = 4 overall
    u = 2.0 + rng.standard_normal(4500)
    y = 5.0 + lfilter(np.r_[np.zeros(3), num], den, u)
    u, y = u[500:], y[500:]  # start in steady state: y = G u + 5 exactly
    m = fit_subspace(u, y, na=3, nb=3, nk=4, dt=0.1, estimate_offset=True)
    np.testing.assert_allclose(m.a, den[1:], atol=MARKOV_ATOL)
    np.testing.assert_allclose(m.b, num[1:], atol=MARKOV_ATOL)
    # ARX convention: A(q) y = B(q) u(k - nk) + c with c = A(1) y_offset (here u's mean is in B u)
    assert m.offset == pytest.approx(5.0 * den.sum(), abs=MARKOV_ATOL)


def test_white_output_noise_leaves_subspace_consistent_where_arx_is_biased():
    rng = np.random.default_rng(11)
    num, den = random_plant(4, rng)
    u = rng.standard_normal(20000)
    y0 = lfilter(num, den, u)
    y = y0 + 0.3 * np.std(y0) * rng.standard_normal(u.size)
    sub = fit_subspace(u, y, na=4, nb=5, nk=0, dt=1.0)
    arx = fit_arx(u, y, na=4, nb=5, nk=0, dt=1.0)
    err_sub = np.max(np.abs(sub.a - den[1:]))
    err_arx = np.max(np.abs(arx.a - den[1:]))
    assert err_sub < NOISY_ATOL
    assert err_arx > 3 * err_sub
    # the noise variance is that of the added output noise (simulation residual)
    assert sub.noise_variance == pytest.approx((0.3 * np.std(y0)) ** 2, rel=0.05)


def test_reference_keeps_closed_loop_estimate_consistent():
    # first-order plant y = 0.5 q^-1 u / (1 - 0.8 q^-1) + v under u = r - 0.6 y: the input
    # carries the output noise; with the reference as instrument the pole is still found
    rng = np.random.default_rng(5)
    N = 20000
    r = rng.standard_normal(N)
    v = 0.5 * rng.standard_normal(N)
    # closed loop in one filter: x(k) = 0.5 x(k-1) + 0.5 r(k-1) - 0.3 v(k-1)
    x = lfilter([0.0, 1.0], [1.0, -0.5], 0.5 * r - 0.3 * v)
    y = x + v
    u = r - 0.6 * y
    closed = fit_subspace(u, y, na=1, nb=1, nk=1, dt=1.0, reference=r)
    assert closed.a[0] == pytest.approx(-0.8, abs=0.03)
    assert closed.b[0] == pytest.approx(0.5, abs=0.03)
    # without the instrument the numerator regression sees u(k-1) correlated with v(k-1): biased
    direct = fit_subspace(u, y, na=1, nb=1, nk=1, dt=1.0)
    assert abs(direct.b[0] - 0.5) > 3 * abs(closed.b[0] - 0.5)


def test_bad_arguments_name_the_parameter():
    u = np.random.default_rng(0).standard_normal(500)
    with pytest.raises(DimensionError, match="equal length"):
        subspace_ss(u, u[:-1], 2)
    with pytest.raises(IdentificationError, match="horizon must be an integer > n"):
        subspace_ss(u, u, 3, horizon=3)
    with pytest.raises(IdentificationError, match="na must be an integer >= 1"):
        fit_subspace(u, u, na=0, nb=1, nk=0, dt=1.0)
    with pytest.raises(IdentificationError, match="too few samples"):
        fit_subspace(u[:40], u[:40], na=2, nb=2, nk=1, dt=1.0)
    with pytest.raises(DimensionError, match="reference"):
        fit_subspace(u, u, na=1, nb=1, nk=1, dt=1.0, reference=u[:10])
