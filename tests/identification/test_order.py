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


# ---------------------------------------------------------------------------------------
# scores checked against QR; one structure for all recordings; bounded grids
# ---------------------------------------------------------------------------------------
import pandas as pd  # noqa: E402

from identification.errors import ConfigError, DesignerWarning  # noqa: E402
from identification.order import check_grid, select_common_order  # noqa: E402
from tests.conftest import PLATFORM_DATA  # noqa: E402

EXACT_RTOL = 1e-10  # QR-scored candidates vs dense lstsq on the same window


def _dense_loss(u, y, na, nb, nk, k0, offset):
    N = y.size
    cols = [-y[k0 - i : N - i] for i in range(1, na + 1)] + [u[k0 - nk - j : N - nk - j] for j in range(nb)]
    if offset:
        cols.append(np.ones(N - k0))
    Phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(Phi, y[k0:], rcond=None)
    r = y[k0:] - Phi @ theta
    return r @ r


def _platform(name):
    df = pd.read_csv(PLATFORM_DATA / f"{name}.csv")
    return df["u"].to_numpy(), df["y"].to_numpy()


def test_ill_conditioned_grid_is_scored_by_qr_and_equals_dense():
    # The platform data (oversampled, tiny noise) make high-order Gram blocks singular to
    # rounding: those structures are scored by QR, and every QR-scored loss equals lstsq.
    u, y = _platform("symmetric")
    s = select_order(u, y, dt=0.05, estimate_offset=True)  # default grid: 10, 10, 3
    assert s.scoring["unscorable_by_gram"] > 0
    k0 = max(10, 3 + 10 - 1)
    exact = [c for c in s.candidates if c.exact]
    assert len(exact) >= s.scoring["unscorable_by_gram"]
    for c in exact[:40]:
        assert_allclose(c.loss, _dense_loss(u, y, c.na, c.nb, c.nk, k0, True), rtol=EXACT_RTOL)
    # the leaders were verified, and the Gram error measured on them is reported
    assert all(c.exact for c in s.candidates[:5])
    assert 0 <= s.scoring["gram_loss_rel_error_max"] < 1e-6
    assert (s.best.na, s.best.nb, s.best.nk) == (3, 1, 0)  # Table C.1 minimal structure


def test_undetermined_structures_are_listed_but_never_selected():
    rng = np.random.default_rng(4)
    n = 3000
    u = np.sin(0.05 * np.arange(n)) + 1e-4 * rng.standard_normal(n)
    y = lfilter([0.0, 0.5], [1.0, -0.8], u) + 0.1 * rng.standard_normal(n)
    s = select_order(u, y, dt=1.0, na_max=3, nb_max=5, nk_max=1)
    assert s.candidates[0].determined
    flags = [c.determined for c in s.candidates]
    assert not all(flags)
    assert flags == sorted(flags, reverse=True)  # determined first


PLATFORM = ("no_payload", "symmetric", "asymmetric")


def test_common_order_of_the_platform_recordings_covers_each_own_best():
    # Each payload alone: Table C.1's minimal structures (3,1,0), (3,1,0), (3,1,1); the common
    # structure must contain all three: (3, 2, 0), the thesis's structure.
    data = [(*_platform(n), 0.05) for n in PLATFORM]
    j = select_common_order(data, labels=PLATFORM, na_max=5, nb_max=4, nk_max=2, estimate_offset=True)
    assert [s.selected for s in j.searches] == [(3, 1, 0), (3, 1, 0), (3, 1, 1)]
    assert j.selected == (3, 2, 0)
    assert j.far == ()
    # joint score = sum of the per-recording BIC (independent: dense lstsq on each common window)
    k0 = max(5, 2 + 4 - 1)
    best = j.candidates[0]
    total = 0.0
    for (u, y, _), sc in zip(data, best.scores, strict=True):
        N = y.size - k0
        V = _dense_loss(u, y, 3, 2, 0, k0, True)
        bic = N * np.log(V / N) + 6 * np.log(N)
        assert_allclose(sc, bic, rtol=1e-9)
        total += bic
    assert_allclose(best.score, total, rtol=1e-9)
    scores = [c.score for c in j.candidates if c.covers]
    assert scores == sorted(scores)


def test_common_order_reports_recordings_far_from_their_own_best():
    rng = np.random.default_rng(9)
    u1 = rng.standard_normal(4000)
    y1 = lfilter([0.8], [1.0, -0.5], u1) + lfilter([1.0], [1.0, -0.5], 0.05 * rng.standard_normal(4000))
    a2 = np.real(np.poly([0.9, 0.8, 0.6 + 0.3j, 0.6 - 0.3j]))
    u2 = rng.standard_normal(4000)
    y2 = lfilter([0.3, 0.2, -0.1], a2, u2) + lfilter([1.0], a2, 0.05 * rng.standard_normal(4000))
    j = select_common_order([(u1, y1, 1.0), (u2, y2, 1.0)], labels=["simple", "rich"],
                            na_max=5, nb_max=4, nk_max=1)
    assert j.searches[0].selected == (1, 1, 0)
    assert j.searches[1].selected == (4, 3, 0)
    assert j.selected == (4, 3, 0)
    assert [f["recording"] for f in j.far] == ["simple"]
    assert j.far[0]["extra_params"] == 5 and j.far[0]["delta_score"] > 0
    assert "'simple'" in j.notes()[0]


def test_identify_recordings_uses_the_common_order(tmp_path):
    from identification.io import identify_recordings, models_document

    paths = [PLATFORM_DATA / f"{n}.csv" for n in PLATFORM]
    with pytest.warns(DesignerWarning, match="non-minimum phase"):  # asymmetric: Tustin zero
        models = identify_recordings(paths, options={"na_max": 5, "nb_max": 4, "nk_max": 2})
    assert {(m.arx.na, m.arx.nb, m.arx.nk) for m in models} == {(3, 2, 0)}
    doc = models_document(models)
    assert doc["order_selection"]["selected"] == {"na": 3, "nb": 2, "nk": 0}
    own = [m["order_selection"]["own_selected"] for m in doc["models"]]
    assert own == [{"na": 3, "nb": 1, "nk": 0}, {"na": 3, "nb": 1, "nk": 0}, {"na": 3, "nb": 1, "nk": 1}]
    assert all(m["order_selection"]["candidates"] for m in doc["models"])  # per-recording tables kept


def test_grid_too_costly_is_refused_before_any_work(monkeypatch):
    # issue 11: na_max = 200 with 6000 samples ran for more than 5 minutes; now refused by the
    # estimate alone, naming the key (no Gram matrix is built: LaggedProducts would raise).
    import identification.order as order

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(order, "LaggedProducts", boom)
    u, y = _platform("symmetric")
    with pytest.raises(ConfigError, match=r"identification\.na_max = 200.*floating-point operations"):
        select_order(u, y, dt=0.05, na_max=200)
    with pytest.raises(ConfigError, match=r"identification\.na_max = 200"):
        check_grid(6000, na_max=200, nb_max=10, nk_max=3)


def test_grid_too_large_for_the_data_names_key_and_counts():
    with pytest.raises(ConfigError, match=r"identification\.na_max = 30.*needs at least 610 equations"):
        check_grid(400, na_max=30, nb_max=30, nk_max=0)
    with pytest.raises(ConfigError, match=r"identification\.nk_max = -1"):
        check_grid(400, na_max=3, nb_max=3, nk_max=-1)
    check_grid(6000, na_max=10, nb_max=10, nk_max=3)  # the default grid passes
