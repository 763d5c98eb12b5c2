"""The ``designer design`` configuration: a TOML file, validated, with plant-derived defaults.

Every key is checked for type and range, unknown keys are rejected (a typo must not silently
fall back to a default), and every error names the file and the dotted key::

    config 'plant.toml': key 'lmi.region.alpha': expected a number >= 0, got 'ten'

A key whose default is *derived* is left as ``None`` here (the user may also write ``"auto"``);
:mod:`designer.defaults` fills it from the identified models and the recordings and writes the
rule it used into the artifacts. Region pieces and requirements can be switched off with the
string ``"none"``. Relative recording paths are resolved against the folder of the config file.
The reference of every key (meaning, unit, default) is :data:`REFERENCE`; the README's config
reference is generated from it, so the two cannot drift apart.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from identification.errors import ConfigError

__all__ = ["DesignConfig", "load_config", "config_from_dict", "example_config_path", "REFERENCE",
           "SCENARIO_KEYS", "REQUIREMENT_KEYS", "LOOP_REQUIREMENT_KEYS", "reference_markdown",
           "DERIVED", "NONE"]

_NUM = (int, float)
#: Default marker: the value is derived from the plant (see designer.defaults).
DERIVED = "derived"
#: The string that switches a region piece or a requirement off.
NONE = "none"
#: Largest absolute value accepted for any number in a config (scale check: anything beyond is
#: a typo or an attack, and would overflow downstream arithmetic).
MAX_ABS = 1e12

#: (dotted key, type, default, constraint, description). ``type`` is one of "str", "int",
#: "float", "bool", "floats" (list of numbers), "pair" (two numbers); a prefix "auto|" allows
#: "auto" (= derived), "none|" allows "none" (= off). Constraint: ">0", ">=0", ">=1", "<0",
#: "!=0", "0..1", "0..<1", "1..3", "<=N" (an upper bound, e.g. "1..1000"), or "a|b|c" for strings.
REFERENCE: list[tuple[str, str, Any, str, str]] = [
    ("name", "str", "design", "", "label of the design (report title)"),
    ("columns.time", "str", "time", "", "time column name of every recording"),
    ("columns.input", "str", "u", "", "input (actuator) column name"),
    ("columns.output", "str", "y", "", "output (sensor) column name"),
    ("columns.dt", "float", None, ">0", "sample time in s when the files have no time column"),
    ("columns.reference", "str", None, "",
     "column of the recorded reference (set point or dither) of closed-loop recordings, read "
     "from every estimation recording for the two-stage estimator (default: none)"),
    ("units.input", "str", "", "", "unit of the actuator command (label only, e.g. V or %)"),
    ("units.output", "str", "", "", "unit of the measured output (label only, e.g. deg or degC)"),
    ("identification.na", "int", None, "0..30", "fixed ARX output lags (give na, nb, nk or none)"),
    ("identification.nb", "int", None, "1..30", "fixed ARX input coefficients"),
    ("identification.nk", "int", None, "0..30", "fixed ARX delay in samples (0 = direct feedthrough)"),
    ("identification.na_max", "int", 10, "1..30", "order-search grid bound"),
    ("identification.nb_max", "int", 10, "1..30", "order-search grid bound"),
    ("identification.nk_max", "auto|int", DERIVED, "0..30",
     "order-search grid bound of the delay nk (derived: 2 beyond the delay the data show)"),
    ("identification.criterion", "str", "bic", "bic|aic|validation", "order-selection criterion"),
    ("identification.operating_point", "str", "offset", "offset|mean|linear|none",
     "operating-point handling (offset = constant estimated jointly)"),
    ("identification.estimator", "str", "auto", "auto|ls|iv|oe|subspace|bj|two_stage",
     "auto (the candidates compared on held-out data, closed loop detected), or ARX least squares "
     "(ls), refined instrumental variables (iv), output error (oe), PO-MOESP subspace (subspace), "
     "Box-Jenkins (bj), two-stage "
     "closed-loop method (two_stage, needs a reference column)"),
    ("identification.prewarp", "float", None, ">0", "Tustin prewarp frequency, rad/s"),
    ("identification.reduce", "auto|none|int", DERIVED, "1..30",
     "order of the control model: derived (the lowest within reduction_tol), none, or a number"),
    ("identification.reduction_tol", "float", 0.05, "0..1",
     "largest relative frequency-response error of the reduced model over the excited band"),
    ("certificate.uncertainty", "str", "required", "required|reported",
     "the small-gain test of the deployed loop against the data's uncertainty bound: required for a "
     "certified design, or reported only"),
    ("controller.dt", "auto|float", DERIVED, ">0", "controller sample time, s"),
    ("controller.u_min", "auto|float", DERIVED, "", "actuator lower limit (input units)"),
    ("controller.u_max", "auto|float", DERIVED, "", "actuator upper limit (input units)"),
    ("operating_point.u0", "auto|float", DERIVED, "", "actuator command at the operating point"),
    ("operating_point.y0", "auto|float", DERIVED, "", "output at the operating point (default set point)"),
    ("sensor.y_min", "auto|float", DERIVED, "", "lowest plausible reading; below it the runtime faults"),
    ("sensor.y_max", "auto|float", DERIVED, "", "highest plausible reading; above it the runtime faults"),
    ("polytope.input_scale", "auto|float", DERIVED, ">0", "input normalization u_n = du / input_scale"),
    ("polytope.output_scale", "auto|float", DERIVED, ">0", "output normalization y_n = dy / output_scale"),
    ("polytope.rho", "auto|float", DERIVED, ">0",
     "control-effort weight in z2 = [x; rho u] (normalized units; derived: tuned for the deployed loop)"),
    ("polytope.state_weight", "float", 1.0, ">0", "state weight in z2"),
    ("lmi.domain", "str", "auto", "auto|continuous|discrete",
     "synthesis domain: continuous (Tustin models, s-plane) or discrete (controller rate, z-plane)"),
    ("lmi.solver", "str", "CLARABEL", "CLARABEL|SCS", "cvxpy solver"),
    ("lmi.integral_action", "bool", True, "", "augment the LMI controller with an error integrator"),
    ("lmi.integrator_weight", "auto|float", DERIVED, ">0", "weight of the integrator state in z2"),
    ("lmi.max_gain", "none|float", NONE, ">0", "bound on the state-feedback gain norm (design basis)"),
    ("lmi.gain_tolerance", "float", 0.01, "0..1", "relative H-inf bound given up to minimize the gain"),
    ("lmi.objective.hinf_weight", "float", 1.0, ">=0", "weight a of a*gamma^2 (H-infinity)"),
    ("lmi.objective.h2_weight", "float", 1.0, ">=0", "weight b of b*nu^2 (H2)"),
    ("lmi.region.alpha", "auto|none|float", DERIVED, ">=0", "closed-loop poles left of Re s = -alpha, 1/s"),
    ("lmi.region.disk_radius", "auto|none|float", DERIVED, ">0", "poles inside |s - c| < radius, rad/s"),
    ("lmi.region.disk_center", "float", 0.0, "", "disk centre c, rad/s"),
    ("lmi.region.min_damping", "auto|none|float", DERIVED, "0..<1", "conic sector: damping >= this"),
    ("lmi.observer.alpha", "auto|none|float", DERIVED, ">=0", "observer poles left of Re s = -alpha, 1/s"),
    ("lmi.observer.disk_radius", "auto|none|float", DERIVED, ">0", "observer poles inside |s| < r, rad/s"),
    ("lmi.observer.min_damping", "auto|none|float", DERIVED, "0..<1", "observer conic sector"),
    ("rfl.relative_degree", "auto|int", DERIVED, "1..3", "chain length r, or auto (best chain fit)"),
    ("rfl.b0", "auto|float", DERIVED, "!=0", "input gain of y^(r) = f + b0 u, or auto (fitted)"),
    ("rfl.poles", "auto|floats", DERIVED, "<0", "closed-loop chain poles, rad/s (first r used)"),
    ("rfl.band", "auto|pair", DERIVED, ">0", "band (rad/s) of the chain fit y^(r) ~ b0 u"),
    ("rfl.nominal", "str", None, "", "recording whose b0 is used (default: median over models)"),
    ("rfl.lipschitz", "auto|float", DERIVED, ">0", "Lipschitz constant L of the HOSM observer"),
    ("rfl.observer_order", "int", None, "1..6", "HOSM differentiator order (default r + 1)"),
    ("rfl.substeps", "int", 1, "1..1000", "observer integration sub-steps per controller step"),
    ("rfl.compare_thesis", "bool", False, "", "also validate the thesis's r = 3 design of section 5.7.2"),
    ("pid.enabled", "bool", True, "", "also design, validate and offer the robust PID(F) baseline"),
    ("pid.ms", "auto|float", DERIVED, "1..10",
     "bound on |S| (> 1) on every plant (derived: min(1.4, 1 / requirements.min_disk_margin))"),
    ("pid.mt", "auto|none|float", DERIVED, "1..10",
     "bound on |T| (> 1) on every plant, or none (derived: as pid.ms)"),
    ("pid.objective", "str", "ki", "ki|iae_load",
     "maximize the integral gain, or minimize the worst IAE of a load step"),
    ("pid.structure", "str", "pid", "pid|pi", "PID with derivative filter, or PI"),
    ("pid.anti_windup", "str", "conditional", "conditional|back_calculation|none",
     "integrator anti-windup of the deployed PID"),
    ("validation.interior_points", "int", 100, "0..5000", "random interior points of the polytope"),
    ("validation.seed", "int", 1, ">=0", "seed of interior points and sensor noise"),
    ("validation.noise_std", "auto|float", DERIVED, ">=0", "sensor noise std, output units"),
    ("requirements.min_disk_margin", "auto|none|float", DERIVED, ">=0",
     "smallest symmetric disk margin of the deployed loop on every vertex"),
    ("requirements.noise_to_control_gain", "auto|none|float", DERIVED, ">=0",
     "largest std(u) / noise_std in steady state (input units per output unit)"),
]

#: Keys of one ``[[validation.scenarios]]`` table: (type, constraint, description).
SCENARIO_KEYS: dict[str, tuple[str, str, str]] = {
    "name": ("str", "", "scenario name (unique)"),
    "kind": ("str", "step|sine", "disturbance shape"),
    "channel": ("str", "output|input|reference", "where it acts: output or input disturbance, or set point"),
    "amplitude": ("float", "!=0", "step height or sine amplitude (output units; input units for 'input')"),
    "frequency_hz": ("float", ">0", "sine frequency, Hz"),
    "duration_s": ("float", ">0", "length of the run, s"),
    "onset_s": ("float", ">=0", "start of the disturbance, s (quiet start shows the noise floor)"),
}
#: Names of the scenarios derived when the config gives none (designer.defaults.derive_scenarios).
DERIVED_SCENARIOS = ("output_step", "load_step", "output_sine")
#: Per-scenario requirement keys, ``[requirements.<scenario name>]``.
REQUIREMENT_KEYS: dict[str, str] = {
    "settling_time_s": "last exit from the settling band after the onset, s",
    "final_error": "|mean error| over the final window (offset), output units",
    "peak_error": "largest |error| after the onset (sine: over the last period), output units",
    "overshoot_percent": "excursion to the other side after the peak, % of the peak",
    "saturated_fraction": "fraction of samples with the actuator at a limit",
    "control_tv": "control total variation sum |du|, input units",
}
#: Loop-level requirement keys (not per scenario).
LOOP_REQUIREMENT_KEYS = ("min_disk_margin", "noise_to_control_gain")

_SPEC = {k: (t, d, c) for k, t, d, c, _ in REFERENCE}
_RECORDING_KEYS = {"name": "str", "path": "str", "validation": "str"}


@dataclass(frozen=True)
class RecordingEntry:
    """One operating condition: estimation file and optional validation file (absolute)."""

    name: str
    path: Path
    validation: Path | None


@dataclass(frozen=True)
class DesignConfig:
    """A validated configuration: recordings plus every key of :data:`REFERENCE`.

    ``values`` maps dotted keys to values (fixed defaults filled in; derived keys the user did
    not set are ``None``); :meth:`get` reads one. ``scenarios`` is the list of validated
    ``[[validation.scenarios]]`` tables (None: derived), ``requirements`` maps scenario name to
    its requirement table. ``source`` is the config file (None for a dictionary), ``raw`` the
    parsed document.
    """

    recordings: tuple[RecordingEntry, ...]
    values: dict
    source: Path | None
    raw: dict
    scenarios: tuple | None = None
    requirements: dict | None = None

    def get(self, key: str):
        return self.values[key]

    def given(self, key: str) -> bool:
        """Whether the user set ``key`` (a derived default was not requested)."""
        return self.values[key] is not None

    def section(self, prefix: str) -> dict:
        """Keys under ``prefix.`` with the prefix stripped."""
        p = prefix + "."
        return {k[len(p):]: v for k, v in self.values.items() if k.startswith(p)}

    def label(self) -> str:
        return f"config '{self.source.name}'" if self.source else "config"


#: Longest list a list-valued key takes (and that an error message shows whole).
MAX_LIST = 64
#: Longest shown value in an error message, characters (the rest is elided).
MAX_SHOWN = 80


def _fail(label, key, expected, got):
    if isinstance(got, (list, tuple)) and len(got) > 8:
        shown = f"a list of {len(got)} entries"
    else:
        shown = repr(got) if not isinstance(got, str) else f"'{got}'"
        if len(shown) > MAX_SHOWN:
            shown = shown[:MAX_SHOWN] + " ..."
    if isinstance(got, int) and not isinstance(got, bool) and abs(got) > 10**15:
        shown = f"an integer of {len(str(abs(got)))} digits"
    raise ConfigError(f"{label}: key '{key}': expected {expected}, got {shown}")


def _bounds(c: str):
    """(lo, hi, lo_strict, hi_strict) of a numeric constraint, or None."""
    table = {">0": (0, None, True, False), ">=0": (0, None, False, False), ">=1": (1, None, False, False),
             "<0": (None, 0, False, True), "0..1": (0, 1, False, False), "0..<1": (0, 1, False, True)}
    if c in table:
        return table[c]
    if ".." in c:
        lo, hi = c.split("..")
        return float(lo), float(hi), False, False
    return None


def _check_number(label, key, v, constraint, integer=False):
    kind = "an integer" if integer else "a number"
    if isinstance(v, bool) or not isinstance(v, int if integer else _NUM):
        _fail(label, key, kind, v)
    if isinstance(v, int) and abs(v) > MAX_ABS:
        _fail(label, key, f"{kind} of magnitude at most {MAX_ABS:g}", v)
    if not math.isfinite(v):
        _fail(label, key, f"a finite {'integer' if integer else 'number'}", v)
    if abs(v) > MAX_ABS:
        _fail(label, key, f"{kind} of magnitude at most {MAX_ABS:g}", v)
    c = constraint
    if c == "!=0":
        if v == 0:
            _fail(label, key, f"{kind} != 0", v)
    else:
        b = _bounds(c)
        if b is not None:
            lo, hi, lo_s, hi_s = b
            bad = ((lo is not None and (v < lo or (lo_s and v == lo)))
                   or (hi is not None and (v > hi or (hi_s and v == hi))))
            if bad:
                text = {">0": "> 0", ">=0": ">= 0", ">=1": ">= 1", "<0": "< 0", "0..<1": "in [0, 1)"}.get(
                    c, f"{lo:g} to {hi:g}" if lo is not None and hi is not None else c)
                _fail(label, key, f"{kind} {text}", v)
    return float(v) if not integer else int(v)


def _check(label, key, v, typ, constraint):
    words = typ.split("|")
    base = words[-1]
    if "auto" in words[:-1] and v == "auto":
        return None
    if "none" in words[:-1] and v == NONE:
        return NONE
    alts = " or ".join(f"'{w}'" for w in words[:-1])
    if base == "str":
        if not isinstance(v, str):
            _fail(label, key, "a string", v)
        if "|" in constraint and v not in constraint.split("|"):
            _fail(label, key, "one of " + ", ".join(constraint.split("|")), v)
        return v
    if base == "bool":
        if not isinstance(v, bool):
            _fail(label, key, "true or false", v)
        return v
    try:
        if base in ("int", "float"):
            return _check_number(label, key, v, constraint, integer=base == "int")
        if base in ("floats", "pair"):
            if not isinstance(v, list) or not v or (base == "pair" and len(v) != 2) or len(v) > MAX_LIST:
                what = ("a list of two numbers" if base == "pair" else
                        f"a non-empty list of at most {MAX_LIST} numbers")
                _fail(label, key, what, v)
            out = [_check_number(label, f"{key}[{i}]", x, constraint) for i, x in enumerate(v)]
            if base == "pair" and not out[0] < out[1]:
                _fail(label, key, "an increasing pair [low, high]", v)
            return out
    except ConfigError as exc:
        if alts:
            raise ConfigError(f"{exc} (or {alts})") from None
        raise
    raise AssertionError(typ)  # pragma: no cover


def did_you_mean(key: str) -> str:
    """`` (did you mean 'x'?)`` for an unknown dotted config key, or ``""``: the same leaf name in
    another section first, else the closest key by spelling (``difflib``, ratio >= 0.8)."""
    import difflib

    leaf = key.rsplit(".", 1)[-1]
    near = [s for s in _SPEC if s.rsplit(".", 1)[-1] == leaf]
    near = near or difflib.get_close_matches(key, list(_SPEC), n=1, cutoff=0.8)
    return f" (did you mean '{near[0]}'?)" if near else ""


def _flatten(label, doc: dict, prefix="") -> dict:
    out = {}
    for k, v in doc.items():
        key = f"{prefix}{k}"
        if key in ("recordings", "validation.scenarios") or key.startswith("requirements."):
            if key.startswith("requirements.") and not isinstance(v, dict):
                if key.split(".", 1)[1] not in LOOP_REQUIREMENT_KEYS:
                    raise ConfigError(f"{label}: unknown key '{key}' (loop-level requirements are "
                                      f"{', '.join(LOOP_REQUIREMENT_KEYS)}; per-scenario ones go in "
                                      "[requirements.<scenario name>])")
                out[key] = v
            continue
        if isinstance(v, dict):
            if not any(s.startswith(key + ".") for s in _SPEC) and key != "requirements":
                raise ConfigError(f"{label}: unknown section '{key}'")
            out.update(_flatten(label, v, key + "."))
        else:
            if key not in _SPEC:
                raise ConfigError(f"{label}: unknown key '{key}'{did_you_mean(key)}")
            out[key] = v
    return out


def _scenarios(label, doc) -> tuple | None:
    val = doc.get("validation")
    if not isinstance(val, dict) or "scenarios" not in val:
        return None
    scs = val["scenarios"]
    if not isinstance(scs, list) or not scs:
        raise ConfigError(f"{label}: key 'validation.scenarios': expected a non-empty array of tables "
                          "([[validation.scenarios]] with name, kind, channel, amplitude, ...)")
    if len(scs) > 20:
        raise ConfigError(f"{label}: key 'validation.scenarios': at most 20 scenarios, got {len(scs)}")
    out, names = [], []
    for i, sc in enumerate(scs):
        where = f"validation.scenarios[{i}]"
        if not isinstance(sc, dict):
            _fail(label, where, "a table", sc)
        unknown = sorted(set(sc) - set(SCENARIO_KEYS))
        if unknown:
            raise ConfigError(f"{label}: unknown key '{where}.{unknown[0]}' (expected some of "
                              f"{', '.join(SCENARIO_KEYS)})")
        for req in ("name", "kind", "amplitude"):
            if req not in sc:
                raise ConfigError(f"{label}: key '{where}.{req}' is missing")
        entry = {k: _check(label, f"{where}.{k}", v, *SCENARIO_KEYS[k][:2]) for k, v in sc.items()}
        entry.setdefault("channel", "output")
        if entry["kind"] == "sine" and "frequency_hz" not in entry:
            raise ConfigError(f"{label}: key '{where}.frequency_hz' is missing (needed for a sine)")
        if entry["kind"] == "step" and "frequency_hz" in entry:
            raise ConfigError(f"{label}: key '{where}.frequency_hz': only a sine has a frequency")
        if "onset_s" in entry and "duration_s" in entry and not entry["onset_s"] < entry["duration_s"]:
            raise ConfigError(f"{label}: keys '{where}.onset_s/duration_s': expected onset_s < duration_s, "
                              f"got {entry['onset_s']:g} and {entry['duration_s']:g}")
        names.append(entry["name"])
        out.append(entry)
    if len(set(names)) != len(names):
        raise ConfigError(f"{label}: key 'validation.scenarios': names must be distinct, got {names}")
    return tuple(out)


def _requirements(label, doc, scenario_names) -> dict:
    req = doc.get("requirements")
    if req is None:
        return {}
    if not isinstance(req, dict):
        _fail(label, "requirements", "a table", req)
    out = {}
    for name, table in req.items():
        if not isinstance(table, dict):
            continue  # loop-level keys, checked with the flat keys
        where = f"requirements.{name}"
        if name not in scenario_names:
            raise ConfigError(f"{label}: section '{where}': no scenario named '{name}' (scenarios: "
                              f"{', '.join(scenario_names)})")
        entry = {}
        for k, v in table.items():
            if k not in REQUIREMENT_KEYS:
                raise ConfigError(f"{label}: unknown key '{where}.{k}' (expected some of "
                                  f"{', '.join(REQUIREMENT_KEYS)})")
            entry[k] = _check(label, f"{where}.{k}", v, "auto|none|float",
                              "0..1" if k == "saturated_fraction" else ">=0")
        out[name] = entry
    return out


def config_from_dict(doc: dict, *, source: Path | None = None, base: Path | None = None) -> DesignConfig:
    """Validate a parsed configuration document (see :func:`load_config`)."""
    label = f"config '{source.name}'" if source else "config"
    base = base or (source.parent if source else Path.cwd())
    if not isinstance(doc, dict):
        raise ConfigError(f"{label}: expected a table at top level")
    recs = doc.get("recordings")
    if not isinstance(recs, list) or not recs:
        raise ConfigError(f"{label}: key 'recordings': expected a non-empty array of tables "
                          "([[recordings]] with name and path)")
    if len(recs) > 64:
        raise ConfigError(f"{label}: key 'recordings': at most 64 recordings, got {len(recs)}")
    entries = []
    for i, r in enumerate(recs):
        where = f"recordings[{i}]"
        if not isinstance(r, dict):
            _fail(label, where, "a table with name and path", r)
        for k, v in r.items():
            if k not in _RECORDING_KEYS:
                raise ConfigError(f"{label}: unknown key '{where}.{k}' (expected name, path, validation)")
            if not isinstance(v, str) or not v:
                _fail(label, f"{where}.{k}", "a non-empty string", v)
        if "path" not in r:
            raise ConfigError(f"{label}: key '{where}.path' is missing")
        name = r.get("name") or Path(r["path"]).stem
        val = base / r["validation"] if "validation" in r else None
        entries.append(RecordingEntry(name, base / r["path"], val))
    names = [e.name for e in entries]
    if len(set(names)) != len(names):
        raise ConfigError(f"{label}: key 'recordings': names must be distinct, got {names}")
    values = {k: (None if d == DERIVED else d) for k, (_, d, _) in _SPEC.items()}
    for k, v in _flatten(label, {k: v for k, v in doc.items() if k != "recordings"}).items():
        typ, _, constraint = _SPEC[k]
        values[k] = _check(label, k, v, typ, constraint)
    fixed = [values[f"identification.{k}"] is not None for k in ("na", "nb", "nk")]
    if any(fixed) and not all(fixed):
        raise ConfigError(f"{label}: keys 'identification.na/nb/nk': give all three or none")
    for lo_key, hi_key in (("controller.u_min", "controller.u_max"), ("sensor.y_min", "sensor.y_max")):
        lo, hi = values[lo_key], values[hi_key]
        if lo is not None and hi is not None and not lo < hi:
            a, b = lo_key.split(".")[1], hi_key.split(".")[1]
            raise ConfigError(f"{label}: keys '{lo_key}/{b}': expected {a} < {b}, got {lo:g} and {hi:g}")
    u0, lo, hi = values["operating_point.u0"], values["controller.u_min"], values["controller.u_max"]
    if u0 is not None and lo is not None and hi is not None and not lo <= u0 <= hi:
        raise ConfigError(f"{label}: key 'operating_point.u0': expected a value inside the actuator range "
                          f"[{lo:g}, {hi:g}], got {u0:g}")
    nominal = values["rfl.nominal"]
    if nominal is not None and nominal not in names:
        raise ConfigError(f"{label}: key 'rfl.nominal': expected one of {names}, got '{nominal}'")
    r = values["rfl.relative_degree"]
    poles = values["rfl.poles"]
    if poles is not None and r is not None and len(poles) < r:
        raise ConfigError(f"{label}: key 'rfl.poles': expected at least {r} poles for relative degree {r}, "
                          f"got {len(poles)}")
    if poles is not None and r is None and len(poles) < 3:
        raise ConfigError(f"{label}: key 'rfl.poles': expected 3 poles when relative_degree is auto "
                          "(the first r are used)")
    scenarios = _scenarios(label, doc)
    requirements = _requirements(label, doc, list(DERIVED_SCENARIOS) if scenarios is None
                                 else [s["name"] for s in scenarios])
    return DesignConfig(tuple(entries), values, source, doc, scenarios, requirements)


def load_config(path) -> DesignConfig:
    """Read and validate a TOML design configuration (a regular file of bounded size)."""
    from identification.files import read_text_bounded

    path = Path(path)
    label = f"config '{path.name}'"
    text = read_text_bounded(path, label=label, max_bytes=4 * 1024 * 1024)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{label}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{label}: not valid TOML (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise ConfigError(f"{label}: not valid TOML ({' '.join(str(exc).split())[:120]})") from None
    return config_from_dict(doc, source=path.resolve())


def example_config_path() -> Path:
    """The bundled stabilized-platform example configuration (installed with the package)."""
    return Path(str(resources.files("designer") / "examples" / "stabilized_platform" / "config.toml"))


def _default_text(default) -> str:
    if default is None:
        return "—"
    if default == DERIVED:
        return "derived"
    if isinstance(default, str):
        return f'`"{default}"`'
    return f"`{str(default).lower() if isinstance(default, bool) else default}`"


def reference_markdown() -> str:
    """The config reference as Markdown tables (used in the README)."""
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for key, typ, default, constraint, text in REFERENCE:
        c = f" ({constraint.replace('|', ', ')})" if constraint else ""
        rows.append(f"| `{key}` | {typ.replace('|', ' or ')}{c} | {_default_text(default)} | {text} |")
    rows += ["", "Scenarios, `[[validation.scenarios]]` (derived when absent):", "",
             "| key | type | meaning |", "|---|---|---|"]
    for key, (typ, constraint, text) in SCENARIO_KEYS.items():
        c = f" ({constraint.replace('|', ', ')})" if constraint else ""
        rows.append(f"| `{key}` | {typ}{c} | {text} |")
    rows += ["", "Requirements per scenario, `[requirements.<scenario name>]` (number, `\"auto\"` "
             "= derived, `\"none\"` = off; derived when absent):", "", "| key | meaning |", "|---|---|"]
    for key, text in REQUIREMENT_KEYS.items():
        rows.append(f"| `{key}` | {text} |")
    return "\n".join(rows)
