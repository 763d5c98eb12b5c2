"""The ``designer`` command line: parse, call, write.

Exit codes: 0 success, 1 design failed (infeasible, certification failed), 2 bad input or
usage. Errors are one line on stderr naming the file / field; ``--debug`` shows tracebacks.
Artifacts are written atomically, only after every computation has succeeded.
"""

from __future__ import annotations

import argparse
import sys
import traceback
import warnings
from pathlib import Path

from identification.errors import DesignerError, DesignerWarning, DesignFailure

__all__ = ["main", "EXIT_OK", "EXIT_DESIGN_FAILED", "EXIT_BAD_INPUT"]

EXIT_OK = 0
EXIT_DESIGN_FAILED = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line (exit 2)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"designer: error: {message} (see 'designer --help')\n")


def _add_column_options(p):
    p.add_argument("--time-col", default="time", help="time column name (default: time)")
    p.add_argument("--input-col", default="u", help="input column name (default: u)")
    p.add_argument("--output-col", default="y", help="output column name (default: y)")
    p.add_argument("--dt", type=float, default=None,
                   help="sample time in seconds when the files have no time column")


def _build_parser() -> argparse.ArgumentParser:
    from designer import __version__

    parser = _Parser(prog="designer", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"designer {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("identify", help="fit ARX models to recordings and convert them to continuous time")
    p.add_argument("recordings", nargs="+", metavar="REC", help="CSV, .mat or Parquet recordings")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--na", type=int, help="number of output lags (fix all of na, nb, nk)")
    p.add_argument("--nb", type=int, help="number of input coefficients")
    p.add_argument("--nk", type=int, help="input delay in samples (0 = direct feedthrough)")
    p.add_argument("--na-max", type=int, default=10)
    p.add_argument("--nb-max", type=int, default=10)
    p.add_argument("--nk-max", type=int, default=3)
    p.add_argument("--criterion", default="bic", choices=("bic", "aic", "validation"))
    p.add_argument("--estimator", default="ls", choices=("ls", "iv"),
                   help="least squares, or instrumental variables (robust to white sensor noise)")
    p.add_argument("--operating-point", default="offset", choices=("offset", "mean", "linear", "none"),
                   help="how the operating point is handled (default: offset, estimated jointly)")
    p.add_argument("--validation", action="append", default=[], metavar="REC",
                   help="validation recording; give one per estimation recording, in order")
    p.add_argument("--prewarp", type=float, default=None, metavar="RAD_S",
                   help="Tustin prewarp frequency in rad/s")
    _add_column_options(p)
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("synthesize", help="certified LMI state-feedback synthesis on given vertices")
    p.add_argument("plant", type=Path, metavar="PLANT.json")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--solver", default="CLARABEL", help="cvxpy solver name (default: CLARABEL)")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("design", help="the whole pipeline: identify, synthesize, validate, report")
    p.add_argument("config", nargs="?", type=Path, metavar="CONFIG.toml",
                   help="design configuration (default: the bundled stabilized-platform example)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--no-report", action="store_true", help="skip the HTML report")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    p = sub.add_parser("report", help="re-render DIR/report.html from the artifacts in DIR")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return parser


def _cmd_identify(args) -> int:
    from designer.artifacts import write_artifact
    from identification.io import identify_recordings, models_document

    if args.validation and len(args.validation) != len(args.recordings):
        raise _usage(
            f"--validation given {len(args.validation)} time(s) for {len(args.recordings)} "
            "recording(s): give one validation recording per estimation recording"
        )
    models = identify_recordings(
        args.recordings,
        validation=args.validation or None,
        columns=dict(time_col=args.time_col, input_col=args.input_col,
                     output_col=args.output_col, dt=args.dt),
        orders=(args.na, args.nb, args.nk),
        options=dict(operating_point=args.operating_point, criterion=args.criterion,
                     estimator=args.estimator,
                     na_max=args.na_max, nb_max=args.nb_max, nk_max=args.nk_max,
                     prewarp=args.prewarp),
    )
    path = write_artifact(args.out / "models.json", models_document(models), "models")
    for m in models:
        a = m.arx
        print(f"{m.name}: ARX(na={a.na}, nb={a.nb}, nk={a.nk})  fit {m.estimation.simulation_percent:.1f} %"
              + (f", validation {m.validation.simulation_percent:.1f} %" if m.validation else "")
              + "  damping " + ", ".join(f"{z:.3g}" for z in sorted(set(m.analysis.damping.round(4)))))
    print(f"wrote {path}")
    return EXIT_OK


def _cmd_synthesize(args) -> int:
    from designer.artifacts import write_artifact
    from designer.lmi.synthesis import load_plant_spec, synthesize

    spec = load_plant_spec(args.plant)
    result = synthesize(spec, solver=args.solver)
    path = write_artifact(args.out / "synthesis.json", result.to_dict(), "synthesis")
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
    from designer.pipeline import progress_display, run_design, write_design

    path = args.config or example_config_path()
    cfg = load_config(path)
    prog = progress_display(enabled=not args.quiet)
    result = run_design(cfg, progress=prog)
    written = write_design(result, args.out, report=not args.no_report, progress=prog)
    _print_design_summary(result)
    for p in written:
        print(f"wrote {p}")
    for w in result.warnings:  # collected by run_design, also listed in the report
        print(f"designer: warning: {w}", file=sys.stderr)
    if not result.certified:
        syn = result.synthesis_doc
        hints = (syn.get("diagnostics") or {}).get("suggestions") or []
        print(f"designer: design failed: LMI synthesis {syn['status']}, observer "
              f"{syn['observer']['status']}" + (f"; {hints[0]}" if hints else "")
              + f" (see {args.out / 'synthesis.json'})", file=sys.stderr)
        return EXIT_DESIGN_FAILED
    return EXIT_OK


def _print_design_summary(result) -> None:
    g = result.gains_doc
    lmi, rfl = g["lmi"], g["rfl"]
    labels = (("hinf", "H-inf"), ("h2", "H2"))
    bounds = "".join(f", {label} bound {lmi['bounds'][key]:.4g}" for key, label in labels
                     if isinstance(lmi["bounds"].get(key), float))
    print(f"LMI: {'certified' if lmi['status'] == 'certified' else 'NOT certified'}{bounds}")
    print(f"RFL: r = {rfl['relative_degree']}, b0 = {rfl['b0']:.4g}, k = "
          + ", ".join(f"{k:.4g}" for k in rfl["k"]))
    head = f"{'controller':<12} {'scenario':<18} {'rejection s':>12} {'err. ampl.':>11} {'TV(u)':>10}"
    print(head + " diverged")
    for row in result.validation_doc["summary"]:
        rt = (row.get("rejection_time_s") or {}).get("median")
        ea = (row.get("error_amplitude") or {}).get("median")
        tv = (row.get("control_tv") or {}).get("median")
        print(f"{row['controller']:<12} {row['scenario']:<18} "
              f"{'-' if rt is None else f'{rt:.3g}':>12} {'-' if ea is None else f'{ea:.3g}':>11} "
              f"{'-' if tv is None else f'{tv:.4g}':>10} {row['diverged_count']}/{row['runs']}")
    print("(medians over vertices and interior points; report.html has the worst cases)")


def _cmd_report(args) -> int:
    from reports import render_report

    title = None
    if (args.dir / "gains.json").is_file():  # the design's name, as in the first rendering
        from designer.artifacts import read_json

        title = read_json(args.dir / "gains.json").get("provenance", {}).get("config", {}).get("name")
    path = render_report(args.dir, title=title)  # any subset of artifacts; none is an error
    print(f"wrote {path}")
    return EXIT_OK


class _UsageError(DesignerError, ValueError):
    pass


def _usage(msg: str) -> _UsageError:
    return _UsageError(msg)


_COMMANDS = {"identify": _cmd_identify, "synthesize": _cmd_synthesize, "design": _cmd_design,
             "report": _cmd_report}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``designer`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or usage error (2)
        return int(exc.code or 0)
    debug = bool(getattr(args, "debug", False)) or "--debug" in argv
    with warnings.catch_warnings(record=True) as caught:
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
            print("designer: interrupted; nothing was written", file=sys.stderr)
            code = 130
        except Exception as exc:  # a bug: say so, keep it to one line unless --debug
            if debug:
                traceback.print_exc()
            print(f"designer: internal error: {exc.__class__.__name__}: {exc} "
                  "(rerun with --debug for the traceback)", file=sys.stderr)
            code = EXIT_DESIGN_FAILED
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
