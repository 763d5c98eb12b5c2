"""The report's headline: worst-case verdict and margins per controller, for HTML and console.

``headline_rows(validation)`` reads ``validation.verdict`` and ``validation.robustness`` and
returns one :class:`HeadlineRow` per controller (worst values over every plant: each vertex
and each interior point the pipeline analysed); ``format_headline(validation)`` is the same
table as plain text for a console summary. Standard library + numpy only (no matplotlib).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from . import data as D

__all__ = ["HeadlineRow", "headline_rows", "format_headline", "MARGIN_FIELDS"]

#: robustness key -> (column, "min" or "max" is the worst, unit)
MARGIN_FIELDS = {
    "gain_margin_db": ("GM [dB] (nearest 0 dB)", "min", "dB"),
    "phase_margin_deg": ("PM [deg]", "min", "deg"),
    "disk_margin": ("disk α", "min", ""),
    "delay_margin_s": ("delay margin [s]", "min", "s"),
    "peak_S": ("max |S|", "max", ""),
    "peak_T": ("max |T|", "max", ""),
    "peak_KS": ("max |KS|", "max", ""),
}


@dataclass(frozen=True)
class HeadlineRow:
    """Worst case of one controller.

    Attributes
    ----------
    controller : str
    passed : bool or None
        ``validation.verdict.<controller>.pass`` (``None``: not reported).
    n_failed : int
        Number of failed (requirement, scenario, plant) entries.
    failed_requirements : tuple of str
        Distinct names of the failed requirements.
    worst : str
        ``verdict.<controller>.worst`` as text (plant, or plant and requirement).
    margins : dict
        Robustness key -> (worst value or None, plant label of the worst value).
    """

    controller: str
    passed: bool | None
    n_failed: int
    failed_requirements: tuple[str, ...]
    worst: str
    margins: dict[str, tuple[float | None, str]]
    legacy: bool = False

    @property
    def label(self) -> str:
        """``pass`` / ``FAIL``; ``bounded`` / ``diverged`` for a legacy verdict (only the
        divergence of runs was checked); ``n/a``."""
        if self.passed is None:
            return "n/a"
        if self.legacy:
            return "bounded" if self.passed else "diverged"
        return "pass" if self.passed else "FAIL"


def worst_text(worst: Any) -> str:
    """``verdict.worst`` as one line: a plant label, or ``plant: requirement value (limit)``."""
    if worst is None:
        return ""
    if not isinstance(worst, Mapping):
        return D.text(worst, 80)
    w = D.d(worst)
    parts = []
    if w.get("plant") is not None:
        parts.append(D.text(w.get("plant"), 40))
    what = [D.text(w.get(k), 30) for k in ("requirement", "scenario") if w.get(k) is not None]
    if what:
        parts.append(" / ".join(what))
    v = D.num(w.get("value"), allow_inf=True)
    if v is not None:
        s = _fmt(v)
        lim = D.num(w.get("limit"), allow_inf=True)
        if lim is not None:
            s += f" (limit {_fmt(lim)})"
        parts.append(s)
    if not parts:
        parts = [f"{D.text(k, 20)} {_fmt(D.num(x, allow_inf=True)) if D.num(x, allow_inf=True) is not None else D.text(x, 20)}"  # noqa: E501
                 for k, x in list(w.items())[:4]]
    return ": ".join(parts[:2]) + (", " + ", ".join(parts[2:]) if len(parts) > 2 else "")


def _fmt(v: float | None) -> str:
    if v is None:
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.3g}"


def headline_rows(validation: Mapping | None, gains: Mapping | None = None) -> list[HeadlineRow]:
    """One row per controller named in the verdict or the robustness figures."""
    val = D.d(validation)
    verdicts = D.verdicts(val, gains)
    robust = D.per_plant(val, "robustness")
    names = [n for n in D.controller_names(val) if n in verdicts or n in robust]
    rows = []
    for name in names:
        v = verdicts.get(name)
        margins: dict[str, tuple[float | None, str]] = {}
        for key, (_, sense, _) in MARGIN_FIELDS.items():
            vals = [(D.num(e.get(key), allow_inf=True), D.text(e.get("plant"), 40))
                    for e in robust.get(name, [])]
            vals = [x for x in vals if x[0] is not None]
            if vals:
                # a gain margin counts by its distance from 0 dB (a reduction margin of
                # -80 dB is safe, not the worst case)
                f = (lambda x: abs(x[0])) if key == "gain_margin_db" else (lambda x: x[0])
                margins[key] = (min if sense == "min" else max)(vals, key=f)
            else:
                margins[key] = (None, "")
        failed = v.failed if v else ()
        reqs = tuple(dict.fromkeys(D.text(f.get("requirement")) for f in failed
                                   if f.get("requirement") is not None))
        rows.append(HeadlineRow(name, v.passed if v else None, len(failed), reqs,
                                worst_text(v.worst) if v else "", margins,
                                v.legacy if v else False))
    return rows


def format_headline(validation: Mapping | None, gains: Mapping | None = None) -> str:
    """The headline table as fixed-width text (one line per controller), or ``""``."""
    rows = headline_rows(validation, gains)
    if not rows:
        return ""
    head = ["controller", "verdict", "GM dB", "PM deg", "disk α", "delay s", "|S|max",
            "|KS|max", "worst plant"]
    lines = []
    for r in rows:
        verdict = r.label + (f"({r.n_failed})" if r.passed is False and not r.legacy
                             else "") if r.passed is not None else "-"
        m = r.margins
        lines.append([r.controller, verdict] + [_fmt(m[k][0]) for k in (
            "gain_margin_db", "phase_margin_deg", "disk_margin", "delay_margin_s", "peak_S",
            "peak_KS")] + [r.worst or "-"])
    widths = [max(len(str(x[i])) for x in [head, *lines]) for i in range(len(head))]
    fmt = "  ".join(f"{{:<{w}}}" if i in (0, 1, len(head) - 1) else f"{{:>{w}}}"
                    for i, w in enumerate(widths))
    out = [fmt.format(*head)] + [fmt.format(*x) for x in lines]
    return "\n".join(s.rstrip() for s in out)
