"""The rig-like plant families (sensor noise, closed loop, quantization, mixed sample times).

``data/families/{conveyor, level_tank, air_heater, mixed_rates}`` carry the noise that real rigs
give (white sensor noise and quantization of the reading, no equation error). These tests check
that each committed ``truth.json`` is the physics it claims and that the recordings hold exactly
the documented noise, loop and sample times.

References (none of them is the project's package code, nor the generators' ARX code):
- the physical parameters of each truth entry, turned into num/den here by their formula;
- a fine-grid ODE integration (scipy ``solve_ivp``, DOP853, observable canonical realization) of
  the continuous plant with its input dead time, against the committed exact ARX form
  ``sampled_at_recording_dt`` (and, for ``mixed_rates``, ``sampled_at_controller_dt``);
- ``tests/families/truth.py`` (state-space, Van Loan matrix exponential, delay buffer) for the
  noise-free response of the recorded input: the residual is the sensor noise, whose standard
  deviation, whiteness and independence of the input are known;
- the operator's documented P law (``recording_loop``) re-applied to the logged y and r;
- the reference PI(D) of each README replayed against the true plant (figures in the README).
"""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from scipy.signal import lfilter

from tests.families.test_truth import _ode_reference, _reference_pid_step  # shared references
from tests.families.truth import (
    FAMILIES,
    RIG_NAMES,
    arx_polynomials,
    load_family,
    recording_columns,
)

CASES = [(f, n) for f in RIG_NAMES for n in load_family(f)]
RECORDING_CASES = [(f, n, k) for f, n in CASES for k in ("estimation", "validation")]
OPEN_LOOP = ("conveyor", "air_heater", "mixed_rates")

ARX_AGREEMENT = 1e-7  # committed ARX form vs ODE, relative to the output's peak deviation
TRUTH_RTOL = 1e-9  # committed JSON floats carry 12 significant digits
NOISE_STD_RATIO = (0.9, 1.1)  # realised / documented sensor-noise std (the brief's 10 %)
WHITE_Z = 4.5  # |sqrt(N) * correlation| of white noise at one lag: N(0, 1), 30-40 lags tested
EXCITATION_ATOL = 1e-4  # reconstructed dither vs its formula (u logged to 7 digits: <= 5e-6)
EQUATION_ERROR_LAG1 = 0.5  # lag-1 autocorrelation an equation-error residual 1/A(q) e would exceed


def _recording(family, name, kind):
    p = load_family(family)[name]
    t, u, y = p.recording(kind)
    return p, t, u, y


def _response(p, u, dead_time_s=None):
    """Noise-free y (absolute) for the absolute input u: truth.py's exact sampled form, filtered
    (``truth.simulate`` steps the same model sample by sample, ``test_truth.py`` checks it against an
    ODE integration; here the committed and truth.py's ARX forms are checked against one too)."""
    if dead_time_s is not None:
        p = dataclasses.replace(p, dead_time_s=dead_time_s)
    a, b = arx_polynomials(p, p.recording_dt)
    return p.y0 + lfilter(b, a, np.asarray(u, float) - p.u0)


def _predicted_noise_std(p):
    """Std of white sensor noise plus an (independent, uniform) rounding error of the quantum."""
    nz = p.noise
    return np.sqrt(nz["sensor_std"] ** 2 + nz["quantum"] ** 2 / 12)


def _z_scores(a, b, lags):
    """sqrt(N) * correlation of a[k] with b[k - lag] (N(0, 1) each when independent)."""
    n = a.size
    return np.array([np.sqrt(n - lag) * np.corrcoef(a[lag:], b[: n - lag])[0, 1] for lag in lags])


# ----------------------------------------------------------------------------------------------
# configs and truth entries
# ----------------------------------------------------------------------------------------------
# (test_config_holds_only_what_a_user_gives: test_truth.py, over every family)


def _physics(family, p):
    """num, den from the physical parameters (the formulas of each README)."""
    ph = p.raw["physical"]
    if family == "conveyor":
        wn, z = ph["wn_rad_s"], ph["zeta"]
        return [ph["K_m_s_per_V"] * wn**2], np.polymul([ph["tau_m_s"], 1], [1, 2 * z * wn, wn**2])
    if family == "level_tank":
        k_i = ph["pump_flow_m3_s_at_100_percent"] / (100 * ph["area_m2"])
        return [k_i], np.polymul([ph["pump_lag_s"], 1], [1, 0])
    if family == "air_heater":
        return [ph["K_degC_per_V"]], np.polymul([ph["tau1_s"], 1], [ph["tau2_s"], 1])
    return [ph["K_rad_s_per_V"]], np.polymul([ph["tau_m_s"], 1], [ph["tau_e_s"], 1])


@pytest.mark.parametrize(("family", "name"), CASES)
def test_truth_entry_is_the_stated_physics(family, name):
    p = load_family(family)[name]
    raw, ph = p.raw, p.raw["physical"]
    num, den = _physics(family, p)
    np.testing.assert_allclose(p.num, num, rtol=TRUTH_RTOL)
    np.testing.assert_allclose(p.den, den, rtol=TRUTH_RTOL)
    poles = np.roots(den)
    listed = np.array([complex(*q["pole"]) for q in raw["poles"]])
    upper = poles[poles.imag >= -1e-12]
    np.testing.assert_allclose(np.sort_complex(listed), np.sort_complex(upper), rtol=1e-9, atol=1e-12)
    assert raw["unstable_poles"] == 0
    if family == "level_tank":  # an integrator: no DC gain, one pole at the origin
        assert raw["integrating"] and raw["dc_gain"] is None and np.min(np.abs(poles)) < 1e-12
        assert p.dead_time_s == pytest.approx(ph["transport_delay_s"]) == pytest.approx(0.3)
    else:
        assert not raw["integrating"]
        assert raw["dc_gain"] == pytest.approx(num[-1] / den[-1], rel=TRUTH_RTOL)
    if family == "conveyor":  # the static line crosses zero speed at the start voltage
        assert p.y0 == pytest.approx(ph["K_m_s_per_V"] * (p.u0 - ph["u_start_V"]), rel=1e-12)
        assert p.dead_time_s == 0.0
    if family == "air_heater":  # several samples everywhere, dead-time dominant beyond "near"
        assert p.dead_time_s / p.recording_dt >= 5
        if name != "near":
            assert p.dead_time_s > ph["tau1_s"]
        assert p.y0 == pytest.approx(ph["inlet_air_degC"] + ph["K_degC_per_V"] * p.u0)
    # the noise model: sensor noise and quantization only, as documented
    assert p.noise["equation_error_std"] == 0.0
    assert "no equation error" in p.noise["model"]
    if "sensor_std_percent_of_span" in p.noise:
        span = next(v for k, v in ph.items() if k.endswith("span_m_s") or k.endswith("span_m")
                    or k.endswith("span_rad_s"))
        assert p.noise["sensor_std"] == pytest.approx(
            p.noise["sensor_std_percent_of_span"] / 100 * (span[1] - span[0]), rel=1e-12)


def _ode_deviation(p, du, dt):
    """Deviation y[k] of the fine-grid ODE reference of test_truth.py (solve_ivp on the observable
    canonical realization, input delayed by Td) for the input deviation ``du``."""
    return _ode_reference(p, p.u0 + np.asarray(du, float), dt) - p.y0


def _sampled_forms(p):
    out = [(p.recording_dt, p.raw["sampled_at_recording_dt"])]
    if "sampled_at_controller_dt" in p.raw:
        out.append((p.raw["sampled_at_controller_dt"]["dt"], p.raw["sampled_at_controller_dt"]))
    return out


@pytest.mark.parametrize(("family", "name"), CASES)
def test_committed_arx_form_is_the_zoh_of_the_continuous_plant_with_its_delay(family, name):
    p = load_family(family)[name]
    for dt, form in _sampled_forms(p):
        a, b = np.asarray(form["a"]), np.asarray(form["b"])
        # the README's timing convention: nk = 1 + floor(Td / dt), exactly 1 without dead time
        nk = 1 + int(np.floor(p.dead_time_s / dt + 1e-9))
        assert form["nk"] == nk and np.all(b[:nk] == 0.0) and b[nk] != 0.0
        rng = np.random.default_rng(11)
        n = nk + 12
        du = 0.2 * (p.u_max - p.u_min) * rng.uniform(-1, 1, n)
        ref = _ode_deviation(p, du, dt)
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(lfilter(b, a, du), ref, rtol=0, atol=ARX_AGREEMENT * scale)
        # and the same as truth.py's state-space form (used by the replay tests)
        a_t, b_t = arx_polynomials(p, dt)
        np.testing.assert_allclose(a, a_t, rtol=0, atol=1e-10)
        np.testing.assert_allclose(np.pad(b, (0, max(0, b_t.size - b.size))), b_t[: max(b.size, b_t.size)],
                                   rtol=0, atol=1e-10 * np.abs(b).max())


# ----------------------------------------------------------------------------------------------
# the recordings hold the truth plus the documented sensor noise
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("family", "name", "kind"), RECORDING_CASES)
def test_recording_is_the_truth_plus_white_sensor_noise(family, name, kind):
    p, t, u, y = _recording(family, name, kind)
    rec = p.raw["recordings"][kind]
    assert u.size == rec["samples"] and t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), p.recording_dt, rtol=1e-9)
    assert p.u_min <= u.min() and u.max() <= p.u_max  # never saturated
    assert (rec["u_min"], rec["u_max"], rec["y_min"], rec["y_max"]) == pytest.approx(
        (u.min(), u.max(), y.min(), y.max()))
    q = p.noise["quantum"]
    np.testing.assert_allclose(y / q, np.round(y / q), rtol=0, atol=1e-6)  # readings on the grid
    r = y - _response(p, u)  # the recorded input through the true plant, noise-free
    assert np.sqrt(np.mean(r**2)) == pytest.approx(rec["output_noise_rms"], rel=1e-6)
    ratio = r.std() / _predicted_noise_std(p)
    assert NOISE_STD_RATIO[0] < ratio < NOISE_STD_RATIO[1], ratio
    assert abs(r.mean()) < WHITE_Z * r.std() / np.sqrt(r.size)  # zero mean
    # white (an equation-error residual through 1/A(q) of these oversampled plants is not)
    assert np.max(np.abs(_z_scores(r, r, range(1, 31)))) < WHITE_Z
    # independent of the input, past and present, in open loop; in closed loop only of the past
    du = u - p.u0
    lags = range(0, 31) if family in OPEN_LOOP else range(1, 31)
    assert np.max(np.abs(_z_scores(r, du, lags))) < WHITE_Z


@pytest.mark.parametrize(("family", "name"), CASES)
def test_without_equation_error_the_arx_residual_of_the_truth_is_coloured(family, name):
    # The evidence that these are rig-like data (and why least squares is biased on them): the
    # truth's own equation error A(q) y - B(q) u is A(q) v, a moving average of the white sensor
    # noise, with lag-1 autocorrelation sum(a_i a_{i+1}) / sum(a_i^2) (closed form), near -0.5
    # or below for these plants; an equation-error family would show a white residual instead.
    p, _, u, y = _recording(family, name, "estimation")
    a, b = arx_polynomials(p, p.recording_dt)
    e = lfilter(a, [1.0], y - p.y0) - lfilter(b, [1.0], u - p.u0)
    e = e[a.size + b.size:]  # past the start-up transient of the filters
    rho1 = np.corrcoef(e[1:], e[:-1])[0, 1]
    expected = np.sum(a[:-1] * a[1:]) / np.sum(a**2)
    assert expected < -EQUATION_ERROR_LAG1
    assert rho1 == pytest.approx(expected, abs=WHITE_Z / np.sqrt(e.size) * 2)


def _arx_ls(u, y, na, nb, nk, k0):
    """Our own least squares (regression matrix + operating-point column)."""
    n = y.size
    cols = [-y[k0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[k0 - nk - j : n - nk - j] for j in range(nb)]
    cols.append(np.ones(n - k0))
    theta, *_ = np.linalg.lstsq(np.column_stack(cols), y[k0:], rcond=None)
    return np.r_[1.0, theta[:na]], np.r_[np.zeros(nk), theta[na : na + nb]]


@pytest.mark.parametrize("family", ["conveyor", "level_tank"])
def test_least_squares_with_the_true_structure_is_biased_on_rig_noise(family):
    # Evidence for the READMEs ("what this noise does to least squares"): with the true (na, nb,
    # nk), numpy least squares on the estimation recordings loses the conveyor's resonance
    # (no complex pole left below half the Nyquist frequency) and gets its DC gain more than
    # 10 % low; on the closed-loop tank the integrator becomes a stable pole.
    for name, p in load_family(family).items():
        _, _, u, y = _recording(family, name, "estimation")
        dt = p.recording_dt
        a, b = arx_polynomials(p, dt)
        nk = int(np.flatnonzero(np.abs(b) > 1e-14 * np.abs(b).max())[0])
        ah, bh = _arx_ls(u, y, a.size - 1, b.size - nk, nk, 30)
        s_hat = np.log(np.roots(ah).astype(complex)) / dt
        if family == "conveyor":
            slow = s_hat[np.abs(s_hat) < 0.5 * np.pi / dt]
            assert np.all(np.abs(slow.imag) < 1e-9), (name, s_hat)
            assert bh.sum() / ah.sum() < 0.9 * p.num[-1] / p.den[-1], name
        else:
            assert np.max(s_hat.real) < -0.02, (name, s_hat)  # the true integrator is at 0


@pytest.mark.parametrize(("family", "name"), [c for c in CASES if c[0] in OPEN_LOOP])
def test_documented_dead_time_explains_the_data_best(family, name):
    p, _, u, y = _recording(family, name, "estimation")
    dt = p.recording_dt

    def rms(td):
        return np.sqrt(np.mean((y - _response(p, u, td)) ** 2))

    best = rms(p.dead_time_s)
    assert rms(p.dead_time_s + dt) > 1.05 * best
    if p.dead_time_s >= dt:
        assert rms(p.dead_time_s - dt) > 1.05 * best


@pytest.mark.parametrize("name", list(load_family("air_heater")))
def test_air_heater_quantization_is_visible(name):
    p, _, u, y = _recording("air_heater", name, "estimation")
    q = p.noise["quantum"]
    assert q > 3 * p.noise["sensor_std"]  # a step of the reading is larger than the noise
    steps = np.abs(np.diff(y))
    moved = steps[steps > q / 2]
    assert np.min(moved) == pytest.approx(q, rel=1e-6)  # the smallest change is one quantum
    levels = np.unique(y).size
    assert levels == p.raw["recordings"]["estimation"]["distinct_output_values"]
    assert levels < (y.max() - y.min()) / q + 1.5


# ----------------------------------------------------------------------------------------------
# the closed-loop level-tank recording is the operator's loop
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "kind"), [(n, k) for n in load_family("level_tank")
                                            for k in ("estimation", "validation")])
def test_level_tank_recording_is_the_operators_p_loop_plus_dither(name, kind):
    p = load_family("level_tank")[name]
    loop = p.raw["recording_loop"]
    spec = p.raw["recordings"][kind]["excitation"]
    cols = recording_columns(p, kind)
    assert list(cols) == loop["logged_columns"] == ["time", "u", "y", "r"]
    t, u, y, r = cols["time"], cols["u"], cols["y"], cols["r"]
    # the logged set point is the documented schedule
    expected_r = np.empty_like(t)
    for t0, value in spec["setpoint_steps"]:
        expected_r[t >= t0 - 1e-9] = value
    np.testing.assert_array_equal(r, expected_r)
    x = u - loop["feedforward"] - loop["Kc_percent_per_m"] * (r - y)  # what the operator added
    if spec["kind"] == "chirp":
        ref = spec["amplitude"] * np.sin(2 * np.pi * (spec["f0_hz"] * t + (spec["f1_hz"] - spec["f0_hz"])
                                                      * t**2 / (2 * spec["duration_s"])))
        np.testing.assert_allclose(x, ref, rtol=0, atol=EXCITATION_ATOL)
    else:  # PRBS: two levels, switching only at symbol boundaries
        np.testing.assert_allclose(np.abs(x), spec["amplitude"], rtol=0, atol=EXCITATION_ATOL)
        switches = np.flatnonzero(np.diff(np.sign(x))) + 1
        assert switches.size > 10 and np.all(switches % spec["hold_samples"] == 0)
    # feedback is in the data: u[k] = -Kc v[k] + (terms independent of v[k]), v[k] = y[k] -
    # y_true[k] the sensor noise of the same instant, so the least-squares slope of u on v is
    # -Kc within its standard error (an open-loop recording would give 0)
    v = y - _response(p, u)
    du = u - u.mean()
    slope = (v - v.mean()) @ du / np.sum((v - v.mean()) ** 2)
    se = np.std(du - slope * (v - v.mean())) / (np.std(v) * np.sqrt(v.size))
    assert abs(slope + loop["Kc_percent_per_m"]) < WHITE_Z * se, (slope, se)
    assert se < 0.2 * loop["Kc_percent_per_m"]


@pytest.mark.parametrize("name", list(load_family("level_tank")))
def test_level_tank_loop_is_stable_and_its_delay_weakly_identifiable(name):
    p = load_family("level_tank")[name]
    loop = p.raw["recording_loop"]
    a, b = arx_polynomials(p, p.recording_dt)
    size = max(a.size, b.size)
    char = np.pad(a, (0, size - a.size)) + loop["Kc_percent_per_m"] * np.pad(b, (0, size - b.size))
    rho = np.max(np.abs(np.roots(char)))
    assert rho < 1.0 and rho == pytest.approx(loop["closed_loop_spectral_radius"], abs=1e-9)
    # README figure: at 0.5 % sensor noise the recordings hardly constrain the transport delay
    # (the loop and the dither are slow): 0 s or 0.6 s instead of 0.3 s raise the residual rms of
    # the true model by less than 2 %, 1.0 s by less than 6 %.
    _, _, u, y = _recording("level_tank", name, "estimation")

    def rms(td):
        return np.sqrt(np.mean((y - _response(p, u, td)) ** 2))

    best = rms(p.dead_time_s)
    assert rms(0.0) < 1.02 * best and rms(0.6) < 1.02 * best and rms(1.0) < 1.06 * best


# ----------------------------------------------------------------------------------------------
# mixed sample times
# ----------------------------------------------------------------------------------------------
def test_mixed_rates_recordings_have_the_documented_sample_times():
    truth = load_family("mixed_rates")
    cfg = tomllib.loads((FAMILIES / "mixed_rates" / "config.toml").read_text(encoding="utf-8"))
    seen = set()
    for p in truth.values():
        for kind in ("estimation", "validation"):
            t, _, _ = p.recording(kind)
            dt = float(np.median(np.diff(t)))
            assert dt == pytest.approx(p.recording_dt, rel=1e-9)
            assert p.raw["recordings"][kind]["dt"] == p.recording_dt
            seen.add(round(dt, 9))
        assert p.raw["sampled_at_controller_dt"]["dt"] == cfg["controller"]["dt"]
    assert seen == {0.005, 0.01}
    assert [truth[n].recording_dt for n in ("light", "medium", "heavy")] == [0.005, 0.01, 0.005]


# ----------------------------------------------------------------------------------------------
# reference PI(D) of the READMEs (a floor for "good")
# ----------------------------------------------------------------------------------------------
#: family -> (controller dt, (Kp, Ki, Kd, Tf), input step, peak range, 2 % settling range (s), T)
REFERENCE_PID = {
    "conveyor": (0.005, (4.0, 40.0, 0.0, 0.01), 1.0, (0.10, 0.13), (0.5, 1.1), 4.0),
    "level_tank": (0.1, (250.0, 20.0, 0.0, 0.5), -10.0, (0.028, 0.036), (37.0, 65.0), 200.0),
    "air_heater": (0.05, (0.1, 0.2, 0.0, 0.1), 0.5, (1.16, 1.21), (5.6, 7.7), 20.0),
    "mixed_rates": (0.01, (0.2, 4.0, 0.0, 0.01), 2.0, (4.9, 6.9), (0.3, 0.9), 3.0),
}


@pytest.mark.parametrize("family", RIG_NAMES)
def test_reference_pid_rejects_an_input_step_on_every_payload(family):
    dt, gains, d, peak_range, settle_range, duration = REFERENCE_PID[family]
    for name, p in load_family(family).items():
        y_dev, peak, settle = _reference_pid_step(p, dt, gains, d, duration)
        tail = y_dev[-y_dev.size // 10 :]
        assert np.max(np.abs(tail)) < 0.02 * peak, f"{name}: offset or instability"
        assert peak_range[0] <= peak <= peak_range[1], f"{name}: peak {peak:.4g}"
        assert settle_range[0] <= settle <= settle_range[1], f"{name}: settling {settle:.4g} s"
