"""Simulated plants with known truth for the estimator tests (numpy / scipy only).

* :func:`conveyor`: a belt conveyor like issue 15's (200 Hz, 0-12 V with an actuator offset,
  third-order continuous plant sampled by ZOH: exact ARX structure (3, 3, 1)), white sensor
  noise of a given fraction of the output span;
* :func:`oe_system`: a second-order output-error system ``y = B/F u + e`` with white input;
* :func:`closed_loop`: a second-order plant under a proportional controller with a PRBS-like
  reference and coloured output noise ``v = e / (1 − 0.9 q⁻¹)``.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import chirp as scipy_chirp
from scipy.signal import cont2discrete, lfilter

#: Conveyor: K wn² / ((tau s + 1)(s² + 2 zeta wn s + wn²)), m/s per V.
CONVEYOR = {"K": 0.2, "tau": 0.08, "wn": 25.0, "zeta": 0.5, "dt": 0.005, "u0": 6.0, "y0": 1.2}


def conveyor_truth(dt: float = CONVEYOR["dt"]):
    """Exact ZOH ARX polynomials ``(a, b)`` of the conveyor (structure (3, 3, 1))."""
    c = CONVEYOR
    num = [c["K"] * c["wn"] ** 2]
    den = np.polymul([c["tau"], 1.0], [1.0, 2 * c["zeta"] * c["wn"], c["wn"] ** 2])
    bd, ad, _ = cont2discrete((num, den), dt, method="zoh")
    return np.asarray(ad[1:], dtype=float), np.squeeze(bd)[1:].astype(float)


def conveyor(*, seed: int = 0, duration_s: float = 30.0, noise_fraction: float = 0.01,
             equation_error: bool = False):
    """``(a, b, u, y, dt)``: a logarithmic chirp 0.05-10 Hz of ±4 V around 6 V.

    With ``equation_error`` the noise enters as ARX equation error ``e/A`` (the model for
    which least squares is consistent) instead of white sensor noise.
    """
    c = CONVEYOR
    a, b = conveyor_truth()
    dt = c["dt"]
    n = int(round(duration_s / dt))
    t = dt * np.arange(n)
    u = c["u0"] + 4.0 * scipy_chirp(t, f0=0.05, t1=duration_s, f1=10.0, method="logarithmic")
    x = lfilter(np.concatenate([[0.0], b]), np.concatenate([[1.0], a]), u - c["u0"])
    rng = np.random.default_rng(seed)
    w = noise_fraction * np.ptp(x) * rng.standard_normal(n)
    if equation_error:
        w = lfilter([1.0], np.concatenate([[1.0], a]), w * abs(1 + a.sum()))
    return a, b, u, x + c["y0"] + w, dt


#: Output-error truth: F = 1 − 1.5 q⁻¹ + 0.7 q⁻², B = q⁻¹ (1 + 0.5 q⁻¹).
OE_F = np.array([-1.5, 0.7])
OE_B = np.array([1.0, 0.5])


def oe_system(*, seed: int, n: int = 2000, noise_std: float = 0.5):
    """``(u, y)`` of ``y = B/F u(k − 1) + e`` with white Gaussian input and white noise e."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    x = lfilter(np.concatenate([[0.0], OE_B]), np.concatenate([[1.0], OE_F]), u)
    return u, x + noise_std * rng.standard_normal(n)


#: Closed-loop plant: F = 1 − 1.5 q⁻¹ + 0.7 q⁻², B = q⁻¹ (0.5 + 0.25 q⁻¹); u = kp (r − y).
CL_F = np.array([-1.5, 0.7])
CL_B = np.array([0.5, 0.25])


def closed_loop(*, seed: int = 0, n: int = 6000, kp: float = 0.3, noise_std: float = 0.05,
                closed: bool = True):
    """``(r, u, y)`` of the plant under ``u = kp (r − y)`` (or ``u = r`` when not ``closed``).

    The reference holds a random ±1 for 10 samples at a time; the output noise is coloured,
    ``v(k) = 0.9 v(k−1) + e(k)``.
    """
    rng = np.random.default_rng(seed)
    r = np.sign(rng.standard_normal(n // 10 + 1)).repeat(10)[:n]
    e = noise_std * rng.standard_normal(n)
    v = lfilter([1.0], [1.0, -0.9], e)
    x = np.zeros(n)
    u = np.zeros(n)
    y = np.zeros(n)
    for k in range(n):
        if k >= 2:
            x[k] = -CL_F[0] * x[k - 1] - CL_F[1] * x[k - 2] + CL_B[0] * u[k - 1] + CL_B[1] * u[k - 2]
        y[k] = x[k] + v[k]
        u[k] = kp * (r[k] - y[k]) if closed else r[k]
    return r, u, y
