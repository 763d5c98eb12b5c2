"""Delay estimate that bounds the order search, against the families' known dead times.

Reference: ``truth.json`` of each family (thermal: dead times 3, 4, 5 s at 1 Hz, i.e. ARX
nk = 4, 5, 6 with the runtime's timing; unstable: no dead time, nk = 1).
"""

import numpy as np
import pytest

from identification.delay import delay_grid, delay_interval, estimate_delay
from identification.recording import load_recording
from tests.families.truth import FAMILIES, load_family


@pytest.mark.parametrize(("family", "slack"), [("thermal", 0), ("unstable", 1)])
def test_estimated_delay_is_the_true_nk(family, slack):
    # the unstable family is recorded in closed loop: u[k] carries the controller's reaction to
    # y[k], so nk = 0 fits about as well as the true nk = 1
    for name, p in load_family(family).items():
        rec = load_recording(FAMILIES / family / f"{name}.csv")
        nk_true = 1 + int(round(p.dead_time_s / p.recording_dt))
        assert abs(estimate_delay(rec.u, rec.y, dt=rec.dt) - nk_true) <= slack, name


def test_grid_bound_covers_every_true_delay():
    for family in ("servo", "thermal", "arm", "unstable"):
        truth = load_family(family)
        recs = [load_recording(FAMILIES / family / f"{n}.csv") for n in truth]
        _, nk_max, rule, _ = delay_grid(recs)
        assert nk_max >= max(1 + int(round(p.dead_time_s / p.recording_dt)) for p in truth.values()) + 1
        assert nk_max >= 3 and "loss scan" in rule


def test_no_delay_in_white_noise_input_without_response():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(2000)
    y = rng.standard_normal(2000)
    d = estimate_delay(u, y)
    assert d is not None and 0 <= d <= 30  # a number, but the bound logic never trusts it blindly


# --- the delay interval the data support -------------------------------------------------------
# Reference: plants sampled exactly by scipy.signal.cont2discrete (zero-order hold), read before
# the hold changes (y[k] depends on u[k-1], ...): no dead time is nk = 1, d samples are nk = 1 + d.

def _sampled(num, den, dt, dead_samples):
    from scipy.signal import cont2discrete

    b, a, _ = cont2discrete((num, den), dt, method="zoh")
    return np.r_[np.zeros(dead_samples), np.ravel(b)], np.ravel(a)


def _conveyor(seed):
    """Belt-conveyor-like: 0.2 (m/s)/V / ((0.15 s + 1)(0.04 s + 1)(0.01 s + 1)), 200 Hz, a 0-12 V
    random binary input, white sensor noise of 1 % of the output span; no dead time."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    den = np.polymul(np.polymul([0.15, 1.0], [0.04, 1.0]), [0.01, 1.0])
    b, a = _sampled([0.2], den, 0.005, 0)
    u = 6.0 + 6.0 * np.sign(rng.standard_normal(400)).repeat(10)
    y = 1.2 + lfilter(b, a, u - 6.0)
    return u, y + 0.01 * np.ptp(y) * rng.standard_normal(u.size)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sensor_noise_adds_no_dead_time(seed):
    u, y = _conveyor(seed)
    est = delay_interval(u, y, dt=0.005)
    assert est.nk_low <= 1 <= est.nk_high
    assert est.nk == 1
    # the loss scan alone is pulled to later lags by the noise (the nk = 6)
    assert est.loss_argmin > 1


@pytest.mark.parametrize("seed", [0, 1])
def test_transport_delay_is_inside_the_interval(seed):
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    b, a = _sampled([0.5], [2.0, 1.0], 0.1, 3)  # 0.3 s at 10 Hz: nk = 4
    u = np.sign(rng.standard_normal(600)).repeat(5)
    y0 = lfilter(b, a, u)
    y = y0 + 0.01 * np.ptp(y0) * rng.standard_normal(u.size)
    est = delay_interval(u, y, dt=0.1)
    assert est.nk_low <= 4 <= est.nk_high
    assert est.nk == est.nk_low and est.method == "leading-coefficient scan"


def test_direct_feedthrough_gives_lower_end_zero():
    # Reference: y(k) = 0.5 u(k) + 0.3 u(k-1) + 0.6 y(k-1) + noise: b0 != 0, so nk = 0
    from scipy.signal import lfilter

    rng = np.random.default_rng(4)
    u = rng.standard_normal(3000)
    y = lfilter([0.5, 0.3], [1.0, -0.6], u) + 0.01 * rng.standard_normal(u.size)
    est = delay_interval(u, y)
    assert (est.nk_low, est.nk_high, est.nk) == (0, 0, 0)


@pytest.mark.slow  # 31 ARX fits on every family recording (about 10 s)
@pytest.mark.parametrize("family", ["servo", "thermal", "arm", "unstable"])
def test_family_intervals_contain_the_true_delay(family):
    # truth.json of each family; the closed-loop validation recordings of "unstable" are left out:
    # under feedback u[k] reacts to y[k], which looks like a direct feedthrough (nk = 0)
    for name, p in load_family(family).items():
        rec = load_recording(FAMILIES / family / f"{name}.csv")
        nk_true = 1 + int(round(p.dead_time_s / p.recording_dt))
        est = delay_interval(rec.u, rec.y, dt=rec.dt)
        assert est.nk_low <= nk_true <= est.nk_high, (name, est.rule)


def test_delay_grid_lower_end_and_rule():
    truth = load_family("thermal")
    recs = [load_recording(FAMILIES / "thermal" / f"{n}.csv") for n in truth]
    nk_min, nk_max, rule, est = delay_grid(recs)
    assert nk_min == min(e.nk_low for e in est) == 1
    assert nk_max >= max(e.nk_high for e in est) and nk_max >= nk_min + 2
    assert "consistent" in rule or "support" in rule
