"""System identification from recorded experiments: read, detrend, fit ARX, validate, d2c.

Knows nothing of ``designer`` or ``reports``.
"""

from .arx import ArxModel, fit_arx, fit_arx_iv
from .continuous import (
    ModelAnalysis,
    analyze,
    arx_to_discrete_tf,
    controllable_canonical,
    damping_of,
    tustin_d2c,
)
from .errors import (
    ConfigError,
    DesignerError,
    DesignerWarning,
    DesignFailure,
    DimensionError,
    IdentificationError,
    RecordingError,
)
from .identify import IdentifiedModel, identify
from .operating_point import OperatingPoint, estimate_operating_point
from .order import OrderSearch, select_order
from .recording import Recording, load_recording, recording_from_arrays
from .signals import chirp, prbs
from .validation import fit_percent, predict_arx, residual_tests, simulate_arx, validate_model

__all__ = [
    "ArxModel",
    "IdentifiedModel",
    "OperatingPoint",
    "OrderSearch",
    "Recording",
    "chirp",
    "estimate_operating_point",
    "fit_arx",
    "fit_arx_iv",
    "fit_percent",
    "identify",
    "load_recording",
    "predict_arx",
    "prbs",
    "recording_from_arrays",
    "residual_tests",
    "select_order",
    "simulate_arx",
    "validate_model",
    "ConfigError",
    "DesignerError",
    "DesignerWarning",
    "DesignFailure",
    "DimensionError",
    "IdentificationError",
    "ModelAnalysis",
    "RecordingError",
    "analyze",
    "arx_to_discrete_tf",
    "controllable_canonical",
    "damping_of",
    "tustin_d2c",
]
