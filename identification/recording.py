"""Reading and validating one experiment (input/output recording).

Formats: CSV (pandas), MATLAB ``.mat`` (scipy.io) and Parquet (pyarrow via pandas). Every
problem a user can make raises :class:`~identification.errors.RecordingError` whose message
names the file and says what was expected and what was found.
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import RecordingError

__all__ = ["Recording", "load_recording", "recording_from_arrays", "JITTER_TOL"]

#: Largest allowed deviation of a sample interval from dt, as a fraction of dt.
JITTER_TOL = 0.01
#: Fewest samples accepted in a recording at all.
MIN_SAMPLES = 10


@dataclass(frozen=True)
class Recording:
    """One SISO experiment sampled uniformly.

    Attributes
    ----------
    name : str
        Label (file stem unless given).
    u, y : ndarray, shape (N,)
        Input (e.g. volts) and output (e.g. degrees) samples.
    dt : float
        Sample time in seconds.
    t0 : float
        Time of the first sample in seconds.
    path : str or None
        Source file.
    sha256 : str or None
        Hex digest of the source file's bytes (provenance).
    """

    name: str
    u: np.ndarray
    y: np.ndarray
    dt: float
    t0: float = 0.0
    path: str | None = None
    sha256: str | None = None
    columns: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.u.size)

    @property
    def time(self) -> np.ndarray:
        """Sample instants in seconds, shape (N,)."""
        return self.t0 + self.dt * np.arange(self.n_samples)

    @property
    def duration_s(self) -> float:
        return self.dt * self.n_samples

    def source_dict(self) -> dict:
        """Provenance block for artifacts."""
        return {
            "path": self.path,
            "sha256": self.sha256,
            "samples": self.n_samples,
            "duration_s": self.duration_s,
            "columns": dict(self.columns),
        }


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_table(path: Path, label: str):
    """Return a mapping column name -> 1-D object/float array."""
    suffix = path.suffix.lower()
    if suffix == ".mat":
        return _read_mat(path, label)
    import pandas as pd

    if suffix in (".parquet", ".pq"):
        try:
            df = pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises many unrelated types
            raise RecordingError(f"{label}: not a readable Parquet file ({exc.__class__.__name__})") from None
        return {str(c): df[c].to_numpy() for c in df.columns}
    # CSV (default for .csv, .txt and anything else)
    raw = path.read_bytes()
    if not raw.strip():
        raise RecordingError(f"{label}: file is empty (expected a header line and numeric rows)")
    if b"\x00" in raw[:4096]:
        raise RecordingError(f"{label}: binary data, expected a CSV text file")
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RecordingError(f"{label}: not UTF-8 text, expected a CSV text file") from None
    try:
        df = pd.read_csv(path, sep=None, engine="python", comment="#", dtype=str, skipinitialspace=True)
    except pd.errors.ParserError as exc:
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "parse error"
        raise RecordingError(f"{label}: ragged or malformed CSV rows ({msg})") from None
    except pd.errors.EmptyDataError:
        raise RecordingError(f"{label}: file is empty (expected a header line and numeric rows)") from None
    except csv.Error as exc:
        raise RecordingError(f"{label}: cannot parse as CSV ({exc})") from None
    if df.shape[0] == 0:
        raise RecordingError(f"{label}: header only, no data rows")
    # pandas pads short rows with NaN silently: detect ragged rows explicitly.
    n_cols = df.shape[1]
    lines = [ln for ln in raw.decode("utf-8").splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    sep = _guess_sep(lines[0])
    for i, ln in enumerate(lines[1:], start=2):
        if len(ln.split(sep)) != n_cols:
            raise RecordingError(
                f"{label}: ragged row at line {i}: {len(ln.split(sep))} fields, header has {n_cols}"
            )
    return {str(c).strip(): df[c].to_numpy() for c in df.columns}


def _guess_sep(header: str) -> str:
    for sep in (",", ";", "\t"):
        if sep in header:
            return sep
    return ","


def _read_mat(path: Path, label: str):
    import scipy.io

    try:
        data = scipy.io.loadmat(path)
    except Exception as exc:
        raise RecordingError(f"{label}: not a readable MATLAB .mat file ({exc.__class__.__name__})") from None
    out = {}
    for key, val in data.items():
        if key.startswith("__"):
            continue
        arr = np.asarray(val)
        if arr.dtype.kind not in "fiu":
            continue
        if arr.ndim == 2 and 1 in arr.shape:
            out[key] = arr.ravel()
        elif arr.ndim == 2:
            # a matrix variable: expose its columns as <name>[0], <name>[1], ... and also
            # the conventional names when it is a 2/3-column [time,] u, y matrix.
            for j in range(arr.shape[1]):
                out[f"{key}[{j}]"] = arr[:, j]
            if arr.shape[1] == 3:
                out.setdefault("time", arr[:, 0])
                out.setdefault("u", arr[:, 1])
                out.setdefault("y", arr[:, 2])
            elif arr.shape[1] == 2:
                out.setdefault("u", arr[:, 0])
                out.setdefault("y", arr[:, 1])
    if not out:
        raise RecordingError(f"{label}: .mat file holds no numeric variables")
    return out


def _numeric_column(cols, name: str, label: str) -> np.ndarray:
    if name not in cols:
        have = ", ".join(repr(c) for c in list(cols)[:12])
        raise RecordingError(f"{label}: missing column {name!r} (columns present: {have})")
    raw = cols[name]
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None:
        vals = np.asarray(raw, dtype=object)
        for i, v in enumerate(vals):
            try:
                float(v)
            except (TypeError, ValueError):
                raise RecordingError(
                    f"{label}: column {name!r} row {i + 1}: expected a number, got {str(v)[:20]!r}"
                ) from None
        arr = vals.astype(float)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise RecordingError(
            f"{label}: column {name!r} has {int(bad.sum())} non-finite value(s) (NaN/inf), "
            f"first at row {i + 1}"
        )
    return arr


def _check_time(t: np.ndarray, label: str, time_col: str) -> tuple[float, float]:
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise RecordingError(
            f"{label}: time column {time_col!r} is not strictly increasing (row {i + 2}: "
            f"{t[i + 1]!r} after {t[i]!r})"
        )
    dt = float(np.median(d))
    jitter = float(np.max(np.abs(d - dt)) / dt)
    if jitter > JITTER_TOL:
        raise RecordingError(
            f"{label}: time column {time_col!r} is not uniformly sampled (max jitter "
            f"{100 * jitter:.1f} % of dt = {dt:.6g} s; at most {100 * JITTER_TOL:.0f} % accepted)"
        )
    # a least-squares dt is more accurate than the median for long records
    n = np.arange(t.size)
    dt = float(np.polyfit(n, t, 1)[0]) if t.size > 2 else dt
    return float(t[0]), dt


def load_recording(
    path,
    *,
    time_col: str = "time",
    input_col: str = "u",
    output_col: str = "y",
    dt: float | None = None,
    name: str | None = None,
) -> Recording:
    """Read one input/output recording and check that it is usable.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (any of ``, ; tab`` separators, ``#`` comments), ``.mat`` or ``.parquet``.
    time_col, input_col, output_col : str
        Column names. For ``.mat`` files a 2-D variable ``M`` exposes its columns as ``M[0]``,
        ``M[1]``…, and a 3-column matrix also as ``time, u, y`` (2 columns: ``u, y``).
    dt : float, optional
        Sample time in seconds, required when the file has no time column; when both are
        present they must agree within :data:`JITTER_TOL`.
    name : str, optional
        Label of the recording; defaults to the file stem.

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        With one line naming the file and the problem.
    """
    path = Path(path)
    label = f"recording '{path.name}'"
    if not path.is_file():
        raise RecordingError(f"{label}: file not found ({path})")
    cols = _read_table(path, label)
    u = _numeric_column(cols, input_col, label)
    y = _numeric_column(cols, output_col, label)
    if u.size < MIN_SAMPLES:
        raise RecordingError(f"{label}: only {u.size} samples, at least {MIN_SAMPLES} needed")
    columns = {"input": input_col, "output": output_col}
    if time_col in cols:
        t = _numeric_column(cols, time_col, label)
        t0, dt_file = _check_time(t, label, time_col)
        if dt is not None and abs(dt_file - dt) > JITTER_TOL * dt:
            raise RecordingError(
                f"{label}: --dt {dt} s disagrees with the time column ({dt_file:.6g} s)"
            )
        dt_used = dt_file
        columns["time"] = time_col
    else:
        if dt is None:
            raise RecordingError(
                f"{label}: no time column {time_col!r} and no dt given (pass --dt SECONDS)"
            )
        t0, dt_used = 0.0, float(dt)
    if not dt_used > 0:
        raise RecordingError(f"{label}: sample time must be > 0 s, got {dt_used}")
    if np.ptp(u) == 0.0:
        raise RecordingError(f"{label}: input column {input_col!r} is constant; nothing to identify")
    return Recording(
        name=name or path.stem,
        u=u,
        y=y,
        dt=dt_used,
        t0=t0,
        path=str(path),
        sha256=_sha256(path),
        columns=columns,
    )


def recording_from_arrays(u, y, *, dt: float, name: str = "arrays", t0: float = 0.0) -> Recording:
    """Wrap in-memory arrays as a :class:`Recording` with the same checks as files."""
    label = f"recording '{name}'"
    u = _numeric_column({"u": u}, "u", label)
    y = _numeric_column({"y": y}, "y", label)
    if u.shape != y.shape:
        raise RecordingError(f"{label}: input has {u.size} samples, output {y.size}")
    if not dt > 0:
        raise RecordingError(f"{label}: sample time must be > 0 s, got {dt}")
    return Recording(name=name, u=u, y=y, dt=float(dt), t0=t0)
