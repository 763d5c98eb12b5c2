"""Single-threaded BLAS for the narrow, memory-bound kernels of the identification stage.

The tall-skinny QR (a few columns, millions of rows, in blocks), the lagged dot products of the
Gram matrix and the residual correlations are memory-bound: a second BLAS thread does not make
them faster, and on a loaded machine OpenBLAS's threads on such small operations can make them
10–100× slower (measured: a 10⁷ × 10 blocked QR took 0.6 s single-threaded and 4–55 s with two
threads on a machine running other jobs). :func:`single_threaded` sets every loaded OpenBLAS
(numpy's and scipy's ship their own) to one thread for the duration of a block and restores
the previous counts; where no OpenBLAS is found it does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading

__all__ = ["single_threaded", "blas_thread_counts"]

_LOCK = threading.RLock()
_LIBS: list | None = None
_DEPTH = 0
_SAVED: list[int] = []


def _find() -> list:
    """(get, set) function pairs of every OpenBLAS mapped into this process."""
    import numpy  # noqa: F401  (load the libraries before looking for them)
    import scipy.linalg.lapack  # noqa: F401

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower()
                            and ln.split()[-1].startswith("/")})
    except OSError:
        return []
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in ("scipy_openblas_", "openblas_"):
            pair = None
            for suffix in ("64_", ""):
                get = getattr(lib, f"{prefix}get_num_threads{suffix}", None)
                put = getattr(lib, f"{prefix}set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype = ctypes.c_int
                    put.argtypes = [ctypes.c_int]
                    pair = (get, put)
                    break
            if pair is not None:
                found.append(pair)
                break
    return found


def _libs() -> list:
    global _LIBS
    if _LIBS is None:
        _LIBS = _find()
    return _LIBS


def blas_thread_counts() -> list[int]:
    """Current thread count of every OpenBLAS found (empty when none)."""
    return [int(get()) for get, _ in _libs()]


@contextlib.contextmanager
def single_threaded():
    """Run the enclosed block with one BLAS thread (re-entrant; restores the counts)."""
    global _DEPTH, _SAVED
    with _LOCK:
        libs = _libs()
        if _DEPTH == 0:
            _SAVED = [int(get()) for get, _ in libs]
            for _, put in libs:
                put(1)
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0:
                for (_, put), n in zip(libs, _SAVED, strict=True):
                    put(n)
