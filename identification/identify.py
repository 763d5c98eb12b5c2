"""One recording in, one validated continuous model out: the identification stage.

``identify`` chains operating-point handling → ARX fit (fixed or searched order) →
validation (estimation data and an optional separate validation recording) → Tustin d2c →
analysis, and returns an :class:`IdentifiedModel` whose :meth:`~IdentifiedModel.to_dict` is
one entry of ``models.json`` (key paths in DESIGN.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import numpy as np

from .arx import ESTIMATORS, ArxModel, fit_arx, fit_arx_iv
from .continuous import ModelAnalysis, analyze, arx_to_discrete_tf, controllable_canonical, tustin_d2c
from .errors import ConfigError, DesignerWarning
from .operating_point import OperatingPoint, estimate_operating_point
from .order import OrderSearch, select_order
from .recording import Recording
from .validation import PREDICTION_STEPS, ValidationResult, validate_model

__all__ = ["IdentifiedModel", "identify", "MAX_TRACE_POINTS", "LOW_FIT_PERCENT"]

#: Longest trace stored in an artifact (points); longer records are decimated.
MAX_TRACE_POINTS = 2000
#: Simulation fit % under which a warning is issued.
LOW_FIT_PERCENT = 70.0
#: Relative distance from s = 2/dt within which a right-half-plane zero is reported as the
#: Tustin image of a sample delay.
TUSTIN_ZERO_RTOL = 0.05
#: Points of the stored Bode diagram.
BODE_POINTS = 200


@dataclass(frozen=True)
class IdentifiedModel:
    """Everything known about one identified operating condition.

    Attributes
    ----------
    name : str
    recording : Recording
    operating_point : OperatingPoint
    arx : ArxModel
    order_search : OrderSearch or None
        None when the orders were fixed by the user.
    estimation : ValidationResult
        Fit and residual tests on the estimation data.
    validation : ValidationResult or None
        The same on the separate validation recording (with the stored operating point).
    validation_recording : Recording or None
    discrete : control.TransferFunction
        ``z``-domain model (without the offset term).
    continuous : control.StateSpace
        Tustin equivalent.
    canonical : control.StateSpace
        Controllable canonical realization of ``continuous`` (the polytope basis).
    analysis : ModelAnalysis
        Poles, zeros, damping, … of ``continuous``.
    warnings : tuple of str
    """

    name: str
    recording: Recording
    operating_point: OperatingPoint
    arx: ArxModel
    order_search: OrderSearch | None
    estimation: ValidationResult
    validation: ValidationResult | None
    validation_recording: Recording | None
    discrete: control.TransferFunction
    continuous: control.StateSpace
    canonical: control.StateSpace
    analysis: ModelAnalysis
    prewarp: float | None
    warnings: tuple[str, ...]

    def to_dict(self) -> dict:
        """The ``models.json`` entry (numpy values; use ``artifacts.to_jsonable``)."""
        an = self.analysis
        rec = self.recording
        return {
            "name": self.name,
            "dt": rec.dt,
            "source": rec.source_dict(),
            "operating_point": self.operating_point.to_dict(),
            "arx": self.arx.to_dict(),
            "order_selection": None if self.order_search is None else self.order_search.to_dict(),
            "fit": self.estimation.fit_dict(),
            "residuals": self.estimation.residuals.to_dict(),
            "validation": None if self.validation is None else {
                "source": self.validation_recording.source_dict(),
                "fit": self.validation.fit_dict(),
                "residuals": self.validation.residuals.to_dict(),
                "trace": _trace(self.validation_recording, self.validation),
            },
            "trace": _trace(rec, self.estimation),
            "discrete": {
                "num": np.squeeze(self.discrete.num[0][0]).tolist(),
                "den": np.squeeze(self.discrete.den[0][0]).tolist(),
            },
            "continuous": {
                "method": "tustin",
                "prewarp": self.prewarp,
                "A": self.continuous.A,
                "B": self.continuous.B,
                "C": self.continuous.C,
                "D": self.continuous.D,
                "poles": an.poles,
                "zeros": an.zeros,
                "damping": an.damping,
                "natural_frequencies": an.natural_frequencies,
                "dc_gain": an.dc_gain,
                "stable": an.stable,
                "minimum_phase": an.minimum_phase,
                "integrator": an.integrator,
            },
            "canonical": {
                "A": self.canonical.A,
                "B": self.canonical.B,
                "C": self.canonical.C,
                "D": self.canonical.D,
            },
            "bode": _bode(self.continuous, rec.dt),
            "warnings": list(self.warnings),
        }


def _trace(rec: Recording, res: ValidationResult) -> dict:
    step = max(1, -(-rec.n_samples // MAX_TRACE_POINTS))
    sl = slice(None, None, step)
    return {"t": rec.time[sl], "u": rec.u[sl], "y": res.y[sl], "y_sim": res.y_sim[sl]}


def _bode(sys: control.StateSpace, dt: float) -> dict:
    w = np.logspace(np.log10(0.01), np.log10(np.pi / dt), BODE_POINTS)
    g = np.squeeze(control.frequency_response(sys, w).complex)
    return {
        "w": w,
        "mag_db": 20 * np.log10(np.maximum(np.abs(g), 1e-300)),
        "phase_deg": np.degrees(np.unwrap(np.angle(g))),
    }


def identify(
    recording: Recording,
    *,
    na: int | None = None,
    nb: int | None = None,
    nk: int | None = None,
    operating_point: str = "offset",
    estimator: str = "ls",
    criterion: str = "bic",
    na_max: int = 10,
    nb_max: int = 10,
    nk_max: int = 3,
    validation: Recording | None = None,
    prewarp: float | None = None,
    prediction_steps: int = PREDICTION_STEPS,
    name: str | None = None,
) -> IdentifiedModel:
    """Identify a continuous model from one recording.

    Parameters
    ----------
    recording : Recording
        Estimation experiment.
    na, nb, nk : int, optional
        Fixed ARX orders; all three or none (then the order is searched).
    operating_point : {"offset", "mean", "linear", "none"}
        See :mod:`identification.operating_point`; ``"offset"`` (joint constant) is the
        default because it does not bias near-integrating plants.
    estimator : {"ls", "iv"}
        Least squares, or instrumental variables (:func:`~identification.arx.fit_arx_iv`),
        which stays consistent when the output carries white sensor noise. The order search
        always ranks structures by least squares; the selected one is refitted by IV.
    criterion : {"bic", "aic", "validation"}
        Order-selection criterion (``"validation"`` needs ``validation``).
    na_max, nb_max, nk_max : int
        Order-search grid bounds.
    validation : Recording, optional
        Separate validation experiment; its fit and residual tests are reported.
    prewarp : float, optional
        Tustin prewarp frequency in rad/s.
    prediction_steps : int
        Horizon of the k-step prediction fit.
    """
    fixed = [v is not None for v in (na, nb, nk)]
    if any(fixed) and not all(fixed):
        raise ConfigError("give all three of na, nb, nk to fix the ARX structure, or none of them")
    if estimator not in ESTIMATORS:
        raise ConfigError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    notes: list[str] = []
    op = estimate_operating_point(recording.time, recording.u, recording.y, method=operating_point)
    u, y = op.remove(recording.time, recording.u, recording.y)
    val_data = None
    if validation is not None:
        if abs(validation.dt - recording.dt) > 1e-9 * recording.dt:
            raise ConfigError(
                f"validation recording '{validation.name}' has dt = {validation.dt} s, "
                f"estimation recording '{recording.name}' has {recording.dt} s"
            )
        val_data = op.remove(validation.time, validation.u, validation.y)
    search = None
    if all(fixed):
        model = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=recording.dt,
                        estimate_offset=op.estimates_offset)
    else:
        search = select_order(
            u, y, dt=recording.dt, na_max=na_max, nb_max=nb_max, nk_max=nk_max,
            criterion=criterion, estimate_offset=op.estimates_offset,
            u_val=None if val_data is None else val_data[0],
            y_val=None if val_data is None else val_data[1],
        )
        model = search.best
        if model.na == na_max or model.nb == nb_max or model.nk == nk_max:
            notes.append(
                f"selected order (na={model.na}, nb={model.nb}, nk={model.nk}) lies on the "
                "edge of the search grid; widen the grid"
            )
    if estimator == "iv":
        model = fit_arx_iv(u, y, na=model.na, nb=model.nb, nk=model.nk, dt=recording.dt,
                           estimate_offset=op.estimates_offset)
    est = validate_model(model, u, y, steps=prediction_steps)
    val = None if val_data is None else validate_model(model, *val_data, steps=prediction_steps)
    disc = arx_to_discrete_tf(model.a, model.b, model.nk, model.dt)
    cont = tustin_d2c(disc, prewarp=prewarp)
    canon = controllable_canonical(cont)
    an = analyze(cont)
    if not est.residuals.autocorrelation_ok:
        notes.append("residuals are not white (autocorrelation outside the 99 % band): "
                     "noise is coloured or the order is too low")
    if not est.residuals.cross_correlation_ok:
        notes.append("residuals correlate with the input (outside the 99 % band): "
                     "dynamics are left unmodelled")
    if est.simulation_percent < LOW_FIT_PERCENT:
        notes.append(f"low simulation fit on estimation data ({est.simulation_percent:.1f} %)")
    if val is not None and val.simulation_percent < LOW_FIT_PERCENT:
        notes.append(f"low simulation fit on validation data ({val.simulation_percent:.1f} %)")
    if not an.stable and not an.integrator:
        notes.append("identified model is unstable")
    if not an.minimum_phase:
        rhp = an.zeros[an.zeros.real >= 0]
        c = 2.0 / recording.dt if prewarp is None else prewarp / np.tan(prewarp * recording.dt / 2)
        near_c = np.abs(rhp - c) < TUSTIN_ZERO_RTOL * c
        where = ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in rhp)
        note = f"identified continuous model is non-minimum phase (zeros at {where} rad/s)"
        if np.all(near_c):
            note += (f": near s = 2/dt = {c:.4g} rad/s, where Tustin maps a discrete zero at "
                     "infinity (a sample delay, b1 ~ 0): an artifact of the d2c method that the "
                     "continuous model nevertheless has")
        else:
            note += ": feedback linearization's zero dynamics are unstable"
        notes.append(note)
    label = name or recording.name
    for n in notes:
        warnings.warn(f"model '{label}': {n}", DesignerWarning, stacklevel=2)
    return IdentifiedModel(
        name=label,
        recording=recording,
        operating_point=op,
        arx=model,
        order_search=search,
        estimation=est,
        validation=val,
        validation_recording=validation,
        discrete=disc,
        continuous=cont,
        canonical=canon,
        analysis=an,
        prewarp=prewarp,
        warnings=tuple(notes),
    )
