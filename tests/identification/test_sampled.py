"""SampledModel: exact ZOH with dead time against a fine-grid simulation of the continuous plant.

Reference: ``scipy.signal.lsim`` of the continuous system on a grid 200x finer than dt, driven
by the piecewise-constant input delayed by tau (built sample by sample, independently of the
Franklin-Powell formulas), read at the instants t_k just before u[k] is applied.
"""

import numpy as np
import pytest
from scipy import signal

from identification.errors import DimensionError
from identification.sampled import SampledModel

FINE = 200
RTOL = 1e-6


def _fine_reference(A, B, C, D, dt, tau, u):
    N = u.size
    h = dt / FINE
    t = np.arange(N * FINE + 1) * h
    # u(t - tau) with u(t) = u[j] on [j dt, (j+1) dt); sampled on the fine grid (left values)
    idx = np.floor((t - tau) / dt + 1e-9).astype(int)
    ud = np.where(idx >= 0, u[np.clip(idx, 0, N - 1)], 0.0)
    sys = signal.StateSpace(A, B, C, D)
    # lsim's default interpolation is linear between samples; with h this small and ud
    # piecewise constant we use 'zoh'-like behaviour by holding: lsim with interp=False
    _, _, x = signal.lsim(sys, ud, t, interp=False)
    # y at t_k^- : state at k*FINE, input just before the instant (left limit)
    k = np.arange(N) * FINE
    u_left = np.where(idx[np.maximum(k - 1, 0)] >= 0, u[np.clip(idx[np.maximum(k - 1, 0)], 0, N - 1)], 0.0)
    u_left[0] = 0.0
    return (x[k] @ np.asarray(C).T).ravel() + float(np.asarray(D).ravel()[0]) * u_left


@pytest.mark.parametrize("tau_over_dt", [0.0, 0.37, 1.0, 2.6, 4.0])
@pytest.mark.parametrize("D", [0.0, 0.3])
def test_zoh_with_dead_time_matches_fine_simulation(tau_over_dt, D):
    dt = 0.1
    A = np.array([[0.0, 1.0], [-4.0, -0.8]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[2.0, 0.5]])
    rng = np.random.default_rng(3)
    u = rng.standard_normal(60)
    tau = tau_over_dt * dt
    sm = SampledModel.from_continuous(A, B, C, [[D]], dt, dead_time_s=tau)
    y = sm.simulate(u)
    ref = _fine_reference(A, B, C, [[D]], dt, tau, u)
    np.testing.assert_allclose(y, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())
    assert sm.J[0, 0] == 0.0


def test_memory_and_padding_keep_the_transfer_function():
    A = np.array([[-1.0]])
    sm = SampledModel.from_continuous(A, [[1.0]], [[1.0]], [[0.0]], 0.5, dead_time_s=1.25)
    assert sm.memory == 3  # whole delay 2 samples + the fractional part
    p = sm.padded(6)
    u = np.random.default_rng(0).standard_normal(40)
    np.testing.assert_allclose(p.simulate(u), sm.simulate(u), rtol=0, atol=1e-14)
    with pytest.raises(DimensionError):
        sm.padded(1)


def test_no_delay_no_feedthrough_is_plain_zoh():
    import control

    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    sm = SampledModel.from_continuous(A, B, C, [[0.0]], 0.05)
    ref = control.sample_system(control.ss(A, B, C, 0), 0.05, method="zoh")
    assert sm.memory == 0
    np.testing.assert_allclose(sm.Phi, ref.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sm.Gamma, ref.B, rtol=1e-12, atol=1e-14)


def test_refuses_bad_arguments():
    with pytest.raises(DimensionError, match="dt"):
        SampledModel.from_continuous([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.0)
    with pytest.raises(DimensionError, match="dead time"):
        SampledModel.from_continuous([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1, dead_time_s=-1)
    with pytest.raises(DimensionError, match="J\\[0\\]"):
        SampledModel(np.eye(1), np.ones((1, 2)), np.ones((1, 1)), np.array([[1.0, 0.0]]), 0.1)
