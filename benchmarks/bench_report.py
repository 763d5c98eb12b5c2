"""Render time and size of the bundled example's report (issue 10: under 3 s, under 5 MB).

Each measurement renders ``report.html`` from the artifacts of ``designer design`` (run once
here, or given with ``--run DIR``) in a fresh interpreter, so matplotlib's import and the
figure pool's start are counted, as in ``designer report DIR``:

* serial: every figure drawn in the rendering process (``workers=1``), the baseline;
* parallel: the figure pool over up to 2 cores (the default);
* cached: a second render in the same process (figures unchanged: drawn from the cache).

The CPU time of the rendering process is printed too: on a machine shared with other work
the wall times grow, the serial CPU time is what an idle machine's wall time would be.
``--fixture`` also measures the test fixture's report, which holds every section the
pipeline is adding (SPEC.md decision E: robustness, model vs data, trade-off), 34 figures.

Baseline in the same run: one reference figure (two panels, three 600-point lines each,
matplotlib's SVG backend) timed in the same interpreter, so the report's cost can be read as
"so many reference figures" on any machine, and the parallel / serial ratio.

Run: ``python benchmarks/bench_report.py [--run DIR] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 3.0
TARGET_BYTES = 5 * 1024 * 1024

CHILD = r"""
import io, json, sys, time
t0 = time.perf_counter()
c0 = time.process_time()
from reports.html import render_report
from reports import plotting
workers = int(sys.argv[2])
t1 = time.perf_counter()
path = render_report(sys.argv[1], workers=workers)
t2 = time.perf_counter()
c2 = time.process_time()
drawing = dict(plotting.LAST_RENDER.get("cpu_s", {}))
parallel = plotting.LAST_RENDER.get("parallel")
size = path.stat().st_size
# cached re-render in the same process
render_report(sys.argv[1], workers=workers)
t3 = time.perf_counter()
# the reference figure, in this process (matplotlib already imported)
import numpy as np
import matplotlib
from reports.plotting import new_figure
def reference():
    with matplotlib.rc_context(plotting.STYLE):
        fig = new_figure(9.6, 3.0, layout=None)
        t = np.linspace(0, 10, 600)
        for k in range(2):
            ax = fig.add_subplot(1, 2, k + 1)
            for j in range(3):
                ax.plot(t, np.sin((j + 1) * t))
            ax.set_xlabel("time [s]"); ax.set_ylabel("y")
        fig.savefig(io.StringIO(), format="svg")
reference()
r0 = time.perf_counter()
for _ in range(5):
    reference()
ref = (time.perf_counter() - r0) / 5
print(json.dumps({"import_s": t1 - t0, "render_s": t2 - t1, "total_s": t2 - t0,
                  "cpu_s": c2 - c0, "cached_s": t3 - t2, "bytes": size, "reference_s": ref,
                  "drawing_cpu_s": list(drawing.values()),
                  "parallel": parallel}))
"""


def child(run_dir: Path, workers: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(run_dir), str(workers)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def figure_count(run_dir: Path) -> int:
    return (run_dir / "report.html").read_text(encoding="utf-8").count("<figure id=")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a run folder of `designer design` (default: "
                                             "run the bundled example into a temporary one)")
    ap.add_argument("--repeat", type=int, default=3, help="renders per variant (best kept)")
    ap.add_argument("--fixture", action="store_true",
                    help="also time the test fixture's full-featured report")
    args = ap.parse_args()
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        run = args.run
        if run is None:
            run = Path(tmp) / "run"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "designer.cli", "design", "--out", str(run)],
                           capture_output=True, text=True, check=True,
                           env={**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")})
            print(f"designer design (bundled example):  {time.perf_counter() - t0:6.2f} s")
        cases = [("bundled example", run)]
        if args.fixture:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
            from tests.reports.fixtures import full_artifacts, sweep_artifact, write_run

            fx = write_run(Path(tmp) / "fixture", {**full_artifacts(), "sweep": sweep_artifact()})
            cases.append(("test fixture (every section)", fx))
        for label, folder in cases:
            ok &= report(label, folder, args.repeat)
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def report(label: str, run: Path, repeat: int) -> bool:
    results = {}
    for name, workers in (("serial", 1), ("parallel", 2)):
        runs = [child(run, workers) for _ in range(repeat)]
        results[name] = min(runs, key=lambda r: r["total_s"])
    n_fig = figure_count(run)
    s, p = results["serial"], results["parallel"]
    ref = min(s["reference_s"], p["reference_s"])
    print(f"== {label}: {n_fig} figures")
    print(f"reference figure (2 panels):        {ref * 1e3:6.1f} ms")
    for name, r in results.items():
        print(f"{name:<9} import {r['import_s']:5.2f} s  render {r['render_s']:5.2f} s  total "
              f"{r['total_s']:5.2f} s  = {r['total_s'] / ref:5.1f} reference figures  "
              f"(CPU of the rendering process {r['cpu_s']:5.2f} s)  cached re-render "
              f"{r['cached_s']:5.2f} s")
    print(f"parallel / serial (wall):           {p['total_s'] / s['total_s']:6.2f}")
    # on a machine shared with other work the wall times stretch; CPU times do not
    draw = p["drawing_cpu_s"]
    if p["parallel"] and draw:
        idle = p["cpu_s"] + max(draw)
        print(f"parallel CPU: rendering process {p['cpu_s']:5.2f} s, drawing workers "
              f"{', '.join(f'{x:.2f}' for x in draw)} s -> an idle 2-core machine: about "
              f"{idle:.2f} s (+ the pool start, overlapped with the sections)")
    print(f"serial CPU (an idle machine's serial wall time): {s['cpu_s']:5.2f} s")
    print(f"report size:                        {p['bytes'] / 1e6:6.2f} MB   target < "
          f"{TARGET_BYTES / 1e6:.2f} MB")
    best = min(s["total_s"], p["total_s"])
    print(f"render time (default, parallel):    {p['total_s']:6.2f} s    target < {TARGET_S:.0f} s"
          f"   ratio to target {p['total_s'] / TARGET_S:.2f}   (best of the two {best:.2f} s)")
    return p["total_s"] < TARGET_S and p["bytes"] < TARGET_BYTES


if __name__ == "__main__":
    sys.exit(main())
