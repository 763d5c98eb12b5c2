"""Requirement metrics and the verdict against closed forms.

References: for e(t) = A exp(-a (t - t0)) after the onset t0, the last exit from the band
b = 0.02 A is at t0 + ln(50)/a; a sustained sinusoid never settles and is an oscillation; a
decaying oscillation is not.
"""

import math

import numpy as np
import pytest

from designer.simulation.requirements import run_metrics, verdict

DT = 1e-3
T = np.arange(0, 10, DT)
ONSET = 1.0


def _step_error(a, A=2.0):
    return np.where(T >= ONSET, A * np.exp(-a * (T - ONSET)), 0.0)


def test_settling_time_of_an_exponential():
    a = 3.0
    m = run_metrics(T, _step_error(a)[None], np.zeros((1, T.size)), kind="step", onset_s=ONSET,
                    scale=2.0, u_min=-1, u_max=1)
    assert m["settling_time_s"][0] == pytest.approx(math.log(50) / a, abs=2 * DT)
    assert m["final_error"][0] < 1e-9 and not m["oscillation"][0]
    assert m["peak_error"][0] == pytest.approx(2.0)
    assert m["overshoot_percent"][0] == 0.0


def test_limit_cycle_is_detected_and_fails():
    e = _step_error(3.0) + np.where(T > 2, 0.4 * np.sin(26 * T), 0.0)  # the 26 rad/s, 0.38 deg
    decaying = _step_error(3.0) + np.where(T > 2, 0.4 * np.exp(-(T - 2)) * np.sin(26 * T), 0.0)
    m = run_metrics(T, np.vstack([e, decaying]), np.zeros((2, T.size)), kind="step", onset_s=ONSET,
                    scale=2.0, u_min=-1, u_max=1)
    assert bool(m["oscillation"][0]) and not bool(m["oscillation"][1])
    assert m["settling_time_s"][0] == math.inf
    rows = [{"scenario": "s", "plant": p, "kind": "step", **{k: float(v[i]) for k, v in m.items()}}
            for i, p in enumerate(["osc", "ok"])]
    out = verdict(rows, {"s": {"settling_time_s": 9.0}})
    assert not out["pass"]
    assert {f["plant"] for f in out["failed"]} == {"osc"}
    assert {f["requirement"] for f in out["failed"]} == {"no sustained oscillation", "settling_time_s"}


def test_noise_floor_widens_the_band():
    rng = np.random.default_rng(0)
    noise = 0.05 * rng.standard_normal(T.size)
    m = run_metrics(T, (_step_error(3.0) + noise)[None], np.zeros((1, T.size)), kind="step",
                    onset_s=ONSET, scale=2.0, u_min=-1, u_max=1)
    band = m["band"][0]
    assert band == pytest.approx(5 * 0.05, rel=0.1)  # 5 sigma of the quiet start
    # the noise-free exit is at ln(2/band)/3; noise (sigma 0.05) can carry the signal over the band
    # until it is about 3 sigma below it
    assert math.log(2.0 / band) / 3.0 - 0.01 <= m["settling_time_s"][0] <= math.log(2.0 / (band - 0.15)) / 3.0


def test_growing_sine_and_saturation():
    f = 0.5
    grow = np.exp(0.2 * T) * np.sin(2 * np.pi * f * T)
    steady = np.sin(2 * np.pi * f * T)
    u = np.vstack([np.ones(T.size), np.zeros(T.size)])
    m = run_metrics(T, np.vstack([grow, steady]), u, kind="sine", onset_s=0.0, scale=1.0, u_min=-1,
                    u_max=1, frequency_hz=f)
    assert bool(m["oscillation"][0]) and not bool(m["oscillation"][1])
    assert m["saturated_fraction"].tolist() == [1.0, 0.0]
    assert m["peak_error"][1] == pytest.approx(1.0, abs=1e-4)


def test_verdict_loop_level_and_worst():
    rows = [{"scenario": "s", "plant": "v1", "kind": "step", "settling_time_s": 1.0},
            {"scenario": "s", "plant": "v2", "kind": "step", "settling_time_s": 1.8}]
    loop = [{"plant": "v1", "disk_margin": 0.5}, {"plant": "v2", "disk_margin": 0.2}]
    out = verdict(rows, {"s": {"settling_time_s": 2.0}}, loop_rows=loop,
                  loop_limits={"min_disk_margin": 0.25})
    assert not out["pass"]
    assert out["failed"] == [{"requirement": "min_disk_margin", "scenario": "loop", "plant": "v2",
                              "value": 0.2, "limit": 0.25, "ratio": 1.25}]
    assert out["worst"]["plant"] == "v2"
    ok = verdict(rows, {"s": {"settling_time_s": 2.0}})
    assert ok["pass"] and ok["worst"]["ratio"] == pytest.approx(0.9)


def test_step_offset_and_oscillation_are_judged_on_the_noise_free_run():
    # reference: the exponential closed form above, settled well inside the run, with no offset
    # and no oscillation; the noisy run of the same step carries the noise the loop passes to the
    # output (here a slow random wander of 4 % of the step, non-decaying), which is judged by the
    # noise gain, not as an offset or a limit cycle
    from types import SimpleNamespace

    from designer.simulation.scenarios import Scenario, _rows

    rng = np.random.default_rng(1)
    clean_e = _step_error(3.0)
    wander = np.cumsum(rng.standard_normal(T.size))
    wander = 0.08 * (wander - wander.mean()) / np.ptp(wander)
    noisy_e = clean_e + np.where(T > 2.0, wander, 0.0)
    sc = Scenario(name="s", kind="step", amplitude=2.0, duration_s=float(T[-1] + DT), onset_s=ONSET,
                  noise_std=0.01)
    u = np.zeros((1, T.size))
    resp = SimpleNamespace(t=T, e=noisy_e[None], u=u)
    clean = SimpleNamespace(t=T, e=clean_e[None], u=u)
    noisy_only = run_metrics(T, noisy_e[None], u, kind="step", onset_s=ONSET, scale=2.0, u_min=-1, u_max=1)
    assert noisy_only["final_error"][0] > 0.04 * 0.02  # the wander alone would read as an offset
    (row,) = _rows(sc, resp, -1.0, 1.0, clean)
    assert row["final_error"] < 1e-9 and not row["oscillation"]
    assert row["band"] == pytest.approx(0.02 * 2.0)
    assert row["settling_time_s"] == pytest.approx(math.log(50) / 3.0, abs=2 * DT)
