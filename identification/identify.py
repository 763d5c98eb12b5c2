"""One recording in, one validated model out: the identification stage.

``identify`` chains operating-point handling → ARX fit (fixed or searched order) →
validation (estimation data and an optional separate validation recording) → the two d2c
conversions → analysis and data-based checks, and returns an :class:`IdentifiedModel` whose
:meth:`~IdentifiedModel.to_dict` is one entry of ``models.json`` (key paths in DESIGN.md and
SPEC.md decision E).

Two continuous models (SPEC.md decision A):

* ``continuous`` — Tustin of the whole ARX model (delay included as poles at s = −2/dt), the
  thesis's path, used by the continuous-domain design;
* ``delay_free`` — the ZOH inverse of the delay-free part (:func:`~identification.continuous.
  zoh_d2c`) in controllable canonical form, with the dead time ``dead_time_s = (nk − 1)·dt``
  kept separately: :meth:`IdentifiedModel.sampled` samples it exactly at the controller's dt.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import numpy as np

from .arx import ArxModel, fit_arx
from .continuous import (
    ModelAnalysis,
    ZohConversion,
    analyze,
    arx_to_discrete_tf,
    controllable_canonical,
    delay_free_part,
    tustin_d2c,
    zoh_d2c,
)
from .errors import ConfigError, DesignerError, DesignerWarning
from .operating_point import Equilibrium, OperatingPoint, estimate_operating_point, model_operating_point
from .order import JointOrderSearch, OrderSearch, check_grid, check_orders, select_order
from .recording import Recording
from .sampled import SampledModel
from .spectral import ModelResponse, SpectralEstimate, arx_frequency_response, welch_frf
from .validation import PREDICTION_STEPS, ValidationResult, fit_percent, residual_tests, validate_model

__all__ = ["IdentifiedModel", "identify", "MAX_TRACE_POINTS", "LOW_FIT_PERCENT", "BODE_POINTS"]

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
        What was removed from the data before the fit.
    arx : ArxModel
    order_search : OrderSearch or None
        This recording's own order search (None when the orders were fixed by the user).
    estimation : ValidationResult
        Fit and residual tests on the estimation data.
    validation : ValidationResult or None
        The same on the separate validation recording (with the stored operating point).
    validation_recording : Recording or None
    discrete : control.TransferFunction
        ``z``-domain model (without the offset term), delay included.
    continuous : control.StateSpace
        Tustin equivalent of ``discrete`` (the thesis path).
    canonical : control.StateSpace
        Controllable canonical realization of ``continuous`` (the continuous polytope basis).
    analysis : ModelAnalysis
        Poles, zeros, damping, … of ``continuous``.
    prewarp : float or None
    warnings : tuple of str
    delay_samples : int
        Whole samples of dead time split off the ARX model, ``max(nk − 1, 0)``.
    dead_time_s : float
        ``delay_samples · dt``, s.
    feedthrough : bool
        ``nk = 0``: the recording's sample was taken after the actuation.
    delay_free : control.StateSpace
        Continuous model of the delay-free part (ZOH inverse, or Tustin when it does not
        exist), controllable canonical form.
    delay_free_conversion : ZohConversion
        How ``delay_free`` was obtained.
    delay_free_analysis : ModelAnalysis
    equilibrium : Equilibrium
        Operating point (u0, y0) in absolute units.
    ranges : dict
        Recorded ``u_min, u_max, y_min, y_max`` (absolute units).
    spectral : SpectralEstimate or None
        Non-parametric frequency response of the estimation recording.
    response : ModelResponse
        ARX frequency response with its covariance band.
    joint : JointOrderSearch or None
        The common order selection this model took part in.
    estimator : dict or None
        ``models[i].estimator``: the method, why it was chosen, the candidates' held-out
        scores (:meth:`identification.estimators.EstimatorChoice.entry`).
    closed_loop : dict or None
        ``models[i].closed_loop``: ``{detected, evidence, method}``
        (:meth:`identification.estimators.EstimatorChoice.closed_loop_entry`).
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
    delay_samples: int = 0
    dead_time_s: float = 0.0
    feedthrough: bool = False
    delay_free: control.StateSpace | None = None
    delay_free_conversion: ZohConversion | None = None
    delay_free_analysis: ModelAnalysis | None = None
    delay_free_discrete: control.StateSpace | None = None
    equilibrium: Equilibrium | None = None
    ranges: dict | None = None
    spectral: SpectralEstimate | None = None
    response: ModelResponse | None = None
    joint: JointOrderSearch | None = None
    estimator: dict | None = None
    closed_loop: dict | None = None

    @property
    def noise_std(self) -> float:
        """Residual (one-step prediction error) standard deviation, output units."""
        return float(np.sqrt(self.arx.noise_variance))

    def sampled(self, dt_ctrl: float) -> SampledModel:
        """The plant as a controller running at ``dt_ctrl`` sees it (SPEC.md decision A).

        Exact ZOH of :attr:`delay_free` (controllable canonical basis of the continuous
        delay-free model) with the dead time :attr:`dead_time_s`, at the controller sample
        time. At ``dt_ctrl = recording dt`` it reproduces the ARX model's impulse response
        (exactly for ``nk >= 1``; with ``nk = 0`` the feedthrough reaches the sample one step
        later, as the runtime samples before it actuates).

        Parameters
        ----------
        dt_ctrl : float
            Controller sample time, s.
        """
        dd = self.delay_free_discrete
        if dd is not None and abs(dt_ctrl - self.recording.dt) <= 1e-9 * self.recording.dt:
            # at the recording's own rate the identified discrete model is the plant: no d2c at all
            return SampledModel.from_discrete(dd.A, dd.B, dd.C, dd.D, dt_ctrl,
                                              delay_samples=self.delay_samples, label=self.name)
        c = self.delay_free
        return SampledModel.from_continuous(c.A, c.B, c.C, c.D, dt_ctrl, dead_time_s=self.dead_time_s,
                                            label=self.name)

    def to_dict(self) -> dict:
        """The ``models.json`` entry (numpy values; use ``artifacts.to_jsonable``)."""
        an = self.analysis
        rec = self.recording
        osel = None if self.order_search is None else self.order_search.to_dict()
        if osel is not None and self.joint is not None:
            na, nb, nk = self.joint.selected
            osel["own_selected"] = osel["selected"]
            osel["selected"] = {"na": na, "nb": nb, "nk": nk}
            osel["common"] = True
        return {
            "name": self.name,
            "dt": rec.dt,
            "source": rec.source_dict(),
            "operating_point": {**self.operating_point.to_dict(),
                                **({} if self.equilibrium is None else self.equilibrium.to_dict())},
            "arx": self.arx.to_dict(),
            "estimator": self.estimator,
            "closed_loop": self.closed_loop,
            "order_selection": osel,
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
            "delay_samples": self.delay_samples,
            "dead_time_s": self.dead_time_s,
            "feedthrough": self.feedthrough,
            "delay_free": None if self.delay_free is None else _delay_free_dict(self),
            "ranges": self.ranges,
            "noise_std": self.noise_std,
            "spectral": None if self.spectral is None else self.spectral.to_dict(),
            "bode": _bode(self),
            "warnings": list(self.warnings),
        }


def _delay_free_dict(m: IdentifiedModel) -> dict:
    c, conv, an = m.delay_free, m.delay_free_conversion, m.delay_free_analysis
    return {
        "method": conv.method,
        "basis": "controllable canonical form of the continuous delay-free model",
        "note": conv.note,
        "round_trip_error": conv.round_trip_error,
        "dead_time_s": m.dead_time_s,
        "A": c.A, "B": c.B, "C": c.C, "D": c.D,
        "poles": an.poles, "zeros": an.zeros, "damping": an.damping,
        "natural_frequencies": an.natural_frequencies, "dc_gain": an.dc_gain,
        "stable": an.stable, "integrator": an.integrator,
    }


def _trace(rec: Recording, res: ValidationResult) -> dict:
    step = max(1, -(-rec.n_samples // MAX_TRACE_POINTS))
    sl = slice(None, None, step)
    t = rec.t0 + rec.dt * np.arange(0, rec.n_samples, step)
    return {"t": t, "u": rec.u[sl], "y": res.y[sl], "y_sim": res.y_sim[sl]}


def _bode(m: IdentifiedModel) -> dict:
    r = m.response
    g = np.squeeze(control.frequency_response(m.continuous, r.w).complex)
    return {**r.to_dict(),
            "continuous_mag_db": 20 * np.log10(np.maximum(np.abs(g), 1e-300)),
            "continuous_phase_deg": np.degrees(np.unwrap(np.angle(g)))}


def _t(rec: Recording, method: str):
    """Sample times, only for the method that uses them (a long record's time is N floats)."""
    return rec.time if method == "linear" else None


def _bode_grid(rec: Recording) -> np.ndarray:
    nyq = np.pi / rec.dt
    lo = min(2 * np.pi / (rec.n_samples * rec.dt), 1e-3 * nyq)
    return np.logspace(np.log10(lo), np.log10(nyq), BODE_POINTS)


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
    order_search: OrderSearch | None = None,
    joint: JointOrderSearch | None = None,
    reference=None,
    choice=None,
    choice_index: int = 0,
) -> IdentifiedModel:
    """Identify a model from one recording.

    Parameters
    ----------
    recording : Recording
        Estimation experiment.
    na, nb, nk : int, optional
        Fixed ARX orders; all three or none (then the order is searched).
    operating_point : {"offset", "mean", "linear", "none"}
        See :mod:`identification.operating_point`; ``"offset"`` (joint constant) is the
        default because it does not bias near-integrating plants.
    estimator : str
        ``"auto"`` or a name of :data:`identification.estimators.REGISTRY` (``"ls"``, ``"iv"``,
        ``"oe"``, ``"bj"``, ``"two_stage"``, …). The ARX order search proposes the structure;
        ``"auto"`` compares the candidates on held-out data and B/F estimators get their own
        small structure search (:func:`identification.estimators.choose_estimator`).
    criterion : {"bic", "aic", "validation"}
        Order-selection criterion (``"validation"`` needs ``validation``).
    na_max, nb_max, nk_max : int
        Order-search grid bounds (checked against the data length before any work).
    validation : Recording, optional
        Separate validation experiment; its fit and residual tests are reported.
    prewarp : float, optional
        Tustin prewarp frequency in rad/s.
    prediction_steps : int
        Horizon of the k-step prediction fit.
    name : str, optional
        Label (default: the recording's name).
    order_search, joint : optional
        With fixed orders chosen by a common order selection
        (:func:`identification.order.select_common_order`): this recording's own search and
        the joint result, stored with the model.
    reference : array_like, shape (N,), optional
        Recorded reference (set point or dither) of the estimation recording, for the
        closed-loop estimators.
    choice : identification.estimators.EstimatorChoice, optional
        A choice made for a whole family (:func:`identification.io.identify_recordings`); this
        recording is its entry ``choice_index``. Without it the choice is made here.

    Raises
    ------
    DesignerError
        Every error names the recording (file) and the key or column involved.
    """
    label = recording.label
    try:
        return _identify(recording, na=na, nb=nb, nk=nk, operating_point=operating_point,
                         estimator=estimator, criterion=criterion, na_max=na_max, nb_max=nb_max,
                         nk_max=nk_max, validation=validation, prewarp=prewarp,
                         prediction_steps=prediction_steps, name=name, order_search=order_search,
                         joint=joint, label=label, reference=reference, choice=choice,
                         choice_index=choice_index)
    except DesignerError as exc:
        msg = str(exc)
        if recording.name in msg or (recording.path and recording.path in msg):
            raise
        raise type(exc)(f"{label}: {msg}") from None


def _identify(recording, *, na, nb, nk, operating_point, estimator, criterion, na_max, nb_max,
              nk_max, validation, prewarp, prediction_steps, name, order_search, joint, label,
              reference, choice, choice_index):
    from .estimators import REGISTRY, choose_estimator, estimator_names

    fixed = [v is not None for v in (na, nb, nk)]
    if any(fixed) and not all(fixed):
        raise ConfigError("identification.na/nb/nk: give all three to fix the ARX structure, or none "
                          "of them")
    if estimator not in estimator_names():
        raise ConfigError(f"identification.estimator: expected one of {', '.join(estimator_names())}, "
                          f"got {estimator!r}")
    if reference is not None:
        reference = np.asarray(reference, dtype=float)
        if reference.shape != recording.u.shape:
            raise ConfigError(f"reference column: {reference.size} samples for {recording.n_samples} "
                              "in the recording; expected one per sample")
    names = (recording.columns.get("input", "u"), recording.columns.get("output", "y"))
    notes: list[str] = []
    op = estimate_operating_point(_t(recording, operating_point), recording.u, recording.y,
                                  method=operating_point)
    offset = op.estimates_offset
    if all(fixed):
        check_orders(recording.n_samples, na=na, nb=nb, nk=nk, offset=offset, label=label)
    else:
        check_grid(recording.n_samples, na_max=na_max, nb_max=nb_max, nk_max=nk_max, offset=offset,
                   label=label)
    u, y = op.remove(_t(recording, op.method), recording.u, recording.y)
    val_data = None
    if validation is not None:
        if abs(validation.dt - recording.dt) > 1e-9 * recording.dt:
            raise ConfigError(
                f"validation recording '{validation.name}' has dt = {validation.dt} s, "
                f"estimation recording '{recording.name}' has {recording.dt} s"
            )
        val_data = op.remove(_t(validation, op.method), validation.u, validation.y)
    search = order_search
    if all(fixed):
        model = fit_arx(u, y, na=na, nb=nb, nk=nk, dt=recording.dt, estimate_offset=offset,
                        label=label, names=names)
    else:
        search = select_order(
            u, y, dt=recording.dt, na_max=na_max, nb_max=nb_max, nk_max=nk_max,
            criterion=criterion, estimate_offset=offset,
            u_val=None if val_data is None else val_data[0],
            y_val=None if val_data is None else val_data[1], label=label, names=names,
        )
        model = search.best
    if choice is None:
        choice = choose_estimator(
            [(u, y, recording.dt)], proposal=(model.na, model.nb, model.nk), requested=estimator,
            estimate_offset=offset, validation=None if val_data is None else [val_data],
            references=None if reference is None else [reference], fixed_structure=all(fixed),
            na_max=na_max, nb_max=nb_max, labels=[name or recording.name])
        choice_index = 0
    c_na, c_nb, c_nk = choice.structure
    if choice.method != "ls" or (c_na, c_nb, c_nk) != (model.na, model.nb, model.nk):
        # an integrating plant in closed loop: the integrator fixed in F (EstimatorChoice.integrating)
        kw = {"integrating": True} if getattr(choice, "integrating", False) else {}
        model = REGISTRY[choice.method].fit(u, y, na=c_na, nb=c_nb, nk=c_nk, dt=recording.dt,
                                            estimate_offset=offset, reference=reference, **kw)
    if search is not None:
        s_na, s_nb, s_nk = (model.na, model.nb, model.nk)
        if joint is not None:
            grid_max = (max(c.na for c in joint.candidates), max(c.nb for c in joint.candidates),
                        max(c.nk for c in joint.candidates))
        else:
            grid_max = (na_max, nb_max, nk_max)
        if s_na == grid_max[0] or s_nb == grid_max[1] or s_nk == grid_max[2]:
            notes.append(
                f"selected order (na={s_na}, nb={s_nb}, nk={s_nk}) lies on the edge of the search "
                "grid; widen the grid (identification.na_max / nb_max / nk_max)")
    cl = choice.closed_loop_entry(choice_index)
    if cl["detected"] and not REGISTRY[choice.method].closed_loop:
        notes.append(f"feedback detected in the recording ({cl['evidence']['lags_outside']} lag(s) of the "
                     f"residual-to-later-input correlation outside the 99 % band), but the estimator "
                     f"{choice.method!r} is not consistent in closed loop")
    if not model.determined:
        notes.append(
            f"the ARX estimate (na={model.na}, nb={model.nb}, nk={model.nk}) is not determined by the "
            f"data: a parameter combination is neither significantly non-zero nor bounded by the rest "
            f"of the estimate (determination ratio {model.determination:.2g} >= 1; the input does not "
            "excite these lags against the noise); lower the orders or use a richer input")
    est = _validate(model, u, y, prediction_steps)
    val = None if val_data is None else _validate(model, *val_data, prediction_steps)
    disc = arx_to_discrete_tf(model.a, model.b, model.nk, model.dt)
    cont = tustin_d2c(disc, prewarp=prewarp)
    canon = controllable_canonical(cont)
    an = analyze(cont)
    # delay-free part, its ZOH inverse and the dead time (SPEC.md decision A)
    free_tf, delay = delay_free_part(model.a, model.b, model.nk, model.dt)
    conv = zoh_d2c(free_tf)
    if conv.note:
        notes.append(conv.note)
    free = controllable_canonical(conv.system)
    free_an = analyze(free)
    equilibrium = model_operating_point(op, model, recording.u, recording.y)
    ranges = {"u_min": float(recording.u.min()), "u_max": float(recording.u.max()),
              "y_min": float(recording.y.min()), "y_max": float(recording.y.max())}
    spectral = None
    if recording.n_samples >= 64:
        spectral = welch_frf(recording.u, recording.y, dt=recording.dt, label=label)
    response = arx_frequency_response(model, _bode_grid(recording))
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
    if joint is not None:
        for line in joint.notes():
            if f"'{recording.name}'" in line or f"'{name}'" in line:
                notes.append(line)
    label = name or recording.name
    for n in notes:
        warnings.warn(f"model '{label}': {n}", DesignerWarning, stacklevel=3)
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
        delay_samples=int(delay),
        dead_time_s=float(delay * recording.dt),
        feedthrough=model.nk == 0,
        delay_free=free,
        delay_free_conversion=conv,
        delay_free_analysis=free_an,
        delay_free_discrete=controllable_canonical(free_tf),
        equilibrium=equilibrium,
        ranges=ranges,
        spectral=spectral,
        response=response,
        joint=joint,
        estimator=choice.entry(choice_index),
        closed_loop=cl,
    )


def _validate(model: ArxModel, u, y, steps: int) -> ValidationResult:
    """Fit and residual tests with the model's own noise model: ARX (``ls``, ``iv``) by
    :func:`~identification.validation.validate_model`; a B/F model's residuals are its output
    error (filtered by ``D/C`` with a noise model) and its k-step prediction uses its own
    noise model (:func:`identification.pem.predict`; for OE it is the simulation)."""
    base = validate_model(model, u, y, steps=steps)
    if model.estimator in ("ls", "iv"):
        return base
    from .estimators import held_out_residuals
    from .pem import predict

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    e, s = held_out_residuals(model, u, y)
    s = min(s, max(y.size - 12, 0))
    ypred = base.y_sim if model.noise_model is None else predict(model, u, y, steps=steps)
    start_k = max(model.na, model.nk + model.nb - 1) + steps - 1
    return ValidationResult(
        simulation_percent=base.simulation_percent,
        prediction_percent=fit_percent(y[start_k:], ypred[start_k:]),
        prediction_steps=int(steps),
        residuals=residual_tests(e[s:], u[s:]),
        y=y,
        y_sim=base.y_sim,
    )
