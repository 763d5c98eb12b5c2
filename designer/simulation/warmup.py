"""Compile the closed-loop kernel in a background process while the design runs.

The first ``designer design`` on a machine spends most of its time in numba compiling
:func:`designer.simulation.kernels.batch` (about 10 s on 2 cores); identification and the LMI
stages before the validation need only one core. :func:`start` launches a child interpreter that
runs one tiny closed loop through :func:`designer.simulation.closed_loop.simulate_lti_batch`
(the same call, hence the same compiled signature) and so fills numba's on-disk cache; the
validation then loads the kernel from the cache instead of compiling it. When the kernel is
already cached, numba cannot cache, or the child fails, nothing changes: the validation compiles
as it would have.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

__all__ = ["start", "is_cached", "tiny_case", "run_tiny_loop"]

#: Longest the validation waits for the background compilation, s (it then compiles itself).
WAIT_S = 120.0


def is_cached() -> bool:
    """True when numba's cache folder holds compiled code of the ``batch`` kernel (a data file:
    the index alone is written empty whenever the cache is flushed)."""
    from . import kernels

    try:
        path = Path(kernels.batch._cache._cache_path)
    except AttributeError:  # NullCache: no usable cache
        return True  # nothing a background process could do
    return any(path.glob("kernels.batch-*.nbc"))


class _Handle:
    def __init__(self, proc: subprocess.Popen | None):
        self.proc = proc

    def wait(self) -> None:
        """Wait for the background compilation (at most :data:`WAIT_S`); never raises."""
        if self.proc is None:
            return
        try:
            self.proc.wait(timeout=WAIT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.proc = None

    def close(self) -> None:
        """Stop the background compilation if it still runs (the design ended early)."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.proc = None


def start() -> _Handle:
    """Start compiling the kernel in a child process unless it is cached (or numba's JIT is off)."""
    if os.environ.get("NUMBA_DISABLE_JIT") == "1" or is_cached():
        return _Handle(None)
    try:
        code = "from designer.simulation.warmup import run_tiny_loop; run_tiny_loop()"
        proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return _Handle(None)
    return _Handle(proc)


def tiny_case():
    """``(model, gains_doc)``: a first-order sampled plant and an uncertified design document
    for it (LMI-form and RFL controllers), enough for :func:`simulate_lti_batch`."""
    import numpy as np

    from designer.control import deploy
    from designer.control.laws import chain_gains, rfl_section
    from identification.sampled import SampledModel

    m = SampledModel.from_discrete([[0.9]], [[0.1]], [[1.0]], [[0.0]], 0.01)
    aug = m.augmented()[0].shape[0]
    sec = deploy.discrete_controller(m, np.full((m.n, 1), 0.5), np.full((1, aug), -1.0), Kq=-0.1)
    rfl = rfl_section(relative_degree=1, b0=1.0, k=chain_gains([-5.0]), order=2, L=1.0)
    doc = {"dt": 0.01, "units": {"input": "", "output": "", "time": "s"},
           "operating_point": {"u0": 0.0, "y0": 0.0}, "actuator": {"u_min": -1.0, "u_max": 1.0},
           "sensor": {"y_min": -10.0, "y_max": 10.0}, "plant_basis": {"description": "warm-up"},
           "lmi": {"status": "certified", "domain": "discrete", "controller": sec},
           "rfl": {**rfl, "status": "uncertified"}}
    return m, doc


def run_tiny_loop() -> None:
    """One 10-sample closed loop of two first-order plants with the LMI-form controller."""
    import numpy as np

    from .closed_loop import simulate_lti_batch

    m, doc = tiny_case()
    # two plants and a disturbance signal: the (S, N) broadcasts of a design (layout "A")
    simulate_lti_batch([m, m], doc, kind="lmi", t_final=0.1, output_disturbance=np.full(10, 0.1),
                       noise_std=0.01)
