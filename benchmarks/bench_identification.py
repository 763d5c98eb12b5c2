"""ARX fit and order-search speed and accuracy against a plain numpy baseline measured in the same run.

Targets (issue 2, issue 8.3), on 10^6 samples:
* ``fit_arx`` (3, 2, 0), a blocked Householder QR, in at most 0.5x the time of ``numpy.column_stack`` +
  ``numpy.linalg.lstsq``, and equal to it to 1e-10 relative;
* ``select_order`` over na, nb in 1..10, nk in 0..3 (400 structures: Gram scores, leaders re-scored by QR)
  in at most 10x that baseline.

Run: ``python benchmarks/bench_identification.py [N]`` (e.g. 10000000 for a long record).
"""

import sys
import time

import numpy as np
from scipy.signal import lfilter

from identification.arx import fit_arx
from identification.order import select_order


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def baseline(u, y):
    """The plain way: explicit regressor matrix and a dense least-squares solve."""
    N = y.size
    Phi = np.column_stack([-y[2:N - 1], -y[1:N - 2], -y[0:N - 3], u[3:N], u[2:N - 1]])
    return np.linalg.lstsq(Phi, y[3:], rcond=None)[0]


def main(n=1_000_000):
    rng = np.random.default_rng(0)
    u = rng.standard_normal(n)
    a = [-1.4203, 0.6370, -0.2166]
    y = lfilter([-0.0246, 0.01], [1.0, *a], u) + lfilter([1.0], [1.0, *a], 1e-3 * rng.standard_normal(n))
    ref = baseline(u, y)
    m = fit_arx(u, y, na=3, nb=2, nk=0, dt=0.05)
    rel = np.linalg.norm(np.concatenate([m.a, m.b]) - ref) / np.linalg.norm(ref)
    assert rel < 1e-10, f"fit_arx disagrees with the baseline ({rel:.1e})"
    t_base = best_of(lambda: baseline(u, y))
    t_fit = best_of(lambda: fit_arx(u, y, na=3, nb=2, nk=0, dt=0.05))
    t_search = best_of(lambda: select_order(u, y, dt=0.05, na_max=10, nb_max=10, nk_max=3), repeat=3)
    s = select_order(u, y, dt=0.05, na_max=10, nb_max=10, nk_max=3)
    print(f"samples: {n}")
    print(f"fit_arx vs lstsq, relative difference of the estimate: {rel:.1e}")
    print(f"order search scoring: {s.scoring}")
    print(f"baseline column_stack + lstsq (3,2,0): {1e3 * t_base:8.1f} ms")
    print(f"fit_arx (3,2,0):                       {1e3 * t_fit:8.1f} ms   ratio {t_fit / t_base:5.2f}  (target <= 0.5)")
    print(f"select_order ({len(s.candidates)} structures):        {1e3 * t_search:8.1f} ms   ratio {t_search / t_base:5.2f}  (target <= 10)")
    ok = t_fit <= 0.5 * t_base and t_search <= 10 * t_base
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000))
