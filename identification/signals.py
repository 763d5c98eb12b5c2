"""Excitation signals for identification experiments."""

from __future__ import annotations

import numpy as np

from .errors import ConfigError

__all__ = ["chirp", "prbs"]


def chirp(t, *, amplitude: float, f0_hz: float, f1_hz: float, duration: float | None = None):
    """Linear chirp of thesis eq. C.3: ``A·cos(ω1 t + (ω2 − ω1) t² / (2M))``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time in seconds.
    amplitude : float
        Peak amplitude ``A`` (input units, e.g. volts).
    f0_hz, f1_hz : float
        Start and end frequencies in Hz (``ω = 2π f``).
    duration : float, optional
        Sweep length ``M`` in seconds; defaults to ``t[-1] − t[0]``.

    Notes
    -----
    The instantaneous frequency is the derivative of the phase, ``ω1 + (ω2 − ω1) t / M``:
    it sweeps from ω1 at ``t = 0`` to ω2 at ``t = M``.
    """
    t = np.asarray(t, dtype=float)
    if not (f0_hz > 0 and f1_hz > 0):
        raise ConfigError(f"chirp frequencies must be > 0 Hz, got {f0_hz}, {f1_hz}")
    M = float(duration) if duration is not None else float(t[-1] - t[0])
    if not M > 0:
        raise ConfigError(f"chirp duration must be > 0 s, got {M}")
    w1, w2 = 2 * np.pi * f0_hz, 2 * np.pi * f1_hz
    tt = t - t[0]
    return amplitude * np.cos(w1 * tt + (w2 - w1) * tt**2 / (2 * M))


def prbs(n_samples: int, *, order: int = 10, amplitude: float = 1.0, hold: int = 1,
         seed: int = 1):
    """Maximum-length pseudo-random binary sequence (±amplitude) from a Fibonacci LFSR.

    Parameters
    ----------
    n_samples : int
        Length of the returned sequence.
    order : int
        Register length ``m`` (2…16); the period is ``hold·(2^m − 1)`` samples.
    amplitude : float
        Output levels ``±amplitude``.
    hold : int
        Samples each bit is held (lowers the bandwidth to about ``1/(hold·dt)``).
    seed : int
        Non-zero initial register state.
    """
    taps = {2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
            9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 11, 10, 4), 13: (13, 12, 11, 8),
            14: (14, 13, 12, 2), 15: (15, 14), 16: (16, 15, 13, 4)}
    if order not in taps:
        raise ConfigError(f"PRBS order must be in 2..16, got {order}")
    if hold < 1:
        raise ConfigError(f"PRBS hold must be >= 1, got {hold}")
    state = seed & ((1 << order) - 1) or 1
    n_bits = -(-n_samples // hold)
    bits = np.empty(n_bits)
    for i in range(n_bits):
        bits[i] = state & 1
        fb = 0
        for tap in taps[order]:
            fb ^= (state >> (order - tap)) & 1
        state = (state >> 1) | (fb << (order - 1))
    seq = np.repeat(2.0 * bits - 1.0, hold)[:n_samples]
    return amplitude * seq
