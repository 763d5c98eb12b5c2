"""Bounds named for what they bound (issue 15.7): ``bounds.synthesis`` (the state feedback on
the polytope, normalized units) and ``bounds.deployed`` (the deployed sampled loop, worst
vertex, user units), in gains.json, synthesis.json, sweep.json, the console and the report.

References: the deployed loop's norms against python-control (``feedback`` of the plant and
the controller as python-control builds them, an independent closed loop): H∞ against the
peak of its frequency response on a dense grid (a lower bound of ours, ours verified from
above), H2 against the discrete Lyapunov equation (``scipy.linalg.solve_discrete_lyapunov``).
"""

import control
import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from designer.artifacts import named_bounds
from designer.control import deploy
from designer.pipeline import DEPLOYED_CHANNEL, _deployed_bounds
from designer.summary import design_summary_lines
from identification.sampled import SampledModel
from reports import data as D

#: Our H∞ is a verified upper bound within this of the peak on a 3000-point log grid (a lower bound).
GRID_RTOL = 1e-3
H2_RTOL = 1e-9


def _plants(dt):
    out = []
    for lab, (a, b) in (("light", (-2.0, 3.0)), ("heavy", (-1.0, 1.5))):
        m = SampledModel.from_continuous([[a]], [[b]], [[1.0]], [[0.0]], dt, dead_time_s=0.4 * dt, label=lab)
        out.append((lab, m))
    return out


def _section(m, dt):
    # observer-based controller on the nominal model with an error integrator
    aug = m.augmented()[0].shape[0]
    return deploy.discrete_controller(m, [[0.4]], np.array([[-2.0] + [-0.3] * (aug - 1)]), Kq=-1.5)


def test_deployed_bounds_are_the_worst_vertex_norms_of_the_deployed_loop():
    dt = 0.05
    plants = _plants(dt)
    sec = _section(plants[0][1], dt)
    got = _deployed_bounds(sec, [(lab, m.augmented()) for lab, m in plants], dt, scales=(4.0, 0.5))
    assert got["channel"] == DEPLOYED_CHANNEL
    Ac, By, _Br, Cc, Dy = deploy.controller_state_space(sec, dt)
    K = control.ss(Ac, By, Cc, Dy, dt)
    w = np.logspace(-3, np.log10(np.pi / dt), 3000)
    ref = {}
    for lab, m in plants:
        G = control.ss(*m.augmented(), np.zeros((1, 1)), dt)
        T = control.feedback(G, K, sign=1)  # u = K y closed around G: d_in -> y (= e at r = 0)
        peak = float(np.abs(np.asarray(control.frequency_response(T, w).complex)).max())
        P = solve_discrete_lyapunov(T.A, T.B @ T.B.T)
        h2 = float(np.sqrt((T.C @ P @ T.C.T + T.D @ T.D.T)[0, 0]))
        row = next(r for r in got["vertices"] if r["plant"] == lab)
        assert peak <= row["hinf"] <= peak * (1 + GRID_RTOL), lab
        np.testing.assert_allclose(row["h2"], h2, rtol=H2_RTOL)
        ref[lab] = (row["hinf"], h2)
    worst_h = max(ref, key=lambda k: ref[k][0])
    worst_2 = max(ref, key=lambda k: ref[k][1])
    assert got["hinf"] == ref[worst_h][0] and got["hinf_plant"] == worst_h
    assert got["h2"] == pytest.approx(ref[worst_2][1], rel=H2_RTOL) and got["h2_plant"] == worst_2
    # in the synthesis's normalized units (u_n = du / 4, y_n = dy / 0.5): 8 times the user-unit norms
    assert got["normalized"]["hinf"] == pytest.approx(8.0 * got["hinf"], rel=1e-12)
    assert got["normalized"]["h2"] == pytest.approx(8.0 * got["h2"], rel=1e-12)


def test_no_deployed_controller_gives_empty_deployed_bounds():
    got = _deployed_bounds(None, [], 0.1)
    assert got["hinf"] is None and got["h2"] is None and got["vertices"] == []


@pytest.mark.parametrize("reader", [named_bounds, D.named_bounds])
def test_old_files_read_their_flat_bounds_as_the_synthesis_bounds(reader):
    syn, dep = reader({"hinf": 0.42, "h2": 5.4})
    assert dict(syn) == {"hinf": 0.42, "h2": 5.4} and not dep
    syn, dep = reader({"synthesis": {"hinf": 0.42, "h2": 5.4}, "deployed": {"hinf": 0.23, "h2": 0.9}})
    assert syn["hinf"] == 0.42 and dep["hinf"] == 0.23
    assert tuple(map(dict, reader(None))) == ({}, {})


def _gains(bounds):
    return {"units": {"input": "V", "output": "deg"},
            "lmi": {"status": "certified", "domain": "discrete", "bounds": bounds,
                    "stages": {"synthesis": "certified", "observer": "certified", "deployed_loop": "proved"}},
            "rfl": {"relative_degree": 1, "b0": -0.6, "k": [0.8]}}


def test_console_names_each_bound_for_what_it_bounds():
    lines = design_summary_lines(_gains({"synthesis": {"hinf": 0.4269, "h2": 5.428},
                                         "deployed": {"hinf": 0.2341, "h2": 0.8712, "hinf_plant": "symmetric",
                                                      "h2_plant": "asymmetric",
                                                      "normalized": {"hinf": 0.5243, "h2": 1.951}}}), {})
    assert lines[0] == "LMI (discrete): CERTIFIED"  # no unnamed bound on the status line
    (dep,) = [ln for ln in lines if "deployed loop (" in ln]
    (syn,) = [ln for ln in lines if "synthesis bounds" in ln]
    assert "H-inf 0.2341 on 'symmetric'" in dep and "H2 0.8712 on 'asymmetric'" in dep
    assert "deg per V" in dep and "worst vertex" in dep
    assert "(normalized units: H-inf 0.5243, H2 1.951)" in dep
    assert "H-inf 0.4269" in syn and "normalized units" in syn and "state feedback" in syn
    old = design_summary_lines(_gains({"hinf": 0.4269, "h2": 5.428}), {})
    assert any("synthesis bounds" in ln and "0.4269" in ln for ln in old)
    assert not any("deployed loop (" in ln for ln in old)
