"""Self-contained HTML design reports rendered from the artifacts of a design run.

``render_report(run_dir)`` reads whichever of ``models.json``, ``synthesis.json``,
``gains.json``, ``validation.json`` and ``sweep.json`` exist in ``run_dir`` and writes
``run_dir/report.html`` (inline CSS + SVG drawn by matplotlib, no script, no external
resource). ``format_headline(validation)`` is the report's headline table (worst-case
verdicts and margins) as text for a console. Names load lazily: importing the package
imports neither matplotlib nor numpy.
"""

from identification.lazy import lazy_exports

#: public name -> module that defines it
_LAZY = {
    "render_report": "reports.html",
    "build_report": "reports.html",
    "load_artifacts": "reports.html",
    "Figure": "reports.figures",
    "headline_rows": "reports.headline",
    "format_headline": "reports.headline",
}

__all__ = sorted(_LAZY)


__getattr__ = lazy_exports(globals(), _LAZY)
