"""Public facade of the LMI synthesis (kept for its callers; the code lives in the modules below).

* :mod:`designer.lmi.problem` — the parameterized cvxpy LMI problem (continuous and discrete)
* :mod:`designer.lmi.solve` — solver runs, fallback, status handling, solve bases, gain stage
* :mod:`designer.lmi.certify` — independent checks (eigenvalues, norms, LMIs in numpy)
* :mod:`designer.lmi.results` — :class:`SynthesisResult`, :class:`ObserverResult`, :class:`VertexReport`
* :mod:`designer.lmi.statefeedback` — :func:`synthesize_polytope`, :func:`synthesize`
* :mod:`designer.lmi.observer` — :func:`synthesize_observer` (dual LMI)
* :mod:`designer.lmi.diagnostics` — :func:`diagnose_infeasibility`
* :mod:`designer.lmi.objective` — :class:`Objective`
"""

from __future__ import annotations

from .diagnostics import diagnose_infeasibility
from .objective import Objective
from .observer import OBSERVER_REGION_SPEC, default_observer_region, synthesize_observer
from .plant_file import load_plant_spec, validate_plant_spec
from .problem import SynthesisProblem
from .results import ObserverResult, SynthesisResult, VertexReport
from .solve import MARGIN_FACTOR, SOLVER_TOLERANCES
from .statefeedback import synthesize, synthesize_polytope

__all__ = [
    "load_plant_spec",
    "validate_plant_spec",
    "Objective",
    "SynthesisProblem",
    "SynthesisResult",
    "VertexReport",
    "synthesize",
    "synthesize_polytope",
    "ObserverResult",
    "synthesize_observer",
    "default_observer_region",
    "OBSERVER_REGION_SPEC",
    "diagnose_infeasibility",
    "SOLVER_TOLERANCES",
    "MARGIN_FACTOR",
]
