"""Artifact dictionaries -> inline SVG figures for the design report.

Each public function takes the parsed JSON of one artifact (or one entry of it) and returns a
:class:`Figure`, or ``None`` when the artifact does not hold the data that figure needs, so
the report can say so instead of failing. Nothing here recomputes a design: poles, norms and
responses are drawn as the artifacts report them. Region boundaries are drawn from the region
parameters with elementary geometry (a half-plane, a disk, a damping sector).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .svg import PALETTE, Panel, as_complex_array, as_float_array, render_svg

__all__ = [
    "Figure",
    "recording_figure",
    "fit_figure",
    "residuals_figure",
    "pole_zero_figure",
    "bode_figure",
    "region_figure",
    "observer_figure",
    "validation_figures",
    "region_polygon",
    "region_text",
]

#: colour per controller name (others cycle through the palette)
CONTROLLER_COLORS = {"lmi": PALETTE[0], "rfl": PALETTE[1]}


@dataclass(frozen=True)
class Figure:
    """One rendered figure.

    Attributes
    ----------
    key : str
        Unique id within a report (also the HTML ``id`` of the ``<figure>``).
    title : str
        Plain-text title (escaped by the HTML layer).
    caption : str
        Plain-text caption (escaped by the HTML layer).
    svg : str
        A complete ``<svg>`` element; all text inside it is already escaped.
    """

    key: str
    title: str
    caption: str
    svg: str


def _d(obj: Any) -> Mapping:
    return obj if isinstance(obj, Mapping) else {}


def _name(model: Mapping, index: int) -> str:
    name = model.get("name")
    return str(name) if name not in (None, "") else f"model {index + 1}"


def _seq(x: Any) -> list:
    return list(x) if isinstance(x, (list, tuple)) else []


def _has(seq: Any) -> bool:
    return isinstance(seq, Sequence) and not isinstance(seq, str) and len(seq) > 0


# ----------------------------------------------------------------------------------------
# recordings and identification
# ----------------------------------------------------------------------------------------
def recording_figure(model: Mapping, *, index: int = 0, trace_key: str = "trace",
                     label: str = "recording", name: str | None = None) -> Figure | None:
    """Input ``u`` (V) and output ``y`` (deg) against time of one recording.

    Parameters
    ----------
    model : mapping
        One entry of ``models.json["models"]``; reads ``model[trace_key].{t, u, y}``
        (``trace_key="trace"`` for the estimation recording; pass the validation dict with
        ``trace_key="trace"`` for the validation recording).
    """
    tr = _d(model.get(trace_key))
    t = as_float_array(tr.get("t"))
    if t.size == 0 or not (_has(tr.get("u")) or _has(tr.get("y"))):
        return None
    name = name if name is not None else _name(model, index)
    src = _d(model.get("source")).get("path")
    pu = Panel(title="input u", ylabel="u [V]")
    pu.line(t, tr.get("u"), color=PALETTE[0])
    py = Panel(title="output y", xlabel="time [s]", ylabel="y [deg]")
    py.line(t, tr.get("y"), color=PALETTE[2])
    title = f"{label.capitalize()}: {name}"
    cap = f"Input and output of {label} {src or name} (as stored in models.json, decimated)."
    key = f"{label.replace(' ', '-')}-{index}"
    return Figure(key, title, cap, render_svg([pu, py], key=key, title=title, panel_height=190))


def fit_figure(model: Mapping, *, index: int = 0, validation: bool = False) -> Figure | None:
    """Measured output against the free-run simulation of the identified ARX model.

    Reads ``model.trace.{t, y, y_sim}`` (or ``model.validation.trace`` when ``validation``).
    """
    holder = _d(model.get("validation")) if validation else model
    tr = _d(holder.get("trace"))
    t = as_float_array(tr.get("t"))
    if t.size == 0 or not _has(tr.get("y")):
        return None
    fit = _d(holder.get("fit")).get("simulation_percent")
    name = _name(model, index)
    what = "validation recording" if validation else "estimation recording"
    p = Panel(title=f"{what}: measured vs simulated", xlabel="time [s]", ylabel="y [deg]")
    p.line(t, tr.get("y"), label="measured", color="#444444", width=1.2)
    if _has(tr.get("y_sim")):
        p.line(t, tr.get("y_sim"), label="simulated (free run)", color=PALETTE[1], width=1.4)
    fit_txt = f"simulation fit {_pct(fit)}" if fit is not None else "fit not reported"
    key = f"{'valfit' if validation else 'fit'}-{index}"
    title = f"{name}: measured vs simulated output ({what})"
    cap = f"Free-run simulation of the identified model on the {what}; {fit_txt}."
    return Figure(key, title, cap, render_svg([p], key=key, title=title, panel_height=240))


def _pct(x: Any) -> str:
    v = as_float_array([x])
    if not (v.size and math.isfinite(v[0])):
        return "n/a"
    return f"{v[0]:.1f} %" if abs(v[0]) < 1e6 else f"{v[0]:.4g} %"


def residuals_figure(residuals: Mapping | None, *, key: str, name: str) -> Figure | None:
    """Residual whiteness and independence tests with the confidence band.

    Reads ``residuals.{lags, autocorrelation, cross_correlation, bound,
    autocorrelation_ok, cross_correlation_ok}``; the band is ``+-bound`` (the 99 % band
    of the identification stage).
    """
    r = _d(residuals)
    lags = as_float_array(r.get("lags"))
    if lags.size == 0:
        return None
    bound = as_float_array([r.get("bound")])
    panels = []
    for field_, lag_key, title, ok_key in (
        ("autocorrelation", "lags", "residual autocorrelation", "autocorrelation_ok"),
        ("cross_correlation", "cross_lags", "input-residual cross-correlation",
         "cross_correlation_ok"),
    ):
        vals = r.get(field_)
        if not _has(vals):
            continue
        # the cross-correlation may have its own (two-sided) lags
        x = as_float_array(r.get(lag_key)) if _has(r.get(lag_key)) else lags
        ok = r.get(ok_key)
        verdict = "" if ok is None else ("  (inside band)" if ok else "  (OUTSIDE band)")
        p = Panel(title=title + verdict, xlabel="lag [samples]", ylabel="correlation")
        if bound.size and math.isfinite(bound[0]):
            p.hband(-abs(bound[0]), abs(bound[0]), label="99 % band")
        p.stems(x, vals, color=PALETTE[0] if ok is not False else PALETTE[1])
        p.hline(0.0, color="#888888", dash=None, width=0.6)
        panels.append(p)
    if not panels:
        return None
    title = f"{name}: residual tests"
    cap = ("Normalized residual autocorrelation and input-residual cross-correlation; the "
           "shaded band is the 99 % confidence band for white, independent residuals.")
    return Figure(key, title, cap, render_svg(panels, key=key, title=title, panel_height=200))


# ----------------------------------------------------------------------------------------
# models
# ----------------------------------------------------------------------------------------
def pole_zero_figure(model: Mapping, *, index: int = 0) -> Figure | None:
    """Continuous-time pole-zero map (s-plane, rad/s) of one identified model."""
    cont = _d(model.get("continuous"))
    poles = as_complex_array(cont.get("poles"))
    zeros = as_complex_array(cont.get("zeros"))
    poles, zeros = poles[np.abs(poles) < _HUGE], zeros[np.abs(zeros) < _HUGE]
    if poles.size == 0 and zeros.size == 0:
        return None
    name = _name(model, index)
    p = Panel(title="s-plane", xlabel="Re s [rad/s]", ylabel="Im s [rad/s]", equal=True)
    pts = np.concatenate([poles, zeros, [0j]])
    span = max(float(np.max(np.abs(pts.real))), float(np.max(np.abs(pts.imag))), 1e-3)
    p.xlim = (float(min(pts.real.min(), 0.0)) - 0.15 * span,
              float(max(pts.real.max(), 0.0)) + 0.15 * span)
    ym = float(np.max(np.abs(pts.imag))) + 0.15 * span
    p.ylim = (-ym, ym)
    p.vline(0.0, color="#888888", dash=None, width=0.8)
    p.hline(0.0, color="#bbbbbb", dash=None, width=0.6)
    p.points(poles.real, poles.imag, marker="x", label="poles", color=PALETTE[0], size=5)
    if zeros.size:
        p.points(zeros.real, zeros.imag, marker="o", label="zeros", color=PALETTE[1], size=5)
    key = f"pz-{index}"
    title = f"{name}: pole-zero map"
    cap = "Poles (x) and zeros (o) of the continuous model (Tustin d2c of the ARX fit)."
    return Figure(key, title, cap, render_svg([p], key=key, title=title, width=500,
                                              panel_height=260))


def bode_figure(models: Sequence[Mapping]) -> Figure | None:
    """Bode magnitude (dB) and phase (deg) of every model, overlaid (w in rad/s)."""
    pm = Panel(title="magnitude", ylabel="|G| [dB]", xlog=True)
    pp = Panel(title="phase", xlabel="frequency [rad/s]", ylabel="phase [deg]", xlog=True)
    count = 0
    for i, m in enumerate(models):
        b = _d(_d(m).get("bode"))
        w = as_float_array(b.get("w"))
        if w.size == 0:
            continue
        c = PALETTE[i % len(PALETTE)]
        pm.line(w, b.get("mag_db"), label=_name(m, i), color=c)
        pp.line(w, b.get("phase_deg"), color=c)
        count += 1
    if not count:
        return None
    key = "bode"
    title = "Bode plots of the identified models"
    cap = "Frequency responses of the continuous models, one colour per model."
    return Figure(key, title, cap, render_svg([pm, pp], key=key, title=title, panel_height=210))


# ----------------------------------------------------------------------------------------
# LMI region, closed-loop and observer poles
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


#: region parameters and poles beyond this magnitude are treated as unusable
_HUGE = 1e100


def _num_or_none(x: Any) -> float | None:
    v = as_float_array([x])
    return float(v[0]) if v.size and math.isfinite(v[0]) and abs(v[0]) < _HUGE else None


def _disk_center(x: Any) -> complex | None:
    if x is None:
        return None
    c = as_complex_array([x]) if isinstance(x, (list, tuple)) else as_complex_array(x)
    return complex(c[0]) if c.size and abs(c[0]) < _HUGE else None


def region_polygon(region: Mapping | None, box: tuple[float, float, float, float],
                   *, disk_vertices: int = 180) -> np.ndarray:
    """The pole region intersected with a view box, as a polygon, shape (m, 2).

    The region is ``{s : Re s <= -alpha} ∩ {|s - c| <= r} ∩ {damping >= zeta}`` for
    whichever of ``alpha``, ``disk_radius`` / ``disk_center`` and ``min_damping`` are given;
    the damping sector is ``|Im s| <= -Re s * tan(arccos zeta)``. ``box`` is
    ``(xmin, xmax, ymin, ymax)``. All three sets are convex, so successive half-plane
    clipping of the box is exact up to the polygonal disk (``disk_vertices`` edges,
    circumscribed so the polygon contains the disk).
    """
    x0, x1, y0, y1 = box
    poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    r = _d(region)
    alpha = _num_or_none(r.get("alpha"))
    if alpha is not None:
        poly = _clip(poly, 1.0, 0.0, -alpha)
    zeta = _num_or_none(r.get("min_damping"))
    if zeta is not None and 0.0 < zeta <= 1.0:
        th = math.acos(min(zeta, 1.0))
        s, co = math.sin(th), math.cos(th)
        # y <= -x tan(th)  <=>  co*y + s*x <= 0 ;  y >= x tan(th) <=> -co*y + s*x <= 0
        poly = _clip(poly, s, co, 0.0)
        poly = _clip(poly, s, -co, 0.0)
    rad = _num_or_none(r.get("disk_radius"))
    if rad is not None and rad > 0:
        c = _disk_center(r.get("disk_center")) or 0j
        for k in range(disk_vertices):
            # tangent half-planes: the polygon circumscribes the disk
            ang = 2 * math.pi * (k + 0.5) / disk_vertices
            a, b = math.cos(ang), math.sin(ang)
            poly = _clip(poly, a, b, a * c.real + b * c.imag + rad)
            if not poly:
                break
    return np.array(poly, dtype=float).reshape(-1, 2)


def region_text(region: Mapping | None) -> str:
    """Plain-text description of a pole region (``alpha``, disk, ``min_damping``)."""
    r = _d(region)
    parts = []
    if _num_or_none(r.get("alpha")) is not None:
        parts.append(f"Re s <= -{_num_or_none(r.get('alpha')):g}")
    if _num_or_none(r.get("disk_radius")) is not None:
        c = _disk_center(r.get("disk_center")) or 0j
        cs = f"{c.real:g}" if c.imag == 0 else f"{c.real:g}{c.imag:+g}j"
        parts.append(f"|s - ({cs})| <= {_num_or_none(r.get('disk_radius')):g}")
    if _num_or_none(r.get("min_damping")) is not None:
        parts.append(f"damping >= {_num_or_none(r.get('min_damping')):g}")
    return ", ".join(parts) if parts else "no region constraint reported"


def _region_panel(region: Mapping | None, pole_sets: list[tuple[str, np.ndarray, str, str]],
                  extra: np.ndarray | None, *, title: str) -> Panel:
    r = _d(region)
    pts = [ps for _, ps, _, _ in pole_sets if ps.size]
    if extra is not None and extra.size:
        pts.append(extra)
    allp = np.concatenate(pts) if pts else np.zeros(0, dtype=complex)
    allp = allp[np.abs(allp) < _HUGE]
    alpha = _num_or_none(r.get("alpha"))
    rad = _num_or_none(r.get("disk_radius"))
    c = _disk_center(r.get("disk_center")) or 0j
    xs = list(allp.real) + [0.0]
    ys = list(np.abs(allp.imag)) + [0.0]
    if alpha is not None:
        xs.append(-alpha)
    if rad is not None and rad > 0:
        xs += [c.real - rad, c.real + rad]
        ys += [abs(c.imag) + rad]
    xmin, xmax = min(xs), max(xs)
    span = max(xmax - xmin, 2 * max(ys), 1e-3)
    xmin, xmax = xmin - 0.08 * span, xmax + 0.08 * span
    ym = max(ys) + 0.08 * span
    p = Panel(title=title, xlabel="Re s [rad/s]", ylabel="Im s [rad/s]", equal=True,
              xlim=(xmin, xmax), ylim=(-ym, ym))
    # make the clipping box generous: the equal-aspect layout may widen the view
    big = 4 * span
    poly = region_polygon(r, (xmin - big, xmax + big, -ym - big, ym + big))
    if poly.shape[0] >= 3:
        p.polygon(poly[:, 0], poly[:, 1], label="region", color="#009e73", fill_opacity=0.12,
                  stroke=False)
    if alpha is not None:
        p.segment(-alpha, -ym - big, -alpha, ym + big, color="#009e73", dash="5 3",
                  css_class="region-alpha")
    if rad is not None and rad > 0:
        p.circle(c.real, c.imag, rad, color="#009e73", fill_opacity=0.0, dash="5 3")
    zeta = _num_or_none(r.get("min_damping"))
    if zeta is not None and 0.0 < zeta <= 1.0:
        th = math.acos(zeta)
        length = 2 * (span + big)
        for sgn in (1.0, -1.0):
            p.segment(0.0, 0.0, -length * math.cos(th), sgn * length * math.sin(th),
                      color="#009e73", dash="5 3", css_class="region-sector")
    p.vline(0.0, color="#888888", dash=None, width=0.8)
    p.hline(0.0, color="#bbbbbb", dash=None, width=0.6)
    if extra is not None and extra.size:
        p.points(extra.real, extra.imag, marker=".", size=1.6, color="#7f7f7f", opacity=0.55,
                 label="interior samples")
    for label, ps, color, marker in pole_sets:
        if ps.size:
            p.points(ps.real, ps.imag, marker=marker, size=4.5, color=color, label=label)
    return p


def region_figure(synthesis: Mapping | None) -> Figure | None:
    """Pole region with the closed-loop poles of every vertex and of the interior samples.

    Reads ``synthesis.region``, ``synthesis.vertices[i].{label, poles, in_region}`` and
    ``synthesis.certification.random_points.poles``.
    """
    s = _d(synthesis)
    sets = []
    for i, v in enumerate(_seq(s.get("vertices"))):
        v = _d(v)
        ps = as_complex_array(v.get("poles"))
        label = str(v.get("label") or f"vertex {i + 1}")
        if v.get("in_region") is False:
            label += " (outside)"
        sets.append((label, ps, PALETTE[i % len(PALETTE)], "x"))
    rnd = _d(_d(s.get("certification")).get("random_points"))
    extra = as_complex_array(rnd.get("poles"))
    if not any(ps.size for _, ps, _, _ in sets) and extra.size == 0:
        return None
    p = _region_panel(s.get("region"), sets, extra, title="closed-loop poles (state feedback)")
    key = "lmi-region"
    title = "LMI pole region and closed-loop poles"
    cap = (f"Region: {region_text(s.get('region'))}. Crosses: closed-loop poles of each "
           f"vertex with the synthesized K; grey dots: {rnd.get('count', extra.size)} "
           f"random interior points of the polytope (as certified).")
    return Figure(key, title, cap, render_svg([p], key=key, title=title, panel_height=320))


def observer_figure(observer: Mapping | None) -> Figure | None:
    """Observer poles (``A - L C``) of every vertex inside the observer region.

    Reads ``observer.vertices[i].{label, poles, in_region}`` or ``observer.poles`` (one list
    per vertex, or one flat list), ``observer.certification.random_points.poles`` and
    ``observer.region``.
    """
    o = _d(observer)
    sets = []
    for i, v in enumerate(_seq(o.get("vertices"))):
        v = _d(v)
        label = str(v.get("label") or f"vertex {i + 1}")
        if v.get("in_region") is False:
            label += " (outside)"
        sets.append((label, as_complex_array(v.get("poles")), PALETTE[i % len(PALETTE)], "x"))
    raw = o.get("poles")
    if not sets and _has(raw):
        nested = all(isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple))
                     for v in raw)
        groups = raw if nested else [raw]
        for i, g in enumerate(groups):
            sets.append((f"vertex {i + 1}" if nested else "observer poles", as_complex_array(g),
                         PALETTE[i % len(PALETTE)], "x"))
    rnd = _d(_d(o.get("certification")).get("random_points"))
    extra = as_complex_array(rnd.get("poles"))
    if not any(ps.size for _, ps, _, _ in sets) and extra.size == 0:
        return None
    p = _region_panel(o.get("region"), sets, extra, title="observer poles")
    key = "lmi-observer"
    title = "Observer poles"
    cap = f"Eigenvalues of A - L C per vertex; observer region: {region_text(o.get('region'))}."
    if extra.size:
        cap += f" Grey dots: {rnd.get('count', extra.size)} random interior points."
    return Figure(key, title, cap, render_svg([p], key=key, title=title, panel_height=300))


# ----------------------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------------------
def _controller_color(name: str, order: list[str]) -> str:
    c = CONTROLLER_COLORS.get(name.lower())
    if c is not None:
        return c
    if name not in order:
        order.append(name)
    return PALETTE[(2 + order.index(name)) % len(PALETTE)]


def validation_figures(validation: Mapping | None, *,
                       actuator: Mapping | None = None) -> list[Figure]:
    """Time responses (output, control) of every scenario, both controllers overlaid.

    Reads ``validation.traces[i].{controller, scenario, plant, t, y, u, d}``, and
    ``validation.plants[j].{label, kind}`` to draw vertex plants solid and interior plants
    faint; ``actuator.{u_min, u_max}`` (from gains.json) adds the limits to the control plot.
    """
    v = _d(validation)
    traces = [t for t in _seq(v.get("traces")) if isinstance(t, Mapping)]
    if not traces:
        return []
    kinds = {str(_d(p).get("label")): _d(p).get("kind") for p in _seq(v.get("plants"))}
    scen_meta = {str(_d(s).get("name")): _d(s) for s in _seq(v.get("scenarios"))}
    order: list[str] = []
    scenarios: list[str] = []
    for t in traces:
        sname = str(t.get("scenario"))
        if sname not in scenarios:
            scenarios.append(sname)
    figs = []
    act = _d(actuator)
    for si, sname in enumerate(scenarios):
        py = Panel(title="output y (platform angle)", ylabel="y [deg]")
        pu = Panel(title="control u", xlabel="time [s]", ylabel="u [V]")
        drew_d = False
        for t in traces:
            if str(t.get("scenario")) != sname:
                continue
            ctrl = str(t.get("controller"))
            col = _controller_color(ctrl, order)
            interior = kinds.get(str(t.get("plant"))) == "interior"
            w, op = (0.8, 0.35) if interior else (1.4, 0.9)
            tt = t.get("t")
            if not drew_d and _has(t.get("d")):
                py.line(tt, t.get("d"), label="disturbance d", color="#7f7f7f", dash="4 3",
                        width=1.0)
                drew_d = True
            py.line(tt, t.get("y"), label=ctrl, color=col, width=w, opacity=op)
            pu.line(tt, t.get("u"), label=ctrl, color=col, width=w, opacity=op)
        for k in ("u_min", "u_max"):
            lim = _num_or_none(act.get(k))
            if lim is not None:
                pu.hline(lim, color="#cc0000", dash="2 3", width=0.8,
                         label="actuator limit")
        meta = scen_meta.get(sname, {})
        desc = [str(meta.get("kind") or "")]
        if _num_or_none(meta.get("amplitude_deg")) is not None:
            desc.append(f"{_num_or_none(meta.get('amplitude_deg')):g} deg")
        if _num_or_none(meta.get("frequency_hz")) is not None:
            desc.append(f"{_num_or_none(meta.get('frequency_hz')):g} Hz")
        if _num_or_none(meta.get("noise_std")) is not None:
            desc.append(f"noise std {_num_or_none(meta.get('noise_std')):g}")
        key = f"validation-{si}"
        title = f"Validation scenario {sname}"
        cap = (f"Scenario {sname} ({', '.join(d for d in desc if d)}): output and control of "
               "each controller; solid = vertex plants, faint = interior plants.")
        figs.append(Figure(key, title, cap,
                           render_svg([py, pu], key=key, title=title, panel_height=210)))
    return figs
