"""The sampled output-feedback certificate against simulation of the deployed controller.

Reference: the closed-loop spectral radius ρ predicts the asymptotic growth rate
|e[k]| ~ ρ^k of the linear loop; the compiled simulator running the runtime's arithmetic must
show that rate (no saturation: tiny initial state).
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from designer.config import config_from_dict
from designer.pipeline import _sampled_loop_radius, run_design
from designer.simulation.closed_loop import simulate_lti_batch
from designer.simulation.scenarios import interior_plants
from tests.conftest import PLATFORM_DATA

RATE_RTOL = 0.05  # on log(rho) per sample; the envelope estimate sees the other modes too


def _design(observer_alpha):
    doc = tomllib.loads((PLATFORM_DATA / "config.toml").read_text())
    doc["lmi"]["observer"]["alpha"] = observer_alpha
    doc["validation"]["interior_points"] = 0
    doc["rfl"]["compare_thesis"] = False
    return run_design(config_from_dict(doc, source=Path(PLATFORM_DATA / "config.toml").resolve()))


@pytest.mark.parametrize(("observer_alpha", "stable"), [(5.0, True), (15.0, False)])
def test_spectral_radius_predicts_simulated_growth(observer_alpha, stable):
    res = _design(observer_alpha)
    g = res.gains_doc
    assert g["lmi"]["stages"]["deployed_loop"]["stable"] is stable
    assert (g["lmi"]["status"] == "certified") is stable  # certification includes the loop
    v = res.validation_doc["plants"]
    assert len(v) == 3
    A = [np.array(m.canonical.A) for m in res.models]
    vertices = [(m.canonical.A, m.canonical.B, m.canonical.C, m.canonical.D) for m in res.models]
    plants = interior_plants(vertices, [m.name for m in res.models], count=0, seed=0)
    rho = _sampled_loop_radius(plants, g, g["dt"])
    dt, T = g["dt"], 6.0
    x0 = 1e-14 * np.ones((len(A), 3))  # unstable loops grow ~1e8 in T: stay far from saturation
    resp = simulate_lti_batch(plants.arrays, g, kind="lmi", t_final=T, x0=x0)
    assert np.all(resp.stats["sat_fraction"] == 0.0)
    k1, k2 = int(2.0 / dt), int(T / dt) - 1
    for s in range(len(A)):
        e = np.abs(resp.e[s])
        # envelope growth per sample from the peaks of two windows (oscillating modes)
        w = int(0.5 / dt)
        rate = (np.log(e[k2 - w:k2].max()) - np.log(e[k1 - w:k1].max())) / (k2 - k1)
        assert rate == pytest.approx(np.log(rho[s]), rel=RATE_RTOL, abs=2e-4)
