"""The PID stage of ``designer design``: the recommendation rule, the comparison rows, and the
batched loop peaks of the constraint generation against python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from designer.control.pid import PidGains
from designer.pipeline import SIMPLICITY, _pid_peaks, comparison, recommend
from tests.designer import gains_docs as G

#: python-control evaluates the same rational functions by another route (transfer-function
#: polynomials vs batched state-space solves): agreement to ~1e-9 relative.
PEAK_RTOL = 1e-8


def _row(name, passed, deployable=None):
    return {"controller": name, "pass": passed, "deployable": passed if deployable is None else deployable}


@pytest.mark.parametrize(("rows", "expected"), [
    ([_row("lmi", True), _row("pid", True), _row("rfl", True)], "pid"),
    ([_row("lmi", True), _row("pid", False), _row("rfl", True)], "lmi"),
    ([_row("rfl", True), _row("lmi", True, deployable=False), _row("pid", False)], "rfl"),
    ([_row("rfl_thesis", True), _row("rfl", False), _row("lmi", False)], "rfl_thesis"),
    ([_row("lmi", False), _row("pid", False), _row("rfl", False)], None),
])
def test_recommend_picks_the_simplest_deployable(rows, expected):
    rec, reason = recommend(rows)
    assert rec == expected
    if expected is None:
        assert reason.startswith("no controller can be deployed")
        assert all(r["controller"] in reason for r in rows)
    else:
        assert reason.startswith(f"'{expected}' is the simplest")
        rank = SIMPLICITY.index
        simpler = [r["controller"] for r in rows if rank(r["controller"]) < rank(expected)]
        assert all(s in reason for s in simpler)


def test_comparison_rows_are_the_worst_figures():
    """Rows against a hand-made validation document: max over plants and scenarios of the
    metrics, min disk margin and max noise gain of the loop rows, the places named."""
    metrics = [
        {"controller": "lmi", "scenario": "a", "plant": "p1", "settling_time_s": 1.0, "peak_error": 0.5,
         "control_tv": 3.0},
        {"controller": "lmi", "scenario": "b", "plant": "p2", "settling_time_s": 2.5, "peak_error": 0.2,
         "control_tv": 9.0},
        {"controller": "pid", "scenario": "a", "plant": "p2", "settling_time_s": math.nan, "peak_error": 0.7,
         "control_tv": 1.0},
        {"controller": "pid", "scenario": "b", "plant": "p1", "settling_time_s": 4.0, "peak_error": 0.1,
         "control_tv": 2.0},
    ]
    val = {"verdict": {"lmi": {"pass": True}, "pid": {"pass": False}}, "metrics": metrics}
    loop = {"lmi": [{"plant": "p1", "disk_margin": 0.4, "noise_to_control_gain": 10.0},
                    {"plant": "p2", "disk_margin": 0.3, "noise_to_control_gain": 20.0}],
            "pid": [{"plant": "p1", "disk_margin": 0.9, "noise_to_control_gain": 2.0}]}
    comp = comparison(val, loop_rows=loop, deployable={"lmi": True})
    assert [r["controller"] for r in comp["rows"]] == ["pid", "lmi"]  # SIMPLICITY order
    pid, lmi = comp["rows"]
    assert lmi["worst_settling_s"] == 2.5 and lmi["worst_settling_s_at"] == {"plant": "p2", "scenario": "b"}
    assert lmi["peak_error"] == 0.5 and lmi["activity"] == 9.0
    assert lmi["disk_margin"] == 0.3 and lmi["disk_margin_at"] == "p2" and lmi["noise_to_control"] == 20.0
    assert pid["worst_settling_s"] == 4.0  # NaN (never settled) is not a figure
    assert pid["disk_margin"] == 0.9 and not pid["pass"]
    assert comp["recommended"] == "lmi"
    comp2 = comparison(val, loop_rows=loop, deployable={"lmi": False})
    assert comp2["recommended"] is None


def test_batched_pid_peaks_match_python_control():
    """_pid_peaks (one batched solve for all plants) against python-control's feedback
    interconnection of each plant with PidGains.discrete, evaluated on the same grid, and the
    closed-loop poles of control.feedback."""
    rng = np.random.default_rng(5)
    m = G.platform()
    base = control.c2d(control.ss(m.A, m.B, m.C, np.zeros((1, 1))), G.DT, method="zoh")
    A, B, C = [], [], []
    for _ in range(4):
        f = rng.uniform(0.7, 1.3)
        A.append(np.asarray(base.A))
        B.append(f * np.asarray(base.B).reshape(-1))
        C.append(np.asarray(base.C).reshape(-1))
    A, B, C = np.array(A), np.array(B), np.array(C)
    g = PidGains(kp=-1.5, ki=-2.0, kd=-0.05, tf=0.03)
    w = np.geomspace(0.01, np.pi / G.DT, 300)
    ms, mt, ks, rho = _pid_peaks(A, B, C, g, G.DT, w)
    K = g.discrete(G.DT)
    z = np.exp(1j * w * G.DT)
    for i in range(4):
        P = control.ss(A[i], B[i].reshape(-1, 1), C[i].reshape(1, -1), 0.0, G.DT)
        S = control.feedback(control.tf([1.0], [1.0], G.DT), P * K)
        T = control.feedback(P * K, 1)
        KS = control.feedback(K, P)
        for val, sys_ in ((ms[i], S), (mt[i], T), (ks[i], KS)):
            ref = np.max(np.abs(np.asarray(sys_(z)).reshape(-1)))
            assert val == pytest.approx(ref, rel=PEAK_RTOL)
        assert rho[i] == pytest.approx(np.max(np.abs(control.poles(T))), rel=1e-6)


class _Cfg:
    def label(self):
        return "config 'x.toml'"


@pytest.mark.parametrize(("dm", "expected"), [(0.25, 1.4), (0.9, 1 / 0.9), (None, 1.4)])
def test_pid_targets_derived_from_the_disk_margin_requirement(dm, expected):
    """Ms = Mt = min(1.4, 1/alpha): with Ms + Mt <= 2/alpha, ||S - 1/2|| <= (Ms + Mt)/2 <= 1/alpha,
    i.e. the symmetric disk margin is at least alpha (checked here on the bound itself)."""
    from designer.defaults import Derived
    from designer.pipeline import _pid_targets
    from identification.errors import ConfigError

    derived = Derived()
    values = {"pid.ms": None, "pid.mt": None}
    t = _pid_targets(_Cfg(), values, derived, {"min_disk_margin": dm, "noise_to_control_gain": 50.0})
    assert t["ms"] == pytest.approx(expected) and t["mt"] == pytest.approx(expected)
    assert t["noise_to_control"] == 50.0
    assert set(derived.rules) == {"pid.ms", "pid.mt"} and "disk margin" in derived.rules["pid.ms"]
    if dm:
        assert 2.0 / (t["ms"] + t["mt"]) >= dm - 1e-12
    with pytest.raises(ConfigError, match="pid.ms"):
        _pid_targets(_Cfg(), {"pid.ms": 1.0, "pid.mt": None}, Derived(), {"min_disk_margin": dm})
