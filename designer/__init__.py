"""Robust controller design from identified models.

Public names are loaded lazily so that ``import designer.runtime`` (the deployable
controller) pulls in numpy only, never cvxpy, numba or python-control.
"""

from identification.lazy import lazy_exports

__version__ = "0.1.0"

#: public name -> module that defines it
_LAZY = {
    # LMI synthesis (designer/lmi)
    "synthesize": "designer.lmi.synthesis",
    "synthesize_polytope": "designer.lmi.synthesis",
    "Objective": "designer.lmi.synthesis",
    "SynthesisResult": "designer.lmi.synthesis",
    "Polytope": "designer.lmi.polytope",
    "Region": "designer.lmi.regions",
    "synthesize_observer": "designer.lmi.synthesis",
    "ObserverResult": "designer.lmi.synthesis",
    "load_plant_spec": "designer.lmi.synthesis",
    # observers and control laws (designer/control)
    "StateDisturbanceObserver": "designer.control.observers",
    "DriftObserver": "designer.control.observers",
    "ExtendedStateObserver": "designer.control.observers",
    "chain_gains": "designer.control.laws",
    "chain_lqr": "designer.control.laws",
    "fit_chain": "designer.control.laws",
    "choose_relative_degree": "designer.control.laws",
    "rfl_section": "designer.control.laws",
    "SmoothTwistingController": "designer.control.laws",
    # closed-loop simulation (designer/simulation)
    "simulate_lti_batch": "designer.simulation.closed_loop",
    "closed_loop_metrics": "designer.simulation.metrics",
    # deployable controller
    "Controller": "designer.runtime",
    # the whole design from a configuration (designer/config.py, designer/pipeline.py)
    "DesignConfig": "designer.config",
    "load_config": "designer.config",
    "run_design": "designer.pipeline",
    "write_design": "designer.pipeline",
}

__all__ = sorted(_LAZY) + ["__version__"]


__getattr__ = lazy_exports(globals(), _LAZY)
