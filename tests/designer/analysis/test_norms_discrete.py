"""Discrete norms against independent references: a dense unit-circle sweep of python-control's
frequency response (H∞) and the truncated impulse-response energy (H2)."""

import control
import numpy as np

from designer.analysis.norms import h2_norm_discrete, hinf_norm_discrete

A = np.array([[0.9, 0.2], [-0.1, 0.7]])
B = np.array([[1.0], [0.5]])
C = np.array([[1.0, -1.0]])
D = np.array([[0.1]])


def test_hinf_discrete_against_dense_sweep():
    w = np.linspace(0, np.pi, 200_001)
    g = np.abs(np.squeeze(control.frequency_response(control.ss(A, B, C, D, 1), w).complex)).max()
    h = hinf_norm_discrete(A, B, C, D)
    assert g <= h <= g * (1 + 1e-6)


def test_h2_discrete_against_impulse_energy():
    imp = [D[0, 0]] + [(C @ np.linalg.matrix_power(A, k) @ B)[0, 0] for k in range(3000)]
    np.testing.assert_allclose(h2_norm_discrete(A, B, C, D), np.sqrt(np.sum(np.square(imp))), rtol=1e-12)


def test_unstable_discrete_is_infinite():
    assert hinf_norm_discrete(np.array([[1.01]]), [[1.0]], [[1.0]], [[0.0]]) == float("inf")
    assert h2_norm_discrete(np.array([[-1.2]]), [[1.0]], [[1.0]]) == float("inf")
