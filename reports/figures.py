"""Artifact dictionaries -> figure specs for the design report.

Each public function takes the parsed JSON of one artifact (or one entry of it) and returns a
:class:`Figure`, or ``None`` when the artifact does not hold the data that figure needs, so
the report can say so instead of failing. A :class:`Figure` carries a plain, declarative
description of what to draw (see :mod:`reports.draw`); its :attr:`Figure.svg` is drawn by
matplotlib on first use (cached, see :mod:`reports.plotting`). Nothing here recomputes a
design: poles, margins, norms, responses are drawn as the artifacts report them. What *is*
computed here is presentation only: envelopes (min/max over plants or over time bins),
crossing frequencies located on the stored curves to place margin markers, the image
``z = exp(s dt)`` of an s-plane region spec, the zero-crossing rate of a recorded input.

Importing this module does not import matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import data as D
from .data import as_complex_array, as_float_array, d, l, num, region_polygon, region_text, text

__all__ = [
    "Figure",
    "recording_figure",
    "fit_figure",
    "residuals_figure",
    "pole_zero_figure",
    "bode_figure",
    "model_data_figure",
    "uncertainty_figure",
    "spread_figure",
    "region_figure",
    "observer_figure",
    "response_figures",
    "loop_figure",
    "sensitivity_figure",
    "nyquist_figure",
    "pareto_figure",
    "region_polygon",
    "region_text",
    "vertex_colors",
]

#: colour cycle (colour-blind-safe, Okabe–Ito order; grey is kept for interior plants)
PALETTE = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000")
GREY = "#7f7f7f"
LIMIT = "#c62828"
REGION = "#009e73"
OBS_REGION = "#cc79a7"
#: colour per controller kind (others cycle through the palette)
CONTROLLER_COLORS = {"lmi": PALETTE[0], "rfl": PALETTE[1]}
WIDTH = 9.6
HALF = 4.7
#: longest line drawn (points; longer series are decimated by stride)
MAX_LINE = 1600
#: time bins of an envelope drawn for a dense oscillation
ENVELOPE_BINS = 400
#: zero crossings beyond which a recorded signal is drawn as its envelope
DENSE_CROSSINGS = 160
COHERENCE_OK = 0.6
#: zero crossings of the output beyond which the fit figure adds a zoom
ZOOM_CROSSINGS = 40


@dataclass(frozen=True)
class Figure:
    """One figure of the report.

    Attributes
    ----------
    key : str
        Unique id within a report (also the HTML ``id`` of the ``<figure>``).
    title, caption : str
        Plain text (escaped by the HTML layer).
    spec : mapping
        What to draw (:mod:`reports.draw`), also the figure's cache key.
    draw : str
        Drawing function in :mod:`reports.draw`.
    """

    key: str
    title: str
    caption: str
    spec: Mapping = field(repr=False, compare=False)
    draw: str = "panels"

    @property
    def svg(self) -> str:
        """The inline ``<svg>`` element (drawn on first use, then cached)."""
        from .plotting import render_svg

        return render_svg(self.draw, self.spec, self.key)


# ----------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------
def _name(model: Mapping, index: int) -> str:
    name = model.get("name")
    return text(name) if name not in (None, "") else f"model {index + 1}"


def _pair(x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    a, b = as_float_array(x), as_float_array(y)
    n = min(a.size, b.size)
    return a[:n], b[:n]


def _decimate(n: int, max_points: int = MAX_LINE) -> slice:
    return slice(None, None, max(1, -(-n // max_points)))


def _line(x, y, **kw) -> dict:
    x, y = np.asarray(x, float), np.asarray(y, float)
    s = _decimate(min(x.size, y.size))
    return {"type": "line", "x": x[s], "y": y[s], **kw}


def _finite(*arrays: np.ndarray) -> np.ndarray:
    parts = [np.asarray(a, float).ravel() for a in arrays if np.size(a)]
    if not parts:
        return np.zeros(0)
    v = np.concatenate(parts)
    return v[np.isfinite(v)]


def _lim(values: np.ndarray, *, pad: float = 0.06, symmetric: bool = False,
         floor_span: float = 0.0) -> tuple[float, float] | None:
    v = values[np.isfinite(values)] if values.size else values
    if v.size == 0:
        return None
    lo, hi = float(v.min()), float(v.max())
    if symmetric:
        m = max(abs(lo), abs(hi))
        lo, hi = -m, m
    span = hi - lo
    if span <= max(floor_span, 1e-12 * max(1.0, abs(hi))):
        mid = 0.5 * (lo + hi)
        half = max(0.5 * floor_span, 0.5 * abs(mid) if mid else 0.0, 1e-9) or 1.0
        return mid - half, mid + half
    return lo - pad * span, hi + pad * span


def _envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS):
    """Min / max of ``y`` over ``bins`` equal time bins: (bin centre, lo, hi)."""
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size < 2:
        return t, y, y
    edges = np.linspace(t.min(), t.max(), bins + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    lo = np.full(bins, np.nan)
    hi = np.full(bins, np.nan)
    np.fmin.at(lo, idx, y)
    np.fmax.at(hi, idx, y)
    c = 0.5 * (edges[:-1] + edges[1:])
    keep = np.isfinite(lo)
    return c[keep], lo[keep], hi[keep]


def _crossings(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    ok = np.isfinite(t) & np.isfinite(u)
    t, u = t[ok], u[ok]
    if t.size < 3:
        return np.zeros(0)
    x = u - np.median(u)
    s = np.signbit(x)
    k = np.nonzero(s[1:] != s[:-1])[0]
    # linear interpolation of the crossing instant
    x0, x1 = x[k], x[k + 1]
    frac = np.where(x1 != x0, x0 / (x0 - x1), 0.5)
    return t[k] + frac * (t[k + 1] - t[k])


def _local_frequency(t: np.ndarray, u: np.ndarray, points: int = 300):
    """Zero-crossing rate of ``u`` (Hz) against time: the sweep of a chirp, (t, f)."""
    tc = _crossings(t, u)
    if tc.size < 4:
        return np.zeros(0), np.zeros(0)
    dtc = np.diff(tc)
    f = 1.0 / (2.0 * np.maximum(dtc, 1e-300))
    tm = 0.5 * (tc[1:] + tc[:-1])
    # running median over 5 half-periods: robust to noise-induced extra crossings
    if f.size >= 5:
        pad = np.pad(f, 2, mode="edge")
        f = np.median(np.lib.stride_tricks.sliding_window_view(pad, 5), axis=1)
    s = _decimate(f.size, points)
    return tm[s], f[s]


def _signal_items(t: np.ndarray, y: np.ndarray, color: str, label: str | None,
                  gid: str) -> tuple[list[dict], bool]:
    """A recorded signal: the line itself, or its min/max envelope when it oscillates
    faster than the plot can show (more than DENSE_CROSSINGS zero crossings)."""
    dense = _crossings(t, y).size > DENSE_CROSSINGS
    if dense:
        tc, lo, hi = _envelope(t, y)
        return [{"type": "band", "x": tc, "lo": lo, "hi": hi, "color": color, "alpha": 0.55,
                 "label": label, "gid": gid}], True
    return [_line(t, y, color=color, width=1.0, label=label, gid=gid)], False


def vertex_colors(labels: Sequence[str]) -> dict[str, str]:
    """Plant label -> colour, in the order given (vertices of the polytope)."""
    return {lab: PALETTE[i % len(PALETTE)] for i, lab in enumerate(labels)}


def controller_color(name: str, order: Sequence[str]) -> str:
    c = CONTROLLER_COLORS.get(name.lower())
    if c is not None:
        return c
    others = [n for n in order if n.lower() not in CONTROLLER_COLORS]
    i = others.index(name) if name in others else len(others)
    return PALETTE[(2 + i) % len(PALETTE)]


def _fig(key: str, title: str, caption: str, panels: list[dict], *, width: float = WIDTH,
         height: float = 3.0, grid: tuple[int, int] | None = None, legend: str | None = None,
         **extra: Any) -> Figure:
    spec = {"width": width, "height": height, "grid": list(grid or (len(panels), 1)),
            "legend": legend, "panels": panels, **extra}
    return Figure(key, title, caption, spec)


# ----------------------------------------------------------------------------------------
# recordings and identification
# ----------------------------------------------------------------------------------------
def recording_figure(model: Mapping, *, index: int = 0, units: D.Units | None = None,
                     trace_key: str = "trace", label: str = "recording",
                     name: str | None = None) -> Figure | None:
    """Input and output of one recording against time, readable for chirps and PRBS.

    Reads ``model[trace_key].{t, u, y}``.
    A dense oscillation (a chirp's high-frequency end) is drawn as its min/max envelope per
    time bin, and the input's zero-crossing rate is plotted under it, which shows the sweep.
    """
    un = units or D.Units()
    tr = d(model.get(trace_key))
    t = as_float_array(tr.get("t"))
    if t.size < 2 or not (l(tr.get("u")) or l(tr.get("y"))):
        return None
    name = name if name is not None else _name(model, index)
    src = text(d(model.get("source")).get("path"))
    panels: list[dict] = []
    notes = []
    tu, u = _pair(t, tr.get("u"))
    if u.size >= 2:
        items, dense = _signal_items(tu, u, PALETTE[0], None, "signal-u")
        panels.append({"title": "input u" + (" (min/max envelope: dense oscillation)" if dense
                                             else ""), "ylabel": un.u(), "items": items})
        tf, f = _local_frequency(tu, u)
        if dense and f.size >= 4:
            panels.append({"title": "input frequency (zero-crossing rate): the sweep",
                           "ylabel": "f [Hz]", "ylog": bool(np.nanmin(f) > 0 and
                                                            np.nanmax(f) / np.nanmin(f) > 20),
                           "items": [_line(tf, f, color=PALETTE[4], width=1.2,
                                           gid="sweep")]})
            notes.append("the input's zero-crossing rate (half the inverse of the time "
                         "between sign changes) shows the frequency sweep")
    ty, y = _pair(t, tr.get("y"))
    if y.size >= 2:
        items, dense = _signal_items(ty, y, PALETTE[2], None, "signal-y")
        panels.append({"title": "output y" + (" (min/max envelope)" if dense else ""),
                       "ylabel": un.y(), "items": items})
    if not panels:
        return None
    for i, p in enumerate(panels):
        if i:
            p["sharex"] = 0
        if i < len(panels) - 1:
            p["hide_xticklabels"] = True
    panels[-1]["xlabel"] = f"time [{un.time}]"
    heights = [1.0 if "frequency" not in p["title"] else 0.7 for p in panels]
    title = f"{label.capitalize()}: {name}"
    tf_ = t[np.isfinite(t)]
    span = f" over {float(tf_.max() - tf_.min()):.4g} {un.time}" if tf_.size else ""
    cap = (f"Input and output of {label} {src or name} as stored in models.json "
           f"({t.size} samples{span})"
           + (f"; {'; '.join(notes)}" if notes else "") + ".")
    key = f"{label.replace(' ', '-')}-{index}"
    return _fig(key, title, cap, panels, height=1.0 + 1.25 * sum(heights),
                height_ratios=heights, legend="below")


def fit_figure(model: Mapping, *, index: int = 0, validation: bool = False,
               units: D.Units | None = None) -> Figure | None:
    """Measured output against the free-run simulation of the identified ARX model.

    Reads ``model.trace.{t, u, y, y_sim}`` (``model.validation.trace`` when ``validation``).
    Panels: the whole record, a zoom on the window where the simulation error is largest,
    and the simulation error over the record.
    """
    un = units or D.Units()
    holder = d(model.get("validation")) if validation else model
    tr = d(holder.get("trace"))
    t, y = _pair(tr.get("t"), tr.get("y"))
    if y.size < 2:
        return None
    fit = num(d(holder.get("fit")).get("simulation_percent"))
    name = _name(model, index)
    what = "validation recording" if validation else "estimation recording"
    ys = as_float_array(tr.get("y_sim"))[: y.size]
    has_sim = ys.size == y.size and np.isfinite(ys).any()
    items = [_line(t, y, color="#444444", width=0.9, label="measured y", gid="measured")]
    if has_sim:
        items.append(_line(t, ys, color=PALETTE[1], width=1.0, label="simulated (free run)",
                           gid="simulated"))
    top = {"cell": [0, 0, 1, 2], "title": f"{what}: measured vs simulated",
           "ylabel": un.y(), "items": items, "xlabel": f"time [{un.time}]"}
    panels = [top]
    grid = (1, 2)
    row0 = 0
    tu, u = _pair(tr.get("t"), tr.get("u"))
    if validation and u.size >= 2:
        # the validation recording's input is shown nowhere else
        u_items, dense = _signal_items(tu, u, PALETTE[0], None, "signal-u")
        panels.insert(0, {"cell": [0, 0, 1, 2], "title": "input u" + (" (min/max envelope)"
                                                                      if dense else ""),
                          "ylabel": un.u(), "items": u_items, "hide_xticklabels": True})
        top["cell"] = [1, 0, 1, 2]
        top["sharex"] = 0
        row0 = 1
    zoom = False
    if has_sim:
        e = y - ys
        n = y.size
        win = max(min(n, 40), n // 10)
        ae = np.nan_to_num(np.abs(e), nan=0.0)
        csum = np.concatenate([[0.0], np.cumsum(ae)])
        start = int(np.argmax(csum[win:] - csum[:-win])) if n > win else 0
        sl = slice(start, start + win)
        # a zoom only where the whole record is too dense to read
        zoom = _crossings(t, y).size > ZOOM_CROSSINGS
        if zoom:
            panels.append({"cell": [row0 + 1, 0, 1, 1],
                           "title": f"zoom: {t[sl][0]:.4g}–{t[sl][-1]:.4g} {un.time} "
                                    "(largest error)",
                           "xlabel": f"time [{un.time}]", "ylabel": un.y(),
                           "items": [_line(t[sl], y[sl], color="#444444", width=1.0),
                                     _line(t[sl], ys[sl], color=PALETTE[1], width=1.2)]})
        panels.append({"cell": [row0 + 1, 1 if zoom else 0, 1, 1 if zoom else 2],
                       "title": "simulation error y − y_sim",
                       "xlabel": f"time [{un.time}]", "ylabel": un.y(),
                       "items": [_line(t, e, color=PALETTE[3], width=0.8, gid="error"),
                                 {"type": "hline", "value": 0.0, "color": GREY, "width": 0.6}],
                       "ylim": _lim(_finite(e), symmetric=True)})
        grid = (row0 + 2, 2)
    elif row0:
        grid = (2, 2)
    fit_txt = f"simulation fit {fit:.1f} %" if fit is not None else "fit not reported"
    key = f"{'valfit' if validation else 'fit'}-{index}"
    title = f"{name}: measured vs simulated output ({what})"
    cap = (f"Free-run simulation of the identified model on the {what}; {fit_txt}; below, "
           "the simulation error" + (" and a zoom on the window (10 % of the record) with the "
                                     "largest error." if has_sim and zoom else "."))
    height = (4.6 if has_sim else 2.8) + (1.6 if row0 else 0.0)
    if row0:
        cap = ("Input of the validation recording, then " + cap[0].lower() + cap[1:])
    return _fig(key, title, cap, panels, grid=grid, height=height, legend="below",
                height_ratios=[0.7, 1.0, 1.0][: grid[0]] if row0 else None)


def residuals_figure(residuals: Mapping | None, *, key: str, name: str) -> Figure | None:
    """Residual whiteness and independence tests with the confidence band.

    Reads ``residuals.{lags, autocorrelation, cross_lags, cross_correlation, bound,
    autocorrelation_ok, cross_correlation_ok}``. The autocorrelation is drawn from lag 1
    (lag 0 is 1 by normalization and would flatten every other lag); the band is ``±bound``.
    """
    r = d(residuals)
    lags = as_float_array(r.get("lags"))
    if lags.size == 0:
        return None
    bound = num(r.get("bound"))
    panels = []
    for field_, lag_key, title, ok_key in (
        ("autocorrelation", "lags", "residual autocorrelation (from lag 1)",
         "autocorrelation_ok"),
        ("cross_correlation", "cross_lags", "input–residual cross-correlation",
         "cross_correlation_ok"),
    ):
        vals = as_float_array(r.get(field_))
        if vals.size == 0:
            continue
        x = as_float_array(r.get(lag_key)) if l(r.get(lag_key)) else lags
        x, vals = _pair(x, vals)
        if field_ == "autocorrelation":
            keep = x != 0
            x, vals = x[keep], vals[keep]
        ok = r.get(ok_key)
        verdict = "" if ok is None else ("  — inside band" if ok else "  — OUTSIDE band")
        items: list[dict] = []
        if bound is not None and bound > 0:
            items.append({"type": "hspan", "lo": -abs(bound), "hi": abs(bound),
                          "color": REGION, "alpha": 0.15, "label": "99 % band"})
        inside = np.abs(vals) <= (abs(bound) if bound else np.inf)
        items.append({"type": "stems", "x": x[inside], "y": vals[inside], "color": PALETTE[0],
                      "gid": f"stems-{field_}"})
        if (~inside).any():
            items.append({"type": "stems", "x": x[~inside], "y": vals[~inside], "color": LIMIT,
                          "gid": f"stems-{field_}-out"})
        items.append({"type": "hline", "value": 0.0, "color": "#888888", "width": 0.6})
        m = float(np.nanmax(np.abs(vals))) if np.isfinite(vals).any() else 1.0
        top = max(1.15 * m, 1.8 * abs(bound) if bound else 0.0, 1e-6)
        panels.append({"title": title + verdict, "title_color": LIMIT if ok is False else None,
                       "xlabel": "lag [samples]", "ylabel": "correlation", "items": items,
                       "ylim": [-top, top]})
    if not panels:
        return None
    title = f"{name}: residual tests"
    cap = ("Normalized residual autocorrelation (lag 0, equal to 1, omitted) and input–"
           "residual cross-correlation; the shaded band is the 99 % confidence band for "
           "white, independent residuals; red stems leave it.")
    return _fig(key, title, cap, panels, grid=(1, len(panels)), height=2.5, legend="below")


# ----------------------------------------------------------------------------------------
# models
# ----------------------------------------------------------------------------------------
def _frame(points: np.ndarray, *, include: Sequence[complex] = (), pad: float = 0.12,
           min_half_height: float = 0.0) -> tuple[list[float], list[float]]:
    """View box around complex points: x range, symmetric y range."""
    pts = np.concatenate([points, np.asarray(include, complex)]) if len(include) else points
    pts = pts[np.isfinite(pts)]
    if pts.size == 0:
        return [-1.0, 1.0], [-1.0, 1.0]
    x0, x1 = float(pts.real.min()), float(pts.real.max())
    ym = float(np.abs(pts.imag).max())
    span = max(x1 - x0, 2 * ym, 1e-9)
    ym = max(ym + pad * span, min_half_height, 0.08 * span)
    return [x0 - pad * span, x1 + pad * span], [-ym, ym]


def _pz_panel(model: Mapping, index: int) -> dict | None:
    cont = d(model.get("continuous"))
    poles = as_complex_array(cont.get("poles"))
    zeros = as_complex_array(cont.get("zeros"))
    if poles.size == 0 and zeros.size == 0:
        return None
    xl, yl = _frame(np.concatenate([poles, zeros]), include=[0j])
    items = [{"type": "vline", "value": 0.0, "color": "#888888", "width": 0.8},
             {"type": "hline", "value": 0.0, "color": "#bbbbbb", "width": 0.6},
             {"type": "points", "x": poles.real, "y": poles.imag, "marker": "x",
              "color": PALETTE[0], "label": "poles", "gid": "poles", "size": 7}]
    if zeros.size:
        items.append({"type": "points", "x": zeros.real, "y": zeros.imag, "marker": "o",
                      "color": PALETTE[1], "filled": False, "label": "zeros", "gid": "zeros",
                      "size": 7})
    return {"title": _name(model, index), "xlabel": "Re s [rad/s]", "ylabel": "Im s [rad/s]",
            "items": items, "xlim": xl, "ylim": yl}


def pole_zero_figure(models: Sequence[Mapping]) -> Figure | None:
    """Continuous-time pole-zero maps (s-plane, rad/s), one panel per model."""
    panels = [p for p in (_pz_panel(d(m), i) for i, m in enumerate(models)) if p]
    if not panels:
        return None
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    for i, p in enumerate(panels):
        p["cell"] = [i // cols, i % cols, 1, 1]
    cap = ("Poles (x) and zeros (o) of each continuous model; each panel is framed on its "
           "own poles and zeros and the imaginary axis.")
    return _fig("pz", "Pole-zero maps of the identified models", cap, panels,
                grid=(rows, cols), height=0.6 + 2.6 * rows, legend="below")


def _bode(b: Mapping) -> dict | None:
    w, mag = _pair(b.get("w"), b.get("mag_db"))
    ok = w > 0
    if ok.sum() < 2:
        return None
    out = {"w": w[ok], "mag": mag[ok]}
    ph = as_float_array(b.get("phase_deg"))
    out["phase"] = ph[: w.size][ok[: ph.size]] if ph.size >= w.size else np.full(ok.sum(),
                                                                                 np.nan)
    for k, src in (("mag_lo", "mag_db_lo"), ("mag_hi", "mag_db_hi"), ("ph_lo", "phase_deg_lo"),
                   ("ph_hi", "phase_deg_hi")):
        v = as_float_array(b.get(src))
        if v.size >= w.size:
            out[k] = v[: w.size][ok]
    return out


def bode_figure(models: Sequence[Mapping], *, units: D.Units | None = None) -> Figure | None:
    """Bode magnitude (dB) and phase (deg) of every model, overlaid (w in rad/s), with the
    uncertainty band ``bode.{mag_db_lo, mag_db_hi, phase_deg_lo, phase_deg_hi}`` when stored."""
    un = units or D.Units()
    mag_items, ph_items = [], []
    count = 0
    banded = False
    for i, m in enumerate(models):
        b = _bode(d(d(m).get("bode")))
        if b is None:
            continue
        c = PALETTE[i % len(PALETTE)]
        name = _name(d(m), i)
        if "mag_lo" in b and "mag_hi" in b:
            mag_items.append({"type": "band", "x": b["w"], "lo": b["mag_lo"], "hi": b["mag_hi"],
                              "color": c, "alpha": 0.18, "gid": f"band-mag-{i}"})
            banded = True
        if "ph_lo" in b and "ph_hi" in b:
            ph_items.append({"type": "band", "x": b["w"], "lo": b["ph_lo"], "hi": b["ph_hi"],
                             "color": c, "alpha": 0.18})
        mag_items.append(_line(b["w"], b["mag"], color=c, label=name, gid=f"bode-mag-{i}"))
        ph_items.append(_line(b["w"], b["phase"], color=c, gid=f"bode-phase-{i}"))
        count += 1
    if not count:
        return None
    gain = f" [dB, {un.gain()}]" if un.gain() else " [dB]"
    panels = [{"title": "magnitude", "ylabel": "|G|" + gain, "xlog": True, "items": mag_items,
               "hide_xticklabels": True},
              {"title": "phase", "xlabel": "frequency [rad/s]", "ylabel": "phase [deg]",
               "xlog": True, "items": ph_items, "sharex": 0}]
    cap = "Frequency responses of the continuous models, one colour per model"
    cap += ("; shaded: the band from the ARX parameter covariance." if banded else ".")
    return _fig("bode", "Bode plots of the identified models", cap, panels, height=4.6,
                legend="below")


def _spectral(m: Mapping) -> dict | None:
    s = d(m.get("spectral"))
    w, mag = _pair(s.get("w"), s.get("mag_db"))
    ok = w > 0
    if ok.sum() < 2:
        return None
    ph = as_float_array(s.get("phase_deg"))
    coh = as_float_array(s.get("coherence"))
    out = {"w": w[ok], "mag": mag[ok],
           "phase": ph[: w.size][ok] if ph.size >= w.size else np.full(ok.sum(), np.nan),
           "coh": coh[: w.size][ok] if coh.size >= w.size else np.full(ok.sum(), np.nan),
           "method": text(s.get("method"), 80)}
    return out


def _interp_log(w_to: np.ndarray, w: np.ndarray, y: np.ndarray) -> np.ndarray:
    ok = np.isfinite(w) & np.isfinite(y) & (w > 0)
    if ok.sum() < 2:
        return np.full(w_to.shape, np.nan)
    order = np.argsort(w[ok])
    lw, ly = np.log(w[ok][order]), y[ok][order]
    out = np.interp(np.log(w_to), lw, ly, left=np.nan, right=np.nan)
    return out


def _phase_branch(model_w, model_ph, w, ph, weight) -> float:
    """The multiple of 360 deg that puts the estimate's phase on the model's branch."""
    mp = _interp_log(w, model_w, model_ph)
    diff = mp - ph
    ok = np.isfinite(diff) & (weight >= COHERENCE_OK)
    if not ok.any():
        ok = np.isfinite(diff)
    if not ok.any():
        return 0.0
    return 360.0 * round(float(np.median(diff[ok])) / 360.0)


def model_data_figure(model: Mapping, *, index: int = 0,
                      units: D.Units | None = None) -> Figure | None:
    """One model's Bode against the non-parametric estimate from its recording.

    Reads ``model.bode.{w, mag_db, phase_deg, mag_db_lo, mag_db_hi, phase_deg_lo,
    phase_deg_hi}`` and ``model.spectral.{w, mag_db, phase_deg, coherence, method}``. Points
    of the estimate with coherence below 0.6 are drawn hollow and grey (the data say little
    there). The frequency axis spans the estimate's range.
    """
    un = units or D.Units()
    m = d(model)
    est = _spectral(m)
    if est is None:
        return None
    b = _bode(d(m.get("bode")))
    name = _name(m, index)
    good = np.nan_to_num(est["coh"], nan=1.0) >= COHERENCE_OK
    mag_items, ph_items = [], []
    if b is not None:
        if "mag_lo" in b and "mag_hi" in b:
            mag_items.append({"type": "band", "x": b["w"], "lo": b["mag_lo"], "hi": b["mag_hi"],
                              "color": PALETTE[0], "alpha": 0.22,
                              "label": "model uncertainty (ARX covariance)", "gid": "model-band"})
        if "ph_lo" in b and "ph_hi" in b:
            ph_items.append({"type": "band", "x": b["w"], "lo": b["ph_lo"], "hi": b["ph_hi"],
                             "color": PALETTE[0], "alpha": 0.22})
        mag_items.append(_line(b["w"], b["mag"], color=PALETTE[0], width=1.5,
                               label="identified model", gid="model"))
        ph_items.append(_line(b["w"], b["phase"], color=PALETTE[0], width=1.5))
        shift = _phase_branch(b["w"], b["phase"], est["w"], est["phase"], est["coh"])
        # every point on the 360 deg branch nearest the model (a low-coherence phase,
        # unwrapped through noise, would otherwise wander by thousands of degrees)
        mp = _interp_log(est["w"], b["w"], b["phase"])
        per_point = np.where(np.isfinite(mp), 360.0 * np.round((mp - est["phase"]) / 360.0),
                             shift)
    else:
        shift = 0.0
        per_point = np.zeros(est["w"].size)
    for sel, lab, kw in ((good, f"estimate (coherence ≥ {COHERENCE_OK:g})",
                          {"color": "#222222", "filled": True}),
                         (~good, f"estimate (coherence < {COHERENCE_OK:g})",
                          {"color": GREY, "filled": False})):
        if sel.any():
            mag_items.append({"type": "points", "x": est["w"][sel], "y": est["mag"][sel],
                              "marker": "o", "size": 3.2, "label": lab,
                              "gid": "estimate" + ("" if kw["filled"] else "-low"), **kw})
            ph_items.append({"type": "points", "x": est["w"][sel],
                             "y": est["phase"][sel] + per_point[sel], "marker": "o", "size": 3.2,
                             **kw})
    wmin, wmax = float(np.nanmin(est["w"])), float(np.nanmax(est["w"]))
    xl = [wmin / 1.3, wmax * 1.3]

    def ylim_of(lines: list[np.ndarray]) -> list[float] | None:
        vals = []
        for w, y in lines:
            sel = (w >= xl[0]) & (w <= xl[1])
            vals.append(y[sel])
        lim = _lim(_finite(*vals), pad=0.08)
        return list(lim) if lim else None

    # the view is set by the model and the coherent points; incoherent ones may fall outside
    mag_lines = [(est["w"][good], est["mag"][good])]
    ph_lines = [(est["w"][good], est["phase"][good] + per_point[good])]
    if b is not None:
        mag_lines.append((b["w"], b["mag"]))
        ph_lines.append((b["w"], b["phase"]))
    gain = f" [dB, {un.gain()}]" if un.gain() else " [dB]"
    panels = [{"title": "magnitude", "ylabel": "|G|" + gain, "xlog": True, "items": mag_items,
               "xlim": xl, "ylim": ylim_of(mag_lines), "hide_xticklabels": True},
              {"title": "phase", "ylabel": "phase [deg]", "xlog": True, "items": ph_items,
               "sharex": 0, "ylim": ylim_of(ph_lines), "hide_xticklabels": True},
              {"title": "coherence", "ylabel": "γ²", "xlabel": "frequency [rad/s]",
               "xlog": True, "sharex": 0, "ylim": [0.0, 1.05], "yticks": [0.0, 0.5, 1.0],
               "items": [_line(est["w"], est["coh"], color="#222222", width=1.0,
                               gid="coherence"),
                         {"type": "hline", "value": COHERENCE_OK, "color": LIMIT, "style": "--",
                          "width": 0.8, "label": f"coherence {COHERENCE_OK:g}"}]}]
    method = f" ({est['method']})" if est["method"] else ""
    cap = (f"Bode plot of model {name} against the non-parametric estimate from its own "
           f"recording{method}; each estimate point is drawn on the 360° branch of the phase "
           "nearest the model. Hollow grey points: coherence below "
           f"{COHERENCE_OK:g}, where the recording does not determine the response (the view "
           "is scaled to the model and the coherent points; incoherent points may lie outside "
           "it).")
    return _fig(f"model-data-{index}", f"{name}: model vs data", cap, panels, height=5.6,
                height_ratios=[1.0, 1.0, 0.55], legend="below")


def uncertainty_figure(model: Mapping, *, index: int = 0) -> Figure | None:
    """One model's uncertainty bound ``|W(jω)|`` (relative error of its control model).

    Reads ``model.uncertainty.{frequency_rad_s, relative_bound, components, band_rad_s, rule}``:
    the bound as a thick line, its components (reduction, covariance, non-parametric estimate)
    as thin ones, the excited band shaded and 100 % (where the data stop informing the bound)
    dashed; relative values on a log axis.
    """
    m = d(model)
    u = d(m.get("uncertainty"))
    w, bound = _pair(u.get("frequency_rad_s"), u.get("relative_bound"))
    ok = (w > 0) & (bound > 0)
    if ok.sum() < 2:
        return None
    name = _name(m, index)
    items: list[dict] = []
    band = as_float_array(u.get("band_rad_s"))
    if band.size == 2 and np.all(np.isfinite(band)) and band[1] > band[0] > 0:
        items.append({"type": "vspan", "lo": float(band[0]), "hi": float(band[1]), "color": PALETTE[2],
                      "alpha": 0.10, "label": "excited band"})
    comps = d(u.get("components"))
    for k, (key, lab) in enumerate((("reduction", "reduction |G_full − G_c|/|G_c|"),
                                    ("covariance", "model covariance"),
                                    ("nonparametric", "Welch estimate + confidence radius"))):
        cw, cy = _pair(u.get("frequency_rad_s"), comps.get(key))
        sel = (cw > 0) & (cy > 0)
        if sel.sum() >= 2:
            items.append(_line(cw[sel], cy[sel], color=PALETTE[k + 3], width=0.9, label=lab,
                               gid=f"uncertainty-{key}"))
    items.append(_line(w[ok], bound[ok], color=PALETTE[0], width=1.8, label="bound |W| (envelope)",
                       gid="uncertainty-bound"))
    items.append({"type": "hline", "value": 1.0, "color": LIMIT, "style": "--", "width": 0.8,
                  "label": "100 %"})
    lim = _lim(np.log10(_finite(bound[ok], np.array([1.0]))), pad=0.08)
    ylim = [10 ** (lim[0] - 0.3), 10 ** (lim[1] + 0.1)] if lim else None
    panels = [{"title": "relative error bound of the control model", "ylabel": "|W| (1 = 100 %)",
               "xlabel": "frequency [rad/s]", "xlog": True, "ylog": True, "items": items,
               "xlim": [float(w[ok][0]), float(w[ok][-1])], "ylim": ylim}]
    rule = text(u.get("rule"), 400)
    cap = (f"Uncertainty bound of model {name}: the frequency-wise relative error of its control model "
           "that the data support, used as the weight of the robust-stability test (|W T| < 1). "
           + (f"Rule: {rule}." if rule else ""))
    return _fig(f"uncertainty-{index}", f"{name}: uncertainty bound", cap, panels, height=3.2,
                legend="below")


def spread_figure(models: Sequence[Mapping], *, units: D.Units | None = None) -> Figure | None:
    """The polytope's spread of frequency responses (min/max over the vertex models) against
    the spread of the data (min/max over the recordings' estimates, coherence >= 0.6)."""
    un = units or D.Units()
    bodes = [_bode(d(d(m).get("bode"))) for m in models]
    ests = [_spectral(d(m)) for m in models]
    bodes = [b for b in bodes if b is not None]
    ests = [e for e in ests if e is not None]
    if len(bodes) < 2 or not ests:
        return None
    wmin = min(float(np.nanmin(e["w"])) for e in ests)
    wmax = max(float(np.nanmax(e["w"])) for e in ests)
    if not (wmin > 0 and wmax > wmin):
        return None
    w = np.logspace(math.log10(wmin), math.log10(wmax), 160)
    mods = np.array([_interp_log(w, b["w"], b["mag"]) for b in bodes])
    modp = np.array([_interp_log(w, b["w"], b["phase"]) for b in bodes])
    dm, dp = [], []
    for e in ests:
        sel = np.nan_to_num(e["coh"], nan=1.0) >= COHERENCE_OK
        mag = np.where(sel, e["mag"], np.nan)
        dm.append(_interp_log(w, e["w"], mag))
        ref = bodes[0]
        shift = _phase_branch(ref["w"], ref["phase"], e["w"], e["phase"], e["coh"])
        dp.append(_interp_log(w, e["w"], np.where(sel, e["phase"] + shift, np.nan)))
    dm, dp = np.array(dm), np.array(dp)

    def band(arr, color, label, gid):
        with np.errstate(all="ignore"):
            cnt = np.sum(np.isfinite(arr), axis=0)
            lo = np.where(cnt > 0, np.nanmin(np.where(np.isfinite(arr), arr, np.inf), axis=0),
                          np.nan)
            hi = np.where(cnt > 0, np.nanmax(np.where(np.isfinite(arr), arr, -np.inf), axis=0),
                          np.nan)
        return {"type": "band", "x": w, "lo": lo, "hi": hi, "color": color, "alpha": 0.3,
                "label": label, "gid": gid}

    mag_items = [band(mods, PALETTE[0], f"models (min–max over {len(bodes)} vertices)",
                      "spread-models"),
                 band(dm, "#444444", f"data (min–max over {len(ests)} estimates, "
                                     f"coherence ≥ {COHERENCE_OK:g})", "spread-data")]
    ph_items = [band(modp, PALETTE[0], None, "spread-models-phase"),
                band(dp, "#444444", None, "spread-data-phase")]
    gain = f" [dB, {un.gain()}]" if un.gain() else " [dB]"
    panels = [{"title": "magnitude", "ylabel": "|G|" + gain, "xlog": True,
               "items": mag_items, "hide_xticklabels": True,
               "ylim": list(_lim(_finite(mods, dm)) or (-1, 1))},
              {"title": "phase", "ylabel": "phase [deg]", "xlabel": "frequency [rad/s]",
               "xlog": True, "sharex": 0, "items": ph_items,
               "ylim": list(_lim(_finite(modp, dp)) or (-1, 1))}]
    cap = ("Spread of the polytope's vertex models against the spread of what the recordings "
           "show, over the frequencies the recordings cover. Where the data band is wider "
           "than the model band, the polytope may not contain every plant the data allow.")
    return _fig("spread", "Polytope spread vs data spread", cap, panels, height=4.4,
                legend="below")


# ----------------------------------------------------------------------------------------
# pole regions (s and z planes)
# ----------------------------------------------------------------------------------------
#: the imaginary axis and the decay line join a pole plot's view when they lie within this
#: many pole spans of the poles (else the poles would shrink to a corner)
REF_SPAN = 1.5


def _region_items_s(region: Mapping | None, xl: list[float], yl: list[float], color: str,
                    label: str, gid: str) -> list[dict]:
    p = D.region_params(region)
    if not p:
        return []
    span = max(xl[1] - xl[0], yl[1] - yl[0])
    big = 4 * span
    poly = region_polygon(region, (xl[0] - big, xl[1] + big, yl[0] - big, yl[1] + big))
    items: list[dict] = []
    if poly.shape[0] >= 3:
        items.append({"type": "polygon", "xy": poly, "facecolor": color, "alpha": 0.12,
                      "label": label, "gid": gid})
    if "alpha" in p:
        items.append({"type": "vline", "value": -p["alpha"], "color": color, "style": "--",
                      "gid": f"{gid}-alpha"})
    if "disk_radius" in p:
        c = p["disk_center"]
        items.append({"type": "circle", "x": c.real, "y": c.imag, "r": p["disk_radius"],
                      "color": color, "style": "--", "gid": f"{gid}-disk"})
    if "min_damping" in p:
        th = math.acos(p["min_damping"])
        length = 3 * (span + big)
        for sgn in (1.0, -1.0):
            items.append({"type": "segment", "x0": 0.0, "y0": 0.0,
                          "x1": -length * math.cos(th), "y1": sgn * length * math.sin(th),
                          "color": color, "style": "--", "gid": f"{gid}-sector"})
    return items


def _region_items_z(region: Mapping | None, dt: float | None, color: str, label: str,
                    gid: str) -> list[dict]:
    given = D.boundary_points(region)
    curves = given
    if not given and dt:
        z = D.region_boundary_z(region, dt)
        curves = [z] if z is not None and z.shape[0] >= 3 else []
    items: list[dict] = []
    for k, c in enumerate(curves):
        if c.shape[0] >= 3 and not given:
            items.append({"type": "polygon", "xy": c, "facecolor": color, "alpha": 0.12,
                          "label": label if k == 0 else None, "gid": gid})
        items.append(_line(c[:, 0], c[:, 1], color=color, style="--", width=1.0,
                           label=label if (given and k == 0) else None, gid=f"{gid}-edge"))
    return items


def _unit_circle() -> dict:
    th = np.linspace(0, 2 * np.pi, 361)
    return {"type": "line", "x": np.cos(th), "y": np.sin(th), "color": "#555555",
            "width": 0.9, "label": "unit circle", "gid": "unit-circle"}


def _pole_sets_items(sets: list[tuple[str, np.ndarray, str, str]], extra: np.ndarray | None,
                     extra_label: str) -> list[dict]:
    items: list[dict] = []
    if extra is not None and extra.size:
        items.append({"type": "points", "x": extra.real, "y": extra.imag, "marker": ".",
                      "size": 3.0, "color": GREY, "alpha": 0.5, "label": extra_label,
                      "gid": "poles-interior"})
    for k, (label, ps, color, marker) in enumerate(sets):
        if ps.size:
            items.append({"type": "points", "x": ps.real, "y": ps.imag, "marker": marker,
                          "size": 7, "color": color, "label": label, "gid": f"poles-{k}",
                          "edgewidth": 1.4})
    return items


def _plane_panel(region: Mapping | None, sets, extra: np.ndarray | None, *, title: str,
                 plane: str, dt: float | None, extra_label: str,
                 more_regions: Sequence[tuple[Mapping | None, str, str]] = (),
                 region_label: str = "requested region") -> dict:
    pts = [ps for _, ps, _, _ in sets if ps.size]
    if extra is not None and extra.size:
        pts.append(extra)
    allp = np.concatenate(pts) if pts else np.zeros(0, complex)
    regions = [(region, REGION, region_label)] + list(more_regions)
    if plane == "z":
        include = [1 + 0j]
        for reg, _, _ in regions:
            for c in D.boundary_points(reg):
                include.extend(c[:, 0] + 1j * c[:, 1])
        xl, yl = _frame(allp, include=include, pad=0.08)
        xl = [max(xl[0], -1.12), min(max(xl[1], 1.05), 1.12)]
        yl = [max(yl[0], -1.12), min(yl[1], 1.12)]
        items = [_unit_circle(),
                 {"type": "hline", "value": 0.0, "color": "#bbbbbb", "width": 0.6},
                 {"type": "vline", "value": 0.0, "color": "#bbbbbb", "width": 0.6}]
        for reg, color, label in regions:
            items += _region_items_z(reg, dt, color, label, "region-" + color[1:])
        xlab, ylab = "Re z", "Im z"
    else:
        p = D.region_params(region)
        include: list[complex] = []
        span_pts = (float(np.ptp(allp.real)) if allp.size else 1.0) or 1.0
        ref_x = [0.0] + ([-p["alpha"]] if "alpha" in p else [])
        for x in ref_x:
            # reference lines join the view when they do not cost more than the poles' span
            if allp.size == 0 or min(abs(x - allp.real.max()), abs(x - allp.real.min())) \
                    <= REF_SPAN * span_pts:
                include.append(complex(x, 0.0))
        xl, yl = _frame(allp, include=include)
        items = [{"type": "vline", "value": 0.0, "color": "#888888", "width": 0.8},
                 {"type": "hline", "value": 0.0, "color": "#bbbbbb", "width": 0.6}]
        for reg, color, label in regions:
            items += _region_items_s(reg, xl, yl, color, label, "region-" + color[1:])
        xlab, ylab = "Re s [rad/s]", "Im s [rad/s]"
    items += _pole_sets_items(sets, extra, extra_label)
    return {"title": title, "xlabel": xlab, "ylabel": ylab, "items": items, "xlim": xl,
            "ylim": yl, "equal": True, "legend": "right"}


def _plane_of(doc: Mapping, gains: Mapping | None) -> str:
    dom = text(doc.get("domain") or d(d(gains).get("lmi")).get("domain")).lower()
    plane = text(d(doc.get("region")).get("plane")).lower()
    return "z" if dom == "discrete" or plane == "z" else "s"


def _vertex_sets(entries: Sequence[Any]) -> list[tuple[str, np.ndarray, str, str]]:
    sets = []
    for i, v in enumerate(entries):
        v = d(v)
        ps = as_complex_array(v.get("poles"))
        label = text(v.get("label") or f"vertex {i + 1}", 40)
        if v.get("in_region") is False:
            label += " (outside)"
        sets.append((label, ps, PALETTE[i % len(PALETTE)], "x"))
    return sets


def region_figure(synthesis: Mapping | None, *, gains: Mapping | None = None,
                  dt: float | None = None) -> Figure | None:
    """Pole region with the closed-loop poles of every vertex and of the interior samples.

    Reads ``synthesis.region``, ``synthesis.vertices[i].{label, poles, in_region}``,
    ``synthesis.certification.random_points.poles`` and ``synthesis.domain`` (or
    ``gains.lmi.domain``): ``"discrete"`` draws the z-plane, with the region's image
    ``z = exp(s dt)`` (or its ``region.boundary`` points when given).
    """
    s = d(synthesis)
    sets = _vertex_sets(l(s.get("vertices")))
    rnd = d(d(s.get("certification")).get("random_points"))
    extra = as_complex_array(rnd.get("poles"))
    if not any(ps.size for _, ps, _, _ in sets) and extra.size == 0:
        return None
    plane = _plane_of(s, gains)
    count = num(rnd.get("count"))
    n_extra = int(count) if count is not None else extra.size
    panel = _plane_panel(s.get("region"), sets, extra, plane=plane, dt=dt,
                         title="closed-loop poles (state feedback)",
                         extra_label=f"{n_extra} interior points")
    cap = (f"Region: {region_text(s.get('region'))}"
           + (f", mapped to the z-plane by z = exp(s·dt), dt = {dt:g} s" if plane == "z" and dt
              else "")
           + f". Crosses: closed-loop poles of each vertex with the synthesized K; grey dots: "
             f"{n_extra} random interior points of the polytope (as certified). The view is "
             "framed on the poles.")
    return _fig("lmi-region", "LMI pole region and closed-loop poles", cap, [panel],
                height=3.6)


def observer_figure(observer: Mapping | None, *, gains: Mapping | None = None,
                    dt: float | None = None) -> Figure | None:
    """Observer poles of every vertex inside the observer region.

    Reads ``observer.vertices[i].{label, poles, in_region}`` or ``observer.poles`` (one list
    per vertex, or one flat list), ``observer.certification.random_points.poles`` and
    ``observer.region``.
    """
    o = d(observer)
    sets = _vertex_sets(l(o.get("vertices")))
    raw = o.get("poles")
    if not sets and l(raw):
        nested = all(isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple))
                     for v in raw)
        groups = raw if nested else [raw]
        for i, g in enumerate(groups[:50]):
            sets.append((f"vertex {i + 1}" if nested else "observer poles",
                         as_complex_array(g), PALETTE[i % len(PALETTE)], "x"))
    rnd = d(d(o.get("certification")).get("random_points"))
    extra = as_complex_array(rnd.get("poles"))
    if not any(ps.size for _, ps, _, _ in sets) and extra.size == 0:
        return None
    plane = _plane_of(o, gains)
    count = num(rnd.get("count"))
    n_extra = int(count) if count is not None else extra.size
    panel = _plane_panel(o.get("region"), sets, extra, plane=plane, dt=dt,
                         title="observer poles", extra_label=f"{n_extra} interior points",
                         region_label="observer region")
    cap = f"Observer poles per vertex; observer region: {region_text(o.get('region'))}."
    if extra.size:
        cap += f" Grey dots: {n_extra} random interior points."
    return _fig("lmi-observer", "Observer poles", cap, [panel], height=3.6)


# ----------------------------------------------------------------------------------------
# validation: time responses
# ----------------------------------------------------------------------------------------
def _scenario_amplitude(meta: Mapping) -> float | None:
    for k in ("amplitude", "amplitude_deg", "step_amplitude"):
        v = num(meta.get(k))
        if v is not None:
            return v
    return None


def _requirement_items(reqs: Sequence[D.Requirement], meta: Mapping, t_end: float,
                       t0: float) -> tuple[list[dict], list[float], list[str]]:
    """Bands and lines of the requirements of one scenario on the output panel."""
    items: list[dict] = []
    levels: list[float] = []
    notes: list[str] = []
    onset = num(meta.get("onset_s")) or 0.0
    amp = _scenario_amplitude(meta)
    kind = text(meta.get("kind"))
    by = {r.requirement: r for r in reqs}
    rej = by.get("rejection_time_s") or by.get("settling_time_s")
    t_settle = None
    if rej is not None and rej.limit is not None and math.isfinite(rej.limit):
        t_settle = onset + rej.limit
        if t_settle < t_end:
            items.append({"type": "vline", "value": t_settle, "color": LIMIT, "style": "--",
                          "width": 1.0, "label": "rejection-time limit", "gid": "req-rejection"})
        band = rej.band
        if band is None and amp is not None:
            band = 0.02 * abs(amp)  # the validation suite's settling band (2 % of the step)
        if band is not None and band > 0 and t_settle < t_end:
            items.append({"type": "band", "x": [t_settle, t_end], "lo": [-band, -band],
                          "hi": [band, band], "color": REGION, "alpha": 0.22,
                          "label": "settling band after the limit", "gid": "req-band"})
            levels += [band, -band]
    for name in ("peak_error", "max_error", "error_amplitude"):
        r = by.get(name)
        if r is not None and r.limit is not None and math.isfinite(r.limit):
            lab = "error-amplitude limit" if name == "error_amplitude" else "peak-error limit"
            for sgn in (1, -1):
                items.append({"type": "hline", "value": sgn * abs(r.limit), "color": LIMIT,
                              "style": ":", "width": 1.1, "label": lab, "gid": f"req-{name}"})
            levels += [abs(r.limit), -abs(r.limit)]
    r = by.get("final_error")
    if r is not None and r.limit is not None and math.isfinite(r.limit):
        start = t_settle if t_settle is not None and t_settle < t_end else t0 + 0.8 * (t_end - t0)
        items.append({"type": "band", "x": [start, t_end], "lo": [-abs(r.limit)] * 2,
                      "hi": [abs(r.limit)] * 2, "color": "#e69f00", "alpha": 0.25,
                      "label": "final-error limit", "gid": "req-final"})
        levels += [abs(r.limit), -abs(r.limit)]
    r = by.get("overshoot_percent")
    if r is not None and r.limit is not None and math.isfinite(r.limit) and amp and \
            kind == "step":
        # overshoot: the error beyond zero, opposite to the step, in % of the step
        lvl = -math.copysign(abs(r.limit) / 100.0 * abs(amp), amp)
        items.append({"type": "hline", "value": lvl, "color": "#e69f00", "style": "--",
                      "width": 1.0, "label": "overshoot limit", "gid": "req-overshoot"})
        levels.append(lvl)
    for r in reqs:
        if r.requirement in ("saturated_fraction", "control_tv", "noise_to_control_gain") and \
                r.limit is not None:
            notes.append(f"{r.label} ≤ {r.limit:.3g}")
    return items, levels, notes


def _scenario_requirements(reqs: Sequence[D.Requirement], sname: str) -> list[D.Requirement]:
    return [r for r in reqs if r.scenario in ("", sname)]


def _traces_by(val: Mapping) -> dict[tuple[str, str], list[Mapping]]:
    out: dict[tuple[str, str], list[Mapping]] = {}
    for t in l(val.get("traces"))[:5000]:
        if isinstance(t, Mapping):
            out.setdefault((text(t.get("controller")), text(t.get("scenario"))), []).append(t)
    return out


def _common_grid(tr: Sequence[Mapping]) -> np.ndarray | None:
    best = None
    for t in tr:
        tt = as_float_array(d(t).get("t"))
        tt = np.unique(tt[np.isfinite(tt)])
        if tt.size >= 2 and (best is None or tt.size > best.size):
            best = tt
    return best


def _stack(traces: Sequence[Mapping], key: str, grid: np.ndarray) -> np.ndarray:
    rows = []
    for t in traces:
        tt, v = _pair(t.get("t"), t.get(key))
        ok = np.isfinite(tt) & np.isfinite(v)
        if ok.sum() >= 2:
            o = np.argsort(tt[ok])
            rows.append(np.interp(grid, tt[ok][o], v[ok][o], left=np.nan, right=np.nan))
    return np.array(rows) if rows else np.zeros((0, grid.size))


def _minmax(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(all="ignore"):
        fin = np.isfinite(stack)
        cnt = fin.sum(axis=0)
        lo = np.where(cnt > 0, np.min(np.where(fin, stack, np.inf), axis=0), np.nan)
        hi = np.where(cnt > 0, np.max(np.where(fin, stack, -np.inf), axis=0), np.nan)
    return lo, hi


def _envelope_entries(val: Mapping, ctrl: str, sname: str) -> list[Mapping]:
    """``validation.envelopes[i].{controller, scenario, t, y_lo, y_hi, u_lo, u_hi, count}``."""
    return [d(e) for e in l(val.get("envelopes"))[:500]
            if text(d(e).get("controller")) == ctrl and text(d(e).get("scenario")) == sname]


def response_figures(validation: Mapping | None, *, actuator: Mapping | None = None,
                     units: D.Units | None = None,
                     verdicts: Mapping[str, D.Verdict] | None = None) -> list[Figure]:
    """Time responses: one figure per scenario and controller (output left, command right).

    Reads ``validation.traces[i].{controller, scenario, plant, t, y, u, d}``,
    ``validation.plants[j].{label, kind}`` (every vertex drawn, interior plants as their
    min/max envelope; ``validation.envelopes[i]`` when the pipeline stores envelopes instead
    of interior traces), ``validation.metrics`` (the worst control effort), the requirements
    (drawn as bands and limits), ``verdict`` (a failing design gets its own y scale; the
    passing designs of a scenario share theirs) and ``actuator.{u_min, u_max}``.
    """
    v = d(validation)
    un = units or D.Units()
    groups = _traces_by(v)
    if not groups:
        return []
    kinds = D.plant_kinds(v)
    scen_meta = {text(d(s).get("name")): d(s) for s in l(v.get("scenarios"))}
    scenarios: list[str] = []
    for _, s in groups:
        if s not in scenarios:
            scenarios.append(s)
    ctrl_order = D.controller_names(v)
    verdicts = verdicts if verdicts is not None else D.verdicts(v)
    reqs = D.requirements(v)
    vertex_labels = [lab for lab, k in kinds.items() if k == "vertex"]
    for (_, _), trs in groups.items():
        for t in trs:
            lab = text(t.get("plant"))
            if D.kind_of(lab, kinds) != "interior" and lab not in vertex_labels:
                vertex_labels.append(lab)
    vcol = vertex_colors(vertex_labels)
    worst_tv: dict[tuple[str, str], tuple[str, float]] = {}
    for m in l(v.get("metrics"))[:100000]:
        m = d(m)
        key = (text(m.get("controller")), text(m.get("scenario")))
        tv = num(m.get("control_tv"), allow_inf=True)
        if tv is None:
            continue
        cur = worst_tv.get(key)
        if cur is None or tv > cur[1]:
            worst_tv[key] = (text(m.get("plant")), tv)
    act = d(actuator)
    limits = [x for x in (num(act.get("u_min")), num(act.get("u_max"))) if x is not None]
    figs: list[Figure] = []
    for si, sname in enumerate(scenarios):
        meta = scen_meta.get(sname, {})
        sreqs = _scenario_requirements(reqs, sname)
        ctrls = [c for c in ctrl_order if (c, sname) in groups] + \
            [c for (c, s) in groups if s == sname and c not in ctrl_order]
        prepared = []
        for c in ctrls:
            trs = groups[(c, sname)]
            grid = _common_grid(trs)
            if grid is None:
                continue
            vert = [t for t in trs if D.kind_of(text(t.get("plant")), kinds) != "interior"]
            inter = [t for t in trs if D.kind_of(text(t.get("plant")), kinds) == "interior"]
            y_int = _stack(inter, "y", grid)
            u_all = _stack(trs, "u", grid)
            env = _envelope_entries(v, c, sname)
            prepared.append((c, trs, grid, vert, inter, y_int, u_all, env))
        # y scale: shared by the passing designs of the scenario, own scale for a failure
        def y_values(p):
            _, _, grid, vert, _, y_int, _, env = p
            vals = [as_float_array(t.get("y")) for t in vert] + [y_int.ravel()]
            for e in env:
                vals += [as_float_array(e.get("y_lo")), as_float_array(e.get("y_hi"))]
            return _finite(*vals)

        scale_of, shared_with = _scale_groups(prepared, verdicts, y_values)
        for c, trs, grid, vert, inter, y_int, u_all, env in prepared:
            vd = verdicts.get(c)
            failed = vd is not None and vd.passed is False
            fails_here = [f for f in (vd.failed if vd else ()) if text(f.get("scenario")) in
                          ("", sname)]
            t_end = float(np.nanmax(grid))
            t0 = float(np.nanmin(grid))
            req_items, levels, notes = _requirement_items(sreqs, meta, t_end, t0)
            yv = scale_of[c]
            data_lim = _lim(yv, pad=0.08)
            y_items: list[dict] = []
            if inter:
                lo, hi = _minmax(y_int)
                y_items.append({"type": "band", "x": grid, "lo": lo, "hi": hi, "color": GREY,
                                "alpha": 0.3, "label": f"interior plants ({len(inter)}), "
                                                       "min–max", "gid": "y-envelope"})
            for e in env:
                et = as_float_array(e.get("t"))
                y_items.append({"type": "band", "x": et, "lo": as_float_array(e.get("y_lo")),
                                "hi": as_float_array(e.get("y_hi")), "color": GREY,
                                "alpha": 0.3, "label": f"interior plants "
                                f"({text(e.get('count')) or '?'}), min–max",
                                "gid": "y-envelope"})
            dist = None
            for k, t in enumerate(vert):
                lab = text(t.get("plant"))
                tt, yy = _pair(t.get("t"), t.get("y"))
                y_items.append(_line(tt, yy, color=vcol.get(lab, PALETTE[k % len(PALETTE)]),
                                     width=1.3, label=text(lab, 40), gid=f"y-vertex-{k}"))
                if dist is None and l(t.get("d")):
                    dist = _pair(t.get("t"), t.get("d"))
            off_scale = ""
            if dist is not None and data_lim is not None:
                dmax = float(np.nanmax(np.abs(dist[1]))) if np.isfinite(dist[1]).any() else 0.0
                span = data_lim[1] - data_lim[0]
                if dmax <= 1.5 * span:
                    y_items.insert(0, _line(dist[0], dist[1], color=GREY, style="--",
                                            width=1.0, label="output disturbance d",
                                            gid="disturbance"))
                    yv = np.concatenate([yv, _finite(dist[1])])
                else:
                    off_scale = f"disturbance d (peak {dmax:.3g}) off scale"
            lv = np.array([x for x in levels if data_lim is None or abs(x) <= 3 * max(
                abs(data_lim[0]), abs(data_lim[1]))])
            ylim = _lim(np.concatenate([yv, lv]) if lv.size else yv, pad=0.08)
            y_items += req_items
            # control: envelope over every plant + the worst trace
            u_items: list[dict] = []
            lo, hi = _minmax(u_all)
            ccol = controller_color(c, ctrl_order)
            u_items.append({"type": "band", "x": grid, "lo": lo, "hi": hi, "color": ccol,
                            "alpha": 0.25, "label": f"u, min–max over {len(trs)} traced "
                                                    "plants", "gid": "u-envelope"})
            for e in env:
                u_items.append({"type": "band", "x": as_float_array(e.get("t")),
                                "lo": as_float_array(e.get("u_lo")),
                                "hi": as_float_array(e.get("u_hi")), "color": ccol,
                                "alpha": 0.25, "gid": "u-envelope-stored"})
            wp = worst_tv.get((c, sname))
            worst = None
            if wp is not None:
                worst = next((t for t in trs if text(t.get("plant")) == wp[0]), None)
            if worst is None and trs:
                worst = max(trs, key=lambda t: float(np.nansum(np.abs(np.diff(
                    as_float_array(t.get("u"))))) if as_float_array(t.get("u")).size > 1
                    else 0.0))
            if worst is not None:
                tt, uu = _pair(worst.get("t"), worst.get("u"))
                u_items.append(_line(tt, uu, color=ccol, width=1.0,
                                     label=f"worst control effort: {text(worst.get('plant'), 30)}",
                                     gid="u-worst"))
            uvals = _finite(lo, hi)
            ulim = _lim(uvals, pad=0.08)
            off = []
            for lim in limits:
                if ulim is None or (ulim[0] - 0.75 * (ulim[1] - ulim[0]) <= lim
                                    <= ulim[1] + 0.75 * (ulim[1] - ulim[0])):
                    u_items.append({"type": "hline", "value": lim, "color": LIMIT, "style": ":",
                                    "width": 1.1, "label": "actuator limit", "gid": "u-limit"})
                    uvals = np.append(uvals, lim)
                else:
                    off.append(lim)
            if off:
                notes.insert(0, "limit " + ", ".join(f"{x:g}" for x in off) + " off scale")
            ulim = _lim(uvals, pad=0.08)
            status = vd.label if vd is not None else "no verdict"
            sub = ""
            if failed and fails_here:
                sub = "Fails here: " + "; ".join(
                    f"{_req_label(f.get('requirement'))} {_fmt(f.get('value'))} (limit "
                    f"{_fmt(f.get('limit'))}) on {text(f.get('plant'), 30)}"
                    for f in fails_here[:3]) + (f" and {len(fails_here) - 3} more"
                                                if len(fails_here) > 3 else "") + ". "
            elif failed:
                sub = "Fails in another scenario or on a margin. "
            ytitle = f"{text(c, 30)}: output y — {status}"
            panels = [{"cell": [0, 0, 1, 1], "title": ytitle,
                       "title_color": LIMIT if failed else None,
                       "xlabel": f"time [{un.time}]", "ylabel": un.y(), "items": y_items,
                       "ylim": list(ylim) if ylim else None},
                      {"cell": [0, 1, 1, 1], "title": "command u",
                       "xlabel": f"time [{un.time}]", "ylabel": un.u(), "items": u_items,
                       "ylim": list(ulim) if ulim else None, "sharex": 0}]
            desc = [text(meta.get("kind"))]
            amp = _scenario_amplitude(meta)
            if amp is not None:
                desc.append(f"amplitude {amp:g}{(' ' + un.output) if un.output else ''}")
            if num(meta.get("frequency_hz")) is not None:
                desc.append(f"{num(meta.get('frequency_hz')):g} Hz")
            if num(meta.get("noise_std")) is not None:
                desc.append(f"noise std {num(meta.get('noise_std')):g}")
            ci = ctrls.index(c)
            key = f"response-{si}-{ci}"
            others = [x for x in shared_with[c] if x != c]
            scale = ("own y scale (failing design)" if failed else
                     f"y scale shared with {', '.join(others)}" if others else "own y scale")
            cap = (sub + f"Scenario {sname} ({', '.join(x for x in desc if x)}), controller {c}: "
                   f"every vertex plant drawn, "
                   + (f"{len(inter)} interior plants as their min–max envelope, " if inter
                      else "")
                   + "requirements as limits and bands; command as its envelope over the "
                     f"traced plants plus the worst trace; {scale}"
                   + (f"; {off_scale}" if off_scale else "")
                   + (f"; command {', '.join(notes)}" if notes else "") + ".")
            figs.append(_fig(key, f"Scenario {sname}: {c}", cap, panels, grid=(1, 2),
                             height=3.3, legend="below", legend_ncol=4))
    return figs


def _req_label(name: Any) -> str:
    n = text(name, 30)
    return D.REQUIREMENT_LABELS.get(n, (n,))[0]


#: passing designs share a y scale when their output ranges differ by at most this factor
SCALE_RATIO = 4.0


def _scale_groups(prepared, verdicts, y_values):
    """Y values that set each controller's scale, and who shares it.

    A failing design always has its own scale (it must not squash the others); passing
    designs share one when their largest |y| are within :data:`SCALE_RATIO` of each other
    (so they can be compared by eye), greedily from the smallest.
    """
    vals = {p[0]: y_values(p) for p in prepared}
    ext = {c: (float(np.max(np.abs(v))) if v.size else 0.0) for c, v in vals.items()}
    scale_of: dict[str, np.ndarray] = {}
    shared_with: dict[str, list[str]] = {}
    passing = [c for c in vals if verdicts.get(c) is None or verdicts[c].passed is not False]
    for c in vals:
        if c not in passing:
            scale_of[c], shared_with[c] = vals[c], [c]
    group: list[str] = []
    for c in sorted(passing, key=lambda c: ext[c]):
        if group and ext[c] > SCALE_RATIO * max(ext[group[0]], 1e-300):
            _close(group, vals, scale_of, shared_with)
            group = []
        group.append(c)
    if group:
        _close(group, vals, scale_of, shared_with)
    return scale_of, shared_with


def _close(group, vals, scale_of, shared_with):
    allv = _finite(*[vals[g] for g in group])
    for g in group:
        scale_of[g] = allv
        shared_with[g] = list(group)


def _fmt(x: Any) -> str:
    v = num(x, allow_inf=True)
    if v is None:
        return text(x, 20) or "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.3g}"


# ----------------------------------------------------------------------------------------
# robustness
# ----------------------------------------------------------------------------------------
def _plant_style(label: str, kind: str, vcol: Mapping[str, str], k: int) -> dict:
    if kind == "interior":
        return {"color": "#000000", "style": "--", "width": 1.3}
    return {"color": vcol.get(label, PALETTE[k % len(PALETTE)]), "style": "-", "width": 1.3}


def _freq_entry(e: Mapping) -> dict | None:
    w = as_float_array(e.get("w"))
    ok = w > 0
    if ok.sum() < 2:
        return None
    out = {"w": w[ok]}
    for k in ("L_mag_db", "L_phase_deg", "S_mag_db", "T_mag_db", "KS_mag_db"):
        v = as_float_array(e.get(k))
        out[k] = v[: w.size][ok[: v.size]] if v.size >= w.size else np.full(ok.sum(), np.nan)
    return out


def _crossing(w: np.ndarray, y: np.ndarray, level: float) -> list[tuple[float, int]]:
    """Frequencies (log-interpolated) where ``y`` crosses ``level``; with the index before."""
    out = []
    s = y - level
    ok = np.isfinite(s)
    for i in range(len(s) - 1):
        if ok[i] and ok[i + 1] and (s[i] == 0 or (s[i] < 0) != (s[i + 1] < 0)):
            f = s[i] / (s[i] - s[i + 1]) if s[i] != s[i + 1] else 0.0
            out.append((float(np.exp(np.log(w[i]) + f * (np.log(w[i + 1]) - np.log(w[i])))), i))
    return out


def _interp_at(w: np.ndarray, y: np.ndarray, w0: float) -> float:
    return float(_interp_log(np.array([w0]), w, y)[0])


def _robust_by_plant(entries: Sequence[Mapping]) -> dict[str, Mapping]:
    return {text(e.get("plant")): e for e in entries}


def _select_plants(freq: Sequence[Mapping], kinds: Mapping[str, str],
                   robust: Mapping[str, Mapping]) -> list[tuple[str, str, Mapping]]:
    """Every vertex, and the worst interior plant (smallest disk margin) when several."""
    vert, inter = [], []
    for e in freq:
        lab = text(e.get("plant"))
        k = D.kind_of(lab, kinds, e)
        (inter if k == "interior" else vert).append((lab, k, e))
    if len(inter) > 1:
        def key(x):
            dm = num(d(robust.get(x[0])).get("disk_margin"), allow_inf=True)
            return dm if dm is not None else math.inf
        inter = [min(inter, key=key)]
    return vert + inter


def loop_figure(ctrl: str, index: int, freq: Sequence[Mapping], robust: Sequence[Mapping], *,
                kinds: Mapping[str, str], vcol: Mapping[str, str]) -> Figure | None:
    """Bode of the loop gain L (broken at the plant input) per plant, margins marked.

    Reads ``validation.frequency.<ctrl>[i].{plant, w, L_mag_db, L_phase_deg}`` and the
    margins of ``validation.robustness.<ctrl>[i].{gain_margin_db, phase_margin_deg,
    delay_margin_s, disk_margin}`` (the numbers shown are the artifact's; the markers sit
    where the stored curves cross 0 dB and −180°).
    """
    rob = _robust_by_plant(robust)
    plants = _select_plants(freq, kinds, rob)
    mag_items: list[dict] = [{"type": "hline", "value": 0.0, "color": "#555555", "width": 0.8}]
    ph_items: list[dict] = []
    phases = []
    mags = []
    drawn = 0
    worst_gm = _worst_plant(robust, "gain_margin_db", absolute=True)
    worst_pm = _worst_plant(robust, "phase_margin_deg")
    for k, (lab, kind, e) in enumerate(plants):
        f = _freq_entry(e)
        if f is None or not np.isfinite(f["L_mag_db"]).any():
            continue
        st = _plant_style(lab, kind, vcol, k)
        name = text(lab, 32) + (" (worst interior)" if kind == "interior" else "")
        w, mag, ph = f["w"], f["L_mag_db"], f["L_phase_deg"]
        mag_items.append(_line(w, mag, label=name, gid=f"L-mag-{k}", **st))
        ph_items.append(_line(w, ph, gid=f"L-phase-{k}", **st))
        mags.append(mag)
        phases.append(ph)
        drawn += 1
        r = d(rob.get(lab))
        # phase margin: at the gain crossover, from -180 (+k 360) up to the phase
        pm = num(r.get("phase_margin_deg"), allow_inf=True)
        for wc, _ in _crossing(w, mag, 0.0)[:1]:
            phc = _interp_at(w, ph, wc)
            if math.isfinite(phc):
                ref = -180.0 + 360.0 * round((phc + 180.0) / 360.0)
                ph_items.append({"type": "segment", "x0": wc, "y0": ref, "x1": wc, "y1": phc,
                                 "color": st["color"], "width": 2.2, "gid": f"pm-{k}"})
                if pm is not None and math.isfinite(pm) and lab == worst_pm:
                    ph_items.append({"type": "text", "x": wc, "y": 0.5 * (ref + phc),
                                     "s": f"PM {pm:.3g}° ({text(lab, 20)})",
                                     "color": st["color"], "offset": (5, 0), "va": "center",
                                     "fontsize": 8.0})
        gm = num(r.get("gain_margin_db"), allow_inf=True)
        crossings = []
        q = (ph + 180.0) / 360.0
        for i in range(len(q) - 1):
            if np.isfinite(q[i]) and np.isfinite(q[i + 1]) and math.floor(q[i]) != \
                    math.floor(q[i + 1]):
                level = -180.0 + 360.0 * max(math.floor(q[i]), math.floor(q[i + 1]))
                crossings += [c for c in _crossing(w[i:i + 2], ph[i:i + 2], level)]
        if crossings:
            wg = max(crossings, key=lambda c: _interp_at(w, mag, c[0]))[0]
            mg = _interp_at(w, mag, wg)
            if math.isfinite(mg):
                mag_items.append({"type": "segment", "x0": wg, "y0": mg, "x1": wg, "y1": 0.0,
                                  "color": st["color"], "width": 2.2, "gid": f"gm-{k}"})
                if gm is not None and math.isfinite(gm) and lab == worst_gm:
                    mag_items.append({"type": "text", "x": wg, "y": 0.5 * mg, "s":
                                      f"GM {gm:.3g} dB ({text(lab, 20)})",
                                      "color": st["color"], "offset": (5, 0), "va": "center",
                                      "fontsize": 8.0})
    if not drawn:
        return None
    ph_all = _finite(*phases)
    if ph_all.size:
        lo = 180.0 * math.floor(float(ph_all.min()) / 180.0)
        hi = 180.0 * math.ceil(float(ph_all.max()) / 180.0)
        for level in np.arange(lo, hi + 1, 360.0 if hi - lo > 1440 else 180.0):
            if (level + 180.0) % 360.0 == 0:
                ph_items.insert(0, {"type": "hline", "value": float(level), "color": "#555555",
                                    "width": 0.8})
    mag_all = _finite(*mags)
    ylim_mag = _lim(np.clip(mag_all, -120, 120) if mag_all.size else mag_all, pad=0.05)
    worst = _worst_margins(robust)
    sub = "; ".join(worst) if worst else "margins not reported"
    panels = [{"title": "loop gain L = K·G, broken at the plant input", "ylabel": "|L| [dB]",
               "xlog": True, "items": mag_items, "hide_xticklabels": True,
               "ylim": list(ylim_mag) if ylim_mag else None},
              {"title": "phase of L", "ylabel": "phase [deg]", "xlabel": "frequency [rad/s]",
               "xlog": True, "sharex": 0, "items": ph_items}]
    cap = (f"Controller {ctrl} as deployed (sampled, with its observer), loop broken at the "
           "plant input, for every vertex and the worst interior plant (dashed). Bars: gain "
           "margin at the −180° crossing, phase margin at the 0 dB crossing, per plant; the "
           f"smallest are labelled. Worst case ({sub}) from validation.json.")
    return _fig(f"loop-{index}", f"{ctrl}: loop gain and margins", cap, panels, height=4.8,
                legend="below", legend_ncol=5)


def _worst_plant(robust: Sequence[Mapping], key: str, *, absolute: bool = False,
                 largest: bool = False) -> str | None:
    """Plant label with the smallest (``largest``: the largest) value of ``key``; a gain
    margin counts by its distance from 0 dB (``absolute``)."""
    vals = [(num(r.get(key), allow_inf=True), text(r.get("plant"))) for r in robust]
    vals = [v for v in vals if v[0] is not None]
    if not vals:
        return None
    f = (lambda x: abs(x[0])) if absolute else (lambda x: x[0])
    return (max if largest else min)(vals, key=f)[1]


def _worst_margins(robust: Sequence[Mapping]) -> list[str]:
    out = []
    for key, lab, fmt in (("gain_margin_db", "GM", "{:.3g} dB"), ("phase_margin_deg", "PM",
                                                                  "{:.3g}°"),
                          ("disk_margin", "disk α", "{:.3g}"),
                          ("delay_margin_s", "delay", "{:.3g} s")):
        p = _worst_plant(robust, key, absolute=key == "gain_margin_db")
        if p is None:
            continue
        v = next(num(r.get(key), allow_inf=True) for r in robust if text(r.get("plant")) == p)
        out.append(f"{lab} " + ("∞" if math.isinf(v) else fmt.format(v)) + f" on {text(p, 20)}")
    return out


def sensitivity_figure(ctrl: str, index: int, freq: Sequence[Mapping],
                       robust: Sequence[Mapping], *, kinds: Mapping[str, str],
                       vcol: Mapping[str, str], units: D.Units | None = None) -> Figure | None:
    """|S|, |T| and |KS| per plant with their peaks (``validation.frequency`` curves,
    ``validation.robustness`` peak values, absolute |.|, not dB)."""
    un = units or D.Units()
    rob = _robust_by_plant(robust)
    plants = _select_plants(freq, kinds, rob)
    panels = []
    for key, peak_key, title in (("S_mag_db", "peak_S", "|S| (sensitivity)"),
                                 ("T_mag_db", "peak_T", "|T| (complementary)"),
                                 ("KS_mag_db", "peak_KS", "|KS| (noise → command)")):
        items: list[dict] = []
        vals = []
        top_plant = _worst_plant(robust, peak_key, largest=True)
        for k, (lab, kind, e) in enumerate(plants):
            f = _freq_entry(e)
            if f is None or not np.isfinite(f[key]).any():
                continue
            st = _plant_style(lab, kind, vcol, k)
            name = text(lab, 32) + (" (worst interior)" if kind == "interior" else "")
            w, y = f["w"], f[key]
            items.append(_line(w, y, label=name, gid=f"{key}-{k}", **st))
            vals.append(y)
            j = int(np.nanargmax(y))
            items.append({"type": "points", "x": [w[j]], "y": [y[j]], "marker": "o", "size": 5,
                          "color": st["color"], "gid": f"peak-{key}-{k}"})
            pk = num(d(rob.get(lab)).get(peak_key), allow_inf=True)
            if pk is not None and math.isfinite(pk) and pk > 0 and lab == top_plant:
                items.append({"type": "text", "x": w[j], "y": y[j], "offset": (4, 4),
                              "s": f"max {pk:.3g} ({_db(pk)}, {text(lab, 16)})",
                              "color": st["color"], "fontsize": 7.5, "ha": "center"})
        if not vals:
            continue
        if key == "S_mag_db":
            items.insert(0, {"type": "hline", "value": 6.0, "color": LIMIT, "style": ":",
                             "width": 0.9, "label": "|S| = 2 (6 dB) guide"})
        items.insert(0, {"type": "hline", "value": 0.0, "color": "#555555", "width": 0.7})
        allv = np.clip(_finite(*vals), -120, 120)
        # the peaks are what matter: show at most 50 dB below the highest curve
        allv = np.maximum(allv, float(allv.max()) - 50.0) if allv.size else allv
        ylim = _lim(np.append(allv, [0.0, 6.0] if key == "S_mag_db" else [0.0]), pad=0.12)
        ylabel = "dB" + (f" [{un.input}/{un.output}]" if key == "KS_mag_db" and un.gain()
                         else "")
        panels.append({"cell": [0, len(panels), 1, 1], "title": title, "ylabel": ylabel,
                       "xlabel": "frequency [rad/s]", "xlog": True, "items": items,
                       "ylim": list(ylim) if ylim else None})
    if not panels:
        return None
    cap = (f"Controller {ctrl}: sensitivity S = 1/(1+L), complementary sensitivity "
           "T = L/(1+L) and KS (sensor noise to command) per plant; dots mark each curve's "
           "peak; the largest is labelled with its value in validation.json (absolute and dB). "
           "Each panel shows the top 50 dB.")
    return _fig(f"sens-{index}", f"{ctrl}: sensitivities", cap, panels,
                grid=(1, len(panels)), height=3.2, legend="below", legend_ncol=5)


def _db(x: float) -> str:
    v = 20 * math.log10(x)
    return f"{0.0 if abs(v) < 0.05 else v:.1f} dB"


def _exclusion_disk(alpha: float) -> tuple[float, float] | None:
    """Centre and radius (on the real axis) of the points −1/f, f in the symmetric disk
    D(α, σ = 0) = {(1 + δ/2)/(1 − δ/2) : |δ| ≤ α}: the Nyquist curve of a loop with disk
    margin α touches this disk (Seiler, Packard, Gahinet 2020)."""
    if not (0 < alpha < 2):
        return None
    a = -(1 - alpha / 2) / (1 + alpha / 2)
    b = -(1 + alpha / 2) / (1 - alpha / 2)
    return 0.5 * (a + b), 0.5 * abs(a - b)


def nyquist_figure(ctrl: str, index: int, freq: Sequence[Mapping], robust: Sequence[Mapping],
                   zpoles: Sequence[Mapping], *, kinds: Mapping[str, str],
                   vcol: Mapping[str, str], regions: Sequence[tuple[Mapping | None, str, str]],
                   dt: float | None) -> Figure | None:
    """Nyquist plot of L near the critical point, and the closed-loop poles in the z-plane.

    Reads ``validation.frequency.<ctrl>`` (L), ``validation.robustness.<ctrl>`` (the smallest
    disk margin draws its exclusion disk) and ``validation.z_poles.<ctrl>[i].{plant, poles}``,
    with the requested regions mapped by ``z = exp(s dt)`` (or their stored boundary points).
    """
    rob = _robust_by_plant(robust)
    panels = []
    plants = _select_plants(freq, kinds, rob)
    items: list[dict] = []
    for k, (lab, kind, e) in enumerate(plants):
        f = _freq_entry(e)
        if f is None:
            continue
        st = _plant_style(lab, kind, vcol, k)
        with np.errstate(all="ignore"):
            mag = 10.0 ** (np.clip(f["L_mag_db"], -300, 300) / 20.0)
            z = mag * np.exp(1j * np.radians(f["L_phase_deg"]))
        z = np.where(np.isfinite(z) & (np.abs(z) < 1e3), z, np.nan)
        if not np.isfinite(z).any():
            continue
        name = text(lab, 32) + (" (worst interior)" if kind == "interior" else "")
        items.append(_line(z.real, z.imag, label=name, gid=f"nyq-{k}", **st))
        items.append(_line(z.real, -z.imag, color=st["color"], style=":", width=0.8,
                           gid=f"nyq-neg-{k}"))
    if items:
        dms = [(num(r.get("disk_margin")), text(r.get("plant"), 24)) for r in robust]
        dms = [x for x in dms if x[0] is not None]
        head = [{"type": "circle", "x": 0.0, "y": 0.0, "r": 1.0, "color": "#999999",
                 "style": ":", "width": 0.8},
                {"type": "hline", "value": 0.0, "color": "#bbbbbb", "width": 0.6},
                {"type": "vline", "value": 0.0, "color": "#bbbbbb", "width": 0.6}]
        xl, yl = [-2.6, 1.4], [-2.0, 2.0]
        if dms:
            a, p = min(dms, key=lambda x: x[0])
            disk = _exclusion_disk(a)
            if disk is not None:
                c, r = disk
                head.append({"type": "circle", "x": c, "y": 0.0, "r": r, "color": LIMIT,
                             "fill": True, "alpha": 0.15,
                             "label": f"disk-margin exclusion (α = {a:.3g}, {p})",
                             "gid": "disk-exclusion"})
                xl = [min(xl[0], c - 1.3 * r), xl[1]]
                yl = [min(yl[0], -1.3 * r), max(yl[1], 1.3 * r)]
        items = head + items + [{"type": "points", "x": [-1.0], "y": [0.0], "marker": "+",
                                 "size": 10, "color": LIMIT, "label": "critical point −1",
                                 "gid": "critical"}]
        panels.append({"cell": [0, 0, 1, 1], "title": "Nyquist of L (near −1)", "xlabel": "Re L",
                       "ylabel": "Im L", "items": items, "xlim": xl, "ylim": yl,
                       "equal": True})
    sets = []
    zp_by = _robust_by_plant(zpoles)
    for k, (lab, kind) in enumerate(_zpole_plants(zpoles, kinds, rob)):
        ps = as_complex_array(d(zp_by.get(lab)).get("poles"))
        if ps.size:
            color = "#000000" if kind == "interior" else vcol.get(lab, PALETTE[k % len(PALETTE)])
            sets.append((text(lab, 32) + (" (worst interior)" if kind == "interior" else ""), ps,
                         color, "x"))
    if sets:
        zpanel = _plane_panel(regions[0][0] if regions else None, sets, None, plane="z",
                              dt=dt, title="closed-loop poles of the sampled loop",
                              extra_label="", more_regions=list(regions[1:]))
        zpanel.pop("legend", None)
        zpanel["cell"] = [0, len(panels), 1, 1]
        panels.append(zpanel)
    if not panels:
        return None
    cap = (f"Controller {ctrl}. Left: Nyquist curve of L (solid: positive frequencies; dotted: "
           "mirror), the unit circle and the critical point; the shaded disk holds every −1/f "
           "for the gain-phase perturbations f of the smallest disk margin: the curve of that "
           "plant touches it. Right: eigenvalues of the sampled closed loop (plant, observer, "
           "memory, integrator) per plant, with the unit circle and the requested regions"
           + (f" mapped by z = exp(s·dt), dt = {dt:g} s." if dt else "."))
    return _fig(f"nyquist-{index}", f"{ctrl}: Nyquist and closed-loop poles", cap, panels,
                grid=(1, len(panels)), height=4.2, legend="below", legend_ncol=4)


def _zpole_plants(zpoles: Sequence[Mapping], kinds: Mapping[str, str],
                  rob: Mapping[str, Mapping]) -> list[tuple[str, str]]:
    vert, inter = [], []
    for e in zpoles:
        lab = text(e.get("plant"))
        k = D.kind_of(lab, kinds, e)
        (inter if k == "interior" else vert).append((lab, k))
    if len(inter) > 1:
        def key(x):
            # the interior plant with the largest spectral radius
            ps = as_complex_array(d(next((e for e in zpoles if text(e.get("plant")) == x[0]),
                                         {})).get("poles"))
            return -float(np.max(np.abs(ps))) if ps.size else 0.0
        inter = [min(inter, key=key)]
    return vert + inter


# ----------------------------------------------------------------------------------------
# trade-off (sweep.json)
# ----------------------------------------------------------------------------------------
EFFORT_KEYS = (("control_tv", "worst control total variation"),
               ("noise_to_control_gain", "worst noise-to-control gain"))


def pareto_mask(objectives: np.ndarray) -> np.ndarray:
    """Non-dominated rows of ``objectives`` (n, k), all minimized; NaN rows are dominated."""
    n = objectives.shape[0]
    ok = np.all(np.isfinite(objectives), axis=1)
    out = np.zeros(n, bool)
    for i in np.nonzero(ok)[0]:
        o = objectives[i]
        dominated = np.any(np.all(objectives[ok] <= o, axis=1) & np.any(objectives[ok] < o,
                                                                         axis=1))
        out[i] = not dominated
    return out


def sweep_table(sweep: Mapping | None) -> dict[str, Any]:
    """The sweep's points as columns (for the figure and the table of the report)."""
    pts = D.sweep_points(sweep)
    keys: list[str] = []
    for p in pts:
        for k in d(p.get("params")):
            if text(k) not in keys:
                keys.append(text(k))
    # the deployed loop's bounds (user units); a file without them shows the synthesis bounds
    hinf_w = [D.sweep_bound(p, "hinf") for p in pts]
    h2_w = [D.sweep_bound(p, "h2") for p in pts]
    hinf = np.array([v if v is not None else np.nan for v, _ in hinf_w], float)
    h2 = np.array([v if v is not None else np.nan for v, _ in h2_w], float)
    which = {"hinf": _which([w for v, w in hinf_w if v is not None]),
             "h2": _which([w for v, w in h2_w if v is not None])}
    worst = {}
    for k, _ in EFFORT_KEYS + (("rejection_time_s", ""),):
        worst[k] = np.array([num(d(p.get("worst")).get(k), allow_inf=True) or np.nan
                             for p in pts], float)
    passed = [D.point_passed(p) for p in pts]
    status = [text(p.get("status")) for p in pts]
    return {"points": pts, "keys": keys, "hinf": hinf, "h2": h2, "worst": worst,
            "passed": passed, "status": status, "which": which}


#: How each named bound is labelled in the sweep's figure and table.
BOUND_LABELS = {"deployed": "deployed loop (worst vertex, user units)",
                "synthesis": "synthesis bound (state feedback, normalized units)",
                "mixed": "deployed loop where known, else synthesis bound"}


def _which(kinds: list[str]) -> str:
    kinds = set(kinds)
    return kinds.pop() if len(kinds) == 1 else ("mixed" if kinds else "deployed")


def pareto_figure(sweep: Mapping | None, *, gains: Mapping | None = None) -> Figure | None:
    """The design trade-off of a sweep: the deployed loop's H∞ norm (or H2; worst vertex, user
    units) vs worst control effort, coloured by the worst rejection time; the Pareto front of
    the passing points and the chosen design marked. Reads ``sweep.points[i].{params, status,
    bounds.deployed.{hinf, h2}, verdict, worst.{control_tv, rejection_time_s,
    noise_to_control_gain}}`` (older files: ``bounds.{hinf, h2}``, the synthesis bounds, so
    labelled)."""
    tb = sweep_table(sweep)
    n = len(tb["points"])
    if n == 0:
        return None
    bound_key = "hinf" if np.isfinite(tb["hinf"]).any() else "h2"
    bound = tb[bound_key]
    rej = tb["worst"]["rejection_time_s"]
    chosen = D.chosen_index(sweep, gains)
    panels = []
    for ek, elabel in EFFORT_KEYS:
        eff = tb["worst"][ek]
        ok = np.isfinite(eff) & np.isfinite(bound)
        if not ok.any():
            continue
        items: list[dict] = []
        passed = np.array([p is True for p in tb["passed"]])
        failed = np.array([p is False for p in tb["passed"]])
        front = pareto_mask(np.c_[bound, eff, np.where(np.isfinite(rej), rej, np.inf)]
                            * np.where(passed, 1.0, np.nan)[:, None])
        rej_f = np.where(np.isfinite(rej), rej, np.nan)
        fin = rej_f[np.isfinite(rej_f)]
        vmin, vmax = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
        if vmax <= vmin:
            vmax = vmin + 1.0
        sel = ok & passed
        if sel.any():
            items.append({"type": "scatter", "x": eff[sel], "y": bound[sel], "c": rej_f[sel],
                          "vmin": vmin, "vmax": vmax, "size": 46, "label": "passes its "
                          "verdict (colour: worst rejection time)", "gid": "sweep-pass",
                          "colorbar": "worst rejection time [s]"})
        sel = ok & failed
        if sel.any():
            items.append({"type": "points", "x": eff[sel], "y": bound[sel], "marker": "o",
                          "filled": False, "color": LIMIT, "size": 7,
                          "label": "fails its verdict", "gid": "sweep-fail"})
        sel = ok & ~passed & ~failed
        if sel.any():
            items.append({"type": "points", "x": eff[sel], "y": bound[sel], "marker": "s",
                          "filled": False, "color": GREY, "size": 6, "label": "no verdict",
                          "gid": "sweep-unknown"})
        if front.sum() >= 1:
            items.append({"type": "points", "x": eff[front], "y": bound[front], "marker": "o",
                          "size": 12, "filled": False, "color": "#222222", "edgewidth": 1.0,
                          "label": "Pareto-optimal (bound, effort, rejection)",
                          "gid": "pareto-front"})
        for i in np.nonzero(ok)[0]:
            items.append({"type": "text", "x": eff[i], "y": bound[i], "s": str(i + 1),
                          "offset": (5, 3), "fontsize": 7.0, "color": "#333333"})
        if chosen is not None and ok[chosen]:
            items.append({"type": "points", "x": [eff[chosen]], "y": [bound[chosen]],
                          "marker": "*", "size": 16, "color": "#e69f00", "filled": True,
                          "label": f"chosen design (#{chosen + 1})", "gid": "sweep-chosen",
                          "zorder": 5})
        logx = bool(np.nanmin(eff[ok]) > 0 and np.nanmax(eff[ok]) / np.nanmin(eff[ok]) > 30)
        logy = bool(np.nanmin(bound[ok]) > 0 and np.nanmax(bound[ok]) / np.nanmin(bound[ok])
                    > 30)
        norm = "H∞" if bound_key == "hinf" else "H2"
        what = BOUND_LABELS[tb["which"][bound_key]]
        panels.append({"cell": [0, len(panels), 1, 1],
                       "title": f"{norm}, {what.split(' (')[0]}, vs {elabel.replace('worst ', '')}",
                       "xlabel": elabel, "ylabel": f"{norm}: {what}", "items": items,
                       "xlog": logx, "ylog": logy})
    if not panels:
        return None
    # one colour scale: the colorbar on the last panel only
    for p in panels[:-1]:
        for it in p["items"]:
            if it.get("type") == "scatter":
                it["colorbar"] = None
    n_bad = sum(1 for s in tb["status"] if s and s not in ("certified", "optimal", "ok"))
    cap = (f"{n} sweep points over {', '.join(tb['keys']) or 'the swept keys'}; numbers are "
           "the rows of the table below. Each panel: the LMI bound against the worst control "
           "effort over the validated plants, colour = worst rejection time; ringed: the "
           "Pareto-optimal passing points (no other passing point is at least as good in bound, "
           "effort and rejection time and better in one)"
           + (f"; {n_bad} point(s) without a certified design are not drawn" if n_bad else "")
           + ("; star: the chosen design." if chosen is not None else
              "; no chosen design recorded."))
    return _fig("pareto", "Design trade-off", cap, panels, grid=(1, len(panels)), height=3.8,
                legend="below", legend_ncol=3)
