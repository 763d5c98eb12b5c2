"""Data-based model checks: the Welch/H1 estimate against the analytic response of a simulated
plant, and the ARX covariance band against Monte-Carlo draws.

References: ``G(e^{jω dt})`` evaluated from the plant's polynomials (closed form); Monte-Carlo
draws of θ from N(θ̂, Σ̂) with the frequency response of every draw (independent of the
first-order propagation); the confidence level (95 %) as the expected coverage.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification.arx import fit_arx
from identification.identify import identify
from identification.recording import recording_from_arrays
from identification.spectral import arx_frequency_response, welch_frf

NUM = np.array([0.0, 0.1, 0.05])  # powers of z^-1
DEN = np.array([1.0, -1.2, 0.5])  # poles 0.6 +- 0.37j
DT = 0.01
HIGH_COHERENCE = 0.9
MIN_COVERAGE = 0.88  # 95 % band, a few hundred correlated bins
MC_DRAWS = 4000
MC_BAND_RTOL = 0.1  # first-order half-width vs Monte-Carlo percentiles


def _true(w):
    z = np.exp(-1j * w * DT)
    return (NUM[1] * z + NUM[2] * z**2) / (1 + DEN[1] * z + DEN[2] * z**2)


def _wrap(deg):
    return (deg + 180.0) % 360.0 - 180.0


def _data(n=40000, noise=0.05, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = lfilter(NUM, DEN, u) + noise * rng.standard_normal(n)
    return u, y


def test_welch_estimate_matches_the_analytic_response_within_its_band():
    u, y = _data()
    est = welch_frf(u, y, dt=DT, nperseg=512)
    assert est.w[-1] == pytest.approx(np.pi / DT)  # up to Nyquist, rad/s
    assert est.w[0] == pytest.approx(2 * np.pi / (512 * DT))
    G = _true(est.w)
    hi = est.coherence > HIGH_COHERENCE
    assert hi.sum() >= 50  # enough well-determined bins to measure a coverage
    true_db = 20 * np.log10(np.abs(G))
    in_mag = (true_db >= est.mag_db_lo) & (true_db <= est.mag_db_hi)
    dphase = _wrap(np.degrees(np.angle(G)) - est.phase_deg)
    half = (est.phase_deg_hi - est.phase_deg_lo) / 2
    in_phase = np.abs(dphase) <= half
    assert in_mag[hi].mean() >= MIN_COVERAGE
    assert in_phase[hi].mean() >= MIN_COVERAGE
    # and the band is informative where the coherence is high (not a trivially wide band)
    assert np.median((est.mag_db_hi - est.mag_db_lo)[hi]) < 1.0
    # the estimate itself: within 0.5 dB where the coherence is high
    assert np.max(np.abs(est.mag_db - true_db)[hi]) < 0.5


def test_coherence_is_one_without_noise_and_low_for_noise_only():
    u, y = _data(n=8192, noise=0.0)
    assert np.min(welch_frf(u, y, dt=DT).coherence) > 0.999
    rng = np.random.default_rng(5)
    e = rng.standard_normal(8192)
    assert np.mean(welch_frf(u, e, dt=DT).coherence) < 0.1


def test_long_records_are_processed_in_batches_with_the_same_result():
    # batching is exact: one record split into segment batches gives the same sums
    import identification.spectral as sp

    u, y = _data(n=20000)
    a = welch_frf(u, y, dt=DT, nperseg=256)
    old = sp.BATCH_SEGMENTS
    try:
        sp.BATCH_SEGMENTS = 7
        b = welch_frf(u, y, dt=DT, nperseg=256)
    finally:
        sp.BATCH_SEGMENTS = old
    assert_allclose(b.H, a.H, rtol=1e-12)
    assert a.n_segments == 1 + (20000 - 256) // 128


def test_arx_band_matches_monte_carlo_draws():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(3000)
    y = lfilter(NUM, DEN, u) + lfilter([1.0], DEN, 0.05 * rng.standard_normal(3000))
    m = fit_arx(u, y, na=2, nb=2, nk=1, dt=DT)
    w = np.logspace(-1, np.log10(np.pi / DT), 30)
    r = arx_frequency_response(m, w)
    # nominal response is the ARX polynomial ratio
    z = np.exp(-1j * w * DT)
    G = z * (m.b[0] + m.b[1] * z) / (1 + m.a[0] * z + m.a[1] * z**2)
    assert_allclose(r.G, G, rtol=1e-12)
    draws = rng.multivariate_normal(m.theta, m.covariance, size=MC_DRAWS)
    Gd = z[None, :] * (draws[:, 2:3] + draws[:, 3:4] * z) / (1 + draws[:, 0:1] * z + draws[:, 1:2] * z**2)
    mag = 20 * np.log10(np.abs(Gd))
    lo, hi = np.percentile(mag, [2.5, 97.5], axis=0)
    half_mc = (hi - lo) / 2
    half = (r.mag_db_hi - r.mag_db_lo) / 2
    assert_allclose(half, half_mc, rtol=MC_BAND_RTOL)
    ph = np.degrees(np.angle(Gd / G[None, :]))  # around the nominal, no wrapping issue
    plo, phi = np.percentile(ph, [2.5, 97.5], axis=0)
    assert_allclose((r.phase_deg_hi - r.phase_deg_lo) / 2, (phi - plo) / 2, rtol=MC_BAND_RTOL, atol=1e-9)


def test_identify_stores_spectral_and_bode_bands():
    u, y = _data(n=6000, noise=0.0)
    rng = np.random.default_rng(1)
    y = lfilter(NUM, DEN, u) + lfilter([1.0], DEN, 0.01 * rng.standard_normal(u.size)) + 2.0
    rec = recording_from_arrays(u + 1.0, y, dt=DT, name="sim")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Tustin's zero at 2/dt for nk = 1 (reported elsewhere)
        m = identify(rec, na=2, nb=2, nk=1)
    d = m.to_dict()
    sp = d["spectral"]
    for key in ("w", "mag_db", "phase_deg", "coherence", "mag_db_lo", "mag_db_hi", "method"):
        assert key in sp
    assert len(sp["w"]) == len(sp["coherence"]) and max(sp["w"]) == pytest.approx(np.pi / DT)
    bode = d["bode"]
    for key in ("w", "mag_db", "phase_deg", "mag_db_lo", "mag_db_hi", "phase_deg_lo", "phase_deg_hi"):
        assert len(bode[key]) == len(bode["w"])
    assert np.all(np.asarray(bode["mag_db_lo"]) <= np.asarray(bode["mag_db"]))
    assert max(bode["w"]) == pytest.approx(np.pi / DT)
    assert d["ranges"] == {"u_min": float(rec.u.min()), "u_max": float(rec.u.max()),
                           "y_min": float(rec.y.min()), "y_max": float(rec.y.max())}
    assert d["noise_std"] == pytest.approx(0.01, rel=0.1)
