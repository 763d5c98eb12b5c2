"""The SVG plotting layer: data -> pixel maps, ticks, decimation, escaping."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from reports.svg import (
    Panel,
    as_complex_array,
    as_float_array,
    decimate_minmax,
    log_ticks,
    nice_ticks,
    render_svg,
)

#: SVG coordinates are written with one decimal: 0.05 px rounding + float slack
PX_TOL = 0.051


def _circles(svg: str, cls: str) -> np.ndarray:
    pat = rf'<circle class="{cls}" cx="([-0-9.]+)" cy="([-0-9.]+)"'
    return np.array([[float(a), float(b)] for a, b in re.findall(pat, svg)])


@pytest.mark.parametrize(
    ("xlog", "xlim", "ylim", "pt"),
    [
        (False, (0.0, 10.0), (-1.0, 1.0), (2.5, 0.3)),
        (False, (-50.0, 5.0), (100.0, 300.0), (-12.0, 180.0)),
        (True, (0.1, 100.0), (-40.0, 10.0), (3.0, -20.0)),
    ],
)
def test_points_land_on_the_affine_or_log_interpolation_of_the_corners(xlog, xlim, ylim, pt):
    # reference: closed-form linear (or log10) interpolation between the corner pixels
    p = Panel(xlog=xlog, xlim=xlim, ylim=ylim)
    p.points([xlim[0], xlim[1], pt[0]], [ylim[0], ylim[1], pt[1]], marker="o")
    xy = _circles(render_svg([p], key="t"), "mk-o")
    (x0, y0), (x1, y1), (xp, yp) = xy
    fx = ((math.log10(pt[0]) - math.log10(xlim[0])) / (math.log10(xlim[1]) -
                                                       math.log10(xlim[0]))
          if xlog else (pt[0] - xlim[0]) / (xlim[1] - xlim[0]))
    fy = (pt[1] - ylim[0]) / (ylim[1] - ylim[0])
    assert_allclose(xp, x0 + fx * (x1 - x0), atol=2 * PX_TOL)
    assert_allclose(yp, y0 + fy * (y1 - y0), atol=2 * PX_TOL)
    assert y1 < y0  # SVG y grows downwards: larger data values are higher on the page


@pytest.mark.parametrize("shape", [(100.0, 1.0), (1.0, 100.0), (3.0, 2.0)])
def test_equal_aspect_panel_has_the_same_pixels_per_unit_on_both_axes(shape):
    wx, wy = shape
    p = Panel(equal=True)
    p.points([0.0, wx, 0.0], [0.0, 0.0, wy], marker="o")
    (ox, oy), (ax, _), (_, by) = _circles(render_svg([p], key="eq"), "mk-o")
    sx = (ax - ox) / wx
    sy = (oy - by) / wy
    assert_allclose(sx, sy, rtol=1e-2 + 2 * PX_TOL / min(ax - ox, oy - by))


@pytest.mark.parametrize(("lo", "hi"), [(0.0, 1.0), (-3.7, 12.2), (1e-4, 3e-4), (-1e5, 2e5),
                                        (5.0, 5.0), (-0.013, 0.002)])
def test_nice_ticks_are_round_multiples_inside_the_range(lo, hi):
    t = nice_ticks(lo, hi, target=5)
    assert t.size >= 2
    step = t[1] - t[0]
    mant = step / 10 ** math.floor(math.log10(step))
    assert any(math.isclose(mant, m, rel_tol=1e-9) for m in (1.0, 2.0, 5.0, 10.0))
    assert_allclose(np.diff(t), step, rtol=1e-9)
    assert_allclose(t / step, np.round(t / step), atol=1e-9)
    if hi > lo:
        assert t.min() >= lo - 1e-9 * step and t.max() <= hi + 1e-9 * step


def test_log_ticks_are_the_decades_inside_the_range():
    assert_allclose(log_ticks(0.05, 2000.0), [0.1, 1.0, 10.0, 100.0, 1000.0])
    assert log_ticks(-1.0, 10.0).size == 0


def test_minmax_decimation_keeps_the_envelope():
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 10.0, 5000)
    y = np.cumsum(rng.normal(size=x.size))
    xd, yd = decimate_minmax(x, y, 200)
    assert xd.size <= 2 * 200
    assert np.all(np.diff(xd) > 0)
    assert yd.max() == y.max() and yd.min() == y.min()
    # every group's extremes survive: reference computed by slicing the raw data
    edges = np.arange(0, x.size, -(-x.size // 200))
    for a in edges[:: 37]:
        seg = y[a : a + (-(-x.size // 200))]
        assert seg.max() in yd and seg.min() in yd


def test_minmax_decimation_is_identity_on_short_signals_and_keeps_gaps():
    x = np.arange(10.0)
    xd, yd = decimate_minmax(x, x ** 2, 100)
    assert xd is x
    y = np.sin(np.linspace(0, 20, 3000))
    y[1500:1600] = np.nan
    _, yd = decimate_minmax(np.arange(3000.0), y, 100)
    assert np.isnan(yd).sum() >= 1


def test_nonfinite_markers_are_decoded_and_break_lines():
    assert_allclose(as_float_array(["inf", "-inf", 1, None, "junk"]),
                    [np.inf, -np.inf, 1.0, np.nan, np.nan])
    p = Panel()
    p.line([0, 1, 2, 3, 4], [0.0, 1.0, "nan", 2.0, 3.0])
    svg = render_svg([p], key="nan")
    d = re.search(r'<path class="line" d="([^"]+)"', svg).group(1)
    assert d.count("M") == 2 and d.count("L") == 2


def test_complex_lists_accept_pairs_nested_lists_and_reals():
    z = as_complex_array([[[-1.0, 2.0], [-1.0, -2.0]], [[-3.0, 0.0]], 4.0, ["inf", 0], "x"])
    assert_allclose(z, [-1 + 2j, -1 - 2j, -3 + 0j, 4 + 0j])


def test_text_and_ids_are_escaped():
    evil = '<script>alert("x")</script>'
    p = Panel(title=evil, xlabel=evil, ylabel=evil)
    p.line([0, 1], [0, 1], label=evil)
    svg = render_svg([p], key='a"b<c>', title=evil)
    assert "<script" not in svg
    assert "&lt;script&gt;" in svg
    assert 'id="a-b-c-c0"' in svg


def test_long_legends_wrap_below_the_title_instead_of_overlapping():
    p = Panel(title="a rather long panel title that takes space")
    for k in range(8):
        p.line([0, 1], [0, k], label=f"series number {k} with a long name")
    svg = render_svg([p], key="leg", width=500)
    rows = {float(y) for y in re.findall(r'<text class="leg" x="[-0-9.]+" y="([-0-9.]+)"', svg)}
    frame_top = float(re.search(r'<rect class="frame" x="[-0-9.]+" y="([-0-9.]+)"', svg)
                      .group(1))
    title_y = float(re.search(r'<text class="ptitle" x="[-0-9.]+" y="([-0-9.]+)"', svg).group(1))
    assert len(rows) >= 3
    assert max(rows) < frame_top  # every legend row sits above the plot frame
    xs = [float(x) for x in re.findall(r'<text class="leg" x="([-0-9.]+)" y="'
                                       + re.escape(f"{title_y:.1f}") + '"', svg)]
    title_w = 7.0 * len(p.title)
    assert all(x > 64 + title_w for x in xs)  # entries on the title line start after it
