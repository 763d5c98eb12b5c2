"""The ``designer`` command line: parse, call, write.

Exit codes (:data:`EXIT_CODES`): 0 success; 1 the design failed (infeasible, certification
failed; the artifacts are still written, honestly marked); 2 bad input or usage (a file, a key,
an option, the output folder, numeric overflow caused by the input); 3 internal error (a bug:
rerun with ``--debug`` for the traceback); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM),
in both cases with the output folder unchanged. Errors are one line on stderr naming the file /
key / option and what was expected.

Every input file is checked before it is opened (a regular file of bounded size; a FIFO or
device is refused without reading) and the output folder before the computation starts
(:class:`designer.rundir.RunFolder`); a run's files replace the previous run's as one unit.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import traceback
import warnings
from pathlib import Path

from identification.errors import ConfigError, DesignerError, DesignerWarning, DesignFailure

__all__ = ["main", "EXIT_OK", "EXIT_DESIGN_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERNAL",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "EXIT_CODES", "MAX_ORDER"]

EXIT_OK = 0
EXIT_DESIGN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

#: code -> meaning (the README's exit-code table)
EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_DESIGN_FAILED: "the design failed (infeasible, not certified); artifacts written, marked",
    EXIT_BAD_INPUT: "bad input or usage: file, key, option, output folder, numeric overflow from input",
    EXIT_INTERNAL: "internal error (a bug); rerun with --debug for the traceback",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); the output folder is unchanged",
    EXIT_TERMINATED: "terminated (SIGTERM); the output folder is unchanged",
}

#: Largest ARX order accepted on the command line (--na/--nb/--nk and the search bounds).
MAX_ORDER = 30

_MiB = 1 << 20


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line (exit 2)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"designer: error: {message} (see 'designer --help')\n")


def _positive(name: str, unit: str, lo: float, hi: float):
    """argparse type: a finite number in [lo, hi] (the message names the option)."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {name} in {unit}, got {text!r}") from None
        if not math.isfinite(x) or not lo <= x <= hi:
            raise argparse.ArgumentTypeError(
                f"expected {name} in {unit} between {lo:g} and {hi:g}, got {text!r}")
        return x

    return parse


def _order(lo: int, what: str):
    """argparse type: an integer in [lo, MAX_ORDER]."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            shown = repr(text) if len(text) <= 20 else f"'{text[:12]}...' ({len(text)} characters)"
            raise argparse.ArgumentTypeError(f"expected {what} (an integer), got {shown}") from None
        if not lo <= n <= MAX_ORDER:
            shown = text if len(text) <= 20 else f"{text[:12]}... ({len(text)} digits)"
            raise argparse.ArgumentTypeError(f"expected {what} between {lo} and {MAX_ORDER}, got {shown}")
        return n

    return parse


def _name(what: str):
    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"expected {what}, got an empty string")
        return text

    return parse


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder name, got an empty string")
    return Path(text)


def _file(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a file name, got an empty string")
    return Path(text)


def _add_column_options(p):
    p.add_argument("--time-col", default="time", type=_name("a column name"),
                   help="time column name (default: time)")
    p.add_argument("--input-col", default="u", type=_name("a column name"),
                   help="input column name (default: u)")
    p.add_argument("--output-col", default="y", type=_name("a column name"),
                   help="output column name (default: y)")
    p.add_argument("--dt", type=_positive("a sample time", "seconds", 1e-9, 1e6), default=None,
                   help="sample time in seconds when the files have no time column")
    p.add_argument("--reference-col", default=None, type=_name("a column name"), metavar="NAME",
                   help="column of the recorded reference (set point or dither) of closed-loop "
                        "recordings, for the two-stage estimator (default: none)")


def _build_parser() -> argparse.ArgumentParser:
    from designer import __version__

    parser = _Parser(prog="designer", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"designer {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("identify", help="fit ARX models to recordings and convert them to continuous time")
    p.add_argument("recordings", nargs="+", metavar="REC", type=_file, help="CSV, .mat or Parquet recordings")
    p.add_argument("--out", required=True, type=_folder, metavar="DIR", help="output folder")
    p.add_argument("--na", type=_order(0, "a number of output lags"),
                   help="number of output lags (fix all of na, nb, nk)")
    p.add_argument("--nb", type=_order(1, "a number of input coefficients"),
                   help="number of input coefficients")
    p.add_argument("--nk", type=_order(0, "an input delay in samples"),
                   help="input delay in samples (0 = direct feedthrough)")
    p.add_argument("--na-max", type=_order(1, "an order-search bound"), default=10)
    p.add_argument("--nb-max", type=_order(1, "an order-search bound"), default=10)
    p.add_argument("--nk-max", type=_order(0, "an order-search bound"), default=None,
                   help="largest delay nk searched (default: 2 beyond the delay the data show, at least 3)")
    p.add_argument("--criterion", default="bic", choices=("bic", "aic", "validation"))
    p.add_argument("--estimator", default="auto",
                   choices=("auto", "ls", "iv", "oe", "subspace", "bj", "two_stage"),
                   help="auto (candidates compared on held-out data), least squares, refined IV, "
                        "output error, Box-Jenkins, two-stage closed loop")
    p.add_argument("--operating-point", default="offset", choices=("offset", "mean", "linear", "none"),
                   help="how the operating point is handled (default: offset, estimated jointly)")
    p.add_argument("--validation", action="append", default=[], metavar="REC", type=_file,
                   help="validation recording; give one per estimation recording, in order")
    p.add_argument("--prewarp", type=_positive("a prewarp frequency", "rad/s", 1e-9, 1e9), default=None,
                   metavar="RAD_S", help="Tustin prewarp frequency in rad/s")
    _add_column_options(p)
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("synthesize", help="certified LMI state-feedback synthesis on given vertices")
    p.add_argument("plant", type=_file, metavar="PLANT.json")
    p.add_argument("--out", required=True, type=_folder, metavar="DIR")
    p.add_argument("--solver", default="CLARABEL", type=_name("a solver name"),
                   help="cvxpy SDP solver name (default: CLARABEL)")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("design", help="the whole pipeline: identify, synthesize, validate, report")
    p.add_argument("config", nargs="?", type=_file, metavar="CONFIG.toml",
                   help="design configuration (default: the bundled stabilized-platform example)")
    p.add_argument("--out", required=True, type=_folder, metavar="DIR")
    p.add_argument("--no-report", action="store_true", help="skip the HTML report")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("sweep", help="re-solve and validate the design over a grid of config values")
    p.add_argument("config", type=_file, metavar="CONFIG.toml", help="design configuration")
    p.add_argument("--param", action="append", required=True, metavar="KEY=START:STOP:COUNT",
                   help="config key and its values: START:STOP:COUNT (ends included) or v1,v2,...; "
                        "several --param make a grid")
    p.add_argument("--out", required=True, type=_folder, metavar="DIR")
    p.add_argument("--no-report", action="store_true", help="skip the HTML report")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("report", help="re-render DIR/report.html from the artifacts in DIR")
    p.add_argument("dir", type=_folder, metavar="DIR")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return parser


# ----------------------------------------------------------------------------------------
# checks shared by the commands
# ----------------------------------------------------------------------------------------
def _check_input(path, label: str, *, max_bytes: int | None = None, error=ConfigError) -> Path:
    """A user-named input file must be a regular, readable file (checked without opening)."""
    from identification.files import check_regular_file

    return check_regular_file(path, label=label, max_bytes=max_bytes, error=error)


@contextlib.contextmanager
def _reading(label: str):
    """Parsing a user's text file: whatever the parser chokes on is that file's fault."""
    try:
        yield
    except DesignerError:
        raise
    except RecursionError:
        raise ConfigError(f"{label}: nested too deeply; expected a flat document") from None
    except (ValueError, OverflowError, UnicodeError) as exc:
        msg = " ".join(str(exc).split())
        if "integer string conversion" in msg:  # Python's guard against quadratic int parsing
            msg = "an integer literal with more than 4300 digits; expected a number of usable size"
        raise ConfigError(f"{label}: cannot be read ({msg[:200]})") from None


def _names(kind: str, paths) -> str:
    paths = [Path(p).name for p in paths]
    shown = ", ".join(f"'{p}'" for p in paths[:3]) + (f" and {len(paths) - 3} more" if len(paths) > 3 else "")
    return f"{kind}{'s' if len(paths) > 1 else ''} {shown}"


#: SDP-capable cvxpy solvers (the LMIs are semidefinite programs).
_SDP_SOLVERS = ("CLARABEL", "SCS", "CVXOPT", "MOSEK", "COPT", "SDPA")


def _check_solver(name: str) -> str:
    import cvxpy as cp

    installed = set(cp.installed_solvers())
    usable = [s for s in _SDP_SOLVERS if s in installed]
    if str(name).upper() not in usable:
        raise _usage(f"argument --solver: expected one of the installed SDP solvers "
                     f"({', '.join(usable)}), got {name!r}")
    return str(name).upper()


def _begin(out: Path, command: str, required_bytes: int):
    from designer.rundir import RunFolder

    return RunFolder(out, command=command, required_bytes=required_bytes).begin()


# ----------------------------------------------------------------------------------------
# commands
# ----------------------------------------------------------------------------------------
def _cmd_identify(args) -> int:
    from designer.artifacts import write_artifact
    from designer.guards import numeric_input
    from identification.errors import RecordingError
    from identification.io import identify_recordings, models_document

    if args.validation and len(args.validation) != len(args.recordings):
        raise _usage(
            f"--validation given {len(args.validation)} time(s) for {len(args.recordings)} "
            "recording(s): give one validation recording per estimation recording"
        )
    given = [f"--{k}" for k in ("na", "nb", "nk") if getattr(args, k) is not None]
    if given and len(given) != 3:
        raise _usage(f"options --na, --nb, --nk: give all three to fix the ARX structure, or none "
                     f"for the order search; got {' '.join(given)} only")
    for p in args.recordings:
        _check_input(p, f"recording '{p.name}'", error=RecordingError)
    for p in args.validation:
        _check_input(p, f"validation recording '{p.name}'", error=RecordingError)
    run = _begin(args.out, "identify", (4 + 2 * len(args.recordings)) * _MiB)
    with run:
        with numeric_input("identification", _names("recording", args.recordings)
                           + " (or the options --dt, --prewarp, --na/--nb/--nk)"):
            models = identify_recordings(
                args.recordings,
                validation=args.validation or None,
                columns=dict(time_col=args.time_col, input_col=args.input_col,
                             output_col=args.output_col, dt=args.dt,
                             reference_col=args.reference_col),
                orders=(args.na, args.nb, args.nk),
                options=dict(operating_point=args.operating_point, criterion=args.criterion,
                             estimator=args.estimator,
                             na_max=args.na_max, nb_max=args.nb_max, nk_max=args.nk_max,
                             prewarp=args.prewarp),
            )
            doc = models_document(models)
        write_artifact(run.file("models.json"), doc, "models")
        written = run.commit()
    for m in models:
        a = m.arx
        print(f"{m.name}: ARX(na={a.na}, nb={a.nb}, nk={a.nk})  fit {m.estimation.simulation_percent:.1f} %"
              + (f", validation {m.validation.simulation_percent:.1f} %" if m.validation else "")
              + "  damping " + ", ".join(f"{z:.3g}" for z in sorted(set(m.analysis.damping.round(4)))))
    for p in written:
        print(f"wrote {p}")
    return EXIT_OK


def _cmd_synthesize(args) -> int:
    from designer.artifacts import write_artifact
    from designer.guards import numeric_input
    from designer.lmi.synthesis import load_plant_spec, synthesize
    from identification.files import MAX_TEXT_BYTES

    label = f"plant file '{args.plant}'"
    _check_input(args.plant, label, max_bytes=MAX_TEXT_BYTES)
    solver = _check_solver(args.solver)
    with numeric_input("reading", label, numpy_overflow=True):  # numbers from the file only
        spec = load_plant_spec(args.plant)
    run = _begin(args.out, "synthesize", 4 * _MiB)
    with run:
        with numeric_input("LMI synthesis", label):
            result = synthesize(spec, solver=solver)
            doc = result.to_dict()
        write_artifact(run.file("synthesis.json"), doc, "synthesis")
        written = run.commit()
    path = written[0]
    print(f"status: {result.status}")
    print(f"wrote {path}")
    if result.status != "certified":
        hints = (result.diagnostics or {}).get("suggestions") or []
        print(f"designer: design failed: synthesis status is '{result.status}'"
              + (f"; {hints[0]}" if hints else "") + f" (see {path})", file=sys.stderr)
        return EXIT_DESIGN_FAILED
    return EXIT_OK


def _cmd_design(args) -> int:
    from designer.config import example_config_path, load_config
    from designer.guards import numeric_input
    from designer.pipeline import progress_display, run_design, write_design
    from identification.files import MAX_TEXT_BYTES

    path = args.config or example_config_path()
    label = f"config '{Path(path).name}'"
    _check_input(path, label, max_bytes=MAX_TEXT_BYTES)
    with _reading(label), numeric_input("reading", label, numpy_overflow=True):
        cfg = load_config(path)
    run = _begin(args.out, "design", (16 + 2 * len(cfg.recordings)) * _MiB)
    with run:
        prog = progress_display(enabled=not args.quiet)
        with numeric_input("the design run", f"{label} (or its recordings)"):
            result = run_design(cfg, progress=prog)
        written = write_design(result, run, report=not args.no_report, progress=prog)
    from designer.summary import design_summary_lines

    for line in design_summary_lines(result.gains_doc, result.validation_doc):
        print(line)
    for p in written:
        print(f"wrote {p}")
    for w in result.warnings:  # collected by run_design, also listed in the report
        print(f"designer: warning: {w}", file=sys.stderr)
    if not result.ok:
        print(f"designer: design failed: {result.failure} (see {args.out / 'validation.json'})",
              file=sys.stderr)
        return EXIT_DESIGN_FAILED
    return EXIT_OK


def _cmd_sweep(args) -> int:
    from designer.artifacts import write_artifact, write_text_atomic
    from designer.config import load_config
    from designer.guards import numeric_input
    from designer.pipeline import parse_sweep_params, progress_display, run_sweep
    from identification.files import MAX_TEXT_BYTES

    label = f"config '{Path(args.config).name}'"
    _check_input(args.config, label, max_bytes=MAX_TEXT_BYTES)
    with _reading(label), numeric_input("reading", label, numpy_overflow=True):
        cfg = load_config(args.config)
    params = parse_sweep_params(args.param)
    run = _begin(args.out, "sweep", (16 + 2 * len(cfg.recordings)) * _MiB)
    with run:
        prog = progress_display(enabled=not args.quiet)
        with numeric_input("the sweep", f"{label} (or its recordings)"):
            doc, base = run_sweep(cfg, params, progress=prog)
        write_artifact(run.file("sweep.json"), doc, "sweep")
        write_artifact(run.file("models.json"), base.models_doc, "models")
        if not args.no_report:
            from reports.html import REPORT_NAME, build_report, load_artifacts

            shown = str(Path(run.target or run.out).resolve())
            write_text_atomic(run.file(REPORT_NAME), build_report(load_artifacts(run.path),
                                                                  title=f"{base.name}: sweep", source=shown))
        written = run.commit()
    rec = doc.get("recommended")
    for i, pt in enumerate(doc["points"]):
        tag = " (config)" if pt.get("baseline") else (" <- recommended" if i == rec else "")
        w = pt["worst"]
        dep = (pt["bounds"].get("deployed") or {})
        print(f"{i:>3} {pt['params']} {pt['status']:<11} deployed loop H-inf {_fmt(dep.get('hinf'))} "
              f"H2 {_fmt(dep.get('h2'))} worst settle {_fmt(w.get('settling_time_s'))} s "
              f"TV {_fmt(w.get('control_tv'))} {'pass' if pt['ok'] else 'FAIL'}{tag}")
    for p in written:
        print(f"wrote {p}")
    for w in doc.get("warnings", []):
        print(f"designer: warning: {w}", file=sys.stderr)
    if rec is None:
        print("designer: design failed: no point of the sweep is certified and passes its requirements "
              f"(see {args.out / 'sweep.json'})", file=sys.stderr)
        return EXIT_DESIGN_FAILED
    return EXIT_OK


def _fmt(x) -> str:
    return "-" if not isinstance(x, (int, float)) else f"{x:.4g}"


def _cmd_report(args) -> int:
    from designer.artifacts import read_json
    from designer.guards import numeric_input
    from designer.rundir import prepare_rerender
    from identification.files import MAX_TEXT_BYTES
    from reports import render_report
    from reports.html import ARTIFACT_FILES

    run_dir = prepare_rerender(args.dir, "report.html", required_bytes=8 * _MiB)
    for name in ARTIFACT_FILES.values():
        p = run_dir / name
        if os.path.lexists(p):  # a dangling link or a FIFO must not pass for "absent"
            _check_input(p, f"'{p}'", max_bytes=MAX_TEXT_BYTES)
    title = None
    gains = run_dir / "gains.json"
    if gains.is_file():  # the design's name, as in the first rendering
        doc = read_json(gains)
        prov = doc.get("provenance") if isinstance(doc, dict) else None
        cfg = prov.get("config") if isinstance(prov, dict) else None
        name = cfg.get("name") if isinstance(cfg, dict) else None
        title = name if isinstance(name, str) and name else None
    with numeric_input("report rendering", f"run folder '{run_dir}'"):
        path = render_report(run_dir, title=title)  # any subset of artifacts; none is an error
    print(f"wrote {path}")
    return EXIT_OK


class _UsageError(DesignerError, ValueError):
    pass


def _usage(msg: str) -> _UsageError:
    return _UsageError(msg)


_COMMANDS = {"identify": _cmd_identify, "synthesize": _cmd_synthesize, "design": _cmd_design,
             "sweep": _cmd_sweep,
             "report": _cmd_report}


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that the staging folder is removed."""


@contextlib.contextmanager
def _sigterm_raises():
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError, AttributeError):  # not the main thread / no SIGTERM
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_terminated(signum, frame):
    raise _Terminated


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``designer`` console script; returns the exit code (:data:`EXIT_CODES`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or usage error (2)
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None else EXIT_BAD_INPUT)
    debug = bool(getattr(args, "debug", False)) or "--debug" in argv
    with warnings.catch_warnings(record=True) as caught, _sigterm_raises():
        warnings.simplefilter("always", DesignerWarning)
        try:
            code = _COMMANDS[args.command](args)
        except DesignFailure as exc:
            _report(exc, debug)
            code = EXIT_DESIGN_FAILED
        except DesignerError as exc:
            _report(exc, debug)
            code = EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print("designer: interrupted; the output folder is unchanged", file=sys.stderr)
            code = EXIT_INTERRUPTED
        except _Terminated:
            print("designer: terminated (SIGTERM); the output folder is unchanged", file=sys.stderr)
            code = EXIT_TERMINATED
        except Exception as exc:  # a bug: say so, keep it to one line unless --debug
            if debug:
                traceback.print_exc()
            detail = " ".join(str(exc).split())[:300]
            what = "out of memory" if isinstance(exc, MemoryError) else "a bug in designer"
            print(f"designer: internal error ({what}): {exc.__class__.__name__}"
                  + (f": {detail}" if detail else "")
                  + ("" if debug else "; rerun with --debug for the traceback and report it"),
                  file=sys.stderr)
            code = EXIT_INTERNAL
    for w in caught:
        if issubclass(w.category, DesignerWarning):
            print(f"designer: warning: {w.message}", file=sys.stderr)
    return code


def _report(exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc)
    msg = " ".join(str(exc).split()) or exc.__class__.__name__
    print(f"designer: error: {msg}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
