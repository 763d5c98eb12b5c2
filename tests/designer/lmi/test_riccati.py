"""Single-vertex H∞ / H2 optimal state feedback equals the Riccati solutions.

References: COMPleib HE1 and DIS1 (stored optima computed by scipy Riccati, independent of any
LMI, ``data/plants/compleib``), recomputed here by scipy, and the two-mass-spring benchmark of
Wie & Bernstein (1992) with its Riccati optima computed in the test (see ``refs``).
"""

import numpy as np
import pytest

from designer.lmi.synthesis import synthesize

from .refs import compleib, riccati_h2, riccati_hinf, spec_single, two_mass_spring

#: Issue 3: LMI optimum vs Riccati optimum, relative.
RICCATI_RTOL = 1e-4
#: Our scipy recomputation vs the stored COMPleib optima.
STORED_RTOL = 1e-6
#: Accuracy of the Riccati references themselves (the bisection accepts a level when the game
#: ARE residual is below 1e-6 relative), for "no gain beats the optimum".
REF_ACCURACY = 1e-6

PLANTS = {
    "HE1": lambda: compleib("HE1"),
    "DIS1": lambda: compleib("DIS1"),
    "two-mass-spring": two_mass_spring,
}


@pytest.mark.parametrize("name", ["HE1", "DIS1"])
def test_scipy_riccati_reproduces_stored_compleib_optima(name):
    p = compleib(name)
    ref = p["reference"]
    args = (p["A"], p["B1"], p["B2"], p["C1"], p["D12"])
    np.testing.assert_allclose(riccati_h2(*args), ref["h2_optimal_state_feedback"], rtol=STORED_RTOL)
    np.testing.assert_allclose(riccati_hinf(*args), ref["hinf_optimal_state_feedback"], rtol=STORED_RTOL)


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("norm", ["hinf", "h2"])
def test_lmi_optimum_equals_riccati(name, norm):
    p = PLANTS[name]()
    args = (p["A"], p["B1"], p["B2"], p["C1"], p["D12"])
    assert np.linalg.matrix_rank(p["D12"]) == p["D12"].shape[1]  # D12 full column rank
    if norm == "hinf":
        ref = riccati_hinf(*args)
        obj = {"hinf_weight": 1.0, "h2_weight": 0.0, "minimize_gain": False}  # the optimum itself
    else:
        ref = riccati_h2(*args)
        obj = {"hinf_weight": 0.0, "h2_weight": 1.0}
    if "reference" in p:  # the stored COMPleib optimum is a second, independent reference
        stored = p["reference"][f"{norm}_optimal_state_feedback"]
        np.testing.assert_allclose(ref, stored, rtol=STORED_RTOL)
    res = synthesize(spec_single(p, obj))
    assert res.status == "certified", res.certification.failed()
    # the bound proved by the LMI certificate and the actual norm of the returned K
    np.testing.assert_allclose(res.bounds[norm], ref, rtol=RICCATI_RTOL)
    actual = getattr(res.vertices[0], norm)
    np.testing.assert_allclose(actual, ref, rtol=RICCATI_RTOL)
    assert actual >= ref * (1 - REF_ACCURACY)  # no gain can beat the Riccati optimum
    assert res.K.shape == (p["B2"].shape[1], p["A"].shape[0])


@pytest.mark.parametrize("name", list(PLANTS))
def test_default_hinf_design_gives_up_one_percent_for_a_small_gain(name):
    p = PLANTS[name]()
    args = (p["A"], p["B1"], p["B2"], p["C1"], p["D12"])
    ref = riccati_hinf(*args)
    res = synthesize(spec_single(p, {"hinf_weight": 1.0, "h2_weight": 0.0}))
    assert res.status == "certified", res.certification.failed()
    np.testing.assert_allclose(res.optimum["hinf"], ref, rtol=RICCATI_RTOL)  # the optimal level
    assert res.bounds["hinf"] <= 1.01 * res.optimum["hinf"] * (1 + 1e-6)  # what was given up
    assert res.vertices[0].hinf <= res.bounds["hinf"] * (1 + 1e-9)
    g = res.gain
    assert g["minimized"] and g["norm"] <= g["norm_before"] and g["suboptimality"] == 0.01
    np.testing.assert_allclose(g["norm"], np.linalg.norm(res.K, 2), rtol=1e-12)
