"""Checks across the recordings of one design, before any fit: one sample time, and the
input/output columns the right way round.

References: closed-form sinusoids (a resampled recording must equal the sinusoid sampled at the
common rate), the committed recordings (``data/families``, ``data/stabilized_platform``: open and
closed loop, none may be refused) and the same files with their columns swapped (every
open-loop one must be refused).
"""

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from identification.errors import DesignerWarning, RecordingError
from identification.io import identify_recordings
from identification.recording import (
    check_causality,
    check_recordings,
    common_sample_time,
    load_recording,
    recording_from_arrays,
)

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = sorted((ROOT / "data" / "families").glob("*/*.csv")) + sorted(
    (ROOT / "data" / "stabilized_platform").glob("*.csv"))
#: Closed-loop recordings (the unstable family under a PD controller, the level tank under an
#: operator's P controller).
CLOSED_LOOP = [p for p in COMMITTED if p.parent.name in ("unstable", "level_tank")]
#: Resampling error allowed away from the ends, relative to the amplitude: the anti-alias FIR of
#: resample_poly passes a sine at 1/10 of the new Nyquist frequency with a ripple below this.
RESAMPLE_RTOL = 2e-3


def _write(path, dt, u, y):
    t = dt * np.arange(u.size)
    with open(path, "w") as fh:
        fh.write("time,u,y\n")
        for row in zip(t, u, y, strict=True):
            fh.write(f"{row[0]:.9g},{row[1]:.9g},{row[2]:.9g}\n")
    return path


def _sines(dt, n, f_hz=5.0):
    t = dt * np.arange(n)
    return np.sin(2 * math.pi * f_hz * t), 2.0 + np.cos(2 * math.pi * f_hz * t)


def test_mixed_rates_are_resampled_to_the_slowest_with_a_warning(tmp_path):
    slow = load_recording(_write(tmp_path / "slow.csv", 0.01, *_sines(0.01, 1000)))
    fast = load_recording(_write(tmp_path / "fast.csv", 0.005, *_sines(0.005, 2000)))
    with pytest.warns(DesignerWarning, match=r"fast\.csv \(0\.005 s\).*slowest, dt = 0\.01 s.*slow\.csv"):
        out = common_sample_time([slow, fast])
    assert out[0] is slow
    r = out[1]
    assert r.dt == pytest.approx(0.01) and r.n_samples == 1000
    assert r.columns["resampled_from_dt"] == pytest.approx(0.005) and r.columns["resample"] == "1/2"
    u_ref, y_ref = _sines(0.01, 1000)  # the sinusoids sampled at the common rate (closed form)
    mid = slice(50, -50)
    np.testing.assert_allclose(r.u[mid], u_ref[mid], atol=RESAMPLE_RTOL)
    np.testing.assert_allclose(r.y[mid], y_ref[mid], atol=RESAMPLE_RTOL * 2.0)


def test_rates_without_a_clean_ratio_are_refused_in_one_line(tmp_path):
    a = load_recording(_write(tmp_path / "a.csv", 0.01, *_sines(0.01, 500)))
    b = load_recording(_write(tmp_path / "b.csv", 0.0073, *_sines(0.0073, 700)))
    with pytest.raises(RecordingError) as exc:
        common_sample_time([a, b])
    msg = str(exc.value)
    assert "'b.csv' has dt = 0.0073 s" in msg and "'a.csv' dt = 0.01 s" in msg and "\n" not in msg


def test_equal_rates_pass_unchanged(tmp_path):
    a = load_recording(_write(tmp_path / "a.csv", 0.01, *_sines(0.01, 500)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert common_sample_time([a, None, a]) == [a, None, a]


def test_swapped_columns_are_refused_before_any_fit():
    path = ROOT / "data" / "families" / "thermal" / "empty.csv"
    with pytest.raises(RecordingError, match=r"^recording 'empty\.csv': output 'u' appears to lead input "
                                             r"'y' .*: are the columns swapped\?$"):
        identify_recordings([path], columns={"input_col": "y", "output_col": "u"})


# closed loop is left out: the input reacts to the output, so swapping is not told apart there
OPEN_LOOP_ESTIMATION = [p for p in COMMITTED if "validation" not in p.name and p not in CLOSED_LOOP]


@pytest.mark.parametrize("path", OPEN_LOOP_ESTIMATION, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_swapped_open_loop_recordings_are_caught(path):
    rec = load_recording(path)
    assert check_causality(replace(rec, u=rec.y, y=rec.u)).verdict == "swapped"


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_committed_recording_is_refused(path):
    rec = load_recording(path)
    c = check_causality(rec)
    assert c.verdict != "swapped", (c.noncausal, c.causal)
    if path not in CLOSED_LOOP:
        assert c.verdict == "ok"


def test_simulated_closed_loop_is_not_refused():
    # Reference: y(k) = 0.9 y(k-1) + 0.2 u(k-1) + v(k), u = 0.1 d - 2 y (proportional feedback, a
    # weak dither d): u reacts to y at once, so the output "leads" the input, yet it is not swapped
    rng = np.random.default_rng(8)
    n = 6000
    d = rng.standard_normal(n)
    v = 0.05 * rng.standard_normal(n)
    # closed loop in one filter: y(k) = (0.9 - 0.4) y(k-1) + 0.02 d(k-1) + v(k)
    y = lfilter([1.0], [1.0, -0.5], v + 0.02 * np.r_[0.0, d[:-1]])
    u = 0.1 * d - 2.0 * y
    c = check_causality(recording_from_arrays(u, y, dt=0.01, name="closed"))
    assert c.verdict != "swapped" and c.noncausal > 0


def test_check_recordings_keeps_pairs_and_none():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(3000)
    y = lfilter([0.0, 0.5], [1.0, -0.7], u) + 0.01 * rng.standard_normal(3000)
    r = recording_from_arrays(u, y, dt=0.1, name="open")
    recs, vals = check_recordings([r], [None])
    assert recs == [r] and vals == [None]
    with pytest.raises(RecordingError, match="'open': output 'y' appears to lead input 'u'"):
        check_recordings([replace(r, u=y, y=u, columns={"input": "u", "output": "y"})])
