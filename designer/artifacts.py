"""Reading and writing the JSON artifacts that pass between stages.

Every artifact carries ``"schema_version"`` and is validated against the JSON Schema that
ships in ``designer/schemas/<kind>.schema.json`` before it is written. Writes are atomic
(temporary file in the same folder + ``os.replace``, :func:`designer.rundir.write_file_atomic`);
the CLI writes a run's files into a staging folder that :mod:`designer.rundir` swaps in as one
unit.

Reading is safe against hostile files (:func:`read_json`, :func:`loads_json`): only regular
files of bounded size are opened (FIFOs, devices and directories are refused without reading),
nesting deeper than :data:`MAX_JSON_DEPTH`, integers longer than :data:`MAX_INT_DIGITS` digits,
numbers outside the float range (``1e400``), duplicate keys and unpaired surrogates are refused
with :class:`~identification.errors.ConfigError` naming the file and the key path.
"""

from __future__ import annotations

import json
import math
import os
import re
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from identification.errors import ConfigError
from identification.files import MAX_TEXT_BYTES, read_text_bounded

__all__ = [
    "SCHEMA_VERSION",
    "to_jsonable",
    "schema",
    "validate",
    "write_json_atomic",
    "write_text_atomic",
    "read_json",
    "loads_json",
    "write_artifact",
    "read_artifact",
    "MAX_JSON_DEPTH",
    "MAX_INT_DIGITS",
    "MAX_NUMBER_CHARS",
    "named_bounds",
]

SCHEMA_VERSION = 2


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
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and an atomic rename."""
    from .rundir import write_file_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_file_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, document: Any) -> Path:
    """Serialize ``document`` (numpy allowed) as strict JSON and write it atomically."""
    text = json.dumps(to_jsonable(document), indent=1, allow_nan=False)
    return write_text_atomic(path, text + "\n")


#: Deepest nesting of arrays / objects accepted in a JSON file (artifacts need < 10).
MAX_JSON_DEPTH = 64
#: Longest integer literal accepted (digits): beyond int64 nothing in a design is an integer.
MAX_INT_DIGITS = 30
#: Longest number literal accepted (characters).
MAX_NUMBER_CHARS = 100

_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F][0-9a-fA-F]{2}")


class _Refused:
    """Placeholder for a number literal that was refused while parsing (see loads_json)."""

    __slots__ = ("why",)

    def __init__(self, why: str):
        self.why = why


class _DuplicateKey(Exception):
    pass


def _key_path(path: list) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "<root>"


def loads_json(text: str, *, label: str, allow_nonfinite: bool = True) -> Any:
    """Parse JSON ``text`` with the limits of :func:`read_json`; ``label`` names the source.

    ``NaN``, ``Infinity`` and ``-Infinity`` (not JSON, but what Python's ``json.dump`` writes
    for non-finite floats) are read as floats when ``allow_nonfinite`` (the consumer's
    validation then names the key), and refused otherwise.

    Raises
    ------
    ConfigError
        Malformed JSON, or a document over a limit (the message names the key path).
    """
    refused: list[_Refused] = []

    def parse_int(s: str):
        digits = len(s) - (s[0] == "-")
        if digits > MAX_INT_DIGITS:
            r = _Refused(f"an integer of {digits} digits; expected a number of at most "
                         f"{MAX_INT_DIGITS} digits")
            refused.append(r)
            return r
        return int(s)

    def parse_float(s: str):
        if len(s) > MAX_NUMBER_CHARS:
            r = _Refused(f"a number literal of {len(s)} characters; expected at most {MAX_NUMBER_CHARS}")
            refused.append(r)
            return r
        x = float(s)
        if not math.isfinite(x):
            r = _Refused(f"the number {s} is outside the range of a 64-bit float; expected a "
                         "finite number")
            refused.append(r)
            return r
        return x

    def parse_constant(s: str):
        if allow_nonfinite:
            return float(s)
        r = _Refused(f"{s} is not a JSON number; expected a finite number")
        refused.append(r)
        return r

    def pairs(items):
        d = {}
        for k, v in items:
            if k in d:
                raise _DuplicateKey(k)
            d[k] = v
        return d

    try:
        doc = json.loads(text, parse_int=parse_int, parse_float=parse_float,
                         parse_constant=parse_constant, object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{label}: not valid JSON ({exc.msg} at line {exc.lineno}, "
                          f"column {exc.colno})") from None
    except RecursionError:
        raise ConfigError(f"{label}: JSON nested too deeply; expected at most {MAX_JSON_DEPTH} "
                          "levels of arrays and objects") from None
    except _DuplicateKey as exc:
        raise ConfigError(f"{label}: key {_short(exc.args[0])} appears twice in the same object; "
                          "expected each key once") from None
    _check_tree(doc, label=label, scalars=bool(refused) or bool(_SURROGATE_ESCAPE.search(text)))
    return doc


def _short(s: str, n: int = 60) -> str:
    r = repr(s)
    return r if len(r) <= n else r[: n - 4] + "...'"


def _check_tree(doc: Any, *, label: str, scalars: bool) -> None:
    """Depth limit on containers; with ``scalars``, refused numbers and unpaired surrogates."""
    stack = [(doc, 0, ())]
    while stack:
        node, depth, path = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise ConfigError(f"{label}: key '{_key_path(list(path)[:8])}...': JSON nested deeper than "
                              f"{MAX_JSON_DEPTH} levels; expected at most {MAX_JSON_DEPTH}")
        if node.__class__ is dict:
            for k, v in node.items():
                if scalars and not _valid_text(k):
                    raise ConfigError(f"{label}: key path '{_key_path([*path, '?'])}': key with an unpaired "
                                      "UTF-16 surrogate; expected valid Unicode text")
                cls = v.__class__
                if cls is dict or cls is list:
                    stack.append((v, depth + 1, (*path, k)))
                elif scalars:
                    _check_scalar(v, label, (*path, k))
        elif node.__class__ is list:
            for i, v in enumerate(node):
                cls = v.__class__
                if cls is dict or cls is list:
                    stack.append((v, depth + 1, (*path, i)))
                elif scalars:
                    _check_scalar(v, label, (*path, i))
        elif scalars:
            _check_scalar(node, label, path)


def _check_scalar(v: Any, label: str, path) -> None:
    if v.__class__ is _Refused:
        raise ConfigError(f"{label}: key '{_key_path(list(path))}': {v.why}")
    if v.__class__ is str and not _valid_text(v):
        raise ConfigError(f"{label}: key '{_key_path(list(path))}': string with an unpaired UTF-16 "
                          "surrogate; expected valid Unicode text")


def _valid_text(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def read_json(path: str | os.PathLike, *, label: str | None = None,
              max_bytes: int = MAX_TEXT_BYTES, allow_nonfinite: bool = True) -> Any:
    """Read a JSON file safely; any problem raises :class:`ConfigError` naming it.

    Parameters
    ----------
    path : str or os.PathLike
    label : str, optional
        How the file is named in messages (default ``'<path>'``), e.g. ``"plant file 'p.json'"``.
    max_bytes : int
        Size limit (bytes), checked before reading.
    allow_nonfinite : bool
        Read ``NaN`` / ``Infinity`` literals as floats (default) or refuse them.

    Raises
    ------
    ConfigError
        Missing file, dangling link, directory, FIFO, device, unreadable, too large, not UTF-8,
        not valid JSON, or over a limit of :func:`loads_json`. A FIFO is refused without being
        opened, so nothing blocks.
    """
    label = label or f"'{path}'"
    text = read_text_bounded(path, label=label, max_bytes=max_bytes)
    return loads_json(text, label=label, allow_nonfinite=allow_nonfinite)


def write_artifact(path: str | os.PathLike, document: dict, kind: str) -> Path:
    """Add ``schema_version``, validate against the ``kind`` schema, write atomically."""
    doc = {"schema_version": SCHEMA_VERSION, **to_jsonable(document)}
    validate(doc, kind, source=str(path))
    return write_json_atomic(path, doc)


def read_artifact(path: str | os.PathLike, kind: str, *, label: str | None = None) -> dict:
    """Read (safely, see :func:`read_json`) and validate an artifact of kind ``kind``."""
    label = label or f"'{path}'"
    doc = read_json(path, label=label)
    if not isinstance(doc, dict):
        raise ConfigError(f"{label}: expected a JSON object at the top level, got {type(doc).__name__}")
    validate(doc, kind, source=label)
    return doc


def named_bounds(bounds) -> tuple[dict, dict]:
    """``(synthesis, deployed)`` of a ``bounds`` entry (gains.json ``lmi.bounds``, synthesis.json
    ``bounds``, sweep.json ``points[i].bounds``). A file written before the bounds were named
    (``bounds.{hinf, h2}``) held the synthesis bounds: they are read as such."""
    b = bounds if isinstance(bounds, dict) else {}
    if "synthesis" in b or "deployed" in b:
        syn, dep = b.get("synthesis"), b.get("deployed")
        return (syn if isinstance(syn, dict) else {}), (dep if isinstance(dep, dict) else {})
    return {k: b[k] for k in ("hinf", "h2") if k in b}, {}
