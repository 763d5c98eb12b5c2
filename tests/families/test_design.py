"""The whole chain on plant families of other time scales, from recordings alone.

For each family (``data/families/<name>``: fast resonant servo, slow thermal process with dead
time and an asymmetric 0-100 % actuator, lightly damped four-payload arm, open-loop unstable
plant recorded in closed loop) ``designer design`` runs on the family's config — which holds only
the recordings, the controller sample time, the actuator limits and the units — and the written
``gains.json`` is replayed through the deployable runtime against the **true** plant of every
payload (``tests/families/truth.py``: exact ZOH of the true transfer function with its dead time,
independent of the package): a load (input) step and an output step are rejected without
offset, the commands stay inside the actuator range, and the controller is certified. The real
DaISy robot-arm recording (no truth) must design and certify from its recording alone.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from designer.config import load_config
from designer.pipeline import run_design
from designer.runtime import Controller
from tests.families.truth import FAMILIES, TruePlant, load_family

#: Fewer interior points than the default (100) keep the test quick; the verdict still covers
#: every vertex.
INTERIOR = 20
#: Families with a known truth (synthetic recordings) and the real DaISy robot-arm recording.
#: The real-rig families (README of data/families) whose design passes today are included: the
#: conveyor (1 % white sensor noise, output-error data).
WITH_TRUTH = ("servo", "thermal", "arm", "unstable", "conveyor")
ALL = WITH_TRUTH + ("daisy_robot_arm",)

pytestmark = pytest.mark.slow  # a full design per family (15-60 s each on 2 cores)

#: Families whose design the certificate of what the data support refuses today (issue 15,
#: part 6: stable with every full-order identified model, robust to the uncertainty bound).
#: Strict: a fix shows up as XPASS, which fails, so this list cannot go stale. The refusal itself
#: is checked by tests/designer/analysis/test_data_certificate.py (servo, slow).
REFUSED = {
    "servo": ("the full ARX(10) models rise to |G| = 2-8 above the excited band, where the true "
              "plant rolls off; no tuning step stabilizes two of them (closed-loop spectral radius "
              "1.051 and 1.257 with the first design)"),
    "daisy_robot_arm": ("the robust-stability test against the data's uncertainty bound fails: |W T| "
                        "reaches 1256 at 1.609 rad/s, near the Nyquist frequency of dt = 1, where the "
                        "relative bound is large (the control model's gain is small there), and no "
                        "tuning step passes it"),
}


def _params(names):
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=REFUSED[n])) if n in REFUSED
            else n for n in names]


@cache
def _design(name: str):
    cfg = load_config(FAMILIES / name / "config.toml")
    cfg = replace(cfg, values={**cfg.values, "validation.interior_points": INTERIOR})
    return name, run_design(cfg)


@pytest.fixture(params=_params(ALL))
def family(request):
    return _design(request.param)


@pytest.fixture(params=_params(WITH_TRUTH))
def family_with_truth(request):
    return _design(request.param)


def _replay(ctrl: Controller, payload, *, load: float = 0.0, out: float = 0.0, n_quiet: int, n: int):
    plant = TruePlant(payload, dt=ctrl.dt)
    ctrl.reset()
    ys, us = [], []
    for k in range(n):
        y = plant.output() + (out if k >= n_quiet else 0.0)
        u = ctrl.step(y)
        plant.step(u, d=load if k >= n_quiet else 0.0)
        ys.append(y)
        us.append(u)
    return np.array(ys), np.array(us)


def _assert_rejects_steps_on_the_truth(ctrl: Controller, name: str, res, *, duration_factor: float):
    """Replay ``ctrl`` against the true plant of every payload of family ``name``: a load step and
    an output step of the validation's amplitudes, run for ``duration_factor`` times the load
    step's duration, are rejected without offset and the command stays inside the limits."""
    truth = load_family(name)
    scen = {s["name"]: s for s in res.validation_doc["scenarios"]}
    dt = ctrl.dt
    n_quiet = int(round(scen["load_step"]["onset_s"] / dt))
    n = int(round(duration_factor * scen["load_step"]["duration_s"] / dt))
    for pname, payload in truth.items():
        for kind, amp in (("load", scen["load_step"]["amplitude"]),
                          ("out", scen["output_step"]["amplitude"])):
            y, u = _replay(ctrl, payload, n_quiet=n_quiet, n=n, **{kind: amp})
            e = y - ctrl.y0
            peak = np.max(np.abs(e[n_quiet:]))
            tail = e[-max(5, n // 10):]
            # offset-free: the final error is a small fraction of the peak excursion (the true
            # plant is not any of the identified models, so "small" is 5 % rather than 2 %)
            assert abs(np.mean(tail)) <= 0.05 * peak + 1e-9, (name, pname, kind, np.mean(tail), peak)
            assert np.all(np.isfinite(u)) and np.all(u >= ctrl.u_min) and np.all(u <= ctrl.u_max)


def test_design_is_certified_and_passes_its_requirements(family):
    name, res = family
    lmi = res.gains_doc["lmi"]
    assert lmi["status"] == "certified", (name, res.failure)
    assert res.gains_doc["certificate"]["lmi"]["proved"], name
    assert res.validation_doc["verdict"]["lmi"]["pass"], (name,
                                                          res.validation_doc["verdict"]["lmi"]["failed"][:3])
    assert res.ok, (name, res.failure)


def test_replay_against_the_true_plant_rejects_steps_without_offset(family_with_truth):
    name, res = family_with_truth
    ctrl = Controller.from_dict(res.gains_doc, kind="lmi")  # refuses anything not certified + passing
    _assert_rejects_steps_on_the_truth(ctrl, name, res, duration_factor=1.0)


#: Families on which the PID tuner finds no gains (measured; strict, like REFUSED: a fix shows up
#: as XPASS). Not the LMI's refusals: the PID replay has its own list.
PID_REFUSED = {
    "arm": ("no PID found: the tuner's start (no vertex fits the half rule: lightly damped complex "
            "poles, so a slow PI) slowed by up to 1.5^40 never meets |S| <= 1.4, |T| <= 1.4 and the "
            "closed-loop stability of every vertex"),
    "unstable": ("no PID found: the plant is open-loop unstable, and the tuner's start (a slow PI, "
                 "slowed further until it meets the constraints) leaves it unstable at every gain scale"),
}


@pytest.fixture(params=[pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=PID_REFUSED[n]))
                        if n in PID_REFUSED else n for n in WITH_TRUTH])
def family_pid(request):
    return _design(request.param)


def test_pid_replay_against_the_true_plant_rejects_steps_without_offset(family_pid):
    """The robust PID(F) baseline of gains.json (kind "pid"), replayed like the LMI against the
    true plant of every payload: it exists (the tuner found gains meeting |S| <= pid.ms on every
    identified plant), rejects the load and output steps without offset (integral action, the
    true plant is none of the models: 5 % of the peak) and keeps the command inside the limits.
    It is loaded whether or not it passed its verdict (a PID slower than the LMI's requirements is
    still a working baseline): ``allow_unverified`` only when the verdict failed."""
    import warnings

    from designer.runtime import UnverifiedGainsWarning

    name, res = family_pid
    pid = res.gains_doc.get("pid") or {}
    assert "kp" in pid, (name, pid.get("status"), (pid.get("tuning") or {}).get("reason"))
    passed = res.gains_doc["verdict"]["pid"]["pass"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnverifiedGainsWarning)
        ctrl = Controller.from_dict(res.gains_doc, kind="pid", allow_unverified=not passed)
    # the PID is slower than the LMI the scenarios were sized for: four times the duration
    _assert_rejects_steps_on_the_truth(ctrl, name, res, duration_factor=4.0)
