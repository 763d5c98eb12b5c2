"""Reading artifacts defensively: every accessor tolerates a missing key, a wrong type or junk.

The report never trusts the shape of an artifact: a field may be absent (an older or newer
writer, a stage that did not run), ``null``, of the wrong type, non-finite (``"inf"``,
``"nan"``) or absurdly large. The helpers here turn artifact values into plain Python / numpy
values or ``None`` and never raise. Nothing here imports matplotlib.

The artifact key paths the report relies on are listed in ``reports/README`` of the report
(and in :data:`KEYS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "d",
    "l",
    "num",
    "text",
    "as_float_array",
    "as_complex_array",
    "Units",
    "units",
    "plant_kinds",
    "controller_names",
    "Requirement",
    "requirements",
    "verdicts",
    "per_plant",
    "derived_values",
    "region_polygon",
    "region_text",
    "region_boundary_z",
    "densify",
    "sweep_points",
    "named_bounds",
    "sweep_bound",
    "HUGE",
]

#: magnitudes beyond this are treated as unusable junk
HUGE = 1e30

_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan, "Infinity": math.inf,
              "-Infinity": -math.inf, "NaN": math.nan, "+inf": math.inf}


def d(x: Any) -> Mapping:
    """``x`` if it is a mapping, else an empty one."""
    return x if isinstance(x, Mapping) else {}


def l(x: Any) -> list:  # noqa: E743 (short accessor, used everywhere)
    """``x`` as a list if it is a non-string sequence, else an empty list."""
    return list(x) if isinstance(x, Sequence) and not isinstance(x, (str, bytes)) else []


def _to_float(x: Any) -> float:
    if x is None or isinstance(x, (list, tuple, dict)):
        return math.nan
    if isinstance(x, str):
        if x in _NONFINITE:
            return _NONFINITE[x]
        try:
            return float(x)
        except ValueError:
            return math.nan
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def num(x: Any, *, allow_inf: bool = False) -> float | None:
    """A finite float (or ``±inf`` when ``allow_inf``), else ``None``. Booleans are not numbers."""
    if isinstance(x, bool):
        return None
    v = _to_float(x)
    if math.isnan(v):
        return None
    if math.isinf(v) or abs(v) > HUGE:
        return (math.copysign(math.inf, v) if allow_inf else None)
    return v


def text(x: Any, maxlen: int | None = None) -> str:
    """``str(x)`` (``""`` for ``None``), shortened to ``maxlen`` characters with an ellipsis."""
    s = "" if x is None else str(x)
    if maxlen is not None and len(s) > maxlen:
        s = s[: max(1, maxlen - 1)] + "…"
    return s


def as_float_array(values: Any) -> np.ndarray:
    """Artifact list -> float array, shape (n,); junk, ``None`` and ``|x| > 1e30`` -> NaN."""
    if values is None:
        return np.zeros(0)
    if isinstance(values, np.ndarray):
        x = np.array(values, dtype=float).ravel() if values.dtype != object else \
            np.array([_to_float(v) for v in values.ravel()], dtype=float)
    else:
        if isinstance(values, (int, float, str)):
            values = [values]
        if not isinstance(values, Sequence):
            return np.zeros(0)
        try:
            x = np.array(values, dtype=float)
            if x.ndim != 1:
                raise ValueError
        except (TypeError, ValueError, OverflowError):
            x = np.array([_to_float(v) for v in values], dtype=float)
    with np.errstate(invalid="ignore"):
        x[~np.isfinite(x) | (np.abs(x) > HUGE)] = np.nan
    return x


def _pair(v: Any) -> complex | None:
    if isinstance(v, (bool,)):
        return None
    if isinstance(v, (int, float, str)):
        x = _to_float(v)
        return complex(x, 0.0) if math.isfinite(x) and abs(x) < HUGE else None
    if isinstance(v, Mapping) and "re" in v:
        re_, im_ = _to_float(v.get("re")), _to_float(v.get("im", 0.0))
    elif isinstance(v, (list, tuple)) and len(v) == 2 and all(
            isinstance(p, (int, float, str)) and not isinstance(p, bool) for p in v):
        re_, im_ = _to_float(v[0]), _to_float(v[1])
    else:
        return None
    if math.isfinite(re_) and math.isfinite(im_) and abs(re_) < HUGE and abs(im_) < HUGE:
        return complex(re_, im_)
    return None


def as_complex_array(values: Any) -> np.ndarray:
    """Artifact complex list -> complex array, shape (n,).

    Accepts ``[[re, im], ...]`` pairs (the JSON convention), ``{"re", "im"}`` objects, plain
    reals and nested lists of pairs (one list per vertex), which are flattened. Unreadable or
    non-finite entries are dropped.
    """
    out: list[complex] = []

    def walk(v: Any, depth: int) -> None:
        if depth > 6 or v is None:
            return
        z = _pair(v)
        if z is not None:
            out.append(z)
            return
        if isinstance(v, (list, tuple)):
            for p in v:
                walk(p, depth + 1)

    walk(values, 0)
    return np.array(out, dtype=complex)


# ----------------------------------------------------------------------------------------
# units and names
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Units:
    """Display units of the actuator command, the measured output and time."""

    input: str = ""
    output: str = ""
    time: str = "s"

    def u(self, name: str = "u") -> str:
        """Axis label of the command, e.g. ``"u [V]"``."""
        return f"{name} [{self.input}]" if self.input else name

    def y(self, name: str = "y") -> str:
        return f"{name} [{self.output}]" if self.output else name

    def gain(self) -> str:
        """Unit of a plant gain y/u (``"deg/V"``), or ``""``."""
        if self.input and self.output:
            return f"{self.output}/{self.input}"
        return ""


def _short_unit(x: Any) -> str:
    s = text(x).strip()
    return s if 0 < len(s) <= 16 else ""


def units(art: Mapping) -> Units:
    """Units from ``gains.units.{input, output, time}`` (gains.json v2), else the config keys
    ``units.input`` / ``units.output`` in ``gains.provenance.config``, else
    ``validation.units``, else ``gains.plant_basis.units.{u, y}`` when short; neutral
    (no unit) otherwise: the report never invents a unit."""
    gains = d(art.get("gains"))
    cand = [d(gains.get("units")), d(d(art.get("validation")).get("units")),
            d(d(art.get("models")).get("units"))]
    cfg = d(d(gains.get("provenance")).get("config"))
    cand.insert(1, {"input": cfg.get("units.input"), "output": cfg.get("units.output"),
                    "time": cfg.get("units.time")})
    nested = d(cfg.get("units"))
    cand.insert(2, nested)
    basis = d(d(gains.get("plant_basis")).get("units"))
    cand.append({"input": basis.get("u"), "output": basis.get("y"), "time": basis.get("time")})
    u_in = next((_short_unit(c.get("input")) for c in cand if _short_unit(c.get("input"))), "")
    u_out = next((_short_unit(c.get("output")) for c in cand if _short_unit(c.get("output"))),
                 "")
    u_t = next((_short_unit(c.get("time")) for c in cand if _short_unit(c.get("time"))), "s")
    return Units(u_in, u_out, u_t)


def plant_kinds(val: Mapping) -> dict[str, str]:
    """Plant label -> ``"vertex"`` / ``"interior"`` from ``validation.plants[j].{label, kind}``."""
    out = {}
    for p in l(d(val).get("plants")):
        p = d(p)
        if p.get("label") is not None:
            out[text(p.get("label"))] = text(p.get("kind"))
    return out


def kind_of(label: str, kinds: Mapping[str, str], entry: Mapping | None = None) -> str:
    """``"vertex"``, ``"interior"`` or ``""`` for a plant label (entry ``kind`` wins)."""
    k = text(d(entry).get("kind")) if entry is not None else ""
    if k in ("vertex", "interior"):
        return k
    k = kinds.get(label, "")
    if k:
        return k
    return "interior" if label.lower().startswith("interior") else ""


def controller_names(val: Mapping, *more: Any) -> list[str]:
    """Controller names in report order: ``validation.controllers``, then every other place
    a controller name appears (verdict, robustness, frequency, z_poles, summary, traces)."""
    v = d(val)
    names: list[str] = []

    def add(n: Any) -> None:
        if n is None or isinstance(n, (dict, list)):
            return
        s = text(n)
        if s and s not in names:
            names.append(s)

    for c in l(v.get("controllers")):
        add(d(c).get("name"))
    for key in ("verdict", "robustness", "frequency", "z_poles"):
        for n in d(v.get(key)):
            add(n)
    for key in ("summary", "metrics", "traces"):
        for row in l(v.get(key))[:5000]:
            add(d(row).get("controller"))
    for m in more:
        for n in d(m):
            add(n)
    return names


# ----------------------------------------------------------------------------------------
# requirements and verdicts
# ----------------------------------------------------------------------------------------
#: requirement name -> (label, unit kind, sense) for display; unknown names are shown as is
REQUIREMENT_LABELS = {
    "peak_error": ("peak error", "y", "max"),
    "max_error": ("peak error", "y", "max"),
    "final_error": ("final error", "y", "max"),
    "error_amplitude": ("error amplitude", "y", "max"),
    "rms_error": ("RMS error", "y", "max"),
    "rejection_time_s": ("rejection time", "s", "max"),
    "settling_time_s": ("settling time", "s", "max"),
    "overshoot_percent": ("overshoot", "%", "max"),
    "saturated_fraction": ("saturated fraction", "", "max"),
    "control_tv": ("control total variation", "u", "max"),
    "noise_to_control_gain": ("noise-to-control gain", "u/y", "max"),
    "min_stability_margin": ("stability margin", "", "min"),
    "stability_margin": ("stability margin", "", "min"),
    "disk_margin": ("disk margin", "", "min"),
    "gain_margin_db": ("gain margin", "dB", "min"),
    "phase_margin_deg": ("phase margin", "deg", "min"),
    "delay_margin_s": ("delay margin", "s", "min"),
    "oscillation": ("no sustained oscillation", "", "max"),
    "diverged": ("bounded response", "", "max"),
}


@dataclass(frozen=True)
class Requirement:
    """One requirement: ``value <= limit`` (sense ``"max"``) or ``value >= limit`` (``"min"``).

    ``scenario`` is ``""`` when the requirement holds for every scenario.
    """

    requirement: str
    scenario: str
    limit: float | None
    sense: str
    rule: str
    unit: str
    band: float | None = None
    raw: Any = None

    @property
    def label(self) -> str:
        return REQUIREMENT_LABELS.get(self.requirement, (self.requirement,))[0]


def _sense(name: str, entry: Mapping) -> str:
    s = text(entry.get("sense") or entry.get("kind") or entry.get("direction")).lower()
    if s in ("min", "minimum", ">=", "at_least", "lower"):
        return "min"
    if s in ("max", "maximum", "<=", "at_most", "upper"):
        return "max"
    return REQUIREMENT_LABELS.get(name, ("", "", "min" if "margin" in name else "max"))[2]


def _req(name: str, scenario: str, entry: Any) -> Requirement:
    e = d(entry) if isinstance(entry, Mapping) else {"limit": entry}
    limit = num(e.get("limit", e.get("value", e.get("max", e.get("min")))), allow_inf=True)
    rule = text(e.get("rule") or e.get("source") or e.get("reason") or "")
    unit = text(e.get("unit") or e.get("units") or "")
    return Requirement(text(name), text(scenario), limit, _sense(text(name), e), rule, unit,
                       num(e.get("band")), entry)


def requirements(val: Mapping) -> list[Requirement]:
    """``validation.requirements`` in any of the accepted forms, as a flat list.

    Accepted: a list of ``{requirement, scenario, limit, rule, [unit, sense, band]}``
    (``scenario`` absent or ``null`` = every scenario); a mapping
    ``{scenario: {requirement: {limit, rule, ...} | number}}``; a mapping
    ``{requirement: {limit, rule, ...}}`` (every scenario).
    """
    r = d(val).get("requirements")
    out: list[Requirement] = []
    if isinstance(r, Sequence) and not isinstance(r, str):
        for e in r[:500]:
            e = d(e)
            name = e.get("requirement", e.get("name", e.get("metric")))
            if name is None:
                continue
            out.append(_req(text(name), text(e.get("scenario")) if e.get("scenario") not in
                            (None, "*", "all") else "", e))
    elif isinstance(r, Mapping):
        for k, v in list(r.items())[:500]:
            if isinstance(v, Mapping) and any(x in v for x in ("limit", "value", "max", "min")):
                out.append(_req(text(k), "", v))
            elif isinstance(v, Mapping):
                for name, e in list(v.items())[:200]:
                    if name in ("rule", "description"):
                        continue
                    out.append(_req(text(name), "" if k in ("*", "all") else text(k), e))
            elif num(v, allow_inf=True) is not None:
                out.append(_req(text(k), "", v))
    return out


@dataclass(frozen=True)
class Verdict:
    """One controller's verdict. ``passed`` is ``None`` when the artifact does not say.

    ``legacy`` marks the verdict of the earlier artifacts (``{ok, runs, diverged}``): it only
    says that no run diverged, no performance requirement was checked.
    """

    controller: str
    passed: bool | None
    failed: tuple[Mapping, ...]
    worst: Any
    runs: float | None = None
    diverged: float | None = None
    legacy: bool = False

    @property
    def label(self) -> str:
        """``"pass"``, ``"FAIL"``, ``"bounded"`` / ``"diverged"`` (legacy) or ``"n/a"``."""
        if self.passed is None:
            return "n/a"
        if self.legacy:
            return "bounded" if self.passed else "diverged"
        return "pass" if self.passed else "FAIL"


def verdicts(val: Mapping, gains: Mapping | None = None) -> dict[str, Verdict]:
    """``validation.verdict.<controller>.{pass, failed[], worst}`` (legacy ``ok``, ``runs``,
    ``diverged`` accepted), falling back on ``gains.verdict``."""
    src = d(d(val).get("verdict")) or d(d(gains).get("verdict"))
    out = {}
    for name, v in list(src.items())[:50]:
        if isinstance(v, bool):
            v = {"pass": v}
        v = d(v)
        p = v.get("pass", v.get("ok", v.get("passed")))
        failed = tuple(d(f) if isinstance(f, Mapping) else {"requirement": text(f)}
                       for f in l(v.get("failed"))[:1000])
        legacy = "pass" not in v and "passed" not in v and "ok" in v
        out[text(name)] = Verdict(text(name), p if isinstance(p, bool) else None, failed,
                                  v.get("worst"), num(v.get("runs")), num(v.get("diverged")),
                                  legacy)
    return out


def per_plant(val: Mapping, key: str) -> dict[str, list[Mapping]]:
    """``validation.<key>.<controller>[i]`` (robustness, frequency, z_poles) as
    controller -> list of entries (mappings with a ``plant``)."""
    out: dict[str, list[Mapping]] = {}
    for name, entries in list(d(d(val).get(key)).items())[:50]:
        rows = [d(e) for e in l(entries)[:500] if isinstance(e, Mapping)]
        if rows:
            out[text(name)] = rows
    return out


def derived_values(art: Mapping) -> list[tuple[str, Any, str, str]]:
    """Every derived default: (key, value, rule, artifact) from ``validation.derived`` (and
    ``gains.derived``, ``models.derived`` when present), first occurrence wins.

    Accepted forms: ``{key: {value, rule, [source]}}``, ``{key: value}``, or a list of
    ``{key | name, value, rule}``.
    """
    out: list[tuple[str, Any, str, str]] = []
    seen: set[str] = set()
    for kind in ("validation", "gains", "models", "synthesis"):
        src = d(art.get(kind)).get("derived")
        items: list[tuple[str, Any]] = []
        if isinstance(src, Mapping):
            items = list(src.items())
        elif isinstance(src, Sequence) and not isinstance(src, str):
            items = [(text(d(e).get("key", d(e).get("name"))), e) for e in src]
        for k, e in items[:1000]:
            k = text(k)
            if not k or k in seen:
                continue
            seen.add(k)
            if isinstance(e, Mapping):
                value = e.get("value", {kk: vv for kk, vv in e.items()
                                        if kk not in ("rule", "key", "name", "source")})
                rule = text(e.get("rule") or e.get("reason") or "")
                if e.get("source"):
                    rule = f"{rule} (from {text(e.get('source'))})" if rule else \
                        f"from {text(e.get('source'))}"
            else:
                value, rule = e, ""
            out.append((k, value, rule, f"{kind}.json"))
    return out


# ----------------------------------------------------------------------------------------
# pole regions
# ----------------------------------------------------------------------------------------
def _clip(poly: list[tuple[float, float]], a: float, b: float, c: float):
    """Sutherland-Hodgman: keep the part of ``poly`` with ``a x + b y <= c``."""
    out: list[tuple[float, float]] = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        fp, fq = a * p[0] + b * p[1] - c, a * q[0] + b * q[1] - c
        if fp <= 0:
            out.append(p)
        if (fp <= 0) != (fq <= 0):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def _disk_center(x: Any) -> complex:
    if x is None:
        return 0j
    c = as_complex_array([x]) if isinstance(x, (list, tuple)) and len(x) == 2 else \
        as_complex_array(x)
    return complex(c[0]) if c.size else 0j


def region_params(region: Mapping | None) -> dict[str, Any]:
    """The usable pieces of a region spec: ``alpha``, ``disk_radius``, ``disk_center``,
    ``min_damping`` (in (0, 1]), ``strip`` (``(lo, hi)`` bounds on Re s)."""
    r = d(region)
    out: dict[str, Any] = {}
    a = num(r.get("alpha"))
    if a is not None:
        out["alpha"] = a
    rad = num(r.get("disk_radius"))
    if rad is not None and rad > 0:
        out["disk_radius"] = rad
        out["disk_center"] = _disk_center(r.get("disk_center"))
    z = num(r.get("min_damping"))
    if z is not None and 0.0 < z <= 1.0:
        out["min_damping"] = z
    strip = r.get("vertical_strip")
    if isinstance(strip, Mapping):
        strip = [strip.get("left", strip.get("min")), strip.get("right", strip.get("max"))]
    if isinstance(strip, (list, tuple)) and len(strip) == 2:
        lo, hi = num(strip[0]), num(strip[1])
        if lo is not None and hi is not None and lo < hi:
            out["strip"] = (lo, hi)
    return out


def region_polygon(region: Mapping | None, box: tuple[float, float, float, float],
                   *, disk_vertices: int = 180) -> np.ndarray:
    """The s-plane pole region intersected with a view box, as a polygon, shape (m, 2).

    The region is ``{Re s <= -alpha} ∩ {|s - c| <= r} ∩ {damping >= zeta} ∩ {lo <= Re s <=
    hi}`` for whichever pieces are given; the damping sector is ``|Im s| <= -Re s tan(arccos
    zeta)``. ``box`` is ``(xmin, xmax, ymin, ymax)``. All pieces are convex, so successive
    half-plane clipping of the box is exact up to the polygonal disk (``disk_vertices``
    edges, circumscribed so the polygon contains the disk).
    """
    x0, x1, y0, y1 = box
    poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    p = region_params(region)
    if "alpha" in p:
        poly = _clip(poly, 1.0, 0.0, -p["alpha"])
    if "strip" in p:
        poly = _clip(poly, -1.0, 0.0, -p["strip"][0])
        poly = _clip(poly, 1.0, 0.0, p["strip"][1])
    if "min_damping" in p:
        th = math.acos(min(p["min_damping"], 1.0))
        s, co = math.sin(th), math.cos(th)
        poly = _clip(poly, s, co, 0.0)
        poly = _clip(poly, s, -co, 0.0)
    if "disk_radius" in p:
        c, rad = p["disk_center"], p["disk_radius"]
        for k in range(disk_vertices):
            ang = 2 * math.pi * (k + 0.5) / disk_vertices
            a, b = math.cos(ang), math.sin(ang)
            # tangent half-planes: the polygon circumscribes the disk
            poly = _clip(poly, a, b, a * c.real + b * c.imag + rad)
            if not poly:
                break
    return np.array(poly, dtype=float).reshape(-1, 2)


def region_text(region: Mapping | None, *, plane: str = "s") -> str:
    """Plain-text description of a pole region spec (always in s-plane terms)."""
    p = region_params(region)
    parts = []
    if "alpha" in p:
        parts.append(f"Re s <= -{p['alpha']:g}")
    if "disk_radius" in p:
        c = p["disk_center"]
        cs = f"{c.real:g}" if c.imag == 0 else f"{c.real:g}{c.imag:+g}j"
        parts.append(f"|s - ({cs})| <= {p['disk_radius']:g}")
    if "min_damping" in p:
        parts.append(f"damping >= {p['min_damping']:g}")
    if "strip" in p:
        parts.append(f"{p['strip'][0]:g} <= Re s <= {p['strip'][1]:g}")
    desc = text(d(region).get("description"))
    if desc and not parts:
        return desc
    return ", ".join(parts) if parts else "stability only (no region constraint reported)"


def densify(poly: np.ndarray, step: float, *, max_points: int = 4000) -> np.ndarray:
    """Insert points along the closed polygon's edges so no edge is longer than ``step``."""
    if poly.shape[0] < 2:
        return poly
    pts = [poly[0]]
    closed = np.vstack([poly, poly[:1]])
    edges = np.diff(closed, axis=0)
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    budget = max(2, max_points // max(1, poly.shape[0]))
    for i, (e, length) in enumerate(zip(edges, lengths, strict=True)):
        n = int(min(budget, max(1, math.ceil(length / step))))
        ts = np.arange(1, n + 1) / n
        pts.extend(closed[i] + ts[:, None] * e)
    return np.array(pts)


def region_boundary_z(region: Mapping | None, dt: float) -> np.ndarray | None:
    """The image ``z = exp(s dt)`` of an s-plane region spec, as a closed curve (m, 2).

    The region is restricted to the primary strip ``|Im s| <= pi/dt`` (where the map is one
    to one) and to ``Re s >= -40/dt`` (whose image is the disk ``|z| < e^-40``, i.e. the
    origin), its polygon densified (straight edges become circles, rays and spirals in z) and
    mapped. ``None`` when ``dt`` is not a positive number. A region with no pieces maps to the
    unit disk (stability only).
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        return None
    wmax = math.pi / dt
    box = (-40.0 / dt, 0.0, -wmax, wmax)
    poly = region_polygon(region, box, disk_vertices=360)
    if poly.shape[0] < 3:
        return np.zeros((0, 2))
    # step in s so that adjacent z points are close (|dz| ~ |z| dt |ds|)
    dense = densify(poly, step=0.02 / dt, max_points=1500)
    z = np.exp((dense[:, 0] + 1j * dense[:, 1]) * dt)
    return np.c_[z.real, z.imag]


def boundary_points(region: Mapping | None) -> list[np.ndarray]:
    """Region boundaries given in the artifact as point lists: ``region.boundary`` (one list
    of [re, im] points or several) and ``region.pieces[i].boundary``."""
    r = d(region)
    out: list[np.ndarray] = []

    def add(b: Any) -> None:
        items = l(b)
        if not items:
            return
        if all(isinstance(p, (list, tuple)) and len(p) == 2 and not isinstance(p[0], (list,
               tuple)) for p in items[:5]):
            z = as_complex_array(items[:20000])
            if z.size >= 2:
                out.append(np.c_[z.real, z.imag])
        else:
            for sub in items[:50]:
                add(sub)

    add(r.get("boundary"))
    for piece in l(r.get("pieces"))[:50]:
        add(d(piece).get("boundary"))
    return out


# ----------------------------------------------------------------------------------------
# bounds, named for what they bound
# ----------------------------------------------------------------------------------------
def named_bounds(bounds: Any) -> tuple[Mapping, Mapping]:
    """``(synthesis, deployed)`` of a ``bounds`` entry: gains.json ``lmi.bounds``, synthesis.json
    ``bounds``, sweep.json ``points[i].bounds`` (each ``{hinf, h2}``; deployed may be empty).
    Files written before the bounds were named carry ``bounds.{hinf, h2}``: those were the
    state-feedback synthesis bounds, and are read as such."""
    b = d(bounds)
    if "synthesis" in b or "deployed" in b:
        return d(b.get("synthesis")), d(b.get("deployed"))
    return {k: b[k] for k in ("hinf", "h2") if k in b}, {}


def sweep_bound(point: Mapping, key: str) -> tuple[float | None, str]:
    """``(value, which)``: the bound ``key`` ("hinf" / "h2") a sweep point shows: the deployed
    loop's (user units) when present, else the synthesis bound (normalized units, older files)."""
    syn, dep = named_bounds(d(point).get("bounds"))
    v = num(dep.get(key), allow_inf=True)
    if v is not None:
        return v, "deployed"
    return num(syn.get(key), allow_inf=True), "synthesis"


# ----------------------------------------------------------------------------------------
# sweep
# ----------------------------------------------------------------------------------------
def sweep_points(sweep: Mapping | None) -> list[Mapping]:
    """``sweep.points[i]`` that are mappings."""
    return [d(p) for p in l(d(sweep).get("points"))[:5000] if isinstance(p, Mapping)]


def point_passed(p: Mapping) -> bool | None:
    """A sweep point's verdict: ``verdict`` as a bool, ``"pass"``/``"fail"``, ``{pass}`` or
    ``{controller: {pass}}`` (all must pass); ``None`` when unknown."""
    v = p.get("verdict")
    if isinstance(v, bool):
        return v
    if isinstance(v, str):
        s = v.lower()
        return True if s in ("pass", "passed", "ok", "true") else (
            False if s in ("fail", "failed", "false") else None)
    v = d(v)
    if "pass" in v or "ok" in v:
        x = v.get("pass", v.get("ok"))
        return x if isinstance(x, bool) else None
    flags = [d(c).get("pass", d(c).get("ok")) for c in v.values()]
    flags = [f for f in flags if isinstance(f, bool)]
    if not flags:
        return None
    return all(flags)


def chosen_index(sweep: Mapping | None, gains: Mapping | None = None) -> int | None:
    """Index of the chosen design: ``sweep.chosen`` / ``sweep.selected`` / ``sweep.baseline``
    (the configuration's own point, as ``designer sweep`` writes it; index or params),
    a point with ``chosen``/``selected`` true, or the point whose params equal the config
    values in ``gains.provenance.config``."""
    s = d(sweep)
    pts = sweep_points(s)
    for key in ("chosen", "selected", "chosen_index", "baseline"):
        v = s.get(key)
        if isinstance(v, bool):
            continue
        if isinstance(v, int) and 0 <= v < len(pts):
            return v
        if isinstance(v, Mapping):
            v = d(v.get("params", v))
            for i, p in enumerate(pts):
                if d(p.get("params")) == v:
                    return i
    for i, p in enumerate(pts):
        if p.get("chosen") is True or p.get("selected") is True:
            return i
    cfg = d(d(d(gains).get("provenance")).get("config"))
    if cfg:
        for i, p in enumerate(pts):
            params = d(p.get("params"))
            if params and all(k in cfg and _same(cfg[k], v) for k, v in params.items()):
                return i
    return None


def _same(a: Any, b: Any) -> bool:
    x, y = num(a), num(b)
    if x is not None and y is not None:
        return math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12)
    return a == b
