"""``designer design``: recordings → models → plant-aware defaults → certified LMI controller and
RFL design → certificate of the deployed loop → closed-loop validation against requirements →
artifacts → report.

:func:`run_design` computes everything in memory (no file is touched); :func:`write_design`
then writes the artifacts into a new run folder that replaces the previous one as a unit
(:mod:`designer.rundir`).

Stages and what each one proves or measures:

1. **identification** of every recording with one common ARX structure;
2. **defaults**: every key the config leaves open is derived from the models and recordings
   (:mod:`designer.defaults`), with its rule;
3. **LMI synthesis** in the chosen domain (continuous: Tustin models and s-plane regions, the
   thesis path; discrete: the models at the controller rate with their dead time and z-plane
   regions), in normalized units, with an error integrator; the robust observer by the dual
   LMI; both certified after the solve;
4. **deployed loop**: the runtime's exact arithmetic (observer, integrator, memory) closed with
   the sampled plant is proved stable on the whole polytope (common or parameter-dependent
   Lyapunov function); classical margins and peak sensitivities per vertex;
5. **RFL** with the HOSM observer (thesis chapter 4 and 5.7.2);
6. **robust PID(F) baseline** tuned over every vertex and interior plant (:func:`_pid_stage`),
   with its deployed-loop certificate and margins;
7. **validation** of every controller on every vertex and interior plant against requirements
   derived from the design (or given in the config); the verdict names every failure;
8. **comparison** of the controllers and the recommendation: the simplest one that passes
   (:func:`comparison`, :data:`SIMPLICITY`); the run succeeds when it exists.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from identification.errors import ConfigError, DesignerWarning
from identification.identify import IdentifiedModel
from identification.io import identify_recordings, models_document

from .config import NONE, DesignConfig, did_you_mean

__all__ = ["DesignResult", "run_design", "write_design", "progress_display", "THESIS_RFL", "choose_domain",
           "run_sweep", "parse_sweep_params", "comparison", "recommend", "SIMPLICITY"]

#: The thesis's own RFL design (section 5.7.2): r = 3, poles −8, −10, −12, the recursive
#: observer gains of eq. 5.7.2 in the thesis's order λ1 (sign term) … λ4 (outermost), and
#: b0 = C A² B (the third Markov parameter) of the nominal model. Validated only when the
#: config asks for it (``rfl.compare_thesis``; the bundled example does).
THESIS_RFL = {"relative_degree": 3, "poles": (-8.0, -10.0, -12.0), "lambda": (10.0, 20.0, 40.0, 10.0)}



@dataclass(frozen=True)
class DesignResult:
    """Everything a design run produced, as in-memory documents (see ``write_design``)."""

    models: tuple[IdentifiedModel, ...]
    models_doc: dict
    synthesis_doc: dict
    gains_doc: dict
    validation_doc: dict
    ok: bool
    failure: str | None
    timings: dict
    warnings: tuple[str, ...] = field(default=())
    name: str = "design"

    @property
    def certified(self) -> bool:
        return self.gains_doc["lmi"]["status"] == "certified"


# ---------------------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------------------
#: Stages of a full run (computing stages in run_design, writing stages in write_design).
STAGES = 9


def progress_display(*, enabled: bool = True, stream=None) -> _Progress:
    """A stage-by-stage progress display on stderr, shared by run_design and write_design."""
    return _Progress(STAGES, stream=stream, enabled=enabled)


class _Progress:
    """Stage lines on stderr: ``[2/8] LMI synthesis ... 1.23 s``, with indented sub-steps."""

    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total, self.i, self.stream, self.enabled = total, 0, stream or sys.stderr, enabled
        self.timings: dict[str, float] = {}
        self._open = False
        self._t0 = None

    def _print(self, text: str, end: str = "\n") -> None:
        if self.enabled:
            print(text, end=end, flush=True, file=self.stream)

    def note(self, text: str) -> None:
        """A sub-step line (solver runs, back-offs) under the current stage."""
        if self._open:
            self._print("")
            self._open = False
        elapsed = "" if self._t0 is None else f" [{time.perf_counter() - self._t0:.1f} s]"
        self._print(f"      {text}{elapsed}")

    @contextmanager
    def stage(self, name: str):
        """Context manager timing one stage (``timings[name]`` in s)."""
        self.i += 1
        self._print(f"[{self.i}/{self.total}] {name} ...", end="")
        self._open = True
        t0 = self._t0 = time.perf_counter()
        try:
            yield self
        except BaseException:
            self._print(" failed" if self._open else f"      {name} failed")
            self._open = False
            raise
        finally:
            self.timings[name] = time.perf_counter() - t0
        self._print(f" {self.timings[name]:.2f} s" if self._open
                    else f"      done in {self.timings[name]:.2f} s")
        self._open = False


# ---------------------------------------------------------------------------------------
# warnings: every warning of every library reaches the user
# ---------------------------------------------------------------------------------------
@contextmanager
def _capture_warnings(sink: list):
    """Record every warning raised inside (any category), as ``"<Category>: message"`` texts
    (DesignerWarnings without the prefix), in order, without duplicates."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                text = str(w.message)
                if not issubclass(w.category, DesignerWarning):
                    text = f"{w.category.__name__} from {_module_of(w.filename)}: {text}"
                sink.append(text)


def _module_of(filename: str) -> str:
    parts = filename.replace("\\", "/").split("/")
    for root in ("site-packages", "designer", "identification", "reports"):
        if root in parts:
            i = parts.index(root)
            tail = parts[i + 1:] if root == "site-packages" else parts[i:]
            return ".".join(tail).removesuffix(".py")
    return parts[-1]


# ---------------------------------------------------------------------------------------
# stage 1: identification
# ---------------------------------------------------------------------------------------
def _identify(cfg: DesignConfig):
    entries = cfg.recordings
    with_val = [e.validation is not None for e in entries]
    notes = []
    if any(with_val) and not all(with_val):
        notes.append("validation recordings are given for some operating conditions only; "
                     "they were ignored (give one for every recording)")
    models = identify_recordings(
        [e.path for e in entries],
        validation=[e.validation for e in entries] if all(with_val) else None,
        names=[e.name for e in entries],
        columns=dict(time_col=cfg.get("columns.time"), input_col=cfg.get("columns.input"),
                     output_col=cfg.get("columns.output"), dt=cfg.get("columns.dt"),
                     reference_col=cfg.get("columns.reference")),
        orders=tuple(cfg.get(f"identification.{k}") for k in ("na", "nb", "nk")),
        options={k: cfg.get(f"identification.{k}") for k in
                 ("operating_point", "estimator", "criterion", "na_max", "nb_max", "nk_max",
                  "prewarp")},
    )
    return models, notes


def _reduce(cfg: DesignConfig, models):
    """The control models: every identified model reduced to one common order the data support
    (:mod:`identification.reduction`); ``identification.reduce = "none"`` keeps the ARX order."""
    from identification.reduction import reduce_identified

    setting = cfg.get("identification.reduce")
    if setting == NONE:
        return list(models), None
    return reduce_identified(models, tol=cfg.get("identification.reduction_tol"),
                             order=None if setting is None else int(setting))


# ---------------------------------------------------------------------------------------
# stage 2-3: domain, polytope, LMI synthesis, observer
# ---------------------------------------------------------------------------------------
def choose_domain(values: dict, models) -> tuple[str, str]:
    """``(domain, reason)``: the configured domain, or the automatic choice with its reason.

    The automatic choice starts in the discrete domain: the deployed controller is discrete, and
    a design at its sample time (models resampled to it, dead time as delay states, z-plane
    regions) works on exactly the polytope of the sampled models. :func:`_lmi_in_domain` may
    still switch to the continuous domain (Tustin models and s-plane regions, the thesis's path)
    when the discrete design is not proved or does not meet the loop requirements; either way
    the deployed loop is certified on the convex hull of the sampled vertex models.
    """
    dom = values["lmi.domain"]
    if dom != "auto":
        return dom, "set in the config (lmi.domain)"
    delayed = [m.name for m in models if (getattr(m, "dead_time_s", 0.0) or 0.0) > 0]
    reason = ("the deployed controller is discrete: designing at its sample time certifies the loop on "
              "exactly the polytope of the sampled models")
    if delayed:
        reason += f", and model(s) {', '.join(delayed)} have dead time, kept exactly as delay states"
    return "discrete", reason


def _lmi_in_domain(cfg, models, values, domain, derived, domain_rule, prog, loop_limits, *, data=None):
    """The tuned LMI design in ``domain``; with ``lmi.domain = "auto"`` (discrete first), also in
    the continuous domain when no discrete design is proved and meets the loop requirements, the
    better one kept (:func:`_rank`).

    Returns
    -------
    (domain, values, derived, tuned, domain_rule)
        Of the design kept.
    """
    from .defaults import derive_defaults

    dt = values["controller.dt"]
    auto = values["lmi.domain"] == "auto"
    first_discrete = auto and domain == "discrete"
    # the discrete attempt before the continuous fallback: an infeasibility the solver did not
    # prove is not diagnosed (each re-solve of a large discrete problem may take a minute: the
    # air-heater family's 19 dead-time states spent 15 minutes there), the continuous domain is
    # tried instead
    tuned = _tuned_lmi(cfg, models, values, domain, derived, prog, loop_limits,
                       stop_if_unreliable=first_discrete, data=data,
                       diagnose="proved" if first_discrete else True)
    if not (auto and domain == "discrete" and not tuned.meets(loop_limits)):
        return domain, values, derived, tuned, domain_rule
    stopped = len(tuned.history) == 1 and _numerically_unreliable(tuned.res)
    prog.note("no discrete-domain design is proved and meets the loop requirements"
              + (f" (synthesis {tuned.res.status}: solver accuracy)" if stopped else "")
              + "; the continuous domain as well")
    c_values, c_derived = derive_defaults(cfg, models, domain="continuous")
    c_tuned = _tuned_lmi(cfg, models, c_values, "continuous", c_derived, prog, loop_limits, data=data)
    if stopped and not c_tuned.meets(loop_limits):
        prog.note("the remaining discrete-domain steps")
        values, derived = derive_defaults(cfg, models, domain="discrete")
        derived.set("lmi.domain", "discrete", domain_rule)
        tuned = _tuned_lmi(cfg, models, values, "discrete", derived, prog, loop_limits, data=data)
    if _rank(c_tuned, loop_limits) <= _rank(tuned, loop_limits):
        return domain, values, derived, tuned, domain_rule
    domain_rule = (f"automatic: at dt = {dt:g} s the discrete-domain design "
                   + ("was numerically unreliable (its poles crowd z = 1, where the solver's "
                      "tolerances are coarse)" if stopped else
                      "did not meet the loop requirements with a proved loop")
                   + "; the continuous design (Tustin models, s-plane regions) does better, "
                     "and its deployed loop is certified on the hull of the sampled vertex models")
    c_derived.set("lmi.domain", "continuous", domain_rule)
    return "continuous", c_values, c_derived, c_tuned, domain_rule


def _num(x):
    return None if x is None or x == NONE else float(x)


def _region_spec(values: dict, prefix: str) -> dict:
    spec = {}
    for key in ("alpha", "disk_radius", "min_damping"):
        spec[key] = _num(values.get(f"{prefix}.{key}"))
    if prefix == "lmi.region":
        spec["disk_center"] = values["lmi.region.disk_center"] if spec["disk_radius"] is not None else None
    return spec


def _scales(values) -> tuple[float, float]:
    return float(values["polytope.input_scale"]), float(values["polytope.output_scale"])


def _scaled_continuous(sys_, su: float, sy: float):
    import control

    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys_.A, sys_.B, sys_.C, sys_.D))
    return control.ss(A, B * su, C / sy, D * su / sy)


def _scaled_sampled(sm, su: float, sy: float):
    from dataclasses import replace

    return replace(sm, Gamma=sm.Gamma * su, H=sm.H / sy, J=sm.J * su / sy)


def _build_polytope(models, values, domain):
    """Polytope of the normalized models in one common, well-conditioned basis."""
    from .lmi.polytope import Polytope

    su, sy = _scales(values)
    labels = [m.name for m in models]
    orders = [m.canonical.nstates for m in models]
    if len(set(orders)) != 1:
        desc = ", ".join(f"{m.name}: {n}" for m, n in zip(models, orders, strict=True))
        raise ConfigError(f"identified models have different orders ({desc}); a polytope needs one common "
                          "state dimension: fix identification.na/nb/nk in the config")
    rho, w = values["polytope.rho"], values["polytope.state_weight"]
    if domain == "continuous":
        return Polytope.from_models([_scaled_continuous(m.continuous, su, sy) for m in models],
                                    labels=labels, rho=rho, state_weight=w)
    dt = values["controller.dt"]
    sms = [_scaled_sampled(m.sampled(dt), su, sy) for m in models]
    mem = max(s.memory for s in sms)
    sms = [s.padded(mem) for s in sms]
    return Polytope.from_sampled(sms, labels=labels, rho=rho, state_weight=w)


def _objective(values, poly):
    from .lmi.synthesis import Objective

    spec = {"hinf_weight": values["lmi.objective.hinf_weight"],
            "h2_weight": values["lmi.objective.h2_weight"],
            "suboptimality": values["lmi.gain_tolerance"]}
    if values["lmi.max_gain"] != NONE:
        spec["gain_bound"] = float(values["lmi.max_gain"])
    return Objective.from_spec(spec, has_h2=poly.has_h2, source="config: key 'lmi.objective'")


def _lmi_design(models, values, domain, derived, prog, memo=None, diagnose=True):
    """State feedback (with integrator) and observer; derived regions back off when infeasible.

    ``memo`` (a dict shared by the tuning's attempts) remembers the back-off of a region spec,
    so that a spec already found infeasible is not diagnosed again."""
    memo = {} if memo is None else memo
    from .lmi.regions import Region
    from .lmi.synthesis import synthesize_observer, synthesize_polytope

    poly = _build_polytope(models, values, domain)
    design_poly = poly.with_integrator(values["lmi.integrator_weight"]) if values["lmi.integral_action"] \
        else poly
    objective = _objective(values, design_poly)
    solver = values["lmi.solver"]
    # the automatic domain has the continuous design to fall back on: no slow SCS re-solve of a
    # discrete problem the default solver could not do (it comes back inaccurate, ~20 s)
    fallback = None if values["lmi.domain"] == "auto" and domain == "discrete" else "SCS"

    def solve(prefix, spec):
        region = Region.from_spec(spec, source=f"config: key '{prefix}'")
        try:
            if prefix == "lmi.region":
                return synthesize_polytope(design_poly, region=region, objective=objective, solver=solver,
                                           progress=prog.note, key_prefix=prefix,
                                           objective_prefix="lmi.objective", fallback=fallback,
                                           diagnose=diagnose)
            return synthesize_observer(poly, region=region, solver=solver, progress=prog.note,
                                       key_prefix=prefix, fallback=fallback)
        except ConfigError as e:  # e.g. a region whose z-plane image is empty: name the config key
            if f"'{prefix}" in str(e):
                raise
            msg = str(e).removeprefix("region: ")
            raise ConfigError(f"config: key '{prefix}' ({domain} domain): {msg}") from e

    out = {}
    for prefix in ("lmi.region", "lmi.observer"):
        spec = _region_spec(values, prefix)
        key0 = _spec_key(prefix, spec)
        if key0 in memo:
            key, new, why, spec = memo[key0]
            values[key] = new
            derived.set(key, new, derived.rules[key] + f"; infeasible as derived, {why}")
        res = solve(prefix, spec)
        tried = 0
        while res.status == "infeasible" and tried < 3:
            relax = _derived_relaxation(res, derived, prefix)
            if relax is None:
                break
            key, new, why = relax
            piece = key.rsplit(".", 1)[1]
            prog.note(f"{key}: derived value {spec[piece]:.4g} is infeasible; {why}")
            spec = {**spec, piece: new}
            derived.set(key, new, derived.rules[key] + f"; infeasible as derived, {why}")
            values[key] = new
            memo[key0] = (key, new, why, spec)
            res = solve(prefix, spec)
            tried += 1
        out[prefix] = res
    return poly, design_poly, out["lmi.region"], out["lmi.observer"]


def _spec_key(prefix: str, spec: dict) -> tuple:
    return (prefix, tuple(sorted(spec.items(), key=lambda kv: kv[0])))


def _effective_specs(values: dict, memo: dict) -> tuple:
    """The region specs a design with ``values`` will solve, after the back-offs ``memo`` holds."""
    out = []
    for prefix in ("lmi.region", "lmi.observer"):
        spec = _region_spec(values, prefix)
        hit = memo.get(_spec_key(prefix, spec))
        out.append(_spec_key(prefix, hit[3] if hit else spec))
    return tuple(out)


#: Effort weights tried, in normalized units, when ``polytope.rho`` is derived: Bryson's rule
#: (weight 1 on a full half-range command against an output-scale state) first, then heavier.
RHO_STEPS = (1.0, 3.0, 10.0, 30.0, 100.0)
#: (effort weight, observer-speed factor, controller-speed factor) tried in order when derived:
#: heavier effort first, then slower observers (sensor noise reaches the command through the
#: observer), then a slower closed loop (the region's decay rate).
TUNING_STEPS = ((1.0, 1.0, 1.0), (3.0, 1.0, 1.0), (10.0, 1.0, 1.0), (10.0, 0.5, 1.0), (10.0, 1.0, 0.5),
                (10.0, 0.5, 0.5), (30.0, 0.5, 0.5), (10.0, 1.0, 0.25), (30.0, 0.5, 0.25),
                (100.0, 0.25, 0.25), (100.0, 0.25, 0.125), (100.0, 0.125, 0.125))


@dataclass
class _Tuned:
    """One LMI design attempt with its deployed loop (see :func:`_tuned_lmi`)."""

    rho: float
    poly: object
    design_poly: object
    res: object
    obs: object
    section: dict | None
    cert: object
    Ms: list
    noise_gains: list
    disk_margins: list
    #: every attempt of the tuning this design was chosen from (itself included)
    history: list = field(default_factory=list)

    @property
    def proved(self) -> bool:
        """The whole claim holds: synthesis and observer certified, the deployed loop proved."""
        return (self.cert is not None and self.cert.proved and self.res.status == "certified"
                and getattr(self.obs, "status", None) == "certified")

    def meets(self, limits: dict) -> bool:
        ng, dm = limits.get("noise_to_control_gain"), limits.get("min_disk_margin")
        return (self.proved and (ng is None or max(self.noise_gains) <= ng)
                and (dm is None or min(self.disk_margins) >= dm))

    def summary(self) -> dict:
        return {"rho": self.rho, "status": self.res.status, "proved": self.proved,
                "max_noise_to_control_gain": max(self.noise_gains) if self.noise_gains else None,
                "min_disk_margin": min(self.disk_margins) if self.disk_margins else None}


def _noise_gains(section, triples, dt) -> list[float]:
    """Steady-state std(u) / std(sensor noise) of the linear deployed loop per plant: the H2 norm
    from the output disturbance (what white sensor noise is to the runtime) to the command."""
    from .analysis.norms import h2_norm_discrete
    from .control.deploy import closed_loop_system

    out = []
    for t in triples:
        A, B, C, D = closed_loop_system(t, section, dt)
        out.append(float(h2_norm_discrete(A, B[:, 1:2], C[1:2], D[1:2, 1:2])))
    return out


def _attempt(rho, models, values, domain, derived, prog, memo=None, data=None, diagnose=True) -> _Tuned:
    from .analysis.margins import loop_margins
    from .control.deploy import controller_state_space

    dt = values["controller.dt"]
    values["polytope.rho"] = rho
    poly, design_poly, res, obs = _lmi_design(models, values, domain, derived, prog, memo, diagnose)
    section = _deployed_section(poly, res, obs, values, domain)
    if section is None:
        return _Tuned(rho, poly, design_poly, res, obs, None, None, [], [], [])
    vertices = _vertex_models_physical(poly, values, domain)
    cert, Ms = _loop_certificate(section, vertices, values, domain, poly.labels, models=models, data=data)
    triples = _sampled_triples(vertices, dt, domain)
    Ac, By, _Br, Cc, Dy = controller_state_space(section, dt)
    margins = [float(loop_margins(t, (Ac, By, Cc, Dy), dt, curves=False, delay=False).disk_margin)
               for t in triples]
    return _Tuned(rho, poly, design_poly, res, obs, section, cert, Ms, _noise_gains(section, triples, dt),
                  margins)


def _tuned_lmi(cfg, models, values, domain, derived, prog, loop_limits, *,
               stop_if_unreliable=False, data=None, diagnose=True) -> _Tuned:
    """LMI design, observer and deployed-loop certificate, tuned where the config leaves it open.

    The steps of :data:`TUNING_STEPS` (restricted to the derived knobs: ``polytope.rho``,
    ``lmi.observer.alpha``, ``lmi.region.alpha``) are tried in order until the deployed loop is
    proved (on the polytope, and with ``data``: with every full-order model and against the
    uncertainty bound, :func:`_loop_certificate`) and meets the loop requirements
    (noise-to-control gain, disk margin) on every vertex; the first such design is kept, else the
    proved design closest to its
    limits, else the certified synthesis whose deployed loop has the smallest vertex spectral
    radius, else the first attempt. ``stop_if_unreliable`` ends the search when its first attempt's
    synthesis failed numerically (:func:`_numerically_unreliable`; the caller changes domain).
    """
    memo: dict = {}
    free = {"rho": not cfg.given("polytope.rho"), "obs": not cfg.given("lmi.observer.alpha"),
            "speed": not cfg.given("lmi.region.alpha")}
    start = {"rho": values["polytope.rho"], "obs": values["lmi.observer.alpha"],
             "speed": values["lmi.region.alpha"]}
    steps = []
    for rho, fo, fs in TUNING_STEPS:
        step = (rho if free["rho"] else start["rho"], fo if free["obs"] else 1.0,
                fs if free["speed"] else 1.0)
        if step not in steps:
            steps.append(step)
    tuning = len(steps) > 1
    tries: list[tuple[tuple, _Tuned]] = []

    def setup(rho, fo, fs):
        values["polytope.rho"] = rho
        for key, name, f in (("lmi.observer.alpha", "obs", fo), ("lmi.region.alpha", "speed", fs)):
            if free[name] and start[name] not in (None, NONE):
                values[key] = start[name] * f

    seen: dict = {}
    for rho, fo, fs in steps:
        setup(rho, fo, fs)
        eff = (rho, _effective_specs(values, memo))
        if eff in seen:  # the back-offs make this step the same problem as an earlier one
            tries.append(((rho, fo, fs), seen[eff]))
            continue
        t = _attempt(rho, models, values, domain, derived, prog, memo, data, diagnose)
        seen[(rho, _effective_specs(values, memo))] = t
        tries.append(((rho, fo, fs), t))
        if stop_if_unreliable and len(tries) == 1 and _numerically_unreliable(t.res):
            break  # the first attempt already failed numerically: the caller changes domain
        if tuning:
            a = t.summary()
            prog.note(f"rho {rho:g}, observer x{fo:g}, loop speed x{fs:g}: synthesis {a['status']}, "
                      f"deployed loop {'proved' if a['proved'] else 'not proved'}"
                      + ("" if a["proved"] or not getattr(t.cert, "sets", None) else
                         f" (failed: {', '.join(s.name for s in t.cert.sets if not s.proved) or 'none'})")
                      + (f", noise-to-control gain {a['max_noise_to_control_gain']:.3g} (limit "
                         f"{_fmt_lim(loop_limits.get('noise_to_control_gain'))}), disk margin "
                         f"{a['min_disk_margin']:.3g} (limit {_fmt_lim(loop_limits.get('min_disk_margin'))})"
                         if t.section is not None else ""))
        if t.meets(loop_limits) or t.section is None:
            break  # met, or no controller at all: the effort weight does not change the region's feasibility
    chosen, best = next((x for x in tries if x[1].meets(loop_limits)), None) or max(
        (x for x in tries if x[1].proved), key=lambda x: _closeness(x[1], loop_limits), default=None) or min(
        (x for x in tries if x[1].res.status == "certified" and x[1].cert is not None),
        key=lambda x: max(x[1].cert.vertex_spectral_radius, default=math.inf), default=tries[0])
    setup(*chosen)
    if tuning:
        tried = "; ".join(f"({r:g}, {a:g}, {b:g}): "
                          + ("meets" if t.meets(loop_limits) else "proved" if t.proved else t.res.status)
                          for (r, a, b), t in tries)
        rule = ("tuned: the first (effort weight, observer-speed factor, loop-speed factor) of "
                + ", ".join(f"({r:g}, {a:g}, {b:g})" for r, a, b in steps)
                + " (normalized units; Bryson's rule first, then heavier effort penalties, slower observers "
                  "and slower loops) for which the deployed loop is proved stable on the polytope and meets "
                  "the noise-to-control and disk-margin requirements on every vertex; tried " + tried)
        if free["rho"]:
            derived.set("polytope.rho", chosen[0], rule)
        for key, name, f in (("lmi.observer.alpha", "obs", chosen[1]),
                             ("lmi.region.alpha", "speed", chosen[2])):
            if free[name] and f != 1.0 and start[name] not in (None, NONE):
                derived.set(key, values[key], derived.rules.get(key, "") + f"; x{f:g} by the tuning ({rule})")
    best.history = [t for _, t in tries]
    return best


def _rank(t: _Tuned, limits: dict) -> tuple:
    """Order of preference between designs: meets the loop requirements, proved, synthesis
    certified, then how close it comes to the limits."""
    return (t.meets(limits), t.proved, t.res.status == "certified",
            _closeness(t, limits) if t.proved else 0.0)


def _numerically_unreliable(res) -> bool:
    """True when a synthesis failed for numerical reasons, not because the request is infeasible:
    an uncertified solution, a solver error, or an infeasibility its diagnostics re-solved as
    feasible."""
    if res.status in ("uncertified", "solver_error"):
        return True
    diag = res.diagnostics or {}
    hints = diag.get("suggestions") or []
    return res.status == "infeasible" and (bool(diag.get("unproved"))
                                           or any("failure was numerical" in h for h in hints))


def _closeness(t: _Tuned, limits: dict) -> float:
    """How close a proved design comes to its loop requirements: the smallest limit ratio (> 1 met)."""
    ratios = []
    ng, dm = limits.get("noise_to_control_gain"), limits.get("min_disk_margin")
    if ng is not None and t.noise_gains:
        ratios.append(ng / max(max(t.noise_gains), 1e-300))
    if dm is not None and t.disk_margins:
        ratios.append(min(t.disk_margins) / dm)
    return min(ratios) if ratios else 1.0


def _fmt_lim(x) -> str:
    return "none" if x is None else f"{x:.3g}"


#: Safety factor applied to a feasibility boundary found by the diagnostics when a derived
#: region piece is relaxed (decay and damping: a fraction of the largest feasible value;
#: disk radius: a multiple of the smallest feasible one).
BACKOFF = 0.8


def _derived_relaxation(res, derived, prefix):
    """``(key, value, why)``: relax the first derived region piece the diagnostics found a verified
    feasible boundary for (with the other pieces kept), or None."""
    for rel in (res.diagnostics or {}).get("relaxations", []):
        key = rel.get("key")
        if key not in derived.values or not rel.get("verified") or rel.get("other_pieces_removed"):
            continue
        b = float(rel["boundary"])
        if key.endswith("disk_radius"):
            return key, b / BACKOFF, (f"backed off to {1 / BACKOFF:g} x the smallest feasible radius {b:.4g} "
                                      "(verified by the diagnostics)")
        return key, BACKOFF * b, (f"backed off to {BACKOFF:g} x the largest feasible value {b:.4g} "
                                  "(verified by the diagnostics)")
    return None


# ---------------------------------------------------------------------------------------
# stage 4: the deployed controller and its certificate
# ---------------------------------------------------------------------------------------
def _vertex_models_physical(poly, values, domain):
    """Vertex plants in deviation units of the sensor and actuator, common basis:
    ``(A, B, C, D)`` continuous or ``(A, B, C)`` sampled triples."""
    su, sy = _scales(values)
    out = []
    for v in poly.vertices:
        if domain == "continuous":
            out.append((v.A, v.B2 / su, v.measurement * sy, v.D12 * sy / su))
        else:
            out.append((v.A, v.B2 / su, v.measurement * sy))
    return out


def _sampled_triples(vertices, dt, domain):
    """Strictly proper sampled triples of the vertex plants (the plants the loop really sees)."""
    from identification.sampled import SampledModel

    if domain == "discrete":
        return [tuple(np.asarray(x, dtype=float) for x in v) for v in vertices]
    return [SampledModel.from_continuous(A, B, C, D, dt).augmented() for A, B, C, D in vertices]


def _deployed_section(poly, res, obs, values, domain) -> dict | None:
    """The runtime's ``lmi.controller`` section in physical deviation units, or None.

    The design is in normalized units (``u_n = du / input_scale``, ``y_n = dy / output_scale``);
    the controller ``xi+ = F xi + Gu u_n + Gy y_n``, ``u_n = K xi + Kq q_n`` becomes, with
    ``q = output_scale q_n`` the integral of ``y − r`` in output units,
    ``Gu / input_scale``, ``Gy / output_scale``, ``input_scale K``, ``input_scale Kq / output_scale``.
    """
    from .control.deploy import continuous_controller, discrete_controller

    if res.K is None or obs.L is None:
        return None
    su, sy = _scales(values)
    dt = values["controller.dt"]
    K = np.asarray(res.K, dtype=float).reshape(1, -1)
    integ = bool(values["lmi.integral_action"])
    Kx, Kq = (K[:, :-1], float(K[0, -1])) if integ else (K, None)
    if domain == "continuous":
        A, B, C, D = _centre_continuous(poly)
        sec = continuous_controller(A, B, C, D, obs.L, Kx, dt, Kq=Kq)
    else:
        sec = discrete_controller(_centre_sampled(poly, dt), obs.L, Kx, Kq=Kq)
    sec = dict(sec)
    sec["Gu"] = (np.asarray(sec["Gu"], dtype=float) / su).tolist()
    sec["Gy"] = (np.asarray(sec["Gy"], dtype=float) / sy).tolist()
    sec["K"] = (np.asarray(sec["K"], dtype=float) * su).tolist()
    if sec.get("integrator"):
        sec["integrator"] = {**sec["integrator"], "Kq": float(sec["integrator"]["Kq"]) * su / sy}
    return sec


def _centre_continuous(poly):
    """Observer model of the continuous domain: the centre of the polytope (vertex mean)."""
    A = np.mean([v.A for v in poly.vertices], axis=0)
    B = np.mean([v.B2 for v in poly.vertices], axis=0)
    C = np.mean([v.measurement for v in poly.vertices], axis=0)
    D = np.mean([v.D12 for v in poly.vertices], axis=0)
    return A, B, C, D


def _centre_sampled(poly, dt):
    """Observer model of the discrete domain: the centre of the polytope as a SampledModel
    (delay-free part ``n = poly.plant_states``, input memory the remaining states)."""
    from identification.sampled import SampledModel

    n = poly.plant_states
    A, B, C, _ = _centre_continuous(poly)
    Gamma = np.hstack([B[:n], A[:n, n:]])
    J = np.hstack([np.zeros((1, 1)), C[:, n:]])
    return SampledModel(A[:n, :n], Gamma, C[:, :n], J, dt, label="centre")


_LOOP = ("the sampled output-feedback LMI loop as the runtime runs it ({parts}, saturation-free) at "
         "dt = {dt:g} s")


@dataclass(frozen=True)
class _DataSets:
    """What the data give beyond the control models: the full-order identified models and each
    control model's uncertainty bound (:mod:`identification.uncertainty`), in the models' order."""

    full: tuple
    bounds: tuple
    control: tuple
    _sampled: dict = field(default_factory=dict, repr=False, compare=False)

    def sampled(self, dt: float) -> tuple[list, list]:
        """``(full, control)``: ``[(name, SampledModel)]`` of the full and the control models at
        the controller rate, computed once per ``dt`` (the tuning ladder certifies many
        designs against the same models)."""
        if dt not in self._sampled:
            self._sampled[dt] = ([(m.name, m.sampled(dt)) for m in self.full],
                                 [(m.name, m.sampled(dt)) for m in self.control])
        return self._sampled[dt]


def _data_sets(full_models, models, reductions) -> _DataSets:
    """The full models and the uncertainty bound of each control model against its data."""
    from identification.uncertainty import uncertainty_bounds

    bounds = uncertainty_bounds(full_models, None if reductions is None else models)
    return _DataSets(tuple(full_models), tuple(bounds), tuple(models))


def _loop_certificate(section, vertices, values, domain, labels, *, models=None, data=None):
    """Proof that the deployed loop is stable on the plant set (:mod:`designer.analysis.loop`).

    The certified plant set is, in both domains, the convex hull of the ZOH-sampled vertex
    models (the polytope the discrete design works on; the loop is affine in them): a common or
    parameter-dependent quadratic Lyapunov function on the vertices, or one per piece of a
    partition of the simplex, proves it. (The sampled images of a *continuous* polytope are
    another interpolation between the same payloads; ``designer.analysis.loop.certify_grid``
    can check them, at a cost the design does not pay by default.)

    With ``data`` (:class:`_DataSets`) and the control ``models``, the certificate is that of
    :func:`designer.analysis.data_certificate.data_certificate`: (a) the hull, (b) every
    full-order identified model sampled at the controller rate, (c) the small-gain test of each
    control model (sampled at the controller rate) against its uncertainty bound; proved only
    when all three are (``certificate.uncertainty = "reported"``: (c) reported, not required).

    Returns
    -------
    (cert, Ms)
        The certificate and the closed-loop matrices of the vertices, a list of (n, n) arrays.
    """
    from .analysis.data_certificate import data_certificate, full_model_stability, robust_stability
    from .analysis.loop import certify_vertices
    from .control.deploy import closed_loop_matrix

    dt = values["controller.dt"]
    parts = "observer, error integrator and input memory" if section.get("integrator") else \
        "observer and input memory"
    loop = _LOOP.format(dt=dt, parts=parts)
    triples = _sampled_triples(vertices, dt, domain)
    Ms = [closed_loop_matrix(t, section, dt) for t in triples]
    hull = ("plant in the convex hull of the " + str(len(labels)) + " sampled vertex models ("
            + ", ".join(labels) + ")")
    cert = certify_vertices(np.array(Ms), loop=loop, plant_set=hull)
    if data is None or models is None:
        return cert, Ms
    full_sampled, control_sampled = data.sampled(dt)
    full = full_model_stability(section, full_sampled, dt)
    robust = robust_stability(section, control_sampled, list(data.bounds), dt)
    return data_certificate(cert, full, robust,
                            require_robust=values.get("certificate.uncertainty", "required")
                            != "reported"), Ms


def _continuous_plants(models, vertices, domain) -> list:
    """Per vertex, ``((A, B, C, D), dead_time_s)`` of the continuous delay-free plant whose ZOH
    is the sampled vertex (the exact sampled delay margin needs it), or None when unknown: the
    vertex itself in the continuous domain, the control model's delay-free part and dead time
    (physical units, the model the discrete polytope sampled) in the discrete domain."""
    if domain == "continuous":
        return [(tuple(v), 0.0) for v in vertices]
    out = []
    for m in models:
        c = getattr(m, "delay_free", None)
        dead = float(getattr(m, "dead_time_s", 0.0) or 0.0)
        out.append(None if c is None else ((c.A, c.B, c.C, c.D), dead))
    return out


def _robustness(section, plants, values, continuous=None):
    """Margins and peak sensitivities of the deployed LMI loop per plant (analysis.margins).

    ``continuous`` (from :func:`_continuous_plants`, one entry per plant) makes the delay margin
    exact for fractional delays; an entry that is None, or whose ZOH is not the sampled plant,
    falls back to whole samples exact and the fraction from the phase condition (the row's
    ``delay_margin_method`` says which)."""
    from identification.errors import DimensionError

    from .analysis.margins import loop_margins
    from .control.deploy import controller_state_space

    dt = values["controller.dt"]
    Ac, By, _Br, Cc, Dy = controller_state_space(section, dt)
    rows, curves, poles = [], [], []
    for i, (lab, triple) in enumerate(plants):
        cont = None if continuous is None else continuous[i]
        try:
            m = loop_margins(triple, (Ac, By, Cc, Dy), dt, label=lab,
                             continuous=None if cont is None else cont[0],
                             dead_time_s=0.0 if cont is None else cont[1])
        except DimensionError:  # the continuous model is not this sampled vertex: no exact fraction
            m = loop_margins(triple, (Ac, By, Cc, Dy), dt, label=lab)
        rows.append(m.robustness_row())
        curves.append(m.frequency_row())
        poles.append(m.z_poles_row())
    return rows, curves, poles


#: What ``lmi.bounds.deployed`` bounds (gains.json).
DEPLOYED_CHANNEL = ("the deployed sampled loop as the runtime runs it, from a load disturbance at the plant "
                    "input (actuator units) to the output error y - r (sensor units): the synthesis's "
                    "w -> z channel (w enters like u, z = y) in user units; the largest verified norm over "
                    "the vertices")


def _deployed_bounds(section, plants, dt, scales=None) -> dict:
    """``lmi.bounds.deployed``: the worst vertex's H∞ and H2 norms of the deployed sampled loop
    on the synthesis's channel (input disturbance to output error, user units), each with the
    vertex it comes from; None (both) when there is no deployed controller.

    Parameters
    ----------
    section : dict or None
        ``lmi.controller``.
    plants : list of (str, (A, B, C))
        Labelled strictly proper sampled vertex plants, deviation units.
    dt : float
        Controller sample time, s.
    scales : (input_scale, output_scale), optional
        The polytope's normalization: ``normalized.{hinf, h2}`` are then the same norms in the
        synthesis's normalized units (``input_scale / output_scale`` times), comparable with
        ``lmi.bounds.synthesis``.
    """
    from .analysis.norms import h2_norm_discrete, hinf_norm_discrete
    from .control.deploy import closed_loop_system

    out = {"hinf": None, "h2": None, "hinf_plant": None, "h2_plant": None, "channel": DEPLOYED_CHANNEL,
           "vertices": []}
    if section is None or not plants:
        return out
    for lab, t in plants:
        A, B, C, D = closed_loop_system(t, section, dt)
        ch = (A, B[:, :1], C[:1], D[:1, :1])  # d_in -> e
        out["vertices"].append({"plant": lab, "hinf": float(hinf_norm_discrete(*ch)),
                                "h2": float(h2_norm_discrete(*ch))})
    for key in ("hinf", "h2"):
        worst = max(out["vertices"], key=lambda r: r[key])
        out[key], out[f"{key}_plant"] = worst[key], worst["plant"]
    if scales is not None:
        f = float(scales[0]) / float(scales[1])
        out["normalized"] = {"hinf": out["hinf"] * f, "h2": out["h2"] * f,
                             "rule": "x input_scale / output_scale: the synthesis's normalized units"}
    return out


# ---------------------------------------------------------------------------------------
# stage 5: RFL
# ---------------------------------------------------------------------------------------
def _rfl_design(models, values):
    from .control.laws import chain_gains, choose_relative_degree, rfl_section
    from .defaults import derive_lipschitz

    names = [m.name for m in models]
    band = tuple(values["rfl.band"])
    nominal = values["rfl.nominal"]
    nominal_idx = names.index(nominal) if nominal is not None else None
    choice = choose_relative_degree([m.continuous for m in models], band=band, nominal=nominal_idx,
                                    names=names, warn=False)
    r = choice.r if values["rfl.relative_degree"] is None else int(values["rfl.relative_degree"])
    b0s = np.array([res.fit(r).b0 for res in choice.fits])
    if values["rfl.b0"] is None:
        b0 = float(b0s[nominal_idx]) if nominal_idx is not None else float(np.median(b0s))
    else:
        b0 = float(values["rfl.b0"])
    poles = values["rfl.poles"][:r]
    k = chain_gains(poles)
    order = values["rfl.observer_order"] or r + 1
    L, L_rule = values["rfl.lipschitz"], None
    if L is None:
        u_half = 0.5 * (values["controller.u_max"] - values["controller.u_min"])
        L, L_rule = derive_lipschitz(b0, u_half, abs(poles[0]))
    section = rfl_section(relative_degree=r, b0=b0, k=k, order=order, L=L, substeps=values["rfl.substeps"])
    section["poles"] = list(poles)
    section["band"] = list(band)
    section["chain_fit"] = [
        {"model": name, "r": f.r, "b0": f.b0, "fit_percent": f.fit_percent}
        for name, res in zip(names, choice.fits, strict=True) for f in res.fits]
    section["b0_per_model"] = b0s.tolist()
    section["selection"] = "auto" if values["rfl.relative_degree"] is None else "config"
    return section, choice, L_rule


# ---------------------------------------------------------------------------------------
# stage 5b: the robust PID(F) baseline
# ---------------------------------------------------------------------------------------
#: Åström & Hägglund's (2006, §7) robust sensitivity bound, the default of ``pid.ms``/``pid.mt``.
PID_M_DEFAULT = 1.4
_PID_LOOP = ("the sampled PID(F) loop as the runtime runs it (integral, filtered derivative; "
             "saturation-free) at dt = {dt:g} s")


@dataclass
class _Pid:
    """The PID stage's result: the tuner's design, the ``gains.json`` section, the linear
    controller ``(Ac, Bc, Cc, Dc)`` from the measurement to the command (deviation units), its
    certificate, and per vertex its margins rows, frequency curves and closed-loop poles."""

    design: object
    section: dict
    controller: tuple | None = None
    cert: object = None
    rows: list = field(default_factory=list)
    curves: list = field(default_factory=list)
    z_poles: list = field(default_factory=list)


def _pid_targets(cfg, values, derived, loop_limits) -> dict:
    """``(ms, mt, noise_to_control)`` of the PID tuning, derived from the LMI's loop
    requirements where the config leaves them open (each recorded with its rule)."""
    dm = loop_limits.get("min_disk_margin")
    cap = math.inf if not dm else 1.0 / dm
    out = {}
    for key in ("ms", "mt"):
        v = values[f"pid.{key}"]
        if v == NONE:
            out[key] = None
            continue
        if v is None:
            v = min(PID_M_DEFAULT, cap)
            derived.set(f"pid.{key}", v,
                        f"min({PID_M_DEFAULT:g}, 1 / requirements.min_disk_margin = {cap:.4g}): the "
                        "robust bound of Åström & Hägglund (2006), and Ms + Mt <= 2 / min_disk_margin "
                        "guarantees the symmetric disk margin 1/||S - 1/2|| >= min_disk_margin "
                        "(S - 1/2 = (S - T)/2)")
        elif not v > 1.0:
            raise ConfigError(f"{cfg.label()}: key 'pid.{key}': expected a number > 1, got {v!r}")
        out[key] = float(v)
    if out["ms"] is None:
        raise ConfigError(f"{cfg.label()}: key 'pid.ms': expected a number > 1 (the |S| bound cannot be "
                          "switched off), got 'none'")
    out["noise_to_control"] = loop_limits.get("noise_to_control_gain")
    return out


#: Plants added to the tuner's constraint set per round, and the most rounds.
_PID_ADD, _PID_ROUNDS = 3, 6
#: Relative excess over a bound that a plant may show on the dense check grid: the constrained
#: plants meet the bounds on the design grid only, and their peaks between its points exceed
#: them by this order.
_PID_CHECK_TOL = 0.01
_PID_CHECK_RULE = (
    f"the tuner constrains the vertices (on its design grid) and then, round by round, the {_PID_ADD} "
    "other plants that exceed a bound most (|S|, |T| or |K S| above it by more than "
    f"{100 * _PID_CHECK_TOL:g} % on a 4x denser grid, or an unstable loop) until every plant meets them "
    f"(at most {_PID_ROUNDS} rounds): the same constraints on every plant at a fraction of the cost of "
    "one program over all of them; the |K S| bound (second-order cones, the costly part) enters the "
    "programs only once a plant exceeds it")


def _pid_peaks(A, B, C, gains, dt, w):
    """Peaks of ``|S|``, ``|T|``, ``|K S|`` on the grid ``w`` and the closed-loop spectral radius
    of the PID loop with each plant of the stacks ``A (S, n, n)``, ``B (S, n)``, ``C (S, n)``
    (strictly proper, deviation units): one batched evaluation for all plants (the tuner's
    :func:`designer.control.pid.loop_margins` per plant, vectorized).

    Returns
    -------
    ms, mt, ks, rho : ndarray, shape (S,)
    """
    S, n = A.shape[0], A.shape[1]
    z = np.exp(1j * w * dt)
    M = z[None, :, None, None] * np.eye(n) - A[:, None]
    x = np.linalg.solve(M, np.broadcast_to(B[:, None, :, None], (S, w.size, n, 1)).astype(complex))
    P = np.einsum("sn,swn->sw", C, x[..., 0])
    num, den = gains.discrete(dt).num[0][0], gains.discrete(dt).den[0][0]
    K = np.polyval(num, z) / np.polyval(den, z)
    L = P * K[None]
    Sf = 1.0 / (1.0 + L)
    k2 = gains.discrete_2dof(dt)
    Ac, Bc, Cc, Dc = (np.asarray(k2.A), np.asarray(k2.B)[:, 1], np.asarray(k2.C)[0], float(k2.D[0, 1]))
    nc = Ac.shape[0]
    Acl = np.zeros((S, n + nc, n + nc))
    Acl[:, :n, :n] = A + Dc * np.einsum("si,sj->sij", B, C)
    Acl[:, :n, n:] = np.einsum("si,j->sij", B, Cc)
    Acl[:, n:, :n] = np.einsum("i,sj->sij", Bc, C)
    Acl[:, n:, n:] = Ac
    rho = np.max(np.abs(np.linalg.eigvals(Acl)), axis=1)
    return (np.max(np.abs(Sf), axis=1), np.max(np.abs(L * Sf), axis=1),
            np.max(np.abs(K[None] * Sf), axis=1), rho)


def _tune_over(stacks, n_vertex, dt, targets, values, prog):
    """``(design, active, worst)``: :func:`designer.control.pid.tune_pid` over the plants of
    ``stacks`` (``A, B, C``) by constraint generation (:data:`_PID_CHECK_RULE`); ``worst`` are
    the largest peaks over every plant (``ms``, ``mt``, ``ks``, ``spectral_radius``)."""
    import control

    from .control.pid import tune_pid

    A, B, C = stacks
    ms, mt, ks = targets["ms"], targets["mt"], targets["noise_to_control"]
    active = list(range(n_vertex))
    design, worst, with_ks = None, {}, False
    for rnd in range(1, _PID_ROUNDS + 1):
        systems = [control.ss(A[i], B[i].reshape(-1, 1), C[i].reshape(1, -1), 0.0, dt) for i in active]
        design = tune_pid(systems, dt=dt, ms=ms, mt=mt, objective=values["pid.objective"],
                          noise_to_control=ks if with_ks else None, structure=values["pid.structure"])
        if design.gains is None:
            break
        w = np.geomspace(design.w[0], design.w[-1], 4 * design.w.size)
        pms, pmt, pks, rho = _pid_peaks(A, B, C, design.gains, dt, w)
        e = np.maximum.reduce([pms / ms, pmt / mt if mt else 0 * pms, pks / ks if ks else 0 * pms])
        e[rho >= 1.0] = np.inf
        excess = [(float(e[i]), i) for i in np.flatnonzero(e > 1.0 + _PID_CHECK_TOL)]
        worst = {"ms": float(pms.max()), "mt": float(pmt.max()), "ks": float(pks.max()),
                 "spectral_radius": float(rho.max()), "rounds": rnd, "noise_bound_in_program": with_ks}
        prog.note(f"PID round {rnd}: {len(active)} constrained plants, {design.status}; worst |S| "
                  f"{worst['ms']:.3g}, |T| {worst['mt']:.3g}, |KS| {worst['ks']:.3g} over {A.shape[0]} "
                  f"plants; {len(excess)} beyond")
        if ks and not with_ks and pks.max() > ks * (1.0 + _PID_CHECK_TOL):
            with_ks = True  # the noise bound binds: tune again with it (second-order cones)
            continue
        new = [i for _, i in sorted(excess, reverse=True) if i not in active][:_PID_ADD]
        if not new:  # none, or only constrained plants between their design-grid points
            break
        active += new
    return design, active, worst


def _pid_stage(cfg, values, derived, plant_set, dt, loop_limits, prog, *, labels, vertices, domain,
               data) -> _Pid:
    """Tune one PID(F) over every vertex and interior check plant of the validation (sampled at
    ``controller.dt``, physical deviation units) by :func:`designer.control.pid.tune_pid`, from
    SIMC, with ``|S| <= pid.ms``, ``|T| <= pid.mt`` and ``|K S| <= noise_to_control_gain`` (the
    LMI's loop requirements: the peak of ``|K S|`` bounds the H2 norm the requirement limits);
    then its certificate (:func:`_pid_certificate`) and margins rows per vertex."""
    from .analysis.margins import loop_margins, loop_matrices
    from .analysis.norms import h2_norm_discrete
    from .simulation.closed_loop import discrete_plants

    targets = _pid_targets(cfg, values, derived, loop_limits)
    stacks = discrete_plants(plant_set.arrays, dt)
    design, active, worst = _tune_over(stacks, len(labels), dt, targets, values, prog)
    tuning = {"status": design.status, "reason": design.reason, "objective": design.objective,
              "structure": values["pid.structure"], "targets": dict(design.targets),
              "achieved": ({"ms": worst["ms"], "mt": worst["mt"], "ks": worst["ks"]}
                           if design.gains else None),
              "start": None if design.start is None else design.start.to_dict(),
              "start_rule": "SIMC (Skogestad 2003) on the half-rule model of each plant, the smallest ki, "
                            "slowed until it meets the constraints",
              "plants": int(stacks[0].shape[0]), "constrained_plants": [plant_set.labels[i] for i in active],
              "check": worst, "check_rule": _PID_CHECK_RULE,
              "iterations": design.iterations, "solve_time_s": design.solve_time_s,
              "noise_rule": "|K S| <= requirements.noise_to_control_gain at every frequency, which "
                            "bounds the H2 norm (std(u) / std(noise)) the requirement limits"}
    if design.gains is None or design.status in ("unstable", "solver_error"):
        return _Pid(design, {"status": "solver_error" if design.status == "solver_error" else "infeasible",
                             "tuning": tuning})
    sec = design.section(anti_windup=values["pid.anti_windup"])
    for k in ("status", "reason", "objective", "targets", "achieved"):
        sec.pop(k, None)
    sec["tuning"] = tuning
    ss2 = design.gains.discrete_2dof(dt)
    ctrl = (np.asarray(ss2.A), np.asarray(ss2.B)[:, 1:2], np.asarray(ss2.C), np.asarray(ss2.D)[:, 1:2])
    out = _Pid(design, sec, ctrl)
    triples = _sampled_triples(vertices, dt, domain)
    out.cert = _pid_certificate(ctrl, triples, values, labels, dt, data)
    sec["status"] = "certified" if out.cert.proved else "uncertified"
    prog.note(f"PID deployed loop {'proved' if out.cert.proved else 'not proved'} ({out.cert.method})")
    for lab, t in zip(labels, triples, strict=True):
        # the delay margin from the sampled plant (whole samples exact, the fraction from the phase
        # condition; the row's delay_margin_method says so): the PID's slow loop tolerates tens of
        # samples, whose exact fractional scan would cost more than the whole design
        m = loop_margins(t, ctrl, dt, label=lab)
        row = m.robustness_row()
        KS = loop_matrices(t, ctrl)["KS"]
        row["noise_to_control_gain"] = float(h2_norm_discrete(*KS))
        out.rows.append(row)
        out.curves.append(m.frequency_row())
        out.z_poles.append(m.z_poles_row())
    return out


def _pid_certificate(ctrl, triples, values, labels, dt, data):
    """The deployed-loop certificate of the PID, as the LMI's (:func:`_loop_certificate`): (a) the
    hull of the sampled vertices (:func:`designer.analysis.loop.certify_vertices`), (b) every
    full-order model, (c) the uncertainty bound (:mod:`designer.analysis.data_certificate`, which
    takes any linear controller).

    The PID has a direct feedthrough ``Dc``: the closed-loop matrix ``[[A + B Dc C, B Cc],
    [Bc C, Ac]]`` is affine in the vertex weights only when ``B`` or ``C`` is common to the
    vertices (the LMI controller is strictly proper: always affine). Otherwise the hull's
    vertex certificate does not apply, and set (a) is the vertices' closed-loop spectral radii
    (stated as such, not proved on the hull)."""
    from .analysis.data_certificate import data_certificate, full_model_stability, robust_stability
    from .analysis.loop import certify_vertices
    from .analysis.margins import loop_matrices

    Ms = np.array([loop_matrices(t, ctrl)["Acl"] for t in triples])
    Bs = np.array([np.asarray(t[1], float).reshape(-1) for t in triples])
    Cs = np.array([np.asarray(t[2], float).reshape(-1) for t in triples])
    affine = bool(np.allclose(Bs, Bs[0], rtol=1e-12, atol=0) or np.allclose(Cs, Cs[0], rtol=1e-12, atol=0))
    loop = _PID_LOOP.format(dt=dt)
    if affine:
        hull = ("plant in the convex hull of the " + str(len(labels)) + " sampled vertex models ("
                + ", ".join(labels) + ")")
    else:
        hull = ("the " + str(len(labels)) + " sampled vertex models (" + ", ".join(labels) + ") only: the "
                "PID's feedthrough makes the loop bilinear in B and C, which both vary, so the vertex "
                "certificate does not extend to the hull")
    cert = (certify_vertices(Ms, loop=loop, plant_set=hull) if affine
            else _vertex_only(Ms, labels, loop, hull))
    if data is None:
        return cert
    full_sampled, control_sampled = data.sampled(dt)
    full = full_model_stability(ctrl, full_sampled, dt)
    robust = robust_stability(ctrl, control_sampled, list(data.bounds), dt)
    return data_certificate(cert, full, robust,
                            require_robust=values.get("certificate.uncertainty", "required") != "reported")


def _vertex_only(Ms, labels, loop, plant_set):
    """What the vertices alone show (each loop's spectral radius), as a LoopCertificate that
    does not claim the hull (``proved`` False)."""
    from .analysis.loop import LoopCertificate

    radii = tuple(float(np.max(np.abs(np.linalg.eigvals(M)))) for M in Ms)
    st = (f"{loop}: closed-loop spectral radius per vertex "
          + ", ".join(f"{lab} {r:.4f}" for lab, r in zip(labels, radii, strict=True))
          + ("; every vertex loop is stable" if max(radii) < 1.0 else "; NOT stable")
          + " (no proof for the plants between the vertices)")
    return LoopCertificate(proved=False, method="vertex eigenvalues", statement=st, loop=loop,
                           plant_set=plant_set, n_vertices=len(radii), order=int(Ms.shape[1]),
                           vertex_spectral_radius=radii, check_max_spectral_radius=max(radii))


def _thesis_rfl_section(models, values, nominal_idx: int):
    from .control.laws import chain_gains, rfl_section

    m = models[nominal_idx].continuous
    b0 = float((m.C @ m.A @ m.A @ m.B).item())
    L = values["rfl.lipschitz"] if values["rfl.lipschitz"] is not None else 50.0
    sec = rfl_section(relative_degree=THESIS_RFL["relative_degree"], b0=b0,
                      k=chain_gains(THESIS_RFL["poles"]), order=3, L=L,
                      lambdas=THESIS_RFL["lambda"], lambda_form="recursive", substeps=values["rfl.substeps"])
    sec["poles"] = list(THESIS_RFL["poles"])
    sec["b0_source"] = f"C A^2 B of model '{models[nominal_idx].name}' (thesis section 5.7.2)"
    return sec


def _assumption_checks(models, choice, rfl):
    checks = []
    for m in models:
        an = m.analysis
        rhp = an.zeros[an.zeros.real >= 0]
        checks.append({"check": "minimum phase", "model": m.name, "ok": bool(an.minimum_phase),
                       "detail": "no zeros in the closed right half-plane" if an.minimum_phase else
                       "zeros at " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in rhp) + " rad/s"})
    r = rfl["relative_degree"]
    for name, res, b0m in zip([m.name for m in models], choice.fits, rfl["b0_per_model"], strict=True):
        f = res.fit(r)
        checks.append({"check": f"chain fit y^({r}) = f + b0 u", "model": name,
                       "ok": bool(f.fit_percent >= 65.0),
                       "detail": f"fit {f.fit_percent:.1f} % over {rfl['band'][0]:.4g}-{rfl['band'][1]:.4g} "
                                 f"rad/s, b0 = {b0m:.4g}"})
        same_sign = np.sign(b0m) == np.sign(rfl["b0"])
        ratio = b0m / rfl["b0"]
        checks.append({"check": "b0 sign and ratio", "model": name,
                       "ok": bool(same_sign and 0 < ratio < 2),
                       "detail": f"b/b0 = {ratio:.3g} (RFL needs the same sign and roughly 0 < b/b0 < 2)"})
    return checks


# ---------------------------------------------------------------------------------------
# stage 6: scenarios, requirements, validation
# ---------------------------------------------------------------------------------------
def _closed_loop_speed(Ms, curves, dt, values, derived):
    """(sigma_cl, rule, omega_bw, rule) of the deployed LMI loop, or from the region."""
    if Ms:
        radii = [float(np.max(np.abs(np.linalg.eigvals(M)))) for M in Ms]
        worst = max(radii)
        if 0 < worst < 1:
            sigma = -math.log(worst) / dt
            srule = (f"slowest pole of the deployed LMI loop over the vertices (|z| = {worst:.6g}, "
                     f"sigma = -ln|z|/dt)")
        else:
            sigma, srule = None, None
    else:
        sigma, srule = None, None
    wbw, brule = None, None
    for c in curves or []:
        w, s = np.asarray(c.get("w", []), float), np.asarray(c.get("S_mag_db", []), float)
        above = np.flatnonzero(s >= -3.0)
        if w.size and above.size:
            wbw = float(w[above[0]]) if wbw is None else min(wbw, float(w[above[0]]))
    if wbw is not None:
        brule = "lowest frequency where |S| reaches -3 dB, over the vertices"
    a = _num(values["lmi.region.alpha"]) or derived.values.get("_omega_target") or 1.0
    if sigma is None:
        sigma, srule = a, f"the region's decay rate {a:.4g} 1/s (no deployed LMI loop to measure)"
    if wbw is None:
        wbw = derived.values.get("_omega_target") or a
        brule = "the target closed-loop speed (no deployed LMI loop to measure)"
    return sigma, srule, wbw, brule


def _scenarios_and_limits(cfg, values, derived, models, sigma, srule, wbw, brule):
    from .defaults import derive_requirements, derive_scenarios, plant_facts
    from .simulation.scenarios import Scenario

    facts = plant_facts(models)
    if cfg.scenarios is not None:
        dicts = [dict(s) for s in cfg.scenarios]
        for s in dicts:
            s.setdefault("onset_s", 0.0 if s["kind"] == "sine"
                         else max(10 * values["controller.dt"], 2.0 / sigma))
            s.setdefault("duration_s", s["onset_s"] + (max(6.0 / s["frequency_hz"], 12.0 / sigma)
                                                       if s["kind"] == "sine" else 12.0 / sigma))
    else:
        dicts, rules = derive_scenarios(values, facts, sigma_cl=sigma, omega_bw=wbw, sigma_rule=srule,
                                        bw_rule=brule)
        for name, rule in rules.items():
            derived.set(f"validation.scenarios.{name}", next(d for d in dicts if d["name"] == name), rule)
    a_region = _num(values["lmi.region.alpha"]) or 0.0
    a_obs = _num(values["lmi.observer.alpha"]) or a_region
    alpha_eff = min(x for x in (a_region, a_obs, sigma) if x and x > 0) if any(
        x and x > 0 for x in (a_region, a_obs, sigma)) else sigma
    limits, rules = derive_requirements(values, dicts, alpha_eff=alpha_eff,
                                        alpha_rule="the slowest of the region's, the observer's and the "
                                                   "deployed loop's decay rates")
    user = cfg.requirements or {}
    for sc in dicts:
        given = user.get(sc["name"], {})
        for key, val in given.items():
            limits["scenarios"][sc["name"]][key] = None if val == NONE else val
            rules["scenarios"][sc["name"]][key] = "set in the config"

    scenarios = [Scenario.from_dict(d, noise_std=values["validation.noise_std"]) for d in dicts]
    return scenarios, limits, rules


def requirement_rows(limits: dict, rules: dict) -> list[dict]:
    """``validation.requirements``: one ``{requirement, scenario, limit, sense, rule}`` per limit;
    ``scenario`` is "loop" for the loop requirements (every vertex of the deployed loop, as the
    verdict's failures name them), ``limit``
    None for a requirement switched off, ``sense`` "max" (value <= limit) or "min"."""
    rows = []
    for sc, reqs in limits["scenarios"].items():
        for name, lim in reqs.items():
            rows.append({"requirement": name, "scenario": sc, "limit": lim, "sense": "max",
                         "rule": rules["scenarios"][sc].get(name, "")})
    for name, lim in limits["loop"].items():
        rows.append({"requirement": name, "scenario": "loop", "limit": lim,
                     "sense": "min" if name.startswith("min_") else "max",
                     "rule": rules["loop"].get(name, "")})
    return rows


def _controllers(gains: dict, rfl: dict, thesis: dict | None):
    """(name, kind, gains document, description) of every controller to validate."""
    out = []
    if gains["lmi"].get("controller") is not None:
        out.append(("lmi", "lmi", gains,
                    "LMI state feedback (mixed H2/Hinf + pole region, integral action) with the robust "
                    "observer"))
    p = gains.get("pid")
    if p is not None and "kp" in p:
        ms = p["tuning"]["targets"]["ms"]
        out.append(("pid", "pid", gains,
                    f"robust PID(F) (convex-concave tuning over every plant, |S| <= {ms:.3g}): kp = "
                    f"{p['kp']:.4g}, ki = {p['ki']:.4g}, kd = {p['kd']:.4g}, tf = {p['tf']:.4g} s"))
    poles = ", ".join(f"{p:.4g}" for p in rfl["poles"])
    out.append(("rfl", "rfl", gains,
                f"RFL, r = {rfl['relative_degree']}, b0 = {rfl['b0']:.4g}, poles {poles}, HOSM observer"))
    if thesis is not None:
        out.append(("rfl_thesis", "rfl", {**gains, "rfl": thesis},
                    "thesis section 5.7.2: RFL r = 3, b0 = C A^2 B, poles -8, -10, -12, observer gains of "
                    "eq. 5.7.2"))
    return out


# ---------------------------------------------------------------------------------------
# stage 7: comparison and recommendation
# ---------------------------------------------------------------------------------------
#: Controllers from the simplest to commission to the most demanding, the order of the
#: recommendation: the PID has three states and three gains a commissioning engineer knows how
#: to read and retune on site, and no plant model inside; the LMI controller carries an
#: observer of the identified model (N + 1 states in the identification's basis) and is only
#: as good as that model; the RFL adds a discontinuous HOSM observer and has no stability
#: certificate at all (validated in simulation only); the thesis's RFL is a reference design.
SIMPLICITY = ("pid", "lmi", "rfl", "rfl_thesis")


def _worst(rows, key, *, sense="max"):
    """The largest (``sense="max"``) or smallest value of ``key`` over ``rows`` and its row;
    NaN (not measured) is skipped, ``inf`` (e.g. never settled) is the worst value there is."""
    vals = [(float(r[key]), r) for r in rows if isinstance(r.get(key), (int, float))
            and not isinstance(r.get(key), bool) and not math.isnan(r[key])]
    if not vals:
        return None, None
    v, r = (max if sense == "max" else min)(vals, key=lambda x: x[0])
    return float(v), r


def comparison(validation: dict, *, loop_rows: dict, deployable: dict | None = None) -> dict:
    """``validation.json`` ``comparison``: one row per validated controller and the recommendation.

    Each row: ``controller``, ``pass`` (its verdict), ``deployable`` (the runtime would load it:
    the verdict holds and, for the LMI, the design is certified), and the worst value over every
    plant and scenario of ``worst_settling_s``, ``peak_error`` (output units) and ``activity``
    (control total variation, input units), each with the plant and scenario it comes from;
    ``disk_margin`` (smallest over the vertices) and ``noise_to_control`` (largest std(u) /
    std(noise)) from ``robustness.<controller>`` (None for a controller without loop rows, the RFL).

    ``recommended`` is the first controller of :data:`SIMPLICITY` that is deployable (None when
    none is), ``reason`` says why.

    Parameters
    ----------
    validation : dict
        The validation document (``verdict``, ``metrics``).
    loop_rows : dict
        ``{controller: [robustness rows]}``.
    deployable : dict, optional
        ``{controller: bool}`` beyond the verdict (default: every controller that passes).
    """
    verdicts = validation.get("verdict") or {}
    metrics = validation.get("metrics") or []
    names = sorted(verdicts, key=lambda n: (SIMPLICITY.index(n) if n in SIMPLICITY else len(SIMPLICITY), n))
    rows = []
    for name in names:
        ms = [m for m in metrics if m["controller"] == name]
        row = {"controller": name, "pass": bool(verdicts[name]["pass"]),
               "deployable": bool(verdicts[name]["pass"]) and bool((deployable or {}).get(name, True))}
        for out_key, key in (("worst_settling_s", "settling_time_s"), ("peak_error", "peak_error"),
                             ("activity", "control_tv")):
            v, r = _worst(ms, key)
            row[out_key] = v
            row[f"{out_key}_at"] = None if r is None else {"plant": r["plant"], "scenario": r["scenario"]}
        lr = list(loop_rows.get(name) or [])
        v, r = _worst(lr, "disk_margin", sense="min")
        row["disk_margin"], row["disk_margin_at"] = v, None if r is None else r["plant"]
        v, r = _worst(lr, "noise_to_control_gain")
        row["noise_to_control"], row["noise_to_control_at"] = v, None if r is None else r["plant"]
        rows.append(row)
    rec, reason = recommend(rows)
    return {"rows": rows, "recommended": rec, "reason": reason, "order": list(SIMPLICITY)}


def recommend(rows: list[dict]) -> tuple[str | None, str]:
    """``(controller, reason)``: the simplest deployable controller of ``rows`` (order
    :data:`SIMPLICITY`), or ``(None, reason)`` when no controller passes."""
    order = {n: i for i, n in enumerate(SIMPLICITY)}
    ranked = sorted(rows, key=lambda r: order.get(r["controller"], len(order)))
    ok = [r for r in ranked if r["deployable"]]
    if not ok:
        failed = ", ".join(f"{r['controller']} ({'fails its verdict' if not r['pass'] else 'not certified'})"
                           for r in ranked)
        return None, f"no controller can be deployed: {failed}"
    best = ok[0]
    simpler = [r for r in ranked if order.get(r["controller"], 99) < order.get(best["controller"], 99)]
    why = {"pid": "three states and three gains, no plant model inside: the easiest to commission and retune",
           "lmi": "a certified model-based design (observer of the identified model, integral action)",
           "rfl": "the model-free RFL with the HOSM observer (validated in simulation only)",
           "rfl_thesis": "the thesis's reference RFL design (validated in simulation only)"}
    text = (f"'{best['controller']}' is the simplest controller that passes every requirement on every plant "
            f"({why.get(best['controller'], 'passes its verdict')})")
    if simpler:
        text += "; simpler ones fail: " + ", ".join(
            f"{r['controller']} ({'fails its verdict' if not r['pass'] else 'not certified'})"
            for r in simpler)
    return best["controller"], text


def _design_failure(comp: dict, lmi_failure: str | None) -> str | None:
    """The run's failure line: None when the recommended controller passes, else the LMI's
    failure (or the comparison's reason)."""
    if comp.get("recommended") is not None:
        return None
    return lmi_failure or comp.get("reason") or "no controller passes its verdict"


# ---------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------
def _lmi_status(res, obs, cert) -> tuple[str, dict]:
    """``(status, stages)``: certified when the synthesis, the observer and the deployed loop on
    the hull of the sampled vertices are."""
    proved = cert is not None and cert.proved
    stages = {"synthesis": res.status, "observer": obs.status,
              "deployed_loop": "not checked" if cert is None else ("proved" if proved else "not proved")}
    if res.status != "certified":
        status = res.status
    elif obs.status != "certified":
        status = "uncertified" if obs.status in ("uncertified", "infeasible") else obs.status
    elif not proved:
        status = "uncertified"
    else:
        status = "certified"
    return status, stages


def _failure_line(lmi_sec, verdicts, res, obs, cert) -> str | None:
    """One line naming the check that failed, with its value (None when the design holds)."""
    if lmi_sec["status"] != "certified":
        if res.status != "certified":
            hints = (res.diagnostics or {}).get("suggestions") or []
            failed = (res.diagnostics or {}).get("failed_checks") or []
            what = f"LMI state-feedback synthesis {res.status}" + (f" (failed checks: {', '.join(failed)})"
                                                                   if failed else "")
            return what + (f"; {hints[0]}" if hints else "")
        if obs.status != "certified":
            hints = (obs.diagnostics or {}).get("suggestions") or []
            return f"LMI observer synthesis {obs.status}" + (f"; {hints[0]}" if hints else "")
        failed = [c for c in (cert,) if c is not None and not c.proved]
        return "LMI deployed loop not proved stable: " + (failed[0].statement if failed else "no certificate")
    v = verdicts.get("lmi")
    if v is not None and not v["pass"]:
        if not v.get("failed"):
            return "LMI controller fails its verdict (no failed check recorded)"
        f = v["failed"][0]
        more = len(v["failed"]) - 1
        return (f"LMI controller fails requirement '{f['requirement']}' in scenario '{f['scenario']}' on "
                f"plant '{f['plant']}': {f['value']:.4g} vs limit {f['limit']:.4g}"
                + (f" (and {more} more failures)" if more else ""))
    return None


def run_design(cfg: DesignConfig, *, progress: _Progress | None = None, models=None) -> DesignResult:
    """Run the whole pipeline in memory. See the module docstring.

    ``progress`` (from :func:`progress_display`) prints one line per stage; None is silent.
    ``models`` (identified models of ``cfg.recordings``) skips the identification (sweeps).
    On a machine whose numba cache does not hold the validation kernel yet, it is compiled in a
    background process meanwhile (:mod:`designer.simulation.warmup`).
    """
    from .simulation import warmup

    compiling = warmup.start()
    try:
        return _run_design(cfg, progress, models, compiling)
    finally:
        compiling.close()


def _run_design(cfg, progress, models, compiling) -> DesignResult:
    from . import budget
    from .defaults import derive_defaults, loop_requirements
    from .simulation.scenarios import interior_plants, run_validation_suite

    prog = progress or _Progress(STAGES, enabled=False)
    found: list[str] = []
    with _capture_warnings(found):
        notes = []
        if models is None:
            with prog.stage("identification"):
                models, notes = _identify(cfg)
        full_models = models
        models, reductions = _reduce(cfg, models)
        data = _data_sets(full_models, models, reductions)
        domain, domain_rule = choose_domain(cfg.values, models)
        values, derived = derive_defaults(cfg, models, domain=domain)
        derived.set("lmi.domain", domain, domain_rule)
        budget.check_design(cfg, values, models)
        dt = values["controller.dt"]
        loop_limits, loop_rules = loop_requirements(values)
        with prog.stage(f"LMI synthesis ({domain}), observer and the deployed loop"):
            domain, values, derived, tuned, domain_rule = _lmi_in_domain(
                cfg, models, values, domain, derived, domain_rule, prog, loop_limits, data=data)
        poly, res, obs, section = tuned.poly, tuned.res, tuned.obs, tuned.section
        cert, Ms = tuned.cert, tuned.Ms
        labels = poly.labels
        vertices = _vertex_models_physical(poly, values, domain)
        rob_rows, curves, zpoles = [], [], []
        with prog.stage("robustness of the deployed loop"):
            labelled = list(zip(labels, _sampled_triples(vertices, dt, domain), strict=True))
            deployed_bounds = _deployed_bounds(section, labelled, dt, _scales(values))
            if section is not None:
                rob_rows, curves, zpoles = _robustness(section, labelled, values,
                                                       _continuous_plants(models, vertices, domain))
                for row, g in zip(rob_rows, tuned.noise_gains, strict=True):
                    row["noise_to_control_gain"] = g
        status, stages = _lmi_status(res, obs, cert)
        with prog.stage("robust feedback linearization design"):
            rfl, choice, L_rule = _rfl_design(models, values)
            if L_rule:
                derived.set("rfl.lipschitz", rfl["observer"]["L"], L_rule)
            names = [m.name for m in models]
            nominal = values["rfl.nominal"]
            nominal_idx = names.index(nominal) if nominal else 0
            thesis = (_thesis_rfl_section(models, values, nominal_idx) if values["rfl.compare_thesis"]
                      else None)
        plants = interior_plants(vertices, labels, count=values["validation.interior_points"],
                                 seed=values["validation.seed"])
        pid = None
        if values["pid.enabled"]:
            with prog.stage("robust PID(F) baseline over every vertex and interior plant"):
                pid = _pid_stage(cfg, values, derived, plants, dt, loop_limits, prog, labels=labels,
                                 vertices=vertices, domain=domain, data=data)
        sigma, srule, wbw, brule = _closed_loop_speed(Ms, curves, dt, values, derived)
        scenarios, limits, limit_rules = _scenarios_and_limits(cfg, values, derived, models, sigma, srule,
                                                               wbw, brule)
        budget.check_validation(values, scenarios,
                                n_plants=len(labels) + values["validation.interior_points"],
                                n_controllers=2 + (thesis is not None) + (pid is not None))
        gains = _gains_document(cfg, values, models, domain, poly, res, obs, section, status, stages, cert,
                                rfl, deployed_bounds, pid=pid)
        with prog.stage("closed-loop validation"):
            compiling.wait()
            loop_rows = {"lmi": rob_rows} if rob_rows else {}
            if pid is not None and pid.rows:
                loop_rows["pid"] = pid.rows
            validation = run_validation_suite(plants, _controllers(gains, rfl, thesis), scenarios,
                                              seed=values["validation.seed"], limits=limits["scenarios"],
                                              loop_rows=loop_rows, loop_limits=limits["loop"])
    verdicts = validation["verdict"]
    if section is None:
        verdicts["lmi"] = {"pass": False, "failed": [{"requirement": "a deployable LMI controller",
                                                       "scenario": "design", "plant": "all",
                                                       "value": math.nan, "limit": math.nan,
                                                       "ratio": math.inf}],
                           "worst": None, "checked": 0}
    if pid is not None and pid.controller is None:
        verdicts["pid"] = {"pass": False, "failed": [{"requirement": "a deployable PID controller",
                                                       "scenario": "design", "plant": "all",
                                                       "value": math.nan, "limit": math.nan,
                                                       "ratio": math.inf}],
                           "worst": None, "checked": 0}
    validation["requirements"] = requirement_rows(limits, limit_rules)
    validation["robustness"] = {"lmi": rob_rows} if rob_rows else {}
    validation["frequency"] = {"lmi": curves} if curves else {}
    validation["z_poles"] = {"lmi": zpoles} if zpoles else {}
    if pid is not None and pid.rows:
        validation["robustness"]["pid"] = pid.rows
        validation["frequency"]["pid"] = pid.curves
        validation["z_poles"]["pid"] = pid.z_poles
    validation["assumptions"] = _assumption_checks(models, choice, rfl)
    validation["derived"] = derived.to_dict()
    validation["units"] = _units(values)
    if thesis is not None:
        validation["thesis_rfl"] = thesis
    found += list(res.warnings) + list(obs.warnings if hasattr(obs, "warnings") else ()) + notes
    found += [f"RFL: {w}" for w in choice.warnings]
    found += [f"deployed-loop certificate: {w}" for c in (cert,) if c is not None for w in c.warnings]
    if pid is not None and pid.cert is not None:
        found += [f"PID deployed-loop certificate: {w}" for w in pid.cert.warnings]
    found += _saturation_warnings(validation["summary"])
    validation["comparison"] = comparison(validation, loop_rows=validation["robustness"],
                                          deployable={"lmi": gains["lmi"]["status"] == "certified"})
    lmi_failure = _failure_line(gains["lmi"], verdicts, res, obs, cert)
    failure = _design_failure(validation["comparison"], lmi_failure)
    if failure is None and lmi_failure is not None:
        found.append(f"the LMI design does not hold ({lmi_failure}); the recommended controller is "
                     f"'{validation['comparison']['recommended']}'")
    for name, v in verdicts.items():
        if not v["pass"] and name != "lmi" and v.get("failed"):
            f = v["failed"][0]
            found.append(f"controller '{name}' fails requirement '{f['requirement']}' in scenario "
                         f"'{f['scenario']}' on plant '{f['plant']}' ({f['value']:.4g} vs {f['limit']:.4g})"
                         + (f" and {len(v['failed']) - 1} more" if len(v["failed"]) > 1 else ""))
    warns = list(dict.fromkeys(found))
    validation["warnings"] = warns
    gains["verdict"] = {k: {"pass": v["pass"], "failed": v["failed"][:20], "failures": len(v["failed"]),
                            "worst": v["worst"]} for k, v in verdicts.items()}
    gains["warnings"] = warns
    gains["recommended"] = validation["comparison"]["recommended"]
    from .control.deploy import seal_gains

    gains = seal_gains(gains)
    synthesis_doc = res.to_dict()
    synthesis_doc["observer"] = obs.to_dict()
    synthesis_doc["domain_rule"] = domain_rule
    if cert is not None:
        synthesis_doc["deployed_loop"] = cert.to_dict()
    if pid is not None and pid.cert is not None:
        synthesis_doc["pid_deployed_loop"] = pid.cert.to_dict()
    models_doc = models_document(full_models, uncertainty=data.bounds)
    models_doc["units"] = _units(values)
    for entry, m, info in zip(models_doc["models"], models, reductions or [None] * len(models), strict=True):
        entry["control_model"] = {
            "reduction": None if info is None else info.to_dict(),
            "continuous": {"A": m.continuous.A, "B": m.continuous.B, "C": m.continuous.C, "D": m.continuous.D,
                           "poles": m.analysis.poles, "zeros": m.analysis.zeros},
            "delay_free": None if m.delay_free is None else {
                "A": m.delay_free.A, "B": m.delay_free.B, "C": m.delay_free.C, "D": m.delay_free.D},
            "dead_time_s": m.dead_time_s}
    return DesignResult(models=tuple(models), models_doc=models_doc, synthesis_doc=synthesis_doc,
                        gains_doc=gains, validation_doc=validation, ok=failure is None, failure=failure,
                        timings=prog.timings, warnings=tuple(warns), name=_design_name(cfg))


def _design_name(cfg: DesignConfig) -> str | None:
    """The config's ``name``; when left at its default, the name of the folder that holds the
    config file (``data/families/servo/config.toml``: "servo")."""
    name = cfg.get("name")
    if name == "design" and cfg.source is not None and cfg.source.parent.name:
        return cfg.source.parent.name
    return name


def _units(values) -> dict:
    return {"input": values["units.input"], "output": values["units.output"], "time": "s"}


def _gains_document(cfg, values, models, domain, poly, res, obs, section, status, stages, cert, rfl,
                    deployed_bounds=None, *, pid=None):
    proved = cert is not None and cert.proved  # the same rule as _lmi_status: one truth
    # bounds named for what they bound: the state feedback (normalized units) and the deployed loop
    bounds = {"synthesis": {"hinf": res.bounds.get("hinf"), "h2": res.bounds.get("h2")},
              "deployed": deployed_bounds or _deployed_bounds(None, [], values["controller.dt"])}
    lmi = {"status": status, "domain": domain, "stages": stages, "bounds": bounds,
           "controller": section,
           "design": {"K": None if res.K is None else np.asarray(res.K).tolist(),
                      "L": None if obs.L is None else np.asarray(obs.L).tolist(),
                      "basis": {"tag": poly.basis, **poly.basis_info},
                      "normalization": {"input_scale": values["polytope.input_scale"],
                                        "output_scale": values["polytope.output_scale"]},
                      "region": _region_spec(values, "lmi.region"),
                      "observer_region": _region_spec(values, "lmi.observer"),
                      "integral_action": values["lmi.integral_action"]}}
    rfl = {**rfl, "status": "uncertified",
           "certificate_note": "no stability certificate exists for the HOSM loop; validated in simulation "
                               "only"}
    doc = {
        "dt": values["controller.dt"],
        "units": _units(values),
        "operating_point": {"u0": values["operating_point.u0"], "y0": values["operating_point.y0"]},
        "actuator": {"u_min": values["controller.u_min"], "u_max": values["controller.u_max"]},
        "sensor": {"y_min": values["sensor.y_min"], "y_max": values["sensor.y_max"]},
        "plant_basis": {"description": str(poly.basis_info.get("description", poly.basis)), "tag": poly.basis,
                        "domain": domain, "normalization": {"input_scale": values["polytope.input_scale"],
                                                            "output_scale": values["polytope.output_scale"]},
                        "units": _units(values)},
        "lmi": lmi,
        "rfl": rfl,
        "certificate": {"lmi": None if cert is None else {
            "proved": proved, "method": cert.method, "statement": cert.statement,
            **({"sets": cert.sets_dicts()} if hasattr(cert, "sets_dicts") else {})},
            "rfl": None},
        "provenance": _provenance(cfg, values, models),
    }
    if pid is not None:
        doc["pid"] = pid.section
        c = pid.cert
        doc["certificate"]["pid"] = None if c is None else {
            "proved": bool(c.proved), "method": c.method, "statement": c.statement,
            **({"sets": c.sets_dicts()} if hasattr(c, "sets_dicts") else {})}
    return doc


#: Median fraction of saturated samples above which a controller is reported as saturating.
SATURATION_WARN = 0.5


def _saturation_warnings(summary) -> list[str]:
    out = []
    for row in summary:
        sat = (row.get("saturated_fraction") or {}).get("median")
        if sat is not None and sat > SATURATION_WARN:
            out.append(f"controller '{row['controller']}' holds the actuator at its limit in "
                       f"{100 * sat:.0f} % of the samples of scenario '{row['scenario']}' (median "
                       "over the plants): it is not operating as a linear design")
    return out


def _provenance(cfg: DesignConfig, values: dict, models) -> dict:
    from . import __version__

    return {
        "tool": "robust-designer",
        "tool_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "config_path": None if cfg.source is None else str(cfg.source),
        "config": {k: v for k, v in values.items()},
        "recordings": [
            {"name": m.name, "path": m.recording.path, "sha256": m.recording.sha256,
             "validation": None if m.validation_recording is None else
             {"path": m.validation_recording.path, "sha256": m.validation_recording.sha256}}
            for m in models],
    }


def write_design(result: DesignResult, out_dir, *, report: bool = True,
                 progress: _Progress | None = None) -> list[Path]:
    """Write the artifacts (and the report) of ``result`` as one new run folder.

    Parameters
    ----------
    result : DesignResult
    out_dir : path or designer.rundir.RunFolder
        The output folder, or a :class:`~designer.rundir.RunFolder` already begun (the CLI
        begins it before the computation, so that folder problems are found first).
    report : bool
        Also render ``report.html`` (from the staged artifacts).

    Returns
    -------
    list of Path
        The files of the new run, under the output folder.

    Every file is written into the run's staging folder, validated against its JSON Schema,
    and the folder is swapped in as one unit (:meth:`~designer.rundir.RunFolder.commit`): the
    previous run's files, including a ``report.html`` a ``--no-report`` run does not write, are
    replaced as a set. On any failure the staging folder is removed and the output folder is
    unchanged.
    """
    from .artifacts import write_artifact, write_text_atomic
    from .rundir import RunFolder

    prog = progress or _Progress(STAGES, enabled=False)
    run = out_dir if isinstance(out_dir, RunFolder) else RunFolder(out_dir, command="design")
    with run:  # begins if needed; aborts (staging removed) on any exception
        with prog.stage("artifacts (validated against their JSON Schemas)"):
            write_artifact(run.file("models.json"), result.models_doc, "models")
            write_artifact(run.file("synthesis.json"), result.synthesis_doc, "synthesis")
            write_artifact(run.file("gains.json"), result.gains_doc, "gains")
            write_artifact(run.file("validation.json"), result.validation_doc, "validation")
        if report:
            from reports.html import REPORT_NAME, build_report, load_artifacts

            with prog.stage("HTML report"):
                art = load_artifacts(run.path)
                shown = Path(run.target or run.out).resolve()  # the folder the run becomes
                write_text_atomic(run.file(REPORT_NAME), build_report(art, title=result.name,
                                                                      source=str(shown)))
        return run.commit()


# ---------------------------------------------------------------------------------------
# sweep: the design trade-off
# ---------------------------------------------------------------------------------------
def parse_sweep_params(specs) -> list[tuple[str, list[float]]]:
    """``["KEY=START:STOP:COUNT", "KEY=v1,v2,..."]`` → ``[(key, values)]`` (COUNT points, ends included).

    Only numeric config keys can be swept; each value is validated like the config's own.
    """
    from .config import _SPEC, _check

    out = []
    for spec in specs:
        if "=" not in spec:
            raise ConfigError(f"--param '{spec}': expected KEY=START:STOP:COUNT or KEY=v1,v2,...")
        key, rng = (s.strip() for s in spec.split("=", 1))
        if key not in _SPEC:
            raise ConfigError(f"--param '{spec}': unknown config key '{key}'{did_you_mean(key)}")
        typ, _, constraint = _SPEC[key]
        if not any(t in typ.split("|") for t in ("float", "int")):
            raise ConfigError(f"--param '{spec}': key '{key}' is not numeric ({typ})")
        try:
            if ":" in rng:
                a, b, n = rng.split(":")
                count = int(n)
                if not 1 <= count <= 200:
                    raise ConfigError(f"--param '{spec}': COUNT must be 1..200, got {count}")
                vals = np.linspace(float(a), float(b), count).tolist()
            else:
                vals = [float(x) for x in rng.split(",") if x.strip()]
        except ValueError:
            raise ConfigError(f"--param '{spec}': expected numbers in START:STOP:COUNT or "
                              "v1,v2,...") from None
        if not vals:
            raise ConfigError(f"--param '{spec}': no values")
        if "int" in typ.split("|"):
            vals = [int(round(x)) for x in vals]
        vals = [_check("--param", key, x, typ, constraint) for x in vals]
        out.append((key, vals))
    keys = [k for k, _ in out]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--param: key given twice in {keys}")
    grid = 1
    for _, v in out:
        grid *= len(v)
    if grid > 400:
        raise ConfigError(f"--param: the grid has {grid} points; at most 400")
    return out


def _point_summary(result: DesignResult, params: dict) -> dict:
    val, lmi = result.validation_doc, result.gains_doc["lmi"]
    worst = {}
    for key in ("control_tv", "settling_time_s", "peak_error", "noise_gain"):
        vals = [m[key] for m in val["metrics"] if m["controller"] == "lmi" and m.get(key) is not None]
        vals = [v for v in vals if not math.isnan(v)]
        worst[key] = max(vals) if vals else None
    rob = (val.get("robustness") or {}).get("lmi") or []
    dm = [r["disk_margin"] for r in rob if isinstance(r.get("disk_margin"), (int, float))]
    worst["disk_margin"] = min(dm) if dm else None
    b = lmi["bounds"]  # both named bounds; the sweep's figure and console show the deployed loop's
    bounds = {"synthesis": dict(b["synthesis"]),
              "deployed": {"hinf": b["deployed"]["hinf"], "h2": b["deployed"]["h2"]}}
    return {"params": params, "status": lmi["status"], "bounds": bounds,
            "verdict": {k: v["pass"] for k, v in val["verdict"].items()}, "worst": worst,
            "failure": result.failure, "ok": result.ok}


def run_sweep(cfg: DesignConfig, params, *, progress: _Progress | None = None) -> tuple[dict, DesignResult]:
    """Re-solve and validate the design over the grid of ``params`` (``parse_sweep_params``).

    The recordings are identified once; every point re-runs the design from the defaults on.
    Returns the ``sweep.json`` document and the design result of the baseline (config) point.
    """
    import itertools
    from dataclasses import replace

    prog = progress or _Progress(STAGES, enabled=False)
    with prog.stage("identification (once for the sweep)"):
        found: list[str] = []
        with _capture_warnings(found):
            models, _notes = _identify(cfg)
    base = run_design(cfg, models=models)
    points = [{**_point_summary(base, {k: base_value(base, k) for k, _ in params}), "baseline": True}]
    keys = [k for k, _ in params]
    grid = list(itertools.product(*[v for _, v in params]))
    with prog.stage(f"sweep over {len(grid)} points"):
        for i, combo in enumerate(grid):
            pc = dict(zip(keys, combo, strict=True))
            cfg_i = replace(cfg, values={**cfg.values, **pc})
            res = run_design(cfg_i, models=models)
            points.append({**_point_summary(res, pc), "baseline": False})
            prog.note(f"point {i + 1}/{len(grid)} {pc}: {res.gains_doc['lmi']['status']}, "
                      f"{'pass' if res.ok else 'fail'}")
    ok = [i for i, p in enumerate(points) if p["ok"]]
    rec = min(ok, key=lambda i: (points[i]["worst"].get("settling_time_s") or math.inf,
                                 points[i]["worst"].get("control_tv") or math.inf)) if ok else None
    doc = {"params": {k: [float(x) for x in v] for k, v in params}, "points": points, "recommended": rec,
           "baseline": 0,
           "rule": "recommended: the certified, passing point with the shortest worst-case settling time "
                   "(ties: least control total variation)",
           "warnings": list(dict.fromkeys(found + list(base.warnings)))}
    return doc, base


def base_value(result: DesignResult, key: str):
    """The value a design run used for config key ``key`` (given or derived)."""
    return result.gains_doc["provenance"]["config"].get(key)
