"""Self-contained HTML design reports rendered from the artifacts of a design run.

``render_report(run_dir)`` reads whichever of ``models.json``, ``synthesis.json``,
``gains.json`` and ``validation.json`` exist in ``run_dir`` and writes ``run_dir/report.html``
(inline CSS + SVG, no script, no external resource). Names load lazily.
"""

from identification.lazy import lazy_exports

#: public name -> module that defines it
_LAZY = {
    "render_report": "reports.html",
    "build_report": "reports.html",
    "load_artifacts": "reports.html",
    "Figure": "reports.figures",
}

__all__ = sorted(_LAZY)


__getattr__ = lazy_exports(globals(), _LAZY)
