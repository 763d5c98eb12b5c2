"""Matplotlib, used the way a report needs it: deterministic, offline SVG, no global state.

Every figure of the report is drawn with :class:`matplotlib.figure.Figure` and
:class:`~matplotlib.backends.backend_svg.FigureCanvasSVG` directly, inside
``matplotlib.rc_context(STYLE)``: nothing here calls ``matplotlib.use`` or touches pyplot, so a
user's interactive session keeps its backend and its rcParams. The output is made
deterministic and inline-safe by :func:`figure_to_svg`:

* ``svg.hashsalt`` is fixed (clip-path and marker ids depend on the content only), no date,
  no creator, no ``<metadata>``; text is emitted as ``<text>`` (``svg.fonttype = "none"``)
  with one fixed font (DejaVu Sans, which ships with matplotlib, so the layout does not depend
  on the fonts installed);
* the XML prolog, DOCTYPE, namespace declarations and the global ``<style>`` are removed,
  ``xlink:href`` becomes ``href`` (SVG 2), every ``id`` is prefixed with the figure key (ids
  stay unique in one HTML document), coordinates are rounded to 0.01 pt;
* the result is checked: no ``<script>``, no ``<image>``/``<foreignObject>``, no event
  handler attribute, no reference that leaves the document (:func:`check_inline_svg`).

:func:`render_all` renders many figures, from an in-process cache keyed by the figure's
drawing function and input (a SHA-256 digest), and in a process pool when there is enough work
and more than one core.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import struct
import sys
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "STYLE",
    "STYLE_VERSION",
    "COLORS",
    "new_figure",
    "figure_to_svg",
    "check_inline_svg",
    "digest",
    "render_svg",
    "render_all",
    "clear_cache",
    "default_workers",
    "FigurePool",
]

#: colour cycle (colour-blind-safe, Okabe–Ito order)
COLORS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000",
          "#7f7f7f")

#: bump when the look changes: part of every cache key
STYLE_VERSION = "1"

#: rcParams applied (as a context) to every figure of the report
STYLE: dict[str, Any] = {
    "svg.hashsalt": "robust-designer-report",
    "svg.fonttype": "none",
    "svg.image_inline": True,
    "font.family": "sans-serif",
    "font.sans-serif": ["DejaVu Sans"],
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.titleweight": "bold",
    "axes.titlelocation": "left",
    "axes.labelsize": 9.0,
    "axes.linewidth": 0.7,
    "axes.edgecolor": "#555555",
    "axes.grid": True,
    "axes.grid.which": "major",
    "axes.axisbelow": True,
    "axes.prop_cycle": __import__("cycler").cycler(color=list(COLORS)),
    "axes.formatter.limits": (-4, 5),
    "axes.formatter.use_mathtext": False,
    "grid.color": "#e3e3e8",
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.3,
    "lines.markersize": 5.0,
    "legend.fontsize": 8.5,
    "legend.frameon": False,
    "legend.handlelength": 1.8,
    "legend.columnspacing": 1.2,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "xtick.color": "#444444",
    "ytick.color": "#444444",
    "xtick.direction": "out",
    "ytick.direction": "out",
    "xtick.major.size": 3.0,
    "ytick.major.size": 3.0,
    "xtick.minor.size": 1.8,
    "ytick.minor.size": 1.8,
    "text.parse_math": False,  # artifact strings are text, never TeX ("$" is a dollar)
    "text.usetex": False,
    "path.simplify": True,
    "path.simplify_threshold": 0.25,
    "figure.dpi": 72.0,
    "savefig.dpi": 72.0,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "figure.constrained_layout.h_pad": 0.03,
    "figure.constrained_layout.w_pad": 0.03,
    "figure.constrained_layout.hspace": 0.04,
    "figure.constrained_layout.wspace": 0.04,
}

#: width of a full-width figure (inches at 72 dpi; 1 in = 96 CSS px)
FULL_WIDTH = 9.6


def new_figure(width: float = FULL_WIDTH, height: float = 3.2, *, layout: str | None =
               "constrained"):
    """A fresh :class:`matplotlib.figure.Figure` with an SVG canvas (no pyplot, no backend).

    Call inside ``matplotlib.rc_context(STYLE)`` (as :func:`render_svg` does) so the report's
    style applies.
    """
    from matplotlib.backends.backend_svg import FigureCanvasSVG
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=(float(width), float(height)), layout=layout)
    FigureCanvasSVG(fig)
    return fig


# ----------------------------------------------------------------------------------------
# SVG post-processing
# ----------------------------------------------------------------------------------------
_PROLOG = re.compile(r"^.*?(?=<svg\b)", re.S)
_METADATA = re.compile(r"\s*<metadata>.*?</metadata>", re.S)
_GLOBAL_STYLE = re.compile(r"\s*<style type=\"text/css\">[^<]*</style>")
_EMPTY_DEFS = re.compile(r"\s*<defs>\s*</defs>")
_XMLNS = re.compile(r'\s+xmlns(?::\w+)?="[^"]*"')
_VERSION = re.compile(r'(<svg\b[^>]*?)\s+version="1\.1"')
_FONT_FAMILY = re.compile(r"font-family: [^;\"]*;?\s*")
_ROTATE0 = re.compile(r'\s+transform="rotate\(-?0 [-0-9.e]+ [-0-9.e]+\)"')
_NUM_ATTR = re.compile(r'\b(d|x|y|x1|y1|x2|y2|cx|cy|r|rx|ry|width|height|transform|points)'
                       r'="([^"]*)"')
_DECIMALS = re.compile(r"(\d\.\d\d)\d+")
_KEEP = r"\1"
_ID = re.compile(r'\bid="([^"]+)"')
_REF = re.compile(r'(url\(#|href="#)([^")]+)')


def _compact_attr(m: re.Match) -> str:
    """Geometry attribute with every number cut to two decimals (0.01 pt, far below a
    pixel; truncation, done by the regex engine, is what keeps this fast)."""
    name, value = m.group(1), m.group(2)
    if name == "d":
        value = " ".join(value.split())
    value = _DECIMALS.sub(_KEEP, value)
    return f'{name}="{value}"'


def figure_to_svg(fig, key: str | None = None) -> str:
    """Save ``fig`` as SVG and turn it into an inline-safe, deterministic ``<svg>`` element.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Drawn inside ``rc_context(STYLE)``.
    key : str, optional
        Prefix of every ``id`` (the figure's HTML id): ids stay unique in one document.
        ``None`` leaves ids as matplotlib wrote them (the cache stores that form).
    """
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None,
                                             "Type": None})
    return finish_svg(buf.getvalue(), key)


def finish_svg(raw: str, key: str | None) -> str:
    """The post-processing of :func:`figure_to_svg` on a saved SVG string."""
    s = _PROLOG.sub("", raw, count=1)
    s = _METADATA.sub("", s)
    s = _GLOBAL_STYLE.sub("", s)
    s = _EMPTY_DEFS.sub("", s)
    s = _XMLNS.sub("", s)
    s = _VERSION.sub(r"\1", s)
    s = s.replace("xlink:href=", "href=")
    s = _FONT_FAMILY.sub("", s)
    s = _ROTATE0.sub("", s)
    s = s.replace(' style=""', "")
    s = _NUM_ATTR.sub(_compact_attr, s)
    s = s.replace('<svg ', '<svg class="mpl" ', 1)
    if key is not None:
        s = prefix_ids(s, key)
    return s.strip() + "\n"


def prefix_ids(svg: str, key: str) -> str:
    """Prefix every ``id`` and every internal reference (``url(#…)``, ``href="#…"``)."""
    safe = re.sub(r"[^A-Za-z0-9_-]", "-", key)
    s = _ID.sub(lambda m: f'id="{safe}--{m.group(1)}"', svg)
    return _REF.sub(lambda m: f"{m.group(1)}{safe}--{m.group(2)}", s)


_FORBIDDEN_TAGS = re.compile(r"<\s*(script|image|foreignObject|iframe|object|embed|a|link|"
                             r"style|animate\w*|set)\b", re.I)
_EVENT_ATTR = re.compile(r"\son[a-z]+\s*=", re.I)
_EXTERNAL = re.compile(r"(?:href|src)\s*=\s*\"(?!#)|url\((?!#)|@import|https?:|data:", re.I)


def check_inline_svg(svg: str) -> None:
    """Raise ``ValueError`` when ``svg`` holds a script, an event handler, an embedded image
    or document, or a reference that leaves the document."""
    for pat, what in ((_FORBIDDEN_TAGS, "forbidden element"), (_EVENT_ATTR, "event handler"),
                      (_EXTERNAL, "external reference")):
        m = pat.search(svg)
        if m:
            raise ValueError(f"figure SVG holds a {what}: {svg[max(0, m.start() - 40):m.end() + 40]!r}")


# ----------------------------------------------------------------------------------------
# cache key
# ----------------------------------------------------------------------------------------
def _feed(h, obj: Any) -> None:
    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"T" if obj else b"F")
    elif isinstance(obj, int):
        h.update(b"i" + str(obj).encode() + b";")
    elif isinstance(obj, float):
        h.update(b"f" + struct.pack("<d", obj))
    elif isinstance(obj, str):
        b = obj.encode("utf-8", "surrogatepass")
        h.update(b"s" + str(len(b)).encode() + b":" + b)
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(b"a" + a.dtype.str.encode() + str(a.shape).encode() + b":")
        h.update(a.tobytes() if a.dtype != object else repr(a.tolist()).encode())
    elif isinstance(obj, Mapping):
        h.update(b"{" + str(len(obj)).encode())
        for k in sorted(obj, key=str):
            _feed(h, str(k))
            _feed(h, obj[k])
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(b"[" + str(len(obj)).encode())
        for v in obj:
            _feed(h, v)
        h.update(b"]")
    elif isinstance(obj, (np.floating, np.integer, np.bool_)):
        _feed(h, obj.item())
    elif isinstance(obj, complex):
        h.update(b"c" + struct.pack("<dd", obj.real, obj.imag))
    else:
        h.update(b"r" + repr(obj).encode())


def digest(draw: str, data: Any) -> str:
    """SHA-256 of the drawing function's name, the style version and the figure's input."""
    h = hashlib.sha256()
    h.update(f"{draw}|{STYLE_VERSION}|".encode())
    _feed(h, data)
    return h.hexdigest()


# ----------------------------------------------------------------------------------------
# rendering (cache, process pool)
# ----------------------------------------------------------------------------------------
_CACHE: OrderedDict[str, tuple[str, tuple[str, ...]]] = OrderedDict()
CACHE_SIZE = 512


def clear_cache() -> None:
    """Forget every cached SVG (tests; after a style change)."""
    _CACHE.clear()


def _resolve(draw: str) -> Callable:
    from . import draw as drawing

    fn = getattr(drawing, draw, None) if draw in getattr(drawing, "__all__", ()) else None
    if fn is None or not callable(fn):
        raise ValueError(f"unknown drawing function {draw!r}")
    return fn


def _render_raw(draw: str, data: Any) -> tuple[str, tuple[str, ...]]:
    """Draw one figure: its SVG without id prefix (the cached form) and the messages of the
    warnings matplotlib / numpy emitted while drawing (re-emitted by the caller)."""
    import warnings

    import matplotlib

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with matplotlib.rc_context(STYLE):
            fig = _resolve(draw)(data)
            svg = figure_to_svg(fig, None)
    check_inline_svg(svg)
    msgs = tuple(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
    return svg, msgs


def _pool_job(args: tuple[str, Any]) -> tuple[bool, Any, int, float]:
    """Draw one figure: (ok, (svg, warnings) or error message, pid, CPU seconds)."""
    import time

    c0 = time.process_time()
    try:
        ok, value = True, _render_raw(*args)
    except Exception as exc:  # reported in the figure's place by the caller
        ok, value = False, f"{type(exc).__name__}: {exc}"
    return ok, value, os.getpid(), time.process_time() - c0


#: what the last :func:`render_all` did: figures asked for, drawn, and the CPU seconds each
#: drawing process spent (for benchmarks/bench_report.py)
LAST_RENDER: dict[str, Any] = {}


def _store(d: str, result: tuple[bool, Any, int, float], errors: dict[str, str]) -> None:
    ok, value, pid, cpu = result
    if ok:
        _remember(d, value)
    else:
        errors[d] = value
    per = LAST_RENDER.setdefault("cpu_s", {})
    per[pid] = per.get(pid, 0.0) + cpu


def _remember(key: str, value: tuple[str, tuple[str, ...]]) -> None:
    _CACHE[key] = value
    _CACHE.move_to_end(key)
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)


def _warn(msgs: Iterable[str], key: str) -> None:
    import warnings

    from identification.errors import DesignerWarning

    for m in msgs:
        warnings.warn(f"report figure '{key}': {m}", DesignerWarning, stacklevel=3)


def render_svg(draw: str, data: Any, key: str) -> str:
    """The inline SVG of one figure (from the cache when its input was drawn before).

    Warnings raised while drawing are re-emitted as
    :class:`~identification.errors.DesignerWarning` naming the figure.
    """
    d = digest(draw, data)
    hit = _CACHE.get(d)
    if hit is None:
        hit = _render_raw(draw, data)
        _remember(d, hit)
    svg, msgs = hit
    _warn(msgs, key)
    return prefix_ids(svg, key)


def default_workers() -> int:
    """Worker processes for :func:`render_all`: ``REPORT_WORKERS`` if set, else up to 2."""
    env = os.environ.get("REPORT_WORKERS")
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, min(2, n))


#: fewer uncached figures than this are drawn in-process (a pool costs more than it saves)
POOL_MIN_FIGURES = 8


def _os_thread_count() -> int:
    """Threads of this process as the OS sees them (BLAS pools included); 0 if unknown."""
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            # field 20 (num_threads), counted after the parenthesized command name
            return int(f.read().rsplit(")", 1)[1].split()[17])
    except (OSError, ValueError, IndexError):
        return 0


def _pool_context():
    """The multiprocessing context for the figure pool, or ``None`` (render serially).

    ``fork`` when this process runs a single thread (the workers inherit the imported
    matplotlib and start in ~10 ms); otherwise ``forkserver`` (forking a multi-threaded
    process may deadlock the child; the server is a fresh single-threaded interpreter that
    imports the drawing code once). Elsewhere than Linux: ``None``.
    """
    import multiprocessing as mp

    if not sys.platform.startswith("linux"):
        return None
    methods = mp.get_all_start_methods()
    if "fork" in methods and _os_thread_count() == 1:
        return mp.get_context("fork")
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["matplotlib.figure", "matplotlib.backends.backend_svg",
                                    "reports.draw"])
        return ctx
    return None


def _warm() -> int:
    """First job of every worker: import the drawing stack (overlaps the caller's work)."""
    import matplotlib.backends.backend_svg  # noqa: F401
    import matplotlib.figure  # noqa: F401

    from . import draw  # noqa: F401

    return os.getpid()


@contextlib.contextmanager
def _main_not_reimported():
    """Start worker processes without them re-running the caller's ``__main__``.

    A forkserver (or spawn) child imports the parent's main module again unless the module
    has neither a ``__spec__`` nor a ``__file__``; for a user's script without a
    ``if __name__ == "__main__"`` guard that would run the script again in every worker.
    The workers only draw (they unpickle reports.plotting._pool_job and plain data), so
    main is hidden while they start (multiprocessing.spawn.get_preparation_data reads it
    at that moment) and restored at once.
    """
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    missing = object()
    saved = {k: main.__dict__.get(k, missing) for k in ("__spec__", "__file__")}
    try:
        main.__dict__["__spec__"] = None
        main.__dict__.pop("__file__", None)
        yield
    finally:
        for k, v in saved.items():
            if v is missing:
                main.__dict__.pop(k, None)
            else:
                main.__dict__[k] = v


class FigurePool:
    """Worker processes that draw figures, started before the figures are known.

    ``FigurePool(workers)`` starts the pool at once (when :func:`_pool_context` allows one
    and ``workers > 1``) and has every worker import matplotlib, so that the start overlaps
    the caller's own work (reading the artifacts, building the figure specs). Use as a
    context manager; :attr:`executor` is ``None`` when figures are drawn in-process.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else max(1, int(workers))
        self.executor = None
        ctx = _pool_context() if self.workers > 1 else None
        if ctx is None:
            return
        from concurrent.futures import ProcessPoolExecutor

        try:
            with _main_not_reimported():
                self.executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
                # one warm-up job per worker: each submit starts a worker while none is idle
                self._warm = [self.executor.submit(_warm) for _ in range(self.workers)]
        except OSError:
            self.executor = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None


def render_all(jobs: Iterable[tuple[str, Any]], *, workers: int | None = None,
               pool: FigurePool | None = None) -> dict[str, str]:
    """Render ``(draw, data)`` jobs into the cache, in parallel when it pays.

    Parameters
    ----------
    jobs : iterable of (str, object)
        Drawing function name (in :mod:`reports.draw`) and its input.
    workers : int, optional
        Worker processes when no ``pool`` is given; default :func:`default_workers`; ``1``
        renders in this process. A temporary pool is started only for at least
        :data:`POOL_MIN_FIGURES` figures.
    pool : FigurePool, optional
        An already started pool (see :class:`FigurePool`).

    Returns
    -------
    dict
        Digest -> error message of every job that could not be drawn (the others are in
        the cache; :func:`render_svg` then returns them without drawing).
    """
    todo: dict[str, tuple[str, Any]] = {}
    n = 0
    for draw, data in jobs:
        n += 1
        d = digest(draw, data)
        if d not in _CACHE and d not in todo:
            todo[d] = (draw, data)
    errors: dict[str, str] = {}
    LAST_RENDER.clear()
    LAST_RENDER.update(figures=n, drawn=len(todo), cpu_s={}, parallel=False)
    if not todo:
        return errors
    own = None
    if pool is None or pool.executor is None:
        n = default_workers() if workers is None else max(1, int(workers))
        if pool is None and n > 1 and len(todo) >= POOL_MIN_FIGURES:
            own = pool = FigurePool(n)
    try:
        if pool is None or pool.executor is None:
            for d, job in todo.items():
                _store(d, _pool_job(job), errors)
            return errors
        LAST_RENDER["parallel"] = True
        _run_in_pool(pool, todo, errors)
        return errors
    finally:
        if own is not None:
            own.close()


def _run_in_pool(pool: FigurePool, todo: dict[str, tuple[str, Any]],
                 errors: dict[str, str]) -> None:
    from concurrent.futures.process import BrokenProcessPool

    # biggest first: the pool stays busy until the end
    order = sorted(todo, key=lambda d: -_weight(todo[d][1]))
    try:
        for d, result in zip(order, pool.executor.map(_pool_job, [todo[d] for d in order],
                                                      chunksize=1), strict=True):
            _store(d, result, errors)
    except (BrokenProcessPool, OSError) as exc:
        # the pool could not start or lost a worker: draw what is left here, and say so
        import warnings

        from identification.errors import DesignerWarning

        left = [d for d in order if d not in _CACHE and d not in errors]
        warnings.warn(f"report: parallel figure rendering failed ({type(exc).__name__}: "
                      f"{exc}); drawing the {len(left)} remaining figure(s) in this process",
                      DesignerWarning, stacklevel=3)
        for d in left:
            _store(d, _pool_job(todo[d]), errors)


def _weight(data: Any) -> int:
    """Rough drawing cost of a figure input (number of panels, for the pool's ordering)."""
    if isinstance(data, Mapping):
        panels = data.get("panels")
        if isinstance(panels, Sequence):
            return len(panels)
    return 1
