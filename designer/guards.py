"""Turning numeric trouble caused by the user's input into input errors (CLI exit 2).

A 400-digit integer, ``1e300`` scalings or an absurd order overflow somewhere deep in a
computation; without help that surfaces as an ``OverflowError`` or ``FloatingPointError``
(an "internal error"). Where the numbers of a computation come only from the user's files
and options, wrap it in :func:`numeric_input`: the overflow becomes a
:class:`NumericInputError` (a :class:`~identification.errors.ConfigError`) that names the input
and the stage. The better fix is a scale check that names the key before the computation;
this is the net under it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from identification.errors import ConfigError

__all__ = ["NumericInputError", "numeric_input", "INPUT_ERRORS"]

#: Exceptions that mean "the input's numbers are out of a usable scale" inside numeric_input.
INPUT_ERRORS = (OverflowError, FloatingPointError)


class NumericInputError(ConfigError):
    """Numeric overflow in a computation fed only by the user's input (exit 2)."""


@contextlib.contextmanager
def numeric_input(stage: str, source: str, *, numpy_overflow: bool = False) -> Iterator[None]:
    """Map numeric overflow inside the block to :class:`NumericInputError`.

    Parameters
    ----------
    stage : str
        What is being computed, e.g. ``"identification"`` (named in the message).
    source : str
        The inputs the numbers come from, e.g. ``"config 'plant.toml'"`` or
        ``"recording 'sym.csv' with --dt 1e-300"``.
    numpy_overflow : bool
        Also make numpy raise on overflow inside the block (``np.errstate(over="raise")``).
        Use it only around code where an overflow can come from nothing but the input (input
        scaling, unit conversion), never around solvers or norm computations that overflow
        harmlessly on purpose.

    Raises
    ------
    NumericInputError
        ``"<source>: numeric overflow during <stage> (<detail>); expected values of a usable
        scale (check the units and magnitudes)"``; the original exception is chained.
    """
    if numpy_overflow:
        import numpy as np

        ctx: contextlib.AbstractContextManager = np.errstate(over="raise")
    else:
        ctx = contextlib.nullcontext()
    try:
        with ctx:
            yield
    except INPUT_ERRORS as exc:
        detail = " ".join(str(exc).split()) or exc.__class__.__name__
        raise NumericInputError(
            f"{source}: numeric overflow during {stage} ({exc.__class__.__name__}: {detail}); "
            "expected values of a usable scale (check the units and magnitudes of the input)"
        ) from exc
