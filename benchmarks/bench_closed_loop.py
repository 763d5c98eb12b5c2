"""Closed-loop simulator throughput (issue 4 performance targets).

1. The platform loop (3-state identified LTI plant, 4-state HOSM observer, RFL law, r = 1)
   on one core: compiled simulator (numba, ``designer.simulation.kernels``) vs a plain Python
   loop of the same computation (``designer.runtime.Controller.step`` + the plant's ZOH
   update in numpy), measured in this run. Target: >= 5e6 controller steps/s compiled.
2. A batch of 1,000 scenarios x 1e5 steps on all cores (prange), sensor noise drawn in the
   kernel, traces decimated 100x (statistics full rate). Target: < 20 s on 2 cores.

Run: ``python benchmarks/bench_closed_loop.py [--quick]``
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from designer.control.laws import chain_gains, rfl_section
from designer.runtime import Controller
from designer.simulation.closed_loop import simulate_lti_batch
from designer.simulation.plants import zoh
from identification.continuous import arx_to_discrete_tf, controllable_canonical, tustin_d2c

DT = 0.01  # 100 Hz, the thesis's sensor rate
NO_PAYLOAD = ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0])  # thesis Table C.1


def _platform():
    a, b = NO_PAYLOAD
    return controllable_canonical(tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)))


def _doc():
    sec = rfl_section(relative_degree=1, b0=-0.58, k=chain_gains([-8.0]), order=3, L=50.0)
    return {"dt": DT, "actuator": {"u_min": -10.0, "u_max": 10.0}, "rfl": sec}


def python_loop(sys, doc, d):
    """The same computation as the compiled kernel, interpreted."""
    ctrl = Controller.from_dict(doc, kind="rfl")
    Ad, Bd = zoh(sys.A, sys.B, DT)
    Bd = Bd[:, 0]
    C = np.asarray(sys.C)[0]
    D = float(np.asarray(sys.D)[0, 0])
    x = np.zeros(3)
    u_prev = 0.0
    u_out = np.empty(d.size)
    for k in range(d.size):
        y = C @ x + D * u_prev + d[k]
        u = ctrl.step(y)
        u_out[k] = u
        x = Ad @ x + Bd * u
        u_prev = u
    return u_out


def main(quick: bool = False):
    sys = _platform()
    doc = _doc()
    n_py = 20_000 if not quick else 5_000
    n_jit = 2_000_000 if not quick else 200_000
    t = np.arange(max(n_py, n_jit)) * DT
    d = 5.0 * np.sin(2 * np.pi * 0.055 * t)

    # ---- 1. one core
    numba.set_num_threads(1)
    simulate_lti_batch([sys], doc, kind="rfl", t_final=1000 * DT, output_disturbance=d[:1000])
    t0 = time.perf_counter()
    u_py = python_loop(sys, doc, d[:n_py])
    t_py = time.perf_counter() - t0
    t0 = time.perf_counter()
    resp = simulate_lti_batch([sys], doc, kind="rfl", t_final=n_jit * DT,
                              output_disturbance=d[:n_jit], decimate=1000)
    t_jit = time.perf_counter() - t0
    chk = simulate_lti_batch([sys], doc, kind="rfl", t_final=n_py * DT,
                             output_disturbance=d[:n_py])
    agree = float(np.max(np.abs(chk.u[0] - u_py)))
    rate_py, rate_jit = n_py / t_py, n_jit / t_jit
    print("platform loop (3-state plant, 4-state HOSM observer, RFL r=1), one core")
    print(f"  plain Python loop : {rate_py:12,.0f} steps/s  ({n_py} steps, {t_py:.2f} s)")
    print(f"  compiled (numba)  : {rate_jit:12,.0f} steps/s  ({n_jit} steps, {t_jit:.2f} s, "
          "incl. ZOH + output arrays)")
    print(f"  ratio             : {rate_jit / rate_py:12,.0f} x   (target >= 5e6 steps/s: "
          f"{'met' if rate_jit >= 5e6 else 'NOT met'})")
    print(f"  max |u_compiled - u_python| = {agree:.1e}; max |e| = "
          f"{resp.stats['max_abs_e'][0]:.3g} deg")

    # ---- 2. batch on all cores
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    S, N = (1000, 100_000) if not quick else (100, 20_000)
    rng = np.random.default_rng(0)
    base = np.asarray(sys.A)
    plants = []
    for _ in range(S):
        A = base.copy()
        A[-1] = base[-1] * (1 + 0.1 * rng.standard_normal(3))
        plants.append((A, np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D)))
    arrays = tuple(np.stack([p[i] for p in plants]) for i in range(4))
    dd = 5.0 * np.sin(2 * np.pi * 0.055 * np.arange(N) * DT)
    for kind, gdoc in (("rfl", doc), ("lmi", _lmi_doc(sys))):
        simulate_lti_batch(tuple(a[:2] for a in arrays), gdoc, kind=kind, t_final=100 * DT,
                           output_disturbance=dd[:100], noise_std=0.01)
        t0 = time.perf_counter()
        r = simulate_lti_batch(arrays, gdoc, kind=kind, t_final=N * DT, output_disturbance=dd,
                               noise_std=0.01, seed=1, decimate=100)
        el = time.perf_counter() - t0
        print(f"batch {kind}: {S} scenarios x {N} steps on {numba.get_num_threads()} threads: "
              f"{el:.2f} s ({S * N / el:,.0f} steps/s; target < 20 s: "
              f"{'met' if el < 20 else 'NOT met'}); diverged {int(r.diverged.sum())}")


def _lmi_doc(sys):
    import control

    from designer.runtime import lmi_observer_zoh

    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    K = -control.place(A, B, [-6, -7, -8])
    L = control.place(A.T, C.T, [-20, -22, -24]).T
    Phi, Gamma = lmi_observer_zoh(A, B, C, D, L, DT)
    return {"dt": DT, "lmi": {"K": K.tolist(),
                              "observer": {"Phi": Phi.tolist(), "Gamma": Gamma.tolist()}}}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    main(ap.parse_args().quick)
