"""The ``designer design`` configuration: a TOML file, validated, with defaults.

Every key is checked for type and range, unknown keys are rejected (a typo must not silently
fall back to a default), and every error names the file and the dotted key::

    config 'plant.toml': key 'lmi.region.alpha': expected a number >= 0, got 'ten'

Relative recording paths are resolved against the folder of the config file. The reference of
every key (meaning, unit, default) is :data:`REFERENCE`; the README's config reference is
generated from it, so the two cannot drift apart.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from identification.errors import ConfigError

__all__ = ["DesignConfig", "load_config", "example_config_path", "REFERENCE", "reference_markdown"]

_NUM = (int, float)

#: (dotted key, type, default, constraint, description). ``type`` is one of "str", "int",
#: "float", "bool", "floats" (list of numbers), "pair" (two numbers), "auto|int", "auto|float".
REFERENCE: list[tuple[str, str, Any, str, str]] = [
    ("name", "str", "design", "", "label of the design (report title)"),
    ("columns.time", "str", "time", "", "time column name of every recording"),
    ("columns.input", "str", "u", "", "input column name (V)"),
    ("columns.output", "str", "y", "", "output column name (deg for the platform)"),
    ("columns.dt", "float", None, ">0", "sample time in s when the files have no time column"),
    ("identification.na", "int", None, ">=0", "fixed ARX output lags (give na, nb, nk or none: auto order)"),
    ("identification.nb", "int", None, ">=1", "fixed ARX input coefficients"),
    ("identification.nk", "int", None, ">=0", "fixed ARX delay (0 = direct feedthrough)"),
    ("identification.na_max", "int", 10, ">=1", "order-search grid bound"),
    ("identification.nb_max", "int", 10, ">=1", "order-search grid bound"),
    ("identification.nk_max", "int", 3, ">=0", "order-search grid bound"),
    ("identification.criterion", "str", "bic", "bic|aic|validation", "order-selection criterion"),
    ("identification.operating_point", "str", "offset", "offset|mean|linear|none",
     "operating-point handling (offset = constant estimated jointly)"),
    ("identification.estimator", "str", "ls", "ls|iv",
     "least squares, or instrumental variables (consistent under white sensor noise)"),
    ("identification.prewarp", "float", None, ">0", "Tustin prewarp frequency, rad/s"),
    ("polytope.rho", "float", 0.1, ">0", "control-effort weight in z2 = [x; rho u], 1/V"),
    ("polytope.state_weight", "float", 1.0, ">0", "state weight in z2"),
    ("lmi.solver", "str", "CLARABEL", "", "cvxpy solver (CLARABEL, SCS)"),
    ("lmi.objective.hinf_weight", "float", 1.0, ">=0", "weight a of a*gamma^2 (H-infinity)"),
    ("lmi.objective.h2_weight", "float", 1.0, ">=0", "weight b of b*nu^2 (H2)"),
    ("lmi.region.alpha", "float", 10.0, ">=0", "closed-loop poles left of Re s = -alpha, rad/s"),
    ("lmi.region.disk_radius", "float", 200.0, ">0", "poles inside |s - c| < radius, rad/s"),
    ("lmi.region.disk_center", "float", 0.0, "", "disk centre c, rad/s"),
    ("lmi.region.min_damping", "float", 0.707, "0..1", "conic sector: damping >= this"),
    ("lmi.observer.alpha", "float", 5.0, ">=0", "observer poles left of Re s = -alpha, rad/s"),
    ("lmi.observer.disk_radius", "float", 400.0, ">0", "observer poles inside |s| < radius, rad/s"),
    ("lmi.observer.min_damping", "float", 0.5, "0..1", "observer conic sector"),
    ("rfl.relative_degree", "auto|int", "auto", "1..3", "chain length r, or auto (best chain fit)"),
    ("rfl.b0", "auto|float", "auto", "!=0", "input gain of y^(r) = f + b0 u, or auto (fitted)"),
    ("rfl.poles", "floats", [-8.0, -10.0, -12.0], "<0", "closed-loop chain poles, rad/s (first r used)"),
    ("rfl.band", "pair", [0.5, 30.0], ">0", "band (rad/s) of the chain fit y^(r) ~ b0 u"),
    ("rfl.nominal", "str", None, "", "recording whose b0 is used (default: median over models)"),
    ("rfl.lipschitz", "float", 50.0, ">0", "Lipschitz constant L of the HOSM observer"),
    ("rfl.observer_order", "int", None, ">=1", "HOSM differentiator order (default r + 1)"),
    ("rfl.substeps", "int", 1, ">=1", "observer integration sub-steps per controller step"),
    ("rfl.compare_thesis", "bool", True, "", "also validate the thesis's r = 3 design of section 5.7.2"),
    ("controller.dt", "float", 0.01, ">0", "controller sample time, s (100 Hz: the sensor rate)"),
    ("controller.u_min", "float", -10.0, "", "actuator lower limit, V"),
    ("controller.u_max", "float", 10.0, "", "actuator upper limit, V"),
    ("validation.interior_points", "int", 100, ">=0", "random interior points of the polytope"),
    ("validation.seed", "int", 1, ">=0", "seed of interior points and sensor noise"),
    ("validation.noise_std", "float", 0.01, ">=0", "sensor noise std, output units"),
    ("validation.step_amplitude", "float", 2.0, "", "step disturbance (table tilt), output units"),
    ("validation.step_duration_s", "float", 10.0, ">0", "length of the step scenario, s"),
    ("validation.sine_amplitude", "float", 5.0, "", "sine disturbance amplitude, output units"),
    ("validation.sine_frequency_hz", "float", 0.055, ">0", "sine disturbance frequency, Hz"),
    ("validation.sine_duration_s", "float", 40.0, ">0", "length of the sine scenario, s"),
]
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

    ``values`` maps dotted keys to values (defaults filled in); :meth:`get` reads one.
    ``source`` is the config file (None for a dictionary), ``raw`` the parsed document.
    """

    recordings: tuple[RecordingEntry, ...]
    values: dict
    source: Path | None
    raw: dict

    def get(self, key: str):
        return self.values[key]

    def section(self, prefix: str) -> dict:
        """Keys under ``prefix.`` with the prefix stripped."""
        p = prefix + "."
        return {k[len(p):]: v for k, v in self.values.items() if k.startswith(p)}


def _fail(label, key, expected, got):
    shown = repr(got) if not isinstance(got, str) else f"'{got}'"
    raise ConfigError(f"{label}: key '{key}': expected {expected}, got {shown}")


def _check_number(label, key, v, constraint, integer=False):
    kind = "an integer" if integer else "a number"
    if isinstance(v, bool) or not isinstance(v, int if integer else _NUM):
        _fail(label, key, kind, v)
    if not math.isfinite(v):
        _fail(label, key, f"a finite {kind[2:] if integer else 'number'}", v)
    c = constraint
    bad = ((c == ">0" and not v > 0) or (c == ">=0" and not v >= 0) or (c == ">=1" and not v >= 1)
           or (c == "<0" and not v < 0) or (c == "!=0" and v == 0) or (c == "0..1" and not 0 <= v <= 1)
           or (c == "1..3" and not 1 <= v <= 3))
    if bad:
        _fail(label, key, f"{kind} {c.replace('..', ' to ') if '..' in c else c}", v)
    return float(v) if not integer else int(v)


def _check(label, key, v):
    typ, _, constraint = _SPEC[key]
    if typ == "str":
        if not isinstance(v, str):
            _fail(label, key, "a string", v)
        if "|" in constraint and v not in constraint.split("|"):
            _fail(label, key, "one of " + ", ".join(constraint.split("|")), v)
        return v
    if typ == "bool":
        if not isinstance(v, bool):
            _fail(label, key, "true or false", v)
        return v
    if typ in ("int", "float"):
        return _check_number(label, key, v, constraint, integer=typ == "int")
    if typ.startswith("auto|"):
        if v == "auto":
            return v
        return _check_number(label, key, v, constraint, integer=typ == "auto|int")
    if typ in ("floats", "pair"):
        if not isinstance(v, list) or not v or (typ == "pair" and len(v) != 2):
            _fail(label, key, "a list of two numbers" if typ == "pair" else "a non-empty list of numbers", v)
        out = [_check_number(label, f"{key}[{i}]", x, constraint) for i, x in enumerate(v)]
        if typ == "pair" and not out[0] < out[1]:
            _fail(label, key, "an increasing pair [low, high]", v)
        return out
    raise AssertionError(typ)  # pragma: no cover


def _flatten(label, doc: dict, prefix="") -> dict:
    out = {}
    for k, v in doc.items():
        key = f"{prefix}{k}"
        if key == "recordings":
            continue
        if isinstance(v, dict):
            if not any(s.startswith(key + ".") for s in _SPEC):
                raise ConfigError(f"{label}: unknown section '{key}'")
            out.update(_flatten(label, v, key + "."))
        else:
            if key not in _SPEC:
                near = [s for s in _SPEC if s.rsplit(".", 1)[-1] == k]
                hint = f" (did you mean '{near[0]}'?)" if near else ""
                raise ConfigError(f"{label}: unknown key '{key}'{hint}")
            out[key] = v
    return out


def config_from_dict(doc: dict, *, source: Path | None = None, base: Path | None = None) -> DesignConfig:
    """Validate a parsed configuration document (see :func:`load_config`)."""
    label = f"config '{source.name}'" if source else "config"
    base = base or (source.parent if source else Path.cwd())
    recs = doc.get("recordings")
    if not isinstance(recs, list) or not recs:
        raise ConfigError(f"{label}: key 'recordings': expected a non-empty array of tables "
                          "([[recordings]] with name and path)")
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
    values = {k: d for k, (_, d, _) in _SPEC.items()}
    for k, v in _flatten(label, {k: v for k, v in doc.items() if k != "recordings"}).items():
        values[k] = _check(label, k, v)
    fixed = [values[f"identification.{k}"] is not None for k in ("na", "nb", "nk")]
    if any(fixed) and not all(fixed):
        raise ConfigError(f"{label}: keys 'identification.na/nb/nk': give all three or none")
    if values["controller.u_min"] >= values["controller.u_max"]:
        raise ConfigError(f"{label}: keys 'controller.u_min/u_max': expected u_min < u_max, got "
                          f"{values['controller.u_min']} and {values['controller.u_max']}")
    nominal = values["rfl.nominal"]
    if nominal is not None and nominal not in names:
        raise ConfigError(f"{label}: key 'rfl.nominal': expected one of {names}, got '{nominal}'")
    r = values["rfl.relative_degree"]
    if r != "auto" and len(values["rfl.poles"]) < r:
        raise ConfigError(f"{label}: key 'rfl.poles': expected at least {r} poles for relative degree {r}, "
                          f"got {len(values['rfl.poles'])}")
    if len(values["rfl.poles"]) < 3 and r == "auto":
        raise ConfigError(f"{label}: key 'rfl.poles': expected 3 poles when relative_degree is auto "
                          "(the first r are used)")
    return DesignConfig(tuple(entries), values, source, doc)


def load_config(path) -> DesignConfig:
    """Read and validate a TOML design configuration."""
    path = Path(path)
    label = f"config '{path.name}'"
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{label}: file not found ({path})") from None
    except (UnicodeDecodeError, IsADirectoryError, PermissionError) as exc:
        raise ConfigError(f"{label}: cannot be read as UTF-8 text ({exc.__class__.__name__})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{label}: not valid TOML ({exc})") from None
    return config_from_dict(doc, source=path.resolve())


def example_config_path() -> Path:
    """The bundled stabilized-platform example configuration (installed with the package)."""
    return Path(str(resources.files("designer") / "examples" / "stabilized_platform" / "config.toml"))


def reference_markdown() -> str:
    """The config reference as a Markdown table (used in the README)."""
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for key, typ, default, constraint, text in REFERENCE:
        d = "—" if default is None else (f'`"{default}"`' if isinstance(default, str) else f"`{default}`")
        c = f" ({constraint})" if constraint and "|" not in constraint else (
            f" ({constraint.replace('|', ', ')})" if constraint else "")
        rows.append(f"| `{key}` | {typ}{c} | {d} | {text} |")
    return "\n".join(rows)
