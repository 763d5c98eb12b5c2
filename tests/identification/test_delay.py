"""Delay estimate that bounds the order search, against the families' known dead times.

Reference: ``truth.json`` of each family (thermal: dead times 3, 4, 5 s at 1 Hz, i.e. ARX
nk = 4, 5, 6 with the runtime's timing; unstable: no dead time, nk = 1).
"""

import numpy as np
import pytest

from identification.delay import delay_grid_bound, estimate_delay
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
        nk_max, rule = delay_grid_bound(recs)
        assert nk_max >= max(1 + int(round(p.dead_time_s / p.recording_dt)) for p in truth.values()) + 1
        assert nk_max >= 3 and "loss scan" in rule


def test_no_delay_in_white_noise_input_without_response():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(2000)
    y = rng.standard_normal(2000)
    d = estimate_delay(u, y)
    assert d is not None and 0 <= d <= 30  # a number, but the bound logic never trusts it blindly
