"""Classical robustness figures of a sampled SISO loop, broken at the plant input.

The loop as it runs (one sample period ``dt``)::

    plant        x[k+1] = A x[k] + B u[k],        y[k] = C x[k]          (strictly proper)
    controller   ξ[k+1] = Ac ξ[k] + Bc y[k],      u[k] = Cc ξ[k] + Dc y[k]

i.e. ``u = K(z) y`` with ``K(z) = Cc (zI − Ac)⁻¹ Bc + Dc`` and no sign hidden anywhere: the
feedback sign is whatever sign ``K`` has. Broken at the plant input, a signal injected there
comes back as ``K(z) G(z)`` times itself, so in the classical negative-feedback convention the
loop transfer function is

    ``L(z) = −K(z) G(z)``,   ``S = 1/(1 + L) = 1/(1 − K G)``,   ``T = L/(1 + L) = 1 − S``,

and ``KS = K/(1 − K G)`` is the transfer from measurement noise to the actuator command. With
this ``L`` the margins below are those of the feedback loop actually closed (a controller
``u = −k y`` on a plant with positive gain gives ``L = k G``).

Figures (definitions as in python-control's ``stability_margins`` / ``disk_margins``):

* gain margin: ``1/|L|`` at the phase crossovers (``L`` real negative, ω in [0, π/dt]), the one
  closest to 0 dB; phase margin: ``∠L + 180°`` at the gain crossovers (``|L| = 1``), the one
  smallest in magnitude; both computed on the exact state-space frequency response (dense
  grid, sign changes refined by Brent's method) rather than on a transfer-function polynomial;
* delay margin (:func:`delay_margin`): the sampled loop's, the largest extra input delay
  τ >= 0 (fractional delays included) for which the discrete closed loop stays stable, and the
  largest whole number d of extra samples within it. When the continuous delay-free plant is
  given, an extra delay ``τ = (d + θ) dt`` on the ZOH input is modelled exactly (modified
  z-transform: the input split between ``u[k−d−1]`` and ``u[k−d]`` with weights from matrix
  exponentials, :meth:`identification.sampled.SampledModel.from_continuous`); whole samples
  and ``_N_FRACTION`` fractions of every sample are scanned by closed-loop eigenvalues and the
  first loss of stability (spectral radius >= 1) is bisected. With only the discrete plant the
  whole samples are exact (eigenvalues) and the fraction comes from the phase condition of
  ``L(e^{jω}) e^{−jωτ}`` at the gain crossovers, kept only inside the last stable sample (the
  continuous formula ``PM/ω`` alone misses losses through |L| >= 1 near the Nyquist frequency);
* disk margin: the symmetric (skew 0) disk margin ``α = 1/‖S − ½‖∞`` (Blight, Dailey &
  Gangsaas 1994; Seiler, Packard & Gahinet 2020) with the disk-based gain and phase margins;
* ``peak_S``, ``peak_T``, ``peak_KS``: verified H∞ norms (upper bounds,
  :func:`designer.analysis.norms.hinf_norm_discrete`), ``α`` is computed from the verified
  upper bound of ``‖S − ½‖∞`` and so is a lower bound of the disk margin.

A margin that does not exist (no crossover) is ``inf``; for a loop that is not closed-loop
stable every margin is 0 and every peak ``inf``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from designer.analysis.norms import hinf_norm_discrete
from identification.errors import DimensionError

__all__ = ["LoopMargins", "FrequencyCurves", "DelayMargin", "delay_margin", "loop_margins",
           "loop_matrices", "N_CURVE_POINTS"]

#: Points of the returned frequency curves (log-spaced, plus the crossover frequencies).
N_CURVE_POINTS = 200
#: Dense grid (angles per sample) on which crossovers are bracketed before Brent refinement.
_N_SEARCH = 4000
#: The delay margin is scanned by closed-loop eigenvalues up to this many samples of extra delay
#: (beyond, the scanned range is reported as a lower bound, ``delay_margin_samples_checked``
#: False).
_MAX_DELAY_CHECK = 200
#: Fractions of a sample checked inside every whole-sample interval of extra delay (the exact
#: method): the loop can lose stability between two stable whole samples.
_N_FRACTION = 4
#: The bisection on the extra delay stops when its bracket is below this fraction of dt.
_DELAY_XTOL = 1e-7
#: Relative agreement (of the largest magnitude) required between the Markov parameters of the
#: sampled plant and the ZOH of the continuous plant given for the exact delay margin: both
#: must be the same plant, up to the rounding of an exact d2c / c2d round trip.
_MARKOV_RTOL = 1e-6


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrequencyCurves:
    """Frequency responses of the loop on a log grid up to the Nyquist frequency.

    Attributes
    ----------
    w : ndarray, shape (k,)
        Frequencies, rad/s (from a low frequency to π/dt).
    L_mag_db, L_phase_deg : ndarray, shape (k,)
        ``L = −K G``: magnitude (dB) and unwrapped phase (degrees).
    S_mag_db, S_phase_deg, T_mag_db, T_phase_deg, KS_mag_db, KS_phase_deg : ndarray, shape (k,)
    """

    w: np.ndarray
    L_mag_db: np.ndarray
    L_phase_deg: np.ndarray
    S_mag_db: np.ndarray
    S_phase_deg: np.ndarray
    T_mag_db: np.ndarray
    T_phase_deg: np.ndarray
    KS_mag_db: np.ndarray
    KS_phase_deg: np.ndarray

    def to_dict(self) -> dict:
        return {k: np.asarray(getattr(self, k)).tolist() for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class LoopMargins:
    """Robustness figures of one sampled loop (module doc for the definitions).

    Attributes
    ----------
    plant : str
        Label of the plant.
    dt : float
        Sample time, s.
    closed_loop_stable : bool
    spectral_radius : float
        Of the closed-loop state matrix.
    gain_margin_db : float
        ``20 log10(GM)``; negative for a downward margin; ``inf`` without phase crossover.
    phase_margin_deg : float
        Degrees; ``inf`` without gain crossover.
    phase_crossover_w, gain_crossover_w : float
        Frequencies (rad/s) of the reported gain and phase margins (``nan`` when none).
    delay_margin_s : float
        The sampled loop's delay margin (s): the largest extra input delay, fractional delays
        included, for which the discrete closed loop stays stable (:func:`delay_margin`);
        ``inf`` when ``|L| < 1`` at every frequency.
    delay_margin_samples : float
        Largest whole number d of extra samples of input delay with ``d dt <= delay_margin_s``
        (stable at d by the closed-loop eigenvalues); ``inf`` with ``delay_margin_s``.
    disk_margin : float
        Symmetric disk margin α (lower bound).
    disk_gain_margin_db, disk_phase_margin_deg : float
        Gain and phase variations (simultaneous-free) covered by the disk.
    peak_S, peak_T, peak_KS : float
        H∞ norms (upper bounds) of S, T and KS; ``KS`` in actuator units per sensor unit.
    delay_margin_samples_checked : bool
        False when no loss of stability was found within 200 samples of extra delay (the delay
        margin is then that scanned range, a lower bound).
    delay_margin_method : str
        How the delay margin was obtained (:attr:`DelayMargin.method`).
    gain_crossovers_w, phase_crossovers_w : tuple of float
        All crossover frequencies found, rad/s.
    z_poles : ndarray, shape (N + nc,), complex
        Closed-loop poles (z-plane).
    frequency : FrequencyCurves
    """

    plant: str
    dt: float
    closed_loop_stable: bool
    spectral_radius: float
    gain_margin_db: float
    phase_margin_deg: float
    phase_crossover_w: float
    gain_crossover_w: float
    delay_margin_s: float
    delay_margin_samples: float
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    peak_S: float
    peak_T: float
    peak_KS: float
    delay_margin_samples_checked: bool = True
    delay_margin_method: str = ""
    gain_crossovers_w: tuple = ()
    phase_crossovers_w: tuple = ()
    z_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    frequency: FrequencyCurves | None = None

    _ROBUSTNESS_KEYS = ("plant", "gain_margin_db", "phase_margin_deg", "disk_margin",
                        "delay_margin_s", "peak_S", "peak_T", "peak_KS")

    def robustness_row(self) -> dict:
        """``validation.json`` ``robustness.<controller>[i]`` (plus the supporting figures)."""
        row = {k: getattr(self, k) for k in self._ROBUSTNESS_KEYS}
        row.update(closed_loop_stable=bool(self.closed_loop_stable),
                   spectral_radius=float(self.spectral_radius),
                   delay_margin_samples=self.delay_margin_samples,
                   delay_margin_samples_checked=bool(self.delay_margin_samples_checked),
                   delay_margin_method=self.delay_margin_method,
                   disk_gain_margin_db=self.disk_gain_margin_db,
                   disk_phase_margin_deg=self.disk_phase_margin_deg,
                   gain_crossover_w=self.gain_crossover_w,
                   phase_crossover_w=self.phase_crossover_w)
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in row.items()}

    def frequency_row(self) -> dict:
        """``validation.json`` ``frequency.<controller>[i]``."""
        out = {"plant": self.plant}
        if self.frequency is not None:
            out.update(self.frequency.to_dict())
        return out

    def z_poles_row(self) -> dict:
        """``validation.json`` ``z_poles.<controller>[i]`` (poles as ``[re, im]`` pairs)."""
        return {"plant": self.plant, "poles": [[float(p.real), float(p.imag)] for p in self.z_poles]}

    def to_dict(self) -> dict:
        out = self.robustness_row()
        out.update(dt=float(self.dt),
                   gain_crossovers_w=[float(w) for w in self.gain_crossovers_w],
                   phase_crossovers_w=[float(w) for w in self.phase_crossovers_w],
                   z_poles=self.z_poles_row()["poles"],
                   frequency=self.frequency.to_dict() if self.frequency is not None else None)
        return out


# --------------------------------------------------------------------------------------------
# input handling and loop algebra
# --------------------------------------------------------------------------------------------
def _plant(plant):
    """``(A, B, C)`` of a strictly proper SISO plant (tuple, or an object with ``augmented()``
    such as :class:`identification.sampled.SampledModel`)."""
    if hasattr(plant, "augmented"):
        plant = plant.augmented()
    if len(plant) == 4:
        A, B, C, D = plant
        if np.any(np.asarray(D, dtype=float) != 0):
            raise DimensionError(f"loop_margins: the sampled plant must be strictly proper (D = 0), "
                                 f"got D = {np.asarray(D).tolist()}")
    elif len(plant) == 3:
        A, B, C = plant
    else:
        raise DimensionError(f"loop_margins: plant must be (A, B, C) or (A, B, C, 0), got {len(plant)} "
                             "matrices")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    if A.shape != (n, n) or B.size != n or C.size != n:
        raise DimensionError(f"loop_margins: plant shapes do not fit a SISO model: A {A.shape}, "
                             f"B {B.shape}, C {C.shape} (expected (N, N), (N, 1), (1, N))")
    return A, B.reshape(n, 1), C.reshape(1, n)


def _controller(controller, dt: float | None):
    """``(Ac, Bc, Cc, Dc)`` from a tuple or a discrete ``control.StateSpace`` at ``dt``
    (``dt=None``: any discrete sample time)."""
    if hasattr(controller, "A") and hasattr(controller, "dt"):
        cdt = controller.dt
        if cdt is None or cdt is True or cdt == 0 or (
                dt is not None and not np.isclose(float(cdt), dt, rtol=1e-9)):
            raise DimensionError(f"loop_margins: the controller must be discrete at dt = {dt} s, "
                                 f"got dt = {cdt!r}")
        controller = (controller.A, controller.B, controller.C, controller.D)
    if len(controller) != 4:
        raise DimensionError("loop_margins: controller must be (Ac, Bc, Cc, Dc) or a "
                             "control.StateSpace")
    Ac, Bc, Cc, Dc = controller
    Dc = np.asarray(Dc, dtype=float).reshape(-1)
    if Dc.size != 1:
        raise DimensionError(f"loop_margins: the controller must be SISO, got Dc of size {Dc.size}")
    Ac = np.asarray(Ac, dtype=float)
    nc = int(np.sqrt(Ac.size))
    Ac = Ac.reshape(nc, nc)
    Bc = np.asarray(Bc, dtype=float)
    Cc = np.asarray(Cc, dtype=float)
    if Bc.size != nc or Cc.size != nc:
        raise DimensionError(f"loop_margins: controller shapes do not fit: Ac {Ac.shape}, "
                             f"Bc {Bc.shape}, Cc {Cc.shape}")
    return Ac, Bc.reshape(nc, 1), Cc.reshape(1, nc), Dc.reshape(1, 1)


def loop_matrices(plant, controller) -> dict:
    """State-space matrices of the loop functions (module doc for the convention).

    Parameters
    ----------
    plant : (A, B, C)
        Strictly proper sampled plant, shapes (N, N), (N, 1), (1, N).
    controller : (Ac, Bc, Cc, Dc)
        Shapes (nc, nc), (nc, 1), (1, nc), (1, 1); ``u = Cc ξ + Dc y``.

    Returns
    -------
    dict
        ``"Acl"`` (N+nc, N+nc) closed-loop state matrix (state ``[x; ξ]``) and, as ``(A, B, C,
        D)`` tuples over that state (``L`` over the open-loop state): ``"L"``, ``"S"``,
        ``"T"``, ``"KS"``, ``"S_half"`` (``S − ½``).
    """
    A, B, C = _plant(plant)
    Ac, Bc, Cc, Dc = _controller(controller, None)
    n, nc = A.shape[0], Ac.shape[0]
    Acl = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
    Bd = np.vstack([B, np.zeros((nc, 1))])        # disturbance at the plant input
    Cu = np.hstack([Dc @ C, Cc])                  # controller output u
    Bn = np.vstack([B @ Dc, Bc])                  # measurement noise
    AL = np.block([[A, np.zeros((n, nc))], [Bc @ C, Ac]])
    one = np.ones((1, 1))
    return {
        "Acl": Acl,
        "L": (AL, Bd, -Cu, np.zeros((1, 1))),
        "S": (Acl, Bd, Cu, one),                  # u + d from d
        "T": (Acl, Bd, -Cu, np.zeros((1, 1))),    # −u from d:  T = 1 − S
        "KS": (Acl, Bn, Cu, Dc),                  # u from n
        "S_half": (Acl, Bd, Cu, 0.5 * one),
    }


def _with_input_delay(plant, d: int):
    """The plant with ``d`` extra samples of input delay (state ``[x; u[k−1]; …; u[k−d]]``)."""
    A, B, C = plant
    if d == 0:
        return A, B, C
    n = A.shape[0]
    N = n + d
    Ad = np.zeros((N, N))
    Ad[:n, :n] = A
    Ad[:n, N - 1] = B[:, 0]
    for j in range(1, d):
        Ad[n + j, n + j - 1] = 1.0
    Bd = np.zeros((N, 1))
    Bd[n, 0] = 1.0
    return Ad, Bd, np.hstack([C, np.zeros((1, d))])


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


# --------------------------------------------------------------------------------------------
# frequency response and crossovers
# --------------------------------------------------------------------------------------------
def _response(sys, theta: np.ndarray) -> np.ndarray:
    """``C (e^{jθ} I − A)⁻¹ B + D`` (SISO) at angles θ (rad/sample), shape (k,) complex."""
    A, B, C, D = sys
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    if A.shape[0] == 0:
        return np.full(theta.size, complex(D[0, 0]))
    z = np.exp(1j * theta)
    M = z[:, None, None] * np.eye(A.shape[0]) - A
    X = np.linalg.solve(M, np.broadcast_to(B, (theta.size,) + B.shape))
    return (C @ X)[:, 0, 0] + D[0, 0]


def _search_grid(A_open: np.ndarray) -> np.ndarray:
    """Angles (rad/sample) in (0, π): log + linear grid plus fine grids around every open-loop
    pole close to the unit circle (resonances narrower than the grid)."""
    th = [np.linspace(0.0, np.pi, _N_SEARCH // 2)[1:-1],
          np.logspace(-7.0, np.log10(np.pi), _N_SEARCH // 2)[:-1]]
    if A_open.size:
        for p in np.linalg.eigvals(A_open):
            dist = abs(1.0 - abs(p))
            if p.imag > 0 and dist < 0.1:
                th.append(np.angle(p) + max(dist, 1e-12) * np.linspace(-30.0, 30.0, 121))
    th = np.concatenate(th)
    return np.unique(th[(th > 0) & (th < np.pi)])


def _roots(fun, grid: np.ndarray, vals: np.ndarray) -> list[float]:
    """Roots of ``fun`` bracketed by sign changes of ``vals`` on ``grid`` (Brent's method)."""
    out = []
    s = np.sign(vals)
    for i in np.flatnonzero(s[:-1] * s[1:] < 0):
        out.append(brentq(fun, grid[i], grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps,
                          maxiter=200))
    out.extend(float(g) for g, v in zip(grid, vals, strict=True) if v == 0.0)
    return sorted(out)


def _crossovers(L, grid):
    """Gain crossovers (|L| = 1) and phase crossovers (L real < 0) as angles in [0, π]."""
    Lg = _response(L, grid)

    def mag_fun(t):
        return float(np.abs(_response(L, t))[0]) - 1.0

    def im_fun(t):
        return float(_response(L, t).imag[0])

    gain = _roots(mag_fun, grid, np.abs(Lg) - 1.0)
    phase = [t for t in _roots(im_fun, grid, Lg.imag) if _response(L, t).real[0] < 0.0]
    # the ends of the axis: L(1) and L(−1) are real for a real system
    for t in (0.0, np.pi):
        try:
            v = _response(L, t)[0]
        except np.linalg.LinAlgError:  # a pole of L at z = ±1 (an integrator): L is infinite
            continue
        if np.isfinite(v) and v.real < 0.0:
            phase.append(t)
        if np.isfinite(v) and abs(abs(v) - 1.0) <= 1e-12:
            gain.append(t)
    return sorted(set(gain)), sorted(set(phase))


# --------------------------------------------------------------------------------------------
# the figures
# --------------------------------------------------------------------------------------------
def _disk_figures(alpha: float) -> tuple[float, float]:
    """Disk-based gain margin (dB) and phase margin (deg) of a skew-0 disk of size α."""
    if alpha <= 0.0:
        return 0.0, 0.0
    if alpha >= 2.0:
        return float("inf"), 90.0
    gmin, gmax = (1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2)
    return float(20 * np.log10(gmax)), float(np.degrees(np.arccos((1 + gmin * gmax) / (gmin + gmax))))


@dataclass(frozen=True)
class DelayMargin:
    """The sampled loop's delay margin (:func:`delay_margin`).

    Attributes
    ----------
    seconds : float
        Largest extra input delay τ (s) found stable: every delay in ``[0, τ]`` keeps the
        discrete closed loop stable on the checked points, and one above τ (within
        ``_DELAY_XTOL dt``) does not; ``inf`` when the loop has no gain crossover.
    samples : float
        Largest whole number d of extra samples with ``d dt <= seconds`` (stable at d).
    checked : bool
        False when no loss was found within ``_MAX_DELAY_CHECK`` samples (``seconds`` is then
        that range, a lower bound).
    method : str
        ``"exact"`` (ZOH of the continuous plant with the extra delay, eigenvalues and
        bisection) or ``"whole samples exact, fraction from the phase condition"``.
    """

    seconds: float
    samples: float
    checked: bool
    method: str


_EXACT = "exact"
_PHASE = "whole samples exact, fraction from the phase condition"


def _markov(A, B, C, count: int) -> np.ndarray:
    out, x = [], B
    for _ in range(count):
        out.append(float((C @ x)[0, 0]))
        x = A @ x
    return np.array(out)


def _zoh(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A t}, ∫_0^t e^{A s} ds B)`` from one exponential of the augmented matrix."""
    from scipy.linalg import expm

    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A * t
    big[:n, n:] = B * t
    E = expm(big)
    return E[:n, :n], E[:n, n:]


def _continuous_family(P, continuous, dead_time_s: float, dt: float):
    """``τ -> (A, B, C)``: the exact sampled plant with ``dead_time_s + τ`` of input dead time,
    after checking that at τ = 0 it is the plant ``P`` (Markov parameters)."""
    from identification.sampled import FRACTION_TOL, SampledModel

    if len(continuous) != 4:
        raise DimensionError(f"delay_margin: continuous must be (A, B, C, D) of the delay-free plant, got "
                             f"{len(continuous)} matrices")
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in continuous)
    if not (np.isfinite(dead_time_s) and dead_time_s >= 0):
        raise DimensionError(f"delay_margin: dead_time_s must be a finite number >= 0 s, got {dead_time_s!r}")

    n = A.shape[0]
    B = B.reshape(n, 1)
    C = C.reshape(1, n)
    Dv = float(D.reshape(-1)[0])
    Phi, G_full = _zoh(A, B, dt)

    def family(tau: float):
        # SampledModel.from_continuous with dead_time_s + τ, one matrix exponential per call:
        # Γ[:, d] = ∫_0^{dt−f} e^{As} ds B and Γ[:, d+1] = e^{A(dt−f)} ∫_0^f e^{As} ds B, whose sum is
        # ∫_0^{dt} e^{As} ds B
        total = dead_time_s + tau
        d = int(np.floor(total / dt + FRACTION_TOL))
        f = max(0.0, total - d * dt)
        if f < FRACTION_TOL * dt:
            f = 0.0
        m = d + (1 if (f > 0 or Dv != 0.0) else 0)
        Gamma = np.zeros((n, m + 1))
        J = np.zeros((1, m + 1))
        if f > 0:
            G1 = _zoh(A, B, dt - f)[1]
            Gamma[:, d] = G1[:, 0]
            Gamma[:, d + 1] = (G_full - G1)[:, 0]
        else:
            Gamma[:, d] = G_full[:, 0]
        if Dv != 0.0:
            J[0, d + 1] = Dv
        return SampledModel(Phi, Gamma, C, J, dt, dead_time_s=total).augmented()

    A0, B0, C0 = family(0.0)
    count = 2 * max(P[0].shape[0], A0.shape[0]) + 2
    h, h0 = _markov(*P, count), _markov(A0, B0, C0, count)
    scale = max(float(np.max(np.abs(h))), float(np.max(np.abs(h0))), np.finfo(float).tiny)
    if np.max(np.abs(h - h0)) > _MARKOV_RTOL * scale:
        raise DimensionError(
            "delay_margin: the continuous plant (sampled with ZOH at dt = "
            f"{dt:g} s and dead time {dead_time_s:g} s) is not the sampled plant: Markov parameters differ "
            f"by {np.max(np.abs(h - h0)) / scale:.3g} of their largest magnitude "
            f"(expected <= {_MARKOV_RTOL:g})")
    return family


def delay_margin(plant, controller, dt: float, *, continuous=None, dead_time_s: float = 0.0,
                 phase_delays=None) -> DelayMargin:
    """The sampled loop's delay margin: the largest extra input delay, fractional delays
    included, for which the discrete closed loop ``u = K(z) y`` stays stable.

    Parameters
    ----------
    plant : (A, B, C) or SampledModel
        Strictly proper sampled plant at ``dt`` (as :func:`loop_margins`).
    controller : (Ac, Bc, Cc, Dc) or control.StateSpace
        Discrete controller at ``dt``.
    dt : float
        Sample time, s.
    continuous : (A, B, C, D), optional
        The continuous delay-free plant (time in s) whose ZOH at ``dt`` with ``dead_time_s`` of
        input dead time is ``plant`` (checked on the Markov parameters). Given, the margin is
        exact: the extra delay ``τ = (d + θ) dt`` enters through
        :meth:`~identification.sampled.SampledModel.from_continuous` (the modified
        z-transform), whole samples and ``_N_FRACTION`` fractions of each are scanned by the
        closed-loop spectral radius, and the first loss of stability is bisected to
        ``_DELAY_XTOL dt``. Without it, whole samples are exact (the plant with d delay
        states) and the fraction inside the last stable sample is the smallest phase-condition
        delay ``phase_delays`` there (else the last stable whole sample).
    dead_time_s : float
        Input dead time already in ``plant`` (s), with ``continuous``.
    phase_delays : sequence of float, optional
        ``(PM_i mod 360°) / ω_i`` (s) at the gain crossovers of ``L``; computed when None. An
        empty sequence (no gain crossover) with ``|L| < 1`` gives an infinite margin: small gain
        keeps every whole-sample delay stable, and the exact method also checks the fractions
        of the first sample. (No crossover with ``|L| > 1`` everywhere is scanned as usual.)

    Returns
    -------
    DelayMargin
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DimensionError(f"delay_margin: dt must be a finite number > 0 s, got {dt!r}")
    P = _plant(plant)
    K = _controller(controller, dt)
    family = None if continuous is None else _continuous_family(P, continuous, float(dead_time_s), dt)
    method = _PHASE if family is None else _EXACT
    if phase_delays is None:
        phase_delays = _phase_delays(loop_matrices(P, K)["L"], dt)
    phase_delays = sorted(float(t) for t in phase_delays)

    def stable(tau: float) -> bool:
        if family is None:
            d = int(round(tau / dt))
            return _radius(loop_matrices(_with_input_delay(P, d), K)["Acl"]) < 1.0
        return _radius(loop_matrices(family(tau), K)["Acl"]) < 1.0

    if not stable(0.0):
        return DelayMargin(0.0, 0.0, True, method)
    # no gain crossover and |L| < 1 (at one frequency, so at all): small gain for whole samples
    small_gain = not phase_delays and abs(_response(loop_matrices(P, K)["L"], np.pi / 2)[0]) < 1.0
    if small_gain:
        if family is not None:
            for i in range(1, _N_FRACTION + 1):
                tau = i * dt / _N_FRACTION
                if not stable(tau):
                    return _bisected(stable, (i - 1) * dt / _N_FRACTION, tau, dt, method)
        return DelayMargin(float("inf"), float("inf"), True, method)
    steps = range(1, _N_FRACTION + 1) if family is not None else (_N_FRACTION,)
    last = 0.0
    for j in range(_MAX_DELAY_CHECK):
        for i in steps:
            tau = (j + i / _N_FRACTION) * dt
            if stable(tau):
                last = tau
                continue
            if family is not None:
                return _bisected(stable, last, tau, dt, method)
            inside = [t for t in phase_delays if j * dt < t <= (j + 1) * dt * (1 + 1e-12)]
            return DelayMargin(float(inside[0]) if inside else j * dt, float(j), True, method)
    return DelayMargin(_MAX_DELAY_CHECK * dt, float(_MAX_DELAY_CHECK), False, method)


def _bisected(stable, lo: float, hi: float, dt: float, method: str) -> DelayMargin:
    """Bisect the first loss of stability in ``(lo, hi]`` (stable at lo, unstable at hi)."""
    while hi - lo > _DELAY_XTOL * dt:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    d = int(np.floor(lo / dt + 1e-9))
    while d > 0 and (d * dt > lo or not stable(d * dt)):
        d -= 1
    return DelayMargin(float(lo), float(d), True, method)


def _phase_delays(L, dt: float) -> list[float]:
    """``(PM_i mod 360°) / ω_i`` (s) at the gain crossovers of ``L`` above DC (a crossover at DC is
    not moved by a delay)."""
    gain_th, _ = _crossovers(L, _search_grid(L[0]))
    out = []
    for t in gain_th:
        if t > 0:
            pm = float(np.remainder(np.degrees(np.angle(_response(L, t)[0])), 360.0) - 180.0)
            out.append(float(np.radians(np.remainder(pm, 360.0)) / (t / dt)))
    return out


def _slow_frequencies(z: np.ndarray, dt: float) -> list[float]:
    """``|ln z| / dt`` (rad/s) of the poles that are neither at 0 nor at exactly 1."""
    z = z[(np.abs(z) > 0) & (z != 1.0)]
    return [float(abs(np.log(complex(p))) / dt) for p in z]


def _curves(mats, dt: float, important_w, slow_w) -> FrequencyCurves:
    """Curves on ``N_CURVE_POINTS`` log-spaced frequencies from a low frequency (a decade below
    the slowest pole and crossover, at most 1e-3 of Nyquist) to π/dt, plus the crossovers."""
    w_nyq = np.pi / dt
    cand = [w_nyq * 1e-3] + [0.1 * w for w in important_w if w > 0] + [0.1 * w for w in slow_w if w > 0]
    w_lo = max(min(cand), w_nyq * 1e-7)
    w = np.logspace(np.log10(w_lo), np.log10(w_nyq), N_CURVE_POINTS)
    w = np.unique(np.concatenate([w, [x for x in important_w if w_lo < x < w_nyq]]))
    out = {"w": w}
    for key in ("L", "S", "T", "KS"):
        g = _response(mats[key], w * dt)
        mag = np.abs(g)
        out[f"{key}_mag_db"] = np.where(mag > 0, 20.0 * np.log10(np.where(mag > 0, mag, 1.0)), -np.inf)
        out[f"{key}_phase_deg"] = np.degrees(np.unwrap(np.angle(g)))
    return FrequencyCurves(**out)


def loop_margins(plant, controller, dt: float, *, label: str = "", curves: bool = True,
                 continuous=None, dead_time_s: float = 0.0, delay: bool = True) -> LoopMargins:
    """Classical robustness figures of the sampled loop ``u = K(z) y`` (module doc).

    Parameters
    ----------
    plant : (A, B, C) or SampledModel
        Strictly proper discrete SISO plant at ``dt`` (shapes (N, N), (N, 1), (1, N)), e.g.
        ``SampledModel.augmented()``; an object with ``augmented()`` is accepted as is.
    controller : (Ac, Bc, Cc, Dc) or control.StateSpace
        Discrete controller from the measured y to the actuator command u at ``dt``.
    dt : float
        Sample time, s.
    label : str
        Plant label carried into the result.
    curves : bool
        Compute the frequency curves.
    continuous : (A, B, C, D), optional
        The continuous delay-free plant whose ZOH (with ``dead_time_s``) is ``plant``: the delay
        margin is then exact for fractional delays (:func:`delay_margin`).
    dead_time_s : float
        Input dead time (s) of ``plant`` beyond ``continuous``.
    delay : bool
        Compute the delay margin (False: ``nan``, for callers that need the other figures only).

    Returns
    -------
    LoopMargins
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DimensionError(f"loop_margins: dt must be a finite number > 0 s, got {dt!r}")
    P = _plant(plant)
    K = _controller(controller, dt)
    mats = loop_matrices(P, K)
    poles = np.linalg.eigvals(mats["Acl"])
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    stable = rho < 1.0
    L = mats["L"]
    gain_th, phase_th = _crossovers(L, _search_grid(L[0]))
    gms = [1.0 / abs(_response(L, t)[0]) for t in phase_th]
    pms = [float(np.remainder(np.degrees(np.angle(_response(L, t)[0])), 360.0) - 180.0) for t in gain_th]
    if stable:
        if gms:
            i = int(np.argmin(np.abs(np.log(gms))))
            gm_db, w_pc = float(20 * np.log10(gms[i])), phase_th[i] / dt
        else:
            gm_db, w_pc = float("inf"), float("nan")
        if pms:
            i = int(np.argmin(np.abs(pms)))
            pm, w_gc = pms[i], gain_th[i] / dt
            taus = [float(np.radians(np.remainder(p, 360.0)) / (t / dt))
                    for p, t in zip(pms, gain_th, strict=True) if t > 0]  # DC is not moved by a delay
        else:
            pm, w_gc, taus = float("inf"), float("nan"), []
        if delay:
            dm = delay_margin(P, K, dt, continuous=continuous, dead_time_s=dead_time_s, phase_delays=taus)
            tau, d_samples, d_checked, d_method = dm.seconds, dm.samples, dm.checked, dm.method
        else:
            tau = d_samples = float("nan")
            d_checked, d_method = False, "not computed"
        peak_S = hinf_norm_discrete(*mats["S"])
        peak_T = hinf_norm_discrete(*mats["T"])
        peak_KS = hinf_norm_discrete(*mats["KS"])
        alpha = 1.0 / hinf_norm_discrete(*mats["S_half"])
    else:
        gm_db = pm = tau = d_samples = alpha = 0.0
        d_checked, d_method = True, "the loop is not closed-loop stable"
        w_pc = w_gc = float("nan")
        peak_S = peak_T = peak_KS = float("inf")
    dgm, dpm = _disk_figures(alpha)
    freq = None
    if curves:
        important = [t / dt for t in gain_th + phase_th if t > 0]
        slow = _slow_frequencies(np.concatenate([poles, np.linalg.eigvals(L[0])]), dt)
        freq = _curves(mats, dt, important, slow)
    return LoopMargins(
        plant=label, dt=float(dt), closed_loop_stable=bool(stable), spectral_radius=rho,
        gain_margin_db=gm_db, phase_margin_deg=float(pm), phase_crossover_w=float(w_pc),
        gain_crossover_w=float(w_gc), delay_margin_s=float(tau), delay_margin_samples=float(d_samples),
        delay_margin_samples_checked=bool(d_checked), delay_margin_method=d_method,
        disk_margin=float(alpha), disk_gain_margin_db=dgm, disk_phase_margin_deg=dpm,
        peak_S=float(peak_S), peak_T=float(peak_T), peak_KS=float(peak_KS),
        gain_crossovers_w=tuple(t / dt for t in gain_th), phase_crossovers_w=tuple(t / dt for t in phase_th),
        z_poles=poles, frequency=freq)
