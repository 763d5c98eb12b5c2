"""Output-error / Box-Jenkins PEM and the refined IV against simulated truths
(tests/identification/plants.py)."""

import numpy as np
import pytest

from identification.arx import fit_arx, fit_arx_iv
from identification.errors import IdentificationError
from identification.pem import fit_bj, fit_oe, predict, prediction_errors
from tests.identification.plants import OE_B, OE_F, conveyor, oe_system

#: Estimates within this many of their own standard errors of the truth (two-sided 99.7 %).
SIGMAS = 3.0
#: Monte Carlo spread vs reported standard error: with 16 seeds the sample standard deviation
#: itself scatters by about 1/sqrt(2·15) = 18 %; these bounds are beyond 2.5 of those.
MC_RATIO = (0.55, 1.5)
#: Noise-free data: PEM / IV reproduce the truth to rounding of the filters and solves.
EXACT_ATOL = 1e-8


def _truth():
    return np.concatenate([OE_F, OE_B])


def test_oe_estimate_is_within_its_standard_errors_of_the_truth():
    # reference: the simulated OE system's own polynomials
    u, y = oe_system(seed=11)
    m = fit_oe(u, y, na=2, nb=2, nk=1, dt=1.0)
    z = np.abs(np.concatenate([m.a, m.b]) - _truth()) / np.concatenate([m.a_std, m.b_std])
    assert np.all(z <= SIGMAS), z
    assert m.estimator == "oe" and m.noise_model is None
    # noise variance is that of the white output noise (0.5²) to its sampling spread
    assert m.noise_variance == pytest.approx(0.25, rel=0.1)
    # the covariance is in the ArxModel order [a, b] and its diagonal gives the std errors
    np.testing.assert_allclose(np.sqrt(np.diag(m.covariance)), np.concatenate([m.a_std, m.b_std]))


def test_oe_standard_errors_agree_with_the_monte_carlo_spread():
    # reference: the spread of the estimates over 16 independent noise realizations
    est, std = [], []
    for seed in range(16):
        u, y = oe_system(seed=100 + seed)
        m = fit_oe(u, y, na=2, nb=2, nk=1, dt=1.0)
        est.append(np.concatenate([m.a, m.b]))
        std.append(np.concatenate([m.a_std, m.b_std]))
    ratio = np.std(est, axis=0, ddof=1) / np.mean(std, axis=0)
    assert np.all((ratio > MC_RATIO[0]) & (ratio < MC_RATIO[1])), ratio
    # and the mean is unbiased to its own standard error
    assert np.all(np.abs(np.mean(est, axis=0) - _truth()) <= SIGMAS * np.mean(std, axis=0) / 4)


def test_least_squares_is_biased_on_the_same_oe_data():
    # the contrast that makes OE necessary: ARX LS on the OE data of the test above
    u, y = oe_system(seed=11)
    ls = fit_arx(u, y, na=2, nb=2, nk=1, dt=1.0)
    z = np.abs(np.concatenate([ls.a, ls.b]) - _truth()) / np.concatenate([ls.a_std, ls.b_std])
    assert np.max(z) > 10.0


@pytest.mark.parametrize("fit", [fit_oe, fit_bj, fit_arx_iv])
def test_noise_free_data_give_the_truth(fit):
    # closed form: exact B/F data are fitted exactly by every consistent estimator
    u, y = oe_system(seed=3, noise_std=0.0)
    m = fit(u, y, na=2, nb=2, nk=1, dt=1.0)
    np.testing.assert_allclose(np.concatenate([m.a, m.b]), _truth(), atol=EXACT_ATOL)


def test_box_jenkins_recovers_a_coloured_noise_model():
    # reference: the simulated noise filter v = e / (1 − 0.8 q⁻¹), i.e. C = 1, D = 1 − 0.8 q⁻¹
    from scipy.signal import lfilter

    rng = np.random.default_rng(5)
    u, x = oe_system(seed=5, noise_std=0.0, n=4000)
    y = x + lfilter([1.0], [1.0, -0.8], 0.3 * rng.standard_normal(u.size))
    m = fit_bj(u, y, na=2, nb=2, nk=1, dt=1.0, nc=0, nd=1)
    nm = m.noise_model
    assert abs(nm.d[0] + 0.8) <= SIGMAS * nm.d_std[0]
    z = np.abs(np.concatenate([m.a, m.b]) - _truth()) / np.concatenate([m.a_std, m.b_std])
    assert np.all(z <= SIGMAS), z
    assert m.estimator == "bj" and m.to_dict()["noise_model"]["d"] == pytest.approx(list(nm.d))
    # its one-step prediction errors are the white driving noise (std 0.3)
    e = prediction_errors(m, u, y)[200:]
    assert np.std(e) == pytest.approx(0.3, rel=0.05)
    # the one-step predictor is y minus those errors
    np.testing.assert_allclose(predict(m, u, y, steps=1)[200:], y[200:] - e, atol=1e-9)


def test_oe_refuses_bad_orders():
    u, y = oe_system(seed=1, n=200)
    with pytest.raises(IdentificationError, match="na must be an integer"):
        fit_oe(u, y, na=-1, nb=2, nk=1, dt=1.0)
    with pytest.raises(IdentificationError, match="nd must be an integer"):
        fit_bj(u, y, na=2, nb=2, nk=1, dt=1.0, nd=-1)


def test_iv_and_oe_work_on_the_conveyor_where_least_squares_is_biased():
    # issue 15's conveyor: white sensor noise of 1 % of the span, true structure (3, 3, 1)
    # reference: the exact ZOH polynomials of the simulated plant (plants.conveyor_truth)
    a, b, u, y, dt = conveyor(seed=2)
    u = u - 6.0
    y = y - 1.2
    iv = fit_arx_iv(u, y, na=3, nb=3, nk=1, dt=dt, estimate_offset=True)
    oe = fit_oe(u, y, na=3, nb=3, nk=1, dt=dt, estimate_offset=True)
    ls = fit_arx(u, y, na=3, nb=3, nk=1, dt=dt, estimate_offset=True)
    truth = np.concatenate([a, b])
    for m in (iv, oe):
        z = np.abs(np.concatenate([m.a, m.b]) - truth) / np.concatenate([m.a_std, m.b_std])
        assert np.all(z <= SIGMAS), (m.estimator, z)
        # poles within 1 % of the true ones (0.934 ± 0.101j, 0.939)
        np.testing.assert_allclose(np.sort_complex(np.roots(m.A_poly)),
                                   np.sort_complex(np.roots(np.r_[1, a])), rtol=0.01)
    # least squares: poles at 0.96 / 0.5 / 0.3 instead of ~0.94, coefficients hundreds of std errors off
    z_ls = np.abs(np.concatenate([ls.a, ls.b]) - truth) / np.concatenate([ls.a_std, ls.b_std])
    assert np.max(z_ls) > 100.0
    assert np.min(np.abs(np.roots(ls.A_poly))) < 0.6
    # DC gain: IV and OE within 1 % of the plant's 0.2 m/s per V
    for m in (iv, oe):
        assert m.b.sum() / m.A_poly.sum() == pytest.approx(0.2, rel=0.01)


def test_oe_model_flows_through_identify():
    # the B/F model in the ArxModel container: Tustin, ZOH d2c, validation all run unchanged
    import warnings

    from identification.identify import identify
    from identification.recording import recording_from_arrays

    _a, _b, u, y, dt = conveyor(seed=4, duration_s=20.0)
    rec = recording_from_arrays(u, y, dt=dt, name="belt")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(rec, na=3, nb=3, nk=1, estimator="oe")
    d = m.to_dict()
    assert d["arx"]["estimator"] == "oe" and d["estimator"]["method"] == "oe"
    assert d["closed_loop"]["detected"] is False
    # the continuous model's DC gain is the plant's (0.2 m/s per V) to 2 %
    assert m.analysis.dc_gain == pytest.approx(0.2, rel=0.02)
    # the OE residuals (output error) are white on the estimation data
    assert m.estimation.residuals.autocorrelation_ok
    assert m.dead_time_s == 0.0
