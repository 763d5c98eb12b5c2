"""Polytope construction: common canonical basis, one common conditioning transform, discrete
vertices with input memory, the integrator augmentation, checks and warnings.

References: python-control frequency responses of the models themselves (``frequency_response``
of the transfer functions, evaluated from their polynomial coefficients), exact ZOH models
(``identification.sampled.SampledModel``), and convex combinations recomputed with numpy.
"""

import warnings

import control
import numpy as np
import pytest

from designer.lmi.polytope import Polytope, Vertex, basis_mismatch, row_col_norm_ratio
from identification.continuous import tustin_d2c
from identification.errors import DesignerWarning, DimensionError
from identification.sampled import SampledModel

from .refs import robot_arm_models, thesis_models

#: Frequency-response agreement of two realizations of one transfer function.
FRESP_RTOL = 1e-9
W = np.logspace(-2, 3, 60)


def fresp(A, B, C, D, w=W, dt=0.0):
    n = A.shape[0]
    s = 1j * w if dt == 0 else np.exp(1j * w * dt)
    return np.array([C @ np.linalg.solve(si * np.eye(n) - A, B) + D for si in s])


def tf_resp(mdl, w=W):
    return np.squeeze(control.frequency_response(control.tf(mdl), w).complex)


def test_canonical_basis_preserves_transfer_functions():
    models = thesis_models()
    poly = Polytope.from_models(models, labels=["none", "sym", "asym"], basis="canonical")
    assert poly.basis == "controllable_canonical" and poly.n == 3 and poly.m == 1
    assert poly.transform is None
    for v, mdl in zip(poly.vertices, models, strict=True):
        # companion structure with B = e_n (identification.controllable_canonical)
        np.testing.assert_array_equal(v.A[:-1], np.eye(3)[1:])
        np.testing.assert_array_equal(v.B2.ravel(), [0, 0, 1])
        np.testing.assert_allclose(np.squeeze(fresp(v.A, v.B2, v.C1, v.D12)), tf_resp(mdl), rtol=FRESP_RTOL)


def _plants():
    s = control.tf("s")
    return {
        "thesis": thesis_models(),
        "integrating": [1 / (s * (s + k)) for k in (1.0, 2.0, 3.0)],
        "unstable": [(s + 2) / ((s - a) * (s + 5)) for a in (0.5, 1.0)],
        "robot arm (10th order)": [tustin_d2c(m) for m in robot_arm_models(segments=2)],
    }


@pytest.mark.parametrize("name", list(_plants()))
def test_common_transform_keeps_every_transfer_function(name):
    models = _plants()[name]
    poly = Polytope.from_models(models)
    can = Polytope.from_models(models, basis="canonical")
    assert poly.basis == "balanced_canonical" and poly.transform is not None
    assert poly.basis_info["transform"]["method"] == "balanced"
    w = np.logspace(-2, 2, 40)
    for v, mdl in zip(poly.vertices, models, strict=True):
        # the vertex in the new basis against the model's own transfer function
        np.testing.assert_allclose(np.squeeze(fresp(v.A, v.B2, v.C1, v.D12, w)), tf_resp(mdl, w),
                                   rtol=FRESP_RTOL, atol=1e-12)
    # one transform for all: x_canonical = T x maps every vertex matrix
    T = poly.transform
    for v, c in zip(poly.vertices, can.vertices, strict=True):
        np.testing.assert_allclose(T @ v.A, c.A @ T, atol=1e-9 * np.abs(c.A @ T).max())
        np.testing.assert_allclose(T @ v.B2, c.B2, atol=1e-12 * max(1, np.abs(c.B2).max()))
        np.testing.assert_allclose(v.C2, c.C2 @ T, atol=1e-12 * np.abs(c.C2 @ T).max())


@pytest.mark.parametrize("name", ["thesis", "robot arm (10th order)"])
def test_transform_maps_the_polytope_onto_itself(name):
    # the transformed combination of the vertices equals the transform of the combination
    models = _plants()[name]
    poly = Polytope.from_models(models)
    can = Polytope.from_models(models, basis="canonical")
    T, Ti = poly.transform, np.linalg.inv(poly.transform)
    rng = np.random.default_rng(1)
    for w in poly.random_weights(5, rng):
        a, b = poly.at(w), can.at(w)
        np.testing.assert_allclose(a.A, Ti @ b.A @ T, atol=1e-9 * np.abs(a.A).max())
        np.testing.assert_allclose(a.C1, b.C1 @ T, atol=1e-9 * np.abs(a.C1).max())
        np.testing.assert_allclose(a.B2, Ti @ b.B2, atol=1e-9 * np.abs(a.B2).max())


def test_balanced_basis_improves_conditioning_of_the_robot_arm():
    models = _plants()["robot arm (10th order)"]
    poly = Polytope.from_models(models)
    can = Polytope.from_models(models, basis="canonical")
    assert poly.conditioning() < 0.5 * can.conditioning()
    assert poly.basis_info["row_col_norm_ratio"] == row_col_norm_ratio(poly.vertices)


def test_canonical_gain_maps_back():
    poly = Polytope.from_models(thesis_models())
    K = np.array([[1.0, -2.0, 3.0]])
    Kc = poly.canonical_gain(K)
    x = np.array([0.3, -0.1, 0.7])
    np.testing.assert_allclose(Kc @ (poly.transform @ x), K @ x, rtol=1e-12)


def test_default_channels_of_thesis_section_5_5():
    poly = Polytope.from_models(thesis_models(), rho=0.3, state_weight=[1.0, 2.0, 3.0], basis="canonical")
    for v in poly.vertices:
        np.testing.assert_array_equal(v.B1, v.B2)  # w enters like u
        np.testing.assert_array_equal(v.C1, v.Cy)  # z_inf = y
        np.testing.assert_array_equal(v.D11, v.D12)  # ... including the feedthrough
        np.testing.assert_array_equal(v.C2, np.vstack([np.diag([1.0, 2.0, 3.0]), np.zeros((1, 3))]))
        np.testing.assert_array_equal(v.D22, [[0], [0], [0], [0.3]])  # z2 = [W x; rho u]
    p0 = Polytope.from_models(thesis_models(), feedthrough_disturbance=False)
    assert all(not np.any(v.D11) for v in p0.vertices)


def test_unequal_orders_are_rejected():
    models = thesis_models()
    with pytest.raises(DimensionError, match="order"):
        Polytope.from_models([models[0], control.tf([1.0], [1.0, 2.0])])
    with pytest.raises(DimensionError, match="labels"):
        Polytope.from_models(models, labels=["a"])


def test_uncontrollable_vertex_warns():
    A = np.diag([-1.0, -2.0])
    v = Vertex(A=A, B1=np.ones((2, 1)), B2=np.array([[1.0], [0.0]]), C1=np.ones((1, 2)),
               D11=np.zeros((1, 1)), D12=np.zeros((1, 1)), label="u")
    with pytest.warns(DesignerWarning, match="not controllable"):
        Polytope((v,)).check_controllability()


def test_basis_mismatch_detects_similarity_transformed_vertices():
    poly = Polytope.from_models(thesis_models(), basis="canonical")
    assert basis_mismatch(poly.vertices) == []  # one common basis: no evidence
    rng = np.random.default_rng(7)
    T = rng.normal(size=(3, 3))
    moved = [poly.vertices[0], poly.vertices[1].transformed(T), poly.vertices[2]]
    msgs = basis_mismatch(moved)
    assert msgs and all("different state bases" in m for m in msgs)
    v, w = poly.vertices[1], moved[1]
    np.testing.assert_allclose(fresp(w.A, w.B2, w.C1, w.D12), fresp(v.A, v.B2, v.C1, v.D12), rtol=1e-7)


def test_from_spec_round_trip_and_warning_on_foreign_bases():
    poly = Polytope.from_models(thesis_models(), labels=["a", "b", "c"])
    spec = poly.to_spec()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignerWarning)  # a common basis by construction: no warning
        back = Polytope.from_spec(spec)
    assert back.basis == "balanced_canonical"
    for v, w in zip(poly.vertices, back.vertices, strict=True):
        np.testing.assert_array_equal(v.A, w.A)
        np.testing.assert_array_equal(v.C2, w.C2)
    T = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0], [1.0, 0.0, 1.0]])
    spec2 = Polytope((poly.vertices[0], poly.vertices[1].transformed(T)), basis="user").to_spec()
    with pytest.warns(DesignerWarning, match="different state bases"):
        Polytope.from_spec(spec2)


def test_balancing_scaling_keeps_transfer_functions():
    poly = Polytope.from_models(thesis_models(), basis="canonical")
    t = poly.balancing_scaling()
    assert np.all(t > 0) and np.all(np.log2(t) == np.round(np.log2(t)))  # exact powers of two
    sp = poly.transformed(np.diag(t))
    for v, w in zip(poly.vertices, sp.vertices, strict=True):
        np.testing.assert_allclose(fresp(w.A, w.B1, w.C2, np.zeros((4, 1))),
                                   fresp(v.A, v.B1, v.C2, np.zeros((4, 1))), rtol=1e-12)


def test_convex_combination_and_dirichlet_weights():
    poly = Polytope.from_models(thesis_models())
    mid = poly.at([1, 1, 0])
    np.testing.assert_allclose(mid.A, 0.5 * (poly.vertices[0].A + poly.vertices[1].A))
    W = poly.random_weights(50, np.random.default_rng(0))
    assert W.shape == (50, 3) and np.allclose(W.sum(axis=1), 1) and np.all(W >= 0)


# ---------------------------------------------------------------------------------------
# discrete vertices (SampledModel) and the integrator
# ---------------------------------------------------------------------------------------
def sampled_models(dt=0.05, dead=(0.0, 0.12, 0.07)):
    """Exact ZOH (with dead time) of the thesis models in their controllable canonical form."""
    from identification.continuous import controllable_canonical

    out = []
    for k, (mdl, tau) in enumerate(zip(thesis_models(), dead, strict=True)):
        cc = controllable_canonical(mdl)
        out.append(SampledModel.from_continuous(cc.A, cc.B, cc.C, cc.D, dt, dead_time_s=tau, label=f"m{k}"))
    return out


def test_from_sampled_keeps_memory_states_and_transfer_functions():
    models = sampled_models()
    poly = Polytope.from_sampled(models)
    can = Polytope.from_sampled(models, basis="canonical")
    n, mem = models[0].n, max(m.memory for m in models)
    assert poly.dt == 0.05 and poly.plant_states == n and poly.n == n + mem
    assert poly.layout == (("plant", n), ("memory", mem)) and poly.basis == "sampled_balanced"
    T = poly.transform
    np.testing.assert_array_equal(T[n:, n:], np.eye(mem))  # block-diagonal: memory kept
    np.testing.assert_array_equal(T[:n, n:], 0)
    np.testing.assert_array_equal(T[n:, :n], 0)
    w = np.linspace(0.1, 0.99 * np.pi / 0.05, 40)
    for v, c, m in zip(poly.vertices, can.vertices, models, strict=True):
        # reference: python-control's response of the SampledModel (padded to the same memory)
        ref = np.squeeze(control.frequency_response(m.transfer_function(), w).complex)
        np.testing.assert_allclose(np.squeeze(fresp(v.A, v.B2, v.C1, np.zeros((1, 1)), w, dt=0.05)), ref,
                                   rtol=FRESP_RTOL, atol=1e-12)
        np.testing.assert_array_equal(v.B2[n:], c.B2[n:])  # the memory rows are the raw shift
        np.testing.assert_array_equal(v.A[n:, n:], c.A[n:, n:])


def test_from_sampled_rejects_mixed_orders_and_rates():
    a, b, _ = sampled_models()
    bad = SampledModel(b.Phi[:2, :2], b.Gamma[:2], b.H[:, :2], b.J, b.dt, label="short")
    with pytest.raises(DimensionError, match="order"):
        Polytope.from_sampled([a, bad])
    with pytest.raises(DimensionError, match="dt"):
        Polytope.from_sampled([a, SampledModel(a.Phi, a.Gamma, a.H, a.J, 0.1, label="slow")])


def test_observer_pairs_are_the_delay_free_part():
    poly = Polytope.from_sampled(sampled_models())
    n = poly.plant_states
    for (A, C), v in zip(poly.observer_pairs(), poly.vertices, strict=True):
        assert A.shape == (n, n) and C.shape == (1, n)
        np.testing.assert_array_equal(A, v.A[:n, :n])
        np.testing.assert_array_equal(C, v.Cy[:, :n])


def test_with_integrator_continuous_and_discrete():
    cp = Polytope.from_models(thesis_models())
    ci = cp.with_integrator(2.0)
    assert ci.n == cp.n + 1 and ci.layout[-1] == ("integrator", 1) and ci.plant_states == cp.n
    for v, w in zip(cp.vertices, ci.vertices, strict=True):
        np.testing.assert_array_equal(w.A[-1, :-1], v.Cy[0])  # q' = C x + D u
        np.testing.assert_array_equal(w.B2[-1], v.Dy[0])
        np.testing.assert_array_equal(w.C1[:, :-1], v.C1)  # z_inf = y unchanged
        assert w.C2[-1, -1] == 2.0 and w.C2.shape[0] == v.C2.shape[0] + 1
    np.testing.assert_array_equal(ci.transform[-1], np.eye(ci.n)[-1])
    dp = Polytope.from_sampled(sampled_models())
    di = dp.with_integrator(0.5)
    for v, w in zip(dp.vertices, di.vertices, strict=True):
        np.testing.assert_allclose(w.A[-1, :-1], 0.05 * v.Cy[0])  # q[k+1] = q[k] + dt y[k]
        assert w.A[-1, -1] == 1.0 and w.B2[-1, 0] == 0.0
    with pytest.raises(DimensionError, match="integrator"):
        di.with_integrator()
