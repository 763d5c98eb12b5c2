"""Dead time split off the ARX model, ZOH-inverse d2c of the delay-free part, and the model at
the controller's sample time (SPEC.md decision A).

References: the ARX impulse response by ``scipy.signal.lfilter`` (the difference equation);
python-control's ``sample_system(..., method="zoh")`` of the true continuous plant, times a
pure ``z^-d`` delay, as an independent sampler; the thesis path's damping ratios as computed
by the main branch before this change (normal-equation fit, same Tustin d2c).
"""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import DesignerWarning
from identification.continuous import delay_free_part, zoh_d2c
from identification.identify import identify
from identification.recording import load_recording, recording_from_arrays
from identification.sampled import SampledModel
from tests.conftest import PLATFORM_DATA

IMPULSE_RTOL = 1e-9  # the brief: round trip at dt_rec to 1e-9
POLE_RTOL = 1e-6  # noise-free data: identified continuous poles vs the true plant
FREQ_RTOL = 1e-6

# a lightly damped second-order plant with a zero (rad/s), D = 0
A_TRUE = np.array([[0.0, 1.0], [-25.0, -2.0]])
B_TRUE = np.array([[0.0], [1.0]])
C_TRUE = np.array([[5.0, 0.5]])
DT = 0.05


def _recording(delay_samples, *, noise=0.0, n=3000, seed=3, feedthrough=0.0):
    """Exact ZOH samples of the true plant with `delay_samples` of dead time (python-control),
    plus equation-error noise (white through 1/A: the ARX model class)."""
    sd = control.sample_system(control.ss(A_TRUE, B_TRUE, C_TRUE, [[feedthrough]]), DT, method="zoh")
    tf = control.tf(sd)
    num, den = np.squeeze(tf.num[0][0]), np.squeeze(tf.den[0][0])
    num = np.concatenate([np.zeros(den.size - num.size), num])  # powers of z^-1
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    ud = np.concatenate([np.zeros(delay_samples), u[: n - delay_samples]])
    y = lfilter(num, den, ud) + lfilter([1.0], den, noise * rng.standard_normal(n))
    return recording_from_arrays(u, y, dt=DT, name=f"plant_d{delay_samples}")


def _identify(rec, **kw):
    """identify(); with nk >= 1 the Tustin model (thesis path) has its known zero at 2/dt."""
    if kw.get("nk", 0) >= 1:
        with pytest.warns(DesignerWarning, match="non-minimum phase.*2/dt"):
            return identify(rec, **kw)
    return identify(rec, **kw)


def _arx_impulse(m, n):
    imp = np.zeros(n)
    imp[0] = 1.0
    return lfilter(m.arx.B_poly, m.arx.A_poly, imp)


@pytest.mark.parametrize("nk", [1, 2, 3, 5])
def test_dead_time_and_exact_round_trip_at_the_recording_rate(nk):
    # ARX with nk >= 1 = ZOH sample delay + (nk - 1) samples of dead time; the ZOH inverse of the
    # delay-free part, sampled again at dt_rec with that dead time, is the ARX (impulse 1e-9).
    rec = _recording(nk - 1, noise=1e-3)
    m = _identify(rec, na=2, nb=2, nk=nk, operating_point="none")
    assert m.delay_samples == nk - 1 and m.dead_time_s == pytest.approx((nk - 1) * DT)
    assert not m.feedthrough
    assert m.delay_free_conversion.method == "zoh_inverse"
    c = m.delay_free
    s = SampledModel.from_continuous(c.A, c.B, c.C, c.D, DT, dead_time_s=m.dead_time_s)
    n = 300
    imp = np.zeros(n)
    imp[0] = 1.0
    h_arx = _arx_impulse(m, n)
    assert_allclose(s.simulate(imp), h_arx, rtol=0, atol=IMPULSE_RTOL * np.max(np.abs(h_arx)))
    # the method is the same thing
    assert_allclose(m.sampled(DT).simulate(imp), h_arx, rtol=0, atol=IMPULSE_RTOL * np.max(np.abs(h_arx)))
    doc = m.to_dict()
    assert doc["delay_samples"] == nk - 1 and doc["dead_time_s"] == pytest.approx((nk - 1) * DT)
    assert doc["delay_free"]["method"] == "zoh_inverse"


def test_feedthrough_reaches_the_sample_one_step_later():
    # nk = 0: the recording sampled after the actuation; the runtime samples before it, so the
    # direct term b1 appears at k = 1: h_s[0] = 0, h_s[1] = h[0] + h[1], h_s[k] = h[k] (k >= 2).
    rec = _recording(0, noise=1e-3, feedthrough=0.7)
    m = _identify(rec, na=2, nb=3, nk=0, operating_point="none")
    assert m.feedthrough and m.delay_samples == 0 and m.dead_time_s == 0.0
    n = 200
    imp = np.zeros(n)
    imp[0] = 1.0
    h = _arx_impulse(m, n)
    ref = h.copy()
    ref[1] += ref[0]
    ref[0] = 0.0
    hs = m.sampled(DT).simulate(imp)
    assert_allclose(hs, ref, rtol=0, atol=IMPULSE_RTOL * np.max(np.abs(h)))
    assert m.delay_free.D[0, 0] == pytest.approx(m.arx.b[0], rel=1e-12)


def test_noise_free_data_give_back_the_true_continuous_plant():
    # exact ARX data: the ZOH inverse recovers the true poles (the Tustin model does not)
    rec = _recording(2, noise=1e-9)
    m = _identify(rec, na=2, nb=2, nk=3, operating_point="none")
    true = np.sort_complex(np.linalg.eigvals(A_TRUE))
    assert_allclose(np.sort_complex(m.delay_free_analysis.poles), true, rtol=POLE_RTOL)
    tustin = np.sort_complex(m.analysis.poles[np.abs(m.analysis.poles.imag) > 0])
    assert np.max(np.abs(tustin - true)) > 1e-3  # Tustin warps them (and adds the delay's poles)


@pytest.mark.parametrize("dt_ctrl", [0.025, 0.01])
def test_sampled_at_the_controller_rate_matches_python_control(dt_ctrl):
    # Independent: python-control's ZOH of the true plant at dt_ctrl, times z^-d for the dead
    # time 2 * DT (a whole number of controller samples), against IdentifiedModel.sampled.
    rec = _recording(2, noise=1e-9)
    m = _identify(rec, na=2, nb=2, nk=3, operating_point="none")
    d = int(round(2 * DT / dt_ctrl))
    ref = control.sample_system(control.ss(A_TRUE, B_TRUE, C_TRUE, [[0.0]]), dt_ctrl, method="zoh")
    ref = control.tf(ref) * control.tf([1.0], [1.0] + [0.0] * d, dt_ctrl)
    s = m.sampled(dt_ctrl)
    assert s.dt == dt_ctrl and s.dead_time_s == pytest.approx(2 * DT)
    w = np.logspace(-1, np.log10(0.9 * np.pi / dt_ctrl), 40)
    g = control.frequency_response(s.transfer_function(), w).complex
    g_ref = control.frequency_response(ref, w).complex
    assert_allclose(g, g_ref, rtol=FREQ_RTOL)


def test_negative_real_pole_falls_back_to_tustin_with_a_warning():
    # y(k) = -0.6 y(k-1) + u(k-1): the pole z = -0.6 has no real logarithm
    rng = np.random.default_rng(1)
    u = rng.standard_normal(2000)
    y = lfilter([0.0, 1.0], [1.0, 0.6], u + 1e-3 * rng.standard_normal(2000))
    rec = recording_from_arrays(u, y, dt=0.1, name="alternating")
    with pytest.warns(DesignerWarning) as rec_w:
        m = identify(rec, na=1, nb=1, nk=1, operating_point="none")
    msgs = [str(w.message) for w in rec_w]
    assert any("negative real axis" in t and "Tustin" in t for t in msgs), msgs
    assert m.delay_free_conversion.method == "tustin"
    assert m.to_dict()["delay_free"]["method"] == "tustin"
    assert m.sampled(0.1).dt == 0.1  # still usable, approximately


def test_zoh_d2c_inverts_python_control_zoh():
    # zoh_d2c(c2d_zoh(G)) = G (python-control's sampler as the independent forward map)
    sys_c = control.ss(A_TRUE, B_TRUE, C_TRUE, [[0.3]])
    sd = control.sample_system(sys_c, DT, method="zoh")
    conv = zoh_d2c(sd)
    assert conv.method == "zoh_inverse" and conv.round_trip_error < 1e-12
    w = np.logspace(-1, 2, 30)
    assert_allclose(control.frequency_response(conv.system, w).complex,
                    control.frequency_response(sys_c, w).complex, rtol=1e-9)


def test_delay_free_part_convention():
    # nk = 4: dead time 3 samples, delay-free part z^-1 B / A; nk = 0: B / A (feedthrough)
    z = np.exp(1j * np.linspace(0.1, 3.0, 7))
    tf, d = delay_free_part([-0.5], [1.0, 0.2], 4, 1.0)
    assert d == 3
    assert_allclose(np.squeeze(tf(z)), (1 / z) * (1 + 0.2 / z) / (1 - 0.5 / z), rtol=1e-12)
    tf0, d0 = delay_free_part([-0.5], [1.0, 0.2], 0, 1.0)
    assert d0 == 0
    assert_allclose(np.squeeze(tf0(z)), (1 + 0.2 / z) / (1 - 0.5 / z), rtol=1e-12)


# Damping of the thesis path (Tustin of the whole ARX, (3, 2, 0)) as computed on main before
# the QR change; the continuous model must not move.
THESIS_DAMPING = {"no_payload": 0.9576238936320252, "symmetric": 0.684922320606693,
                  "asymmetric": 0.07098222176989154}


@pytest.mark.parametrize("name", list(THESIS_DAMPING))
def test_thesis_continuous_path_unchanged(name):
    rec = load_recording(PLATFORM_DATA / f"{name}.csv")
    if name == "asymmetric":
        with pytest.warns(DesignerWarning, match="non-minimum phase"):
            m = identify(rec, na=3, nb=2, nk=0)
    else:
        m = identify(rec, na=3, nb=2, nk=0)
    osc = m.analysis.damping[np.abs(m.analysis.poles.imag) > 0]
    assert_allclose(osc, THESIS_DAMPING[name], rtol=1e-8)
    assert m.to_dict()["continuous"]["method"] == "tustin"
