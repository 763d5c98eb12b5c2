"""Closed-loop simulator throughput (issue 4 performance targets).

1. The platform loop (3-state identified LTI plant, 4-state HOSM observer, RFL law, r = 1)
   on one core: compiled simulator (numba, ``designer.simulation.kernels``) vs a plain Python
   loop of the same computation (``designer.runtime.Controller.step`` + the plant's ZOH
   update in numpy), measured in this run. Target: >= 5e6 controller steps/s compiled.
2. A batch of 1,000 scenarios x 1e5 steps on all cores (prange), sensor noise drawn in the
   kernel, traces decimated 100x (statistics full rate), for the RFL and for the LMI kind
   (gains.json v2: observer with input memory + integrator, conditional anti-windup, absolute
   units around an operating point, every reading range-checked). Target: < 20 s on 2 cores.

Wall time is the target; the CPU time (``time.process_time``, summed over the threads) is
printed beside it because a machine shared with other jobs inflates the wall time: CPU time /
threads is what the run takes on idle cores.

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


#: Operating point, limits and sensor range of the benchmark documents (absolute units).
LIMITS = {"actuator": {"u_min": -8.0, "u_max": 12.0}, "operating_point": {"u0": 2.0, "y0": 10.0},
          "sensor": {"y_min": -90.0, "y_max": 110.0}}


def _doc():
    sec = rfl_section(relative_degree=1, b0=-0.58, k=chain_gains([-8.0]), order=3, L=50.0)
    return {"dt": DT, **LIMITS, "rfl": sec}


def python_loop(sys, doc, d):
    """The same computation as the compiled kernel, interpreted."""
    ctrl = Controller.from_design(doc, kind="rfl")
    Ad, Bd = zoh(sys.A, sys.B, DT)
    Bd = Bd[:, 0]
    C = np.asarray(sys.C)[0]
    D = float(np.asarray(sys.D)[0, 0])
    x = np.zeros(3)
    du_prev = 0.0
    u_out = np.empty(d.size)
    for k in range(d.size):
        y = ctrl.y0 + C @ x + D * du_prev + d[k]
        u = ctrl.step(y)
        u_out[k] = u
        x = Ad @ x + Bd * (u - ctrl.u0)
        du_prev = u - ctrl.u0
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
    t0, c0 = time.perf_counter(), time.process_time()
    u_py = python_loop(sys, doc, d[:n_py])
    t_py, c_py = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    resp = simulate_lti_batch([sys], doc, kind="rfl", t_final=n_jit * DT,
                              output_disturbance=d[:n_jit], decimate=1000)
    t_jit, c_jit = time.perf_counter() - t0, time.process_time() - c0
    chk = simulate_lti_batch([sys], doc, kind="rfl", t_final=n_py * DT,
                             output_disturbance=d[:n_py])
    agree = float(np.max(np.abs(chk.u[0] - u_py)))
    rate_py, rate_jit = n_py / t_py, n_jit / t_jit
    print("platform loop (3-state plant, 4-state HOSM observer, RFL r=1), one core")
    print(f"  plain Python loop : {rate_py:12,.0f} steps/s  ({n_py} steps, {t_py:.2f} s wall, "
          f"{c_py:.2f} s CPU: {n_py / c_py:,.0f} steps/CPU-s)")
    print(f"  compiled (numba)  : {rate_jit:12,.0f} steps/s  ({n_jit} steps, {t_jit:.2f} s wall, "
          f"{c_jit:.2f} s CPU: {n_jit / c_jit:,.0f} steps/CPU-s; incl. ZOH + output arrays)")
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
        t0, c0 = time.perf_counter(), time.process_time()
        r = simulate_lti_batch(arrays, gdoc, kind=kind, t_final=N * DT, output_disturbance=dd,
                               noise_std=0.01, seed=1, decimate=100)
        el, cpu = time.perf_counter() - t0, time.process_time() - c0
        nt = numba.get_num_threads()
        print(f"batch {kind}: {S} scenarios x {N} steps on {nt} threads: {el:.2f} s wall "
              f"({S * N / el:,.0f} steps/s; target < 20 s: {'met' if el < 20 else 'NOT met'}), "
              f"{cpu:.2f} s CPU (= {cpu / nt:.2f} s on {nt} idle cores); "
              f"diverged {int(r.diverged.sum())}, faulted {int(r.faulted.sum())}")


def _lmi_doc(sys):
    import control

    from designer.control.deploy import augment_integrator_continuous, continuous_controller

    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    Aa, Ba, _, _ = augment_integrator_continuous(A, B, C, D)
    Ka = -control.place(Aa, Ba, [-5, -6, -7, -8])
    L = control.place(A.T, C.T, [-20, -22, -24]).T
    sec = continuous_controller(A, B, C, D, L, Ka[:, :3], DT, Kq=float(Ka[0, 3]))
    return {"dt": DT, **LIMITS, "lmi": {"controller": sec}}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    main(ap.parse_args().quick)
