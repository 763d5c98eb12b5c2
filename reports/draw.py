"""The one drawing function of the report: a declarative figure spec -> matplotlib figure.

:func:`reports.figures` builds, from the artifacts, a plain description of every figure
(panels, and in each panel lines, bands, points, reference lines, regions, text), already
cleaned of junk; :func:`panels` draws it with matplotlib's object-oriented API. Keeping the
figure's whole input in one plain value makes rendering cacheable (the value is the cache
key) and parallel (the value is picklable), and lets tests check what is drawn without
parsing SVG.

Spec
----
``{"width": in, "height": in, "grid": [rows, cols], "height_ratios": [...],
"width_ratios": [...], "legend": "below" | "right" | None, "legend_ncol": int,
"panels": [panel, ...]}``; a panel is ``{"cell": [row, col, rowspan, colspan], "title",
"title_color", "xlabel", "ylabel", "xlog", "ylog", "xlim", "ylim", "equal", "sharex": panel
index, "legend": "right" | "inside" | None, "items": [item, ...]}``; an item is one of
``line``, ``points``, ``band``, ``hline``, ``vline``, ``hspan``, ``vspan``, ``stems``,
``polygon``, ``circle``, ``text``, ``segment`` (fields: see :func:`_item`). Every item may
carry ``gid`` (SVG group id, used by tests to count what is drawn), ``label`` (legend),
``color``, ``alpha``, ``zorder``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .plotting import new_figure

__all__ = ["panels"]

_LS = {"-": "-", "--": (0, (5, 3)), ":": (0, (1.5, 2)), "-.": (0, (5, 2, 1.5, 2))}


def _arr(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return np.where(np.isfinite(a) & (np.abs(a) < 1e30), a, np.nan)


def _label(s: Any) -> str | None:
    if s is None or s == "":
        return None
    s = str(s)
    # matplotlib drops legend labels that start with "_"
    return "\u200b" + s if s.startswith("_") else s


def _unique_gid(gid: str, used: dict[str, int]) -> str:
    """``gid``, or ``gid-2``, ``gid-3``… when the figure already has it (ids stay unique)."""
    n = used.get(gid, 0) + 1
    used[gid] = n
    return gid if n == 1 else f"{gid}-{n}"


_USED: dict[str, int] = {}


def _common(it: Mapping) -> dict:
    kw = {}
    if it.get("color") is not None:
        kw["color"] = it["color"]
    if it.get("alpha") is not None:
        kw["alpha"] = float(it["alpha"])
    if it.get("zorder") is not None:
        kw["zorder"] = float(it["zorder"])
    if it.get("gid") is not None:
        kw["gid"] = _unique_gid(str(it["gid"]), _USED)
    lab = _label(it.get("label"))
    kw["label"] = lab if lab is not None else "_nolegend_"
    return kw


def _item(ax, it: Mapping) -> None:
    kind = it.get("type")
    kw = _common(it)
    ls = _LS.get(it.get("style", "-"), "-")
    if kind == "line":
        x, y = _arr(it["x"]), _arr(it["y"])
        n = min(x.size, y.size)
        ax.plot(x[:n], y[:n], linestyle=ls, linewidth=float(it.get("width", 1.3)),
                marker=it.get("marker") or "", markersize=float(it.get("size", 4)),
                drawstyle=it.get("drawstyle", "default"), solid_capstyle="butt", **kw)
    elif kind == "points":
        x, y = _arr(it["x"]), _arr(it["y"])
        n = min(x.size, y.size)
        marker = it.get("marker", "o")
        filled = it.get("filled", marker not in ("x", "+", "1", "2", "3", "4"))
        color = kw.pop("color", None)
        mfc = color if filled else "none"
        ax.plot(x[:n], y[:n], linestyle="none", marker=marker,
                markersize=float(it.get("size", 5)), markerfacecolor=mfc,
                markeredgecolor=color, color=color,
                markeredgewidth=float(it.get("edgewidth", 1.2)), **kw)
    elif kind == "band":
        x, lo, hi = _arr(it["x"]), _arr(it["lo"]), _arr(it["hi"])
        n = min(x.size, lo.size, hi.size)
        ok = np.isfinite(x[:n]) & np.isfinite(lo[:n]) & np.isfinite(hi[:n])
        if ok.any():
            kw.setdefault("alpha", 0.25)
            ax.fill_between(x[:n], lo[:n], hi[:n], where=ok, linewidth=0,
                            interpolate=False, step=it.get("step"), **kw)
    elif kind in ("hline", "vline"):
        v = float(it["value"])
        if math.isfinite(v):
            f = ax.axhline if kind == "hline" else ax.axvline
            f(v, linestyle=ls, linewidth=float(it.get("width", 0.9)), **kw)
    elif kind in ("hspan", "vspan"):
        lo, hi = float(it["lo"]), float(it["hi"])
        if math.isfinite(lo) and math.isfinite(hi):
            kw.setdefault("alpha", 0.12)
            f = ax.axhspan if kind == "hspan" else ax.axvspan
            f(lo, hi, linewidth=0, **kw)
    elif kind == "scatter":
        x, y, c = _arr(it["x"]), _arr(it["y"]), _arr(it["c"])
        n = min(x.size, y.size, c.size)
        ok = np.isfinite(x[:n]) & np.isfinite(y[:n]) & np.isfinite(c[:n])
        kw.pop("color", None)
        import matplotlib
        from matplotlib.colors import BoundaryNorm

        vmin, vmax = float(it.get("vmin", 0.0)), float(it.get("vmax", 1.0))
        if not (math.isfinite(vmin) and math.isfinite(vmax) and vmax > vmin):
            vmin, vmax = 0.0, 1.0
        levels = int(it.get("levels", 8))
        # a few discrete colours: the colorbar stays vector (a continuous one is a raster)
        cmap = matplotlib.colormaps[it.get("cmap", "viridis")].resampled(levels)
        norm = BoundaryNorm(np.linspace(vmin, vmax, levels + 1), levels)
        sc = ax.scatter(x[:n][ok], y[:n][ok], c=c[:n][ok], cmap=cmap, norm=norm,
                        s=float(it.get("size", 36)), marker=it.get("marker", "o"),
                        edgecolors=it.get("edgecolor", "#333333"), linewidths=0.6, **kw)
        if it.get("colorbar") and ok.any():
            cb = ax.figure.colorbar(sc, ax=ax, pad=0.01, fraction=0.05, aspect=25)
            cb.solids.set_rasterized(False)
            cb.set_label(str(it.get("colorbar")))
            cb.outline.set_linewidth(0.5)
            from matplotlib.ticker import FuncFormatter

            cb.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:.3g}"))
    elif kind == "stems":
        x, y = _arr(it["x"]), _arr(it["y"])
        n = min(x.size, y.size)
        ok = np.isfinite(x[:n]) & np.isfinite(y[:n])
        color = kw.pop("color", "#0072b2")
        ax.vlines(x[:n][ok], 0.0, y[:n][ok], colors=color, linewidth=float(it.get("width",
                                                                                  1.4)), **kw)
        ax.plot(x[:n][ok], y[:n][ok], linestyle="none", marker="o", markersize=2.6,
                color=color, label="_nolegend_",
                gid=_unique_gid(str(it["gid"]) + "-heads", _USED) if it.get("gid") else None)
    elif kind == "polygon":
        xy = np.asarray(it["xy"], dtype=float).reshape(-1, 2)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if xy.shape[0] >= 3:
            from matplotlib.patches import Polygon

            fc = it.get("facecolor", kw.get("color", "#009e73"))
            ec = it.get("edgecolor", "none")
            kw.pop("color", None)
            alpha = kw.pop("alpha", None)
            patch = Polygon(xy, closed=True, facecolor=fc, edgecolor=ec,
                            linewidth=float(it.get("width", 0.0)), linestyle=ls, **kw)
            if alpha is not None:
                patch.set_alpha(alpha)
            ax.add_patch(patch)
    elif kind == "circle":
        from matplotlib.patches import Circle

        cx, cy, r = float(it["x"]), float(it["y"]), float(it["r"])
        if all(math.isfinite(v) for v in (cx, cy, r)) and r > 0:
            color = kw.pop("color", "#555555")
            fill = bool(it.get("fill", False))
            ax.add_patch(Circle((cx, cy), r, fill=fill, edgecolor=color,
                                facecolor=color if fill else "none",
                                linewidth=float(it.get("width", 0.9)), linestyle=ls, **kw))
    elif kind == "segment":
        x0, y0, x1, y1 = (float(it[k]) for k in ("x0", "y0", "x1", "y1"))
        if all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            ax.plot([x0, x1], [y0, y1], linestyle=ls, linewidth=float(it.get("width", 1.0)),
                    **kw)
    elif kind == "text":
        x, y = float(it["x"]), float(it["y"])
        if math.isfinite(x) and math.isfinite(y):
            coords = it.get("coords", "data")
            kw.pop("label", None)
            ax.annotate(str(it.get("s", "")), (x, y),
                        xycoords="axes fraction" if coords == "axes" else "data",
                        xytext=tuple(it.get("offset", (0, 0))), textcoords="offset points",
                        ha=it.get("ha", "left"), va=it.get("va", "bottom"),
                        fontsize=float(it.get("fontsize", 7.5)), annotation_clip=True,
                        **{k: v for k, v in kw.items() if k in ("color", "gid", "zorder")})
    else:
        raise ValueError(f"unknown figure item type {kind!r}")


def _plain(v: float, _pos: Any = None) -> str:
    """Tick label of a log axis as plain text ("0.1", "20", "1e+04"), never TeX."""
    if not math.isfinite(v) or v <= 0:
        return ""
    return f"{v:g}"


def _log_ticks(axis, length_in: float) -> None:
    """Plain-text labels on a log axis (parse_math is off: no ``$10^{k}$``), with 1-2-5
    labels when there is room for them (three labels per decade need about an inch)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, NullLocator

    lo, hi = axis.get_view_interval()
    decades = math.log10(hi / lo) if lo > 0 and hi > lo else 3.0
    # few ticks: every tick is a set of artists to build and lay out
    if decades * 1.0 <= length_in:
        axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        axis.set_minor_locator(NullLocator())
    else:
        axis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(_plain))
    axis.set_minor_formatter(NullFormatter())


def _limits(lim: Any) -> tuple[float, float] | None:
    if not isinstance(lim, Sequence) or len(lim) != 2:
        return None
    lo, hi = float(lim[0]), float(lim[1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
        return None
    return lo, hi


#: layout constants (inches): margins computed from the spec, no constrained layout (which
#: would lay out the ticks and labels twice more than the drawing does)
_LEFT = 0.82
_RIGHT = 0.2
_TITLE = 0.30
_NO_TITLE = 0.12
_XLABEL = 0.50
_XTICKS = 0.30
_HIDDEN = 0.10
_CHAR = 0.072  # width of one legend character at 8.5 pt, DejaVu Sans, generous
_HANDLE = 0.42  # legend handle + padding
_LEGEND_ROW = 0.2


#: centre of the y label left of the axes, top of the x label below it (inches)
_YLABEL_AT = 0.64
_XLABEL_AT = 0.25


def _axes_width(ax, fig_width: float) -> float:
    return max(ax.get_position().width * fig_width, 0.1)


def _axes_height(ax, fig_height: float) -> float:
    return max(ax.get_position().height * fig_height, 0.1)


def _linear_locator():
    from matplotlib.ticker import MaxNLocator

    # about six ticks: every tick is a set of artists to build and lay out
    return MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10])


def _legend_labels(p: Mapping) -> list[str]:
    out = []
    for it in p.get("items", ()):
        lab = it.get("label")
        if lab and lab not in out:
            out.append(str(lab))
    return out


def _legend_width(labels: Sequence[str]) -> float:
    return (_HANDLE + _CHAR * max(len(s) for s in labels)) if labels else 0.0


def _layout(spec: Mapping, rows: int, cols: int, width: float, height: float) -> tuple[dict,
                                                                                       int]:
    """Gridspec margins (figure fractions) and the figure legend's column count."""
    cells = []
    for i, p in enumerate(spec["panels"]):
        r, c, rs, cs = (list(p.get("cell", (i // cols, i % cols, 1, 1))) + [1, 1])[:4]
        cells.append((r, c, r + rs - 1, c + cs - 1, p))

    def bottom_need(p):
        if p.get("xlabel") and not p.get("hide_xticklabels"):
            return _XLABEL
        return _HIDDEN if p.get("hide_xticklabels") else _XTICKS

    def top_need(p):
        return _TITLE if p.get("title") else _NO_TITLE

    def right_need(p):
        need = _legend_width(_legend_labels(p)) + 0.1 if p.get("legend") == "right" else 0.0
        if any(it.get("colorbar") for it in p.get("items", ())):
            need += 0.95  # colorbar, its ticks and its label
        return need

    top = max([top_need(p) for r0, _, _, _, p in cells if r0 == 0] or [_NO_TITLE])
    bottom = max([bottom_need(p) for _, _, r1, _, p in cells if r1 == rows - 1] or [_XTICKS])
    right = _RIGHT + max([right_need(p) for _, _, _, c1, p in cells if c1 == cols - 1] or [0])
    hgap = (max([bottom_need(p) for _, _, r1, _, p in cells if r1 < rows - 1] or [0.0])
            + max([top_need(p) for r0, _, _, _, p in cells if r0 > 0] or [0.0]))
    wgap = _LEFT + max([right_need(p) for _, _, _, c1, p in cells if c1 < cols - 1] or [0.0])
    ncol = 1
    if spec.get("legend") == "below":
        labels: list[str] = []
        for p in spec["panels"]:
            for s in _legend_labels(p):
                if s not in labels:
                    labels.append(s)
        if labels:
            col_w = _legend_width(labels) + 0.15
            fit = max(1, int((width - 0.4) // col_w))
            ncol = max(1, min(len(labels), fit, int(spec.get("legend_ncol") or 6)))
            nrows = -(-len(labels) // ncol)
            bottom += 0.08 + _LEGEND_ROW * nrows
    elif spec.get("legend") == "right":
        labels = [s for p in spec["panels"] for s in _legend_labels(p)]
        right += _legend_width(labels) + 0.1
    avail_h = max(height - top - bottom - hgap * (rows - 1), 0.3 * height)
    avail_w = max(width - _LEFT - right - wgap * (cols - 1), 0.3 * width)
    ax_h, ax_w = avail_h / rows, avail_w / cols
    gs = {"left": _LEFT / width, "right": 1 - right / width, "bottom": bottom / height,
          "top": 1 - top / height, "hspace": hgap / ax_h if rows > 1 else 0.0,
          "wspace": wgap / ax_w if cols > 1 else 0.0}
    if gs["right"] <= gs["left"] + 0.1:
        gs["right"] = gs["left"] + 0.1
    if gs["top"] <= gs["bottom"] + 0.1:
        gs["top"] = gs["bottom"] + 0.1
    return gs, ncol


def panels(spec: Mapping) -> Any:
    """Draw a declarative figure spec (module docstring) and return the matplotlib figure."""
    _USED.clear()
    rows, cols = (int(v) for v in spec.get("grid", (len(spec["panels"]), 1)))
    width, height = float(spec.get("width", 9.6)), float(spec.get("height", 3.0))
    fig = new_figure(width, height, layout=None)
    margins, ncol = _layout(spec, rows, cols, width, height)
    gs = fig.add_gridspec(rows, cols, height_ratios=spec.get("height_ratios"),
                          width_ratios=spec.get("width_ratios"), **margins)
    axes = []
    for i, p in enumerate(spec["panels"]):
        r, c, rs, cs = (list(p.get("cell", (i // cols, i % cols, 1, 1))) + [1, 1])[:4]
        share = p.get("sharex")
        ax = fig.add_subplot(gs[r:r + rs, c:c + cs],
                             sharex=axes[share] if isinstance(share, int) and
                             0 <= share < len(axes) else None)
        axes.append(ax)
        if p.get("xlog"):
            ax.set_xscale("log")
        if p.get("ylog"):
            ax.set_yscale("log")
        for it in p.get("items", ()):
            _item(ax, it)
        xl, yl = _limits(p.get("xlim")), _limits(p.get("ylim"))
        if p.get("xlog") and xl and xl[0] <= 0:
            xl = None
        if p.get("ylog") and yl and yl[0] <= 0:
            yl = None
        if p.get("equal"):
            # equal aspect: the view box is the data limits (matplotlib widens the shorter
            # side to fill the axes); explicit limits on both axes would be overridden
            if xl and yl:
                from matplotlib.transforms import Bbox

                ax.dataLim.set(Bbox([[xl[0], yl[0]], [xl[1], yl[1]]]))
                ax.set_xmargin(0.0)
                ax.set_ymargin(0.0)
                ax.autoscale(True)
                ax.autoscale_view(tight=True)
            ax.set_aspect("equal", adjustable="datalim")
        else:
            if xl:
                ax.set_xlim(*xl)
            if yl:
                ax.set_ylim(*yl)
        # fixed positions for the title and the axis labels: the margins are fixed (see
        # _layout), and matplotlib's automatic placement measures every tick label again
        if p.get("title"):
            ax.set_title(str(p["title"]), color=p.get("title_color") or "#1d1d1f", pad=4,
                         y=1.0)
        if p.get("xlabel"):
            ax.set_xlabel(str(p["xlabel"]))
            ax.xaxis.set_label_coords(0.5, -_XLABEL_AT / _axes_height(ax, height),
                                      transform=ax.transAxes)
        if p.get("ylabel"):
            ax.set_ylabel(str(p["ylabel"]))
            ax.yaxis.set_label_coords(-_YLABEL_AT / _axes_width(ax, width), 0.5,
                                      transform=ax.transAxes)
        if not p.get("xlog"):
            ax.xaxis.set_major_locator(_linear_locator())
        if not p.get("ylog"):
            ax.yaxis.set_major_locator(_linear_locator())
        if p.get("hide_xticklabels"):
            ax.tick_params(labelbottom=False)
        for axis, logged, length in ((ax.xaxis, p.get("xlog"), _axes_width(ax, width)),
                                     (ax.yaxis, p.get("ylog"), _axes_height(ax, height) / 2)):
            if logged:
                _log_ticks(axis, length)
        if p.get("yticks") is not None:
            ax.set_yticks([float(v) for v in p["yticks"]])
        pos = p.get("legend")
        if pos == "right":
            h, lab = ax.get_legend_handles_labels()
            if h:
                ax.legend(h, lab, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                          borderaxespad=0.0)
        elif pos == "inside":
            h, lab = ax.get_legend_handles_labels()
            if h:
                ax.legend(h, lab, loc=p.get("legend_loc", "best"), frameon=True,
                          framealpha=0.85, edgecolor="#cccccc")
    if spec.get("legend") in ("below", "right"):
        handles, labels, seen = [], [], set()
        for ax in axes:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                if lab not in seen:
                    seen.add(lab)
                    handles.append(h)
                    labels.append(lab)
        if handles:
            if spec["legend"] == "below":
                fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0),
                           ncol=ncol, borderaxespad=0.3)
            else:
                fig.legend(handles, labels, loc="upper right", bbox_to_anchor=(1.0, 1.0),
                           borderaxespad=0.3)
    return fig
