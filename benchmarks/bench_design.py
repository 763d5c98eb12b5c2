"""Wall time of ``designer design`` on the bundled example, cold and warm, per stage.

Target (issue 5): under 15 s wall on a cold start on the 2-core machine. "Cold" here means a
fresh interpreter and an empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new folder), so
every kernel is compiled; "warm" reuses that cache, as a user's second run does.

Run: ``python benchmarks/bench_design.py``.
"""

import os
import re
import subprocess
import sys
import tempfile
import time

TARGET_S = 15.0


def run(cache_dir, out_dir):
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "designer.cli", "design", "--out", out_dir],
                          capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t0
    stages = re.findall(r"\] (.*?) \.\.\. ([0-9.]+) s", proc.stderr)
    return wall, stages


def main():
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import designer.cli"], check=True)
        t_import = time.perf_counter() - t0
        cold, stages = run(cache, out)
        warm, warm_stages = run(cache, out)
    print(f"interpreter + import designer.cli: {t_import:6.2f} s")
    print(f"cold run (empty numba cache):      {cold:6.2f} s   target < {TARGET_S:.0f} s   "
          f"ratio to target {cold / TARGET_S:.2f}")
    for (name, t), (_, tw) in zip(stages, warm_stages, strict=True):
        print(f"  {name:<62} cold {float(t):6.2f} s   warm {float(tw):6.2f} s")
    print(f"warm run:                          {warm:6.2f} s   (cold / warm {cold / warm:.2f})")
    ok = cold < TARGET_S
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
