"""Operating-point handling on the near-integrating thesis model (the issue's evidence)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import ConfigError, analyze, arx_to_discrete_tf, tustin_d2c
from identification.arx import fit_arx
from identification.operating_point import estimate_operating_point
from identification.signals import chirp
from tests.conftest import TABLE_C1, TABLE_C1_DT


def _damping(a, b):
    an = analyze(tustin_d2c(arx_to_discrete_tf(a, b, 0, TABLE_C1_DT)))
    return float(an.damping[np.abs(an.poles.imag) > 0][0])


def test_joint_offset_does_not_bias_near_integrator():
    # Symmetric payload of Table C.1 (pole at z = 0.99987), noise-free chirp response of
    # eq. C.3 plus a 2 degree output offset. Reference: the damping of Table C.1 itself.
    a, b = (np.array(v) for v in TABLE_C1["symmetric"])
    t = TABLE_C1_DT * np.arange(6000)
    u = chirp(t, amplitude=3.0, f0_hz=0.04, f1_hz=2.0)
    y = lfilter(b, np.concatenate([[1.0], a]), u) + 2.0
    truth = _damping(a, b)
    assert_allclose(truth, 0.6862, atol=1e-4)

    op = estimate_operating_point(t, u, y, method="offset")
    m = fit_arx(*op.remove(t, u, y), na=3, nb=2, nk=0, dt=TABLE_C1_DT, estimate_offset=True)
    assert_allclose(_damping(m.a, m.b), truth, atol=1e-6)

    op = estimate_operating_point(t, u, y, method="mean")
    m = fit_arx(*op.remove(t, u, y), na=3, nb=2, nk=0, dt=TABLE_C1_DT)
    assert abs(_damping(m.a, m.b) - truth) > 1e-3  # mean removal biases the model


def test_stored_operating_point_is_reapplied_not_reestimated():
    t = np.arange(100.0)
    op = estimate_operating_point(t, t * 0 + 1.0 + np.sin(t), 3.0 + 0.1 * t, method="linear")
    assert_allclose(op.y_slope, 0.1)
    u2, y2 = op.remove(t, np.full(100, 5.0), np.zeros(100))
    assert_allclose(y2, -(3.0 + 0.1 * t))  # the estimation trend, not the new data's
    assert_allclose(u2, 5.0 - op.u0 - op.u_slope * (t - op.t_ref))


def test_unknown_method():
    with pytest.raises(ConfigError, match="operating point method"):
        estimate_operating_point([0, 1], [0, 1], [0, 1], method="median")
