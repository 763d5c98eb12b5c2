"""The sampled loop's delay margin (:func:`designer.analysis.margins.delay_margin`, issue 15.7).

References, none of which uses the code under test:

* closed form: ``G(s) = b/(s + a)`` under ``u = −k y`` at ``dt``, extra delay ``θ dt`` (θ < 1)
  on the ZOH input. The sampled loop is ``x[k+1] = φ x[k] − k (B1(θ) x[k] + B2(θ) x[k−1])`` with
  ``φ = e^{−a dt}``, ``B2(θ) = (b/a)(e^{−a(1−θ)dt} − e^{−a dt})``, ``B1 = (b/a)(1 − φ) − B2``;
  its characteristic polynomial ``z² + (k B1 − φ) z + k B2`` loses stability (Jury: the other
  two conditions hold for every θ when ``1 + φ > k (b/a)(1 − φ)``) where ``k B2(θ) = 1``:
  ``θ* = 1 + ln(a/(b k) + e^{−a dt}) / (a dt)``;
* an independent fine discretization of the sampled-data loop: the continuous plant stepped
  on ``M`` sub-steps per sample (``scipy.signal.cont2discrete``, ZOH), the delay an exact
  shift register of ``q`` sub-steps, the controller updated at the sample instants; the
  monodromy matrix over one sample decides stability at ``τ = q dt / M`` (no Padé, no modified
  z-transform);
* whole samples: python-control ``feedback(1, L z^{-d})`` (as in ``test_margins.py``).
"""

import control
import numpy as np
import pytest
from scipy.signal import cont2discrete

from designer.analysis.margins import delay_margin, loop_margins
from identification.errors import DimensionError
from identification.sampled import SampledModel

#: The bisection stops at 1e-7 dt; the closed form is met to this relative accuracy.
CLOSED_FORM_RTOL = 1e-6
#: Relative step in τ below / above the margin at which the eigenvalue checks are made.
STEP = 1e-4


def _gain(k):
    return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[k]])


def _first_order_roots(a, b, k, dt, theta):
    phi = np.exp(-a * dt)
    b2 = b / a * (np.exp(-a * (1 - theta) * dt) - phi)
    b1 = b / a * (1 - phi) - b2
    return np.roots([1.0, k * b1 - phi, k * b2])


@pytest.mark.parametrize(("a", "b", "k", "dt"), [(1.0, 1.0, 12.0, 0.1), (3.0, 2.0, 40.0, 0.02)])
def test_first_order_p_loop_against_the_closed_form(a, b, k, dt):
    phi = np.exp(-a * dt)
    assert 1 + phi > k * b / a * (1 - phi)  # stable without extra delay
    theta = 1 + np.log(a / (b * k) + phi) / (a * dt)
    assert 0 < theta < 1
    cont = ([[-a]], [[b]], [[1.0]], [[0.0]])
    plant = SampledModel.from_continuous(*cont, dt).augmented()
    r = delay_margin(plant, _gain(-k), dt, continuous=cont)
    assert r.method == "exact" and r.checked
    np.testing.assert_allclose(r.seconds, theta * dt, rtol=CLOSED_FORM_RTOL)
    assert r.samples == 0
    # the characteristic polynomial written by hand: stable just below, unstable just above
    assert np.max(np.abs(_first_order_roots(a, b, k, dt, theta * (1 - STEP)))) < 1
    assert np.max(np.abs(_first_order_roots(a, b, k, dt, theta * (1 + STEP)))) > 1
    # loop_margins carries the same figure
    m = loop_margins(plant, _gain(-k), dt, continuous=cont, curves=False)
    assert m.delay_margin_s == r.seconds and m.delay_margin_samples == 0
    assert m.delay_margin_method == "exact"


def _monodromy_radius(A, B, C, ctrl, dt, M, q):
    """Spectral radius of the sampled-data loop over one sample with an extra input delay of
    ``q`` sub-steps of ``dt / M`` (independent fine discretization)."""
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in ctrl)
    n, nc = A.shape[0], Ac.shape[0]
    Ph, Gh, *_ = cont2discrete((A, B, C, np.zeros((1, 1))), dt / M, method="zoh")
    N = n + nc + 1 + q  # [x; ξ; held u; register of the held input at the last q sub-steps]
    ix, ic, iu, ir = slice(0, n), slice(n, n + nc), n + nc, n + nc + 1
    S = np.eye(N)  # at the sample: u = Cc ξ + Dc C x (read before the update), ξ+ = Ac ξ + Bc C x
    S[iu, :] = 0.0
    S[iu, ix] = (Dc @ C)[0]
    S[iu, ic] = Cc[0]
    S[ic, :] = 0.0
    S[ic, ix] = Bc @ C
    S[ic, ic] = Ac
    T = np.zeros((N, N))  # one sub-step
    T[ix, ix] = Ph
    src = ir + q - 1 if q else iu  # the input acting now: held q sub-steps ago
    T[ix, src] += Gh[:, 0]
    T[ic, ic] = np.eye(nc)
    T[iu, iu] = 1.0
    if q:
        T[ir, iu] = 1.0
        for i in range(1, q):
            T[ir + i, ir + i - 1] = 1.0
    Mo = np.linalg.matrix_power(T, M) @ S
    return float(np.max(np.abs(np.linalg.eigvals(Mo))))


def test_integer_and_fraction_against_a_fine_discretization_of_the_continuous_loop():
    dt, M = 0.01, 20
    A = np.array([[0.0, 1.0], [-25.0, -2.0]])
    B = np.array([[0.0], [25.0]])
    C = np.array([[1.0, 0.0]])
    ctrl = ([[0.6]], [[1.0]], [[-0.2]], [[-0.4]])
    cont = (A, B, C, [[0.0]])
    plant = SampledModel.from_continuous(*cont, dt).augmented()
    r = delay_margin(plant, ctrl, dt, continuous=cont)
    assert r.checked and r.samples >= 2  # a whole-sample part and a fraction
    h = dt / M
    q = int(np.floor(r.seconds / h))
    assert 0.01 < r.seconds / h - q < 0.99, "the margin must not sit on the reference grid"
    assert _monodromy_radius(A, B, C, ctrl, dt, M, q) < 1
    assert _monodromy_radius(A, B, C, ctrl, dt, M, q + 1) > 1
    # whole samples, python-control: stable at the reported count
    L = -control.series(control.ss(*plant, 0, dt), control.ss(*ctrl, dt))
    d = int(r.samples)
    assert d == int(np.floor(r.seconds / dt))
    cl = control.feedback(1, L * control.tf([1], [1] + [0] * d, dt))
    assert np.max(np.abs(control.poles(cl))) < 1


def _feedthrough_radius(a, b, k, D, dt, theta):
    """Closed-loop spectral radius of ``G(s) = b/(s + a) + D`` under ``u = −k y`` with an extra
    delay ``θ dt`` (θ <= 1), written by hand: the sample at ``k dt`` sees the input held before
    it (``u[k−1]`` for 0 <= θ < 1, ``u[k−2]`` at θ = 1), the state the split ZOH input."""
    phi = np.exp(-a * dt)
    gam = b / a * (1 - phi)
    if theta < 1:
        b1 = b / a * (1 - np.exp(-a * (1 - theta) * dt))  # u[k] acts during the last (1 − θ) dt
        M = np.array([[phi - k * b1, gam - b1 - k * D * b1], [-k, -k * D]])  # state [x; u[k−1]]
    else:
        M = np.array([[phi, gam, 0.0], [-k, 0.0, -k * D], [0.0, 1.0, 0.0]])  # [x; u[k−1]; u[k−2]]
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_a_feedthrough_loses_stability_at_a_whole_sample():
    """The integer case: with a feedthrough the sample sees one more input step as soon as the
    extra delay reaches a whole sample, so the margin is exactly one sample (stable below it,
    unstable at it), as on two vertices of the bundled example."""
    a, b, k, D, dt = 0.84, 2.5, 3.65, 0.13, 0.1
    cont = ([[-a]], [[b]], [[1.0]], [[D]])
    plant = SampledModel.from_continuous(*cont, dt).augmented()
    r = delay_margin(plant, _gain(-k), dt, continuous=cont)
    np.testing.assert_allclose(r.seconds, dt, rtol=CLOSED_FORM_RTOL)
    assert r.seconds < dt and r.samples == 0
    assert max(_feedthrough_radius(a, b, k, D, dt, t) for t in np.linspace(0, 1 - STEP, 400)) < 1
    assert _feedthrough_radius(a, b, k, D, dt, 1.0) > 1
    # python-control, one whole sample: unstable
    L = -control.series(control.ss(*plant, 0, dt), control.ss(*_gain(-k), dt))
    cl = control.feedback(1, L * control.tf([1], [1, 0], dt))
    assert np.max(np.abs(control.poles(cl))) > 1


def test_dead_time_in_the_plant_is_subtracted_exactly():
    dt = 0.01
    A, B, C, D = [[0.0, 1.0], [-25.0, -2.0]], [[0.0], [25.0]], [[1.0, 0.0]], [[0.0]]
    ctrl = ([[0.6]], [[1.0]], [[-0.2]], [[-0.4]])
    base = delay_margin(SampledModel.from_continuous(A, B, C, D, dt).augmented(), ctrl, dt,
                        continuous=(A, B, C, D))
    late_dead = 0.37 * dt
    late = delay_margin(SampledModel.from_continuous(A, B, C, D, dt, dead_time_s=late_dead).augmented(),
                        ctrl, dt, continuous=(A, B, C, D), dead_time_s=late_dead)
    np.testing.assert_allclose(late.seconds, base.seconds - late_dead, atol=1e-6 * dt)


def test_the_discrete_only_fallback_stays_inside_the_stable_whole_samples():
    """Without the continuous plant the whole samples are exact and the fraction is the phase
    condition's, kept inside the last stable sample; it is not the ZOH's exact fraction (the
    closed form of the first test), which only the continuous plant gives."""
    dt = 0.1
    cont = ([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    plant = SampledModel.from_continuous(*cont, dt).augmented()
    k = 12.0
    exact = delay_margin(plant, _gain(-k), dt, continuous=cont)
    only = delay_margin(plant, _gain(-k), dt)
    assert only.method.startswith("whole samples exact")
    # python-control: unstable with one whole sample, so both margins are below one sample
    L = -control.series(control.ss(*plant, 0, dt), control.ss(*_gain(-k), dt))
    cl = control.feedback(1, L * control.tf([1], [1, 0], dt))
    assert np.max(np.abs(control.poles(cl))) > 1
    assert exact.samples == only.samples == 0
    assert 0 <= only.seconds < dt and 0 < exact.seconds < dt
    theta = 1 + np.log(1.0 / k + np.exp(-dt)) / dt  # the closed form of the first test
    np.testing.assert_allclose(exact.seconds, theta * dt, rtol=CLOSED_FORM_RTOL)


def test_no_gain_crossover_is_infinite_and_an_unstable_loop_is_zero():
    dt = 0.01
    cont = ([[-1.0]], [[0.5]], [[1.0]], [[0.0]])
    plant = SampledModel.from_continuous(*cont, dt).augmented()
    small = delay_margin(plant, _gain(-1.0), dt, continuous=cont)
    assert small.seconds == np.inf and small.samples == np.inf
    bad = delay_margin(plant, _gain(-1e4), dt, continuous=cont)
    assert bad.seconds == 0.0 and bad.samples == 0.0


def test_a_continuous_model_that_is_not_the_sampled_plant_is_refused():
    dt = 0.01
    plant = SampledModel.from_continuous([[-1.0]], [[1.0]], [[1.0]], [[0.0]], dt).augmented()
    with pytest.raises(DimensionError, match="continuous plant .* is not the sampled plant"):
        delay_margin(plant, _gain(-1.0), dt, continuous=([[-2.0]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(DimensionError, match="dt must be"):
        delay_margin(plant, _gain(-1.0), 0.0)
