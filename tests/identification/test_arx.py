"""ARX least squares: recovery of known models and agreement with dense least squares."""

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import IdentificationError
from identification.arx import fit_arx
from tests.conftest import DAISY_DATA

RECOVERY_SIGMAS = 3.0
DENSE_RTOL = 1e-9


def _simulate(a, b, nk, u, noise, offset=0.0):
    """Equation-error ARX data: A(q) y = B(q) u(k-nk) + c + e (the model class)."""
    A = np.concatenate([[1.0], a])
    Bq = np.concatenate([np.zeros(nk), b])
    return lfilter(Bq, A, u) + lfilter([1.0], A, noise + offset)


CASES = [
    # (a, b, nk): second order with delay, direct feedthrough, b1 = 0 (thesis asymmetric)
    ([-1.5, 0.7], [0.5, 0.3], 2),
    ([-0.8], [1.0, -0.4], 0),
    ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176], 0),
]


@pytest.mark.parametrize(("a", "b", "nk"), CASES)
@pytest.mark.parametrize("offset", [0.0, 0.3])
def test_recovers_known_model_within_standard_errors(a, b, nk, offset):
    rng = np.random.default_rng(11)
    u = rng.standard_normal(4000)
    y = _simulate(np.array(a), np.array(b), nk, u, 0.05 * rng.standard_normal(u.size), offset)
    m = fit_arx(u, y, na=len(a), nb=len(b), nk=nk, dt=0.1, estimate_offset=bool(offset))
    assert np.all(np.abs(m.a - a) <= RECOVERY_SIGMAS * m.a_std)
    assert np.all(np.abs(m.b - b) <= RECOVERY_SIGMAS * m.b_std)
    if offset:
        assert abs(m.offset - offset) <= RECOVERY_SIGMAS * m.offset_std
    assert_allclose(m.noise_variance, 0.05**2, rtol=0.1)


def _dense_lstsq(u, y, na, nb, nk, offset):
    """Independent reference: explicit regressor matrix and numpy.linalg.lstsq."""
    k0 = max(na, nk + nb - 1)
    N = y.size
    cols = [-y[k0 - i : N - i] for i in range(1, na + 1)]
    cols += [u[k0 - nk - j : N - nk - j] for j in range(nb)]
    if offset:
        cols.append(np.ones(N - k0))
    theta, *_ = np.linalg.lstsq(np.column_stack(cols), y[k0:], rcond=None)
    return theta


@pytest.mark.parametrize(("na", "nb", "nk"), [(1, 1, 0), (2, 2, 1), (3, 2, 0), (4, 3, 2)])
def test_heat_exchanger_matches_dense_least_squares(na, nb, nk):
    # Real data (DaISy 97-002); operating point removed by the mean, as the README says.
    d = scipy.io.loadmat(DAISY_DATA / "exchanger_dat.mat")["exchanger_dat"]
    u, y = d[:, 1] - d[:, 1].mean(), d[:, 2] - d[:, 2].mean()
    m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=1.0)
    ref = _dense_lstsq(u, y, na, nb, nk, False)
    assert_allclose(np.concatenate([m.a, m.b]), ref, rtol=DENSE_RTOL, atol=1e-12)


def test_heat_exchanger_with_joint_offset_matches_dense():
    d = scipy.io.loadmat(DAISY_DATA / "exchanger_dat.mat")["exchanger_dat"]
    u, y = d[:, 1], d[:, 2]  # raw: output around 98
    m = fit_arx(u, y, na=2, nb=2, nk=1, dt=1.0, estimate_offset=True)
    ref = _dense_lstsq(u, y, 2, 2, 1, True)
    assert_allclose(np.concatenate([m.a, m.b, [m.offset]]), ref, rtol=1e-7)


def test_standard_errors_match_dense_formula():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(500)
    y = _simulate(np.array([-0.5]), np.array([1.0]), 1, u, 0.1 * rng.standard_normal(500))
    m = fit_arx(u, y, na=1, nb=1, nk=1, dt=1.0)
    Phi = np.column_stack([-y[0:-1], u[0:-1]])
    res = y[1:] - Phi @ np.concatenate([m.a, m.b])
    sigma2 = res @ res / (res.size - 2)
    ref = np.sqrt(np.diag(sigma2 * np.linalg.inv(Phi.T @ Phi)))
    assert_allclose(np.concatenate([m.a_std, m.b_std]), ref, rtol=1e-9)


def test_too_few_samples():
    with pytest.raises(IdentificationError, match="too few samples"):
        fit_arx(np.arange(6.0), np.arange(6.0), na=3, nb=3, nk=0, dt=1.0)


def test_not_persistently_exciting():
    t = np.arange(2000)
    u = np.sin(0.3 * t)  # a single sinusoid is persistently exciting of order 2 only
    y = lfilter([0.0, 1.0], [1.0, -0.5], u)
    fit_arx(u, y, na=1, nb=2, nk=0, dt=1.0)
    with pytest.raises(IdentificationError, match="persistently exciting"):
        fit_arx(u, y, na=1, nb=3, nk=0, dt=1.0)


@pytest.mark.parametrize(("field", "value"), [("na", -1), ("nb", 0), ("nk", 1.5)])
def test_bad_orders(field, value):
    kw = {"na": 1, "nb": 1, "nk": 0, field: value}
    with pytest.raises(IdentificationError, match=field):
        fit_arx(np.ones(100), np.ones(100), dt=1.0, **kw)
