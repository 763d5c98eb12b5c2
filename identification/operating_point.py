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

The operating point of the identified model
-------------------------------------------
:func:`model_operating_point` gives the point ``(u0, y0)`` in absolute units (input and output
units of the recording) about which the model holds in deviation variables
``A(q)(y − y0) = B(q)(u − u0) + e`` — the point a deployed controller regulates around:

* ``"mean"``: the removed means;
* ``"linear"``: the removed straight lines at the record's middle ``t_ref`` (= the means);
* ``"none"``: ``(0, 0)``: the model was fitted to the data as recorded, so its origin is the
  absolute origin;
* ``"offset"``: the model's equilibrium ``A(1) y0 = B(1) u0 + c`` at the mean input
  ``u0 = mean(u)``: ``y0 = (B(1) u0 + c) / A(1)``.
* ``"offset"`` with an integrating model (``|A(1)| <= INTEGRATING_TOL · ‖[1, a]‖₁``) or a
  practically integrating one (the equilibrium above falls outside the recorded output range
  widened by its width on both sides): ``y0`` is not determined by ``u0`` — every output level
  is an equilibrium of the input ``u0 = −c / B(1)`` that holds the output still — so
  ``u0 = −c / B(1)`` (the mean input when ``B(1) = 0``) and ``y0 = mean(y)``, the recorded level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["OperatingPoint", "OPERATING_POINT_METHODS", "estimate_operating_point", "Equilibrium",
           "model_operating_point", "INTEGRATING_TOL"]

OPERATING_POINT_METHODS = ("offset", "mean", "linear", "none")
#: ``|A(1)|`` relative to ``‖[1, a]‖₁`` at or below which a model counts as integrating.
INTEGRATING_TOL = 1e-6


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
        """Data with this operating point removed (validation data uses the stored values).

        ``t`` (s) is used by ``"linear"`` only; the other methods accept ``t = None``.
        """
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.method in ("none", "offset"):
            return u, y
        if self.method == "mean":
            return u - self.u0, y - self.y0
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
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if method == "none":
        return OperatingPoint("none")
    if method in ("mean", "offset"):
        return OperatingPoint(method, u0=float(u.mean()), y0=float(y.mean()))
    t = np.asarray(t, dtype=float)
    t_ref = float(t.mean())
    tt = t - t_ref
    denom = float(tt @ tt)
    us = float(tt @ (u - u.mean()) / denom)
    ys = float(tt @ (y - y.mean()) / denom)
    return OperatingPoint("linear", u0=float(u.mean()), y0=float(y.mean()), u_slope=us,
                          y_slope=ys, t_ref=t_ref)


@dataclass(frozen=True)
class Equilibrium:
    """Operating point of an identified model in absolute units (module docstring).

    Attributes
    ----------
    u0 : float
        Input level, input units.
    y0 : float
        Output level, output units.
    rule : str
        How (u0, y0) were obtained.
    integrating : bool
        True when y0 is not determined by u0 (integrating or practically integrating model).
    """

    u0: float
    y0: float
    rule: str
    integrating: bool = False

    def to_dict(self) -> dict:
        return {"u0": self.u0, "y0": self.y0, "rule": self.rule, "integrating": self.integrating}


def model_operating_point(op: OperatingPoint, model, u, y) -> Equilibrium:
    """The operating point ``(u0, y0)`` of an ARX model fitted with ``op`` (module docstring).

    Parameters
    ----------
    op : OperatingPoint
    model : ArxModel
        Fitted on the data with ``op`` removed.
    u, y : ndarray, shape (N,)
        The estimation recording in absolute units.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if op.method == "mean":
        return Equilibrium(op.u0, op.y0, "means of the estimation recording (removed before the fit)")
    if op.method == "linear":
        return Equilibrium(op.u0, op.y0, "removed straight-line trends at the record's middle "
                                         f"t_ref = {op.t_ref:.6g} s (the means)")
    if op.method == "none":
        return Equilibrium(0.0, 0.0, "data used as recorded: the model is in absolute units and its "
                                     "origin is the operating point")
    A1 = 1.0 + float(np.sum(model.a))
    B1 = float(np.sum(model.b))
    c = float(model.offset)
    u_mean, y_mean = float(u.mean()), float(y.mean())
    scale = 1.0 + float(np.sum(np.abs(model.a)))
    integrating = abs(A1) <= INTEGRATING_TOL * scale
    reason = "integrating model (A(1) = 0)"
    if not integrating:
        y0 = (B1 * u_mean + c) / A1
        lo, hi = float(y.min()), float(y.max())
        span = hi - lo
        if np.isfinite(y0) and lo - span <= y0 <= hi + span:
            return Equilibrium(u_mean, float(y0), "model equilibrium A(1) y0 = B(1) u0 + c at the mean "
                                                  "input u0")
        integrating = True
        reason = (f"practically integrating model (its equilibrium at the mean input, y = {y0:.6g}, "
                  "lies far outside the recorded output range)")
    if B1 != 0.0:
        return Equilibrium(-c / B1, y_mean, f"{reason}: u0 = -c/B(1) holds the output still, y0 = "
                                            "mean of the recorded output", True)
    return Equilibrium(u_mean, y_mean, f"{reason} with B(1) = 0: the recorded means", True)
