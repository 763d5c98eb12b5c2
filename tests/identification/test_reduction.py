"""Control-model reduction against known truths.

References: a discrete model built as a known second-order plant times near-cancelling
pole-zero pairs must reduce to order 2 with the plant's poles and exactly its DC gain
(balanced residualization keeps it: Liu & Anderson 1989); the Hankel singular values equal
those of python-control's balanced realization; on the servo and arm families the reduced
identified models carry the true poles of ``truth.json``.
"""

import control
import numpy as np
import pytest

from identification.reduction import excited_band, reduce_discrete

DT = 0.01


def _plant():
    true = control.c2d(control.tf([4.0], [1.0, 1.2, 4.0]), DT)  # wn 2 rad/s, zeta 0.3
    junk = control.tf([1.0, -0.5], [1.0, -0.5005], DT) * control.tf([1.0, 0.3], [1.0, 0.3001], DT)
    return true, true * junk


def test_near_cancellations_are_removed_and_the_dc_gain_kept():
    true, full = _plant()
    red, info = reduce_discrete(full, band=(0.05, 0.5 * np.pi / DT), tol=1e-3)
    assert info.full_order == 4 and info.order == 2
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(red.A)),
                               np.sort_complex(control.poles(true)), rtol=2e-3)
    np.testing.assert_allclose(control.dcgain(red), control.dcgain(full), rtol=1e-10)
    w = np.logspace(-1, np.log10(0.5 * np.pi / DT), 100)
    g = np.squeeze(control.frequency_response(full, w).complex)
    gr = np.squeeze(control.frequency_response(red, w).complex)
    floor = 1e-3 * np.max(np.abs(g))  # the documented metric: relative, floored at 1e-3 of the peak
    assert np.max(np.abs(gr - g) / np.maximum(np.abs(g), floor)) <= 1e-3


def test_hankel_values_match_a_lyapunov_reference():
    import scipy.linalg as sla

    _, full = _plant()
    ss = control.ss(full)
    A, B, C = ss.A, ss.B, ss.C
    Wc = sla.solve_discrete_lyapunov(A, B @ B.T)
    Wo = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    ref = np.sort(np.sqrt(np.abs(np.linalg.eigvals(Wc @ Wo))))[::-1]
    _, info = reduce_discrete(full, band=(0.05, 100.0), order=4)
    big = ref > 1e-4 * ref[0]  # eig(Wc Wo) resolves the small ones only to ~1e-6 of the largest
    np.testing.assert_allclose(np.asarray(info.hankel)[big], ref[big], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(info.hankel)[~big], ref[~big], atol=1e-5 * ref[0])


def test_unstable_and_integrating_modes_are_kept_exactly():
    plant = control.c2d(control.tf([1.0], [1.0, -2.0]) * control.tf([1.0], [1.0, 0.0])
                        * control.tf([50.0], [1.0, 50.0]), DT)
    red, info = reduce_discrete(plant, band=(0.1, 0.5 * np.pi / DT), tol=0.05)
    assert info.kept == 2
    z = np.linalg.eigvals(red.A)
    assert np.min(np.abs(z - np.exp(2.0 * DT))) < 1e-9 and np.min(np.abs(z - 1.0)) < 1e-9


def test_excited_band_of_a_chirp():
    from scipy.signal import chirp

    t = np.arange(0, 60, DT)
    u = chirp(t, f0=0.1, f1=5.0, t1=60, method="logarithmic")
    lo, hi = excited_band(u, DT)
    assert 2 * np.pi * 0.05 < lo < 2 * np.pi * 0.3 and 2 * np.pi * 4 < hi < 2 * np.pi * 8


@pytest.mark.parametrize(("family", "order"), [("servo", None), ("arm", 4), ("unstable", 3)])
def test_reduced_family_models_carry_the_true_poles(family, order):
    import warnings

    from designer.config import load_config
    from designer.pipeline import _identify
    from identification.reduction import reduce_identified
    from tests.families.truth import FAMILIES, load_family

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models, _ = _identify(load_config(FAMILIES / family / "config.toml"))
    red, infos = reduce_identified(models)
    truth = load_family(family)
    for m, info in zip(red, infos, strict=True):
        if order is not None:
            assert info.order == order
        assert info.error <= 0.05
        true_poles = np.roots(truth[m.name].den)
        got = np.linalg.eigvals(np.asarray(m.delay_free.A))
        for p in true_poles:  # every true pole has an identified counterpart within 3 %
            assert np.min(np.abs(got - p)) <= 0.03 * max(abs(p), 1.0), (m.name, p, got)
