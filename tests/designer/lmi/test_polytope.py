"""Polytope construction: common canonical basis, thesis 5.5 channels, checks and warnings."""

import warnings

import control
import numpy as np
import pytest

from designer.lmi.polytope import Polytope, Vertex, basis_mismatch
from identification.errors import DesignerWarning, DimensionError

from .refs import thesis_models

#: Frequency-response agreement of two realizations of one transfer function.
FRESP_RTOL = 1e-9
W = np.logspace(-2, 3, 60)


def fresp(A, B, C, D, w=W):
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(1j * wi * np.eye(n) - A, B) + D for wi in w])


def test_from_models_common_canonical_basis_preserves_transfer_functions():
    models = thesis_models()
    poly = Polytope.from_models(models, labels=["none", "sym", "asym"])
    assert poly.basis == "controllable_canonical" and poly.n == 3 and poly.m == 1
    for v, mdl in zip(poly.vertices, models, strict=True):
        # companion structure with B = e_n (identification.controllable_canonical)
        np.testing.assert_array_equal(v.A[:-1], np.eye(3)[1:])
        np.testing.assert_array_equal(v.B2.ravel(), [0, 0, 1])
        ref = control.ss(mdl)
        # reference: python-control frequency response of the Tustin model itself
        g_ref = np.squeeze(control.frequency_response(ref, W).complex)
        np.testing.assert_allclose(np.squeeze(fresp(v.A, v.B2, v.C1, v.D12)), g_ref, rtol=FRESP_RTOL)


def test_default_channels_of_thesis_section_5_5():
    poly = Polytope.from_models(thesis_models(), rho=0.3, state_weight=[1.0, 2.0, 3.0])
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
    poly = Polytope.from_models(thesis_models())
    assert basis_mismatch(poly.vertices) == []  # one common basis: no evidence
    rng = np.random.default_rng(7)
    T = rng.normal(size=(3, 3))
    moved = [poly.vertices[0], poly.vertices[1].transformed(T), poly.vertices[2]]
    msgs = basis_mismatch(moved)
    assert msgs and all("different state bases" in m for m in msgs)
    # the transformed vertex keeps its transfer function (the basis, not the plant, differs)
    v, w = poly.vertices[1], moved[1]
    np.testing.assert_allclose(fresp(w.A, w.B2, w.C1, w.D12), fresp(v.A, v.B2, v.C1, v.D12),
                               rtol=1e-7)


def test_from_spec_round_trip_and_warning_on_foreign_bases():
    poly = Polytope.from_models(thesis_models(), labels=["a", "b", "c"])
    spec = poly.to_spec()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignerWarning)  # canonical basis: no warning
        back = Polytope.from_spec(spec)
    for v, w in zip(poly.vertices, back.vertices, strict=True):
        np.testing.assert_array_equal(v.A, w.A)
        np.testing.assert_array_equal(v.C2, w.C2)
    T = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0], [1.0, 0.0, 1.0]])
    spec2 = Polytope((poly.vertices[0], poly.vertices[1].transformed(T)), basis="user").to_spec()
    with pytest.warns(DesignerWarning, match="different state bases"):
        Polytope.from_spec(spec2)


def test_balancing_scaling_keeps_transfer_functions():
    poly = Polytope.from_models(thesis_models())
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
