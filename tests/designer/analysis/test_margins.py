"""Classical margins of a sampled loop against closed forms and python-control.

References:
* first-order plant ``G = b/(z − a)`` under ``u = −k y`` (``L = g/(z − a)``, ``g = k b``):
  phase crossover at z = −1 with ``GM = (1 + a)/g``; gain crossover at
  ``cos θ = (1 + a² − g²)/(2a)`` with ``PM = 180° − ∠(e^{jθ} − a)``; ``S − ½ = (z − a − g) /
  (2 (z − a + g))`` is a ratio of distances to two real points, extremal at z = ±1, so
  ``α = 2 / max(|1 − a − g|/|1 − a + g|, |1 + a + g|/|1 + a − g|)``; ``|S|``, ``|T|`` likewise;
* discrete integrator ``G = dt/(z − 1)`` under ``u = −k y`` (``c = k dt``): ``|L| = c /
  (2 sin(θ/2))`` so ``θ_c = 2 arcsin(c/2)``, ``∠L = −90° − θ/2`` so ``PM = 90° − θ_c/2``,
  ``GM = 2/c``; ``|S − ½|`` is maximal at z = −1: ``α = 2 (2 − c)/(2 + c)``;
* python-control 0.10: ``stability_margins`` (polynomial method), ``disk_margins`` on a dense
  grid (an upper bound of α), ``frequency_response`` of ``feedback(1, L)`` etc. on a dense grid
  (lower bounds of the peaks);
* the largest extra input delay in samples by the closed-loop poles of
  ``feedback(1, L z^{-d})`` computed with python-control.
"""

import json

import control
import numpy as np
import pytest

from designer.analysis.margins import loop_margins, loop_matrices
from designer.artifacts import to_jsonable
from identification.errors import DimensionError
from identification.sampled import SampledModel

CLOSED_FORM_RTOL = 1e-9
#: Our disk margin is a lower bound (verified H∞ of S − ½): at most this below the closed form.
DISK_RTOL = 1e-8
PC_RTOL = 1e-6  # python-control's polynomial roots


def _gain_controller(k):
    return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[k]])


def _pc_loop(plant, controller, dt):
    """L = −K G with python-control (independent of loop_matrices)."""
    G = control.ss(*plant, np.zeros((1, 1)), dt)
    Ac, Bc, Cc, Dc = controller
    K = control.ss(Ac, Bc, Cc, Dc, dt) if np.size(Ac) else control.ss([], [], [], Dc, dt)
    return -control.series(G, K)


def _delay_stable(L, d, dt):
    Ld = L * control.tf([1], [1] + [0] * d, dt) if d else L
    cl = control.feedback(1, Ld)
    return np.max(np.abs(control.poles(cl))) < 1


@pytest.mark.parametrize(("a", "b", "k"), [(0.8, 0.5, 0.6), (0.95, 0.1, 3.0), (0.3, 1.0, 1.0),
                                           (0.5, -0.4, -2.0)])
def test_first_order_gain_loop_closed_forms(a, b, k):
    dt = 0.01
    r = loop_margins(([[a]], [[b]], [[1.0]]), _gain_controller(-k), dt)
    g = k * b
    assert r.closed_loop_stable
    np.testing.assert_allclose(r.gain_margin_db, 20 * np.log10((1 + a) / g), rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.phase_crossover_w, np.pi / dt, rtol=CLOSED_FORM_RTOL)
    th = np.arccos((1 + a * a - g * g) / (2 * a))
    pm = 180.0 - np.degrees(np.angle(np.exp(1j * th) - a))
    np.testing.assert_allclose(r.phase_margin_deg, pm, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.gain_crossover_w, th / dt, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.delay_margin_s, np.radians(pm) / (th / dt), rtol=CLOSED_FORM_RTOL)
    alpha = 2 / max(abs(1 - a - g) / abs(1 - a + g), abs(1 + a + g) / abs(1 + a - g))
    assert alpha * (1 - DISK_RTOL) <= r.disk_margin <= alpha
    peak_S = max(abs(1 - a) / abs(1 - a + g), abs(1 + a) / abs(1 + a - g))
    peak_T = abs(g) / (1 - abs(a - g))
    for val, ref in ((r.peak_S, peak_S), (r.peak_T, peak_T), (r.peak_KS, abs(k) * peak_S)):
        assert ref <= val <= ref * (1 + 1e-8)
    np.testing.assert_allclose(r.z_poles, [a - g], rtol=1e-12)
    # whole samples of extra delay: stable at the reported d, unstable at d + 1
    L = _pc_loop(([[a]], [[b]], [[1.0]]), _gain_controller(-k), dt)
    d = int(r.delay_margin_samples)
    assert _delay_stable(L, d, dt) and not _delay_stable(L, d + 1, dt)


@pytest.mark.parametrize(("k", "dt"), [(1.0, 0.01), (20.0, 0.01), (150.0, 0.01), (3.0, 0.2)])
def test_integrator_loop_known_crossover_and_margins(k, dt):
    r = loop_margins(([[1.0]], [[dt]], [[1.0]]), _gain_controller(-k), dt)
    c = k * dt
    th = 2 * np.arcsin(c / 2)
    np.testing.assert_allclose(r.gain_crossover_w, th / dt, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.phase_margin_deg, 90.0 - np.degrees(th) / 2, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.gain_margin_db, 20 * np.log10(2 / c), rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(r.delay_margin_s, (np.pi / 2 - th / 2) / (th / dt), rtol=CLOSED_FORM_RTOL)
    alpha = 2 * (2 - c) / (2 + c)
    assert alpha * (1 - DISK_RTOL) <= r.disk_margin <= alpha
    # closed-form disk-based gain margin of a skew-0 disk (python-control's formula)
    np.testing.assert_allclose(r.disk_gain_margin_db, 20 * np.log10((1 + alpha / 2) / (1 - alpha / 2)),
                               rtol=1e-7)
    L = _pc_loop(([[1.0]], [[dt]], [[1.0]]), _gain_controller(-k), dt)
    d = int(r.delay_margin_samples)
    assert _delay_stable(L, d, dt) and not _delay_stable(L, d + 1, dt)


def test_sign_convention_is_the_loop_actually_closed():
    dt = 0.05
    plant = ([[0.9, 0.2], [0.0, 0.7]], [[0.0], [1.0]], [[1.0, 0.0]])
    ctrl = ([[0.5]], [[1.0]], [[-0.3]], [[-0.8]])  # u = K(z) y with a negative DC gain: negative feedback
    r = loop_margins(plant, ctrl, dt)
    # the same loop written with both signs flipped is the same loop
    flipped = loop_margins((plant[0], -np.asarray(plant[1]), plant[2]),
                           (ctrl[0], ctrl[1], -np.asarray(ctrl[2]), -np.asarray(ctrl[3])), dt)
    for key in ("gain_margin_db", "phase_margin_deg", "disk_margin", "delay_margin_s", "peak_S", "peak_T"):
        np.testing.assert_allclose(getattr(flipped, key), getattr(r, key), rtol=1e-9)
    # the closed-loop poles are those of u = K(z) y closed around the plant (python-control:
    # positive feedback of K and G, i.e. feedback(G, K, sign=+1))
    G = control.ss(*plant, 0, dt)
    K = control.ss(*ctrl, dt)
    cl = control.feedback(G, K, sign=1)
    np.testing.assert_allclose(np.sort_complex(r.z_poles), np.sort_complex(control.poles(cl)), atol=1e-10)
    # the curves as the user computes them with python-control: L = −K G, S = 1 / (1 − K G), …
    w = r.frequency.w
    assert w[-1] == pytest.approx(np.pi / dt) and len(w) >= 200
    Lpc = -K * G
    Spc = control.feedback(1, Lpc)
    for key, sys in (("L", Lpc), ("S", Spc), ("T", 1 - Spc), ("KS", K * Spc)):
        ref = np.asarray(control.frequency_response(sys, w).complex).reshape(-1)
        np.testing.assert_allclose(getattr(r.frequency, f"{key}_mag_db"), 20 * np.log10(np.abs(ref)),
                                   atol=1e-9, err_msg=key)
        phase = getattr(r.frequency, f"{key}_phase_deg")
        np.testing.assert_allclose(np.exp(1j * np.radians(phase)), ref / np.abs(ref), atol=1e-9, err_msg=key)
        assert np.all(np.abs(np.diff(phase)) < 180.0)  # unwrapped
    # the opposite sign is a different loop: positive feedback here is unstable
    bad = loop_margins(plant, (ctrl[0], ctrl[1], -np.asarray(ctrl[2]), -np.asarray(ctrl[3])), dt)
    assert not bad.closed_loop_stable
    assert bad.disk_margin == 0.0 and bad.gain_margin_db == 0.0 and bad.peak_S == np.inf


def _random_loop(rng, dt):
    """A lightly damped second-order plant (ZOH) with a lead-lag controller, closed-loop stable
    with interior crossovers."""
    while True:
        wn, z = rng.uniform(2, 20), rng.uniform(0.05, 0.5)
        Gc = control.ss(control.tf([wn * wn], [1, 2 * z * wn, wn * wn]))
        G = control.c2d(Gc, dt, "zoh")
        zc, pc = rng.uniform(0.5, 0.95), rng.uniform(0.0, 0.6)
        kc = -rng.uniform(0.2, 3.0)
        K = control.ss(control.tf([kc, -kc * zc], [1, -pc], dt))
        plant = (G.A, G.B, G.C)
        ctrl = (K.A, K.B, K.C, K.D)
        r = loop_margins(plant, ctrl, dt, curves=False)
        if r.closed_loop_stable and np.isfinite(r.gain_margin_db) and np.isfinite(r.phase_margin_deg) \
                and 0 < r.phase_crossover_w < 0.99 * np.pi / dt:
            return plant, ctrl, r


@pytest.mark.parametrize("seed", range(6))
def test_margins_agree_with_python_control(seed):
    dt = 0.01
    rng = np.random.default_rng(seed)
    plant, ctrl, r = _random_loop(rng, dt)
    L = _pc_loop(plant, ctrl, dt)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(L), method="poly")
    np.testing.assert_allclose(r.gain_margin_db, 20 * np.log10(gm), rtol=PC_RTOL)
    np.testing.assert_allclose(r.phase_margin_deg, pm, rtol=PC_RTOL)
    np.testing.assert_allclose(r.phase_crossover_w, wpc, rtol=PC_RTOL)
    np.testing.assert_allclose(r.gain_crossover_w, wgc, rtol=PC_RTOL)
    _, pms, _, _, wgcs, _ = control.stability_margins(control.tf(L), returnall=True, method="poly")
    tau = min(np.radians(np.remainder(p, 360)) / w for p, w in zip(pms, wgcs, strict=True))
    np.testing.assert_allclose(r.delay_margin_s, tau, rtol=PC_RTOL)
    w = np.linspace(1e-3, np.pi / dt, 10_000)
    dm, dgm, dpm = control.disk_margins(L, w, skew=0.0)
    assert dm * (1 - 1e-4) <= r.disk_margin <= dm * (1 + 1e-12)  # ours: verified lower bound
    np.testing.assert_allclose(r.disk_gain_margin_db, dgm, rtol=1e-3)
    np.testing.assert_allclose(r.disk_phase_margin_deg, dpm, rtol=1e-3)
    S = control.feedback(1, L)
    K = control.ss(*ctrl, dt)
    for key, sys in (("peak_S", S), ("peak_T", 1 - S), ("peak_KS", K * S)):
        grid_max = np.abs(np.asarray(control.frequency_response(sys, w).complex)).max()
        assert grid_max <= getattr(r, key) <= grid_max * (1 + 1e-4), key


def test_dead_time_lowers_the_delay_margin_by_exactly_the_dead_time():
    dt = 0.01
    A, B, C, D = [[0.0, 1.0], [-25.0, -2.0]], [[0.0], [25.0]], [[1.0, 0.0]], [[0.0]]
    ctrl = ([[0.6]], [[1.0]], [[-0.2]], [[-0.4]])
    base = loop_margins(SampledModel.from_continuous(A, B, C, D, dt), ctrl, dt, label="no dead time")
    late = loop_margins(SampledModel.from_continuous(A, B, C, D, dt, dead_time_s=2 * dt), ctrl, dt)
    assert base.closed_loop_stable and late.closed_loop_stable
    assert base.plant == "no dead time"
    # |L| is unchanged, the phase at each crossover drops by ω · 2 dt
    np.testing.assert_allclose(late.gain_crossovers_w, base.gain_crossovers_w, rtol=1e-9)
    np.testing.assert_allclose(late.delay_margin_s, base.delay_margin_s - 2 * dt, rtol=1e-9)
    assert late.delay_margin_samples == base.delay_margin_samples - 2


def test_results_are_json_ready_with_the_artifact_keys():
    r = loop_margins(([[1.0]], [[0.01]], [[1.0]]), _gain_controller(-5.0), 0.01, label="vertex 1")
    doc = json.loads(json.dumps(to_jsonable(r.to_dict()), allow_nan=False))
    row = r.robustness_row()
    for key in ("plant", "gain_margin_db", "phase_margin_deg", "disk_margin", "delay_margin_s",
                "peak_S", "peak_T", "peak_KS"):
        assert key in row and key in doc
    f = r.frequency_row()
    assert set(f) >= {"plant", "w", "L_mag_db", "L_phase_deg", "S_mag_db", "T_mag_db", "KS_mag_db"}
    assert len(f["w"]) >= 200 and f["w"][-1] == pytest.approx(np.pi / 0.01)
    assert r.z_poles_row()["poles"] == [[pytest.approx(0.95), 0.0]]
    # a loop that never reaches |L| = 1 has no gain crossover: infinite phase and delay margins
    small = loop_margins(([[0.5]], [[0.1]], [[1.0]]), _gain_controller(-1.0), 0.01)
    assert small.phase_margin_deg == np.inf and small.delay_margin_s == np.inf
    assert small.delay_margin_samples == np.inf
    assert json.dumps(to_jsonable(small.to_dict()), allow_nan=False)


def test_loop_matrices_and_input_checks():
    plant = ([[0.9]], [[0.1]], [[1.0]])
    ctrl = ([[0.2]], [[1.0]], [[0.5]], [[-2.0]])
    m = loop_matrices(plant, ctrl)
    # S + T = 1 at any point
    z = np.exp(0.3j)
    def ev(s):
        A, B, C, D = (np.atleast_2d(x) for x in s)
        return (C @ np.linalg.solve(z * np.eye(len(A)) - A, B) + D)[0, 0]
    assert ev(m["S"]) + ev(m["T"]) == pytest.approx(1.0)
    with pytest.raises(DimensionError, match="strictly proper"):
        loop_margins(([[0.9]], [[0.1]], [[1.0]], [[0.3]]), ctrl, 0.01)
    with pytest.raises(DimensionError, match="discrete at dt"):
        loop_margins(plant, control.ss(*ctrl, 0.02), 0.01)
    with pytest.raises(DimensionError, match="SISO"):
        loop_margins(plant, (ctrl[0], [[1.0, 1.0]], ctrl[2], [[1.0, 2.0]]), 0.01)
