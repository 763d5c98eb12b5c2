"""Cost of the safety nets of issue 11.4/11.5: the safe JSON reader and the run-folder swap.

1. ``designer.artifacts.loads_json`` (depth, number-size, duplicate-key and surrogate checks)
   against plain ``json.loads`` on the same text, measured in this run: a design-sized artifact
   (~1 MB of nested numbers) and a 32 MB array of floats (the worst case: a hook per number).
2. ``designer.rundir.RunFolder``: begin + write a 3 MB set of five files + commit (manifest
   with sha256, exchange, removal of the old run), against writing the same five files with
   ``write_file_atomic`` straight into the folder (the per-file replacement it supersedes).

Run: ``python benchmarks/bench_rundir.py``
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from designer.artifacts import loads_json
from designer.rundir import RunFolder, write_file_atomic


def _best(fn, repeat=5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_json() -> None:
    rng = np.random.default_rng(0)
    artifact = {"models": [{"name": f"m{i}", "bode": {"w": rng.random(2000).tolist(),
                                                      "mag_db": rng.random(2000).tolist()},
                            "A": rng.random((6, 6)).tolist()} for i in range(25)]}
    flat = {"x": rng.random(1_500_000).tolist()}
    for label, doc in (("artifact", artifact), ("flat floats", flat)):
        text = json.dumps(doc)
        plain = _best(lambda t=text: json.loads(t))
        safe = _best(lambda t=text: loads_json(t, label="x"))
        print(f"loads_json {label:<12} {len(text) / 1e6:6.1f} MB: plain {plain * 1e3:8.1f} ms, safe "
              f"{safe * 1e3:8.1f} ms, ratio {safe / plain:.2f}")


def bench_swap() -> None:
    rng = np.random.default_rng(1)
    files = {n: rng.bytes(600_000) for n in ("models.json", "synthesis.json", "gains.json",
                                             "validation.json", "report.html")}
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"

        def per_file():
            out.mkdir(exist_ok=True)
            for n, b in files.items():
                write_file_atomic(out / n, b)

        def as_unit():
            with RunFolder(out, command="bench") as run:
                for n, b in files.items():
                    write_file_atomic(run.file(n), b)
                run.commit()

        base = _best(per_file)
        shutil_rm(out)
        unit = _best(as_unit)
    print(f"run folder, 5 files 3.0 MB: per-file replace {base * 1e3:7.1f} ms, one-unit swap "
          f"{unit * 1e3:7.1f} ms, ratio {unit / base:.2f}")


def shutil_rm(p: Path) -> None:
    import shutil

    shutil.rmtree(p, ignore_errors=True)


if __name__ == "__main__":
    bench_json()
    bench_swap()
