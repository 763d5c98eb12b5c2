"""A frequency-wise bound on the relative error of the control model, from what the data support.

For one payload the control model ``G_c`` (the reduced model the design works on; the identified
model itself when there is no reduction) is compared with three things the identification
stage knows, on the grid of the model's Bode diagram (rad/s, log-spaced up to the recording's
Nyquist frequency ``π/dt``), all at ``z = e^{jω dt}`` of the recording:

* **reduction** ``|G_full − G_c| / |G_c|`` — the full identified model against the control model;
* **covariance** ``(e^{z σ} − 1) |G_full| / |G_c|`` with ``σ = sqrt(var ln|G| + var ∠G)`` of the
  identified model (first-order propagation of the parameter covariance,
  :func:`identification.spectral.arx_frequency_response`; ``z`` the two-sided normal quantile at
  :data:`~identification.spectral.CONFIDENCE`; the complex error ``δ ln G`` lies within
  ``z σ`` with at least that probability for any ratio of the two variances, and
  ``|e^{δ} − 1| <= e^{|δ|} − 1``). The parametric route bounds the error of ``G_c`` against the
  true plant by the triangle inequality: ``reduction + covariance``;
* **non-parametric** ``(|Ĝ − G_c| + r) / |G_c|`` with the Welch/H1 estimate ``Ĝ`` of the
  recording and the radius ``r`` of its confidence disk (Bendat & Piersol;
  :func:`identification.spectral.welch_frf`), used only at the bins whose coherence is at least
  :data:`COHERENCE_MIN`. It catches what the covariance cannot: a bias of the model structure
  (an equation-error fit of output-error data, a missed resonance). Each grid point takes the
  largest value of the bins within :data:`ETFE_WINDOW` of it; below the lowest bin the Welch
  estimate resolves (one cycle per segment), the lowest bins stand for the low frequencies.

The raw bound is ``max(reduction + covariance, non-parametric)``. Above the excited band the data
say nothing about the plant, so the bound is raised to at least :data:`UNINFORMED_FLOOR`
(100 %). The weight written is an upper envelope of the raw bound: the running maximum over
:data:`ENVELOPE_OCTAVES` on either side of each point (so that a resonance estimated slightly
off frequency stays covered), non-decreasing above the excited band, capped at
:data:`MAX_BOUND`. Used as ``|W(jω)|`` (log-linear interpolation between the grid points,
held constant outside it) in the multiplicative model ``G = G_c (1 + Δ W)``, ``|Δ| <= 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import DimensionError, IdentificationError

__all__ = ["UncertaintyBound", "uncertainty_bound", "uncertainty_bounds", "weight_at",
           "COHERENCE_MIN", "UNINFORMED_FLOOR", "ENVELOPE_OCTAVES", "ETFE_WINDOW", "MAX_BOUND"]

#: Welch bins with a magnitude-squared coherence below this are not used (the estimate is mostly
#: noise there; its confidence radius is then above ~30 % of |Ĝ| at 16 averages).
COHERENCE_MIN = 0.5
#: Smallest relative bound above the excited band (the data say nothing there): 100 %.
UNINFORMED_FLOOR = 1.0
#: Half-width, in octaves, of the running maximum that makes the envelope.
ENVELOPE_OCTAVES = 1.0 / 3.0
#: Half-width, in octaves, of the window of Welch bins that a grid point takes the maximum of.
ETFE_WINDOW = 1.0 / 6.0
#: Largest relative bound written (where |G_c| is nearly zero the relative error is unbounded).
MAX_BOUND = 1e6


@dataclass(frozen=True)
class UncertaintyBound:
    """Frequency-wise bound of the control model's relative error (module docstring).

    Attributes
    ----------
    frequency_rad_s : ndarray, shape (F,)
        Increasing, rad/s, the last one the recording's Nyquist frequency.
    relative_bound : ndarray, shape (F,)
        ``|W(jω)|``: the envelope, dimensionless (1 = 100 %).
    components : dict of str to ndarray, shape (F,)
        ``reduction``, ``covariance``, ``nonparametric`` (NaN where no coherent bin lies near),
        ``raw`` (before the envelope).
    rule : str
        How the bound was built, with the band and the constants.
    band : (float, float)
        Excited band, rad/s.
    name : str
    dt : float
        Sample time of the recording the bound refers to, s.
    """

    frequency_rad_s: np.ndarray
    relative_bound: np.ndarray
    components: dict = field(repr=False)
    rule: str
    band: tuple = (math.nan, math.nan)
    name: str = ""
    dt: float = math.nan

    def at(self, w) -> np.ndarray:
        """``|W|`` at the frequencies ``w`` (rad/s): log-linear interpolation, constant outside."""
        return weight_at(self.frequency_rad_s, self.relative_bound, w)

    def median_in_band(self) -> float:
        """Median of :attr:`relative_bound` over the grid points inside :attr:`band`."""
        w = self.frequency_rad_s
        sel = (w >= self.band[0]) & (w <= self.band[1])
        return float(np.median(self.relative_bound[sel])) if sel.any() else math.nan

    def to_dict(self) -> dict:
        """The ``models[i].uncertainty`` entry (numpy values; NaN components become null)."""
        comps = {k: [None if not np.isfinite(x) else float(x) for x in v] for k, v in self.components.items()}
        return {"frequency_rad_s": self.frequency_rad_s, "relative_bound": self.relative_bound,
                "components": comps, "rule": self.rule, "band_rad_s": list(self.band),
                "median_in_band": self.median_in_band()}


def weight_at(frequency_rad_s, relative_bound, w) -> np.ndarray:
    """Log-linear interpolation of a bound tabulated at ``frequency_rad_s``, held constant
    below the first and above the last point (``w = 0`` takes the first value).

    Between two table points the interpolant is monotone, so its largest value on an interval
    lies at the interval's ends or at table points inside it.
    """
    f = np.asarray(frequency_rad_s, dtype=float)
    b = np.asarray(relative_bound, dtype=float)
    w = np.asarray(w, dtype=float)
    lw = np.log(np.clip(w, f[0], f[-1]))
    return np.interp(lw, np.log(f), b)


def _tf_response(sys_, w, dt) -> np.ndarray:
    """``G(e^{jω dt})`` of a discrete SISO transfer function (positive powers of z)."""
    import control

    tf = control.tf(sys_)
    num = np.atleast_1d(np.squeeze(tf.num[0][0]))
    den = np.atleast_1d(np.squeeze(tf.den[0][0]))
    z = np.exp(1j * np.asarray(w) * dt)
    return np.polyval(num, z) / np.polyval(den, z)


def _running_max(w, x, octaves: float) -> np.ndarray:
    lw = np.log2(w)
    out = np.empty_like(x)
    for i in range(w.size):
        sel = np.abs(lw - lw[i]) <= octaves + 1e-12
        vals = x[sel]
        vals = vals[np.isfinite(vals)]
        out[i] = vals.max() if vals.size else np.nan
    return out


def uncertainty_bound(model, control_model=None, *, band=None) -> UncertaintyBound:
    """The relative-error bound of ``control_model`` against what ``model``'s data support.

    Parameters
    ----------
    model : IdentifiedModel
        The full identified model, with its recording (and its ``spectral`` estimate and
        ``response`` covariance band when the identification made them).
    control_model : IdentifiedModel, optional
        The control model (``identification.reduction.reduce_identified``); default ``model``
        itself (then the reduction term is zero).
    band : (float, float), optional
        Excited band, rad/s (default :func:`~identification.reduction.excited_band` of the
        recording's input).

    Returns
    -------
    UncertaintyBound
    """
    from .identify import _bode_grid
    from .reduction import excited_band
    from .spectral import CONFIDENCE, arx_frequency_response

    cm = model if control_model is None else control_model
    rec = model.recording
    dt = float(rec.dt)
    if control_model is not None and abs(float(control_model.recording.dt) - dt) > 1e-9 * dt:
        raise DimensionError(f"uncertainty bound of '{model.name}': the control model has dt = "
                             f"{control_model.recording.dt} s, the identified model {dt} s")
    resp = model.response
    if resp is None:
        resp = arx_frequency_response(model.arx, _bode_grid(rec))
    w = np.asarray(resp.w, dtype=float)
    if w.size < 2 or not np.all(np.diff(w) > 0):
        raise IdentificationError(f"uncertainty bound of '{model.name}': the model's frequency grid must be "
                                  f"increasing with at least 2 points, got {w.size}")
    lo, hi = excited_band(rec.u, dt) if band is None else (float(band[0]), float(band[1]))
    G_full = _tf_response(model.discrete, w, dt)
    G_c = _tf_response(cm.discrete, w, dt)
    absc = np.maximum(np.abs(G_c), 1e-300)
    red = np.abs(G_full - G_c) / absc
    # covariance: the band half-widths are z·σ (log magnitude, in dB; phase, in degrees)
    s_mag = (np.asarray(resp.mag_db_hi) - np.asarray(resp.mag_db)) * math.log(10.0) / 20.0
    s_ph = np.radians(np.asarray(resp.phase_deg_hi) - np.asarray(resp.phase_deg))
    zs = np.hypot(s_mag, s_ph)  # = z σ, already at the band's confidence
    with np.errstate(over="ignore"):
        cov = np.expm1(np.minimum(zs, 50.0)) * np.abs(G_full) / absc
    # non-parametric: Welch / H1 with its confidence disk, coherent bins in the band only
    nonpar = np.full(w.shape, np.nan)
    sp = model.spectral
    n_bins = 0
    if sp is not None:
        wb = np.asarray(sp.w, dtype=float)
        H = np.asarray(sp.H)
        r = np.maximum(10 ** (np.asarray(sp.mag_db_hi) / 20.0) - np.abs(H), 0.0)
        ok = (np.asarray(sp.coherence) >= COHERENCE_MIN) & np.isfinite(r)
        if ok.any():
            Gb = _tf_response(cm.discrete, wb[ok], dt)
            term = (np.abs(H[ok] - Gb) + r[ok]) / np.maximum(np.abs(Gb), 1e-300)
            lwb = np.log2(wb[ok])
            for i, lw in enumerate(np.log2(w)):
                # below the lowest bin the Welch estimate resolves, its lowest bins speak for it
                sel = np.abs(lwb - max(lw, lwb[0])) <= ETFE_WINDOW
                if sel.any():
                    nonpar[i] = term[sel].max()
            n_bins = int(ok.sum())
    raw = np.fmax(red + cov, nonpar)
    raw = np.where(np.isfinite(raw), raw, MAX_BOUND)
    env = np.maximum(_running_max(w, raw, ENVELOPE_OCTAVES), raw)  # before the floor: the floor
    above = w > hi                                                 # does not leak into the band
    raw = np.where(above, np.maximum(raw, UNINFORMED_FLOOR), raw)
    env = np.maximum(env, raw)
    if above.any():  # non-decreasing where the data are silent
        i0 = int(np.argmax(above))
        env[i0:] = np.maximum.accumulate(env[i0:])
    env = np.minimum(env, MAX_BOUND)
    rule = (f"max(reduction |G_full - G_c|/|G_c| + covariance ({100 * CONFIDENCE:.0f} %, first-order), "
            f"Welch H1 |G_hat - G_c|/|G_c| + confidence radius at {n_bins} bins with coherence >= "
            f"{COHERENCE_MIN:g}, the lowest bins held below them); at least {UNINFORMED_FLOOR:g} above the "
            f"excited band {lo:.4g}-{hi:.4g} rad/s (the data do not inform it); envelope: running max over "
            f"+-{ENVELOPE_OCTAVES:.3g} octave, non-decreasing above the band; at z = exp(j w dt), "
            f"dt = {dt:g} s"
            + ("" if control_model is not None else "; G_c = the identified model (no reduction)"))
    comps = {"reduction": red, "covariance": cov, "nonparametric": nonpar, "raw": raw}
    return UncertaintyBound(w, env, comps, rule, (float(lo), float(hi)), model.name, dt)


def uncertainty_bounds(models, control_models=None) -> list[UncertaintyBound]:
    """:func:`uncertainty_bound` of every payload (``control_models`` in the same order)."""
    if control_models is None:
        return [uncertainty_bound(m) for m in models]
    if len(control_models) != len(models):
        raise DimensionError(f"uncertainty bounds: {len(control_models)} control model(s) for "
                             f"{len(models)} identified model(s)")
    return [uncertainty_bound(m, c) for m, c in zip(models, control_models, strict=True)]
