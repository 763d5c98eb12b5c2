"""System identification from recorded experiments: read, detrend, fit ARX, validate, d2c.

Knows nothing of ``designer`` or ``reports``.
"""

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

__all__ = [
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
