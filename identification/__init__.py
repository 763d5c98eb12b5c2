"""System identification from recorded experiments: read, detrend, fit ARX, validate, d2c.

Knows nothing of ``designer`` or ``reports``. Public names load lazily, so importing a small
piece (``identification.errors``) does not import python-control or scipy.
"""

from importlib import import_module

#: public name -> module that defines it
_LAZY = {
    "ArxModel": "arx", "fit_arx": "arx", "fit_arx_iv": "arx",
    "ModelAnalysis": "continuous", "analyze": "continuous", "arx_to_discrete_tf": "continuous",
    "controllable_canonical": "continuous", "damping_of": "continuous", "tustin_d2c": "continuous",
    "IdentifiedModel": "identify", "identify": "identify",
    "OperatingPoint": "operating_point", "estimate_operating_point": "operating_point",
    "OrderSearch": "order", "select_order": "order",
    "Recording": "recording", "load_recording": "recording", "recording_from_arrays": "recording",
    "chirp": "signals", "prbs": "signals",
    "fit_percent": "validation", "predict_arx": "validation", "residual_tests": "validation",
    "simulate_arx": "validation", "validate_model": "validation",
    "ConfigError": "errors", "DesignerError": "errors", "DesignerWarning": "errors",
    "DesignFailure": "errors", "DimensionError": "errors", "IdentificationError": "errors",
    "RecordingError": "errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'identification' has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value
