"""Operating-point handling: what is removed from the data before (or during) the ARX fit.

Methods
-------
``"offset"`` (default)
    Nothing is subtracted; a constant ``c`` is estimated jointly in the regression
    ``A(q) y = B(q) u + c + e``. This is unbiased for integrating and near-integrating plants.
    Evidence (tests/identification/test_operating_point.py): the thesis's symmetric-payload
    model (pole at z = 0.99987) identified from its own chirp response plus an output offset
    gives damping 0.6862 with the joint offset but 0.689 after mean removal — removing the
    mean of a drifting output is a wrong model of its operating point.
``"mean"``
    Subtract the estimation-data means ``u0``, ``y0`` (MATLAB ``detrend(…, 0)``).
``"linear"``
    Subtract least-squares straight lines from u and y (MATLAB ``detrend``).
``"none"``
    Use the data as recorded.

The removed quantities are stored in :class:`OperatingPoint` and *reapplied* (not
re-estimated) to validation data, as a model's operating point must be.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["OperatingPoint", "OPERATING_POINT_METHODS", "estimate_operating_point"]

OPERATING_POINT_METHODS = ("offset", "mean", "linear", "none")


@dataclass(frozen=True)
class OperatingPoint:
    """Trend removed from u and y: ``x_removed(t) = x0 + slope·(t − t_ref)``.

    Attributes
    ----------
    method : str
        One of :data:`OPERATING_POINT_METHODS`.
    u0, y0 : float
        Levels removed (input units, output units); for ``"offset"`` they are the data
        means, recorded for information only (nothing is removed).
    u_slope, y_slope : float
        Slopes per second removed by ``"linear"`` (0 otherwise).
    t_ref : float
        Time (s) at which the linear trend equals ``u0``/``y0``.
    """

    method: str
    u0: float = 0.0
    y0: float = 0.0
    u_slope: float = 0.0
    y_slope: float = 0.0
    t_ref: float = 0.0

    @property
    def estimates_offset(self) -> bool:
        """True when the ARX regression must carry a constant term."""
        return self.method == "offset"

    def remove(self, t, u, y) -> tuple[np.ndarray, np.ndarray]:
        """Data with this operating point removed (validation data uses the stored values)."""
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.method in ("none", "offset"):
            return u, y
        tt = np.asarray(t, dtype=float) - self.t_ref
        return u - self.u0 - self.u_slope * tt, y - self.y0 - self.y_slope * tt

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "u0": self.u0,
            "y0": self.y0,
            "u_slope": self.u_slope,
            "y_slope": self.y_slope,
            "t_ref": self.t_ref,
        }


def estimate_operating_point(t, u, y, *, method: str = "offset") -> OperatingPoint:
    """Estimate the operating point of an estimation recording.

    Parameters
    ----------
    t, u, y : ndarray, shape (N,)
        Time in seconds, input and output samples.
    method : str
        See the module docstring.
    """
    if method not in OPERATING_POINT_METHODS:
        raise ConfigError(
            f"operating point method must be one of {', '.join(OPERATING_POINT_METHODS)}, "
            f"got {method!r}"
        )
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if method == "none":
        return OperatingPoint("none")
    if method in ("mean", "offset"):
        return OperatingPoint(method, u0=float(u.mean()), y0=float(y.mean()))
    t_ref = float(t.mean())
    tt = t - t_ref
    denom = float(tt @ tt)
    us = float(tt @ (u - u.mean()) / denom)
    ys = float(tt @ (y - y.mean()) / denom)
    return OperatingPoint("linear", u0=float(u.mean()), y0=float(y.mean()), u_slope=us,
                          y_slope=ys, t_ref=t_ref)
