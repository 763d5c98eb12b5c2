"""The plant-family recordings (data/families/) are reproducible and consistent with truth.json.

References used (none of them is the project's package code, nor the generators' ARX code):
- the generators themselves, re-run with their seeds (the same settings exactly, the same numbers
  to the last printed digit);
- ``tests/families/truth.py`` (state-space, Van Loan matrix exponential, delay buffer), checked
  here against a fine-grid ODE integration (scipy ``solve_ivp``, DOP853, on a *different*
  realization: the transposed, observable canonical form) of the continuous plant with its dead
  time and a piecewise-constant input;
- the documented noise model: the equation-error residual of the truth on the recording has the
  standard deviation that the noise parameters predict and is uncorrelated with past inputs;
- numpy least squares (our own regression matrix) for the identifiability checks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.io import loadmat
from scipy.signal import freqz, lfilter, tf2ss

from tests.families.truth import (
    FAMILIES,
    FAMILY_NAMES,
    RIG_NAMES,
    TruePlant,
    arx_polynomials,
    load_family,
    sampled,
    simulate,
)

REPO = FAMILIES.parents[1]
OPEN_LOOP = ("servo", "thermal", "arm")
CASES = [(f, n) for f in FAMILY_NAMES for n in load_family(f)]
RECORDING_CASES = [(f, n, k) for f, n in CASES for k in ("estimation", "validation")]

ODE_RTOL = 1e-11  # solve_ivp tolerance of the reference integration
ZOH_AGREEMENT = 1e-7  # truth.py vs ODE, relative to the output's peak deviation
NOISE_STD_RATIO = (0.9, 1.1)  # realised / predicted equation-error residual std
XCORR_Z = 4.5  # |sqrt(N) * correlation| of residual and past input (N(0, 1) under the model)
DEAD_TIME_QUIET_Z = 3.0  # no response before the dead time
DEAD_TIME_ONSET_Z = 4.0  # a clear response one sample after it
EXCITATION_ATOL = 1e-5  # reconstructed excitation vs its formula (CSV rounding of u: 5e-7)

#: band (rad/s) in which the identified frequency response is compared with the truth, and the
#: largest relative error accepted for a BIC-selected ARX least-squares fit (orders <= 8)
ID_BAND = {"servo": (3.0, 300.0), "thermal": (1e-3, 0.1), "arm": (0.5, 30.0), "unstable": (0.5, 30.0)}
ID_MAX_REL_ERROR = 0.10


def _recording(family, name, kind):
    p = load_family(family)[name]
    t, u, y = p.recording(kind)
    return p, t, u, y


# ----------------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------------
#: Relative agreement of a regenerated truth.json number with the committed one. The generators
#: print 12 significant digits of double-precision results (matrix exponentials, polynomial
#: roots, least squares) whose last bits depend on the numpy / scipy / BLAS build; 1e-9 leaves a
#: condition amplification of ~1e6 ulp and is still six orders below any figure a test reads.
TRUTH_RTOL = 1e-9
#: CSVs hold 7 significant digits: a regenerated value may round the other way at the last one.
CSV_DIGITS = 7
#: Families recorded in closed loop. There a reading that rounds to the neighbouring quantum on
#: another build changes the next command by (controller gain x quantum), and the loop carries
#: the difference on: measured with numpy 1.26 / scipy 1.11 against the committed unstable
#: family, up to 2e-4 of a column's span (u) and 6e-5 (y), and 1e-5 relative in the realised
#: figures of truth.json. 1e-3 of the span (figures: relative) still fails on any change of the
#: generator's seed, inputs or parameters, which move the signals by a good part of their span.
CLOSED_LOOP_FAMILIES = ("unstable", "level_tank")
CLOSED_LOOP_RTOL = 1e-3


def _assert_same_numbers(new, old, where: str, scale: float = 0.0, *, loose: tuple = ()) -> None:
    """``new`` equals ``old`` (parsed JSON): keys, strings, integers and booleans exactly (the
    seeds, sizes and settings the generator was given), floats within :data:`TRUTH_RTOL` of the
    larger of their own magnitude and their sibling list's (``scale``); within
    :data:`CLOSED_LOOP_RTOL` where ``where`` contains one of ``loose``."""
    assert type(new) is type(old) or {type(new), type(old)} <= {int, float}, where
    if isinstance(old, dict):
        assert sorted(new) == sorted(old), f"{where}: keys differ"
        for k in old:
            _assert_same_numbers(new[k], old[k], f"{where}.{k}", loose=loose)
    elif isinstance(old, list):
        assert len(new) == len(old), f"{where}: length {len(new)} != {len(old)}"
        nums = [abs(v) for v in _flat(old) if isinstance(v, float)]
        sib = max(nums, default=0.0)
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            _assert_same_numbers(a, b, f"{where}[{i}]", max(scale, sib), loose=loose)
    elif isinstance(old, float) or isinstance(new, float):
        rtol = CLOSED_LOOP_RTOL if any(part in where for part in loose) else TRUTH_RTOL
        tol = rtol * max(abs(old), abs(new), scale)
        assert abs(new - old) <= tol, f"{where}: {new!r} != {old!r} (tolerance {tol:.3g})"
    else:
        assert new == old, f"{where}: {new!r} != {old!r}"


def _flat(x):
    if isinstance(x, list):
        for v in x:
            yield from _flat(v)
    else:
        yield x


def _csv_tolerance(values: np.ndarray, quantum: float) -> np.ndarray:
    """One unit in the last printed digit of each value, or one quantum of the reading (a
    regenerated value may round to the neighbouring quantization level at a boundary)."""
    mag = np.abs(values)
    unit = np.where(mag > 0, 10.0 ** (np.floor(np.log10(np.where(mag > 0, mag, 1.0))) - (CSV_DIGITS - 1)),
                    0.0)
    return np.maximum(1.000001 * unit, quantum)


@pytest.mark.parametrize("family", FAMILY_NAMES + RIG_NAMES)
def test_generator_reproduces_the_committed_files(family, tmp_path):
    """Re-running ``generate.py`` with its own seed writes the same files: the same names, the
    same settings and sizes exactly, and the same numbers up to the last printed digit (bytes
    are not compared: the last bits of floating-point results differ across numpy / scipy
    releases and machines)."""
    folder = FAMILIES / family
    subprocess.run([sys.executable, str(folder / "generate.py"), str(tmp_path)], check=True,
                   capture_output=True, timeout=300)
    written = sorted(p.name for p in tmp_path.iterdir())
    truth = json.loads((folder / "truth.json").read_text())
    expected = sorted(["truth.json"] + [r["path"] for p in truth["payloads"].values()
                                        for r in p["recordings"].values()])
    assert written == expected
    closed = family in CLOSED_LOOP_FAMILIES
    _assert_same_numbers(json.loads((tmp_path / "truth.json").read_text()), truth, family,
                         loose=(".recordings.",) if closed else ())
    quanta = {r["path"]: p["noise"]["quantum"] for p in truth["payloads"].values()
              for r in p["recordings"].values()}
    for fname in written:
        if not fname.endswith(".csv"):
            continue
        header = (folder / fname).read_text().splitlines()[0]
        assert (tmp_path / fname).read_text().splitlines()[0] == header, fname
        a = np.loadtxt(tmp_path / fname, delimiter=",", skiprows=1)
        b = np.loadtxt(folder / fname, delimiter=",", skiprows=1)
        assert a.shape == b.shape, fname
        tol = _csv_tolerance(b, 0.0)
        iy = header.split(",").index("y")
        tol[:, iy] = _csv_tolerance(b[:, iy], quanta[fname])  # the reading is quantized
        if closed:
            tol = np.maximum(tol, CLOSED_LOOP_RTOL * np.ptp(b, axis=0))
        bad = np.abs(a - b) > tol
        assert not bad.any(), (f"{family}/{fname}: {int(bad.sum())} value(s) differ beyond the last "
                               f"printed digit, first at row {int(np.argwhere(bad)[0][0]) + 1}")


def test_truth_comparison_detects_a_changed_number():
    """The tolerant comparison still fails on a real change (and passes on a last-digit flip)."""
    old = {"a": [1.0, 2.5e-3, 7], "b": "x"}
    _assert_same_numbers({"a": [1.0 + 1e-12, 2.5e-3, 7], "b": "x"}, old, "t")
    for new in ({"a": [1.0 + 1e-6, 2.5e-3, 7], "b": "x"}, {"a": [1.0, 2.5e-3, 8], "b": "x"},
                {"a": [1.0, 2.5e-3, 7], "b": "y"}, {"a": [1.0, 2.5e-3], "b": "x"}):
        with pytest.raises(AssertionError):
            _assert_same_numbers(new, old, "t")
    np.testing.assert_allclose(_csv_tolerance(np.array([1.234567, 98.76543, 0.0]), 0.0),
                               1.000001 * np.array([1e-6, 1e-5, 0.0]), rtol=1e-12)


@pytest.mark.parametrize(("family", "name", "kind"), RECORDING_CASES)
def test_recording_matches_its_truth_entry(family, name, kind):
    p, t, u, y = _recording(family, name, kind)
    rec = p.raw["recordings"][kind]
    assert u.size == rec["samples"]
    np.testing.assert_allclose(np.diff(t), p.recording_dt, rtol=1e-9)
    assert t[0] == 0.0
    assert p.u_min <= u.min() and u.max() <= p.u_max  # the actuator was never saturated
    assert rec["u_min"] == pytest.approx(u.min()) and rec["y_max"] == pytest.approx(y.max())
    # quantized readings: every recorded y is a multiple of the documented quantum
    q = p.noise["quantum"]
    np.testing.assert_allclose(y / q, np.round(y / q), atol=1e-6)
    for key in ("num", "den", "dead_time_s", "units", "operating_point", "actuator", "recording_dt",
                "noise", "sampled_at_recording_dt"):
        assert key in p.raw
    assert set(p.units) == {"input", "output", "time"}


def test_families_stay_small():
    total = sum(f.stat().st_size for f in FAMILIES.rglob("*") if f.is_file())
    assert total < 4e6, f"data/families holds {total / 1e6:.1f} MB"


# ----------------------------------------------------------------------------------------------
# truth.py against an independent integration
# ----------------------------------------------------------------------------------------------
def _ode_reference(p, u, dt):
    """y[k] by solve_ivp on the observable canonical realization, input delayed by Td."""
    A, B, C, _ = tf2ss(p.num, p.den)
    A, B, C = A.T, C.T, B.T  # observable canonical form: same transfer function, other basis
    du = np.asarray(u, float) - p.u0
    n = du.size
    # breakpoints: the delayed input switches at k dt + Td
    switch = dt * np.arange(n) + p.dead_time_s

    def u_delayed(t):
        k = int(np.floor((t - p.dead_time_s) / dt + 1e-12))
        return du[k] if 0 <= k < n else 0.0

    t_end = dt * (n - 1)  # y[n-1] is the last output asked for
    times = np.unique(np.concatenate([dt * np.arange(n), switch[switch < t_end]]))
    x = np.zeros(A.shape[0])
    y = np.zeros(n)
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        if abs(t0 / dt - round(t0 / dt)) < 1e-9:
            y[int(round(t0 / dt))] = float((C @ x)[0])
        v = u_delayed(0.5 * (t0 + t1))
        sol = solve_ivp(lambda _t, xx, v=v: A @ xx + B[:, 0] * v, (t0, t1), x, method="DOP853",
                        rtol=ODE_RTOL, atol=1e-14 * (1 + np.abs(x).max()))
        x = sol.y[:, -1]
    y[n - 1] = float((C @ x)[0])
    return p.y0 + y


def _dt_cases():
    out = []
    for f in FAMILY_NAMES:
        name = next(iter(load_family(f)))
        p = load_family(f)[name]
        dt = p.recording_dt
        out += [(f, name, dt, None), (f, name, 0.7 * dt, None), (f, name, 2.5 * dt, 0.37 * dt)]
    return out


@pytest.mark.parametrize(("family", "name", "dt", "extra_delay"), _dt_cases())
def test_truth_helper_is_exact_zoh_with_dead_time(family, name, dt, extra_delay):
    p = load_family(family)[name]
    if extra_delay is not None:  # a fractional dead time (any family)
        p = dataclasses.replace(p, dead_time_s=p.dead_time_s + extra_delay)
    rng = np.random.default_rng(7)
    n = 40
    u = p.u0 + 0.2 * (p.u_max - p.u_min) * rng.uniform(-1, 1, n)
    y = simulate(p, u, dt)
    ref = _ode_reference(p, u, dt)
    scale = np.max(np.abs(ref - p.y0))
    np.testing.assert_allclose(y, ref, rtol=0, atol=ZOH_AGREEMENT * scale)
    # and the sampled model's delay split is the documented one
    s = sampled(p, dt)
    assert s.m * dt + s.tau == pytest.approx(p.dead_time_s, abs=1e-12)


def test_true_plant_input_disturbance_and_saturation():
    # a constant input disturbance d is the same as shifting u by d; saturation clips before d
    p = load_family("servo")["medium"]
    a = TruePlant(p, 0.001)
    b = TruePlant(p, 0.001)
    for _ in range(300):
        a.step(p.u0 + 0.1, d=0.2)
        b.step(p.u0 + 0.3)
    assert a.output() == pytest.approx(b.output(), rel=1e-12)
    c = TruePlant(p, 0.001)
    assert c.step(100.0) == p.u_max and c.step(-100.0, d=1.0) == p.u_min + 1.0
    c.reset()
    assert c.output() == p.y0 and c.k == 0


# ----------------------------------------------------------------------------------------------
# the recordings are the truth plus the documented noise
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("family", "name", "kind"), [c for c in RECORDING_CASES if c[0] in OPEN_LOOP])
def test_noise_free_truth_response_matches_recording(family, name, kind):
    p, _, u, y = _recording(family, name, kind)
    rec = p.raw["recordings"][kind]
    r = y - simulate(p, u)
    rms = np.sqrt(np.mean(r**2))
    # the realised noise that the generator added (documented as output_noise_rms)
    assert rms == pytest.approx(rec["output_noise_rms"], rel=1e-6)
    assert rms < 0.15 * rec["noise_free_output_std"]  # SNR > 16 dB (the arm's drift is the worst)
    # the simulation fit % that the true model itself reaches (the ceiling for identified models)
    fit = 100 * (1 - np.linalg.norm(r) / np.linalg.norm(y - y.mean()))
    assert fit == pytest.approx(rec["truth_fit_percent"], abs=1e-6)
    assert rec["noise_free_output_std"] == pytest.approx(np.std(simulate(p, u) - p.y0), rel=1e-6)


@pytest.mark.parametrize(("family", "name", "kind"), RECORDING_CASES)
def test_equation_error_residual_is_the_documented_noise(family, name, kind):
    p, _, u, y = _recording(family, name, kind)
    a, b = arx_polynomials(p, p.recording_dt)
    e_hat = lfilter(a, [1.0], y - p.y0) - lfilter(b, [1.0], u - p.u0)
    nz = p.noise
    predicted = np.sqrt(nz["equation_error_std"] ** 2
                        + np.sum(a**2) * (nz["sensor_std"] ** 2 + nz["quantum"] ** 2 / 12))
    ratio = e_hat.std() / predicted
    assert NOISE_STD_RATIO[0] < ratio < NOISE_STD_RATIO[1], ratio
    # uncorrelated with past inputs (lags 1..30): nothing of u left unexplained by the truth
    du = u - p.u0
    n = du.size
    z = [np.sqrt(n) * np.corrcoef(e_hat[lag:], du[: n - lag])[0, 1] for lag in range(1, 31)]
    assert np.max(np.abs(z)) < XCORR_Z, np.round(z, 2)


@pytest.mark.parametrize("name", list(load_family("thermal")))
def test_thermal_dead_time_is_visible_in_the_cross_correlation(name):
    # prewhitened by the truth's poles, A(q) y = B(q) u + noise with B starting at q^-(d+1):
    # the increments of A(q) y do not correlate with input increments at lags 0..d and do at d+1
    p, _, u, y = _recording("thermal", name, "estimation")
    d = int(round(p.dead_time_s / p.recording_dt))
    a, _ = arx_polynomials(p, p.recording_dt)
    dyw, du = np.diff(lfilter(a, [1.0], y - p.y0)), np.diff(u)
    n = du.size
    z = np.array([np.sum(dyw[lag:] * du[: n - lag]) / (n * dyw.std() * du.std()) for lag in range(d + 2)])
    z *= np.sqrt(n)
    assert np.all(np.abs(z[: d + 1]) < DEAD_TIME_QUIET_Z), np.round(z, 2)
    assert z[d + 1] > DEAD_TIME_ONSET_Z, np.round(z, 2)


@pytest.mark.parametrize(("family", "name"), [c for c in CASES if c[0] in OPEN_LOOP])
def test_documented_dead_time_explains_the_data_best(family, name):
    p, _, u, y = _recording(family, name, "estimation")
    dt = p.recording_dt

    def rms(td):
        return np.sqrt(np.mean((y - simulate(dataclasses.replace(p, dead_time_s=td), u)) ** 2))

    best = rms(p.dead_time_s)
    assert rms(p.dead_time_s + dt) > 1.05 * best
    if p.dead_time_s >= dt:
        assert rms(p.dead_time_s - dt) > 1.05 * best


# ----------------------------------------------------------------------------------------------
# the closed-loop recording of the unstable plant
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(load_family("unstable")))
def test_unstable_plant_is_open_loop_unstable_and_the_documented_pd_stabilizes_it(name):
    p = load_family("unstable")[name]
    poles = np.roots(p.den)
    unstable = poles[poles.real > 0]
    assert unstable.size == 1 and abs(unstable[0].imag) < 1e-12 and 2.0 <= unstable[0].real <= 4.0
    loop = p.raw["recording_loop"]
    a, b = arx_polynomials(p, p.recording_dt)
    cn, cd = np.array(loop["C_num"]), np.array(loop["C_den"])
    # u = C(q)(r - y):  A Cd + B Cn is the closed-loop characteristic polynomial (in q^-1)
    p1, p2 = np.convolve(a, cd), np.convolve(b, cn)  # polynomials in q^-1: align at q^0
    size = max(p1.size, p2.size)
    char = np.pad(p1, (0, size - p1.size)) + np.pad(p2, (0, size - p2.size))
    rho = np.max(np.abs(np.roots(char)))
    assert rho < 1.0
    assert rho == pytest.approx(loop["closed_loop_spectral_radius"], abs=1e-9)
    # the PD coefficients are the Tustin image of Kp + Kd s/(Tf s + 1)
    kp, kd, tf, dt = loop["Kp_V_per_rad"], loop["Kd_V_s_per_rad"], loop["Tf_s"], p.recording_dt
    g = 2 / dt
    num = np.array([(kp * tf + kd) * g + kp, kp - (kp * tf + kd) * g])
    den = np.array([tf * g + 1, 1 - tf * g])
    np.testing.assert_allclose(cn, num / den[0], rtol=1e-12)
    np.testing.assert_allclose(cd, den / den[0], rtol=1e-12)


@pytest.mark.parametrize(("name", "kind"), [(n, k) for n in load_family("unstable")
                                            for k in ("estimation", "validation")])
def test_unstable_recording_is_the_documented_loop(name, kind):
    p, t, u, y = _recording("unstable", name, kind)
    loop = p.raw["recording_loop"]
    v = lfilter(loop["C_num"], loop["C_den"], loop["setpoint"] - y)
    x = u - loop["feedforward"] - v  # what the engineer added to the controller output
    spec = p.raw["recordings"][kind]["excitation"]
    if spec["kind"] == "chirp":
        ref = spec["amplitude"] * np.sin(2 * np.pi * (spec["f0_hz"] * t + (spec["f1_hz"] - spec["f0_hz"])
                                                      * t**2 / (2 * spec["duration_s"])))
        np.testing.assert_allclose(x, ref, rtol=0, atol=EXCITATION_ATOL)
    else:  # PRBS: two levels, switching only at symbol boundaries
        amp, hold = spec["amplitude"], spec["hold_samples"]
        np.testing.assert_allclose(np.abs(x), amp, rtol=0, atol=EXCITATION_ATOL)
        s = np.sign(x)
        switches = np.flatnonzero(np.diff(s)) + 1
        assert switches.size > 10 and np.all(switches % hold == 0)


# ----------------------------------------------------------------------------------------------
# identification from the recordings is meaningful (numpy least squares, BIC order search)
# ----------------------------------------------------------------------------------------------
def _arx_ls(u, y, na, nb, nk, k0):
    n = y.size
    cols = [-y[k0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[k0 - nk - j : n - nk - j] for j in range(nb)]
    cols.append(np.ones(n - k0))  # operating point, estimated jointly
    phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(phi, y[k0:], rcond=None)
    r = y[k0:] - phi @ theta
    return np.r_[1.0, theta[:na]], np.r_[np.zeros(nk), theta[na : na + nb]], r


def _bic_arx(u, y, nk, n_max=8):
    k0 = 2 * n_max + nk
    best = None
    for na in range(1, n_max + 1):
        for nb in range(1, n_max + 1):
            a, b, r = _arx_ls(u, y, na, nb, nk, k0)
            bic = r.size * np.log(r @ r / r.size) + (na + nb + 1) * np.log(r.size)
            if best is None or bic < best[0]:
                best = (bic, a, b)
    return best[1], best[2]


@pytest.mark.parametrize(("family", "name"), CASES)
def test_bic_arx_least_squares_recovers_the_frequency_response(family, name):
    p, _, u, y = _recording(family, name, "estimation")
    dt = p.recording_dt
    a, b = arx_polynomials(p, dt)
    nk = int(np.flatnonzero(np.abs(b) > 1e-14 * np.abs(b).max())[0])
    ah, bh = _bic_arx(u, y, nk)
    w = np.geomspace(*ID_BAND[family], 200)
    _, h = freqz(b, a, worN=w * dt)
    _, hh = freqz(bh, ah, worN=w * dt)
    err = np.abs(hh - h) / np.abs(h)
    assert err.max() < ID_MAX_REL_ERROR, f"max relative error {err.max():.3f}"


@pytest.mark.parametrize(("family", "name", "sensor_std", "min_error"),
                         [("servo", "heavy", 0.02, 0.3), ("thermal", "full", 0.01, 0.3)])
def test_white_sensor_noise_would_make_least_squares_meaningless(family, name, sensor_std, min_error):
    # Evidence for the noise choice in the READMEs: the same experiment with white sensor noise
    # of sensor_std (0.4 % of the servo's output std; 10 mK on the oven) and the true ARX
    # structure gives a DC gain off by more than min_error.
    p, _, u, _ = _recording(family, name, "estimation")
    a, b = arx_polynomials(p, p.recording_dt)
    nk = int(np.flatnonzero(np.abs(b) > 1e-14 * np.abs(b).max())[0])
    y = simulate(p, u) + sensor_std * np.random.default_rng(3).standard_normal(u.size)
    ah, bh, _ = _arx_ls(u, y, a.size - 1, b.size - nk, nk, 20)
    dc_true = p.num[-1] / p.den[-1]
    assert abs(bh.sum() / ah.sum() / dc_true - 1) > min_error


# ----------------------------------------------------------------------------------------------
# configs, READMEs and the DaISy robot arm
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("family", FAMILY_NAMES + RIG_NAMES)
def test_config_holds_only_what_a_user_gives(family):
    folder = FAMILIES / family
    cfg = tomllib.loads((folder / "config.toml").read_text(encoding="utf-8"))
    truth = load_family(family)
    any_p = next(iter(truth.values()))
    # a logged set point (closed-loop recordings) is named, as its user knows the log's columns
    logged = any_p.raw.get("recording_loop", {}).get("logged_columns", [])
    if "r" in logged:
        assert set(cfg) == {"recordings", "controller", "units", "columns"}
        assert cfg["columns"] == {"reference": "r"}
    else:
        assert set(cfg) == {"recordings", "controller", "units"}
    assert cfg["units"] == {"input": any_p.units["input"], "output": any_p.units["output"]}
    assert set(cfg["controller"]) == {"dt", "u_min", "u_max"}
    assert (cfg["controller"]["u_min"], cfg["controller"]["u_max"]) == (any_p.u_min, any_p.u_max)
    assert [r["name"] for r in cfg["recordings"]] == list(truth)
    for r in cfg["recordings"]:
        assert set(r) == {"name", "path", "validation"}
        rec = truth[r["name"]].raw["recordings"]
        assert (r["path"], r["validation"]) == (rec["estimation"]["path"], rec["validation"]["path"])
        assert (folder / r["path"]).is_file() and (folder / r["validation"]).is_file()
    assert (folder / "README.md").is_file() and (folder / "generate.py").is_file()


DAISY_ROBOT_ARM_SHA256 = "0507e1ddf4471730e758ec6cc596aa15a5bd292e8f7d8f0dfa048dd43f0adc27"


def test_daisy_robot_arm_copy_and_config():
    path = REPO / "data" / "daisy" / "robot_arm_dat.mat"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == DAISY_ROBOT_ARM_SHA256
    m = loadmat(path)["robot_arm_dat"]
    assert m.shape == (1024, 2) and np.all(np.isfinite(m))
    readme = (REPO / "data" / "daisy" / "README.md").read_text()
    assert "robot_arm_dat.mat" in readme and "96-009" in readme and "BSD" in readme
    folder = FAMILIES / "daisy_robot_arm"
    cfg = tomllib.loads((folder / "config.toml").read_text())
    assert set(cfg) == {"recordings", "columns", "controller", "units"}
    assert cfg["columns"] == {"input": "robot_arm_dat[0]", "output": "robot_arm_dat[1]", "dt": 1.0}
    (rec,) = cfg["recordings"]
    assert (folder / rec["path"]).resolve() == path.resolve()
    assert (folder / "README.md").is_file()


# ----------------------------------------------------------------------------------------------
# reference loops: the families are controllable with integral action (figures in the READMEs)
# ----------------------------------------------------------------------------------------------
#: family -> (controller dt, (Kp, Ki, Kd, Tf), input step, peak range, 2 % settling range (s), T)
REFERENCE_PID = {
    "servo": (0.002, (0.0, 0.35, 0.0, 0.01), 0.5, (6.8, 7.0), (1.0, 1.8), 6.0),
    "thermal": (1.0, (40.0, 0.4, 0.0, 1.0), 10.0, (0.19, 0.23), (320.0, 395.0), 1500.0),
    "arm": (0.01, (0.7, 0.1, 0.0, 0.05), 0.5, (0.48, 0.50), (20.0, 21.5), 60.0),
    "unstable": (0.01, (12.0, 10.0, 1.5, 0.02), 0.5, (0.060, 0.064), (2.5, 3.5), 20.0),
}


def _reference_pid_step(p, dt, gains, d, duration):
    """Discrete PI(D) at dt: u = u0 + Kp e + I - Kd d/dt(y_f), e = y0 - y, y_f = first-order
    filtered y (Tf), backward Euler, integrator updated after the output; input step d at t = 0."""
    kp, ki, kd, tf = gains
    plant = TruePlant(p, dt)
    n = int(round(duration / dt))
    y_dev = np.empty(n)
    integ, y_f = 0.0, p.y0
    a = tf / (tf + dt)
    for k in range(n):
        y = plant.output()
        y_dev[k] = y - p.y0
        y_f_new = a * y_f + (1 - a) * y
        u = p.u0 + kp * (p.y0 - y) + integ - kd * (y_f_new - y_f) / dt
        y_f = y_f_new
        integ += ki * dt * (p.y0 - y)
        applied = plant.step(u, d=d)
        assert p.u_min <= applied - d <= p.u_max
    peak = np.max(np.abs(y_dev))
    late = np.flatnonzero(np.abs(y_dev) > 0.02 * peak)
    return y_dev, peak, (late[-1] + 1) * dt


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_reference_pid_rejects_an_input_step_on_every_payload(family):
    dt, gains, d, peak_range, settle_range, duration = REFERENCE_PID[family]
    for name, p in load_family(family).items():
        y_dev, peak, settle = _reference_pid_step(p, dt, gains, d, duration)
        tail = y_dev[-y_dev.size // 10 :]
        assert np.max(np.abs(tail)) < 0.02 * peak, f"{name}: offset or instability"
        assert peak_range[0] <= peak <= peak_range[1], f"{name}: peak {peak:.4g}"
        assert settle_range[0] <= settle <= settle_range[1], f"{name}: settling {settle:.4g} s"


@pytest.mark.parametrize("name", list(load_family("unstable")))
def test_closed_loop_chirp_lets_a_feedthrough_model_fit_the_inverse_controller(name):
    # Evidence for data/families/unstable/README.md. The recording's PD reads y[k] and sets u[k]
    # at once: u[k] = u0 + C_num[0] (y0 - y[k]) + (past terms) + x[k]. When the excitation x is
    # predictable from its own past (the slow chirp of the validation recording), a high-order
    # ARX model allowed a feedthrough term (nk = 0) explains y[k] through the controller, not the
    # plant: least squares returns b0 = -1 / C_num[0]. On the PRBS estimation recording it does
    # not (b0 ~ 0, as the plant has no feedthrough at this timing).
    c0 = load_family("unstable")[name].raw["recording_loop"]["C_num"][0]
    _, _, u, y = _recording("unstable", name, "validation")
    _, b, _ = _arx_ls(u, y, 10, 10, 0, 25)
    assert b[0] == pytest.approx(-1.0 / c0, rel=0.02)
    _, _, u, y = _recording("unstable", name, "estimation")
    _, b, _ = _arx_ls(u, y, 10, 10, 0, 25)
    assert abs(b[0]) < 0.01 / c0
