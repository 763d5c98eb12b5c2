"""Feedback detection and closed-loop consistency on a simulated P-controlled plant
(tests/identification/plants.py)."""

import warnings

import numpy as np
import pytest

from identification.arx import fit_arx
from identification.errors import IdentificationError
from identification.feedback import detect_feedback, fit_two_stage
from identification.pem import fit_bj, fit_oe
from tests.identification.plants import CL_B, CL_F, closed_loop

#: Estimates within this many of their own standard errors of the truth (two-sided 99.7 %).
SIGMAS = 3.0
#: A biased estimator is off by more than this many of its standard errors (measured: ARX
#: 15-20, OE 5-7 on these 20000 samples; consistent methods 0.3-2).
BIASED_SIGMAS = 4.0
N_CL = 20000


def _truth():
    return np.concatenate([CL_F, CL_B])


def _z(m):
    return np.max(np.abs(np.concatenate([m.a, m.b]) - _truth()) / np.concatenate([m.a_std, m.b_std]))


def _err(m):
    return np.max(np.abs(np.concatenate([m.a, m.b]) - _truth()))


@pytest.mark.parametrize("seed", [0, 1])
def test_feedback_is_detected_in_closed_loop_and_not_in_open_loop(seed):
    # reference: the simulation itself (u = kp (r − y) vs u = r, the same plant and noise)
    r, u, y = closed_loop(seed=seed)
    t = detect_feedback(u, y, reference=r)
    assert t.detected
    lag, val = t.peak
    assert val > t.bound and 1 <= lag <= 25
    assert t.evidence()["reference_given"] is True
    _, u_ol, y_ol = closed_loop(seed=seed, closed=False)
    t_ol = detect_feedback(u_ol, y_ol)
    assert not t_ol.detected
    assert t_ol.peak[1] < t.peak[1]


def test_direct_arx_and_oe_are_biased_in_closed_loop_where_the_closed_loop_methods_are_not():
    # reference: the simulated plant F = 1 − 1.5 q⁻¹ + 0.7 q⁻², B = q⁻¹ (0.5 + 0.25 q⁻¹) under
    # u = 0.3 (r − y) with coloured output noise. Numbers (seed 0): ARX ~24 std errors (0.05
    # absolute), OE ~6 (0.015), Box-Jenkins ~1.3 (0.002), two-stage 0.017 absolute.
    r, u, y = closed_loop(seed=0, n=N_CL)
    ls = fit_arx(u, y, na=2, nb=2, nk=1, dt=1.0)
    oe = fit_oe(u, y, na=2, nb=2, nk=1, dt=1.0)
    bj = fit_bj(u, y, na=2, nb=2, nk=1, dt=1.0)
    two = fit_two_stage(u, y, na=2, nb=2, nk=1, dt=1.0, reference=r)
    assert _z(ls) > BIASED_SIGMAS and _z(oe) > BIASED_SIGMAS
    assert _z(bj) <= SIGMAS
    assert two.estimator == "two_stage"
    # the two-stage method is consistent, but its errors carry the first stage's: closer to the
    # truth than direct OE and ARX (0.017 against 0.026 and 0.05 here), not as close as BJ
    assert _err(two) < _err(oe) and _err(two) < 0.5 * _err(ls)
    assert _err(bj) < 0.5 * _err(oe)


def test_two_stage_needs_a_reference():
    r, u, y = closed_loop(seed=0, n=500)
    with pytest.raises(IdentificationError, match="needs a reference"):
        fit_two_stage(u, y, na=2, nb=2, nk=1, dt=1.0)
    with pytest.raises(IdentificationError, match="constant"):
        fit_two_stage(u, y, na=2, nb=2, nk=1, dt=1.0, reference=np.ones_like(u))


def test_identify_records_the_feedback_and_the_closed_loop_method():
    from identification.identify import identify
    from identification.recording import recording_from_arrays

    r, u, y = closed_loop(seed=2, n=8000)
    rec = recording_from_arrays(u, y, dt=0.01, name="loop")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(rec, na=2, nb=2, nk=1, estimator="auto", operating_point="none", reference=r)
    d = m.to_dict()
    assert d["closed_loop"]["detected"] is True
    assert d["closed_loop"]["evidence"]["max_abs_correlation"] > d["closed_loop"]["evidence"]["bound"]
    # the choice is among the estimators consistent under feedback
    assert d["estimator"]["method"] in ("ls", "bj", "two_stage")
    assert {c["method"] for c in d["estimator"]["candidates"]} <= {"ls", "bj", "two_stage"}
    assert "consistent under feedback" in d["closed_loop"]["method"]
    assert "closed-loop" in d["estimator"]["reason"]
