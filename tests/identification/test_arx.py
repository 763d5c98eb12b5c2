"""ARX least squares: recovery of known models and agreement with dense least squares.

References: ``numpy.linalg.lstsq`` (LAPACK SVD-based least squares) on the explicit regressor
matrix; real data from DaISy (heat exchanger 97-002, robot arm 96-009, CD player arm 96-007,
``data/daisy/README.md``); the standard-error formula ``σ² (ΦᵀΦ)⁻¹``.
"""

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import IdentificationError
from identification.arx import fit_arx
from tests.conftest import DAISY_DATA

RECOVERY_SIGMAS = 3.0
DENSE_RTOL = 1e-12  # well-posed real data (cond of the scaled regressor below 1e3)
#: Two backward-stable least-squares solvers agree to about cond·eps; this many times that.
COND_EPS_FACTOR = 10.0
EPS = np.finfo(float).eps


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
    # raw data (output around 98): the QR fit now equals lstsq to 1e-12 (was 1e-7 with the
    # normal equations)
    d = scipy.io.loadmat(DAISY_DATA / "exchanger_dat.mat")["exchanger_dat"]
    u, y = d[:, 1], d[:, 2]
    m = fit_arx(u, y, na=2, nb=2, nk=1, dt=1.0, estimate_offset=True)
    ref = _dense_lstsq(u, y, 2, 2, 1, True)
    assert_allclose(np.concatenate([m.a, m.b, [m.offset]]), ref, rtol=DENSE_RTOL)


def _scaled_cond(u, y, na, nb, nk, offset=False):
    k0 = max(na, nk + nb - 1)
    N = y.size
    cols = [-y[k0 - i : N - i] for i in range(1, na + 1)] + [u[k0 - nk - j : N - nk - j] for j in range(nb)]
    if offset:
        cols.append(np.ones(N - k0))
    Phi = np.column_stack(cols)
    return np.linalg.cond(Phi / np.linalg.norm(Phi, axis=0))


def _daisy(name):
    d = scipy.io.loadmat(DAISY_DATA / f"{name}.mat")[name]
    if name == "robot_arm_dat":
        return d[:, 0], d[:, 1]
    if name == "CD_player_arm_dat":
        return d[:, 0], d[:, 2]  # first input, first output
    return d[:, 1] - d[:, 1].mean(), d[:, 2] - d[:, 2].mean()


@pytest.mark.parametrize(
    ("name", "na", "nb", "nk"),
    # nb = 15 (robot) and nb = 30 (CD player) were refused before as "not persistently
    # exciting" (input-Gram eigenvalue ratios 9e-12 and 9e-10 < 1e-9)
    [("robot_arm_dat", 8, 15, 1), ("CD_player_arm_dat", 2, 30, 1),
     ("robot_arm_dat", 10, 10, 1), ("robot_arm_dat", 20, 20, 1),
     ("CD_player_arm_dat", 10, 10, 1), ("CD_player_arm_dat", 20, 20, 1),
     ("exchanger_dat", 20, 20, 1)],
)
def test_daisy_high_orders_match_dense_least_squares(name, na, nb, nk):
    # Any order: QR agrees with lstsq to the conditioning (cond·eps), and the estimate is
    # determined (the data carry these parameters).
    u, y = _daisy(name)
    m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=1.0)
    ref = _dense_lstsq(u, y, na, nb, nk, False)
    cond = _scaled_cond(u, y, na, nb, nk)
    assert_allclose(m.cond, cond, rtol=1e-6)
    rel = np.linalg.norm(np.concatenate([m.a, m.b]) - ref) / np.linalg.norm(ref)
    assert rel <= max(DENSE_RTOL, COND_EPS_FACTOR * cond * EPS), (rel, cond)
    assert m.determined


def test_ill_conditioned_synthetic_qr_keeps_accuracy_normal_equations_do_not():
    # A 4th-order plant sampled 100x faster than its dynamics with a low-pass input: the scaled
    # regressor has cond ~1e6, so the normal equations lose ~cond^2·eps ~ 1e-4 while QR keeps
    # cond·eps (independent check: numpy.linalg.lstsq).
    rng = np.random.default_rng(7)
    n = 20000
    u = lfilter([0.02], [1.0, -0.98], rng.standard_normal(n))
    poles = np.array([0.995, 0.99, 0.985 + 0.01j, 0.985 - 0.01j])
    A = np.real(np.poly(poles))
    y = lfilter([0.0, 1e-4, 2e-4], A, u) + lfilter([1.0], A, 1e-7 * rng.standard_normal(n))
    na, nb, nk = 4, 3, 1
    cond = _scaled_cond(u, y, na, nb, nk)
    assert cond > 1e5
    m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=1.0)
    ref = _dense_lstsq(u, y, na, nb, nk, False)
    rel = np.linalg.norm(np.concatenate([m.a, m.b]) - ref) / np.linalg.norm(ref)
    k0 = max(na, nk + nb - 1)
    Phi = np.column_stack([-y[k0 - i : n - i] for i in range(1, na + 1)]
                          + [u[k0 - nk - j : n - nk - j] for j in range(nb)])
    normal = np.linalg.solve(Phi.T @ Phi, Phi.T @ y[k0:])
    rel_normal = np.linalg.norm(normal - ref) / np.linalg.norm(ref)
    assert rel <= COND_EPS_FACTOR * cond * EPS
    assert rel_normal > 100 * rel  # what the old normal-equation path lost


def test_covariance_equals_dense_formula_at_high_order():
    # sigma^2 (Phi^T Phi)^-1 from the explicit regressor (numpy.linalg.inv) on real data
    u, y = _daisy("CD_player_arm_dat")
    na, nb, nk = 6, 6, 1
    m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=1.0)
    k0 = max(na, nk + nb - 1)
    N = y.size
    Phi = np.column_stack([-y[k0 - i : N - i] for i in range(1, na + 1)]
                          + [u[k0 - nk - j : N - nk - j] for j in range(nb)])
    r = y[k0:] - Phi @ m.theta
    cov = (r @ r) / (r.size - na - nb) * np.linalg.inv(Phi.T @ Phi)
    assert_allclose(m.covariance, cov, rtol=1e-8)
    assert_allclose(m.loss, r @ r, rtol=1e-10)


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
    with pytest.raises(IdentificationError, match=r"persistently exciting of order 3.*u\(k\)"):
        fit_arx(u, y, na=1, nb=3, nk=0, dt=1.0, label="recording 'sine.csv'")
    with pytest.raises(IdentificationError, match="recording 'sine.csv'"):
        fit_arx(u, y, na=1, nb=3, nk=0, dt=1.0, label="recording 'sine.csv'")


def test_dependent_output_lags_are_singular_not_input():
    # noise-free first-order data fitted with (2, 2, 1): y(k-1) - 0.5 y(k-2) - u(k-2) = 0
    # exactly, so those regressors are dependent although the input is white; the message
    # names them (with the column names), not the input's excitation
    rng = np.random.default_rng(2)
    u = rng.standard_normal(500)
    y = lfilter([0.0, 1.0], [1.0, -0.5], u)
    with pytest.raises(IdentificationError, match="singular regression") as exc:
        fit_arx(u, y, na=2, nb=2, nk=1, dt=1.0, names=("volts", "deg"))
    for reg in ("volts(k-2)", "deg(k-1)", "deg(k-2)"):
        assert reg in str(exc.value)
    assert "persistently" not in str(exc.value)


def test_undetermined_estimate_is_flagged_not_refused():
    # a sinusoid plus 1e-4 white noise as input, output noise 0.1: 3 or more input lags are
    # linearly independent (well posed, cond ~1e4) but the data cannot pin the extra parameter
    # combinations down (determination ratio >= 1); 2 input lags are determined, and so is a
    # truly zero coefficient (b2 = 0 with a white input).
    rng = np.random.default_rng(4)
    n = 3000
    u = np.sin(0.05 * np.arange(n)) + 1e-4 * rng.standard_normal(n)
    y = lfilter([0.0, 0.5], [1.0, -0.8], u) + 0.1 * rng.standard_normal(n)
    for nb in (3, 4, 8):
        wide = fit_arx(u, y, na=1, nb=nb, nk=0, dt=1.0)
        assert not wide.determined and wide.determination >= 1.0, nb
        assert np.isfinite(wide.cond) and wide.cond < 1e6  # numerically well posed
    assert fit_arx(u, y, na=1, nb=2, nk=0, dt=1.0).determined
    w = rng.standard_normal(n)
    yw = lfilter([0.0, 0.5], [1.0, -0.8], w) + 0.1 * rng.standard_normal(n)
    zero = fit_arx(w, yw, na=1, nb=3, nk=0, dt=1.0)  # true b = [0, 0.5, 0]
    assert zero.determined and abs(zero.b[2]) < 3 * zero.b_std[2]


def test_zero_regressor_names_file_and_column():
    u = np.zeros(100)
    u[:3] = 1.0  # zero on the equation window k >= 3 for u(k)
    y = np.random.default_rng(0).standard_normal(100)
    with pytest.raises(IdentificationError, match=r"rec 'z.csv': regressor volts\(k-3\) is identically zero"):
        fit_arx(u[::-1].copy(), y, na=1, nb=1, nk=3, dt=1.0, label="rec 'z.csv'", names=("volts", "deg"))


@pytest.mark.parametrize(("field", "value"), [("na", -1), ("nb", 0), ("nk", 1.5)])
def test_bad_orders(field, value):
    kw = {"na": 1, "nb": 1, "nk": 0, field: value}
    with pytest.raises(IdentificationError, match=field):
        fit_arx(np.ones(100), np.ones(100), dt=1.0, **kw)


def test_single_threaded_blas_restores_the_thread_counts():
    from identification._blas import blas_thread_counts, single_threaded

    before = blas_thread_counts()
    with single_threaded():
        with single_threaded():  # re-entrant
            assert all(n == 1 for n in blas_thread_counts())
        assert all(n == 1 for n in blas_thread_counts())
    assert blas_thread_counts() == before
