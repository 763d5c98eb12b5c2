"""Artifact -> figure functions: geometry of the pole regions, markers, missing data."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from numpy.testing import assert_allclose

from reports import figures as F

from .fixtures import TABLE_C1

#: one-decimal SVG coordinates over a >= 100 px ray: angle error below ~1e-3 rad
ANGLE_TOL = 2e-3
#: circumscribed 180-gon: radial excess r (1/cos(pi/180) - 1) ~ 1.5e-4 r
DISK_REL_TOL = 2e-4


def _region_member(z: np.ndarray, region: dict) -> np.ndarray:
    """Closed-form membership of the LMI region (half-plane, disk, damping sector)."""
    ok = np.ones(z.shape, bool)
    if region.get("alpha") is not None:
        ok &= z.real <= -region["alpha"]
    if region.get("disk_radius") is not None:
        ok &= np.abs(z - region.get("disk_center", 0.0)) <= region["disk_radius"]
    if region.get("min_damping") is not None:
        th = math.acos(region["min_damping"])
        ok &= (z.real <= 0) & (np.abs(z.imag) <= -z.real * math.tan(th))
    return ok


def _boundary_distance(z: np.ndarray, region: dict) -> np.ndarray:
    d = np.full(z.shape, np.inf)
    if region.get("alpha") is not None:
        d = np.minimum(d, np.abs(z.real + region["alpha"]))
    if region.get("disk_radius") is not None:
        d = np.minimum(d, np.abs(np.abs(z - region.get("disk_center", 0.0))
                                 - region["disk_radius"]))
    if region.get("min_damping") is not None:
        th = math.acos(region["min_damping"])
        for sgn in (1, -1):
            u = np.exp(1j * (math.pi - sgn * th))  # unit vector of the sector ray
            d = np.minimum(d, np.abs((z * np.conj(u)).imag))
    return d


@pytest.mark.parametrize(
    "region",
    [
        {"alpha": 0.5, "disk_radius": 40.0, "disk_center": 0.0, "min_damping": 0.3},
        {"alpha": 2.0},
        {"disk_radius": 5.0, "disk_center": -6.0},
        {"min_damping": 0.7071},
        {"alpha": 1.0, "min_damping": 0.5},
    ],
)
def test_region_polygon_matches_the_closed_form_region(region):
    rng = np.random.default_rng(3)
    box = (-60.0, 10.0, -45.0, 45.0)
    poly = F.region_polygon(region, box)
    z = rng.uniform(box[0], box[1], 4000) + 1j * rng.uniform(box[2], box[3], 4000)
    inside = MplPath(poly).contains_points(np.c_[z.real, z.imag])
    ref = _region_member(z, region)
    scale = max(abs(v) for v in box)
    far = _boundary_distance(z, region) > DISK_REL_TOL * scale + 1e-9
    assert far.sum() > 3000
    assert np.array_equal(inside[far], ref[far])


def _parse_line(svg: str, cls: str) -> list[tuple[float, float, float, float]]:
    pat = (rf'<line class="{cls}" x1="([-0-9.]+)" y1="([-0-9.]+)" x2="([-0-9.]+)" '
           rf'y2="([-0-9.]+)"')
    return [tuple(float(v) for v in m) for m in re.findall(pat, svg)]


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7071, 0.9])
def test_damping_sector_is_drawn_at_arccos_zeta(full, zeta):
    # reference: the constant-damping ray makes the angle arccos(zeta) with the negative
    # real axis (closed form); the equal-aspect plot preserves angles
    syn = full["synthesis"]
    syn["region"] = {"min_damping": zeta, "alpha": None, "disk_radius": None}
    fig = F.region_figure(syn)
    rays = _parse_line(fig.svg, "region-sector")
    assert len(rays) == 2
    for x1, y1, x2, y2 in rays:
        ang = math.atan2(abs(y2 - y1), -(x2 - x1))
        assert ang == pytest.approx(math.acos(zeta), abs=ANGLE_TOL)


def test_region_figure_draws_every_vertex_and_interior_pole(full):
    syn = full["synthesis"]
    fig = F.region_figure(syn)
    n_vertex = sum(len(v["poles"]) for v in syn["vertices"])
    n_random = len(syn["certification"]["random_points"]["poles"])  # flat [re, im] list
    assert fig.svg.count('class="mk-x"') == n_vertex
    assert fig.svg.count('class="mk-dot"') == n_random
    for v in syn["vertices"]:
        if v["in_region"] is False:
            assert f"{v['label']} (outside)" in fig.svg
    # the disk of radius r is drawn with radius r * (pixels per unit)
    disk = re.search(r'<circle class="region-disk" cx="[-0-9.]+" cy="[-0-9.]+" r="([0-9.]+)"',
                     fig.svg)
    assert disk is not None
    alpha_line = _parse_line(fig.svg, "region-alpha")
    assert len(alpha_line) == 1


def test_alpha_line_and_disk_share_one_scale(full):
    # the disk centred at 0 with radius r touches Re s = -r: with alpha = r both are the
    # same x pixel (independent check of the equal-aspect mapping)
    syn = full["synthesis"]
    syn["region"] = {"alpha": 10.0, "disk_radius": 10.0, "disk_center": 0.0}
    svg = F.region_figure(syn).svg
    cx, _, r = (float(v) for v in re.search(
        r'<circle class="region-disk" cx="([-0-9.]+)" cy="([-0-9.]+)" r="([0-9.]+)"',
        svg).groups())
    (x1, _, x2, _), = _parse_line(svg, "region-alpha")
    assert x1 == x2
    assert x1 == pytest.approx(cx - r, abs=0.1 + 1e-9)


@pytest.mark.parametrize("index", range(len(TABLE_C1)))
def test_pole_zero_map_marks_every_pole_and_zero(full, index):
    m = full["models"]["models"][index]
    fig = F.pole_zero_figure(m, index=index)
    assert fig.svg.count('class="mk-x"') == len(m["continuous"]["poles"])
    assert fig.svg.count('class="mk-o"') == len(m["continuous"]["zeros"])


def test_observer_figure_accepts_vertex_entries_and_pole_lists(full):
    obs = full["synthesis"]["observer"]
    per_vertex = [v["poles"] for v in obs["vertices"]]
    n_random = len(obs["certification"]["random_points"]["poles"])
    fig = F.observer_figure(obs)
    assert fig.svg.count('class="mk-x"') == sum(len(p) for p in per_vertex)
    assert fig.svg.count('class="mk-dot"') == n_random
    for v in obs["vertices"]:
        assert f">{v['label']}</text>" in fig.svg
    # the brief's alternative forms: one pole list per vertex, or one flat list
    nested = {"poles": per_vertex, "region": obs["region"]}
    assert F.observer_figure(nested).svg.count('class="mk-x"') == sum(map(len, per_vertex))
    flat = {"poles": per_vertex[0]}
    assert F.observer_figure(flat).svg.count('class="mk-x"') == len(per_vertex[0])


@pytest.mark.parametrize("two_sided", [True, False])
def test_cross_correlation_uses_its_own_lags(full, two_sided):
    res = full["models"]["models"][0]["residuals"]
    if not two_sided:
        # the brief's form: one-sided cross-correlation on the autocorrelation lags
        res["cross_correlation"] = res["cross_correlation"][25:]
        del res["cross_lags"]
    fig = F.residuals_figure(res, key="r", name="m")
    stems = fig.svg.count("<line x1=")
    assert stems == len(res["autocorrelation"]) + len(res["cross_correlation"])
    lags = res.get("cross_lags", res["lags"])
    assert len(lags) == len(res["cross_correlation"])
    # two-sided lags put a negative tick on the second panel's axis
    assert ('text-anchor="middle">-' in fig.svg) == two_sided


def test_validation_figures_one_per_scenario_with_limits(full):
    val = full["validation"]
    figs = F.validation_figures(val, actuator={"u_min": -10.0, "u_max": 10.0})
    assert [f.key for f in figs] == [f"validation-{i}" for i in range(len(val["scenarios"]))]
    per_scenario = {s["name"]: sum(t["scenario"] == s["name"] for t in val["traces"])
                    for s in val["scenarios"]}
    for f, s in zip(figs, val["scenarios"], strict=True):
        # y and u of every trace plus the disturbance (drawn once)
        assert f.svg.count('class="line"') == 2 * per_scenario[s["name"]] + 1
        assert f.svg.count('class="hline"') >= 2
        for c in val["controllers"]:
            assert f'>{c["name"]}</text>' in f.svg


def test_bode_overlays_every_model(full):
    models = full["models"]["models"]
    fig = F.bode_figure(models)
    assert fig.svg.count('class="line"') == 2 * len(models)


@pytest.mark.parametrize(
    "call",
    [
        lambda: F.recording_figure({}),
        lambda: F.recording_figure({"trace": {"t": [], "u": []}}),
        lambda: F.fit_figure({"trace": None}),
        lambda: F.fit_figure({"validation": None}, validation=True),
        lambda: F.residuals_figure(None, key="r", name="m"),
        lambda: F.residuals_figure({"lags": [0, 1]}, key="r", name="m"),
        lambda: F.pole_zero_figure({"continuous": None}),
        lambda: F.bode_figure([{"bode": None}, {}]),
        lambda: F.region_figure({"vertices": [], "certification": None}),
        lambda: F.region_figure(None),
        lambda: F.observer_figure({"poles": []}),
    ],
)
def test_missing_data_gives_no_figure_instead_of_an_error(call):
    assert call() is None


def test_validation_without_traces_gives_no_figures():
    assert F.validation_figures({"traces": None}) == []
    assert F.validation_figures(None) == []


def test_recording_figure_reads_the_stored_trace(full):
    m = full["models"]["models"][0]
    fig = F.recording_figure(m, index=0)
    assert fig.key == "recording-0"
    assert m["source"]["path"] in fig.caption
    ys = [float(v) for v in re.findall(r"[ML][-0-9.]+ ([-0-9.]+)",
                                       re.search(r'<path class="line" d="([^"]+)"',
                                                 fig.svg).group(1))]
    # 1200 stored samples, decimated to at most 2 points per pixel column of the plot
    assert 100 < len(ys) <= 2 * 760
    assert_allclose(len(m["trace"]["t"]), 1200)


def test_random_points_may_be_grouped_per_point(full):
    # tolerated alternative: one list of poles per random point
    syn = full["synthesis"]
    flat = syn["certification"]["random_points"]["poles"]
    syn["certification"]["random_points"]["poles"] = [flat[k:k + 3]
                                                      for k in range(0, len(flat), 3)]
    assert F.region_figure(syn).svg.count('class="mk-dot"') == len(flat)
