"""Plant-aware defaults: every key of the configuration the user did not set is derived from the
identified models and the recordings, and written to the artifacts with the rule that produced
it.

Nothing here knows about a particular machine: the numbers come from the models' poles, zeros,
dead times and gains, the recordings' ranges and noise, and the controller's sample time. The
bundled stabilized-platform example sets the thesis's numbers in its own config.

The rules, in one place (each one is also the ``rule`` text written to ``validation.json``
``derived``):

* **signals** — actuator limits: the recorded input range; operating point: the median over the
  recordings of the identified equilibrium; sensor range: the recorded range widened by one span
  on each side, or to half a span beyond the steady state the actuator reaches when closer, at
  least a quarter span (:func:`sensor_range`); normalization: half the actuator range and half
  the recorded output span; noise: the median ARX residual standard deviation.
* **target loop speed** — half the *actuator-authority bandwidth*: the highest frequency at
  which ``|G(jw)| x headroom`` still cancels an output disturbance of the validation size on
  every payload (Skogestad & Postlethwaite, sec. 5.11); raised to 1.5 x an unstable pole;
  capped by the sampling (``0.2/dt``), the dead time (``0.25/tau``), a right-half-plane zero
  (``0.25 z``) and at half of every lightly damped mode (damping < 0.2) above it (a structural
  resonance: the loop stays below it).
* **region** — decay ``alpha`` = the target speed, or ``0.8 zeta w`` of the slowest structural
  resonance when that is smaller (the region does not force its active damping), raised to
  ``ln(50)/T`` when ``[requirements]`` asks for a settling time T; ``min_damping = min(0.5,
  0.8 zeta_min)``; disk radius ``max(10 x target, 1.5 x fastest pole)`` capped at ``0.8 pi/dt``
  (continuous domain; none in the discrete domain).
* **observer** — twice the target speed (at most ``0.3/dt``), the controller's damping.
* **tuning** (pipeline) — effort weight, observer and loop speed factors tried in order until the
  deployed loop is proved and the loop requirements hold; an infeasible derived region backs
  off to 0.8 x the largest feasible value the diagnostics verify.
* **RFL** poles ``-target x [1, 1.25, 1.5]`` (the first r), chain-fit band ``[target/5,
  5 x target]``, HOSM Lipschitz constant ``|b0| u_half (2 alpha)^2``.
* **scenarios** (after the synthesis, from the deployed loop's slowest decay sigma and its
  bandwidth) — an output step of the disturbance size (20 % of the headroom times the smallest
  DC gain, at most 20 % of the recorded output span), a load step of 20 % of the headroom, an
  output sine at 0.3 x the closed-loop bandwidth (amplitude at most half the headroom times
  ``|G|`` there); quiet start ``max(10 dt, 2/sigma)``, runs of ``12/sigma``.
* **requirements** — settling within ``2 ln(50)/alpha_eff``, final error below the 2 % band,
  sine peak error below half its amplitude, saturation at most 10 % of the samples; for the loop
  a disk margin of at least 0.25 and a noise-to-control gain of at most ``0.05 u_half /
  noise_std``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config import NONE, DesignConfig

__all__ = ["PlantFacts", "plant_facts", "Derived", "derive_defaults", "SETTLING_BAND"]

#: Settling band as a fraction of the disturbance amplitude.
SETTLING_BAND = 0.02
#: Damping below which a mode counts as lightly damped.
LIGHT_DAMPING = 0.2


@dataclass(frozen=True)
class PlantFacts:
    """What the defaults need to know of one identified operating condition.

    Times in s, frequencies in rad/s, signals in their own (absolute) units.
    """

    name: str
    dt_rec: float
    u_min: float
    u_max: float
    u_mean: float
    y_min: float
    y_max: float
    y_mean: float
    noise_std: float
    poles: np.ndarray
    zeros: np.ndarray
    dead_time_s: float
    dc_gain: float
    integrator: bool
    duration_s: float = math.inf
    model: object = None
    u0: float | None = None
    y0: float | None = None

    @property
    def nyquist(self) -> float:
        return math.pi / self.dt_rec

    def _in_band(self, p):
        return np.abs(p) < 0.9 * self.nyquist

    @property
    def slowest_resolved(self) -> float:
        """Natural frequency below which a pole cannot be told from an integrator: one cycle per
        recording length, rad/s."""
        return 2 * math.pi / self.duration_s

    @property
    def stable_modes(self) -> np.ndarray:
        """Stable poles inside the recording's band that the recording resolves (slower ones
        count as integrators)."""
        p = self.poles
        keep = (p.real < 0) & (np.abs(p) > self.slowest_resolved) & self._in_band(p)
        return p[keep]

    def gain(self, w) -> np.ndarray:
        """|G(jw)| of the continuous model (input units to output units), shape of ``w``."""
        import control

        w = np.atleast_1d(np.asarray(w, dtype=float))
        return np.abs(np.squeeze(control.frequency_response(self.model, w).complex)).reshape(w.shape)

    @property
    def unstable_rate(self) -> float:
        """Largest real part of an unstable pole (0 when none), 1/s."""
        p = self.poles
        u = p.real[(p.real > 1e-9 * max(1.0, np.max(np.abs(p), initial=1.0)))]
        return float(u.max()) if u.size else 0.0

    @property
    def omega_slow(self) -> float | None:
        m = self.stable_modes
        return float(np.min(np.abs(m))) if m.size else None

    @property
    def rhp_zero(self) -> float | None:
        """Smallest right-half-plane zero that is not Tustin's image of a sample delay."""
        c = 2.0 / self.dt_rec
        z = self.zeros[(self.zeros.real > 0) & (np.abs(self.zeros - c) > 0.05 * c)]
        return float(np.min(np.abs(z))) if z.size else None

    @property
    def light_modes(self) -> list[tuple[float, float]]:
        """(natural frequency, damping) of lightly damped stable modes inside the band."""
        out = []
        for p in self.stable_modes:
            if p.imag > 0:
                w = abs(p)
                z = -p.real / w
                if z < LIGHT_DAMPING:
                    out.append((w, z))
        return out


def _model_facts(m) -> PlantFacts:
    """PlantFacts of an ``identification.IdentifiedModel`` (uses its recording and analysis)."""
    rec = m.recording
    an = m.analysis
    op = getattr(m, "operating_point_abs", None)
    u0 = getattr(op, "u0", None) if op is not None else None
    y0 = getattr(op, "y0", None) if op is not None else None
    ns = getattr(m, "noise_std", None)
    if ns is None:
        ns = math.sqrt(max(float(m.arx.noise_variance), 0.0))
    return PlantFacts(
        name=m.name, dt_rec=float(rec.dt),
        u_min=float(np.min(rec.u)), u_max=float(np.max(rec.u)), u_mean=float(np.mean(rec.u)),
        y_min=float(np.min(rec.y)), y_max=float(np.max(rec.y)), y_mean=float(np.mean(rec.y)),
        noise_std=float(ns), poles=np.asarray(an.poles, dtype=complex),
        zeros=np.asarray(an.zeros, dtype=complex),
        dead_time_s=float(getattr(m, "dead_time_s", 0.0) or 0.0),
        dc_gain=float(an.dc_gain), integrator=bool(an.integrator), duration_s=float(rec.duration_s),
        model=m.continuous, u0=u0, y0=y0)


def plant_facts(models) -> list[PlantFacts]:
    """PlantFacts of every identified model."""
    return [_model_facts(m) for m in models]


@dataclass
class Derived:
    """Derived values with their rules: ``values[key]`` and ``rules[key]`` (dotted config keys)."""

    values: dict = field(default_factory=dict)
    rules: dict = field(default_factory=dict)
    scenarios: tuple = ()
    requirements: dict = field(default_factory=dict)

    def set(self, key: str, value, rule: str) -> None:
        self.values[key] = value
        self.rules[key] = rule

    def to_dict(self) -> dict:
        """The ``derived`` block of the artifacts: ``{key: {value, rule}}``."""
        return {k: {"value": self.values[k], "rule": self.rules[k]} for k in self.values}


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _median(vals) -> float:
    return float(np.median(np.asarray(vals, dtype=float)))


def derive_defaults(cfg: DesignConfig, models, *, domain: str = "discrete") -> tuple[dict, Derived]:
    """Fill every derived key ``cfg`` leaves open.

    Returns
    -------
    values : dict
        All config values with the derived ones filled in (``cfg.values`` is not modified).
    derived : Derived
        The derived values, scenarios and requirements, each with its rule.
    """
    facts = plant_facts(models)
    v = dict(cfg.values)
    d = Derived()

    def put(key, value, rule):
        if v.get(key) is None:
            v[key] = value
            d.set(key, value, rule)

    # -- signals --------------------------------------------------------------------------
    put("controller.dt", min(f.dt_rec for f in facts), "the recordings' sample time (the rate at which "
        "the plant was observed)")
    dt = v["controller.dt"]
    put("controller.u_min", min(f.u_min for f in facts), "lowest input in the recordings")
    put("controller.u_max", max(f.u_max for f in facts), "highest input in the recordings")
    u_min, u_max = v["controller.u_min"], v["controller.u_max"]
    u_half = 0.5 * (u_max - u_min)
    u0s = [f.u0 if f.u0 is not None else f.u_mean for f in facts]
    put("operating_point.u0", float(np.clip(_median(u0s), u_min, u_max)),
        "median over the recordings of the input at the identified operating point")
    y0s = [f.y0 if f.y0 is not None else f.y_mean for f in facts]
    put("operating_point.y0", _median(y0s), "median over the recordings of the output at the identified "
        "operating point")
    y_lo, y_hi = min(f.y_min for f in facts), max(f.y_max for f in facts)
    span = max(y_hi - y_lo, 1e-12)
    s_lo, s_hi, s_rule = sensor_range(facts, v["controller.u_min"], v["controller.u_max"])
    put("sensor.y_min", s_lo, f"{s_rule} (lower end)")
    put("sensor.y_max", s_hi, f"{s_rule} (upper end)")
    put("polytope.input_scale", max(u_half, 1e-12), "half the actuator range")
    put("polytope.output_scale", max(0.5 * span, 1e-12), "half the recorded output span")
    put("validation.noise_std", _median([f.noise_std for f in facts]),
        "median ARX residual standard deviation of the recordings")

    # -- time scales ------------------------------------------------------------------------
    slow = [f.omega_slow for f in facts if f.omega_slow is not None]
    unstable = max(f.unstable_rate for f in facts)
    omega_ol = _median(slow) if slow else max(unstable, 1.0 / (50 * dt))
    d.set("_omega_ol", omega_ol, "open-loop speed: median over payloads of the slowest resolved stable "
          "mode's natural frequency (modes slower than one cycle per recording count as integrators)")
    d_y, d_y_rule, headroom = disturbance_sizes(v, facts)
    w_u = authority_bandwidth(facts, headroom, d_y, dt)
    target = 0.5 * w_u
    why = [f"half the highest frequency {_fmt(w_u)} rad/s at which the actuator headroom {_fmt(headroom)} "
           f"still cancels an output disturbance of {_fmt(d_y)} on every payload ({d_y_rule})"]
    if unstable > 0 and target < 1.5 * unstable:
        target = 1.5 * unstable
        why.append(f"raised to 1.5 x the unstable pole {_fmt(unstable)} 1/s")
    tau = max(f.dead_time_s for f in facts)
    rhp = [f.rhp_zero for f in facts if f.rhp_zero is not None]
    caps = [(0.2 / dt, f"sampling (0.2/dt = {_fmt(0.2 / dt)})")]
    if tau > 0:
        caps.append((0.25 / tau, f"dead time (0.25/tau = {_fmt(0.25 / tau)})"))
    if rhp:
        caps.append((0.25 * min(rhp), f"RHP zero (0.25 z = {_fmt(0.25 * min(rhp))})"))
    for cap, text in caps:
        if target > cap:
            target = cap
            why.append(f"capped by {text}")
    # lightly damped modes above the target are structural resonances: stay below them and do
    # not force their active damping; those at or below it are the dynamics to control
    light = [mode for f in facts for mode in f.light_modes]
    structural = []
    changed = True
    while changed:
        changed = False
        for w, z in light:
            if w > target and (w, z) not in structural:
                structural.append((w, z))
                if 0.5 * w < target:
                    target = 0.5 * w
                    why.append(f"capped at half the lightly damped mode at {_fmt(w)} rad/s (a structural "
                               "resonance: the loop stays below it)")
                    changed = True
    d.set("_omega_target", target, "target closed-loop speed: " + "; ".join(why))
    alpha, alpha_why = target, "the target closed-loop speed (" + "; ".join(why) + ")"
    light_decay = min((z * w for w, z in structural), default=None)
    if light_decay is not None and 0.8 * light_decay < alpha:
        alpha = 0.8 * light_decay
        alpha_why = (f"0.8 x the decay rate {_fmt(light_decay)} 1/s of the slowest structural resonance "
                     f"(below the target speed {_fmt(target)}: the region does not force its active damping; "
                     "the H2/Hinf objective sets the actual speed)")
    # a settling time the user requires sets a floor on the decay rate: a dominant pole at
    # -alpha leaves the 2 % band after ln(50)/alpha
    settle = [float(r["settling_time_s"]) for r in (cfg.requirements or {}).values()
              if isinstance(r, dict) and isinstance(r.get("settling_time_s"), (int, float))
              and not isinstance(r.get("settling_time_s"), bool) and r["settling_time_s"] > 0]
    if settle:
        a_req = math.log(50.0) / min(settle)
        if a_req > alpha:
            alpha = a_req
            alpha_why = (f"ln(50) / {_fmt(min(settle))} s = {_fmt(a_req)} 1/s: the settling time required in "
                         f"[requirements] (faster than the plant-derived {alpha_why})")
    light = structural
    zmin = min((z for _, z in light), default=None)
    zeta = 0.5 if zmin is None else min(0.5, 0.8 * zmin)
    omega_max = max(float(np.max(np.abs(f.stable_modes), initial=0.0)) for f in facts)
    if domain == "discrete":
        radius, radius_why = NONE, ("none in the discrete domain: a bound on the natural frequency would "
                                    "exclude z near 0, where the delay and input-memory states belong; the "
                                    "control effort is bounded by the H2 weight on u instead")
    else:
        radius = max(10 * target, 1.5 * omega_max)
        radius_why = f"max(10 x target speed, 1.5 x fastest open-loop pole {_fmt(omega_max)})"
        if radius > 0.8 * math.pi / dt:
            radius = 0.8 * math.pi / dt
            radius_why += f", capped at 0.8 pi/dt = {_fmt(radius)}"
    put("lmi.region.alpha", alpha, alpha_why)
    put("lmi.region.min_damping", zeta, "0.5" if zmin is None else
        f"min(0.5, 0.8 x the damping {_fmt(zmin)} of the least damped structural resonance) (it keeps "
        "most of its own damping)")
    put("lmi.region.disk_radius", radius, radius_why)
    z_ctrl = v["lmi.region.min_damping"] if v["lmi.region.min_damping"] not in (None, "none") else zeta
    r_ctrl = v["lmi.region.disk_radius"] if v["lmi.region.disk_radius"] is not None else radius
    obs_alpha = min(2.0 * target, 0.3 / dt)
    put("lmi.observer.alpha", obs_alpha, "2 x the target closed-loop speed (at most 0.3/dt): the estimate "
        "settles before the state feedback acts on it")
    put("lmi.observer.min_damping", z_ctrl, "the controller's damping")
    if domain == "discrete" or r_ctrl == NONE:
        put("lmi.observer.disk_radius", NONE, "none, as the controller's region")
    else:
        r_obs = max(2.0 * r_ctrl, 2.0 * obs_alpha)
        if r_obs > 0.8 * math.pi / dt:
            r_obs = max(0.8 * math.pi / dt, 1.5 * obs_alpha)
        put("lmi.observer.disk_radius", r_obs, "2 x the controller's disk radius (at most 0.8 pi/dt)")
    put("lmi.integrator_weight", 1.0, "1 (normalized units: the integral of y / output_scale)")
    put("rfl.poles", [-target, -1.25 * target, -1.5 * target], "-(target closed-loop speed) x [1, 1.25, 1.5]")
    put("rfl.band", [target / 5.0, min(5.0 * target, 0.5 * math.pi / dt)],
        "[target speed / 5, min(5 x target speed, 0.5 pi/dt)]: the chain y^(r) = b0 u must hold where the "
        "loop acts")
    return v, d


#: Widening of the recorded output range on each side, in recorded spans, of the derived sensor
#: range: at most SENSOR_WIDEN_MAX, at least SENSOR_WIDEN_MIN (readings like the recorded ones,
#: noise and the validation steps of 20 % of the span must never fault); REACH_MARGIN spans beyond
#: the steady state the actuator can reach.
SENSOR_WIDEN_MAX = 1.0
SENSOR_WIDEN_MIN = 0.25
REACH_MARGIN = 0.5


def sensor_range(facts: list[PlantFacts], u_min: float, u_max: float) -> tuple[float, float, str]:
    """``(y_min, y_max, rule)``: the plausible reading range the runtime faults outside.

    The recorded output range ``[lo, hi]`` (span ``S``) widened on each side by one span, or only
    to :data:`REACH_MARGIN` spans beyond the steady state the actuator range can reach
    (``y0 + DC gain x (u_min - u0)`` … ``y0 + DC gain x (u_max - u0)`` over the payloads) when that
    is closer, and never by less than :data:`SENSOR_WIDEN_MIN` spans. The reach is used only when
    every payload is stable with a finite DC gain (an integrating or unstable plant reaches any
    output). A 0–2.4 m/s conveyor driven by 0–12 V at 0.2 (m/s)/V gets ``[-1.2, 3.6]`` m/s (the
    former rule, ten spans each side, gave ±28 m/s and let any wild reading pass).
    """
    y_lo, y_hi = min(f.y_min for f in facts), max(f.y_max for f in facts)
    span = max(y_hi - y_lo, 1e-12)
    lo, hi = y_lo - SENSOR_WIDEN_MAX * span, y_hi + SENSOR_WIDEN_MAX * span
    rule = "recorded output range widened by one span each side"
    stable = all(np.isfinite(f.dc_gain) and not f.integrator and f.unstable_rate == 0.0 for f in facts)
    if stable:
        ends = []
        for f in facts:
            u0 = f.u0 if f.u0 is not None else f.u_mean
            y0 = f.y0 if f.y0 is not None else f.y_mean
            ends += [y0 + f.dc_gain * (u_min - u0), y0 + f.dc_gain * (u_max - u0)]
        r_lo, r_hi = min(ends) - REACH_MARGIN * span, max(ends) + REACH_MARGIN * span
        lo, hi = max(lo, r_lo), min(hi, r_hi)
        rule += (f", or to {REACH_MARGIN:g} span beyond the steady state the actuator range reaches "
                 f"(DC gain x actuator range: {min(ends):.4g} .. {max(ends):.4g}) when closer")
    lo = min(lo, y_lo - SENSOR_WIDEN_MIN * span)
    hi = max(hi, y_hi + SENSOR_WIDEN_MIN * span)
    rule += f", at least {SENSOR_WIDEN_MIN:g} span beyond the recording"
    return float(lo), float(hi), rule


def disturbance_sizes(values: dict, facts: list[PlantFacts]) -> tuple[float, str, float]:
    """``(output disturbance amplitude, rule, actuator headroom)`` for the derived scenarios and
    the authority bandwidth: 20 % of the headroom around u0 times the smallest DC gain, at most
    20 % of the recorded output span (20 % of the span for integrating plants)."""
    u0, lo, hi = values["operating_point.u0"], values["controller.u_min"], values["controller.u_max"]
    headroom = max(min(hi - u0, u0 - lo), 1e-12 * max(1.0, hi - lo))
    span = max(max(f.y_max for f in facts) - min(f.y_min for f in facts), 1e-300)
    gains = [abs(f.dc_gain) for f in facts if np.isfinite(f.dc_gain) and not f.integrator]
    if any(f.integrator or not np.isfinite(f.dc_gain) for f in facts) or not gains:
        return 0.2 * span, "20 % of the recorded output span (integrating plant)", headroom
    g = min(gains)
    amp = min(0.2 * headroom * g, 0.2 * span)
    return amp, (f"min(20 % of the actuator headroom {headroom:.4g} x smallest DC gain {g:.4g}, 20 % of the "
                 f"recorded output span {span:.4g})"), headroom


def authority_bandwidth(facts: list[PlantFacts], headroom: float, d_y: float, dt: float) -> float:
    """Highest frequency (rad/s) up to which ``|G(jw)| headroom >= d_y`` on every payload: the
    actuator can still cancel a sinusoidal output disturbance of amplitude ``d_y``
    (Skogestad & Postlethwaite, *Multivariable Feedback Control*, sec. 5.11)."""
    w = np.logspace(math.log10(1e-6 / dt), math.log10(math.pi / dt), 600)
    ok = np.all([f.gain(w) * headroom >= d_y for f in facts], axis=0)
    if not ok[0]:
        return float(w[0])
    bad = np.flatnonzero(~ok)
    return float(w[bad[0] - 1]) if bad.size else float(w[-1])


def derive_lipschitz(b0: float, u_half: float, alpha: float) -> tuple[float, str]:
    """HOSM Lipschitz constant: a disturbance of the actuator's size at twice the loop's rate."""
    L = abs(b0) * u_half * (2.0 * alpha) ** 2
    return float(L), (f"|b0| u_half (2 alpha)^2 = {abs(b0):.4g} x {u_half:.4g} x (2 x {alpha:.4g})^2 (a "
                      "disturbance of the actuator's size varying at twice the closed-loop rate)")


def derive_scenarios(values: dict, facts: list[PlantFacts], *, sigma_cl: float, omega_bw: float,
                     sigma_rule: str, bw_rule: str, max_samples: int = 200_000) -> tuple[tuple, dict]:
    """Validation scenarios from the recorded ranges and the designed closed loop.

    Parameters
    ----------
    values : dict
        Config values with the signal defaults filled (controller.dt, limits, operating point).
    sigma_cl : float
        Decay rate of the slowest closed-loop pole over the vertices, 1/s.
    omega_bw : float
        Closed-loop bandwidth (e.g. where |S| reaches -3 dB on the nominal vertex), rad/s.
    max_samples : int
        Longest scenario in samples (durations are shortened to it, with the rule saying so).

    Returns
    -------
    scenarios : tuple of dict
        ``{name, kind, channel, amplitude, duration_s, onset_s, frequency_hz?}``.
    rules : dict
        scenario name -> rule text.
    """
    dt = values["controller.dt"]
    y_amp, y_rule, headroom = disturbance_sizes(values, facts)
    load = 0.2 * headroom
    sigma = max(sigma_cl, 1e-12)
    onset = max(10 * dt, 2.0 / sigma)
    dur = onset + 12.0 / sigma
    w_sine = 0.3 * omega_bw
    f_hz = w_sine / (2 * math.pi)
    dur_sine = onset + max(6.0 / f_hz, 12.0 / sigma)
    # cancelling an output sine d at w takes |u| ~ |d| / |G(jw)|: keep it within half the headroom
    g_sine = min(float(f.gain(np.array([w_sine]))[0]) for f in facts)
    sine_amp, sine_note = y_amp, ""
    if 0.5 * headroom * g_sine < y_amp:
        sine_amp = 0.5 * headroom * g_sine
        sine_note = (f", reduced to half the actuator headroom x the smallest gain |G(jw)| = {g_sine:.4g} "
                     f"at the sine's frequency (cancelling it takes |u| ~ amplitude / |G|)")
    note = ""
    cap = max_samples * dt
    if dur > cap or dur_sine > cap:
        note = f"; shortened to {max_samples} samples"
        dur, dur_sine = min(dur, cap), min(dur_sine, cap)
        onset = min(onset, 0.2 * dur)
    timing = (f"quiet start max(10 dt, 2/sigma) = {onset:.4g} s, then 12/sigma with sigma = {sigma:.4g} 1/s "
              f"({sigma_rule}){note}")
    scenarios = (
        {"name": "output_step", "kind": "step", "channel": "output", "amplitude": float(y_amp),
         "duration_s": float(dur), "onset_s": float(onset)},
        {"name": "load_step", "kind": "step", "channel": "input", "amplitude": float(load),
         "duration_s": float(dur), "onset_s": float(onset)},
        {"name": "output_sine", "kind": "sine", "channel": "output", "amplitude": float(sine_amp),
         "frequency_hz": float(f_hz), "duration_s": float(dur_sine), "onset_s": 0.0},
    )
    rules = {
        "output_step": f"output step of {y_rule}; {timing}",
        "load_step": f"input (load) step of 20 % of the actuator headroom {headroom:.4g} around u0; {timing}",
        "output_sine": (f"output sine of the output-step amplitude{sine_note}, at 0.3 x the closed-loop "
                        f"bandwidth {omega_bw:.4g} rad/s ({bw_rule}); 6 periods or 12/sigma"),
    }
    return scenarios, rules


def derive_requirements(values: dict, scenarios, *, alpha_eff: float, alpha_rule: str) -> tuple[dict, dict]:
    """Requirement limits per scenario and for the loop, with their rules.

    The region's slowest allowed decay ``alpha_eff`` implies the settling time (twice
    ``ln(1/band)/alpha_eff``: the output-feedback loop on off-nominal plants); the actuator range
    implies the saturation budget and the noise-to-control limit.
    """
    limits, rules = {}, {}
    ts = 2.0 * math.log(1.0 / SETTLING_BAND) / max(alpha_eff, 1e-12)
    for sc in scenarios:
        name = sc["name"]
        lim, rule = {}, {}
        if sc["kind"] == "step":
            lim["settling_time_s"] = min(ts, 0.9 * (sc["duration_s"] - sc.get("onset_s", 0.0)))
            rule["settling_time_s"] = (f"2 ln(1/{SETTLING_BAND:g}) / alpha = {ts:.4g} s with alpha = "
                                       f"{alpha_eff:.4g} 1/s ({alpha_rule}), at most 90 % of the run")
            lim["final_error"] = SETTLING_BAND * abs(sc["amplitude"]) if sc["channel"] != "input" else None
            rule["final_error"] = ("the settling band (2 % of the step)" if sc["channel"] != "input" else
                                   "the settling band (2 % of the peak error); checked through settling")
        else:
            lim["peak_error"] = 0.5 * abs(sc["amplitude"])
            rule["peak_error"] = "half the sine amplitude (the sine lies inside the closed-loop band)"
        lim["saturated_fraction"] = 0.10
        rule["saturated_fraction"] = "10 % of the samples (a linear design may touch the limits briefly)"
        limits[name], rules[name] = lim, rule
    loop, loop_rules = loop_requirements(values)
    return {"scenarios": limits, "loop": loop}, {"scenarios": rules, "loop": loop_rules}


def loop_requirements(values: dict) -> tuple[dict, dict]:
    """Loop-level limits (disk margin on every vertex, noise-to-control gain) with their rules;
    the config's ``requirements.*`` values win (``"none"`` switches one off)."""
    u_half = 0.5 * (values["controller.u_max"] - values["controller.u_min"])
    noise = values["validation.noise_std"] or 0.0
    limits = {"min_disk_margin": 0.25,
              "noise_to_control_gain": (0.05 * u_half / noise) if noise > 0 else None}
    rules = {"min_disk_margin": "0.25 (symmetric disk margin: gain variations in [0.78, 1.29] and 14 deg of "
                                "phase at once)",
             "noise_to_control_gain": ("0.05 x half the actuator range / noise_std: sensor noise moves the "
                                       "actuator by at most 5 % of its half-range (std; the H2 norm of the "
                                       "linear deployed loop from sensor noise to the command)")}
    for key in limits:
        given = values.get(f"requirements.{key}")
        if given is not None:
            limits[key] = None if given == NONE else float(given)
            rules[key] = "set in the config"
    return limits, rules
