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
from identification.sampled import SampledModel
m = SampledModel.from_discrete([[0.95]], [[0.05]], [[1.0]], [[0.0]], 0.01)
doc = {"dt": 0.01, "units": {"input": "", "output": "", "time": "s"},
       "operating_point": {"u0": 0.0, "y0": 0.0}, "actuator": {"u_min": -2.0, "u_max": 2.0},
       "sensor": {"y_min": -10.0, "y_max": 10.0}, "plant_basis": {"description": "test"}}
from designer.control import deploy
from designer.control.laws import chain_gains, rfl_section
aug = m.augmented()[0].shape[0]
doc["lmi"] = {"status": "certified", "domain": "discrete",
              "controller": deploy.discrete_controller(m, np.full((1, 1), 0.3), np.full((1, aug), -0.5))}
doc["rfl"] = {**rfl_section(relative_degree=1, b0=0.5, k=chain_gains([-3.0]), order=2, L=1.0),
              "status": "uncertified"}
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
