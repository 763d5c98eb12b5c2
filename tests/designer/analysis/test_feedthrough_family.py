"""The ZOH family of continuous plants with feedthrough against independent constructions.

References: the loop matrix of ``SampledModel.from_continuous(...).augmented()`` closed with the
deployed controller (``designer.control.deploy.closed_loop_matrix``, built independently of the
family) has the same eigenvalues at every weight; the Lipschitz and curvature bounds hold against
finite differences over random segments of the simplex.
"""

import numpy as np

from designer.analysis.loop import sampled_feedthrough_family
from designer.control.deploy import closed_loop_matrix, continuous_controller, controller_state_space
from identification.sampled import SampledModel

DT = 0.01


def _vertices():
    A = np.array([[[0.0, 1.0], [-4.0, -1.0]], [[0.0, 1.0], [-9.0, -0.6]], [[0.0, 1.0], [-2.0, -2.0]]])
    B = np.array([[[0.0], [1.0]]] * 3)
    C = np.array([[[3.0, 0.2]], [[2.0, 0.5]], [[4.0, -0.1]]])
    D = np.array([[[0.02]], [[-0.01]], [[0.03]]])
    return A, B, C, D


def _section():
    A, B, C, D = (x.mean(axis=0) for x in _vertices())
    L = np.array([[20.0], [60.0]])
    K = np.array([[-3.0, -1.5]])
    return continuous_controller(A, B, C, D, L, K, DT, Kq=-2.0)


def test_family_matches_the_deployed_loop_matrix():
    A, B, C, D = _vertices()
    sec = _section()
    ctrl = controller_state_space(sec, DT)
    fam = sampled_feedthrough_family(A, B, C, D, (ctrl[0], ctrl[1], ctrl[3], ctrl[4]), DT)
    rng = np.random.default_rng(0)
    for lam in rng.dirichlet(np.ones(3), size=20):
        Ml = fam.M_of(lam[None])[0]
        Al, Bl, Cl, Dl = (np.tensordot(lam, x, axes=(0, 0)) for x in (A, B, C, D))
        ref = closed_loop_matrix(SampledModel.from_continuous(Al, Bl, Cl, Dl, DT).augmented(), sec, DT)
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ml)),
                                   np.sort_complex(np.linalg.eigvals(ref)), rtol=1e-9, atol=1e-9)


def test_bounds_hold_against_finite_differences():
    A, B, C, D = _vertices()
    ctrl = controller_state_space(_section(), DT)
    fam = sampled_feedthrough_family(A, B, C, D, (ctrl[0], ctrl[1], ctrl[3], ctrl[4]), DT)
    rng = np.random.default_rng(1)
    for _ in range(200):
        a, b = rng.dirichlet(np.ones(3), size=2)
        h = 0.5 * np.abs(a - b).sum()
        Ma, Mb = fam.M_of(np.vstack([a, b]))
        assert np.linalg.norm(Ma - Mb, 2) <= fam.lipschitz * h * (1 + 1e-9) + 1e-15
        mid = fam.M_of(((a + b) / 2)[None])[0]
        second = Ma + Mb - 2 * mid  # = (1/4) D2M[d, d] + O(h^3) along d = b - a
        assert np.linalg.norm(second, 2) <= 0.25 * fam.curvature * h**2 * (1 + 1e-6) + 1e-14
