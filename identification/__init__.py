"""System identification from recorded experiments: read, detrend, fit ARX, validate, d2c.

Knows nothing of ``designer`` or ``reports``. Public names load lazily, so importing a small
piece (``identification.errors``) does not import python-control or scipy.
"""

from identification.lazy import lazy_exports

_MODULES = {
    "arx": ("ArxModel", "fit_arx", "fit_arx_iv"),
    "continuous": ("ModelAnalysis", "ZohConversion", "analyze", "arx_to_discrete_tf",
                   "controllable_canonical", "damping_of", "delay_free_part", "tustin_d2c", "zoh_d2c"),
    "identify": ("IdentifiedModel", "identify"),
    "io": ("identify_recordings", "models_document"),
    "operating_point": ("Equilibrium", "OperatingPoint", "estimate_operating_point",
                        "model_operating_point"),
    "order": ("JointOrderSearch", "OrderSearch", "check_grid", "select_common_order", "select_order"),
    "recording": ("Recording", "load_recording", "recording_from_arrays"),
    "sampled": ("SampledModel",),
    "signals": ("chirp", "prbs"),
    "spectral": ("ModelResponse", "SpectralEstimate", "arx_frequency_response", "welch_frf"),
    "validation": ("fit_percent", "predict_arx", "residual_tests", "simulate_arx", "validate_model"),
    "errors": ("ConfigError", "DesignerError", "DesignerWarning", "DesignFailure", "DimensionError",
               "IdentificationError", "RecordingError"),
}
#: public name -> module that defines it
_LAZY = {name: f"identification.{module}" for module, names in _MODULES.items() for name in names}

__all__ = sorted(_LAZY)

__getattr__ = lazy_exports(globals(), _LAZY)
