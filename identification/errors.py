"""Exception and warning types shared by every stage of the toolchain.

Every error a user can cause (bad file, bad field, bad option) is a :class:`DesignerError`
subclass that also subclasses the matching builtin, so ``except ValueError`` keeps working.
The CLI turns any ``DesignerError`` into one line on stderr and exit code 2; messages must
therefore name the file or field and say what was expected and what was found.
"""

__all__ = [
    "DesignerError",
    "DesignerWarning",
    "RecordingError",
    "DimensionError",
    "IdentificationError",
    "ConfigError",
    "DesignFailure",
]


class DesignerError(Exception):
    """Base class of every error the toolchain raises on purpose."""


class DesignerWarning(UserWarning):
    """A result was produced but an assumption behind it is doubtful (read the message)."""


class RecordingError(ValueError, DesignerError):
    """A recording file cannot be read or does not hold a usable experiment."""


class DimensionError(ValueError, DesignerError):
    """Arrays or matrices have shapes that do not fit together."""


class IdentificationError(ValueError, DesignerError):
    """The data cannot support the requested model (too short, not exciting, singular)."""


class ConfigError(ValueError, DesignerError):
    """A configuration or plant file has a missing, malformed or out-of-range field."""


class DesignFailure(RuntimeError, DesignerError):
    """The design problem is well posed but has no acceptable solution (CLI exit code 1)."""
