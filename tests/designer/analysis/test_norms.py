"""Verified norms against independent references.

* H∞: a dense, refined frequency sweep coded independently in ``stiff_systems.sweep_peak``
  (log grid + linear grids over every resonance + Brent refinement, solves refined in long
  double) on 300 random stiff, lightly damped systems (150 continuous, 150 discrete; SISO,
  SIMO, MISO and MIMO; with and without feedthrough). The sweep is a lower bound of the true
  norm, so the verified value must be >= it, and within ``TIGHT_RTOL`` of it.
* The same bound with a level test whose eigenvalue problem is perturbed by a backward error
  ``PERTURBATION`` ≈ 5e4 · eps (relative, in the balanced basis LAPACK works in): the bracket
  must not rely on the eigenvalues being accurate.
* Closed forms: the second-order resonance peak ``1/(2ζ√(1−ζ²))``; the discrete first-order
  peak ``|b|/(1 − |a|)``; all-pass and high-pass systems; H2 of first/second-order systems
  (``1/(2a)``, ``ω/(4ζ)``; discrete ``b²/(1 − a²)``).
* H2: python-control's ``system_norm(p=2)`` and the frequency-domain integral
  ``‖G‖₂² = (1/π) ∫₀^∞ ‖G(jω)‖_F² dω`` (discrete: ``(1/π) ∫₀^π ‖G(e^{jθ})‖_F² dθ``) by
  scipy ``quad`` with break points at the resonances.
"""

import control
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

from designer.analysis import norms
from designer.analysis.norms import h2_norm, h2_norm_discrete, hinf_norm, hinf_norm_discrete
from tests.designer.analysis.stiff_systems import EXTENDED, stiff_continuous, stiff_discrete, sweep_peak

#: The verified value may exceed the sweep by the bracket width (2e-9), the rounding margin
#: and what the sweep's refinement leaves; 1e-6 is the contract.
TIGHT_RTOL = 1e-6
#: Backward error injected into the level test's eigenvalue problem (≈ 5e4 · eps).
PERTURBATION = 1e-11
N_RANDOM = 150  # per domain
SHAPES = [(1, 1), (2, 1), (1, 2), (2, 3)]  # (outputs, inputs)

pytestmark = pytest.mark.skipif(not EXTENDED, reason="the reference sweep refines its solves in "
                                "extended (x86 long double) precision")


@pytest.fixture(scope="module")
def continuous_cases():
    rng = np.random.default_rng(2024)
    out = []
    for i in range(N_RANDOM):
        p, m = SHAPES[i % 4]
        A, B, C, D = stiff_continuous(rng, p, m)
        out.append(((A, B, C, D), sweep_peak(A, B, C, D)))
    return out


@pytest.fixture(scope="module")
def discrete_cases():
    rng = np.random.default_rng(2025)
    out = []
    for i in range(N_RANDOM):
        p, m = SHAPES[i % 4]
        A, B, C, D = stiff_discrete(rng, p, m)
        out.append(((A, B, C, D), sweep_peak(A, B, C, D, dt=1.0)))
    return out


def _check_all(cases, norm):
    errors = []
    for k, (sys, ref) in enumerate(cases):
        val = norm(*sys)
        errors.append((val - ref) / ref)
        assert val >= ref, f"case {k}: {val!r} below the sweep maximum {ref!r}"
        assert val <= ref * (1 + TIGHT_RTOL), f"case {k}: {val!r} not within 1e-6 of {ref!r}"
    return np.array(errors)


def test_continuous_hinf_is_a_tight_upper_bound_of_the_dense_sweep(continuous_cases):
    err = _check_all(continuous_cases, hinf_norm)
    assert err.min() >= 0.0


def test_discrete_hinf_is_a_tight_upper_bound_of_the_dense_sweep(discrete_cases):
    err = _check_all(discrete_cases, hinf_norm_discrete)
    assert err.min() >= 0.0


def _perturbed_hamiltonian(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    exact = norms._hamiltonian

    def perturbed(A, B, C, D, gamma):
        H = exact(A, B, C, D, gamma)
        Hb, (s, _) = sla.matrix_balance(H, permute=False, separate=True)
        E = rng.normal(size=H.shape)
        E *= PERTURBATION * np.linalg.norm(Hb, 1) / np.linalg.norm(E, 1)
        return H + s[:, None] * E / s[None, :]

    monkeypatch.setattr(norms, "_hamiltonian", perturbed)


def test_bound_does_not_trust_the_hamiltonian_eigenvalues(monkeypatch, continuous_cases, discrete_cases):
    _perturbed_hamiltonian(monkeypatch, 7)
    for k, (sys, ref) in enumerate(continuous_cases[:60]):
        assert hinf_norm(*sys) >= ref, f"continuous case {k}"
    for k, (sys, ref) in enumerate(discrete_cases[:60]):
        assert hinf_norm_discrete(*sys) >= ref, f"discrete case {k}"


@pytest.mark.parametrize("zeta", [0.3, 0.05, 1e-3, 1e-6])
@pytest.mark.parametrize("wn", [1e-4, 1.0, 1e3])
def test_hinf_second_order_resonance_closed_form(zeta, wn):
    # G(s) = ω² / (s² + 2ζω s + ω²): peak 1 / (2ζ sqrt(1 − ζ²)) for ζ < 1/√2; a fast real
    # pole at 1e4·ω (in parallel, residue 1e-3) makes it stiff without moving the peak much,
    # so the closed form is checked on the resonance alone and the stiff one against a sweep.
    A = np.array([[0, 1], [-wn * wn, -2 * zeta * wn]])
    B, C = np.array([[0.0], [wn * wn]]), np.array([[1.0, 0.0]])
    ref = 1 / (2 * zeta * np.sqrt(1 - zeta**2))
    val = hinf_norm(A, B, C, [[0.0]])
    assert ref * (1 - 1e-12) <= val <= ref * (1 + TIGHT_RTOL)
    As = sla.block_diag(A, [[-1e4 * wn]])
    Bs, Cs = np.vstack([B, [[1e4 * wn]]]), np.hstack([C, [[1e-3]]])
    ref_s = sweep_peak(As, Bs, Cs, [[0.0]])
    assert ref_s <= hinf_norm(As, Bs, Cs, [[0.0]]) <= ref_s * (1 + TIGHT_RTOL)


@pytest.mark.parametrize("a", [0.9, -0.9, 0.999999, -0.999999, 0.3])
def test_hinf_discrete_first_order_closed_form(a):
    # G(z) = b / (z − a): peak |b| / (1 − |a|) at z = sign(a)
    b = 0.7
    ref = b / (1 - abs(a))
    val = hinf_norm_discrete([[a]], [[b]], [[1.0]], [[0.0]])
    assert ref * (1 - 1e-12) <= val <= ref * (1 + TIGHT_RTOL)


def test_hinf_allpass_highpass_and_static_cases():
    ap = control.ss(control.tf([1, -3], [1, 3]))  # |G(jω)| = 1 everywhere
    assert 1.0 <= hinf_norm(ap.A, ap.B, ap.C, ap.D) <= 1 + TIGHT_RTOL
    hp = control.ss(control.tf([2, 0], [1, 5]))  # sup 2 as ω → ∞, never attained
    assert 2.0 <= hinf_norm(hp.A, hp.B, hp.C, hp.D) <= 2 * (1 + TIGHT_RTOL)
    apd = control.ss(control.tf([-0.5, 1], [1, -0.5], 1))  # discrete all-pass
    assert 1.0 <= hinf_norm_discrete(apd.A, apd.B, apd.C, apd.D) <= 1 + TIGHT_RTOL
    D = np.array([[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]])
    assert hinf_norm(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((3, 0)), D) == np.linalg.norm(D, 2)
    assert hinf_norm([[-1.0]], [[0.0]], [[1.0]], [[0.0]]) == 0.0


def test_unstable_is_infinite_and_bad_shapes_are_refused():
    assert hinf_norm([[0.0]], [[1.0]], [[1.0]], [[0.0]]) == np.inf  # pole on the axis
    assert hinf_norm([[1e-3]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    assert hinf_norm_discrete([[-1.0]], [[1.0]], [[1.0]], [[0.0]]) == np.inf  # pole on the circle
    assert h2_norm([[0.1]], [[1.0]], [[1.0]]) == np.inf
    assert h2_norm_discrete([[1.0]], [[1.0]], [[1.0]]) == np.inf
    with pytest.raises(ValueError, match="shapes do not fit"):
        hinf_norm(np.eye(2) * -1, np.ones((3, 1)), np.ones((1, 2)), [[0.0]])
    with pytest.raises(ValueError, match="non-finite"):
        hinf_norm([[np.nan]], [[1.0]], [[1.0]], [[0.0]])


# --------------------------------------------------------------------------------------------
# H2
# --------------------------------------------------------------------------------------------
def _h2_by_quadrature(A, B, C, D, discrete):
    n = A.shape[0]
    ev = np.linalg.eigvals(A)

    def g2(w):
        z = np.exp(1j * w) if discrete else 1j * w
        G = C @ np.linalg.solve(z * np.eye(n) - A, B) + D
        return float(np.sum(np.abs(G) ** 2))

    if discrete:
        brk = np.unique(np.abs(np.angle(ev)))
        edges = np.unique(np.concatenate([[0.0], brk, [np.pi]]))
    else:
        brk = np.unique(np.abs(ev.imag))
        edges = np.unique(np.concatenate([[0.0], brk, [np.abs(ev).max() * 10]]))
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        total += quad(g2, lo, hi, limit=500, epsabs=0, epsrel=1e-12)[0]
    if not discrete:
        total += quad(g2, edges[-1], np.inf, limit=500, epsabs=0, epsrel=1e-12)[0]
    return np.sqrt(total / np.pi)


@pytest.mark.parametrize("seed", range(8))
def test_h2_against_python_control_and_frequency_integral(seed):
    rng = np.random.default_rng(300 + seed)
    p, m = SHAPES[seed % 4]
    # moderately stiff (quad needs resolvable peaks): damping >= 1e-3
    wn, zeta = 10 ** rng.uniform(-1, 2, 2), 10 ** rng.uniform(-3, -1, 2)
    A = sla.block_diag(*[np.array([[-z * w, w], [-w, -z * w]]) for w, z in zip(wn, zeta, strict=True)],
                       [[-50.0]])
    B, C = rng.normal(size=(5, m)), rng.normal(size=(p, 5))
    T = np.linalg.qr(rng.normal(size=(5, 5)))[0]
    A, B, C = T @ A @ T.T, T @ B, C @ T.T
    val = h2_norm(A, B, C)
    ref_pc = control.system_norm(control.ss(A, B, C, np.zeros((p, m))), p=2, method="scipy")
    np.testing.assert_allclose(val, ref_pc, rtol=1e-9)
    np.testing.assert_allclose(val, _h2_by_quadrature(A, B, C, np.zeros((p, m)), False), rtol=1e-7)
    # discrete: the same system sampled (ZOH, dt = 0.01) plus feedthrough
    E = sla.expm(np.block([[A * 0.01, B * 0.01], [np.zeros((m, 5 + m))]]))
    Ad, Bd, D = E[:5, :5], E[:5, 5:], rng.normal(size=(p, m))
    np.testing.assert_allclose(h2_norm_discrete(Ad, Bd, C, D), _h2_by_quadrature(Ad, Bd, C, D, True),
                               rtol=1e-7)


def test_h2_closed_forms():
    for a in (1e-3, 0.5, 1e3):  # 1/(s + a): ‖G‖₂² = 1/(2a)
        np.testing.assert_allclose(h2_norm([[-a]], [[1.0]], [[1.0]]), np.sqrt(1 / (2 * a)), rtol=1e-12)
    for zeta, wn in ((1e-4, 1.0), (0.3, 1e3)):  # ω²/(s² + 2ζωs + ω²): ‖G‖₂² = ω/(4ζ)
        A = np.array([[0, 1], [-wn * wn, -2 * zeta * wn]])
        val = h2_norm(A, [[0.0], [wn * wn]], [[1.0, 0.0]])
        np.testing.assert_allclose(val, np.sqrt(wn / (4 * zeta)), rtol=1e-10)
    for a in (0.5, -0.999, 0.999999):  # b/(z − a) + d: ‖G‖₂² = d² + b²/(1 − a²)
        b, d = 0.3, 0.2
        np.testing.assert_allclose(h2_norm_discrete([[a]], [[b]], [[1.0]], [[d]]),
                                   np.sqrt(d * d + b * b / (1 - a * a)), rtol=1e-9)
