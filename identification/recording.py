"""Reading and validating one experiment (input/output recording).

Formats: CSV (pyarrow's typed CSV reader), MATLAB ``.mat`` (scipy.io) and Parquet (pyarrow).
Every problem a user can make raises :class:`~identification.errors.RecordingError` whose
message names the file and the column and says what was expected and what was found.

What "read as meant" means here:

* the file must be a regular file no larger than :data:`MAX_RECORDING_BYTES` (a directory,
  FIFO or device is refused at once, :func:`identification.files.check_regular_file`);
* only the columns used are converted, directly to float64 (memory proportional to the data:
  a 10⁷-row CSV needs about twice its size, ``benchmarks/bench_recordings.py``);
* a UTF-8 byte-order mark is dropped, whole-line ``#`` comments are skipped, the separator is
  the most frequent of ``, ; tab`` in the header line;
* column names must be unique (``y,y`` is refused: which one would be meant?);
* a value must be a number as written in CSV (``1.5``, ``-2e-3``, ``inf``); ``1_000``, ``0x10``,
  ``true`` are refused with the row. Booleans, text and bytes columns (Parquet) are refused;
* a time column may hold seconds, or date-times / durations (Parquet timestamp, duration,
  date, time-of-day types; CSV ISO 8601 date-times ``2024-01-01T00:00:00.5`` or durations
  ``0 days 00:00:01.5`` / ``00:00:01.5``), converted to seconds from the first sample;
* every used column must have the same length (``.mat`` variables are separate arrays);
* every value must be finite and within ``±`` :data:`MAX_ABS_VALUE`, and a varying column
  must vary by more than :data:`MIN_SPREAD` (the identification squares the data: larger
  magnitudes overflow, smaller ones underflow).
"""

from __future__ import annotations

import csv
import hashlib
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import RecordingError
from .files import check_regular_file

__all__ = ["Recording", "load_recording", "recording_from_arrays", "check_recordings",
           "check_causality", "common_sample_time", "CausalityCheck", "JITTER_TOL",
           "MAX_RECORDING_BYTES", "MAX_ABS_VALUE", "MIN_SPREAD", "MIN_SAMPLES"]

#: Largest allowed deviation of a sample interval from dt, as a fraction of dt.
JITTER_TOL = 0.01
#: Fewest samples accepted in a recording at all.
MIN_SAMPLES = 10
#: Largest recording file read (bytes); about 4.5·10⁷ CSV rows of time, u, y.
MAX_RECORDING_BYTES = 1 << 30
#: Largest magnitude of a recorded value: squares and lagged products of 10⁷ samples must stay
#: far from overflow (1e100² · 10⁸ = 1e208 < 1.8e308).
MAX_ABS_VALUE = 1e100
#: Smallest spread (max − min) of a varying column: squares must stay far from underflow.
MIN_SPREAD = 1e-100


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
        Time of the first sample in seconds (0 for a date-time column: the origin is in
        ``columns["time_origin"]``).
    path : str or None
        Source file.
    sha256 : str or None
        Hex digest of the source file's bytes (provenance).
    columns : dict
        Column names used (``input``, ``output``, ``time``, ``reference``) and time-column
        facts.
    reference : ndarray, shape (N,), or None
        Recorded reference (set point or dither of a closed-loop experiment, in its own units,
        e.g. the output's), read from the same rows as ``u`` and ``y``; None when no reference
        column was asked for.
    """

    name: str
    u: np.ndarray
    y: np.ndarray
    dt: float
    t0: float = 0.0
    path: str | None = None
    sha256: str | None = None
    columns: dict = field(default_factory=dict)
    reference: np.ndarray | None = None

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

    @property
    def label(self) -> str:
        """How the recording is named in messages: ``recording 'file.csv'``."""
        return f"recording '{Path(self.path).name}'" if self.path else f"recording '{self.name}'"

    def source_dict(self) -> dict:
        """Provenance block for artifacts."""
        return {
            "path": self.path,
            "sha256": self.sha256,
            "samples": self.n_samples,
            "duration_s": self.duration_s,
            "columns": dict(self.columns),
        }


# ---------------------------------------------------------------------------------------
# column values
# ---------------------------------------------------------------------------------------
@dataclass
class _Column:
    """A column as read: float64 values, or seconds with time facts."""

    values: np.ndarray
    meta: dict = field(default_factory=dict)


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _check_values(arr: np.ndarray, name: str, label: str) -> np.ndarray:
    """Finite and within the scale limits, else one line naming the column and row."""
    bad = ~np.isfinite(arr)
    if bad.any():
        i = _first_bad(bad)
        raise RecordingError(
            f"{label}: column {name!r} has {int(bad.sum())} missing or non-finite value(s) (empty, "
            f"NaN, inf), first at row {i + 1}; expected finite numbers")
    if arr.size:
        big = float(np.max(np.abs(arr)))
        if big > MAX_ABS_VALUE:
            i = _first_bad(np.abs(arr) > MAX_ABS_VALUE)
            raise RecordingError(
                f"{label}: column {name!r} holds values up to {big:.3g} (first at row {i + 1}), beyond "
                f"the ±{MAX_ABS_VALUE:.0e} the identification can square without overflow; expected "
                "values in physical units (rescale the column)")
        spread = float(np.ptp(arr))
        if 0.0 < spread < MIN_SPREAD:
            raise RecordingError(
                f"{label}: column {name!r} varies by only {spread:.3g}, below the {MIN_SPREAD:.0e} the "
                "identification can square without underflow; expected values in physical units "
                "(rescale the column)")
    return arr


def _arrow_numeric(col, name: str, label: str, *, time: bool) -> _Column:
    """Arrow array → float64 (numbers) or seconds (date-time / duration, time column only)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = col.type
    if pa.types.is_dictionary(t):
        col = col.cast(t.value_type) if hasattr(col, "cast") else col
        t = col.type
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
    if pa.types.is_boolean(t):
        raise RecordingError(f"{label}: column {name!r} is boolean, expected a numeric column "
                             "(integer or floating point)")
    if pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_binary(t) \
            or pa.types.is_large_binary(t) or pa.types.is_fixed_size_binary(t):
        kind = "text" if "string" in str(t) else "bytes"
        raise RecordingError(f"{label}: column {name!r} holds {kind} ({t}), expected a numeric column "
                             "(integer or floating point)")
    temporal = (pa.types.is_timestamp(t) or pa.types.is_duration(t) or pa.types.is_date(t)
                or pa.types.is_time(t))
    if temporal:
        if not time:
            raise RecordingError(f"{label}: column {name!r} holds {t} values, expected numbers "
                                 "(only the time column may hold dates or durations)")
        return _temporal_seconds(col, name, label)
    if not (pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t)):
        raise RecordingError(f"{label}: column {name!r} has type {t}, expected a numeric column "
                             "(integer or floating point)")
    if col.null_count:
        i = _first_bad(np.asarray(pc.is_null(col)))
        raise RecordingError(
            f"{label}: column {name!r} has {col.null_count} missing or non-finite value(s) (empty, "
            f"NaN, inf), first at row {i + 1}; expected finite numbers")
    # zero-copy view of the (combined) Arrow buffer: no second copy of the data
    return _Column(np.asarray(col.cast(pa.float64()) if not pa.types.is_float64(t) else col))


_UNIT_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _temporal_seconds(col, name: str, label: str) -> _Column:
    """Seconds from the first sample (date-times) or as given (durations, times of day)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if col.null_count:
        i = _first_bad(np.asarray(pc.is_null(col)))
        raise RecordingError(f"{label}: time column {name!r} has {col.null_count} missing value(s), "
                             f"first at row {i + 1}; expected a time for every sample")
    t = col.type
    if pa.types.is_date32(t):
        ints, scale = np.asarray(col.cast(pa.int32())).astype(np.int64), 86400.0
    elif pa.types.is_date64(t):
        ints, scale = np.asarray(col.cast(pa.int64())), 1e-3
    else:
        width = pa.int32() if pa.types.is_time32(t) else pa.int64()
        ints, scale = np.asarray(col.cast(width)).astype(np.int64), _UNIT_S[t.unit]
    if ints.size == 0:
        return _Column(np.zeros(0))
    meta = {"time_type": str(t)}
    if pa.types.is_timestamp(t) or pa.types.is_date(t):
        meta["time_origin"] = str(col[0])
        secs = (ints - ints[0]).astype(float) * scale  # exact integer differences first
    else:
        secs = ints.astype(float) * scale
    return _Column(secs, meta)


# ---------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------
_COMMENT = re.compile(rb"(?m)^[ \t]*#[^\n]*(?:\n|$)")
_NONSPACE = re.compile(rb"\S")
_NUMBER = re.compile(r"^\s*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf|infinity|nan)\s*$",
                     re.IGNORECASE)


def _split_header(raw: bytes, label: str, pos: int = 0):
    """(names, separator, byte offset of the first data line), the header starting at ``pos``."""
    n = len(raw)
    while pos < n:
        end = raw.find(b"\n", pos)
        end = n if end < 0 else end
        line = raw[pos:end]
        if line.strip():
            break
        pos = end + 1
    else:
        raise RecordingError(f"{label}: file is empty (expected a header line and numeric rows)")
    try:
        text = line.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError:
        raise RecordingError(f"{label}: not UTF-8 text, expected a CSV text file") from None
    counts = {s: text.count(s) for s in (",", ";", "\t")}
    sep = max(counts, key=lambda s: counts[s]) if any(counts.values()) else ","
    names = [c.strip() for c in next(csv.reader([text], delimiter=sep))]
    seen: dict[str, int] = {}
    for i, nm in enumerate(names):
        if nm in seen:
            raise RecordingError(
                f"{label}: duplicate column name {nm!r} (columns {seen[nm] + 1} and {i + 1}); expected "
                "unique column names")
        seen[nm] = i
    names = [nm if nm else f"column {i + 1}" for i, nm in enumerate(names)]
    return names, sep, min(end + 1, n)


def _ragged_line(data: bytes, sep: str, n_cols: int):
    """(data row, number of fields) of the first row whose field count differs from the header."""
    i = 0
    for ln in data.decode("utf-8", errors="replace").splitlines():
        if not ln.strip():
            continue
        i += 1
        k = len(next(csv.reader([ln], delimiter=sep)))
        if k != n_cols:
            return i, k
    return None


def _read_csv(raw: bytes, label: str, wanted: list[str], time_col: str | None):
    import pyarrow as pa
    import pyarrow.csv as pcsv

    if not raw or raw.isspace():  # isspace stops at the first other byte: no copy
        raise RecordingError(f"{label}: file is empty (expected a header line and numeric rows)")
    if b"\x00" in raw[:4096]:
        raise RecordingError(f"{label}: binary data, expected a CSV text file")
    bom = 3 if raw.startswith(b"\xef\xbb\xbf") else 0
    if b"#" in raw and _COMMENT.search(raw, bom):  # the substring test is a fast scan
        raw = _COMMENT.sub(b"", raw[bom:])
        bom = 0
    names, sep, start = _split_header(raw, label, bom)
    cols_present = {nm: i for i, nm in enumerate(names)}
    missing = [w for w in wanted if w not in cols_present]
    if missing:
        have = ", ".join(repr(c) for c in names[:12])
        raise RecordingError(f"{label}: missing column {missing[0]!r} (columns present: {have})")
    if _NONSPACE.search(raw, start) is None:
        raise RecordingError(f"{label}: header only, no data rows")
    data = pa.py_buffer(raw).slice(start)
    use = list(wanted) + ([time_col] if time_col in cols_present and time_col not in wanted else [])

    def read(include, types):
        return pcsv.read_csv(
            pa.BufferReader(data),
            read_options=pcsv.ReadOptions(column_names=names, use_threads=True),
            parse_options=pcsv.ParseOptions(delimiter=sep),
            convert_options=pcsv.ConvertOptions(include_columns=include, column_types=types,
                                                 strings_can_be_null=False))

    try:  # fast path: every used column typed float64 in one pass
        table = read(use, {c: pa.float64() for c in use})
        return {c: _arrow_numeric(table.column(c), c, label, time=c == time_col) for c in use}
    except pa.ArrowInvalid as exc:
        msg = str(exc)
    if "Expected" in msg and "columns" in msg:
        hit = _ragged_line(raw[start:], sep, len(names))  # error path only: the copy is fine
        if hit:
            raise RecordingError(f"{label}: ragged row: data row {hit[0]} has {hit[1]} fields, the "
                                 f"header has {len(names)}; expected the same number in every row")
        raise RecordingError(f"{label}: ragged or malformed CSV rows ({msg.splitlines()[0][:120]})")
    if "column #" not in msg:
        raise RecordingError(f"{label}: cannot parse as CSV ({msg.splitlines()[0][:120]})")
    # slow path (errors and date-time columns): one column at a time
    return {c: _csv_column(read, c, label, time=c == time_col) for c in use}


def _csv_column(read, name: str, label: str, *, time: bool) -> _Column:
    import pyarrow as pa

    try:
        return _arrow_numeric(read([name], {name: pa.float64()}).column(name), name, label, time=time)
    except pa.ArrowInvalid:
        pass
    strings = read([name], {name: pa.string()}).column(name)
    vals = strings.to_pylist()
    first = next((v for v in vals if v is not None), "")
    if time and not _NUMBER.match(first):
        for ttype in (pa.timestamp("ns"), pa.timestamp("ns", tz="UTC")):
            try:
                return _arrow_numeric(read([name], {name: ttype}).column(name), name, label, time=True)
            except pa.ArrowInvalid:
                pass
        return _text_time(vals, name, label)
    for i, v in enumerate(vals):
        if v is not None and not _NUMBER.match(v):
            what = "time column" if time else "column"
            raise RecordingError(f"{label}: {what} {name!r} row {i + 1}: expected a number, got "
                                 f"{v[:20]!r}")
    raise RecordingError(f"{label}: column {name!r}: expected numbers")


def _text_time(vals: list, name: str, label: str) -> _Column:
    """A CSV time column of text: ISO 8601 date-times pyarrow did not take, or durations
    (``0 days 00:00:01.5``, ``00:00:01.5``); the first unreadable row is reported."""
    import pandas as pd
    import pyarrow as pa

    s = pd.Series(vals, dtype=object)
    first = s.iloc[0]
    as_dt = pd.to_datetime(pd.Series([first]), errors="coerce", format="ISO8601", utc=True)
    if not as_dt.isna().iloc[0] and not _looks_like_time(first):
        parsed = pd.to_datetime(s, errors="coerce", format="ISO8601", utc=True)
        kind = "an ISO 8601 date-time like row 1"
        to_arrow = pa.timestamp("ns", tz="UTC")
    else:
        parsed = pd.to_timedelta(s, errors="coerce")
        kind = "seconds, an ISO 8601 date-time (2024-01-01T00:00:00.5) or a duration (00:00:01.5)"
        to_arrow = pa.duration("ns")
    bad = parsed.isna().to_numpy()
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise RecordingError(f"{label}: time column {name!r} row {row + 1}: expected {kind}, got "
                             f"{str(vals[row])[:30]!r}")
    if to_arrow == pa.duration("ns"):
        ints = parsed.to_numpy("timedelta64[ns]").view(np.int64)
    else:
        ints = parsed.dt.tz_localize(None).to_numpy("datetime64[ns]").view(np.int64)
    return _temporal_seconds(pa.array(ints, type=pa.int64()).cast(to_arrow), name, label)


def _looks_like_time(v) -> bool:
    import pandas as pd

    try:
        pd.to_timedelta(v)
        return True
    except (ValueError, TypeError):
        return False


# ---------------------------------------------------------------------------------------
# Parquet and MATLAB
# ---------------------------------------------------------------------------------------
def _read_parquet(path: Path, label: str, wanted: list[str], time_col: str | None):
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
        names = list(pf.schema_arrow.names)
    except Exception as exc:  # pyarrow raises many unrelated types
        raise RecordingError(f"{label}: not a readable Parquet file ({exc.__class__.__name__})") from None
    seen = set()
    for nm in names:
        if nm in seen:
            raise RecordingError(f"{label}: duplicate column name {nm!r}; expected unique column names")
        seen.add(nm)
    missing = [w for w in wanted if w not in seen]
    if missing:
        have = ", ".join(repr(c) for c in names[:12])
        raise RecordingError(f"{label}: missing column {missing[0]!r} (columns present: {have})")
    use = list(wanted) + ([time_col] if time_col in seen and time_col not in wanted else [])
    try:
        table = pf.read(columns=use)
    except Exception as exc:
        raise RecordingError(f"{label}: not a readable Parquet file ({exc.__class__.__name__})") from None
    return {c: _arrow_numeric(table.column(c), c, label, time=c == time_col) for c in use}


def _read_mat(path: Path, label: str, wanted: list[str], time_col: str | None):
    import scipy.io

    try:
        data = scipy.io.loadmat(path)
    except NotImplementedError:
        raise RecordingError(f"{label}: MATLAB v7.3 (HDF5) .mat files are not supported; save it with "
                             "save(..., '-v7')") from None
    except Exception as exc:
        raise RecordingError(f"{label}: not a readable MATLAB .mat file ({exc.__class__.__name__})") from None
    out: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    for key, val in data.items():
        if key.startswith("__"):
            continue
        arr = np.asarray(val)
        if arr.dtype.kind not in "fiu":
            kinds[key] = {"b": "boolean", "c": "complex", "U": "text", "S": "bytes", "O": "a cell or "
                          "struct"}.get(arr.dtype.kind, str(arr.dtype))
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
        else:
            kinds[key] = f"a {arr.ndim}-D array of shape {arr.shape}"
    if not out:
        raise RecordingError(f"{label}: .mat file holds no numeric variables")
    cols = {}
    for w in list(wanted) + ([time_col] if time_col in out and time_col not in wanted else []):
        if w not in out:
            if w in kinds:
                raise RecordingError(f"{label}: variable {w!r} is {kinds[w]}, expected a numeric vector")
            have = ", ".join(repr(c) for c in list(out)[:12])
            raise RecordingError(f"{label}: missing column {w!r} (columns present: {have})")
        cols[w] = _Column(np.ascontiguousarray(out[w], dtype=float))
    return cols


# ---------------------------------------------------------------------------------------
# time and the public readers
# ---------------------------------------------------------------------------------------
def _check_time(t: np.ndarray, label: str, time_col: str) -> tuple[float, float]:
    d = np.diff(t)
    if np.any(d <= 0):
        i = _first_bad(d <= 0)
        raise RecordingError(
            f"{label}: time column {time_col!r} is not strictly increasing (row {i + 2}: "
            f"{float(t[i + 1]):.10g} after {float(t[i]):.10g})"
        )
    dt = float(np.median(d))
    jitter = float(np.max(np.abs(d - dt)) / dt)
    del d
    if jitter > JITTER_TOL:
        raise RecordingError(
            f"{label}: time column {time_col!r} is not uniformly sampled (max jitter "
            f"{100 * jitter:.1f} % of dt = {dt:.6g} s; at most {100 * JITTER_TOL:.0f} % accepted)"
        )
    # a least-squares dt is more accurate than the median for long records (closed form)
    n = t.size
    if n > 2:
        k = np.arange(n, dtype=float) - (n - 1) / 2.0
        dt = float(k @ (t - t[0]) / (n * (n * n - 1) / 12.0))
    return float(t[0]), dt


def load_recording(
    path,
    *,
    time_col: str = "time",
    input_col: str = "u",
    output_col: str = "y",
    dt: float | None = None,
    name: str | None = None,
    reference_col: str | None = None,
) -> Recording:
    """Read one input/output recording and check that it is usable.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (any of ``, ; tab`` separators, ``#`` comments), ``.mat`` or ``.parquet``
        (see the module docstring for what is accepted).
    time_col, input_col, output_col : str
        Column names. For ``.mat`` files a 2-D variable ``M`` exposes its columns as ``M[0]``,
        ``M[1]``…, and a 3-column matrix also as ``time, u, y`` (2 columns: ``u, y``).
    dt : float, optional
        Sample time in seconds, required when the file has no time column; when both are
        present they must agree within :data:`JITTER_TOL`.
    name : str, optional
        Label of the recording; defaults to the file stem.
    reference_col : str, optional
        Column of a recorded reference (set point or dither of a closed-loop experiment), read
        in the same pass as the input and output and checked like them
        (:attr:`Recording.reference`); a missing column is refused like a missing input.

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        With one line naming the file and the problem.
    """
    from .files import read_bytes_bounded

    path = Path(path)
    label = f"recording '{path.name}'"
    check_regular_file(path, label=label, max_bytes=MAX_RECORDING_BYTES, error=RecordingError)
    if dt is not None and not (isinstance(dt, (int, float)) and not isinstance(dt, bool)
                               and np.isfinite(dt) and dt > 0):
        raise RecordingError(f"{label}: the sample time (columns.dt or --dt) must be a finite number of "
                             f"seconds > 0, got {dt!r}")
    roles = {"time": time_col, "input": input_col, "output": output_col}
    for a, b in (("input", "output"), ("time", "input"), ("time", "output")):
        if roles[a] == roles[b]:
            raise RecordingError(f"{label}: the {a} and {b} columns are both {roles[a]!r} "
                                 f"(columns.{a} / columns.{b}, or --{a}-col / --{b}-col); expected "
                                 "different columns")
    wanted = [input_col, output_col]
    if reference_col is not None:
        if reference_col in wanted or reference_col == time_col:
            raise RecordingError(f"{label}: reference column {reference_col!r} is also the "
                                 f"{'time' if reference_col == time_col else 'input or output'} "
                                 "column; expected the column of the recorded set point or dither")
        wanted.append(reference_col)
    suffix = path.suffix.lower()
    if suffix == ".mat":
        cols = _read_mat(path, label, wanted, time_col)
        digest = _sha256(path)
    elif suffix in (".parquet", ".pq"):
        cols = _read_parquet(path, label, wanted, time_col)
        digest = _sha256(path)
    else:  # CSV (default for .csv, .txt and anything else)
        raw = read_bytes_bounded(path, label=label, max_bytes=MAX_RECORDING_BYTES, error=RecordingError)
        digest = hashlib.sha256(raw).hexdigest()
        cols = _read_csv(raw, label, wanted, time_col)
        del raw
    lengths = {c: v.values.size for c, v in cols.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{c!r} has {n}" for c, n in lengths.items())
        raise RecordingError(f"{label}: columns have different lengths ({desc} samples); expected one "
                             "value per sample in every column")
    u = _check_values(cols[input_col].values, input_col, label)
    y = _check_values(cols[output_col].values, output_col, label)
    if u.size < MIN_SAMPLES:
        raise RecordingError(f"{label}: only {u.size} samples, at least {MIN_SAMPLES} needed")
    columns = {"input": input_col, "output": output_col}
    reference = None
    if reference_col is not None:
        reference = _check_values(cols[reference_col].values, reference_col, label)
        columns["reference"] = reference_col
    if time_col in cols:
        tcol = cols[time_col]
        t = _check_values(tcol.values, time_col, label)
        t0, dt_file = _check_time(t, label, time_col)
        del t
        if dt is not None and abs(dt_file - dt) > JITTER_TOL * dt:
            raise RecordingError(
                f"{label}: --dt {dt} s disagrees with the time column {time_col!r} ({dt_file:.6g} s)"
            )
        dt_used = dt_file
        columns["time"] = time_col
        columns.update(tcol.meta)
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
        sha256=digest,
        columns=columns,
        reference=reference,
    )


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _array_column(raw, name: str, label: str) -> np.ndarray:
    arr = np.asarray(raw)
    if arr.dtype.kind == "b":
        raise RecordingError(f"{label}: {name!r} is boolean, expected numbers")
    if arr.dtype.kind not in "fiu":
        raise RecordingError(f"{label}: {name!r} has dtype {arr.dtype}, expected numbers")
    if arr.ndim != 1:
        raise RecordingError(f"{label}: {name!r} must be a 1-D array, got shape {arr.shape}")
    return _check_values(np.array(arr, dtype=float), name, label)


def recording_from_arrays(u, y, *, dt: float, name: str = "arrays", t0: float = 0.0,
                          reference=None) -> Recording:
    """Wrap in-memory arrays as a :class:`Recording` with the same checks as files
    (``reference``, shape (N,), optional: a recorded set point or dither)."""
    label = f"recording '{name}'"
    u = _array_column(u, "u", label)
    y = _array_column(y, "y", label)
    if u.shape != y.shape:
        raise RecordingError(f"{label}: input has {u.size} samples, output {y.size}; expected equal "
                             "lengths")
    if reference is not None:
        reference = _array_column(reference, "reference", label)
        if reference.shape != u.shape:
            raise RecordingError(f"{label}: reference has {reference.size} samples, input {u.size}; "
                                 "expected equal lengths")
    if isinstance(dt, bool) or not (np.isfinite(dt) and dt > 0):
        raise RecordingError(f"{label}: sample time must be a finite number > 0 s, got {dt!r}")
    return Recording(name=name, u=u, y=y, dt=float(dt), t0=t0, reference=reference,
                     columns={} if reference is None else {"reference": "reference"})



# ---------------------------------------------------------------------------------------
# checks across the recordings of one design, before any heavy stage
# ---------------------------------------------------------------------------------------
#: Largest numerator or denominator of the rational ratio of two sample times accepted for
#: resampling (``resample_poly`` with up/down factors up to this).
MAX_RESAMPLE_FACTOR = 20
#: Relative tolerance of a sample-time ratio against its rational approximation.
RATE_RATIO_TOL = 1e-3
#: Lags (samples) of the causality test: past and future input lags 0 … CAUSALITY_LAGS.
CAUSALITY_LAGS = 30
#: Output lags of the causality test's regression (they absorb the plant's dynamics).
CAUSALITY_AR = 10
#: Samples (the middle of a long record) used by the causality test: its cost is bounded.
CAUSALITY_WINDOW = 20000
#: 99.9 % quantile of chi-square with CAUSALITY_LAGS degrees of freedom: above it the future
#: inputs explain the output (noise alone stays below it 999 times in 1000).
CAUSALITY_CHI2 = 59.7
#: "Overwhelming": the non-causal statistic at least this many times its 99.9 % quantile ...
SWAP_OVERWHELMING = 10.0
#: ... and at least this many times the causal one. Closed-loop recordings (the input reacts to
#: the output) have a large non-causal statistic too, but a far larger causal one (measured on
#: ``data/families/unstable/*_validation.csv``: ratio 0.1; swapped open-loop recordings: 2.7–24).
SWAP_RATIO = 2.0


@dataclass(frozen=True)
class CausalityCheck:
    """Non-causal (output leading input) against causal dependence of one recording.

    The regression ``y(k) = Σ_{i=1}^{na} a_i y(k−i) + Σ_{τ=0}^{L} b_τ u(k−τ) + Σ_{τ=1}^{L}
    f_τ u(k+τ) + c`` on the standardized signals; ``noncausal = N ln(V_no_future / V_full)`` (how
    much the future inputs add), ``causal = N ln(V_no_past / V_full)`` (how much the past inputs
    add). In open loop with the columns right, the future inputs add nothing: ``noncausal`` is
    chi-square with L degrees of freedom. Swapped columns make the "input" respond to the "output"
    and ``noncausal`` large, ``causal`` small.
    """

    noncausal: float
    causal: float
    n_samples: int
    verdict: str  # "ok", "suspect", "swapped"

    @property
    def ratio(self) -> float:
        return self.noncausal / max(self.causal, 1e-300)


def check_causality(rec: Recording, *, max_lag: int = CAUSALITY_LAGS) -> CausalityCheck:
    """Test whether the recorded output leads the input (module section; :class:`CausalityCheck`).

    Raises
    ------
    RecordingError
        When the evidence of swapped columns is overwhelming: the non-causal statistic above
        :data:`SWAP_OVERWHELMING` times :data:`CAUSALITY_CHI2` and above :data:`SWAP_RATIO` times
        the causal one. A weaker sign (non-causal significant and above the causal) is returned
        as ``verdict = "suspect"`` for the caller to warn (feedback also makes the output lead).
    """
    from ._blas import single_threaded

    u, y = rec.u, rec.y
    L, na = int(max_lag), CAUSALITY_AR
    if u.size > CAUSALITY_WINDOW:
        s = (u.size - CAUSALITY_WINDOW) // 2
        u, y = u[s:s + CAUSALITY_WINDOW], y[s:s + CAUSALITY_WINDOW]
    k0, k1 = max(na, L), u.size - L
    n = k1 - k0
    su, sy = float(np.std(u)), float(np.std(y))
    if n < 10 * (na + 2 * L + 2) or su == 0.0 or sy == 0.0:
        return CausalityCheck(0.0, 0.0, max(n, 0), "ok")  # too short to tell, or nothing varies
    u = (u - u.mean()) / su
    y = (y - y.mean()) / sy
    ar = [y[k0 - i:k1 - i] for i in range(1, na + 1)]
    past = [u[k0 - t:k1 - t] for t in range(L + 1)]
    fut = [u[k0 + t:k1 + t] for t in range(1, L + 1)]
    one = [np.ones(n)]
    with single_threaded():
        X1 = np.column_stack(one + ar + past + fut + [y[k0:k1]])
        R1 = np.linalg.qr(X1, mode="r")
        v_full = float(R1[-1, -1] ** 2)
        v_no_fut = float(np.sum(R1[1 + na + L + 1:, -1] ** 2))
        # X P = Q (R P): the factor of the reordered columns is that of R1 reordered (72 x 72)
        c0, cp = 1 + na, 1 + na + L + 1
        perm = list(range(c0)) + list(range(cp, cp + L)) + list(range(c0, cp)) + [X1.shape[1] - 1]
        R2 = np.linalg.qr(R1[:, perm], mode="r")
        v_no_past = float(np.sum(R2[1 + na + L:, -1] ** 2))
    tiny = np.finfo(float).tiny
    noncausal = float(n * np.log(max(v_no_fut, tiny) / max(v_full, tiny)))
    causal = float(n * np.log(max(v_no_past, tiny) / max(v_full, tiny)))
    if noncausal > SWAP_OVERWHELMING * CAUSALITY_CHI2 and noncausal > SWAP_RATIO * causal:
        verdict = "swapped"
    elif noncausal > CAUSALITY_CHI2 and noncausal > causal:
        verdict = "suspect"
    else:
        verdict = "ok"
    return CausalityCheck(noncausal, causal, n, verdict)


def _rational(ratio: float):
    """``(p, q)`` with ``p / q ≈ ratio`` within :data:`RATE_RATIO_TOL`, both at most
    :data:`MAX_RESAMPLE_FACTOR`, or None."""
    from fractions import Fraction

    f = Fraction(ratio).limit_denominator(MAX_RESAMPLE_FACTOR)
    if f.numerator > MAX_RESAMPLE_FACTOR or abs(float(f) - ratio) > RATE_RATIO_TOL * ratio:
        return None
    return f.numerator, f.denominator


def common_sample_time(recordings):
    """The recordings at one sample time: the slowest one (list of the same length; None kept).

    One design uses one ARX delay ``nk`` (samples) and one controller period for every
    recording: at different sample times the same ``nk`` would mean a different physical dead
    time on each, and the models would not share a basis. A faster recording is therefore
    resampled to the slowest rate by ``scipy.signal.resample_poly`` (polyphase, with its
    Kaiser-window anti-alias FIR; input and output through the same filter, so the input-output
    relation is kept) when the ratio of the sample times is a ratio of integers up to
    :data:`MAX_RESAMPLE_FACTOR`, with a :class:`~identification.errors.DesignerWarning` naming the
    files and rates; otherwise the recordings are refused with one line naming both files and
    their dt.

    Parameters
    ----------
    recordings : sequence of Recording or None

    Returns
    -------
    list of Recording or None
        The resampled recordings carry ``columns["resampled_from_dt"]`` (s) and
        ``columns["resample"]`` (``"up/down"``).

    Raises
    ------
    RecordingError
        Sample times without a clean common rate, or a recording to resample that carries a
        reference column (:attr:`Recording.reference`).
    """
    import warnings

    from .errors import DesignerWarning

    recs = list(recordings)
    known = [r for r in recs if r is not None]
    if not known:
        return recs
    slow = max(known, key=lambda r: r.dt)
    if all(abs(r.dt - slow.dt) <= JITTER_TOL * slow.dt for r in known):
        return recs
    from scipy.signal import resample_poly

    out, changed = [], []
    for r in recs:
        if r is None or abs(r.dt - slow.dt) <= JITTER_TOL * slow.dt:
            out.append(r)
            continue
        if r.reference is not None:  # the reference is not resampled with u and y
            raise RecordingError(
                f"{r.label}: the reference column {r.columns.get('reference', 'reference')!r} cannot be "
                f"used on a recording resampled to the common sample time (dt = {r.dt:.6g} s, common "
                f"{slow.dt:.6g} s of {slow.label}); record every payload at the same rate")
        pq = _rational(slow.dt / r.dt)
        if pq is None:
            raise RecordingError(
                f"{r.label} has dt = {r.dt:.6g} s and {slow.label} dt = {slow.dt:.6g} s: no common rate "
                f"(ratio {slow.dt / r.dt:.6g} is not a ratio of integers up to {MAX_RESAMPLE_FACTOR}); "
                "record at one sample time or resample the files")
        down, up = pq
        u = resample_poly(r.u, up, down, padtype="line")
        y = resample_poly(r.y, up, down, padtype="line")
        if u.size < MIN_SAMPLES:
            raise RecordingError(f"{r.label}: only {u.size} samples at the common dt = {slow.dt:.6g} s, "
                                 f"at least {MIN_SAMPLES} needed")
        cols = dict(r.columns, resampled_from_dt=r.dt, resample=f"{up}/{down}")
        out.append(replace(r, u=u, y=y, dt=float(r.dt * down / up), columns=cols))
        changed.append(f"{Path(r.path).name if r.path else r.name} ({r.dt:.6g} s)")
    warnings.warn(
        f"recordings at different sample times: {', '.join(changed)} resampled to the slowest, "
        f"dt = {slow.dt:.6g} s of {slow.label} (scipy.signal.resample_poly with its anti-alias "
        "filter), so that one delay nk means one physical dead time", DesignerWarning, stacklevel=2)
    return out


def check_recordings(recordings, validation=None):
    """Every check across the recordings of one design, before any fit (fast: two QR factors of
    at most :data:`CAUSALITY_WINDOW` rows per file): one sample time
    (:func:`common_sample_time`, over the estimation and validation recordings together) and the
    input/output columns the right way round (:func:`check_causality`).

    Returns
    -------
    (recordings, validation) : lists
        At the common sample time; ``validation`` as given when None.

    Raises
    ------
    RecordingError
        No common rate, or a recording whose output overwhelmingly leads its input.
    """
    import warnings

    from .errors import DesignerWarning

    recs = list(recordings)
    vals = list(validation) if validation is not None else [None] * len(recs)
    both = common_sample_time(recs + vals)
    recs, vals = both[:len(recs)], both[len(recs):]
    for r in [r for r in recs + vals if r is not None]:
        c = check_causality(r)
        u_col, y_col = r.columns.get("input", "u"), r.columns.get("output", "y")
        stats = (f"future-input statistic {c.noncausal:.0f} against past-input {c.causal:.0f}, "
                 f"noise level {CAUSALITY_CHI2:.0f}")
        if c.verdict == "swapped":
            raise RecordingError(f"{r.label}: output {y_col!r} appears to lead input {u_col!r} ({stats}): "
                                 "are the columns swapped?")
        if c.verdict == "suspect":
            warnings.warn(f"{r.label}: output {y_col!r} partly leads input {u_col!r} ({stats}): feedback "
                          "in the recording, or swapped columns?", DesignerWarning, stacklevel=2)
    return recs, (vals if validation is not None else None)
