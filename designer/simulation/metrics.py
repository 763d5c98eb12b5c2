"""Closed-loop performance metrics, vectorized over scenarios (rows).

Definitions (e is the regulated error ``y − r``, u the applied input, dt the sample time)
------------------------------------------------------------------------------------------
* ``iae = Σ|e| dt``, ``ise = Σ e² dt``, ``rms = sqrt(mean e²)``, ``max_abs_e = max |e|``.
* ``settling_time``: time after ``t_event`` from which |e| stays inside the band
  ``band × scale`` (2 % by default); ``scale`` is the peak |e| after ``t_event`` unless given
  (for a disturbance-rejection test pass the disturbance amplitude). ``inf`` when the error
  is still outside the band at the end; 0 when it never leaves it.
* ``overshoot_percent``: the largest excursion of e to the side opposite its peak (signed
  peak after ``t_event``), after the peak, in percent of |peak| (0 for a monotone recovery).
* ``tv = Σ|u[k+1] − u[k]|`` (control total variation: chattering), ``energy = Σ u² dt``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from identification.errors import DimensionError

__all__ = ["Metrics", "closed_loop_metrics", "SETTLING_BAND"]

#: Default settling band (fraction of the scale).
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class Metrics:
    """Metrics per scenario; every field has shape (S,)."""

    iae: np.ndarray
    ise: np.ndarray
    rms: np.ndarray
    max_abs_e: np.ndarray
    settling_time: np.ndarray
    overshoot_percent: np.ndarray
    tv: np.ndarray
    energy: np.ndarray

    def as_dict(self) -> dict:
        return {k: np.asarray(v) for k, v in asdict(self).items()}

    def row(self, i: int) -> dict:
        """Scalars of scenario i."""
        return {k: float(np.asarray(v)[i]) for k, v in asdict(self).items()}


def closed_loop_metrics(t, e, u, *, band: float = SETTLING_BAND, t_event: float = 0.0,
                        scale=None) -> Metrics:
    """Metrics of closed-loop runs.

    Parameters
    ----------
    t : array (N,)
        Uniform sample times, s.
    e : array (S, N) or (N,)
        Regulated error.
    u : array (S, N) or (N,)
        Applied input, V.
    band : float
        Settling band as a fraction of ``scale``.
    t_event : float
        Time of the step / disturbance onset, s (settling and overshoot are measured from it).
    scale : float or array (S,), optional
        Reference magnitude of the band (default the peak |e| after ``t_event``).

    Returns
    -------
    Metrics
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    e = np.atleast_2d(np.asarray(e, dtype=float))
    u = np.atleast_2d(np.asarray(u, dtype=float))
    if e.shape[1] != t.size or u.shape != e.shape:
        raise DimensionError(f"closed_loop_metrics: t {t.shape}, e {e.shape}, u {u.shape} "
                             "do not fit (expected e and u of shape (S, len(t)))")
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    ae = np.abs(e)
    iae = ae.sum(axis=1) * dt
    ise = (e * e).sum(axis=1) * dt
    rms = np.sqrt(np.mean(e * e, axis=1))
    max_abs = ae.max(axis=1)
    tv = np.abs(np.diff(u, axis=1)).sum(axis=1)
    energy = (u * u).sum(axis=1) * dt

    after = t >= t_event - 1e-12
    ea = e[:, after]
    ta = t[after]
    S = e.shape[0]
    ipk = np.argmax(np.abs(ea), axis=1)
    peak = ea[np.arange(S), ipk]
    sc = np.abs(peak) if scale is None else np.broadcast_to(np.asarray(scale, float), (S,))
    thr = band * sc
    outside = np.abs(ea) > thr[:, None]
    any_out = outside.any(axis=1)
    last_out = ea.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    settle = np.where(any_out, np.nan, 0.0)
    for s in np.flatnonzero(any_out):
        j = last_out[s]
        settle[s] = np.inf if j >= ea.shape[1] - 1 else ta[j + 1] - t_event
    over = np.zeros(S)
    for s in range(S):
        if peak[s] == 0:
            continue
        tail = -np.sign(peak[s]) * ea[s, ipk[s]:]
        over[s] = 100.0 * max(0.0, float(tail.max())) / abs(peak[s])
    return Metrics(iae=iae, ise=ise, rms=rms, max_abs_e=max_abs, settling_time=settle,
                   overshoot_percent=over, tv=tv, energy=energy)
