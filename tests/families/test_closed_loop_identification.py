"""``data/families/level_tank`` (integrator + pump lag + 0.3 s transport delay, recorded in closed
loop under an operator's P controller): the automatic estimator choice and the delay interval
against the truth.

Independent reference: truth.json's exact sampled model ``sampled_at_recording_dt`` (a, b, nk),
itself checked against an ODE integration by ``tests/families/test_rigs.py``.
"""

import warnings

import numpy as np
import pytest
from scipy.signal import freqz

from tests.families.truth import FAMILIES, load_family

#: Band of the comparison (rad/s): the dither's (PRBS held 1.2 s) and the loop's crossover
#: (0.075-0.15 rad/s) lie inside it.
BAND = (0.02, 2.0)
#: Bounds of the relative frequency-response error |G_model - G_true| / |G_true| over BAND.
#: Measured with the chosen model (bj, integrating, (2, 2, 2)): median 0.012-0.026, max
#: 0.35-1.28 (the max at the band's top, where |G| is 40 dB below the crossover); least squares
#: before this choice: median 0.73-0.88, max 4.7-8.6.
MEDIAN_BOUND = 0.1
MAX_BOUND = 2.0


def _rel_error(model, payload):
    st = payload.raw["sampled_at_recording_dt"]
    w = np.logspace(np.log10(BAND[0]), np.log10(BAND[1]), 200)
    dt = payload.recording_dt
    _, ht = freqz(st["b"], st["a"], worN=w * dt)
    _, hm = freqz(model.B_poly, model.A_poly, worN=w * dt)
    return np.abs(hm - ht) / np.abs(ht)


@pytest.mark.slow  # the family's identification with the closed-loop choice: ~15 s
def test_level_tank_closed_loop_choice_matches_the_truth_and_its_delay_interval_holds_the_true_nk():
    from identification.io import identify_recordings, models_document

    folder = FAMILIES / "level_tank"
    truth = load_family("level_tank")
    names = list(truth)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = identify_recordings([folder / f"{n}.csv" for n in names],
                                     validation=[folder / f"{n}_validation.csv" for n in names],
                                     names=names, columns={"reference_col": "r"})
        doc = models_document(models)
    for m, entry in zip(models, doc["models"], strict=True):
        p = truth[m.name]
        rel = _rel_error(m.arx, p)
        assert np.median(rel) < MEDIAN_BOUND and rel.max() < MAX_BOUND, (m.name, np.median(rel), rel.max())
        assert m.closed_loop["detected"] or m.closed_loop["reference_given"]
        assert "consistent under feedback" in m.closed_loop["method"]
        assert "increments" in m.estimator["reason"]
        di = entry["delay_interval"]
        nk_true = p.raw["sampled_at_recording_dt"]["nk"]
        assert di["nk_low"] >= 1 and di["nk_low"] <= nk_true <= di["nk_high"], di
        assert m.arx.nk >= 1


def test_level_tank_integrating_pem_and_closed_loop_delay_scan_on_one_recording():
    """Default tier: the estimator and the delay scan the choice uses, on 'narrow' alone."""
    from identification.delay import closed_loop_delay_interval, delay_interval
    from identification.pem import fit_integrating

    p = load_family("level_tank")["narrow"]
    _, u, y = p.recording("estimation")
    nk_true = p.raw["sampled_at_recording_dt"]["nk"]
    m = fit_integrating(u, y, na=2, nb=2, nk=nk_true, dt=p.recording_dt, estimate_offset=True,
                        nc=1, nd=1)
    rel = _rel_error(m, p)
    assert np.median(rel) < MEDIAN_BOUND and rel.max() < MAX_BOUND
    # the ARX scan reads the P controller's same-sample reaction as a feedthrough (0..0) ...
    assert delay_interval(u, y, dt=p.recording_dt).nk_high == 0
    # ... the closed-loop scan does not, and holds the true nk
    est = closed_loop_delay_interval(u, y, dt=p.recording_dt, na=2, nb=2, integrating=True)
    assert 1 <= est.nk_low <= nk_true <= est.nk_high
