"""Self-contained HTML design reports rendered from the artifacts of a design run.

``render_report(run_dir)`` reads whichever of ``models.json``, ``synthesis.json``,
``gains.json`` and ``validation.json`` exist in ``run_dir`` and writes ``run_dir/report.html``
(inline CSS + SVG, no script, no external resource). Names load lazily.
"""

from importlib import import_module

#: public name -> module that defines it
_LAZY = {
    "render_report": "reports.html",
    "build_report": "reports.html",
    "load_artifacts": "reports.html",
    "Figure": "reports.figures",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'reports' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value
