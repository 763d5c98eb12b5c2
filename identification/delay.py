"""Input delay (dead time) estimated from the data, to bound the order search.

Method (the loss scan of MATLAB's ``delayest``): a low-order ARX model ``(na, nb) = (4, 4)`` with a
constant is fitted for every delay ``nk = 0 … max_lag``; a delay shorter than the true one only
adds coefficients the fit sets near zero, a longer one drops the first informative lags and the
loss rises, so the delay is the ``nk`` of the smallest loss. With the runtime's timing (y[k] read
before u[k] acts) a plant without dead time has ``nk = 1``, a dead time of d samples ``nk = d + 1``,
a logger that samples after actuating ``nk = 0``. The estimate only bounds the order search
(``nk_max = max(3, nk + 2)``); the search picks ``nk`` itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["estimate_delay", "delay_grid_bound", "SCAN_ORDERS"]

#: (na, nb) of the scanned ARX models.
SCAN_ORDERS = (4, 4)


def estimate_delay(u, y, *, dt: float = 1.0, max_lag: int = 30) -> int | None:
    """The ``nk`` of the smallest loss of ARX ``(4, 4, nk)``, ``nk = 0 … max_lag`` (None when no
    fit is possible: a record too short or an input that excites nothing)."""
    from .arx import fit_arx
    from .errors import DesignerError

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    na, nb = SCAN_ORDERS
    L = int(min(max_lag, max(0, u.size // 20 - na - nb)))
    losses = []
    for nk in range(L + 1):
        try:
            m = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=True)
        except DesignerError:
            losses.append(np.inf)
            continue
        losses.append(m.loss / max(m.n_samples, 1))
    if not losses or not np.isfinite(np.min(losses)):
        return None
    return int(np.argmin(losses))


def delay_grid_bound(recordings, *, limit: int = 30) -> tuple[int, str]:
    """``(nk_max, rule)`` for the order search: two beyond the largest estimated delay, at least 3."""
    est = [estimate_delay(r.u, r.y, dt=r.dt, max_lag=limit) for r in recordings]
    known = [e for e in est if e is not None]
    nk_max = int(min(limit, max(3, (max(known) + 2) if known else 3)))
    shown = ", ".join(f"{r.name}: {'-' if e is None else e}" for r, e in zip(recordings, est, strict=True))
    return nk_max, (f"max(3, largest estimated delay + 2) with the delays (ARX (4, 4, nk) loss scan) {shown}")
