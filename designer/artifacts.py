"""Reading and writing the JSON artifacts that pass between stages.

Every artifact carries ``"schema_version"`` and is validated against the JSON Schema that
ships in ``designer/schemas/<kind>.schema.json`` before it is written. Writes are atomic
(temporary file in the same folder + ``os.replace``): a failed run never leaves a partial
file and never clobbers the previous good one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from identification.errors import ConfigError

__all__ = [
    "SCHEMA_VERSION",
    "to_jsonable",
    "schema",
    "validate",
    "write_json_atomic",
    "write_text_atomic",
    "read_json",
    "write_artifact",
    "read_artifact",
]

SCHEMA_VERSION = 1


def to_jsonable(obj: Any) -> Any:
    """Convert numpy arrays/scalars, complex numbers (as ``[re, im]``) and tuples for JSON.

    Non-finite floats become strings ``"inf"``, ``"-inf"``, ``"nan"`` so the files stay strict
    JSON (``allow_nan=False``); :func:`from_jsonable_float` reads them back.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return obj


def from_jsonable_float(x: Any) -> float:
    """Inverse of the non-finite float encoding of :func:`to_jsonable`."""
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    return float(x)


@cache
def schema(kind: str) -> dict:
    """The JSON Schema shipped for artifact ``kind`` (``"models"``, ``"gains"``, …)."""
    path = resources.files("designer") / "schemas" / f"{kind}.schema.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise KeyError(f"no JSON Schema shipped for artifact kind {kind!r}") from None


def validate(document: dict, kind: str, *, source: str | None = None) -> None:
    """Validate ``document`` against the shipped schema; raise :class:`ConfigError` if not."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema(kind))
    errors = sorted(validator.iter_errors(document), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        where = ".".join(str(p) for p in e.absolute_path) or "<root>"
        name = source or f"{kind}.json"
        raise ConfigError(f"{name}: field '{where}': {e.message}")


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: str | os.PathLike, document: Any) -> Path:
    """Serialize ``document`` (numpy allowed) as strict JSON and write it atomically."""
    text = json.dumps(to_jsonable(document), indent=1, allow_nan=False)
    return write_text_atomic(path, text + "\n")


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file; a missing or malformed file raises :class:`ConfigError` naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"'{path}': file not found") from None
    except (UnicodeDecodeError, IsADirectoryError, PermissionError) as exc:
        raise ConfigError(f"'{path}': cannot be read as UTF-8 text ({exc.__class__.__name__})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"'{path}': not valid JSON ({exc.msg} at line {exc.lineno})") from None


def write_artifact(path: str | os.PathLike, document: dict, kind: str) -> Path:
    """Add ``schema_version``, validate against the ``kind`` schema, write atomically."""
    doc = {"schema_version": SCHEMA_VERSION, **to_jsonable(document)}
    validate(doc, kind, source=str(path))
    return write_json_atomic(path, doc)


def read_artifact(path: str | os.PathLike, kind: str) -> dict:
    """Read and validate an artifact written by :func:`write_artifact`."""
    doc = read_json(path)
    if not isinstance(doc, dict):
        raise ConfigError(f"'{path}': expected a JSON object at the top level")
    validate(doc, kind, source=str(path))
    return doc
