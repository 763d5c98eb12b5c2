"""Wall time of ``designer design`` from recordings alone, per plant family (issue 8).

Target: at most 30 s warm per family on the 2-core machine. Each family is designed twice in a
fresh interpreter with one numba cache (the first run compiles the kernels, the second is the
warm run a user's second design sees); the bundled example is timed the same way as the
baseline of the same run. Printed: warm wall time, the ratio to the target, the ratio to the
bundled example, the design's LMI status and verdict and the slowest stage.

Run: ``python benchmarks/bench_families.py [--keep DIR] [family ...]`` (``--keep``: the warm
runs' artifacts are kept in ``DIR/<family>``).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 30.0
ROOT = Path(__file__).resolve().parents[1]
FAMILIES = ("servo", "thermal", "arm", "unstable", "daisy_robot_arm")


def _run(config: Path | None, out: str, cache: str) -> tuple[float, str, dict]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    cmd = [sys.executable, "-m", "designer.cli", "design"] + ([str(config)] if config else []) + \
        ["--out", out, "--no-report"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"{config}: exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
    gains = json.loads((Path(out) / "gains.json").read_text())
    stages = re.findall(r"\] (.*?) \.\.\. ([0-9.]+) s", proc.stderr)
    stages += [(m.group(1), m.group(2)) for m in re.finditer(
        r"\] (.*?) \.\.\.\n(?:.*\n)*?\s+done in ([0-9.]+) s", proc.stderr)]
    slow = max(stages, key=lambda s: float(s[1]), default=("-", "0"))
    return wall, f"{slow[0][:40]} {float(slow[1]):.1f} s", gains


def main(argv: list[str]) -> int:
    keep = None
    if argv[:1] == ["--keep"]:
        keep, argv = Path(argv[1]), argv[2:]
    names = argv or list(FAMILIES)
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as tmp:
        _run(None, f"{tmp}/base0", cache)  # compile the kernels once
        base, _, _ = _run(None, f"{tmp}/base", cache)
        print(f"bundled example (baseline), warm: {base:6.1f} s")
        print(f"{'family':<17} {'warm s':>7} {'/target':>8} {'/example':>9}  {'LMI status':<12} "
              f"{'verdict':<8} slowest stage")
        worst = 0.0
        for name in names:
            cfg = ROOT / "data" / "families" / name / "config.toml"
            _run(cfg, f"{tmp}/{name}0", cache)
            wall, slow, g = _run(cfg, str(keep / name) if keep else f"{tmp}/{name}", cache)
            worst = max(worst, wall / TARGET_S)
            verdict = "pass" if g["verdict"]["lmi"]["pass"] else "FAIL"
            print(f"{name:<17} {wall:7.1f} {wall / TARGET_S:8.2f} {wall / base:9.2f}  "
                  f"{g['lmi']['status']:<12} {verdict:<8} {slow}")
        print(f"worst ratio to the {TARGET_S:.0f} s target: {worst:.2f} ({'met' if worst <= 1 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
