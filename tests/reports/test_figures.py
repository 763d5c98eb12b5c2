"""Artifact -> figure: geometry of regions and margins, what is drawn, missing data.

The figure functions return declarative specs (:mod:`reports.draw`); the tests check the
spec against independent references (closed forms, python-control, scipy) and, where the
drawing itself matters (angles, counts), the SVG that matplotlib emits.
"""

from __future__ import annotations

import math
import re

import control
import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from numpy.testing import assert_allclose
from scipy.signal import chirp

from reports import data as D
from reports import figures as F

from .fixtures import TABLE_C1, full_artifacts, sweep_artifact

#: circumscribed 180-gon: radial excess r (1/cos(pi/180) - 1) ~ 1.5e-4 r
DISK_REL_TOL = 2e-4
#: SVG coordinates are rounded to 0.01 pt; over a >= 100 pt ray the angle error is < 2e-4
ANGLE_TOL = 1e-3


def _items(fig: F.Figure, gid: str | None = None, kind: str | None = None) -> list[dict]:
    out = []
    for p in fig.spec["panels"]:
        for it in p["items"]:
            if (gid is None or it.get("gid") == gid) and (kind is None or it["type"] == kind):
                out.append(it)
    return out


def _group(svg: str, key: str, gid: str) -> str:
    """The SVG of the group matplotlib wrote for the artist with ``gid``."""
    m = re.search(rf'<g id="{re.escape(key)}--{re.escape(gid)}">(.*?)\n\s*</g>\n', svg, re.S)
    assert m, f"no group {gid} in figure {key}"
    return m.group(1)


# ----------------------------------------------------------------------------------------
# regions
# ----------------------------------------------------------------------------------------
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


REGIONS = [
    {"alpha": 0.5, "disk_radius": 40.0, "disk_center": 0.0, "min_damping": 0.3},
    {"alpha": 2.0},
    {"disk_radius": 5.0, "disk_center": -6.0},
    {"min_damping": 0.7071},
    {"alpha": 1.0, "min_damping": 0.5},
]


@pytest.mark.parametrize("region", REGIONS)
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


@pytest.mark.parametrize("region", REGIONS)
def test_z_region_is_the_image_of_the_s_region(region):
    # reference: z = exp(s dt) is one to one on |Im s| < pi/dt; a z point is in the image iff
    # s = log(z)/dt (principal branch) is in the closed-form s region
    dt = 0.02
    curve = D.region_boundary_z(region, dt)
    assert curve is not None and curve.shape[0] > 100
    rng = np.random.default_rng(7)
    z = rng.uniform(-1, 1, 6000) + 1j * rng.uniform(-1, 1, 6000)
    z = z[np.abs(z) > math.exp(-30)]
    inside = MplPath(curve).contains_points(np.c_[z.real, z.imag])
    s = np.log(z) / dt
    ref = _region_member(s, region) & (s.real >= -40 / dt)
    far = _boundary_distance(s, region) > 0.02 / dt
    far &= np.abs(np.abs(s.imag) - math.pi / dt) > 0.02 / dt
    assert far.sum() > 3000
    assert np.mean(inside[far] == ref[far]) > 0.999


def test_decay_region_maps_to_the_exact_disk():
    # SPEC.md decision B: the decay disk |z| < exp(-alpha dt) is exact
    alpha, dt = 3.0, 0.01
    curve = D.region_boundary_z({"alpha": alpha}, dt)
    r = np.hypot(curve[:, 0], curve[:, 1])
    assert r.max() == pytest.approx(math.exp(-alpha * dt), rel=1e-12)
    assert D.region_boundary_z({"alpha": alpha}, 0.0) is None


def test_region_boundary_points_from_the_artifact_are_drawn_as_given():
    art = full_artifacts()
    syn = art["synthesis"]
    pts = [[0.5 * math.cos(t), 0.5 * math.sin(t)] for t in np.linspace(0, 2 * math.pi, 50)]
    syn["region"] = {"plane": "z", "boundary": pts, "alpha": 1.0}
    syn["domain"] = "discrete"
    for v in syn["vertices"]:
        v["poles"] = [[0.3, 0.1], [0.3, -0.1], [0.2, 0.0]]
    fig = F.region_figure(syn, dt=0.01)
    (edge,) = [it for it in _items(fig) if str(it.get("gid", "")).endswith("-edge")]
    assert_allclose(np.c_[edge["x"], edge["y"]], np.array(pts))
    assert fig.spec["panels"][0]["xlabel"] == "Re z"


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7071, 0.9])
def test_damping_sector_is_drawn_at_arccos_zeta(zeta):
    # reference: the constant-damping ray makes the angle arccos(zeta) with the negative
    # real axis (closed form); the equal-aspect plot preserves angles, so the angle holds in
    # the SVG's own coordinates (y down)
    syn = full_artifacts()["synthesis"]
    syn["region"] = {"min_damping": zeta}
    fig = F.region_figure(syn)
    gid = "region-009e73-sector"
    rays = _items(fig, gid)
    assert len(rays) == 2
    for r in rays:
        ang = math.atan2(abs(r["y1"] - r["y0"]), -(r["x1"] - r["x0"]))
        assert ang == pytest.approx(math.acos(zeta), abs=1e-12)
    svg = fig.svg
    paths = re.findall(rf'<g id="lmi-region--{gid}(?:-\d+)?"[^>]*>\s*<path d="M ([-0-9.]+) '
                       r'([-0-9.]+) L ([-0-9.]+) ([-0-9.]+)', svg)
    assert len(paths) == 2
    for x0, y0, x1, y1 in (tuple(map(float, p)) for p in paths):
        ang = math.atan2(abs(y1 - y0), abs(x1 - x0))
        assert ang == pytest.approx(math.acos(zeta), abs=ANGLE_TOL)


def test_region_figure_draws_every_vertex_and_interior_pole(full):
    syn = full["synthesis"]
    fig = F.region_figure(syn)
    svg = fig.svg
    for k, v in enumerate(syn["vertices"]):
        (pts,) = _items(fig, f"poles-{k}")
        assert len(pts["x"]) == len(v["poles"])
        assert _group(svg, "lmi-region", f"poles-{k}").count("<use ") == len(v["poles"])
        if v["in_region"] is False:
            assert pts["label"].endswith("(outside)")
    n_random = len(syn["certification"]["random_points"]["poles"])
    assert _group(svg, "lmi-region", "poles-interior").count("<use ") == n_random


def test_region_view_is_framed_on_the_poles_not_on_the_region():
    # poles around -100 with a disk of radius 400: the view spans the poles and the
    # imaginary axis, not the whole disk
    syn = full_artifacts()["synthesis"]
    syn["region"] = {"alpha": 10.0, "disk_radius": 400.0, "min_damping": 0.7}
    for v in syn["vertices"]:
        v["poles"] = [[-100.0, 20.0], [-100.0, -20.0], [-150.0, 0.0]]
    syn["certification"]["random_points"]["poles"] = [[-120.0, 5.0], [-90.0, -10.0]]
    p = F.region_figure(syn).spec["panels"][0]
    x0, x1 = p["xlim"]
    assert -200 < x0 < -150 and 0 <= x1 < 30  # 0 is 1.5 pole spans away: in view
    assert p["ylim"][1] < 60
    for v in syn["vertices"]:
        v["poles"] = [[-1000.0, 20.0], [-1000.0, -20.0], [-1050.0, 0.0]]
    syn["certification"]["random_points"]["poles"] = []
    x0, x1 = F.region_figure(syn).spec["panels"][0]["xlim"]
    assert x1 < -900  # far from the imaginary axis: the view stays on the poles


def test_observer_figure_accepts_vertex_entries_and_pole_lists(full):
    obs = full["synthesis"]["observer"]
    per_vertex = [v["poles"] for v in obs["vertices"]]
    fig = F.observer_figure(obs)
    assert [len(_items(fig, f"poles-{k}")[0]["x"]) for k in range(3)] == list(map(len,
                                                                                  per_vertex))
    nested = F.observer_figure({"poles": per_vertex, "region": obs["region"]})
    assert sum(len(it["x"]) for it in _items(nested, kind="points")) == sum(map(len, per_vertex))
    flat = F.observer_figure({"poles": per_vertex[0]})
    assert len(_items(flat, "poles-0")[0]["x"]) == len(per_vertex[0])


@pytest.mark.parametrize("index", range(len(TABLE_C1)))
def test_pole_zero_map_marks_every_pole_and_zero(full, index):
    models = full["models"]["models"]
    fig = F.pole_zero_figure(models)
    panel = fig.spec["panels"][index]
    poles = [it for it in panel["items"] if it.get("gid") == "poles"][0]
    zeros = [it for it in panel["items"] if it.get("gid") == "zeros"][0]
    assert len(poles["x"]) == len(models[index]["continuous"]["poles"])
    assert len(zeros["x"]) == len(models[index]["continuous"]["zeros"])


# ----------------------------------------------------------------------------------------
# identification
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("two_sided", [True, False])
def test_residuals_start_at_lag_one_and_cross_correlation_uses_its_own_lags(full, two_sided):
    res = full["models"]["models"][0]["residuals"]
    if not two_sided:
        res["cross_correlation"] = res["cross_correlation"][25:]
        del res["cross_lags"]
    fig = F.residuals_figure(res, key="r", name="m")
    auto = [it for it in _items(fig, kind="stems") if "autocorrelation" in it["gid"]]
    x = np.concatenate([it["x"] for it in auto])
    assert 0 not in x and sorted(x) == list(range(1, len(res["autocorrelation"])))
    cross = [it for it in _items(fig, kind="stems") if "cross" in it["gid"]]
    xc = np.sort(np.concatenate([it["x"] for it in cross]))
    assert_allclose(xc, res.get("cross_lags", res["lags"]))
    # the band is +-bound and the axis is not set by the lag-0 spike
    (band,) = _items(fig, kind="hspan")[:1]
    assert band["hi"] == pytest.approx(res["bound"])
    ylim = fig.spec["panels"][0]["ylim"][1]
    assert ylim < 0.5 * res["autocorrelation"][0]


def test_a_dense_chirp_is_drawn_as_its_envelope_with_the_sweep_below():
    # reference: scipy.signal.chirp, linear from f0 to f1 over T: f(t) = f0 + (f1 - f0) t / T
    dt, T, f0, f1 = 0.05, 300.0, 0.05, 3.0
    t = np.arange(0, T, dt)
    u = 2.0 * chirp(t, f0=f0, t1=T, f1=f1, method="linear")
    model = {"name": "m", "trace": {"t": t.tolist(), "u": u.tolist(), "y": (0.5 * u).tolist()}}
    fig = F.recording_figure(model)
    titles = [p["title"] for p in fig.spec["panels"]]
    assert "envelope" in titles[0] and "sweep" in titles[1]
    (band,) = _items(fig, "signal-u")
    assert band["type"] == "band" and len(band["x"]) <= F.ENVELOPE_BINS
    assert_allclose(np.max(band["hi"]), 2.0, rtol=1e-3)
    (sweep,) = _items(fig, "sweep")
    ref = f0 + (f1 - f0) * np.asarray(sweep["x"]) / T
    mid = (np.asarray(sweep["x"]) > 10) & (np.asarray(sweep["x"]) < T - 10)
    assert_allclose(np.asarray(sweep["y"])[mid], ref[mid], rtol=0.03)


def test_a_slow_recording_is_drawn_as_a_line(full):
    m = full["models"]["models"][0]
    fig = F.recording_figure(m, index=0)
    assert fig.key == "recording-0"
    assert m["source"]["path"] in fig.caption
    (u,) = _items(fig, "signal-u")
    assert u["type"] == "line" and len(u["x"]) == len(m["trace"]["t"])


def test_fit_figure_zooms_on_the_largest_error(full):
    m = full["models"]["models"][2]
    fig = F.fit_figure(m, index=2)
    y, ys = np.array(m["trace"]["y"]), np.array(m["trace"]["y_sim"])
    t = np.array(m["trace"]["t"])
    zoom = fig.spec["panels"][1]["items"][0]
    n = len(zoom["x"])
    start = int(np.searchsorted(t, zoom["x"][0]))
    err = np.abs(y - ys)
    # reference: brute-force the window of n samples with the largest summed |error|
    sums = np.array([err[k:k + n].sum() for k in range(len(t) - n + 1)])
    assert sums[start] == pytest.approx(sums.max())
    vfig = F.fit_figure(m, index=2, validation=True)
    assert vfig.spec["panels"][0]["title"].startswith("input u")


# ----------------------------------------------------------------------------------------
# models against data
# ----------------------------------------------------------------------------------------
def test_model_data_figure_draws_model_band_estimate_and_coherence(full):
    m = full["models"]["models"][1]
    fig = F.model_data_figure(m, index=1)
    est = m["spectral"]
    coh = np.array(est["coherence"])
    hi = _items(fig, "estimate")
    lo = _items(fig, "estimate-low")
    assert len(hi[0]["x"]) == int((coh >= F.COHERENCE_OK).sum())
    assert len(lo[0]["x"]) == int((coh < F.COHERENCE_OK).sum())
    (band,) = _items(fig, "model-band")
    assert_allclose(band["lo"], m["bode"]["mag_db_lo"])
    assert_allclose(band["hi"], m["bode"]["mag_db_hi"])
    # the coherent part of the estimate follows the model it was simulated from
    w = np.array(est["w"])
    good = coh >= 0.9
    model_at = np.interp(np.log(w[good]), np.log(m["bode"]["w"]), m["bode"]["mag_db"])
    assert_allclose(np.array(est["mag_db"])[good], model_at, atol=3.0)
    # each phase point on the branch nearest the model
    ph = np.concatenate([fig.spec["panels"][1]["items"][k]["y"] for k in range(2, 4)
                         if fig.spec["panels"][1]["items"][k]["type"] == "points"])
    assert np.all(np.abs(ph) < 540)


def test_spread_figure_bands_contain_every_model(full):
    models = full["models"]["models"]
    fig = F.spread_figure(models)
    (band,) = _items(fig, "spread-models")
    w = np.asarray(band["x"])
    for m in models:
        mag = np.interp(np.log(w), np.log(m["bode"]["w"]), m["bode"]["mag_db"])
        assert np.all(mag >= np.asarray(band["lo"]) - 1e-9)
        assert np.all(mag <= np.asarray(band["hi"]) + 1e-9)


# ----------------------------------------------------------------------------------------
# responses
# ----------------------------------------------------------------------------------------
def test_one_figure_per_scenario_and_controller_with_every_vertex(full):
    val = full["validation"]
    figs = F.response_figures(val, actuator={"u_min": -5.0, "u_max": 5.0})
    assert len(figs) == len(val["scenarios"]) * len(val["controllers"])
    n_vertex = sum(p["kind"] == "vertex" for p in val["plants"])
    n_interior = len(val["plants"]) - n_vertex
    for f in figs:
        y_lines = [it for it in _items(f) if str(it.get("gid", "")).startswith("y-vertex-")]
        assert len(y_lines) == n_vertex
        (env,) = _items(f, "y-envelope")
        assert f"({n_interior})" in env["label"]
        assert len(_items(f, "u-worst")) == 1 and len(_items(f, "u-envelope")) == 1
        drawn = {it["value"] for it in _items(f, "u-limit")}
        for lim in (-5.0, 5.0):  # each limit drawn, or named when it would squash u
            assert lim in drawn or f"limit {lim:g} off scale" in f.caption
        assert drawn
        svg = f.svg
        for k in range(n_vertex):
            assert f'id="{f.key}--y-vertex-{k}"' in svg
    # limits far beyond the command are named, not drawn (they would squash it)
    far = F.response_figures(val, actuator={"u_min": -100.0, "u_max": 100.0})[0]
    assert _items(far, "u-limit") == []
    assert "limit -100, 100 off scale" in far.caption


def test_envelope_of_the_interior_plants_is_their_min_and_max(full):
    val = full["validation"]
    figs = F.response_figures(val)
    (env,) = _items(figs[0], "y-envelope")
    inter = {p["label"] for p in val["plants"] if p["kind"] == "interior"}
    rows = np.array([t["y"] for t in val["traces"] if t["plant"] in inter
                     and t["controller"] == "LMI" and t["scenario"] == "step"])
    assert_allclose(env["lo"], rows.min(axis=0))
    assert_allclose(env["hi"], rows.max(axis=0))


def test_stored_envelopes_replace_interior_traces(full):
    val = full["validation"]
    inter = {p["label"] for p in val["plants"] if p["kind"] == "interior"}
    val["traces"] = [t for t in val["traces"] if t["plant"] not in inter]
    t = np.linspace(0, 20, 50)
    val["envelopes"] = [{"controller": "LMI", "scenario": "step", "count": 100, "t": t.tolist(),
                         "y_lo": (-np.ones(50)).tolist(), "y_hi": np.ones(50).tolist(),
                         "u_lo": (-2 * np.ones(50)).tolist(), "u_hi": np.ones(50).tolist()}]
    figs = F.response_figures(val)
    envs = _items(figs[0], "y-envelope")
    assert len(envs) == 1 and "(100)" in envs[0]["label"]
    assert _items(figs[1], "y-envelope") == []


def test_a_failing_design_does_not_squash_the_passing_ones(full):
    val = full["validation"]
    for tr in val["traces"]:
        if tr["controller"] == "RFL":
            tr["y"] = (250.0 * np.linspace(0, 1, len(tr["y"]))).tolist()  # the thesis case
    figs = {f.key: f for f in F.response_figures(val)}
    lmi, rfl = figs["response-0-0"], figs["response-0-1"]
    lmi_y = np.array([t["y"] for t in val["traces"] if t["controller"] == "LMI"
                      and t["scenario"] == "step"])
    top = lmi.spec["panels"][0]["ylim"][1]
    assert top < 2 * max(np.abs(lmi_y).max(), 6.0)  # data and its peak-error limit
    assert rfl.spec["panels"][0]["ylim"][1] > 240
    assert "FAIL" in rfl.spec["panels"][0]["title"] and "own y scale" in rfl.caption


def test_passing_designs_of_similar_range_share_one_scale(full):
    val = full["validation"]
    val["verdict"]["RFL"]["pass"] = True
    figs = {f.key: f for f in F.response_figures(val)}
    a, b = figs["response-0-0"].spec["panels"][0], figs["response-0-1"].spec["panels"][0]
    assert a["ylim"] == b["ylim"]
    assert "shared with RFL" in figs["response-0-0"].caption


def test_requirements_are_drawn_as_bands_and_limits(full):
    val = full["validation"]
    figs = F.response_figures(val)
    step = figs[0]
    req = {r["requirement"]: r for r in val["requirements"] if r["scenario"] in (None, "step")}
    (vline,) = _items(step, "req-rejection")
    onset = val["scenarios"][0]["onset_s"]
    assert vline["value"] == pytest.approx(onset + req["rejection_time_s"]["limit"])
    peaks = _items(step, "req-peak_error")
    assert sorted(it["value"] for it in peaks) == [-req["peak_error"]["limit"],
                                                   req["peak_error"]["limit"]]
    (band,) = _items(step, "req-band")
    assert band["hi"][0] == pytest.approx(0.02 * val["scenarios"][0]["amplitude_deg"])
    (over,) = _items(step, "req-overshoot")
    assert over["value"] == pytest.approx(-req["overshoot_percent"]["limit"] / 100 * 5.0)
    sine = figs[2]
    amp = _items(sine, "req-error_amplitude")
    assert {abs(it["value"]) for it in amp} == {1.0}


# ----------------------------------------------------------------------------------------
# robustness
# ----------------------------------------------------------------------------------------
def _loop_artifact(L, w, label="plant"):
    resp = np.squeeze(control.frequency_response(L, w).complex)
    return {"plant": label, "w": w.tolist(), "L_mag_db": (20 * np.log10(np.abs(resp))).tolist(),
            "L_phase_deg": np.degrees(np.unwrap(np.angle(resp))).tolist(),
            "S_mag_db": (-20 * np.log10(np.abs(1 + resp))).tolist(),
            "T_mag_db": (20 * np.log10(np.abs(resp / (1 + resp)))).tolist(),
            "KS_mag_db": (-20 * np.log10(np.abs(1 + resp))).tolist()}


def test_margin_bars_sit_at_the_crossings_python_control_reports():
    # reference: python-control stability_margins of L = 1/(s(s+1)(s+2)) (GM 6 = 15.56 dB at
    # w = sqrt 2, PM 53.4 deg at 0.446 rad/s)
    s = control.tf("s")
    L = 1 / (s * (s + 1) * (s + 2))
    gm, pm, wg, wc = (control.stability_margins(L)[k] for k in (0, 1, 3, 4))
    w = np.logspace(-2, 2, 800)
    freq = [_loop_artifact(L, w)]
    rob = [{"plant": "plant", "gain_margin_db": 20 * math.log10(gm), "phase_margin_deg": pm,
            "disk_margin": 0.5, "delay_margin_s": math.radians(pm) / wc}]
    fig = F.loop_figure("c", 0, freq, rob, kinds={}, vcol={})
    (gbar,) = _items(fig, "gm-0")
    (pbar,) = _items(fig, "pm-0")
    assert gbar["x0"] == pytest.approx(wg, rel=2e-3)
    assert gbar["y0"] == pytest.approx(-20 * math.log10(gm), abs=0.05)
    assert pbar["x0"] == pytest.approx(wc, rel=2e-3)
    assert pbar["y1"] - pbar["y0"] == pytest.approx(pm, abs=0.1)
    texts = [it["s"] for it in _items(fig, kind="text")]
    assert f"GM {20 * math.log10(gm):.3g} dB (plant)" in texts
    assert f"PM {pm:.3g}° (plant)" in texts


@pytest.mark.parametrize("g", [-0.2, -0.5, -0.8])
def test_disk_margin_exclusion_disk_touches_the_nyquist_point(g):
    # reference: python-control disk_margins of the static loop L = g: the Nyquist "curve"
    # is the point g, which lies on the boundary of the exclusion disk of its disk margin
    w = np.logspace(-2, 2, 20)
    alpha = float(control.disk_margins(control.tf([g], [1]), w)[0])
    c, r = F._exclusion_disk(alpha)
    assert c + r == pytest.approx(g, abs=1e-9)
    assert F._exclusion_disk(2.5) is None


def test_robustness_figures_cover_every_vertex_and_the_worst_interior(full):
    val = full["validation"]
    kinds = D.plant_kinds(val)
    for c in ("LMI", "RFL"):
        fr, rb, zp = val["frequency"][c], val["robustness"][c], val["z_poles"][c]
        vcol = F.vertex_colors([p["label"] for p in val["plants"] if p["kind"] == "vertex"])
        loop = F.loop_figure(c, 0, fr, rb, kinds=kinds, vcol=vcol)
        assert len([it for it in _items(loop) if str(it.get("gid", "")).startswith("L-mag-")]) \
            == len(fr)
        sens = F.sensitivity_figure(c, 0, fr, rb, kinds=kinds, vcol=vcol)
        assert [p["title"].split()[0] for p in sens.spec["panels"]] == ["|S|", "|T|", "|KS|"]
        # every curve's peak marked where the stored curve peaks
        for k, e in enumerate(fr):
            (pk,) = _items(sens, f"peak-S_mag_db-{k}")
            assert pk["y"][0] == pytest.approx(max(e["S_mag_db"]))
        nyq = F.nyquist_figure(c, 0, fr, rb, zp, kinds=kinds, vcol=vcol,
                               regions=[(full["synthesis"]["region"], F.REGION, "requested")],
                               dt=0.01)
        zpanel = nyq.spec["panels"][1]
        drawn = sum(len(it["x"]) for it in zpanel["items"]
                    if str(it.get("gid", "")).startswith("poles-"))
        assert drawn == sum(len(e["poles"]) for e in zp)
        worst = min(rb, key=lambda r: r["disk_margin"])
        (disk,) = _items(nyq, "disk-exclusion")
        assert disk["x"] + disk["r"] == pytest.approx(
            -(1 - worst["disk_margin"] / 2) / (1 + worst["disk_margin"] / 2))


# ----------------------------------------------------------------------------------------
# trade-off
# ----------------------------------------------------------------------------------------
def test_pareto_mask_against_brute_force():
    rng = np.random.default_rng(11)
    obj = rng.random((40, 3))
    obj[3] = np.nan
    mask = F.pareto_mask(obj)
    for i in range(40):
        if not np.all(np.isfinite(obj[i])):
            assert not mask[i]
            continue
        dominated = any(np.all(obj[j] <= obj[i]) and np.any(obj[j] < obj[i])
                        for j in range(40) if j != i and np.all(np.isfinite(obj[j])))
        assert mask[i] == (not dominated)


def test_pareto_figure_marks_the_chosen_design_and_skips_infeasible_points(full):
    sweep = sweep_artifact()
    fig = F.pareto_figure(sweep, gains=full["gains"])
    (star,) = _items(fig, "sweep-chosen")[:1]
    chosen = [i for i, p in enumerate(sweep["points"])
              if p["params"] == {"lmi.region.alpha": 0.5, "lmi.objective.hinf_weight": 1.0}][0]
    assert star["x"][0] == pytest.approx(sweep["points"][chosen]["worst"]["control_tv"])
    # the sweep shows the deployed loop's H∞ (user units), and says so
    assert star["y"][0] == pytest.approx(sweep["points"][chosen]["bounds"]["deployed"]["hinf"])
    assert "deployed loop" in fig.spec["panels"][0]["ylabel"]
    drawn = sum(len(it["x"]) for it in fig.spec["panels"][0]["items"]
                if it.get("gid") in ("sweep-pass", "sweep-fail", "sweep-unknown"))
    feasible = sum(p["status"] == "certified" for p in sweep["points"])
    assert drawn == feasible
    sweep["chosen"] = 0
    (star,) = _items(F.pareto_figure(sweep), "sweep-chosen")[:1]
    assert star["label"] == "chosen design (#1)"


# ----------------------------------------------------------------------------------------
# missing data
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call",
    [
        lambda: F.recording_figure({}),
        lambda: F.recording_figure({"trace": {"t": [], "u": []}}),
        lambda: F.fit_figure({"trace": None}),
        lambda: F.fit_figure({"validation": None}, validation=True),
        lambda: F.residuals_figure(None, key="r", name="m"),
        lambda: F.residuals_figure({"lags": [0, 1]}, key="r", name="m"),
        lambda: F.pole_zero_figure([{"continuous": None}]),
        lambda: F.bode_figure([{"bode": None}, {}]),
        lambda: F.model_data_figure({"bode": {"w": [1, 2], "mag_db": [0, 0]}}),
        lambda: F.spread_figure([{"spectral": None}]),
        lambda: F.region_figure({"vertices": [], "certification": None}),
        lambda: F.region_figure(None),
        lambda: F.observer_figure({"poles": []}),
        lambda: F.loop_figure("c", 0, [{"plant": "p", "w": []}], [], kinds={}, vcol={}),
        lambda: F.sensitivity_figure("c", 0, [{"plant": "p"}], [], kinds={}, vcol={}),
        lambda: F.nyquist_figure("c", 0, [], [], [], kinds={}, vcol={}, regions=[], dt=None),
        lambda: F.pareto_figure({"points": []}),
        lambda: F.pareto_figure(None),
    ],
)
def test_missing_data_gives_no_figure_instead_of_an_error(call):
    assert call() is None


def test_validation_without_traces_gives_no_figures():
    assert F.response_figures({"traces": None}) == []
    assert F.response_figures(None) == []


def test_random_points_may_be_grouped_per_point(full):
    syn = full["synthesis"]
    flat = syn["certification"]["random_points"]["poles"]
    syn["certification"]["random_points"]["poles"] = [flat[k:k + 3]
                                                      for k in range(0, len(flat), 3)]
    (pts,) = _items(F.region_figure(syn), "poles-interior")
    assert len(pts["x"]) == len(flat)
