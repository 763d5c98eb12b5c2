"""The certificate of what the data support (designer.analysis.data_certificate): the hull, the
full-order models, and the small-gain test against the uncertainty bound.

References: closed forms (a one-sample-delay plant under a delayed proportional controller, whose
``max |T|`` is known exactly), closed-loop poles from python-control (``control.feedback``),
and a dense direct evaluation of the rational function on the unit circle (numpy ``polyval``).
"""

import math
from types import SimpleNamespace

import control
import numpy as np
import pytest

from designer.analysis.data_certificate import (
    data_certificate,
    full_model_stability,
    robust_stability,
    weighted_peak,
)
from designer.analysis.loop import certify_vertices
from designer.control.deploy import closed_loop_matrix
from identification.sampled import SampledModel
from identification.uncertainty import UncertaintyBound

DT = 0.01
#: Just below / just above the closed-form threshold.
BELOW, ABOVE = 0.999, 1.001
#: Spectral radii agree with python-control's poles to rounding.
RADIUS_RTOL = 1e-9
#: The dense reference grid (spacing 1.6e-6 rad) samples a peak of half-width 1e-3 rad to this.
DENSE_RTOL = 1e-6


def _delayed_p(k):
    """u[k] = −k y[k−1] in the runtime's controller form: ξ+ = y, u = −k ξ."""
    return {"F": [[0.0]], "Gu": [[0.0]], "Gy": [[1.0]], "K": [[-k]]}


def _constant_bound(c, name="p"):
    w = np.logspace(-1, math.log10(math.pi / DT), 40)
    return UncertaintyBound(w, np.full(w.size, c), {}, "constant", name=name)


@pytest.mark.parametrize("factor, proved", [(BELOW, True), (ABOVE, False)])
def test_small_gain_against_the_closed_form_threshold(factor, proved):
    # G = b/z, K = −k/z: T at the plant input is M = −kb/(z² + kb); on |z| = 1 its peak is
    # kb/(1 − kb) at z² = −1 (ω = π/(2 dt)), so a constant |W| = c passes iff c < (1 − kb)/kb
    b, k = 0.4, 2.0
    kb = k * b
    c_star = (1 - kb) / kb
    plant = (np.array([[0.0]]), np.array([[b]]), np.array([[1.0]]))
    res = robust_stability(_delayed_p(k), [("p", plant)], [_constant_bound(factor * c_star)], DT)
    assert res.proved is proved
    row = res.rows[0]
    assert row["sampled_peak"] == pytest.approx(factor, rel=2e-3)
    assert row["at_rad_s"] == pytest.approx(math.pi / (2 * DT), rel=2e-3)
    if proved:
        assert factor <= res.worst < 1.0
    else:
        assert "NOT proved" in res.statement and "'p'" in res.statement


def test_inter_sample_bound_covers_a_sharp_resonance_off_the_grid():
    # M(z) = 1/(z² − 2r cos θ0 z + r²), r = 0.999: a peak about 1e-3 rad/sample wide
    r, th0 = 0.999, 1.2345
    A = np.array([[2 * r * np.cos(th0), -r * r], [1.0, 0.0]])
    B, C, D = np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]]), np.zeros((1, 1))
    th = np.linspace(0.0, np.pi, 2_000_001)
    z = np.exp(1j * th)
    den = np.polyval([1.0, -2 * r * np.cos(th0), r * r], z)
    # a frequency-dependent weight: log-linear table (rad/s at dt = 1 s)
    f = np.array([0.01, 0.5, 1.0, 2.0, np.pi])
    tab = np.array([0.2, 0.3, 0.5, 0.4, 2.0])

    def W(w):
        return np.interp(np.log(np.clip(w, f[0], f[-1])), np.log(f), tab)

    true_peak = float(np.max(W(th) / np.abs(den)))
    for scale, ok in ((BELOW, True), (ABOVE, False)):
        s = scale / true_peak
        pk = weighted_peak(A, B, C, D, lambda w, s=s: s * W(w), 1.0, breaks=f)
        assert pk.verified is ok
        if ok:
            assert scale * (1 - DENSE_RTOL) <= pk.upper < 1.0  # an upper bound of the dense-grid peak
            assert pk.sampled <= scale * (1 + DENSE_RTOL)
        else:
            assert pk.refuted


def test_a_loop_unstable_with_its_control_model_is_not_robust():
    plant = (np.array([[0.0]]), np.array([[0.4]]), np.array([[1.0]]))
    res = robust_stability(_delayed_p(3.0), [("p", plant)], [_constant_bound(0.01)], DT)  # kb = 1.2
    assert not res.proved and "unstable nominally" in res.statement


def _design_that_destabilizes_a_full_model():
    """Control model x+ = 0.9 x + 0.1 u; the full model has two more samples of dead time."""
    k = 5.0
    section = _delayed_p(k)
    G_c = SampledModel.from_discrete([[0.9]], [[0.1]], [[1.0]], [[0.0]], DT, label="control")
    G_f = SampledModel.from_discrete([[0.9]], [[0.1]], [[1.0]], [[0.0]], DT, delay_samples=2, label="heavy")
    K = control.ss([[0.0]], [[1.0]], [[-k]], [[0.0]], DT)  # ξ+ = y, u = −k ξ
    return section, G_c, G_f, K


def test_a_design_that_destabilizes_a_full_order_model_is_refused():
    section, G_c, G_f, K = _design_that_destabilizes_a_full_model()
    # reference: python-control's closed-loop poles of u = K y around each plant
    ref = {}
    for name, g in (("control", G_c), ("heavy", G_f)):
        poles = control.poles(control.feedback(control.ss(*g.augmented(), np.zeros((1, 1)), DT), K, sign=+1))
        ref[name] = float(np.max(np.abs(poles)))
    assert ref["control"] < 1.0 < ref["heavy"]
    full = full_model_stability(section, [("light", G_c), ("heavy", G_f)], DT)
    assert not full.proved
    assert full.worst == pytest.approx(ref["heavy"], rel=RADIUS_RTOL)
    assert full.worst_at == "heavy" and "full-order model 'heavy'" in full.statement
    assert "'light'" not in full.statement.split(" of each")[0]  # only the failing model is accused
    hull = certify_vertices(np.array([closed_loop_matrix(G_c, section, DT)]), plant_set="the control model")
    assert hull.proved
    robust = robust_stability(section, [("light", G_c)], [_constant_bound(0.05, "light")], DT)
    cert = data_certificate(hull, full, robust)
    assert not cert.proved and cert.method == "not proved"
    assert "NOT certified: full_models failed" in cert.statement and "'heavy'" in cert.statement
    names = [s["name"] for s in cert.sets_dicts()]
    assert names == ["hull", "full_models", "uncertainty"]
    assert cert.to_dict()["sets"][1]["worst"] == pytest.approx(ref["heavy"], rel=RADIUS_RTOL)
    # the pipeline: not certified, and the tuning counts it as a failed try
    from designer.pipeline import _lmi_status, _Tuned

    ok = SimpleNamespace(status="certified")
    status, stages = _lmi_status(ok, ok, cert)
    assert status == "uncertified" and stages["deployed_loop"] == "not proved"
    tuned = _Tuned(1.0, None, None, ok, ok, section, cert, [], [0.0], [1.0])
    assert not tuned.proved and not tuned.meets({})
    # with a stable full model the same design is certified on all three sets
    full_ok = full_model_stability(section, [("light", G_c)], DT)
    assert data_certificate(hull, full_ok, robust).proved


@pytest.mark.slow
def test_servo_family_is_retuned_or_honestly_not_certified():
    """The servo (data/families/servo): the deployed loop is certified only when every full-order
    identified model is stable with it; python-control's closed-loop poles of each full ARX model
    (models.json) with the deployed controller (gains.json) are the reference."""
    from designer.config import load_config
    from designer.control.deploy import controller_state_space
    from designer.pipeline import run_design
    from tests.families.truth import FAMILIES

    res = run_design(load_config(FAMILIES / "servo" / "config.toml"))
    gains = res.gains_doc
    cert = gains["certificate"]["lmi"]
    dt = gains["dt"]
    Ac, By, _, Cc, Dy = controller_state_space(gains["lmi"]["controller"], dt)
    K = control.ss(Ac, By, Cc, Dy, dt)
    radii = {}
    for m in res.models_doc["models"]:
        assert m["dt"] == pytest.approx(dt)  # the ARX model is the plant at the controller rate
        a, b, nk = m["arx"]["a"], m["arx"]["b"], m["arx"]["nk"]
        num = np.r_[np.zeros(nk), b]
        den = np.r_[1.0, a]
        n = max(num.size, den.size)
        G = control.tf(np.r_[num, np.zeros(n - num.size)], np.r_[den, np.zeros(n - den.size)], dt)
        radii[m["name"]] = float(np.max(np.abs(control.poles(control.feedback(G, K, sign=+1)))))
        assert m["uncertainty"]["median_in_band"] < 0.5
    unstable = [n for n, r in radii.items() if r >= 1.0]
    sets = {s["name"]: s for s in cert["sets"]}
    assert set(sets) == {"hull", "full_models", "uncertainty"}
    if cert["proved"]:
        assert not unstable and gains["lmi"]["status"] == "certified"
    else:
        assert gains["lmi"]["status"] != "certified" and not res.ok
        assert sets["full_models"]["proved"] is (not unstable)
        for n in unstable:
            assert f"full-order model '{n}'" in cert["statement"]


def test_far_from_normal_loop_is_verified_on_a_small_grid():
    # M(z) = C (zI − A)⁻¹ B = 1/(z − 0.5)² with a coupling of 1e4: ‖(zI − A)⁻¹‖ ~ 4e4 on the
    # circle, so the resolvent bound alone cannot cover a cell; the Lipschitz bound does.
    # Closed form: max |M| = 1/(1 − 0.5)² = 4 at z = 1.
    A = np.array([[0.5, 1e4], [0.0, 0.5]])
    B, C, D = np.array([[0.0], [1.0]]), np.array([[1e-4, 0.0]]), np.zeros((1, 1))
    for scale, ok in ((BELOW, True), (ABOVE, False)):
        pk = weighted_peak(A, B, C, D, lambda w, c=scale / 4.0: np.full(np.shape(w), c), 1.0)
        assert pk.verified is ok and pk.refuted is (not ok)
        assert pk.sampled == pytest.approx(scale, rel=1e-9)
        if ok:
            assert pk.points < 5000


def test_a_reported_uncertainty_set_does_not_gate_but_is_stated():
    section, G_c, _, _ = _design_that_destabilizes_a_full_model()
    hull = certify_vertices(np.array([closed_loop_matrix(G_c, section, DT)]), plant_set="the control model")
    full = full_model_stability(section, [("light", G_c)], DT)
    robust = robust_stability(section, [("light", G_c)], [_constant_bound(1e3, "light")], DT)
    assert not robust.proved
    assert not data_certificate(hull, full, robust).proved
    cert = data_certificate(hull, full, robust, require_robust=False)
    assert cert.proved and "it does NOT hold" in cert.statement
    assert [s["proved"] for s in cert.sets_dicts()] == [True, True, False]
