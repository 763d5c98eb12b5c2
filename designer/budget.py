"""Resource budget: before any heavy stage, what the run will cost is estimated from the config
and the data, and refused with the key to change and the estimate when it is beyond reason.

A run that would simulate 10⁹ points or hold a 24 GB trace is a typo or an attack; it must be
refused within a second, not discovered when the machine runs out of memory.
"""

from __future__ import annotations

import math

from identification.errors import ConfigError

__all__ = ["check_design", "check_validation", "MAX_SIM_STEPS", "MAX_TRACE_VALUES", "MAX_STATES",
           "MAX_SCENARIO_SAMPLES"]

#: Largest number of closed-loop steps of the whole validation (plants x scenarios x controllers
#: x samples x observer sub-steps): ~1 minute on 2 cores.
MAX_SIM_STEPS = 2e9
#: Largest number of stored samples of one scenario batch (plants x samples, 4 arrays of float64).
MAX_TRACE_VALUES = 6e7
#: Largest state dimension of the polytope (LMI size grows as vertices x n^2).
MAX_STATES = 60
#: Largest number of samples of one scenario.
MAX_SCENARIO_SAMPLES = 2_000_000


def _label(cfg) -> str:
    return cfg.label() if hasattr(cfg, "label") else "config"


def check_design(cfg, values: dict, models) -> None:
    """Checks that need the identified models and the derived values (before the LMI stage)."""
    label = _label(cfg)
    dt = values["controller.dt"]
    dt_rec = min(float(m.recording.dt) for m in models)
    if dt < 1e-6 * dt_rec or dt > 1e4 * dt_rec:
        raise ConfigError(f"{label}: key 'controller.dt': {dt:g} s is {dt / dt_rec:.3g} x the recordings' "
                          f"sample time {dt_rec:g} s; expected between 1e-6 and 1e4 times it")
    n = max(m.canonical.nstates for m in models)
    delays = max(int(getattr(m, "delay_samples", 0) or 0) for m in models)
    ratio = dt_rec / dt
    mem = int(math.ceil(delays * max(ratio, 1.0))) + 1
    if n + mem > MAX_STATES:
        raise ConfigError(f"{label}: keys 'identification.na/nb/nk' and 'controller.dt': the polytope "
                          f"would have {n + mem} states ({n} model states + {mem} delay states at dt = "
                          f"{dt:g} s); at most {MAX_STATES} are supported")
    for key in ("controller.u_min", "controller.u_max", "operating_point.u0", "operating_point.y0"):
        v = values[key]
        if v is not None and not (math.isfinite(v) and abs(v) < 1e12):
            raise ConfigError(f"{label}: key '{key}': expected a finite value of magnitude < 1e12, got {v!r}")


def check_validation(values: dict, scenarios, *, n_plants: int, n_controllers: int) -> None:
    """Checks of the validation suite's cost (before the simulations)."""
    dt = values["controller.dt"]
    substeps = int(values.get("rfl.substeps") or 1)
    total = 0.0
    for sc in scenarios:
        samples = sc.duration_s / dt
        if samples > MAX_SCENARIO_SAMPLES:
            raise ConfigError(f"config: scenario '{sc.name}': {samples:.3g} samples (duration_s = "
                              f"{sc.duration_s:g} s at controller.dt = {dt:g} s); at most "
                              f"{MAX_SCENARIO_SAMPLES:,} per scenario")
        if samples * n_plants > MAX_TRACE_VALUES:
            raise ConfigError(f"config: keys 'validation.interior_points' and scenario '{sc.name}': "
                              f"{n_plants} plants x {samples:.3g} samples = {samples * n_plants:.3g} "
                              f"values per batch; at most {MAX_TRACE_VALUES:.3g}")
        total += samples * n_plants * n_controllers * max(substeps, 1)
    if total > MAX_SIM_STEPS:
        raise ConfigError(f"config: keys 'validation.interior_points', 'rfl.substeps' and the scenario "
                          f"durations: the validation would take {total:.3g} controller steps; at most "
                          f"{MAX_SIM_STEPS:.3g}")
