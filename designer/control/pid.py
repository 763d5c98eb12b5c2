"""A robust discrete PID(F) baseline: gains, realization, anti-windup step, SIMC / AMIGO starting
rules and the convex-concave tuner of Hast, Åström, Bernhardsson & Boyd (ECC 2013) over a set of
plants.

The controller (two degrees of freedom, parallel form, derivative filter)::

    u = u0 + kp (b r − y) + ki ∫ (r − y) dt + kd d/dt (c r − y) / (tf s + 1)

with deviation variables about the operating point (``r`` and ``y`` are taken relative to
``y0``). Its feedback part is ``C(s) = kp + ki/s + kd s/(tf s + 1)``.

Discretization (sample time ``dt``, :meth:`PidGains.discrete`)
    integral by **forward Euler** ``ki dt/(z − 1)`` and derivative by **backward difference**
    ``kd (z − 1)/((tf + dt) z − tf)``: the integral state is updated *after* the command is
    issued, which is what makes conditional integration and back-calculation causal and exact
    in the one-sample runtime contract of :mod:`designer.runtime`; the backward-difference
    derivative has its pole at ``tf/(tf + dt)`` in ``[0, 1)`` for every ``tf >= 0`` (no ringing
    pole near ``z = −1`` as Tustin gives for ``tf < dt/2``, and ``tf = 0`` is allowed). This is
    the combination recommended by Åström & Hägglund (2006, ch. 13). The realization is linear
    in ``(kp, ki, kd)`` for a fixed ``tf``, which the tuner relies on.

Anti-windup (:func:`pid_step`)
    ``"conditional"`` (default, the same rule as the LMI kind of :mod:`designer.runtime`): the
    integral is frozen in a sample where the unsaturated command lies beyond a limit and
    integrating would push it further out; ``"back_calculation"``: the integral is corrected by
    ``dt/tt (u − u_unsat)`` with tracking time ``tt`` (default ``sqrt(Ti Td)``, ``Ti`` for a PI;
    Åström & Hägglund 2006, §13.5); ``"none"``.

Tuning (:func:`tune_pid`)
    maximize ``ki`` (or minimize the IAE of a load step at the plant input) subject to
    ``|S(e^{jω dt})| <= Ms``, ``|T| <= Mt`` and optionally ``|K S| <= limit`` on a frequency grid
    for every plant. The constraints ``|1 + L| >= 1/Ms`` and ``|L − c_T| >= r_T`` (the ``Mt``
    circle) are reverse convex; each is replaced by its tangent half-plane at the current
    iterate, ``Re(conj(z0) z)/|z0| >= radius``, which implies it, so every iterate stays
    feasible and the objective improves monotonically (convex-concave procedure). Each step is a
    linear program (a second-order cone program with the noise-to-control bound) in
    ``(kp, ki, kd)``, solved with cvxpy + Clarabel, inside a trust region (the programs stay
    bounded). ``tf`` is held fixed in a run and stepped over a short ladder. The start (SIMC
    on the half-rule model of each plant, the smallest ``ki``) is slowed until it meets the
    constraints; every accepted iterate is checked on the grid and by the closed-loop
    eigenvalues of every plant, since the grid alone cannot prove stability. Set-point weights
    are not tuned (they do not change the loop); they are carried from the start.
    ``objective="iae_load"`` refines the ``ki`` design by linearized load-step trajectories.

The pure step function :func:`pid_step` uses ``math`` and plain float64 arrays only (no cvxpy,
scipy or python-control), so the runtime can reuse (copy or ``numba.njit``) it.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace

import control
import numpy as np

from identification.errors import ConfigError, DimensionError, IdentificationError

__all__ = [
    "PidGains",
    "FopdtModel",
    "half_rule",
    "simc",
    "amigo",
    "pid_initial_state",
    "pid_step",
    "default_tracking_time",
    "ANTI_WINDUP",
    "PlantMargins",
    "PidIterate",
    "PidDesign",
    "tune_pid",
    "loop_margins",
]

#: Anti-windup methods of :func:`pid_step`, by name -> integer code.
ANTI_WINDUP = {"none": 0, "conditional": 1, "back_calculation": 2}
#: Derivative filter divisor of the rules: ``tf = Td / N`` (Åström & Hägglund 2006, N = 8…20).
DEFAULT_N_FILTER = 10.0
#: Relative tolerance of a pole on the unit circle at z = 1 (an integrator of the plant).
_INTEGRATOR_TOL = 1e-8
#: Imaginary part (relative) below which a root is real: a triple root computed by
#: numpy.roots splits by ~eps**(1/3) ≈ 6e-6.
_REAL_TOL = 1e-4
#: Relative change of the objective between iterations under which the CCP has converged.
_CONVERGE_RTOL = 1e-5
#: Factor by which a start that violates the constraints is slowed (kp, kd / a, ki / a**2).
_SHRINK = 1.5
#: Largest number of shrink steps of an infeasible start (1.5**40 ≈ 1e7).
_MAX_SHRINK = 40
#: Trust region of one step, relative to max(|x|, scale) per gain (keeps each LP bounded).
_TRUST = 10.0
#: Initial trust region of the IAE steps (the linearized trajectories hold only nearby), and the
#: size under which the IAE refinement stops (10 halvings).
_IAE_TRUST = 1.0
_IAE_TRUST_MIN = 1e-3
#: Default load-step simulation length of ``objective="iae_load"`` is 40 Ti, capped here.
_IAE_DEFAULT_SAMPLES = 4000
#: Longest load-step simulation accepted (the linearized IAE program has this many rows).
_IAE_MAX_SAMPLES = 20000
#: Feasibility slack of an evaluated constraint (the LP solution is accurate to ~1e-8).
_FEAS_TOL = 1e-6


# ------------------------------------------------------------------------------------ gains
@dataclass(frozen=True)
class PidGains:
    """Gains of a parallel PID with derivative filter and set-point weights.

    Parameters
    ----------
    kp : float
        Proportional gain, actuator units per sensor unit.
    ki : float
        Integral gain, actuator units per (sensor unit · s) (``kp / Ti``).
    kd : float
        Derivative gain, actuator units · s per sensor unit (``kp Td``).
    tf : float
        Derivative filter time constant, s (``>= 0``).
    b, c : float
        Set-point weights of the proportional and the derivative terms (dimensionless; ``b = 1``,
        ``c = 0`` by default: no derivative kick on set-point steps).
    """

    kp: float
    ki: float
    kd: float
    tf: float
    b: float = 1.0
    c: float = 0.0

    def __post_init__(self):
        for name in ("kp", "ki", "kd", "tf", "b", "c"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise ConfigError(f"PidGains: {name} must be a real number, got {v!r}")
            if not math.isfinite(float(v)):
                raise ConfigError(f"PidGains: {name} must be finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.tf < 0:
            raise ConfigError(f"PidGains: tf must be >= 0 s, got {self.tf}")

    def continuous(self) -> control.TransferFunction:
        """``C(s) = kp + ki/s + kd s/(tf s + 1)`` (feedback part, from ``r − y`` to ``u``).

        Raises :class:`ConfigError` for ``tf = 0`` with ``kd != 0`` (improper).
        """
        if self.tf == 0 and self.kd != 0:
            raise ConfigError("PidGains.continuous: tf must be > 0 when kd != 0 (C(s) is improper)")
        s = control.tf("s")
        c = self.kp + self.ki / s
        if self.kd != 0:
            c = c + self.kd * s / (self.tf * s + 1)
        return control.minreal(control.tf(c), verbose=False)

    def discrete(self, dt: float) -> control.TransferFunction:
        """The discrete feedback part ``C(z) = kp + ki dt/(z − 1) + kd (z − 1)/((tf+dt) z − tf)``.

        Parameters
        ----------
        dt : float
            Sample time, s.

        Returns
        -------
        control.TransferFunction
            SISO, sample time ``dt``, from ``r − y`` to ``u`` (``b = c = 1``).
        """
        dt = _positive(dt, "dt")
        num, den = _pid_num_den(self.kp, self.ki, self.kd, self.tf, dt)
        return control.tf(num, den, dt)

    def discrete_2dof(self, dt: float) -> control.StateSpace:
        """State-space realization with inputs ``(r, y)`` and output ``u`` (deviation units).

        States ``[I, D, e_d_prev]``: the integral, the filtered derivative and the previous
        derivative input ``c r − y`` — the states of :func:`pid_step` without saturation.

        Parameters
        ----------
        dt : float
            Sample time, s.

        Returns
        -------
        control.StateSpace
            3 states, 2 inputs ``(r, y)``, 1 output ``u``, sample time ``dt``.
        """
        dt = _positive(dt, "dt")
        a = self.tf / (self.tf + dt)
        g = self.kd / (self.tf + dt)
        # D(k) = a D(k-1) + g (ed(k) - ed(k-1)); u(k) = kp (b r - y) + I(k) + D(k)
        # states x(k) = [I(k), D(k-1), ed(k-1)]
        A = np.array([[1.0, 0.0, 0.0], [0.0, a, -g], [0.0, 0.0, 0.0]])
        B = np.array([[self.ki * dt, -self.ki * dt], [g * self.c, -g], [self.c, -1.0]])
        C = np.array([[1.0, a, -g]])
        D = np.array([[self.kp * self.b + g * self.c, -self.kp - g]])
        return control.ss(A, B, C, D, dt, inputs=["r", "y"], outputs=["u"])

    @property
    def ti(self) -> float:
        """Integral time ``kp/ki``, s (``inf`` without integral action)."""
        return math.inf if self.ki == 0 else self.kp / self.ki

    @property
    def td(self) -> float:
        """Derivative time ``kd/kp``, s (``0`` without derivative action)."""
        return 0.0 if self.kd == 0 else (math.inf if self.kp == 0 else self.kd / self.kp)

    def to_dict(self) -> dict:
        """``{kp, ki, kd, tf, b, c}`` (the ``gains.json`` ``pid`` keys), floats."""
        return asdict(self)


def _pid_num_den(kp, ki, kd, tf, dt):
    """Numerator and denominator (descending powers of z) of the discrete ``C(z)``."""
    d1 = np.array([1.0, -1.0])
    if kd == 0:  # PI: kp + ki dt/(z - 1)
        return np.polyadd(kp * d1, [ki * dt]), d1
    # common denominator (z - 1) ((tf + dt) z - tf)
    d2 = np.array([tf + dt, -tf])
    den = np.polymul(d1, d2)
    num = np.polyadd(np.polyadd(kp * den, ki * dt * d2), kd * np.polymul(d1, d1))
    return num, den


def _basis(w, dt, tf):
    """``[1, I(z), D(z)]`` at ``z = e^{jω dt}``, shape (len(w), 3), complex."""
    z = np.exp(1j * np.asarray(w) * dt)
    return np.stack([np.ones_like(z), dt / (z - 1.0), (z - 1.0) / ((tf + dt) * z - tf)], axis=1)


def _positive(v, name):
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
            or not math.isfinite(float(v)) or float(v) <= 0:
        raise ConfigError(f"{name} must be a positive finite number, got {v!r}")
    return float(v)


# ------------------------------------------------------------------------------- runtime step
def pid_initial_state(y: float, r: float, c: float = 0.0, y0: float = 0.0) -> np.ndarray:
    """State ``[I, D, e_d_prev]`` of :func:`pid_step` at rest before the first sample.

    ``e_d_prev`` is set from the first reading, so the first sample has no derivative kick.

    Parameters
    ----------
    y, r : float
        First reading and set point, sensor units.
    c : float
        Derivative set-point weight.
    y0 : float
        Operating-point output, sensor units.

    Returns
    -------
    ndarray, shape (3,)
    """
    return np.array([0.0, 0.0, c * (r - y0) - (y - y0)])


def pid_step(state, y, r, kp, ki, kd, tf, b, c, u0, y0, dt, u_min, u_max, aw, tt):
    """One controller sample: command from the state, then the state update (in place).

    ``e = r − y``; ``e_d = c (r − y0) − (y − y0)``;
    ``D = tf/(tf+dt) D_prev + kd/(tf+dt) (e_d − e_d_prev)``;
    ``u_unsat = u0 + kp (b (r − y0) − (y − y0)) + I + D``; ``u = clip(u_unsat, u_min, u_max)``;
    then ``I += ki dt e`` unless frozen (``aw = 1``: ``u_unsat > u_max`` and ``ki e > 0``, or
    ``u_unsat < u_min`` and ``ki e < 0``) or corrected (``aw = 2``: ``+ dt/tt (u − u_unsat)``).

    Parameters
    ----------
    state : ndarray, shape (3,)
        ``[I, D_prev, e_d_prev]`` (actuator units, actuator units, sensor units); updated in
        place. Start from :func:`pid_initial_state`.
    y, r : float
        Measured output and set point, sensor units.
    kp, ki, kd, tf, b, c : float
        Gains (:class:`PidGains` units).
    u0, y0 : float
        Operating point, actuator and sensor units.
    dt : float
        Sample time, s.
    u_min, u_max : float
        Actuator limits, actuator units.
    aw : int
        Anti-windup code (:data:`ANTI_WINDUP`): 0 none, 1 conditional, 2 back-calculation.
    tt : float
        Tracking time constant of back-calculation, s (``> 0``; ignored otherwise).

    Returns
    -------
    float
        Command ``u`` inside ``[u_min, u_max]``, actuator units.
    """
    e = r - y
    ed = c * (r - y0) - (y - y0)
    a = tf / (tf + dt)
    d = a * state[1] + kd / (tf + dt) * (ed - state[2])
    v = u0 + kp * (b * (r - y0) - (y - y0)) + state[0] + d
    u = min(max(v, u_min), u_max)
    di = ki * dt * e
    if aw == 1:
        if (v > u_max and di > 0.0) or (v < u_min and di < 0.0):
            di = 0.0
    elif aw == 2:
        di += dt / tt * (u - v)
    state[0] += di
    state[1] = d
    state[2] = ed
    return u


def default_tracking_time(gains: PidGains) -> float:
    """Back-calculation tracking time ``sqrt(Ti Td)`` (``Ti`` for a PI), s (Åström & Hägglund)."""
    ti, td = gains.ti, gains.td
    if not math.isfinite(ti):
        raise ConfigError("default_tracking_time: gains have no integral action (ki = 0)")
    return math.sqrt(ti * td) if td > 0 else ti


# ------------------------------------------------------------------------------ rules
@dataclass(frozen=True)
class FopdtModel:
    """First- or second-order plus dead time model (or integrating plus dead time).

    ``k e^{−θ s}/((τ s + 1)(τ2 s + 1))``, or ``k e^{−θ s}/(s (τ2 s + 1))`` when
    ``integrating`` (then ``k`` is the velocity gain, output units per input unit per s, and
    ``tau`` is unused).

    Parameters
    ----------
    k : float
        Static gain (output units per input unit), or velocity gain when ``integrating``.
    tau : float
        Dominant time constant, s.
    theta : float
        Effective delay, s (``>= 0``).
    tau2 : float
        Second time constant, s (``0``: first order).
    integrating : bool
    rule : str
        How the model was obtained.
    """

    k: float
    tau: float
    theta: float
    tau2: float = 0.0
    integrating: bool = False
    rule: str = "given"

    def __post_init__(self):
        if not math.isfinite(self.k) or self.k == 0:
            raise ConfigError(f"FopdtModel: k must be finite and non-zero, got {self.k}")
        if not self.integrating and not (math.isfinite(self.tau) and self.tau > 0):
            raise ConfigError(f"FopdtModel: tau must be a positive number of s, got {self.tau}")
        if not (math.isfinite(self.theta) and self.theta >= 0):
            raise ConfigError(f"FopdtModel: theta must be >= 0 s, got {self.theta}")
        if not (math.isfinite(self.tau2) and self.tau2 >= 0):
            raise ConfigError(f"FopdtModel: tau2 must be >= 0 s, got {self.tau2}")


def half_rule(plant, *, order: int = 1, delay: float = 0.0) -> FopdtModel:
    """FOPDT (``order=1``) or SOPDT (``order=2``) approximation by Skogestad's half rule.

    The largest neglected time constant is split half to the effective delay and half to the
    smallest retained time constant; the other neglected time constants and the inverse-
    response times of right-half-plane zeros are added to the delay (Skogestad 2003, §3.1).

    Parameters
    ----------
    plant : control.LTI
        SISO, continuous (``dt = 0``; pure delay given by ``delay``) or discrete: poles at
        ``z = 0`` count as delay samples, the zero-order hold adds ``dt/2``, a pole at ``z = 1``
        is an integrator, other real poles ``0 < p < 1`` are time constants ``−dt/ln p``, zeros
        on the negative real axis (sampling zeros) are ignored and real zeros ``> 1`` are
        right-half-plane zeros.
    order : {1, 2}
        Retained time constants.
    delay : float
        Extra dead time, s (added to the effective delay).

    Returns
    -------
    FopdtModel

    Raises
    ------
    IdentificationError
        When the plant has complex or unstable poles, left-half-plane zeros or more than one
        integrator (the half rule does not apply; give the model parameters instead).
    """
    if order not in (1, 2):
        raise ConfigError(f"half_rule: order must be 1 or 2, got {order!r}")
    _siso(plant, "plant")
    if plant.dt is True:
        raise ConfigError("half_rule: plant must have a numeric sample time (dt), got True")
    dt = float(plant.dt or 0.0)
    zpk = control.tf(plant)
    num = np.trim_zeros(np.atleast_1d(np.asarray(zpk.num[0][0], float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(zpk.den[0][0], float)), "f")
    zeros, poles = np.roots(num), np.roots(den)
    theta = float(delay)
    taus, n_int = [], 0
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    discrete = bool(dt)
    for p in poles:
        if abs(p.imag) > _REAL_TOL * scale:
            raise IdentificationError(f"half_rule: plant has complex poles ({p:.4g}); give the "
                                      "FOPDT parameters instead")
        p = p.real
        if discrete:
            if abs(p) <= 1e-12:
                theta += dt
            elif abs(p - 1.0) <= _INTEGRATOR_TOL:
                n_int += 1
            elif 0 < p < 1:
                taus.append(-dt / math.log(p))
            else:
                raise IdentificationError(f"half_rule: plant pole z = {p:.4g} is not in (0, 1); "
                                          "the half rule needs a stable, non-oscillating plant")
        else:
            if abs(p) <= _INTEGRATOR_TOL * scale:
                n_int += 1
            elif p < 0:
                taus.append(-1.0 / p)
            else:
                raise IdentificationError(f"half_rule: plant pole s = {p:.4g} is unstable")
    if n_int > 1:
        raise IdentificationError(f"half_rule: plant has {n_int} integrators; at most 1 is supported")
    for zr in zeros:
        if abs(zr.imag) > _REAL_TOL * max(1.0, abs(zr)):
            raise IdentificationError(f"half_rule: plant has complex zeros ({zr:.4g})")
        zr = zr.real
        if discrete:
            if zr < 0:
                continue  # sampling zero
            if abs(zr) <= 1e-12:
                theta -= dt
            elif zr > 1:
                theta += dt / math.log(zr)
            else:
                raise IdentificationError(f"half_rule: plant zero z = {zr:.4g} is a left-half-plane "
                                          "zero; give the FOPDT parameters instead")
        else:
            if zr > 0:
                theta += 1.0 / zr
            else:
                raise IdentificationError(f"half_rule: plant zero s = {zr:.4g} is a left-half-plane "
                                          "zero; give the FOPDT parameters instead")
    if discrete:
        theta += dt / 2
    taus.sort(reverse=True)
    # gain: static, or velocity gain with the integrator removed
    if n_int:
        den_red = np.polydiv(den, [1.0, -1.0] if discrete else [1.0, 0.0])[0]
        pt = 1.0 if discrete else 0.0
        k = float(np.polyval(num, pt) / np.polyval(den_red, pt)) / (dt if discrete else 1.0)
    else:
        pt = 1.0 if discrete else 0.0
        k = float(np.polyval(num, pt) / np.polyval(den, pt))
    kept = taus[:order - n_int]  # an integrator is the first retained (infinite) time constant
    rest = taus[len(kept):]
    if rest:
        theta += rest[0] / 2
        if kept:
            kept[-1] += rest[0] / 2
        theta += sum(rest[1:])
    theta = max(theta, 0.0)
    rule = f"half rule (Skogestad 2003), order {order}"
    if n_int:
        return FopdtModel(k=k, tau=math.inf, theta=theta, tau2=kept[0] if kept else 0.0,
                          integrating=True, rule=rule)
    if not kept:
        raise IdentificationError("half_rule: plant has no time constant (a static gain)")
    return FopdtModel(k=k, tau=kept[0], theta=theta, tau2=kept[1] if len(kept) > 1 else 0.0,
                      rule=rule)


def _as_model(plant, order, delay):
    if isinstance(plant, FopdtModel):
        return plant
    return half_rule(plant, order=order, delay=delay)


def simc(plant, *, tau_c: float | None = None, structure: str = "pi", delay: float = 0.0,
         n_filter: float = DEFAULT_N_FILTER) -> PidGains:
    """SIMC rules (Skogestad 2003, Table 1), in parallel form.

    FOPDT ``k e^{−θs}/(τ s + 1)``: ``Kc = τ/(k (τc + θ))``, ``τI = min(τ, 4 (τc + θ))``.
    Integrating ``k e^{−θs}/s``: ``Kc = 1/(k (τc + θ))``, ``τI = 4 (τc + θ)``.
    With ``structure="pid"`` and a second time constant ``τ2`` (SOPDT, or integrating with lag)
    the series derivative ``τD = τ2`` is added and the series PID ``Kc (1 + 1/(τI s))(τD s + 1)``
    converted to parallel gains (``kp = Kc (1 + τD/τI)``, ``ki = Kc/τI``, ``kd = Kc τD``);
    without ``τ2`` the rule is a PI.

    Parameters
    ----------
    plant : FopdtModel or control.LTI
        Model, or a plant reduced by :func:`half_rule` (order 2 for ``"pid"``).
    tau_c : float, optional
        Desired closed-loop time constant, s (default ``θ``, Skogestad's tight-control choice).
    structure : {"pi", "pid"}
    delay : float
        Extra dead time of an LTI plant, s.
    n_filter : float
        Derivative filter ``tf = τD'/n_filter`` (parallel derivative time).

    Returns
    -------
    PidGains
    """
    structure = _structure(structure)
    m = _as_model(plant, 2 if structure == "pid" else 1, delay)
    tc = m.theta if tau_c is None else float(tau_c)
    if not (math.isfinite(tc) and tc > 0):
        raise ConfigError(f"simc: tau_c must be > 0 s (default theta, which is {m.theta}), got {tau_c}")
    if m.integrating:
        kc = 1.0 / (m.k * (tc + m.theta))
        ti = 4.0 * (tc + m.theta)
    else:
        kc = m.tau / (m.k * (tc + m.theta))
        ti = min(m.tau, 4.0 * (tc + m.theta))
    tdser = m.tau2 if structure == "pid" else 0.0
    kp = kc * (1.0 + tdser / ti)
    ki = kc / ti
    kd = kc * tdser
    tf = (kd / kp) / n_filter if kd else 0.0
    return PidGains(kp=kp, ki=ki, kd=kd, tf=tf)


def amigo(plant, *, structure: str = "pi", delay: float = 0.0,
          n_filter: float = DEFAULT_N_FILTER) -> PidGains:
    """AMIGO rules (Åström & Hägglund 2006, §7.6 – 7.7) for FOTD ``K e^{−Ls}/(T s + 1)``.

    PI: ``K kp = 0.15 + (0.35 − L T/(L + T)²) T/L``, ``Ti = 0.35 L + 13 L T²/(T² + 12 L T + 7 L²)``.
    PID: ``K kp = 0.2 + 0.45 T/L``, ``Ti = (0.4 L + 0.8 T) L/(L + 0.1 T)``,
    ``Td = 0.5 L T/(0.3 L + T)``. Integrating ``Kv e^{−Ls}/s``: PI ``kp = 0.35/(Kv L)``,
    ``Ti = 13.4 L``; PID ``kp = 0.45/(Kv L)``, ``Ti = 8 L``, ``Td = 0.5 L``.
    Set-point weights are left at the :class:`PidGains` defaults.

    Parameters
    ----------
    plant : FopdtModel or control.LTI
        FOTD model, or a plant reduced by :func:`half_rule` (order 1).
    structure : {"pi", "pid"}
    delay : float
        Extra dead time of an LTI plant, s.
    n_filter : float
        Derivative filter ``tf = Td/n_filter``.

    Returns
    -------
    PidGains
    """
    structure = _structure(structure)
    m = _as_model(plant, 1, delay)
    L = m.theta
    if L <= 0:
        raise IdentificationError("amigo: the rules need a positive delay L (theta), got 0")
    if m.integrating:
        if structure == "pi":
            kp, ti, td = 0.35 / (m.k * L), 13.4 * L, 0.0
        else:
            kp, ti, td = 0.45 / (m.k * L), 8.0 * L, 0.5 * L
    else:
        K, T = m.k, m.tau
        if structure == "pi":
            kp = 0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L)
            ti = 0.35 * L + 13.0 * L * T**2 / (T**2 + 12.0 * L * T + 7.0 * L**2)
            td = 0.0
        else:
            kp = (0.2 + 0.45 * T / L) / K
            ti = (0.4 * L + 0.8 * T) / (L + 0.1 * T) * L
            td = 0.5 * L * T / (0.3 * L + T)
    return PidGains(kp=kp, ki=kp / ti, kd=kp * td, tf=td / n_filter if td else 0.0)


def _structure(structure):
    if structure not in ("pi", "pid"):
        raise ConfigError(f"structure must be 'pi' or 'pid', got {structure!r}")
    return structure


# ------------------------------------------------------------------------------ analysis
@dataclass(frozen=True)
class PlantMargins:
    """Achieved peaks of one loop on the evaluation grid.

    Attributes
    ----------
    ms, mt, ks : float
        ``max |S|``, ``max |T|``, ``max |K S|`` (actuator units per sensor unit).
    stable : bool
        Every closed-loop pole strictly inside the unit circle.
    spectral_radius : float
        Largest closed-loop pole modulus.
    """

    ms: float
    mt: float
    ks: float
    stable: bool
    spectral_radius: float


def loop_margins(plant, gains: PidGains, dt: float, w=None) -> PlantMargins:
    """Peaks of ``S``, ``T`` and ``K S`` of the sampled loop ``plant`` with ``gains``.

    Parameters
    ----------
    plant : control.LTI
        SISO discrete plant, sample time ``dt``.
    gains : PidGains
    dt : float
        Sample time, s.
    w : array_like, optional
        Frequencies, rad/s (default a dense grid up to the Nyquist frequency).

    Returns
    -------
    PlantMargins
    """
    _check_plants([plant], dt)
    w = _eval_grid(_default_grid([plant], dt)) if w is None else np.asarray(w, float)
    p = _response(plant, w, dt)
    cw = _basis(w, dt, gains.tf) @ np.array([gains.kp, gains.ki, gains.kd])
    return _margins(plant, p, cw, gains, dt)


def _margins(plant, p, cw, gains, dt):
    loop = p * cw
    s = 1.0 / (1.0 + loop)
    rho = _closed_loop_radius(_ss_matrices(plant), gains, dt)
    return PlantMargins(ms=float(np.max(np.abs(s))), mt=float(np.max(np.abs(loop * s))),
                        ks=float(np.max(np.abs(cw * s))), stable=bool(rho < 1.0),
                        spectral_radius=float(rho))


def _closed_loop_radius(mats, gains, dt):
    """Largest closed-loop pole modulus of a plant with ``gains`` (``u = C(z)(r − y)``).

    Eigenvalues of the closed-loop state matrix of the plant's realization and the
    controller's :meth:`PidGains.discrete_2dof` (its ``y`` column), with the plant's
    feedthrough solved out of the algebraic loop.
    """
    ap, bp, cp_, dp = mats  # from _ss_matrices(plant)
    k = gains.discrete_2dof(dt)
    ac, bc, cc, dc = k.A, k.B[:, 1:2], k.C, float(k.D[0, 1])
    m = 1.0 - dc * dp
    if abs(m) < 1e-12:
        return math.inf  # 1 + C(∞) P(∞) = 0: the loop is not well posed
    m = 1.0 / m
    top = np.hstack([ap + m * dc * bp @ cp_, m * bp @ cc])
    bot = np.hstack([bc @ cp_ * (1.0 + dp * m * dc), ac + m * dp * bc @ cc])
    acl = np.vstack([top, bot])
    return float(np.max(np.abs(np.linalg.eigvals(acl))))


def _response(plant, w, dt):
    """``P(e^{jω dt})`` of a SISO discrete plant, shape (len(w),), complex.

    State-space plants by one batched linear solve ``C (zI − A)⁻¹ B + D`` (python-control
    evaluates point by point); transfer functions by python-control.
    """
    z = np.exp(1j * np.asarray(w, float) * dt)
    if isinstance(plant, control.TransferFunction):
        return np.asarray(plant(z), complex).reshape(-1)
    a, b, c, d = _ss_matrices(plant)
    n = a.shape[0]
    if n == 0:
        return np.full(z.shape, d, complex)
    m = z[:, None, None] * np.eye(n) - a
    x = np.linalg.solve(m, np.broadcast_to(b, (z.size, n, 1)))
    return (c @ x)[:, 0, 0] + d


def _ss_matrices(plant):
    """``(A, B, C, D)`` of a SISO plant, shapes (n, n), (n, 1), (1, n) and a float."""
    ss = control.ss(plant)
    n = ss.nstates
    return (np.asarray(ss.A, float).reshape(n, n), np.asarray(ss.B, float).reshape(n, 1),
            np.asarray(ss.C, float).reshape(1, n), float(np.asarray(ss.D).item()))


# ------------------------------------------------------------------------------ tuner
@dataclass(frozen=True)
class PidIterate:
    """One accepted iterate of the convex-concave procedure.

    Attributes
    ----------
    iteration : int
    tf : float
        Derivative filter time constant of this run, s.
    kp, ki, kd : float
    objective : float
        ``ki`` (``objective="ki"``) or the load-step IAE (``"iae_load"``, sensor units · s).
    """

    iteration: int
    tf: float
    kp: float
    ki: float
    kd: float
    objective: float


@dataclass(frozen=True)
class PidDesign:
    """Result of :func:`tune_pid`.

    Attributes
    ----------
    gains : PidGains or None
        Best gains found (``None`` when no feasible start exists).
    status : str
        ``"converged"``, ``"max_iter"`` (feasible, not converged), ``"stalled"`` (feasible; the
        next iterate broke a constraint beyond solver tolerance), ``"infeasible"`` (no
        stabilizing gains meeting the constraints were found), ``"unstable"`` (the frequency
        constraints hold but a closed loop is unstable; the grid misses the instability) or
        ``"solver_error"``.
    reason : str
        One sentence explaining the status.
    objective : str
        ``"ki"`` or ``"iae_load"``.
    margins : tuple of PlantMargins
        Per plant (input order), on the evaluation grid (denser than the design grid).
    history : tuple of PidIterate
        Every accepted iterate of every ``tf`` tried.
    start : PidGains or None
        The feasible start of the best run (SIMC, shrunk until feasible).
    targets : dict
        ``{ms, mt, noise_to_control}``.
    w : ndarray
        Design grid, rad/s.
    iterations : int
        Convex programs solved.
    solve_time_s : float
    """

    gains: PidGains | None
    status: str
    reason: str
    objective: str
    margins: tuple
    history: tuple
    start: PidGains | None
    targets: dict
    w: np.ndarray = field(repr=False)
    iterations: int = 0
    solve_time_s: float = 0.0

    @property
    def ms(self) -> float:
        """Worst ``max |S|`` over the plants."""
        return max(m.ms for m in self.margins) if self.margins else math.nan

    @property
    def mt(self) -> float:
        """Worst ``max |T|`` over the plants."""
        return max(m.mt for m in self.margins) if self.margins else math.nan

    @property
    def ks(self) -> float:
        """Worst ``max |K S|`` over the plants."""
        return max(m.ks for m in self.margins) if self.margins else math.nan

    def section(self, anti_windup: str = "conditional", tracking_time_s: float | None = None) -> dict:
        """The ``gains.json`` ``pid`` section: ``{kp, ki, kd, tf, b, c, anti_windup, status, …}``.

        Parameters
        ----------
        anti_windup : {"conditional", "back_calculation", "none"}
            Method of :func:`pid_step`.
        tracking_time_s : float, optional
            Back-calculation tracking time, s (default :func:`default_tracking_time`).

        Returns
        -------
        dict
            Gains (:class:`PidGains` units), ``anti_windup``, ``tracking_time_s`` (back-
            calculation only, else ``None``), ``status``, ``reason``, ``objective``,
            ``targets`` and ``achieved.{ms, mt, ks}`` (worst over the plants).
        """
        if self.gains is None:
            raise ConfigError(f"PidDesign.section: no gains to deploy (status {self.status!r})")
        if anti_windup not in ANTI_WINDUP:
            raise ConfigError(f"anti_windup must be one of {sorted(ANTI_WINDUP)}, got {anti_windup!r}")
        tt = None
        if anti_windup == "back_calculation":
            tt = default_tracking_time(self.gains) if tracking_time_s is None \
                else _positive(tracking_time_s, "tracking_time_s")
        return {**self.gains.to_dict(), "anti_windup": anti_windup, "tracking_time_s": tt,
                "status": self.status, "reason": self.reason, "objective": self.objective,
                "targets": dict(self.targets),
                "achieved": {"ms": self.ms, "mt": self.mt, "ks": self.ks}}


def _siso(plant, name):
    if not isinstance(plant, control.LTI):
        raise ConfigError(f"{name} must be a python-control system, got {type(plant).__name__}")
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise DimensionError(f"{name} must be SISO, got {plant.noutputs} outputs x {plant.ninputs} inputs")


def _check_plants(plants, dt):
    if isinstance(plants, control.LTI):
        plants = [plants]
    plants = list(plants)
    if not plants:
        raise ConfigError("plants: expected at least one plant")
    for i, p in enumerate(plants):
        _siso(p, f"plants[{i}]")
        if p.dt is None or p.dt is True or p.dt is False or float(p.dt) == 0.0:
            raise ConfigError(f"plants[{i}]: expected a discrete system with sample time dt = {dt} s, "
                              f"got dt = {p.dt}")
        if abs(float(p.dt) - dt) > 1e-9 * dt:
            raise ConfigError(f"plants[{i}]: sample time {p.dt} s differs from dt = {dt} s")
    return plants


def _gain_scales(x):
    """Magnitudes of ``(kp, ki, kd)`` for conditioning and the trust region, from ``x``.

    ``kp`` sets the level; ``ki`` and ``kd`` are compared with it through ``Ti = kp/ki``
    (units differ per gain), each at least its own magnitude.
    """
    ti = abs(x[0] / x[1]) if x[1] else 1.0
    ti = ti if ti > 0 else 1.0
    base = abs(x[0]) + abs(x[1]) * ti
    return np.maximum(np.maximum([base, base / ti, base * ti], np.abs(x)), 1e-300)


def _default_grid(plants, dt, n=400):
    """Log grid from well below the slowest plant dynamics to the Nyquist frequency, rad/s."""
    wn = math.pi / dt
    slow = wn
    for p in plants:
        for z in np.atleast_1d(p.poles()):
            if abs(z) > 1e-9 and abs(z - 1) > _INTEGRATOR_TOL:
                slow = min(slow, abs(np.log(z)) / dt)
    lo = min(wn * 1e-4, 0.05 * slow)
    return np.geomspace(lo, wn, n)


def _eval_grid(w):
    """Four times denser grid over the same range, including the design points."""
    dense = np.geomspace(w[0], w[-1], 4 * len(w))
    return np.unique(np.concatenate([w, dense]))


def _constraint_rows(P, Phi, x0, ms, mt, ks):
    """Tangent half-planes (and cone data) of the constraints at ``x0``.

    Returns ``(A, b)`` with ``A x >= b`` for the S and T constraints, and ``(Aks, bks)`` with
    ``|Phi x| <= ks (bks + Aks x)`` when ``ks`` is given (else ``None``), stacked over plants.
    """
    rows, rhs, ka, kb = [], [], [], []
    for p in P:
        G = p[:, None] * Phi  # L = G @ x
        L0 = G @ x0
        z0 = 1.0 + L0
        u = np.conj(z0) / np.abs(z0)
        rows.append((u[:, None] * G).real)
        rhs.append(1.0 / ms - u.real)
        if mt is not None:
            cT = -mt**2 / (mt**2 - 1.0)
            rT = mt / (mt**2 - 1.0)
            v = np.conj(L0 - cT) / np.abs(L0 - cT)
            rows.append((v[:, None] * G).real)
            rhs.append(rT + (v * cT).real)
        if ks is not None:
            ka.append((u[:, None] * G).real)
            kb.append(u.real)
    A, b = np.vstack(rows), np.concatenate(rhs)
    if ks is None:
        return A, b, None
    return A, b, (np.vstack(ka), np.concatenate(kb))


def _violation(P, Phi, x, ms, mt, ks):
    """Largest relative constraint violation of ``x`` on the grid (<= 0: feasible)."""
    cw = Phi @ x
    worst = -math.inf
    for p in P:
        loop = p * cw
        r = np.abs(1.0 + loop)
        if ms is not None:
            worst = max(worst, float(np.max(1.0 / ms - r) * ms))
        if mt is not None:
            worst = max(worst, float(np.max(np.abs(loop) - mt * r) / mt))
        if ks is not None:
            worst = max(worst, float(np.max(np.abs(cw) - ks * r) / ks))
    return worst


def _iae_data(plants, dt, tf, x0, horizon):
    """Load-step (unit step at the plant input) error at ``x0`` and its gain sensitivities.

    ``e = −P S d``; ``∂e/∂x_i = P S² C_i d`` (``C_i`` the i-th basis term of the controller),
    by difference equations (``scipy.signal.lfilter``) of the closed-loop polynomials.

    Returns
    -------
    e : ndarray, shape (n_plants, horizon)
    jac : ndarray, shape (n_plants, horizon, 3)
    """
    from scipy.signal import lfilter

    d1 = np.array([1.0, -1.0])
    d2 = np.array([tf + dt, -tf])
    dc = np.polymul(d1, d2)  # common controller denominator
    terms = [dc, np.polyadd([0.0], dt * d2), np.polymul(d1, d1)]  # numerators of C_i
    nc = sum(xi * t for xi, t in zip(x0, [_pad(t, 3) for t in terms], strict=True))
    d = np.ones(horizon)
    es, js = [], []
    for p in plants:
        tfp = control.tf(p)
        npl = np.atleast_1d(np.asarray(tfp.num[0][0], float))
        dpl = np.atleast_1d(np.asarray(tfp.den[0][0], float))
        cl = np.polyadd(np.polymul(dpl, dc), np.polymul(npl, nc))  # characteristic polynomial
        n = len(cl)
        ps_num = _pad(np.polymul(npl, dc), n)
        y = lfilter(ps_num, cl, d)  # P S d
        jac = [lfilter(_pad(np.polymul(dpl, t), n), cl, y) for t in terms]  # S C_i (P S d)
        es.append(-y)
        js.append(np.stack(jac, axis=1))
    return np.asarray(es), np.asarray(js)


def _pad(poly, n):
    """Left-pad a descending-power polynomial to length ``n`` (so lfilter reads it in z⁻¹)."""
    poly = np.atleast_1d(np.asarray(poly, float))
    return np.concatenate([np.zeros(n - len(poly)), poly])


def tune_pid(plants, *, dt: float, ms: float = 1.4, mt: float | None = 1.4,
             objective: str = "ki", noise_to_control: float | None = None,
             noise_from_rad_s: float = 0.0, w=None, start: PidGains | None = None,
             tf=None, structure: str = "pid", max_iter: int = 60,
             iae_horizon_s: float | None = None, solver: str = "CLARABEL") -> PidDesign:
    """Robust PID(F) for a set of plants by the convex-concave procedure (Hast et al. 2013).

    Parameters
    ----------
    plants : sequence of control.LTI
        SISO discrete plants (polytope vertices and interior check plants), sample time ``dt``,
        input in actuator units and output in sensor units (deviations).
    dt : float
        Controller sample time, s.
    ms : float
        Bound on ``|S|`` (``> 1``) for every plant and grid frequency.
    mt : float or None
        Bound on ``|T|`` (``> 1``); ``None``: no bound.
    objective : {"ki", "iae_load"}
        Maximize the integral gain (the integrated error of a load step is ``1/ki``), or
        minimize the worst IAE of a unit load step at the plant input over the plants: the
        ``ki`` design first, then from it steps that linearize the error trajectories (a step
        is accepted only when the true IAE decreases, the trust region halves otherwise).
    noise_to_control : float, optional
        Bound on ``|K S|`` (actuator units per sensor unit) for frequencies ``>=
        noise_from_rad_s``.
    noise_from_rad_s : float
        Lower edge of the band of the noise-to-control bound, rad/s.
    w : array_like, optional
        Design frequency grid, rad/s, in ``(0, π/dt]`` (default 400 log-spaced points from well
        below the slowest plant pole to the Nyquist frequency).
    start : PidGains, optional
        Initial gains (default: SIMC on each plant's half-rule model, the smallest ``ki`` of the
        plants; a start that violates the constraints is slowed, ``kp, kd / a``, ``ki / a²``,
        until it meets them).
    tf : float or sequence of float, optional
        Derivative filter time constant(s), s, held fixed in a run; with several values one run
        per value and the best is kept (default: the start's ``tf`` when it has derivative
        action, else ``2 dt`` and ``8 dt``; unused by a PI).
    structure : {"pid", "pi"}
        ``"pi"`` holds ``kd = 0``.
    max_iter : int
        Convex programs per run.
    iae_horizon_s : float, optional
        Simulation horizon of ``"iae_load"``, s (default 40 integral times of the ``ki``
        design, at most 4000 samples; at most 20000 samples).
    solver : str
        cvxpy solver name.

    Returns
    -------
    PidDesign
    """
    args = dict(dt=dt, ms=ms, mt=mt, noise_to_control=noise_to_control,
                noise_from_rad_s=noise_from_rad_s, w=w, structure=structure, max_iter=max_iter,
                iae_horizon_s=iae_horizon_s, solver=solver)
    if objective != "iae_load":
        return _tune_pid(plants, objective=objective, start=start, tf=tf, **args)
    # stage 1: maximal ki (robust from any start); stage 2: the IAE from its feasible result,
    # whose integral time also sets the default simulation horizon
    first = _tune_pid(plants, objective="ki", start=start, tf=tf, **args)
    if first.gains is None or first.status in ("unstable", "solver_error"):
        return replace(first, objective="iae_load", reason=f"ki stage: {first.reason}")
    second = _tune_pid(plants, objective="iae_load", start=first.gains, tf=first.gains.tf, **args)
    if second.gains is None:  # pragma: no cover - the ki result is feasible by construction
        return replace(first, objective="iae_load", reason=f"iae stage: {second.reason}")
    return replace(second, history=first.history + second.history, start=first.start,
                   iterations=first.iterations + second.iterations,
                   solve_time_s=first.solve_time_s + second.solve_time_s,
                   reason=f"{second.reason} (from the ki design: {first.reason})")


def _tune_pid(plants, *, dt, ms, mt, objective, noise_to_control, noise_from_rad_s, w, start,
              tf, structure, max_iter, iae_horizon_s, solver) -> PidDesign:
    """One convex-concave run per ``tf`` for one objective (:func:`tune_pid` has the contract)."""
    import cvxpy as cp

    t_start = time.perf_counter()
    dt = _positive(dt, "dt")
    plants = _check_plants(plants, dt)
    ms = _positive(ms, "ms")
    if ms <= 1:
        raise ConfigError(f"ms must be > 1, got {ms}")
    if mt is not None:
        mt = _positive(mt, "mt")
        if mt <= 1:
            raise ConfigError(f"mt must be > 1 (or None), got {mt}")
    if objective not in ("ki", "iae_load"):
        raise ConfigError(f"objective must be 'ki' or 'iae_load', got {objective!r}")
    if noise_to_control is not None:
        noise_to_control = _positive(noise_to_control, "noise_to_control")
    structure = _structure(structure)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise ConfigError(f"max_iter must be a positive integer, got {max_iter!r}")
    if w is None:
        w = _default_grid(plants, dt)
    else:
        w = np.sort(np.asarray(w, dtype=float).reshape(-1))
        if w.size < 2 or not np.all(np.isfinite(w)) or w[0] <= 0 or w[-1] > math.pi / dt * (1 + 1e-12):
            raise ConfigError(f"w must hold >= 2 frequencies in (0, pi/dt = {math.pi / dt:.6g}] rad/s")
    if isinstance(noise_from_rad_s, bool) or not isinstance(noise_from_rad_s, int | float | np.floating) \
            or not (0 <= noise_from_rad_s <= w[-1]):
        raise ConfigError(f"noise_from_rad_s must be in [0, {w[-1]:.6g}] rad/s (the grid), "
                          f"got {noise_from_rad_s!r}")
    if iae_horizon_s is not None:
        iae_horizon_s = _positive(iae_horizon_s, "iae_horizon_s")
        if iae_horizon_s / dt > _IAE_MAX_SAMPLES:
            raise ConfigError(f"iae_horizon_s must be at most {_IAE_MAX_SAMPLES} samples "
                              f"({_IAE_MAX_SAMPLES * dt:.6g} s), got {iae_horizon_s} s")
    targets = {"ms": ms, "mt": mt, "noise_to_control": noise_to_control}

    if start is None:
        cands = []
        for p in plants:
            try:
                cands.append(simc(p, structure=structure))
            except IdentificationError:
                continue
        if cands:
            start = min(cands, key=lambda g: abs(g.ki))
            start_rule = "SIMC"
        else:  # no plant fits the half rule: a slow integral start, slowed until feasible
            k0 = complex(_response(plants[0], w[:1], dt)[0])
            # sign of the static gain, or of the velocity gain of an integrating plant
            sgn = np.sign(k0.real) if abs(k0.real) >= abs(k0.imag) else np.sign(-k0.imag)
            kp0 = 0.3 / abs(k0) * (sgn or 1.0)
            start = PidGains(kp=kp0, ki=kp0 * w[0] * 10, kd=0.0, tf=0.0)
            start_rule = "slow PI"
    else:
        if not isinstance(start, PidGains):
            raise ConfigError(f"start must be PidGains, got {type(start).__name__}")
        start_rule = "given"
    if structure == "pi":
        start = PidGains(start.kp, start.ki, 0.0, start.tf, start.b, start.c)
    if start.ki == 0:
        raise ConfigError("start: ki must be non-zero (the tuner maximizes integral action)")
    sign = 1.0 if start.ki > 0 else -1.0

    if tf is None:
        tfs = [start.tf] if (start.kd != 0 and start.tf > 0) else ([0.0] if structure == "pi"
                                                                     else [2 * dt, 8 * dt])
    else:
        tfs = [float(v) for v in np.atleast_1d(tf)]
        if not tfs or any(not math.isfinite(v) or v < 0 for v in tfs):
            raise ConfigError(f"tf must be >= 0 s (a number or a sequence), got {tf!r}")

    P = [_response(p, w, dt) for p in plants]
    mats = [_ss_matrices(p) for p in plants]
    ks_mask = w >= noise_from_rad_s
    history, n_solves = [], 0
    best = None  # (objective value to maximize, gains, status, reason, start)
    for tfv in tfs:
        Phi = _basis(w, dt, tfv)
        x = np.array([start.kp, start.ki, 0.0 if structure == "pi" else start.kd])

        def feasible(xx, Phi=Phi, tfv=tfv):
            if _violation(P, Phi, xx, ms, mt, None) > _FEAS_TOL:
                return False
            if noise_to_control is not None and _violation(
                    [p[ks_mask] for p in P], Phi[ks_mask], xx, None, None,
                    noise_to_control) > _FEAS_TOL:
                return False
            g = PidGains(kp=float(xx[0]), ki=float(xx[1]), kd=float(xx[2]), tf=tfv)
            return all(_closed_loop_radius(m, g, dt) < 1.0 for m in mats)

        ok = False
        for _ in range(_MAX_SHRINK):
            if feasible(x):
                ok = True
                break
            x = np.array([x[0] / _SHRINK, x[1] / _SHRINK**2, x[2] / _SHRINK])
        if not ok:
            if best is None:
                best = (-math.inf, None, "infeasible",
                        f"no stabilizing {start_rule} start slowed by up to {_SHRINK}^{_MAX_SHRINK} "
                        f"meets |S| <= {ms}, |T| <= {mt} and the noise bound on the grid", None)
            continue
        run_start = PidGains(kp=float(x[0]), ki=float(x[1]), kd=float(x[2]), tf=tfv)
        # the program is in y = x / scale (scale from the current iterate, for conditioning);
        # every parameter matrix carries diag(scale), which keeps the problem DPP
        yv = cp.Variable(3)
        m_rows = len(plants) * len(w) * (2 if mt is not None else 1)
        A_par = cp.Parameter((m_rows, 3))
        b_par = cp.Parameter(m_rows)
        lo_par = cp.Parameter(3)
        hi_par = cp.Parameter(3)
        cons = [A_par @ yv >= b_par, yv >= lo_par, yv <= hi_par,
                sign * yv[0] >= 0, sign * yv[1] >= 0, sign * yv[2] >= 0]
        if structure == "pi":
            cons.append(yv[2] == 0)
        if noise_to_control is not None:
            # |C(x)| <= t (one cone per frequency, C does not depend on the plant) and
            # t <= limit * (tangent of |1 + L_p|) for every plant p
            Phk = Phi[ks_mask]
            nf = int(ks_mask.sum())
            tk = cp.Variable(nf)
            Ak_par = [cp.Parameter((nf, 3)) for _ in plants]
            bk_par = [cp.Parameter(nf) for _ in plants]
            Cr_par, Ci_par = cp.Parameter((nf, 3)), cp.Parameter((nf, 3))
            cons.append(cp.norm(cp.vstack([Cr_par @ yv, Ci_par @ yv]), 2, axis=0) <= tk)
            cons += [noise_to_control * (bk_par[i] + Ak_par[i] @ yv) >= tk for i in range(len(plants))]
        n_h = 0  # samples of the load-step simulation (iae_load)
        if objective == "ki":
            prob = cp.Problem(cp.Maximize(sign * yv[1]), cons)  # scale[1] > 0: same argmax
        else:
            if iae_horizon_s is None:
                n_h = min(int(round(40.0 * abs(x[0] / x[1]) / dt)), _IAE_DEFAULT_SAMPLES)
            else:
                n_h = int(round(iae_horizon_s / dt))
            n_h = max(n_h, 10)
            e_par = cp.Parameter((len(plants), n_h))  # e(x0) - J x0
            J_par = [cp.Parameter((n_h, 3)) for _ in plants]
            iae_k = [dt * cp.norm1(e_par[i] + J_par[i] @ yv) for i in range(len(plants))]
            prob = cp.Problem(cp.Minimize(cp.maximum(*iae_k) if len(iae_k) > 1 else iae_k[0]), cons)

        def true_obj(xx, tfv=tfv, n_h=n_h):
            if objective == "ki":
                return sign * float(xx[1])
            e, _ = _iae_data(plants, dt, tfv, xx, n_h)
            return -float(np.max(np.sum(np.abs(e), axis=1) * dt))

        val = true_obj(x)
        history.append(PidIterate(0, tfv, float(x[0]), float(x[1]), float(x[2]), abs(val)))
        status, reason = "max_iter", f"{max_iter} iterations without convergence"
        trust = _TRUST if objective == "ki" else _IAE_TRUST
        for it in range(1, max_iter + 1):
            scale = _gain_scales(x)
            A, b, _ = _constraint_rows(P, Phi, x, ms, mt, None)
            A = A * scale
            nrm = np.maximum(np.linalg.norm(A, axis=1), 1e-300)  # unit rows: same half-planes
            A_par.value, b_par.value = A / nrm[:, None], b / nrm
            if noise_to_control is not None:
                _, _, (Ak, bk) = _constraint_rows([p[ks_mask] for p in P], Phk, x, ms, None,
                                                  noise_to_control)
                for i in range(len(plants)):
                    Ak_par[i].value = Ak[i * nf:(i + 1) * nf] * scale
                    bk_par[i].value = bk[i * nf:(i + 1) * nf]
                Cr_par.value, Ci_par.value = Phk.real * scale, Phk.imag * scale
            lo_par.value, hi_par.value = x / scale - trust, x / scale + trust
            if objective == "iae_load":
                e, J = _iae_data(plants, dt, tfv, x, n_h)
                e_par.value = e - J @ x
                for i in range(len(plants)):
                    J_par[i].value = J[i] * scale
            try:
                # the program is re-parameterized every iteration with ~10^4 parameter entries:
                # DPP compilation would cost more than it saves (cvxpy warns); plain re-compilation
                prob.solve(solver=solver, ignore_dpp=True)
            except cp.SolverError as exc:
                status, reason = "solver_error", f"{solver} failed at iteration {it}: {exc}"
                break
            n_solves += 1
            if prob.status not in cp.settings.SOLUTION_PRESENT or yv.value is None:
                status, reason = "solver_error", f"{solver} returned {prob.status} at iteration {it}"
                break
            xn = scale * np.asarray(yv.value, float)
            if structure == "pi":
                xn[2] = 0.0
            if not feasible(xn):
                # the tangent constraints imply the true ones up to solver accuracy; a point
                # that fails (solver tolerance, or instability between grid points) ends the run
                status, reason = "stalled", (f"stopped at iteration {it}: the next iterate "
                                             "violates a constraint beyond solver tolerance")
                break
            vn = true_obj(xn)
            if vn < val:
                if objective == "iae_load":  # the linearized IAE misled: shrink the step
                    trust /= 2.0
                    if trust >= _IAE_TRUST_MIN:
                        continue
                    status, reason = "converged", f"trust region collapsed at iteration {it}"
                    break
                # ki: the previous iterate was optimal for this program up to solver accuracy
                status, reason = "converged", (f"no improvement beyond solver accuracy at "
                                               f"iteration {it}")
                break
            improve = vn - val
            x, val = xn, vn
            history.append(PidIterate(it, tfv, float(x[0]), float(x[1]), float(x[2]), abs(val)))
            if improve <= _CONVERGE_RTOL * max(abs(val), 1e-300):
                status, reason = "converged", (f"objective changed by less than {_CONVERGE_RTOL:g} "
                                               f"(relative) at iteration {it}")
                break
        if best is None or best[1] is None or val > best[0]:
            best = (val, PidGains(kp=float(x[0]), ki=float(x[1]), kd=float(x[2]), tf=tfv,
                                  b=start.b, c=start.c), status, reason, run_start)

    _, gains, status, reason, run_start = best
    margins = ()
    if gains is not None:
        we = _eval_grid(w)
        cw = _basis(we, dt, gains.tf) @ np.array([gains.kp, gains.ki, gains.kd])
        margins = tuple(_margins(p, _response(p, we, dt), cw, gains, dt) for p in plants)
        if not all(m.stable for m in margins):
            bad = [i for i, m in enumerate(margins) if not m.stable]
            status, reason = "unstable", f"closed loop unstable with plants {bad}"
        elif len(tfs) > 1:
            reason += f"; best of tf in {[round(v, 6) for v in tfs]} s"
    return PidDesign(gains=gains, status=status, reason=reason, objective=objective,
                     margins=margins, history=tuple(history), start=run_start, targets=targets,
                     w=w, iterations=n_solves, solve_time_s=time.perf_counter() - t_start)
