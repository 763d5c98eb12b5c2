"""``designer identify`` on long CSV recordings: wall time and peak memory, against a baseline
measured in the same run.

Targets (issue 11.2): a 10⁷-row CSV (about 240-280 MB) identified (default order search, validation,
spectral estimate, models.json) within 60 s and 2 GB peak resident memory on 2 cores.

Every measurement runs in a fresh Python subprocess that reports its own peak resident set size
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``) and CPU time; the machine may be shared, so the wall
time is also given as a ratio to the baseline measured just before it in the same run:

* baseline ``pandas.read_csv(path)`` (the default C reader, float columns) of the same file;
* optionally (``--old-reader``) the reader this project used before (``pandas.read_csv(sep=None,
  engine="python", dtype=str)`` then ``float``), which needed 5.1 GB and 10 minutes at 10⁷ rows.

Run: ``python benchmarks/bench_recordings.py [--rows 1000000 10000000] [--old-reader]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_ROWS = 10_000_000
TARGET_WALL_S = 60.0
TARGET_PEAK_MB = 2048.0

_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
kind, path, out = sys.argv[1], sys.argv[2], sys.argv[3]
if kind == "pandas":
    import pandas as pd
    df = pd.read_csv(path)
    n = len(df)
elif kind == "old":
    import pandas as pd
    df = pd.read_csv(path, sep=None, engine="python", comment="#", dtype=str, skipinitialspace=True)
    u = df["u"].to_numpy().astype(float); y = df["y"].to_numpy().astype(float)
    n = u.size
else:
    from designer.cli import main
    code = main(["identify", path, "--out", out])
    if code != 0:
        sys.exit(code)
    n = None
wall = time.perf_counter() - t0
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": wall, "peak_mb": ru.ru_maxrss / 1024.0, "cpu_s": ru.ru_utime + ru.ru_stime,
                  "rows": n}))
"""


def make_csv(path: Path, n: int, seed: int = 0) -> None:
    """time, u, y of a second-order plant with equation noise, 6 decimals (pyarrow writer)."""
    import pyarrow as pa
    import pyarrow.csv as pcsv
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    u = np.round(rng.standard_normal(n), 6)
    A = [1.0, -1.8, 0.81]
    y = np.round(lfilter([0.0, 0.01, 0.008], A, u) + lfilter([1.0], A, 1e-3 * rng.standard_normal(n)), 6)
    t = np.round(1e-3 * np.arange(n), 3)
    pcsv.write_csv(pa.table({"time": t, "u": u, "y": y}), path)


def measure(kind: str, path: Path, out: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", _CHILD, kind, str(path), str(out)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{kind} on {path.name} failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[1_000_000, TARGET_ROWS])
    ap.add_argument("--old-reader", action="store_true", help="also time the previous reader (slow)")
    args = ap.parse_args(argv)
    ok = True
    with tempfile.TemporaryDirectory(prefix="bench-recordings-") as tmp:
        tmp = Path(tmp)
        print(f"{'rows':>10} {'file MB':>8} | {'pandas read s':>13} {'MB':>7} | {'identify s':>10} {'cpu s':>7} "
              f"{'peak MB':>8} | {'wall/base':>9} {'peak/base':>9} {'peak/file':>9}")
        for n in args.rows:
            f = tmp / f"rec_{n}.csv"
            t0 = time.perf_counter()
            make_csv(f, n)
            size_mb = f.stat().st_size / 2**20
            base = measure("pandas", f, tmp / "o")
            ident = measure("identify", f, tmp / f"out_{n}")
            doc = json.loads((tmp / f"out_{n}" / "models.json").read_text())
            m = doc["models"][0]
            print(f"{n:>10,} {size_mb:>8.1f} | {base['wall_s']:>13.2f} {base['peak_mb']:>7.0f} | "
                  f"{ident['wall_s']:>10.2f} {ident['cpu_s']:>7.2f} {ident['peak_mb']:>8.0f} | "
                  f"{ident['wall_s'] / base['wall_s']:>9.2f} {ident['peak_mb'] / base['peak_mb']:>9.2f} "
                  f"{ident['peak_mb'] / size_mb:>9.2f}")
            print(f"{'':>10} selected ARX {m['arx']['na']},{m['arx']['nb']},{m['arx']['nk']}; scoring "
                  f"{m['order_selection']['scoring']['method']}; (generation {time.perf_counter() - t0:.1f} s)")
            if args.old_reader:
                old = measure("old", f, tmp / "o")
                print(f"{'':>10} previous reader: {old['wall_s']:.1f} s, {old['peak_mb']:.0f} MB "
                      f"(identify is {old['wall_s'] / ident['wall_s']:.1f}x faster, "
                      f"{old['peak_mb'] / ident['peak_mb']:.1f}x less memory including the whole stage)")
            if n >= TARGET_ROWS:
                passed = ident["wall_s"] <= TARGET_WALL_S and ident["peak_mb"] <= TARGET_PEAK_MB
                ok &= passed
                print(f"{'':>10} target at {n:,} rows: <= {TARGET_WALL_S:.0f} s and <= {TARGET_PEAK_MB:.0f} MB: "
                      f"{'PASS' if passed else 'FAIL'}")
            f.unlink()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
