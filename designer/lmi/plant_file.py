"""PLANT.json: reading and validating the input of ``designer synthesize``.

Layout (DESIGN.md; every matrix is a list of rows)::

    {"labels": ["no payload", ...],                       (optional)
     "basis": "user" | "controllable_canonical" | ...,     (optional, default "user")
     "dt": 0.01,                                            (optional: discrete vertices, s)
     "vertices": [{"label": "...", "A": [[...]], "B1": ..., "B2": ..., "C1": ...,
                   "D11": ..., "D12": ..., "C2": ..., "D22": ..., "Cy": ...}, ...],
     "objective": {"hinf_weight": 1, "h2_weight": 1, "form": "squared",
                   "hinf_bound": null, "h2_bound": null, "gain_bound": null,
                   "minimize_gain": null, "suboptimality": 0.01},  (optional)
     "region": {"alpha": 10, "disk_radius": 200, "disk_center": 0, "min_damping": 0.707,
                "vertical_strip": null},                    (optional; absent: stability only)
     "observer_region": {...}}                              (optional)

Required per vertex: ``A, B1, B2, C1``. ``D11``/``D12`` default to zeros; ``C2``/``D22`` (the
H2 output z2 = C2 x + D22 u) are optional when there is no H2 objective (``D22`` defaults to
zeros); ``Cy`` is the measured output for the observer (default ``C1``), ``Dy``/``Dyw`` its
feedthroughs of u and w (default zeros). With ``dt`` the vertices are discrete
(``x[k+1] = A x[k] + ...``) and the region (always given in s-plane terms) is imposed through
its z-plane image.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from identification.errors import ConfigError

__all__ = ["load_plant_spec", "validate_plant_spec", "MATRIX_KEYS"]

MATRIX_KEYS = ("A", "B1", "B2", "C1", "D11", "D12", "C2", "D22", "Cy", "Dy", "Dyw")
#: Accepted values of the top-level ``basis`` key.
BASES = ("user", "controllable_canonical", "balanced_canonical", "sampled_canonical", "sampled_balanced")
_REQUIRED = ("A", "B1", "B2", "C1")
_TOP_KEYS = {
    "labels",
    "basis",
    "vertices",
    "objective",
    "region",
    "observer_region",
    "description",
    "source",
    "notes",
    "schema_version",
    "dt",
}


def _matrix(value, where: str) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [[value]]
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) == 0:
        raise ConfigError(f"{where}: expected a matrix (non-empty list of rows), got {type(value).__name__}")
    rows = list(value)
    if not all(isinstance(r, (list, tuple, np.ndarray)) for r in rows):
        raise ConfigError(f"{where}: expected a list of rows (list of lists of numbers), got a flat list")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise ConfigError(f"{where}: rows have different lengths {sorted(widths)}")
    out = np.empty((len(rows), widths.pop()))
    for i, r in enumerate(rows):
        for j, x in enumerate(r):
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                if isinstance(x, str) and x.lower() in (
                    "inf",
                    "-inf",
                    "nan",
                    "infinity",
                    "-infinity",
                ):
                    raise ConfigError(f"{where}[{i}][{j}]: non-finite entry {x!r}; expected a finite number")
                raise ConfigError(f"{where}[{i}][{j}]: expected a number, got {x!r}")
            if not math.isfinite(float(x)):
                raise ConfigError(f"{where}[{i}][{j}]: non-finite entry {x!r}; expected a finite number")
            out[i, j] = float(x)
    return out


def _shape_check(M: np.ndarray, expected: tuple, where: str):
    if M.shape != expected:
        raise ConfigError(
            f"{where}: wrong shape, expected {expected[0]}x{expected[1]}, got {M.shape[0]}x{M.shape[1]}"
        )


def _number(v, where, *, lo=None, positive=False, allow_null=True):
    if v is None and allow_null:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{where}: expected a number{' or null' if allow_null else ''}, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{where}: expected a positive number, got {v:g}")
    if lo is not None and v < lo:
        raise ConfigError(f"{where}: expected a number >= {lo:g}, got {v:g}")
    return v


def validate_plant_spec(spec, *, source: str = "plant") -> dict:
    """Check a PLANT.json dictionary and return a normalized copy.

    The copy has every vertex with ``label`` and all of ``A…D22`` (``C2``/``D22``/``Cy`` may be
    None) as lists of lists of floats, ``labels``, ``basis``, and ``objective``/``region`` as
    given (validated). Raises :class:`ConfigError` naming ``source`` and the field.
    """
    if not isinstance(spec, dict):
        raise ConfigError(f"{source}: expected a JSON object at the top level, got {type(spec).__name__}")
    unknown = sorted(set(spec) - _TOP_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown top-level key(s) {unknown}; expected some of {sorted(_TOP_KEYS)}"
        )
    if "vertices" not in spec:
        raise ConfigError(f"{source}: missing key 'vertices' (list of plant vertices)")
    verts = spec["vertices"]
    if not isinstance(verts, (list, tuple)) or len(verts) == 0:
        raise ConfigError(f"{source}: field 'vertices': expected a non-empty list of vertex objects")
    labels = spec.get("labels")
    if labels is not None:
        if not isinstance(labels, (list, tuple)) or not all(isinstance(s, str) for s in labels):
            raise ConfigError(f"{source}: field 'labels': expected a list of strings")
        if len(labels) != len(verts):
            raise ConfigError(
                f"{source}: field 'labels': expected {len(verts)} labels (one per vertex), got {len(labels)}"
            )
    basis = spec.get("basis", "user")
    if basis not in BASES:
        raise ConfigError(f"{source}: field 'basis': expected one of {list(BASES)}, got {basis!r}")
    dt = spec.get("dt")
    if dt is not None:
        _number(dt, f"{source}: field 'dt'", lo=0.0)

    out_vertices = []
    dims = None
    for i, v in enumerate(verts):
        where = f"{source}: field 'vertices[{i}]"
        if not isinstance(v, dict):
            raise ConfigError(f"{where}': expected an object, got {type(v).__name__}")
        extra = sorted(set(v) - set(MATRIX_KEYS) - {"label"})
        if extra:
            raise ConfigError(f"{where}': unknown key(s) {extra}; expected some of {['label', *MATRIX_KEYS]}")
        for k in _REQUIRED:
            if k not in v or v[k] is None:
                raise ConfigError(f"{where}.{k}': missing (required keys: {', '.join(_REQUIRED)})")
        mats = {k: _matrix(v[k], f"{where}.{k}'") for k in MATRIX_KEYS if v.get(k) is not None}
        A = mats["A"]
        n = A.shape[0]
        _shape_check(A, (n, n), f"{where}.A'")
        nw, m, p1 = mats["B1"].shape[1], mats["B2"].shape[1], mats["C1"].shape[0]
        _shape_check(mats["B1"], (n, nw), f"{where}.B1'")
        _shape_check(mats["B2"], (n, m), f"{where}.B2'")
        _shape_check(mats["C1"], (p1, n), f"{where}.C1'")
        mats.setdefault("D11", np.zeros((p1, nw)))
        mats.setdefault("D12", np.zeros((p1, m)))
        _shape_check(mats["D11"], (p1, nw), f"{where}.D11'")
        _shape_check(mats["D12"], (p1, m), f"{where}.D12'")
        if "C2" in mats:
            p2 = mats["C2"].shape[0]
            _shape_check(mats["C2"], (p2, n), f"{where}.C2'")
            mats.setdefault("D22", np.zeros((p2, m)))
            _shape_check(mats["D22"], (p2, m), f"{where}.D22'")
        elif "D22" in mats:
            raise ConfigError(f"{where}.C2': missing while D22 is given (z2 = C2 x + D22 u needs both)")
        if "Cy" in mats:
            _shape_check(mats["Cy"], (mats["Cy"].shape[0], n), f"{where}.Cy'")
        py = mats["Cy"].shape[0] if "Cy" in mats else p1
        if "Dy" in mats:
            _shape_check(mats["Dy"], (py, m), f"{where}.Dy'")
        if "Dyw" in mats:
            _shape_check(mats["Dyw"], (py, nw), f"{where}.Dyw'")
        shape_sig = {k: M.shape for k, M in mats.items()}
        if dims is None:
            dims = shape_sig
        else:
            for k in MATRIX_KEYS:
                if (k in dims) != (k in shape_sig):
                    raise ConfigError(
                        f"{where}.{k}': present in some vertices only (vertex 0 "
                        f"{'has' if k in dims else 'lacks'} it)"
                    )
                if k in dims and dims[k] != shape_sig[k]:
                    e, g = dims[k], shape_sig[k]
                    raise ConfigError(
                        f"{where}.{k}': wrong shape, expected {e[0]}x{e[1]} as in vertices[0], "
                        f"got {g[0]}x{g[1]} (all vertices need equal orders)"
                    )
        label = v.get("label", labels[i] if labels is not None else f"vertex {i}")
        if not isinstance(label, str):
            raise ConfigError(f"{where}.label': expected a string, got {label!r}")
        out_vertices.append(
            {"label": label, **{k: (mats[k].tolist() if k in mats else None) for k in MATRIX_KEYS}}
        )

    has_h2 = "C2" in dims
    obj = spec.get("objective", {})
    if obj is None:
        obj = {}
    if not isinstance(obj, dict):
        raise ConfigError(f"{source}: field 'objective': expected an object, got {type(obj).__name__}")
    if obj.get("form", "squared") not in ("squared", "linear", None):
        raise ConfigError(
            f"{source}: field 'objective.form': expected 'squared' or 'linear', got {obj.get('form')!r}"
        )
    from .objective import OBJECTIVE_KEYS

    extra = sorted(set(obj) - set(OBJECTIVE_KEYS))
    if extra:
        raise ConfigError(
            f"{source}: field 'objective': unknown key(s) {extra}; expected some of {list(OBJECTIVE_KEYS)}"
        )
    for k in ("hinf_weight", "h2_weight", "suboptimality"):
        _number(obj.get(k), f"{source}: field 'objective.{k}'", lo=0.0)
    for k in ("hinf_bound", "h2_bound", "gain_bound"):
        _number(obj.get(k), f"{source}: field 'objective.{k}'", positive=True)
    if obj.get("minimize_gain") is not None and not isinstance(obj.get("minimize_gain"), bool):
        raise ConfigError(f"{source}: field 'objective.minimize_gain': expected true, false or null, "
                          f"got {obj.get('minimize_gain')!r}")
    if not has_h2 and ((obj.get("h2_weight") or 0) > 0 or obj.get("h2_bound") is not None):
        raise ConfigError(
            f"{source}: field 'objective.h2_weight': an H2 objective needs vertices[i].C2 "
            "(the z2 output), which the vertices lack"
        )
    from .regions import Region

    for key in ("region", "observer_region"):
        if spec.get(key) is not None:
            Region.from_spec(spec[key], source=f"{source}: field '{key}'")
    out = {k: spec[k] for k in spec if k not in ("vertices", "labels")}
    out["basis"] = basis
    out["labels"] = [v["label"] for v in out_vertices]
    out["vertices"] = out_vertices
    return out


def load_plant_spec(path) -> dict:
    """Read and validate PLANT.json; :class:`ConfigError` (one line, file + field) if malformed."""
    from designer.artifacts import read_json, validate

    path = Path(path)
    spec = read_json(path)
    spec = validate_plant_spec(spec, source=f"'{path}'")
    try:
        validate({k: v for k, v in spec.items()}, "plant", source=f"'{path}'")
    except KeyError:  # schema not shipped (development tree without designer/schemas)
        pass
    return spec
