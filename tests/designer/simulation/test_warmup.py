"""The background compilation fills numba's cache with the signature the validation uses.

Reference: numba itself — after :func:`run_tiny_loop`, a validation-shaped call (many plants,
a disturbance signal broadcast over them) must find the kernel compiled (one signature, none
added), in a fresh interpreter with an empty cache folder.
"""

import os
import subprocess
import sys

CHILD = """
import numpy as np
from designer.simulation import kernels, warmup
assert not warmup.is_cached()
warmup.run_tiny_loop()
assert warmup.is_cached()
from designer.simulation.closed_loop import simulate_lti_batch
m, doc = warmup.tiny_case()
for kind in ("lmi", "rfl"):
    simulate_lti_batch([m] * 5, doc, kind=kind, t_final=0.5, output_disturbance=np.ones(50), noise_std=0.01)
print(len(kernels.batch.signatures))
"""


def test_tiny_loop_compiles_the_validation_signature(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "1"  # loaded from the cache the tiny loop wrote, nothing recompiled
