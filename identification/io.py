"""File-level entry points of the identification stage: recordings in, ``models.json`` out."""

from __future__ import annotations

from collections.abc import Sequence

from .errors import ConfigError
from .identify import IdentifiedModel, identify
from .recording import load_recording

__all__ = ["identify_recordings", "models_document", "TOOL_NAME"]

TOOL_NAME = "robust-designer"


def identify_recordings(
    paths: Sequence,
    *,
    validation: Sequence | None = None,
    names: Sequence[str] | None = None,
    columns: dict | None = None,
    orders: tuple = (None, None, None),
    options: dict | None = None,
) -> list[IdentifiedModel]:
    """Read every recording (and its validation recording), then identify each.

    All files are read and checked before any fit, so a bad file fails fast and nothing is
    half-done. ``columns`` holds ``time_col``, ``input_col``, ``output_col``, ``dt`` for
    :func:`~identification.recording.load_recording`; ``options`` the keyword options of
    :func:`~identification.identify.identify`.
    """
    columns = dict(columns or {})
    options = dict(options or {})
    if validation is not None and len(validation) != len(paths):
        raise ConfigError(
            f"{len(validation)} validation recording(s) for {len(paths)} recording(s): "
            "give one per estimation recording"
        )
    if names is not None and len(names) != len(paths):
        raise ConfigError(f"{len(names)} name(s) for {len(paths)} recording(s)")
    recs = [load_recording(p, **columns) for p in paths]
    labels = list(names) if names is not None else [r.name for r in recs]
    dupes = sorted({n for n in labels if labels.count(n) > 1})
    if dupes:
        raise ConfigError(f"recordings must have distinct names, got {', '.join(map(repr, dupes))} twice")
    vals = [load_recording(p, **columns) for p in validation] if validation else [None] * len(recs)
    na, nb, nk = orders
    return [
        identify(r, na=na, nb=nb, nk=nk, validation=v, name=n, **options)
        for r, v, n in zip(recs, vals, labels, strict=True)
    ]


def models_document(models: Sequence[IdentifiedModel]) -> dict:
    """The ``models.json`` document (without ``schema_version``, added by the writer)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        tool_version = version(TOOL_NAME)
    except PackageNotFoundError:  # running from a source tree
        tool_version = "unknown"
    return {"tool": {"name": TOOL_NAME, "version": tool_version},
            "models": [m.to_dict() for m in models]}
