"""A small, dependency-free SVG plotting layer for the design report.

The report needs line plots, stem plots, scatter plots on the complex plane and shaded
regions, all rendered inline in one HTML file. Writing the SVG directly keeps the report
light (no plotting library to import, no embedded glyphs: text uses the page's font) and
deterministic (the same artifacts give byte-identical output).

A :class:`Panel` collects artists in *data* coordinates; :func:`render_svg` stacks one or
more panels vertically into one ``<svg>`` element and maps data to pixels with the affine
(or log10) maps of :class:`Axis`. Every string placed in the SVG goes through
:func:`html.escape`.
"""

from __future__ import annotations

import html
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "PALETTE",
    "Axis",
    "Panel",
    "nice_ticks",
    "log_ticks",
    "decimate_minmax",
    "as_float_array",
    "as_complex_array",
    "render_svg",
]

#: colour cycle (colour-blind-safe, Okabe–Ito order)
PALETTE = (
    "#0072b2",
    "#d55e00",
    "#009e73",
    "#cc79a7",
    "#e69f00",
    "#56b4e9",
    "#000000",
    "#f0e442",
)

_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan, "Infinity": math.inf,
              "-Infinity": -math.inf, "NaN": math.nan}


def _to_float(x: Any) -> float:
    if x is None:
        return math.nan
    if isinstance(x, str):
        if x in _NONFINITE:
            return _NONFINITE[x]
        try:
            return float(x)
        except ValueError:
            return math.nan
    if isinstance(x, (list, tuple)):
        return math.nan
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def as_float_array(values: Any) -> np.ndarray:
    """Artifact list -> float array, shape (n,); ``"inf"``/``"nan"``/``None``/junk -> non-finite."""
    if values is None:
        return np.zeros(0)
    if isinstance(values, (int, float, str)):
        values = [values]
    try:
        return np.array([_to_float(v) for v in values], dtype=float)
    except TypeError:
        return np.zeros(0)


def as_complex_array(values: Any) -> np.ndarray:
    """Artifact complex list -> complex array, shape (n,).

    Accepts ``[[re, im], ...]`` pairs (the JSON convention), plain reals, and nested lists of
    pairs (one list per vertex), which are flattened. Unreadable entries are dropped.
    """
    out: list[complex] = []

    def walk(v: Any) -> None:
        if v is None:
            return
        if isinstance(v, (int, float, str)):
            x = _to_float(v)
            if math.isfinite(x):
                out.append(complex(x, 0.0))
            return
        if isinstance(v, dict):
            if "re" in v:
                re_, im_ = _to_float(v.get("re")), _to_float(v.get("im", 0.0))
                if math.isfinite(re_) and math.isfinite(im_):
                    out.append(complex(re_, im_))
            return
        if isinstance(v, (list, tuple)):
            if len(v) == 2 and all(isinstance(p, (int, float, str)) for p in v):
                re_, im_ = _to_float(v[0]), _to_float(v[1])
                if math.isfinite(re_) and math.isfinite(im_):
                    out.append(complex(re_, im_))
                return
            for p in v:
                walk(p)

    walk(values)
    return np.array(out, dtype=complex)


def nice_ticks(lo: float, hi: float, *, target: int = 5) -> np.ndarray:
    """Tick positions ``m * step`` inside ``[lo, hi]`` with ``step`` in {1, 2, 5} x 10^k.

    ``target`` is the wanted number of intervals; the result has between 2 and about
    ``2 * target + 1`` ticks.
    """
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return np.zeros(0)
    if hi < lo:
        lo, hi = hi, lo
    span = hi - lo
    if span <= 0:
        span = abs(lo) if lo else 1.0
        lo, hi = lo - span / 2, hi + span / 2
        span = hi - lo
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    # the {1, 2, 5} x 10^k step whose interval count is closest to the target
    step = min((m * mag for m in (0.5, 1.0, 2.0, 5.0, 10.0)),
               key=lambda st: (abs(span / st - target), -st))
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    ticks = np.arange(first, last + 1) * step
    ticks[np.abs(ticks) < step * 1e-9] = 0.0
    return ticks


def log_ticks(lo: float, hi: float) -> np.ndarray:
    """Decade ticks ``10^k`` inside ``[lo, hi]`` (``lo > 0``)."""
    if not (lo > 0 and hi > 0 and math.isfinite(lo) and math.isfinite(hi)):
        return np.zeros(0)
    k0 = math.ceil(math.log10(lo) - 1e-9)
    k1 = math.floor(math.log10(hi) + 1e-9)
    return 10.0 ** np.arange(k0, k1 + 1)


def decimate_minmax(x: np.ndarray, y: np.ndarray, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep the min and max sample of each of ``buckets`` consecutive groups (in order).

    The decimated polyline has the same envelope as the original (same global min / max and
    the same per-group extremes), with at most ``3 * buckets`` points: a group holding a
    non-finite sample also keeps its first one, so gaps in the line survive.
    """
    n = len(x)
    if n <= 2 * buckets or buckets < 1:
        return x, y
    size = -(-n // buckets)
    rows = -(-n // size)
    pad = rows * size - n
    yy = np.concatenate([y, np.full(pad, np.nan)]).reshape(rows, size)
    valid = np.concatenate([np.ones(n, bool), np.zeros(pad, bool)]).reshape(rows, size)
    fin = np.isfinite(yy)
    base = np.arange(rows) * size
    i_min = base + np.argmin(np.where(fin, yy, np.inf), axis=1)
    i_max = base + np.argmax(np.where(fin, yy, -np.inf), axis=1)
    gap = valid & ~fin
    has_gap = gap.any(axis=1)
    i_gap = (base + np.argmax(gap, axis=1))[has_gap]
    idx = np.unique(np.concatenate([i_min, i_max, i_gap]))
    idx = idx[idx < n]
    return x[idx], y[idx]


def _fmt_tick(v: float, step: float) -> str:
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.0e}".replace("e+0", "e").replace("e-0", "e-")
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 0
    return f"{v:.{min(decimals, 6)}f}"


@dataclass
class Axis:
    """Map data values in ``[lo, hi]`` to pixels ``[p0, p1]`` (linear or log10)."""

    lo: float
    hi: float
    p0: float
    p1: float
    log: bool = False

    def __call__(self, v: np.ndarray | float) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if self.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.log10(np.where(v > 0, v, np.nan))
            lo, hi = math.log10(self.lo), math.log10(self.hi)
        else:
            lo, hi = self.lo, self.hi
        with np.errstate(over="ignore", invalid="ignore"):
            px = self.p0 + (v - lo) * (self.p1 - self.p0) / (hi - lo)
        # far-off points are clipped anyway; bounded coordinates keep the SVG short
        return np.clip(px, -_PX_CLAMP, _PX_CLAMP)

    @property
    def scale(self) -> float:
        """Pixels per data unit (linear axes)."""
        return (self.p1 - self.p0) / (self.hi - self.lo)


@dataclass
class Panel:
    """One set of axes: artists in data coordinates, rendered by :func:`render_svg`.

    Parameters
    ----------
    title, xlabel, ylabel : str
        Plain text (escaped when rendered).
    xlog : bool
        Logarithmic x axis (Bode plots).
    equal : bool
        Same pixels per unit on both axes (complex-plane plots).
    xlim, ylim : (float, float), optional
        Fixed limits; otherwise taken from the data with a 5 % margin.
    """

    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    xlog: bool = False
    equal: bool = False
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    artists: list[dict] = field(default_factory=list)
    legend: list[tuple[str, str, str]] = field(default_factory=list)

    # -- artists -------------------------------------------------------------------------
    def _legend(self, label: str | None, color: str, kind: str) -> None:
        if label and all(lbl != label for lbl, _, _ in self.legend):
            self.legend.append((label, color, kind))

    def line(self, x, y, *, label=None, color=PALETTE[0], width=1.4, dash=None,
             opacity=1.0) -> None:
        """Polyline through ``(x[i], y[i])``; non-finite samples break the line."""
        x, y = as_float_array(x), as_float_array(y)
        n = min(len(x), len(y))
        if n == 0:
            return
        self.artists.append(dict(kind="line", x=x[:n], y=y[:n], color=color, width=width,
                                 dash=dash, opacity=opacity))
        self._legend(label, color, "line")

    def stems(self, x, y, *, label=None, color=PALETTE[0]) -> None:
        """Vertical stems from 0 to ``y[i]`` at ``x[i]`` with a dot on top."""
        x, y = as_float_array(x), as_float_array(y)
        n = min(len(x), len(y))
        if n == 0:
            return
        self.artists.append(dict(kind="stems", x=x[:n], y=y[:n], color=color))
        self._legend(label, color, "dot")

    def points(self, x, y, *, label=None, color=PALETTE[0], marker="x", size=4.0,
               opacity=1.0) -> None:
        """Markers (``"x"``, ``"o"`` hollow circle, ``"."`` filled dot) at ``(x[i], y[i])``."""
        x, y = as_float_array(x), as_float_array(y)
        n = min(len(x), len(y))
        if n == 0:
            return
        self.artists.append(dict(kind="points", x=x[:n], y=y[:n], color=color, marker=marker,
                                 size=size, opacity=opacity))
        self._legend(label, color, {"x": "x", "o": "o"}.get(marker, "dot"))

    def hband(self, lo: float, hi: float, *, label=None, color="#56b4e9", opacity=0.25) -> None:
        """Horizontal band ``lo <= y <= hi`` across the whole x range."""
        self.artists.append(dict(kind="hband", lo=float(lo), hi=float(hi), color=color,
                                 opacity=opacity))
        self._legend(label, color, "band")

    def hline(self, y: float, *, label=None, color="#555555", dash="4 3", width=1.0) -> None:
        self.artists.append(dict(kind="hline", v=float(y), color=color, dash=dash, width=width))
        self._legend(label, color, "line")

    def vline(self, x: float, *, label=None, color="#555555", dash="4 3", width=1.0) -> None:
        self.artists.append(dict(kind="vline", v=float(x), color=color, dash=dash, width=width))
        self._legend(label, color, "line")

    def circle(self, cx: float, cy: float, r: float, *, label=None, color="#009e73",
               fill_opacity=0.10, dash=None) -> None:
        """Circle in data coordinates (use with ``equal=True``)."""
        self.artists.append(dict(kind="circle", cx=float(cx), cy=float(cy), r=float(r),
                                 color=color, fill_opacity=fill_opacity, dash=dash))
        self._legend(label, color, "band")

    def polygon(self, x, y, *, label=None, color="#009e73", fill_opacity=0.10,
                stroke=True, dash=None) -> None:
        """Closed polygon through the data points."""
        x, y = as_float_array(x), as_float_array(y)
        self.artists.append(dict(kind="polygon", x=x, y=y, color=color,
                                 fill_opacity=fill_opacity, stroke=stroke, dash=dash))
        self._legend(label, color, "band")

    def segment(self, x0, y0, x1, y1, *, color="#009e73", dash=None, width=1.2,
                css_class=None) -> None:
        """Straight segment between two data points (not clipped by the data limits)."""
        self.artists.append(dict(kind="segment", xy=(float(x0), float(y0), float(x1), float(y1)),
                                 color=color, dash=dash, width=width, css_class=css_class))

    # -- limits --------------------------------------------------------------------------
    def data_limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        xs: list[np.ndarray] = []
        ys: list[np.ndarray] = []
        for a in self.artists:
            k = a["kind"]
            if k in ("line", "points", "stems"):
                xs.append(a["x"])
                ys.append(a["y"])
                if k == "stems":
                    ys.append(np.zeros(1))
            elif k == "hband":
                ys.append(np.array([a["lo"], a["hi"]]))
            elif k == "hline":
                ys.append(np.array([a["v"]]))
            elif k == "vline":
                xs.append(np.array([a["v"]]))
            elif k == "circle":
                xs.append(np.array([a["cx"] - a["r"], a["cx"] + a["r"]]))
                ys.append(np.array([a["cy"] - a["r"], a["cy"] + a["r"]]))
            elif k == "polygon":
                xs.append(a["x"])
                ys.append(a["y"])
        return _limits(xs, self.xlog, self.xlim), _limits(ys, False, self.ylim)


_PX_CLAMP = 1e5  # pixel coordinates are clamped to +-this
_DATA_MAX = 1e100  # larger |values| are ignored when choosing the axis limits


def _limits(arrs: list[np.ndarray], log: bool, fixed) -> tuple[float, float]:
    if fixed is not None:
        lo, hi = float(fixed[0]), float(fixed[1])
        if (math.isfinite(lo) and math.isfinite(hi) and hi > lo and abs(lo) < _DATA_MAX
                and abs(hi) < _DATA_MAX and (not log or lo > 0)):
            return lo, hi
    v = np.concatenate(arrs) if arrs else np.zeros(0)
    v = v[np.isfinite(v) & (np.abs(v) < _DATA_MAX)]
    if log:
        v = v[v > 0]
        if v.size == 0:
            return 0.1, 10.0
        lo, hi = float(v.min()), float(v.max())
        if hi <= lo:
            return lo / 10, hi * 10
        return lo, hi
    if v.size == 0:
        return -1.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        d = abs(lo) * 0.1 or 1.0
        return lo - d, hi + d
    m = 0.05 * (hi - lo)
    return lo - m, hi + m


def _num(v: float) -> str:
    s = f"{v:.1f}"
    return "0.0" if s == "-0.0" else s


def _path_from(px: np.ndarray, py: np.ndarray) -> str:
    ok = np.isfinite(px) & np.isfinite(py)
    parts: list[str] = []
    pen = False
    for xi, yi, good in zip(px.tolist(), py.tolist(), ok.tolist(), strict=True):
        if not good:
            pen = False
            continue
        parts.append(("L" if pen else "M") + _num(xi) + " " + _num(yi))
        pen = True
    return "".join(parts)


_ID_RE = re.compile(r"[^A-Za-z0-9_-]+")


def _safe_id(key: str) -> str:
    return _ID_RE.sub("-", key).strip("-") or "fig"


def _esc(s: Any) -> str:
    return html.escape(str(s), quote=True)


def render_svg(panels: list[Panel], *, key: str, title: str = "", width: int = 760,
               panel_height: int = 230) -> str:
    """Render ``panels`` stacked vertically as one ``<svg>`` element.

    Parameters
    ----------
    panels : list of Panel
    key : str
        Unique (per document) prefix for the clip-path ids; sanitized to ``[A-Za-z0-9_-]``.
    title : str
        Accessible name (``<title>`` element), escaped.
    width, panel_height : int
        Size in CSS pixels; an ``equal`` panel grows in height to keep its aspect ratio
        (capped at ``1.6 * panel_height``).
    """
    sid = _safe_id(key)
    left, right, top0, bottom = 64, 16, 26, 40
    pieces: list[str] = []
    y_off = 0.0
    for i, panel in enumerate(panels):
        (x0, x1), (y0, y1) = panel.data_limits()
        pw = width - left - right
        rows = _legend_rows(panel.legend, pw, _TITLE_CHAR * len(panel.title))
        top = top0 + _LEGEND_ROW * max(len(rows) - 1, 0)
        ph = panel_height - top0 - bottom
        if panel.equal and not panel.xlog:
            # same data units per pixel on both axes: grow the panel (at most 1.6x) when
            # the data are tall, then widen the shorter range symmetrically
            sx, sy = (x1 - x0) / pw, (y1 - y0) / ph
            if sy > sx:
                ph = min((y1 - y0) / sx if sx > 0 else 1.6 * ph, 1.6 * ph)
            s = max(sx, (y1 - y0) / ph)
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            x0, x1 = cx - 0.5 * pw * s, cx + 0.5 * pw * s
            y0, y1 = cy - 0.5 * ph * s, cy + 0.5 * ph * s
        h_total = ph + top + bottom
        xa = Axis(x0, x1, left, left + pw, panel.xlog)
        ya = Axis(y0, y1, y_off + top + ph, y_off + top)
        pieces.append(_render_panel(panel, xa, ya, f"{sid}-c{i}", y_off, rows))
        y_off += h_total
    height = int(math.ceil(y_off))
    head = (f'<svg class="plot" viewBox="0 0 {width} {height}" width="{width}" '
            f'height="{height}" role="img" aria-label="{_esc(title)}">'
            f"<title>{_esc(title)}</title>")
    return head + "".join(pieces) + "</svg>"


def _render_panel(panel: Panel, xa: Axis, ya: Axis, clip_id: str, y_off: float,
                  legend_rows: list[list[tuple[str, str, str]]]) -> str:
    out: list[str] = [f'<g class="panel" data-panel="{_esc(clip_id)}">']
    px0, px1 = xa.p0, xa.p1
    py_top, py_bot = ya.p1, ya.p0
    out.append(f'<clipPath id="{clip_id}"><rect x="{_num(px0)}" y="{_num(py_top)}" '
               f'width="{_num(px1 - px0)}" height="{_num(py_bot - py_top)}"/></clipPath>')
    out.append(f'<rect class="frame" x="{_num(px0)}" y="{_num(py_top)}" '
               f'width="{_num(px1 - px0)}" height="{_num(py_bot - py_top)}" fill="#fff" '
               f'stroke="#999" stroke-width="0.8"/>')
    # ticks and grid
    if xa.log:
        xt = log_ticks(xa.lo, xa.hi)
        xlabels = [f"1e{int(round(math.log10(t)))}" if not 0.01 <= t <= 1000 else f"{t:g}"
                   for t in xt]
    else:
        xt = nice_ticks(xa.lo, xa.hi, target=6)
        step = float(xt[1] - xt[0]) if len(xt) > 1 else 1.0
        xlabels = [_fmt_tick(float(t), step) for t in xt]
    yt = nice_ticks(ya.lo, ya.hi, target=4)
    ystep = float(yt[1] - yt[0]) if len(yt) > 1 else 1.0
    grid: list[str] = []
    for t, lab in zip(xt, xlabels, strict=True):
        p = float(xa(t))
        grid.append(f'<line class="grid" x1="{_num(p)}" y1="{_num(py_top)}" x2="{_num(p)}" '
                    f'y2="{_num(py_bot)}"/>')
        grid.append(f'<text class="tick" x="{_num(p)}" y="{_num(py_bot + 13)}" '
                    f'text-anchor="middle">{_esc(lab)}</text>')
    for t in yt:
        p = float(ya(t))
        grid.append(f'<line class="grid" x1="{_num(px0)}" y1="{_num(p)}" x2="{_num(px1)}" '
                    f'y2="{_num(p)}"/>')
        grid.append(f'<text class="tick" x="{_num(px0 - 4)}" y="{_num(p + 3.5)}" '
                    f'text-anchor="end">{_esc(_fmt_tick(float(t), ystep))}</text>')
    out.extend(grid)
    # artists (clipped)
    out.append(f'<g clip-path="url(#{clip_id})">')
    nbuckets = int(px1 - px0)
    for a in panel.artists:
        out.append(_render_artist(a, xa, ya, nbuckets))
    out.append("</g>")
    # labels
    if panel.title:
        out.append(f'<text class="ptitle" x="{_num(px0)}" y="{_num(y_off + 18)}">'
                   f"{_esc(panel.title)}</text>")
    if panel.xlabel:
        out.append(f'<text class="alabel" x="{_num(0.5 * (px0 + px1))}" '
                   f'y="{_num(py_bot + 30)}" text-anchor="middle">{_esc(panel.xlabel)}</text>')
    if panel.ylabel:
        cy = 0.5 * (py_top + py_bot)
        out.append(f'<text class="alabel" x="14" y="{_num(cy)}" text-anchor="middle" '
                   f'transform="rotate(-90 14 {_num(cy)})">{_esc(panel.ylabel)}</text>')
    for k, row in enumerate(legend_rows):
        if row:
            out.append(_render_legend(row, px1, y_off + 18 + _LEGEND_ROW * k))
    out.append("</g>")
    return "".join(out)


def _dash(d: str | None) -> str:
    return f' stroke-dasharray="{_esc(d)}"' if d else ""


def _render_artist(a: dict, xa: Axis, ya: Axis, nbuckets: int) -> str:
    k = a["kind"]
    col = _esc(a.get("color", "#000"))
    if k == "line":
        x, y = a["x"], a["y"]
        if not xa.log:
            x, y = decimate_minmax(x, y, nbuckets)
        d = _path_from(xa(x), ya(y))
        if not d:
            return ""
        op = f' stroke-opacity="{a["opacity"]:.2f}"' if a["opacity"] < 1 else ""
        return (f'<path class="line" d="{d}" fill="none" stroke="{col}" '
                f'stroke-width="{a["width"]:.1f}"{op}{_dash(a["dash"])}/>')
    if k == "stems":
        px, py = xa(a["x"]), ya(a["y"])
        p0 = float(ya(0.0))
        if not math.isfinite(p0):
            return ""
        parts = []
        for xi, yi in zip(px.tolist(), py.tolist(), strict=True):
            if math.isfinite(xi) and math.isfinite(yi):
                parts.append(f'<line x1="{_num(xi)}" y1="{_num(p0)}" x2="{_num(xi)}" '
                             f'y2="{_num(yi)}" stroke="{col}" stroke-width="1"/>'
                             f'<circle cx="{_num(xi)}" cy="{_num(yi)}" r="1.8" fill="{col}"/>')
        return '<g class="stems">' + "".join(parts) + "</g>"
    if k == "points":
        px, py = xa(a["x"]), ya(a["y"])
        s = a["size"]
        op = f' opacity="{a["opacity"]:.2f}"' if a["opacity"] < 1 else ""
        parts = []
        for xi, yi in zip(px.tolist(), py.tolist(), strict=True):
            if not (math.isfinite(xi) and math.isfinite(yi)):
                continue
            cx, cy = _num(xi), _num(yi)
            if a["marker"] == "x":
                parts.append(f'<path class="mk-x" data-x="{cx}" data-y="{cy}" '
                             f'd="M{_num(xi - s)} {_num(yi - s)}L{_num(xi + s)} {_num(yi + s)}'
                             f'M{_num(xi - s)} {_num(yi + s)}L{_num(xi + s)} {_num(yi - s)}"/>')
            elif a["marker"] == "o":
                parts.append(f'<circle class="mk-o" cx="{cx}" cy="{cy}" r="{s:.1f}"/>')
            else:
                parts.append(f'<circle class="mk-dot" cx="{cx}" cy="{cy}" r="{s:.1f}"/>')
        fill = "none" if a["marker"] in ("x", "o") else col
        return (f'<g class="points" stroke="{col}" fill="{fill}" stroke-width="1.4"{op}>'
                + "".join(parts) + "</g>")
    if k == "hband":
        p_hi, p_lo = float(ya(a["hi"])), float(ya(a["lo"]))
        if not (math.isfinite(p_hi) and math.isfinite(p_lo)):
            return ""
        return (f'<rect class="band" x="{_num(xa.p0)}" y="{_num(p_hi)}" '
                f'width="{_num(xa.p1 - xa.p0)}" height="{_num(p_lo - p_hi)}" fill="{col}" '
                f'fill-opacity="{a["opacity"]:.2f}"/>')
    if k == "hline":
        p = float(ya(a["v"]))
        if not math.isfinite(p):
            return ""
        return (f'<line class="hline" x1="{_num(xa.p0)}" y1="{_num(p)}" x2="{_num(xa.p1)}" '
                f'y2="{_num(p)}" stroke="{col}" stroke-width="{a["width"]:.1f}"'
                f'{_dash(a["dash"])}/>')
    if k == "vline":
        p = float(xa(a["v"]))
        if not math.isfinite(p):
            return ""
        return (f'<line class="vline" x1="{_num(p)}" y1="{_num(ya.p1)}" x2="{_num(p)}" '
                f'y2="{_num(ya.p0)}" stroke="{col}" stroke-width="{a["width"]:.1f}"'
                f'{_dash(a["dash"])}/>')
    if k == "circle":
        cx, cy = float(xa(a["cx"])), float(ya(a["cy"]))
        r = min(abs(a["r"] * xa.scale), _PX_CLAMP)
        if not all(math.isfinite(v) for v in (cx, cy, r)):
            return ""
        return (f'<circle class="region-disk" cx="{_num(cx)}" cy="{_num(cy)}" r="{_num(r)}" '
                f'fill="{col}" fill-opacity="{a["fill_opacity"]:.2f}" stroke="{col}" '
                f'stroke-width="1.2"{_dash(a["dash"])}/>')
    if k == "polygon":
        px, py = xa(a["x"]), ya(a["y"])
        pts = " ".join(f"{_num(x)},{_num(y)}" for x, y in zip(px.tolist(), py.tolist(),
                                                                 strict=True)
                       if math.isfinite(x) and math.isfinite(y))
        stroke = f' stroke="{col}" stroke-width="1.2"' if a["stroke"] else ' stroke="none"'
        return (f'<polygon class="region" points="{pts}" fill="{col}" '
                f'fill-opacity="{a["fill_opacity"]:.2f}"{stroke}{_dash(a["dash"])}/>')
    if k == "segment":
        x0, y0, x1, y1 = a["xy"]
        p = [float(xa(x0)), float(ya(y0)), float(xa(x1)), float(ya(y1))]
        if not all(math.isfinite(v) for v in p):
            return ""
        cls = f' class="{_esc(a["css_class"])}"' if a.get("css_class") else ""
        return (f'<line{cls} x1="{_num(p[0])}" y1="{_num(p[1])}" x2="{_num(p[2])}" '
                f'y2="{_num(p[3])}" stroke="{col}" stroke-width="{a["width"]:.1f}"'
                f'{_dash(a["dash"])}/>')
    return ""


_LEGEND_CHAR = 6.2  # px per character of 11 px legend text (estimate)
_TITLE_CHAR = 7.0  # px per character of 12 px bold title text (estimate)
_LEGEND_ROW = 15  # px per extra legend row


def _legend_width(label: str) -> float:
    return _LEGEND_CHAR * min(len(label), 40) + 32


def _legend_rows(items: list[tuple[str, str, str]], avail: float,
                 title_w: float) -> list[list[tuple[str, str, str]]]:
    """Split legend entries into right-aligned rows; row 0 shares the title line.

    Row 0 is empty when not even the first entry fits beside the title.
    """
    if not items:
        return []
    rows: list[list[tuple[str, str, str]]] = [[]]
    room = avail - title_w - 16
    for it in items:
        w = _legend_width(it[0])
        if w > room and (rows[-1] or len(rows) == 1):
            rows.append([])
            room = avail
        rows[-1].append(it)
        room -= w
    return rows


def _render_legend(items: list[tuple[str, str, str]], right: float, y: float) -> str:
    # entries laid out right-to-left above the plot frame, ~6.2 px per character
    parts: list[str] = ['<g class="legend">']
    x = right
    for label, color, kind in reversed(items):
        text = label if len(label) <= 40 else label[:39] + "…"
        w = 6.2 * len(text)
        x -= w
        parts.append(f'<text class="leg" x="{_num(x)}" y="{_num(y)}">{_esc(text)}</text>')
        sx = x - 18
        col = _esc(color)
        if kind == "line":
            parts.append(f'<line x1="{_num(sx)}" y1="{_num(y - 4)}" x2="{_num(sx + 14)}" '
                         f'y2="{_num(y - 4)}" stroke="{col}" stroke-width="2"/>')
        elif kind == "band":
            parts.append(f'<rect x="{_num(sx)}" y="{_num(y - 9)}" width="14" height="9" '
                         f'fill="{col}" fill-opacity="0.35" stroke="{col}"/>')
        elif kind == "x":
            parts.append(f'<path d="M{_num(sx + 3)} {_num(y - 8)}l8 8m0 -8l-8 8" '
                         f'stroke="{col}" stroke-width="1.4"/>')
        elif kind == "o":
            parts.append(f'<circle cx="{_num(sx + 7)}" cy="{_num(y - 4)}" r="4" fill="none" '
                         f'stroke="{col}" stroke-width="1.4"/>')
        else:
            parts.append(f'<circle cx="{_num(sx + 7)}" cy="{_num(y - 4)}" r="3" fill="{col}"/>')
        x = sx - 14
    parts.append("</g>")
    return "".join(parts)
