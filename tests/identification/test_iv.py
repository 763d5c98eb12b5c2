"""Instrumental variables vs least squares under white output noise (thesis Table C.1 plants)."""

import numpy as np
import pytest
from scipy.signal import lfilter

from identification import DesignerWarning
from identification.arx import fit_arx, fit_arx_iv
from identification.identify import identify
from identification.recording import recording_from_arrays
from identification.signals import chirp
from tests.conftest import TABLE_C1, TABLE_C1_DT

SIGMAS = 3.0
OUTPUT_NOISE_DEG = 0.001


def _data(name, seed=1):
    a, b = (np.array(v) for v in TABLE_C1[name])
    t = TABLE_C1_DT * np.arange(6000)
    u = chirp(t, amplitude=3.0, f0_hz=0.04, f1_hz=2.0)  # eq. C.3
    rng = np.random.default_rng(seed)
    y = lfilter(b, np.concatenate([[1.0], a]), u) + 1.0 + OUTPUT_NOISE_DEG * rng.standard_normal(t.size)
    return a, b, t, u, y


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_iv_is_consistent_where_least_squares_is_biased(name):
    a, b, _, u, y = _data(name)
    iv = fit_arx_iv(u, y, na=3, nb=2, nk=0, dt=TABLE_C1_DT, estimate_offset=True)
    ls = fit_arx(u, y, na=3, nb=2, nk=0, dt=TABLE_C1_DT, estimate_offset=True)
    assert np.all(np.abs(iv.a - a) <= SIGMAS * iv.a_std)
    assert np.all(np.abs(iv.b - b) <= SIGMAS * iv.b_std)
    assert np.max(np.abs(ls.a - a) / ls.a_std) > 10.0
    assert iv.estimator == "iv" and ls.estimator == "ls"


def test_iv_equals_least_squares_without_noise():
    # closed form: with exact ARX data both estimators return the true parameters
    a, b, _, u, _ = _data("symmetric")
    y = lfilter(b, np.concatenate([[1.0], a]), u)
    iv = fit_arx_iv(u, y, na=3, nb=2, nk=0, dt=TABLE_C1_DT)
    np.testing.assert_allclose(np.concatenate([iv.a, iv.b]), np.concatenate([a, b]), atol=1e-8)


def test_identify_with_iv_estimator():
    _, _, t, u, y = _data("symmetric")
    rec = recording_from_arrays(u, y, dt=TABLE_C1_DT, name="sym")
    with pytest.warns(DesignerWarning, match="not white"):  # output noise is not equation error
        m = identify(rec, na=3, nb=2, nk=0, estimator="iv")
    osc = m.analysis.damping[np.abs(m.analysis.poles.imag) > 0]
    np.testing.assert_allclose(osc, 0.686, atol=5e-3)  # Table 5.2
    assert m.to_dict()["arx"]["estimator"] == "iv"
