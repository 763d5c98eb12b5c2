"""HOSM state-disturbance observer, drift observer, ESO and the Lipschitz estimate."""

import control
import numpy as np
import pytest

from designer.control.observers import (
    DriftObserver,
    ExtendedStateObserver,
    StateDisturbanceObserver,
    default_lambdas,
    eso_gains,
    estimate_lipschitz,
)
from identification.errors import ConfigError

#: Estimation tolerances after convergence (noise-free, dt = 1e-3), per estimated quantity.
#: The homogeneous discretization has accuracy ~ L τ^{m+1-i}; these are generous bounds.
XI_TOL = (1e-4, 5e-3, 5e-2)
F_TOL = 0.05
T_CONVERGED = 4.0


def _signals(t, b0):
    """y'' = f + b0 u with f = sin t, u = cos 3t: y = −sin t − (b0/9) cos 3t (closed form)."""
    f = np.sin(t)
    u = np.cos(3 * t)
    y = -np.sin(t) - b0 / 9 * np.cos(3 * t)
    dy = -np.cos(t) + b0 / 3 * np.sin(3 * t)
    return y, dy, f, u


@pytest.mark.parametrize("order", [1, 2, 3])
def test_default_lambdas_issue_values(order):
    expected = {1: [1.5, 1.1], 2: [2.0, 2.12, 1.1], 3: [3.0, 4.16, 3.06, 1.1]}[order]
    np.testing.assert_allclose(default_lambdas(order), expected, rtol=5e-3)


@pytest.mark.parametrize("discretization", ["taylor", "euler"])
@pytest.mark.parametrize("order", [2, 3])
def test_state_disturbance_observer_converges(order, discretization):
    """r = 2: ξ̂1 → y, ξ̂2 → y', f̂ → f (Theorem 4.1), analytic signals as reference."""
    dt, b0 = 1e-3, 2.0
    t = np.arange(0, 6, dt)
    y, dy, f, u = _signals(t, b0)
    # |f^{(m-r+1)}| <= 1 for f = sin t; L = 2 leaves margin
    obs = StateDisturbanceObserver(order=order, relative_degree=2, L=2.0, dt=dt, b0=b0,
                                   discretization=discretization)
    est = np.empty((t.size, 3))
    for k in range(t.size):
        est[k, :2], est[k, 2] = obs.step(y[k], u[k])
    # estimates after step k refer to t[k+1]
    yk, dyk, fk, _ = _signals(t + dt, b0)
    late = t >= T_CONVERGED
    assert np.max(np.abs(est[late, 0] - yk[late])) < XI_TOL[0]
    assert np.max(np.abs(est[late, 1] - dyk[late])) < XI_TOL[1]
    assert np.max(np.abs(est[late, 2] - fk[late])) < F_TOL


def test_taylor_beats_euler_at_controller_rate():
    """At dt = 0.01 the homogeneous (Taylor) scheme estimates f better than explicit Euler."""
    dt, b0 = 0.01, 2.0
    t = np.arange(0, 8, dt)
    y, _, _, u = _signals(t, b0)
    _, _, fk, _ = _signals(t + dt, b0)
    err = {}
    for disc in ("taylor", "euler"):
        obs = StateDisturbanceObserver(order=3, relative_degree=2, L=2.0, dt=dt, b0=b0,
                                       discretization=disc)
        fh = np.array([obs.step(y[k], u[k])[1] for k in range(t.size)])
        err[disc] = np.sqrt(np.mean((fh - fk)[t > 4] ** 2))
    assert err["taylor"] < err["euler"]


def test_noise_accuracy_scales_like_homogeneity():
    """Theorem 4.2: |f̂ − f| ~ ε^{1/(m+1)}-type scaling: 100x more noise must cost less than
    100x in drift error (a linear observer of the same bandwidth would scale 100x)."""
    dt, b0 = 1e-3, 2.0
    t = np.arange(0, 6, dt)
    y, _, _, u = _signals(t, b0)
    _, _, fk, _ = _signals(t + dt, b0)
    rng = np.random.default_rng(0)
    base = rng.uniform(-1, 1, size=t.size)
    errs = []
    for eps in (1e-5, 1e-3):
        obs = StateDisturbanceObserver(order=2, relative_degree=2, L=2.0, dt=dt, b0=b0)
        fh = np.array([obs.step(y[k] + eps * base[k], u[k])[1] for k in range(t.size)])
        errs.append(np.max(np.abs(fh - fk)[t > T_CONVERGED]))
    assert errs[1] / errs[0] < 30.0


def test_drift_observer_on_measured_velocity():
    """Chapter 3 form: σ1 measured, σ1' = f + b u, f = sin t (closed form)."""
    dt, b = 1e-3, 3.0
    t = np.arange(0, 5, dt)
    u = np.cos(3 * t)
    s1 = -np.cos(t) + b / 3 * np.sin(3 * t)  # σ1' = sin t + b cos 3t
    obs = DriftObserver(order=1, L=2.0, dt=dt, b=b)
    fh = np.array([obs.step(s1[k], u[k])[1] for k in range(t.size)])
    late = t > 2.0
    assert np.max(np.abs(fh[late] - np.sin(t + dt)[late])) < 0.05


def test_observer_rejects_bad_parameters():
    with pytest.raises(ConfigError, match="relative_degree"):
        StateDisturbanceObserver(order=2, relative_degree=3, L=1, dt=0.01, b0=1)
    with pytest.raises(ConfigError, match="lambdas"):
        StateDisturbanceObserver(order=2, relative_degree=1, L=1, dt=0.01, b0=1,
                                 lambdas=[1, 2])


@pytest.mark.parametrize("r", [1, 2, 3])
def test_eso_gains_place_all_poles_at_minus_bandwidth(r):
    w = 15.0
    obs = ExtendedStateObserver(relative_degree=r, bandwidth=w, dt=0.01, b0=1.0)
    Lc = eso_gains(r, w).reshape(-1, 1)
    eig = np.linalg.eigvals(obs.A - Lc @ obs.C)
    # reference: the characteristic polynomial must be (s + w)^{r+1}
    np.testing.assert_allclose(np.poly(eig), np.poly([-w] * (r + 1)), rtol=1e-8)
    ref = control.c2d(control.ss(obs.A - Lc @ obs.C, np.hstack([obs.B, Lc]), np.eye(r + 1),
                                 np.zeros((r + 1, 2))), 0.01, method="zoh")
    np.testing.assert_allclose(obs.Phi, ref.A, atol=1e-12)
    np.testing.assert_allclose(obs.Gamma, ref.B, atol=1e-12)


def test_eso_tracks_slow_drift():
    dt, b0 = 1e-3, 2.0
    t = np.arange(0, 6, dt)
    y, _, _, u = _signals(t, b0)
    _, _, fk, _ = _signals(t + dt, b0)
    obs = ExtendedStateObserver(relative_degree=2, bandwidth=40.0, dt=dt, b0=b0)
    fh = np.array([obs.step(y[k], u[k])[1] for k in range(t.size)])
    # linear ESO: f error ~ f^{(3)} / w^3 * C(3,..) is small but not zero
    assert np.max(np.abs(fh - fk)[t > 2]) < 0.1


@pytest.mark.parametrize("w", [1.0, 2.0])
def test_estimate_lipschitz_closed_form(w):
    """y = sin(w t), r = 2, m = 2, u = 0: f = y'', f' = −w³ cos(w t), max |f'| = w³."""
    dt = 1e-3
    t = np.arange(0, 20, dt)
    est = estimate_lipschitz(np.sin(w * t), np.zeros_like(t), dt, order=2, relative_degree=2,
                             b0=1.0, quantile=1.0, safety=1.0, window_s=0.2)
    assert est.derivative_order == 1
    assert est.L == pytest.approx(w**3, rel=0.02)
