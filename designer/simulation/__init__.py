"""Plants, the closed-loop simulator and closed-loop metrics.

* :mod:`designer.simulation.plants` — DC motors (Tables 3.1, 3.2), LuGre arm (Table 4.1),
  :class:`LTIPlant` with parameter schedules, exact ZOH helpers.
* :mod:`designer.simulation.closed_loop` — :func:`simulate_lti_batch` (compiled, parallel over
  scenarios, the runtime's own arithmetic), :func:`simulate` (any plant / controller),
  :func:`simulate_smooth_twisting_lti`.
* :mod:`designer.simulation.kernels` — numba kernels (compiles :mod:`designer.runtime`).
* :mod:`designer.simulation.metrics` — :func:`closed_loop_metrics`.
* :mod:`designer.simulation.scenarios` — the validation suite (integrator).
"""
