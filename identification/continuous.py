"""Discrete → continuous conversion (Tustin, ZOH inverse), realizations and model analysis.

The d2c step is the one piece of LTI algebra python-control lacks; everything else
(poles, zeros, frequency responses) is delegated to python-control / scipy.

Two conversions (SPEC.md decision A):

* :func:`tustin_d2c` of the whole ARX model, the thesis's path (``IdentifiedModel.continuous``);
* :func:`zoh_d2c` of the *delay-free part* (:func:`delay_free_part`: ``nk ≥ 2`` splits off a dead
  time of ``nk − 1`` samples, ``nk = 0`` is feedthrough): the exact inverse of zero-order-hold
  sampling, from the matrix logarithm of ``[[Ad, Bd], [0, 1]]`` (the ZOH of ``(A, B)`` over dt is
  ``expm([[A, B], [0, 0]] dt)``, Franklin, Powell & Workman, *Digital Control of Dynamic
  Systems*, sec. 4.3.3). Sampling the result again at dt gives back the ARX exactly. A real
  logarithm exists only when no discrete pole lies on the closed negative real axis (or at the
  origin); otherwise the conversion falls back to Tustin and says so.

Conventions
-----------
* ``dt`` is the sample time in seconds; ``prewarp`` is a frequency in rad/s.
* The controllable canonical ("phase-variable") form used for polytopes is

  ``x1' = x2, …, x_{n-1}' = x_n, x_n' = −α0 x1 − … − α_{n−1} x_n + u``,
  ``y = [c0 … c_{n−1}] x + d u``

  for ``G(s) = (β_n s^n + … + β0) / (s^n + α_{n−1} s^{n−1} + … + α0)``, with
  ``d = β_n`` and ``c_k = β_k − β_n α_k``. Its state is the partial state ζ and its
  derivatives, ``x_k = ζ^{(k−1)}`` with ``A(s) ζ = u``, so two models of the same order in this
  form share one state basis (this is what makes a polytope of identified models meaningful).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from .errors import DimensionError, IdentificationError

__all__ = [
    "tustin_d2c",
    "zoh_d2c",
    "ZohConversion",
    "delay_free_part",
    "arx_to_discrete_tf",
    "controllable_canonical",
    "ModelAnalysis",
    "analyze",
    "damping_of",
]

#: Distance of a discrete pole from z = −1 below which Tustin d2c is refused.
Z_MINUS_ONE_TOL = 1e-9
#: Continuous pole magnitude (rad/s) below which a pole counts as an integrator.
INTEGRATOR_TOL = 1e-9
#: A discrete pole with ``|Im z| <= NEG_AXIS_TOL·|z|`` and ``Re z < 0``, or ``|z| <=
#: NEG_AXIS_TOL``, has no real logarithm: the ZOH inverse falls back to Tustin.
NEG_AXIS_TOL = 1e-8
#: Largest relative error of ``expm(logm(M)) − M`` accepted for the ZOH inverse.
ZOH_ROUND_TRIP_TOL = 1e-10


def _check_ss(Ad, Bd, Cd, Dd):
    Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (Ad, Bd, Cd, Dd))
    n = Ad.shape[0]
    if Ad.shape != (n, n):
        raise DimensionError(f"A must be square, got shape {Ad.shape}")
    if Bd.shape[0] != n or Cd.shape[1] != n or Dd.shape != (Cd.shape[0], Bd.shape[1]):
        raise DimensionError(
            f"state-space shapes do not fit: A {Ad.shape}, B {Bd.shape}, C {Cd.shape}, D {Dd.shape}"
        )
    return Ad, Bd, Cd, Dd


def tustin_d2c(sys_d, *, prewarp: float | None = None) -> control.StateSpace:
    """Continuous-time equivalent of a discrete system by the bilinear (Tustin) map.

    Inverts ``z = (1 + s/c) / (1 − s/c)`` with ``c = 2/dt`` (or ``c = ω/tan(ω dt/2)`` when
    ``prewarp = ω`` is given, so that the responses match exactly at ω). The realization is
    the exact inverse of scipy's / python-control's ``method="tustin"`` discretization.

    Parameters
    ----------
    sys_d : control.StateSpace or control.TransferFunction
        Discrete-time system with ``sys_d.dt > 0``.
    prewarp : float, optional
        Frequency in rad/s at which the continuous and discrete responses agree exactly;
        must be below the Nyquist frequency π/dt.

    Returns
    -------
    control.StateSpace
        Continuous-time system (``dt = 0``) of the same order.

    Raises
    ------
    IdentificationError
        If the system has a pole at z = −1 (it maps to s = ∞) or prewarp is out of range.
    """
    dt = sys_d.dt
    if dt is None or dt is True or not dt > 0:
        raise IdentificationError(f"tustin_d2c needs a discrete system with dt > 0, got dt={dt!r}")
    ss = control.ss(sys_d)
    Ad, Bd, Cd, Dd = _check_ss(ss.A, ss.B, ss.C, ss.D)
    n = Ad.shape[0]
    if prewarp is None:
        c = 2.0 / dt
    else:
        if not 0 < prewarp < np.pi / dt:
            raise IdentificationError(
                f"prewarp frequency must be in (0, π/dt) = (0, {np.pi / dt:.4g}) rad/s, "
                f"got {prewarp!r}"
            )
        c = prewarp / np.tan(prewarp * dt / 2.0)
    if n == 0:
        return control.ss([], [], [], Dd)
    zp = np.linalg.eigvals(Ad)
    near = np.abs(zp + 1.0)
    if np.any(near < Z_MINUS_ONE_TOL):
        raise IdentificationError(
            "discrete model has a pole at z = -1 (|z+1| = "
            f"{near.min():.2e}); Tustin maps it to s = infinity, no continuous equivalent exists"
        )
    M = np.linalg.inv(Ad + np.eye(n))
    h = 1.0 / c
    A = (Ad - np.eye(n)) @ M / h
    B = M @ Bd / h
    C = 2.0 * Cd @ M
    D = Dd - Cd @ M @ Bd
    return control.ss(A, B, C, D)


@dataclass(frozen=True)
class ZohConversion:
    """Result of :func:`zoh_d2c`.

    Attributes
    ----------
    system : control.StateSpace
        Continuous model (dt = 0) of the same order as the discrete one.
    method : {"zoh_inverse", "tustin"}
        ``"tustin"`` when the ZOH inverse does not exist (see ``note``).
    round_trip_error : float
        Relative error of ``expm(logm(M))`` against ``M`` (0 for the Tustin fallback).
    note : str or None
        Why the fallback was taken.
    """

    system: control.StateSpace
    method: str
    round_trip_error: float
    note: str | None = None


def _no_real_log(poles: np.ndarray) -> np.ndarray:
    mag = np.abs(poles)
    return (mag <= NEG_AXIS_TOL) | ((poles.real < 0) & (np.abs(poles.imag) <= NEG_AXIS_TOL * mag))


def zoh_d2c(sys_d) -> ZohConversion:
    """Continuous model whose zero-order-hold sampling at ``sys_d.dt`` is ``sys_d`` (exactly).

    ``(A, B)`` come from the principal matrix logarithm ``L = logm([[Ad, Bd], [0, I]])``:
    ``A = L11 / dt``, ``B = L12 / dt``; ``C = Cd``, ``D = Dd`` (a ZOH keeps the output map).
    The logarithm is taken of the balanced augmented matrix (``scipy.linalg.matrix_balance``)
    and its round trip ``expm(L)`` is checked.

    Parameters
    ----------
    sys_d : control.StateSpace or control.TransferFunction
        Discrete SISO system, ``dt > 0``, without pure delay (split it off first).

    Returns
    -------
    ZohConversion
        With ``method = "tustin"`` (and a ``note``) when a discrete pole lies on or near the
        closed negative real axis (no real logarithm) or the round trip is not accurate.
    """
    from scipy.linalg import expm, logm, matrix_balance

    dt = sys_d.dt
    if dt is None or dt is True or not dt > 0:
        raise IdentificationError(f"zoh_d2c needs a discrete system with dt > 0, got dt={dt!r}")
    ss = control.ss(sys_d)
    Ad, Bd, Cd, Dd = _check_ss(ss.A, ss.B, ss.C, ss.D)
    n, m = Ad.shape[0], Bd.shape[1]
    if n == 0:
        return ZohConversion(control.ss([], [], [], Dd), "zoh_inverse", 0.0)
    poles = np.linalg.eigvals(Ad)
    bad = _no_real_log(poles)
    note = None
    if np.any(bad):
        where = ", ".join(f"{p.real:.4g}{p.imag:+.2g}j" for p in poles[bad])
        note = (f"discrete pole(s) at z = {where} on or near the closed negative real axis have no "
                "real logarithm, so no continuous model samples to this one under a zero-order "
                "hold; the delay-free part was converted by Tustin instead (approximate)")
    else:
        M = np.zeros((n + m, n + m))
        M[:n, :n] = Ad
        M[:n, n:] = Bd
        M[n:, n:] = np.eye(m)
        Mb, (perm_scale) = matrix_balance(M, permute=False, separate=True)
        scale = perm_scale[0]
        with np.errstate(all="ignore"):
            Lb = logm(Mb)
        Lb = np.asarray(Lb)
        imag = float(np.max(np.abs(np.imag(Lb)))) if np.iscomplexobj(Lb) else 0.0
        Lb = np.real(Lb)
        err = float(np.linalg.norm(expm(Lb) - Mb, 1) / max(np.linalg.norm(Mb, 1), 1e-300))
        L = Lb * (scale[:, None] / scale[None, :])  # undo the diagonal similarity
        finite = bool(np.all(np.isfinite(L)))
        if finite and imag <= ZOH_ROUND_TRIP_TOL * max(1.0, np.linalg.norm(Lb, 1)) \
                and err <= ZOH_ROUND_TRIP_TOL:
            A = L[:n, :n] / dt
            B = L[:n, n:] / dt
            return ZohConversion(control.ss(A, B, Cd, Dd), "zoh_inverse", err)
        note = (f"the matrix logarithm of the sampled model is not accurate (round-trip error "
                f"{err:.1e}, imaginary part {imag:.1e}); the delay-free part was converted by "
                "Tustin instead (approximate)")
    return ZohConversion(tustin_d2c(control.ss(Ad, Bd, Cd, Dd, dt)), "tustin", 0.0, note)


def delay_free_part(a, b, nk: int, dt: float) -> tuple[control.TransferFunction, int]:
    """The delay-free discrete part of ``A(q) y = B(q) u(k − nk)`` and its dead time in samples.

    SPEC.md decision A: ``nk = 0`` is direct feedthrough (biproper ``B(z)/A(z)``, no dead time);
    ``nk ≥ 1`` is ``z^{-(nk-1)}`` times the strictly proper ``z^{-1} B(z)/A(z)`` (one sample of
    the ZOH itself), i.e. a dead time of ``nk − 1`` samples.

    Returns
    -------
    (control.TransferFunction, int)
        The delay-free transfer function (positive powers of z, common degree) and the number
        of whole samples of dead time ``max(nk − 1, 0)``.
    """
    if nk < 0:
        raise DimensionError(f"nk must be >= 0, got {nk}")
    return arx_to_discrete_tf(a, b, min(nk, 1), dt), max(int(nk) - 1, 0)


def arx_to_discrete_tf(a, b, nk: int, dt: float) -> control.TransferFunction:
    """Discrete transfer function of ``A(q) y = B(q) u(k − nk)`` (DESIGN.md convention).

    ``a`` holds a1…a_na, ``b`` holds b1…b_nb; the result is written in positive powers of z
    with numerator and denominator of the common degree ``n = max(na, nk + nb − 1)``.
    """
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    na, nb = a.size, b.size
    if nb == 0:
        raise DimensionError("ARX model needs at least one b coefficient (nb >= 1)")
    if nk < 0:
        raise DimensionError(f"nk must be >= 0, got {nk}")
    n = max(na, nk + nb - 1)
    den = np.concatenate([[1.0], a, np.zeros(n - na)])
    num = np.concatenate([np.zeros(nk), b, np.zeros(n - (nk + nb - 1))])
    # num currently has length nk + nb + (n - nk - nb + 1) = n + 1: coefficients of z^n … z^0
    return control.tf(num, den, dt)


def _tf_coefficients(sys) -> tuple[np.ndarray, np.ndarray]:
    tf = control.tf(sys)
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise DimensionError(f"expected a SISO system, got {tf.noutputs}x{tf.ninputs}")
    num = np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float)))
    return num, den


def controllable_canonical(sys, *, order: int | None = None) -> control.StateSpace:
    """Controllable canonical (phase-variable) realization of a SISO system.

    See the module docstring for the exact form. ``order`` pads the denominator (only
    allowed when it does not change the transfer function, i.e. never: it must equal the
    McMillan degree of the given coefficients) and is checked so that every polytope vertex
    gets the same basis.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        Continuous (or discrete) SISO system; ``dt`` is kept.
    order : int, optional
        Expected state dimension; a mismatch raises :class:`DimensionError`.

    Returns
    -------
    control.StateSpace
        ``(A, B, C, D)`` with ``A`` a bottom-row companion matrix and ``B = e_n``.
    """
    num, den = _tf_coefficients(sys)
    den = np.trim_zeros(den, "f")
    if den.size == 0:
        raise DimensionError("transfer function has a zero denominator")
    num = num / den[0]
    den = den / den[0]
    n = den.size - 1
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    if num.size > n + 1:
        raise DimensionError(f"improper transfer function (numerator degree {num.size - 1} > {n})")
    if order is not None and order != n:
        raise DimensionError(f"expected a model of order {order}, got order {n}")
    num = np.concatenate([np.zeros(n + 1 - num.size), num])  # β_n … β_0
    d = num[0]
    alpha = den[1:][::-1]  # α_0 … α_{n−1}
    beta = num[1:][::-1]  # β_0 … β_{n−1}
    A = np.zeros((n, n))
    if n:
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -alpha
    B = np.zeros((n, 1))
    if n:
        B[-1, 0] = 1.0
    C = (beta - d * alpha).reshape(1, n)
    dt = sys.dt if sys.dt else 0
    return control.ss(A, B, C, [[d]], dt)


def damping_of(poles, dt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (rad/s) and damping ratios of continuous (dt = 0) or discrete poles.

    Discrete poles are mapped by ``s = log(z)/dt``; an integrator gets ``ζ = 1, ωn = 0`` is
    avoided by reporting ``ζ = −sign(Re s)`` (1 for a pole at −0, as MATLAB's ``damp``).
    """
    p = np.asarray(poles, dtype=complex)
    s = np.log(p.astype(complex)) / dt if dt else p
    wn = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), 1.0)
    return wn, zeta


@dataclass(frozen=True)
class ModelAnalysis:
    """Structural facts about a SISO LTI model.

    Attributes
    ----------
    poles, zeros : ndarray of complex, shapes (n,), (m,)
        Continuous-time values in rad/s (or z-plane values when ``dt > 0``).
    natural_frequencies : ndarray, shape (n,)
        ``|s|`` of each pole in rad/s.
    damping : ndarray, shape (n,)
        Damping ratio of each pole (1 for real stable poles).
    dc_gain : float
        Steady-state gain; ``inf`` (signed) when the model has an integrator.
    stable, minimum_phase, integrator : bool
    """

    dt: float
    poles: np.ndarray
    zeros: np.ndarray
    natural_frequencies: np.ndarray
    damping: np.ndarray
    dc_gain: float
    stable: bool
    minimum_phase: bool
    integrator: bool


def analyze(sys, *, integrator_tol: float = INTEGRATOR_TOL) -> ModelAnalysis:
    """Poles, zeros, damping, natural frequencies, DC gain, stability and minimum phase.

    ``integrator_tol`` is the pole magnitude in rad/s (continuous) or the distance from
    z = 1 (discrete) under which a pole counts as a pure integrator.
    """
    dt = float(sys.dt) if sys.dt else 0.0
    poles = np.asarray(control.poles(sys), dtype=complex)
    zeros = np.asarray(control.zeros(sys), dtype=complex)
    wn, zeta = damping_of(poles, dt)
    if dt:
        integ = bool(np.any(np.abs(poles - 1.0) < integrator_tol))
        stable = bool(np.all(np.abs(poles) < 1.0))
        mp = bool(np.all(np.abs(zeros) < 1.0))
    else:
        integ = bool(np.any(np.abs(poles) < integrator_tol))
        stable = bool(np.all(poles.real < 0.0))
        mp = bool(np.all(zeros.real < 0.0))
    if integ:
        num, _ = _tf_coefficients(sys)
        sign = np.sign(_leading_finite_gain(sys))
        dc = float(sign * np.inf) if np.any(num) else 0.0
    else:
        dc = float(np.real(np.squeeze(control.dcgain(sys))))
    return ModelAnalysis(dt, poles, zeros, wn, zeta, dc, stable, mp, integ)


def _leading_finite_gain(sys) -> float:
    """Sign reference for an integrating model: the low-frequency asymptote of s·G(s)."""
    w = 1e-6 if not sys.dt else 1e-6 / sys.dt
    g = np.squeeze(control.frequency_response(sys, [w]).complex)
    return float(np.real(g * 1j * w))
