"""Excitation signals against their closed forms."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.signals import chirp, prbs


def test_chirp_is_eq_c3_and_sweeps_the_band():
    t = np.arange(0, 300, 0.05)
    u = chirp(t, amplitude=3.0, f0_hz=0.04, f1_hz=2.0)
    w1, w2, M = 2 * np.pi * 0.04, 2 * np.pi * 2.0, t[-1]
    assert_allclose(u, 3.0 * np.cos(w1 * t + (w2 - w1) * t**2 / (2 * M)))  # eq. C.3
    assert np.max(np.abs(u)) <= 3.0
    phase = w1 * t + (w2 - w1) * t**2 / (2 * M)
    inst = np.gradient(phase, t) / (2 * np.pi)
    assert_allclose([inst[0], inst[-1]], [0.04, 2.0], rtol=1e-2)  # one-sided differences at the ends


@pytest.mark.parametrize("order", [3, 7, 10])
def test_prbs_is_maximum_length(order):
    period = 2**order - 1
    s = prbs(2 * period, order=order)
    assert_allclose(s[:period], s[period:])  # periodic with period 2^m - 1
    assert s[:period].sum() == 1.0  # one more +1 than -1 (m-sequence balance)
    # two-valued circular autocorrelation: N at lag 0, -1 elsewhere
    x = s[:period]
    ac = np.array([x @ np.roll(x, k) for k in range(1, period)])
    assert_allclose(ac, -1.0)


def test_prbs_hold_and_amplitude():
    s = prbs(40, order=4, amplitude=2.5, hold=4)
    assert set(np.unique(s)) <= {-2.5, 2.5}
    assert np.all(s.reshape(10, 4) == s.reshape(10, 4)[:, :1])
