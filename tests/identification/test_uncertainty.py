"""The uncertainty bound of the control model against what the data support
(identification.uncertainty).

Reference: a known plant (a lightly damped second-order mode with a lag, ZOH-sampled by
``scipy.signal.cont2discrete``, independent of the project's d2c), simulated with white *sensor*
noise (output error: the ARX fit is biased, the covariance alone does not cover it); the true
relative error ``|G_true − G_c| / |G_c|`` of the identified and of the reduced model is computed
from the exact discrete truth with ``scipy.signal.freqz``.
"""

import warnings

import numpy as np
import pytest
from scipy import signal

from identification.identify import identify
from identification.io import models_document
from identification.recording import recording_from_arrays
from identification.reduction import reduce_identified
from identification.signals import prbs
from identification.uncertainty import (
    UNINFORMED_FLOOR,
    UncertaintyBound,
    uncertainty_bound,
    uncertainty_bounds,
    weight_at,
)

DT = 0.01
N = 6000
#: Issue 15's honesty requirement: the bound covers the true error at >= 90 % of the band.
MIN_COVERAGE = 0.90
#: "Not vacuous": the median over the excited band well below 100 %.
MAX_MEDIAN = 0.5
#: The envelope is an upper bound of the raw bound (exactly, up to float rounding).
ENVELOPE_RTOL = 1e-12


def _truth():
    """G(s) = 2 · 30² / ((s² + 2·0.15·30 s + 30²)(0.05 s + 1)), ZOH at DT (scipy)."""
    num = [2.0 * 900.0]
    den = np.polymul([1.0, 9.0, 900.0], [0.05, 1.0])
    numd, dend, _ = signal.cont2discrete((num, den), DT, method="zoh")
    return np.ravel(numd), np.ravel(dend)


def _true_response(w):
    numd, dend = _truth()
    _, h = signal.freqz(numd, dend, worN=np.asarray(w) * DT)
    return h


@pytest.fixture(scope="module")
def payload():
    rng = np.random.default_rng(20261218)
    numd, dend = _truth()
    u = prbs(N, order=11, amplitude=1.0, hold=2, seed=7)
    y0 = signal.lfilter(numd, dend, u)
    y = 5.0 + y0 + 0.01 * np.ptp(y0) * rng.standard_normal(N)  # 1 % of the span, white sensor noise
    rec = recording_from_arrays(u + 1.0, y, dt=DT, name="known")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(rec, na=6, nb=6, nk=1)
        red, _ = reduce_identified([m])
    return m, red[0]


def _relative_error(bound, control_model):
    from identification.uncertainty import _tf_response

    w = bound.frequency_rad_s
    Gc = _tf_response(control_model.discrete, w, DT)
    return np.abs(_true_response(w) - Gc) / np.abs(Gc)


@pytest.mark.parametrize("reduced", [False, True], ids=["identified", "reduced"])
def test_bound_covers_the_true_relative_error_and_is_not_vacuous(payload, reduced):
    m, red = payload
    b = uncertainty_bound(m, red) if reduced else uncertainty_bound(m)
    err = _relative_error(b, red if reduced else m)
    w = b.frequency_rad_s
    band = (w >= b.band[0]) & (w <= b.band[1])
    coverage = float(np.mean(err[band] <= b.relative_bound[band]))
    median = b.median_in_band()
    print(f"{'reduced' if reduced else 'identified'}: coverage {100 * coverage:.1f} % of the excited band, "
          f"median bound {median:.3f}, median true error {np.median(err[band]):.4f}")
    assert coverage >= MIN_COVERAGE
    assert median < MAX_MEDIAN


def test_bound_grows_above_the_excited_band_and_envelopes_every_component(payload):
    m, red = payload
    b = uncertainty_bound(m, red)
    w, W = b.frequency_rad_s, b.relative_bound
    c = b.components
    above = w > b.band[1]
    assert above.any() and np.all(W[above] >= UNINFORMED_FLOOR)
    assert np.all(np.diff(W[above]) >= 0)  # non-decreasing where the data are silent
    assert w[-1] == pytest.approx(np.pi / DT, rel=1e-12)  # up to Nyquist
    for key in ("reduction", "covariance", "nonparametric", "raw"):
        x = np.nan_to_num(c[key], nan=0.0)
        assert np.all(W >= x * (1 - ENVELOPE_RTOL)), key
    assert np.all(c["raw"] >= c["reduction"] + c["covariance"] - 1e-15)


def test_without_reduction_the_reduction_term_is_zero(payload):
    m, _ = payload
    b = uncertainty_bound(m)
    assert np.all(b.components["reduction"] == 0.0)
    assert "no reduction" in b.rule


def test_weight_interpolation_is_log_linear_and_held_outside():
    f = np.array([1.0, 10.0, 100.0])
    b = np.array([0.1, 0.2, 2.0])
    got = weight_at(f, b, [0.0, 0.5, np.sqrt(10.0), 10.0, 1e4])
    np.testing.assert_allclose(got, [0.1, 0.1, 0.15, 0.2, 2.0], rtol=1e-12)


def test_models_document_writes_the_bound_under_the_design_key_path(payload, tmp_path):
    from designer.artifacts import read_artifact, write_artifact

    m, red = payload
    doc = models_document([m], uncertainty=uncertainty_bounds([m], [red]))
    entry = doc["models"][0]["uncertainty"]
    assert len(entry["frequency_rad_s"]) == len(entry["relative_bound"]) > 10
    assert set(entry["components"]) == {"reduction", "covariance", "nonparametric", "raw"}
    path = tmp_path / "models.json"
    write_artifact(path, doc, "models")  # validated against the shipped schema
    back = read_artifact(path, "models")
    assert back["models"][0]["uncertainty"]["rule"] == entry["rule"]
    default = models_document([m])["models"][0]["uncertainty"]  # `designer identify`: G_c = the model
    assert "no reduction" in default["rule"]


def test_mismatched_control_models_are_refused(payload):
    m, red = payload
    with pytest.raises(ValueError, match="control model"):
        uncertainty_bounds([m, m], [red])
    assert isinstance(uncertainty_bound(m), UncertaintyBound)
