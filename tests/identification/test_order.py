"""Order selection: true structures found; grid losses equal per-structure dense fits."""

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification.order import select_order
from tests.conftest import DAISY_DATA


def _data(a, b, nk, n=6000, seed=5):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    A = np.concatenate([[1.0], a])
    y = lfilter(np.concatenate([np.zeros(nk), b]), A, u) + lfilter([1.0], A, 0.1 * rng.standard_normal(n))
    return u, y


@pytest.mark.parametrize("criterion", ["bic", "aic"])
@pytest.mark.parametrize(
    ("a", "b", "nk"),
    [([-1.5, 0.7], [0.5, 0.3], 2), ([-0.9], [1.0], 0), ([-1.2, 0.5, -0.1], [0.2, 0.4, 0.1], 1)],
)
def test_finds_true_structure(criterion, a, b, nk):
    u, y = _data(np.array(a), np.array(b), nk)
    s = select_order(u, y, dt=1.0, na_max=5, nb_max=5, nk_max=3, criterion=criterion)
    if criterion == "bic":  # consistent criterion: exact structure
        assert (s.best.na, s.best.nb, s.best.nk) == (len(a), len(b), nk)
    else:  # AIC may over-fit slightly, never under-fit
        assert s.best.na >= len(a) and s.best.nb + s.best.nk >= len(b) + nk


def test_grid_losses_equal_dense_lstsq_on_common_window():
    u, y = _data(np.array([-1.5, 0.7]), np.array([0.5, 0.3]), 2, n=800)
    s = select_order(u, y, dt=1.0, na_max=3, nb_max=3, nk_max=2)
    k0 = max(3, 2 + 3 - 1)
    N = y.size
    for c in s.candidates:
        cols = [-y[k0 - i : N - i] for i in range(1, c.na + 1)]
        cols += [u[k0 - c.nk - j : N - c.nk - j] for j in range(c.nb)]
        Phi = np.column_stack(cols)
        theta, *_ = np.linalg.lstsq(Phi, y[k0:], rcond=None)
        res = y[k0:] - Phi @ theta
        assert_allclose(c.loss, res @ res, rtol=1e-8)
    assert len(s.candidates) == 27


def test_validation_criterion_uses_validation_fit():
    u, y = _data(np.array([-1.5, 0.7]), np.array([0.5, 0.3]), 2, seed=1)
    uv, yv = _data(np.array([-1.5, 0.7]), np.array([0.5, 0.3]), 2, n=2000, seed=2)
    s = select_order(u, y, dt=1.0, na_max=4, nb_max=4, nk_max=2, criterion="validation", u_val=uv, y_val=yv)
    fits = [c.fit_percent for c in s.candidates]
    assert fits[0] == max(fits)
    true = next(c for c in s.candidates if (c.na, c.nb, c.nk) == (2, 2, 2))
    assert s.candidates[0].fit_percent >= true.fit_percent > 80.0


def test_heat_exchanger_order_selection_reported():
    # Real data (DaISy 97-002, 1 s sampling), mean removed. Reference numbers are recorded
    # from this data, not from a model: the test pins that a structure with clear
    # simulation fit is found and that the ranking is by BIC.
    d = scipy.io.loadmat(DAISY_DATA / "exchanger_dat.mat")["exchanger_dat"]
    u, y = d[:, 1] - d[:, 1].mean(), d[:, 2] - d[:, 2].mean()
    s = select_order(u[:3000], y[:3000], dt=1.0, u_val=u[3000:], y_val=y[3000:])
    bics = [c.bic for c in s.candidates]
    assert bics == sorted(bics)
    assert s.best.na >= 2
    assert s.candidates[0].fit_percent > 50.0
