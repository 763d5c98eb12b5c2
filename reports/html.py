"""Figures + tables -> one self-contained HTML design report.

The report is a single file with inline CSS and inline SVG (drawn by matplotlib, see
:mod:`reports.plotting`): no script, no font, no image, no link to anything outside the file
(a Content-Security-Policy forbids outside loads), so it opens offline and can be mailed as
is. It renders whatever subset of the artifacts exists in a run folder (``models.json`` alone
after ``designer identify``; ``models.json``, ``synthesis.json``, ``gains.json`` and
``validation.json`` after ``designer design``; ``sweep.json`` after ``designer sweep``) and
says, per section, which file or field it would need for the parts it cannot show. Every
string that comes from an artifact (file names, model and vertex labels, warnings, config
values) is escaped with :func:`html.escape`.

Order: the results first (summary with the headline table, requirements and verdicts,
robustness of the deployed loops, time responses, trade-off), then how they were obtained
(recordings, identification, models against data, polytope and LMI, RFL, derived defaults),
then warnings and provenance.
"""

from __future__ import annotations

import html
import json
import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.errors import ConfigError, DesignerWarning

from . import data as D
from . import figures as F
from .data import as_complex_array, as_float_array, d, l, num, text
from .headline import MARGIN_FIELDS, headline_rows, worst_text

__all__ = [
    "ARTIFACT_FILES",
    "SECTIONS",
    "load_artifacts",
    "build_report",
    "render_report",
]

#: artifact kind -> file name inside a run folder
ARTIFACT_FILES = {
    "models": "models.json",
    "synthesis": "synthesis.json",
    "gains": "gains.json",
    "validation": "validation.json",
    "sweep": "sweep.json",
}

#: (anchor, heading) of every section, in report order
SECTIONS = (
    ("summary", "Summary"),
    ("verdict", "Requirements and verdicts"),
    ("comparison", "Controller comparison and recommendation"),
    ("robustness", "Robustness of the deployed loops"),
    ("validation", "Validation responses"),
    ("tradeoff", "Design trade-off"),
    ("recordings", "Recordings"),
    ("identification", "Identification"),
    ("models", "Models and data"),
    ("lmi", "Polytope and LMI"),
    ("rfl", "Robust feedback linearization"),
    ("derived", "Derived defaults"),
    ("warnings", "Warnings"),
    ("provenance", "Provenance"),
)

REPORT_NAME = "report.html"


# ----------------------------------------------------------------------------------------
# escaping and formatting
# ----------------------------------------------------------------------------------------
class Html(str):
    """A string that is already HTML (not escaped again by :func:`_e`)."""


def _e(x: Any) -> Html:
    if isinstance(x, Html):
        return x
    return Html(html.escape(str(x), quote=True))


def _fnum(x: Any, sig: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, str):
        return {"inf": "∞", "-inf": "−∞", "nan": "NaN", "Infinity": "∞"}.get(x, x)
    if isinstance(x, int):
        return str(x) if abs(x) < 10**15 else f"{float(x):.{sig}g}"
    if isinstance(x, float):
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        if x == 0:
            return "0"
        return f"{x:.{sig}g}"
    if isinstance(x, (list, tuple)):
        if len(x) > 40:
            return "[" + ", ".join(_fnum(v, sig) for v in x[:40]) + f", … ({len(x)} values)]"
        return "[" + ", ".join(_fnum(v, sig) for v in x) + "]"
    if isinstance(x, Mapping):
        return ", ".join(f"{k}: {_fnum(v, sig)}" for k, v in list(x.items())[:20])
    return str(x)


def _fcomplex(z: complex, sig: int = 4) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return _fnum(float(z.real), sig)
    sign = "+" if z.imag >= 0 else "−"
    return f"{_fnum(float(z.real), sig)} {sign} {_fnum(abs(float(z.imag)), sig)}j"


def _fcomplex_list(v: Any, sig: int = 4) -> str:
    zs = as_complex_array(v)
    return ", ".join(_fcomplex(complex(z), sig) for z in zs[:60]) if zs.size else "—"


def _fmatrix(m: Any, sig: int = 4) -> Html:
    rows = l(m)
    if not rows:
        return Html("—")
    if not isinstance(rows[0], (list, tuple)):
        rows = [rows]
    body = "".join("<tr>" + "".join(f"<td>{_e(_fnum(v, sig))}</td>" for v in l(r)[:60])
                   + "</tr>" for r in rows[:60])
    return Html(f'<table class="matrix">{body}</table>')


def _badge(txt: str, kind: str) -> Html:
    return Html(f'<span class="badge {kind}">{_e(txt)}</span>')


def _ok(v: Any) -> Html:
    if v is True:
        return _badge("pass", "ok")
    if v is False:
        return _badge("FAIL", "bad")
    return _badge("n/a", "na")


def _verdict_badge(v: Any) -> Html:
    """A controller verdict; a legacy one (divergence only) is neutral when bounded."""
    if v is None or getattr(v, "passed", None) is None:
        return _badge("n/a", "na")
    if v.legacy:
        return _badge(v.label, "na" if v.passed else "bad")
    return _ok(v.passed)


def _table(headers: Sequence[str], rows: Iterable[Sequence[Any]], *, cls: str = "",
           caption: str | None = None) -> Html:
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = []
    for r in rows:
        cells = "".join(f"<td>{c if isinstance(c, Html) else _e(_fnum(c))}</td>" for c in r)
        body.append(f"<tr>{cells}</tr>")
    c = f' class="{cls}"' if cls else ""
    table = (f"<table{c}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}"
             f"</tbody></table>")
    if caption:
        # a paragraph rather than <caption>: captions would wrap to the table's width
        return Html(f'<div class="tbl"><p class="tcap">{_e(caption)}</p>{table}</div>')
    return Html(f'<div class="tbl">{table}</div>')


def _missing(txt: str) -> Html:
    return Html(f'<p class="missing">{_e(txt)}</p>')


def _code(txt: str) -> Html:
    return Html(f"<code>{_e(txt)}</code>")


def _path(p: Any) -> Html:
    """A file path that may wrap anywhere (paths have no spaces to break at)."""
    t = text(p)
    return Html(f'<span class="path">{_e(t)}</span>') if t else Html("—")


def _small(txt: str) -> Html:
    return Html(f'<span class="pl">{_e(txt)}</span>') if txt else Html("")


def _model_name(m: Mapping, i: int) -> str:
    n = m.get("name")
    return text(n) if n not in (None, "") else f"model {i + 1}"


# ----------------------------------------------------------------------------------------
# figures: placeholders now, SVG (in parallel) at the end
# ----------------------------------------------------------------------------------------
class _Figures:
    """Collects the figures of a report; the SVGs are drawn once every section is built."""

    def __init__(self) -> None:
        self.items: list[F.Figure] = []

    def add(self, fig: F.Figure | None, missing: str | None = None) -> Html:
        if fig is None:
            return _missing(missing) if missing else Html("")
        self.items.append(fig)
        return Html(f"\x00FIG{len(self.items) - 1}\x00")

    def fill(self, doc: str, *, workers: int | None, pool=None) -> str:
        from .plotting import digest, render_all

        errors = render_all(((f.draw, f.spec) for f in self.items), workers=workers,
                            pool=pool)
        parts = doc.split("\x00")
        for k in range(1, len(parts), 2):
            fig = self.items[int(parts[k][3:])]
            err = errors.get(digest(fig.draw, fig.spec))
            if err is not None:
                warnings.warn(f"report figure '{fig.key}' could not be drawn: {err}",
                              DesignerWarning, stacklevel=3)
                parts[k] = _missing(f"Figure “{fig.title}” could not be drawn ({err}).")
                continue
            parts[k] = (f'<figure id="{_e(fig.key)}">{fig.svg}<figcaption><b>{_e(fig.title)}.'
                        f"</b> {_e(fig.caption)}</figcaption></figure>")
        return "".join(parts)


# ----------------------------------------------------------------------------------------
# loading
# ----------------------------------------------------------------------------------------
def load_artifacts(run_dir: str | os.PathLike) -> dict[str, dict | None]:
    """Read the artifacts present in ``run_dir`` (absent files map to ``None``).

    Raises
    ------
    ConfigError
        ``run_dir`` is not a folder, holds none of :data:`ARTIFACT_FILES`, or one of them is
        not a JSON object (the message names the file).
    """
    from designer.artifacts import read_json

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"'{run_dir}': expected a run folder with artifacts, got "
                          f"{'a file' if run_dir.exists() else 'no such folder'}")
    out: dict[str, dict | None] = {}
    for kind, fname in ARTIFACT_FILES.items():
        path = run_dir / fname
        if not path.exists():
            out[kind] = None
            continue
        doc = read_json(path)
        if not isinstance(doc, dict):
            raise ConfigError(f"'{path}': expected a JSON object at the top level, got "
                              f"{type(doc).__name__}")
        out[kind] = doc
    if all(v is None for v in out.values()):
        raise ConfigError(f"'{run_dir}': no artifacts to report (expected at least one of "
                          f"{', '.join(ARTIFACT_FILES.values())})")
    return out


# ----------------------------------------------------------------------------------------
# shared pieces
# ----------------------------------------------------------------------------------------
def _models(art: Mapping) -> list[Mapping]:
    return [m for m in l(d(art.get("models")).get("models"))[:200] if isinstance(m, Mapping)]


def _controller_dt(art: Mapping) -> float | None:
    for v in (d(art.get("gains")).get("dt"), d(art.get("validation")).get("dt")):
        x = num(v)
        if x is not None and x > 0:
            return x
    return None


def _lmi_status(art: Mapping) -> tuple[str, str]:
    syn = art.get("synthesis")
    lmi = d(d(art.get("gains")).get("lmi"))
    st = None
    if isinstance(lmi.get("status"), str):
        st = lmi.get("status")
    elif isinstance(syn, Mapping) and isinstance(syn.get("status"), str):
        st = syn.get("status")
    if st is not None:
        return (f"LMI synthesis {text(st, 30)}", "ok" if st == "certified" else "bad")
    if "certified" in lmi:
        return ("LMI synthesis certified", "ok") if lmi.get("certified") is True else \
            ("LMI synthesis not certified", "bad")
    return ("LMI not run", "na")


def _legacy_validation_verdict(val: Mapping | None) -> tuple[str, str, str]:
    if not isinstance(val, Mapping):
        return ("validation not run", "na", "")
    metrics = [m for m in l(val.get("metrics"))[:100000] if isinstance(m, Mapping)]
    diverged = sum(1 for m in metrics if m.get("diverged") is True)
    runs = len(metrics)
    verdict = D.verdicts(val)
    if not metrics and verdict:
        diverged = sum(int(v.diverged or 0) for v in verdict.values())
        runs = sum(int(v.runs or 0) for v in verdict.values())
    elif not metrics:
        diverged = sum(int(num(d(s).get("diverged_count")) or 0)
                       for s in l(val.get("summary")))
    failed = [a for a in l(val.get("assumptions")) if d(a).get("ok") is False]
    detail = f"{runs} simulated runs" if runs else ""
    if diverged:
        return (f"validation: {diverged} run(s) diverged", "bad", detail)
    if failed:
        return (f"validation: {len(failed)} assumption check(s) failed", "warn", detail)
    return ("validation: all runs bounded", "ok", detail)


def _collect_warnings(art: Mapping) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for i, m in enumerate(_models(art)):
        for w in l(m.get("warnings"))[:200]:
            out.append((f"models.json: {_model_name(m, i)}", text(w)))
        for w in l(d(m.get("validation")).get("warnings"))[:200]:
            out.append((f"models.json: {_model_name(m, i)} (validation)", text(w)))
    for w in l(d(art.get("models")).get("warnings"))[:200]:
        out.append(("models.json", text(w)))
    for kind in ("synthesis", "gains", "validation", "sweep"):
        doc = d(art.get(kind))
        for w in l(doc.get("warnings"))[:500]:
            out.append((ARTIFACT_FILES[kind], text(w)))
    for w in l(d(d(art.get("synthesis")).get("observer")).get("warnings"))[:200]:
        out.append(("synthesis.json: observer", text(w)))
    return out


def _cell_value(v: float | None, plant: str = "", sig: int = 3) -> Html:
    if v is None:
        return Html("—")
    return Html(_e(_fnum(v, sig)) + (" " + _small(plant) if plant else ""))


def _headline_table(art: Mapping) -> Html:
    rows = headline_rows(art.get("validation"), art.get("gains"))
    if not rows:
        return Html("")
    keys = [k for k in MARGIN_FIELDS if any(r.margins[k][0] is not None for r in rows)]
    with_worst = any(r.worst for r in rows)
    out = []
    for r in rows:
        verdict = _verdict_badge(r)
        if r.passed is False and r.n_failed:
            verdict = Html(verdict + " " + _small(f"{r.n_failed} failed: "
                                                  + ", ".join(r.failed_requirements[:4])))
        out.append([r.controller, verdict] + ([r.worst or "—"] if with_worst else [])
                   + [_cell_value(*r.margins[k]) for k in keys])
    heads = ["controller", "verdict"] + (["worst plant"] if with_worst else []) + \
        [MARGIN_FIELDS[k][0] for k in keys]
    cap = ("Headline: worst case over every plant (each vertex and the interior points "
           "analysed)" + ("; smallest margins and largest peaks, with the plant where they "
                          "occur" if keys else "; no robustness margins in validation.json"))
    return _table(heads, out, cls="headline compact", caption=cap)


# ----------------------------------------------------------------------------------------
# sections
# ----------------------------------------------------------------------------------------
def _section_summary(art: Mapping, figs: _Figures) -> Html:
    lmi_txt, lmi_kind = _lmi_status(art)
    nwarn = len(_collect_warnings(art))
    badges = [_badge(lmi_txt, lmi_kind)]
    verdicts = D.verdicts(art.get("validation"), art.get("gains"))
    new_style = any(v.passed is not None and (v.failed or v.worst is not None or
                                              "pass" in d(d(d(art.get("validation")).get(
                                                  "verdict")).get(v.controller)))
                    for v in verdicts.values())
    val_detail = ""
    if new_style:
        for v in verdicts.values():
            kind = "ok" if v.passed else ("bad" if v.passed is False else "na")
            badges.append(_badge(f"verdict {text(v.controller, 30)}: "
                                 f"{'pass' if v.passed else 'FAIL' if v.passed is False else '?'}",
                                 kind))
    else:
        val_txt, val_kind, val_detail = _legacy_validation_verdict(art.get("validation"))
        badges.append(_badge(val_txt, val_kind))
    badges.append(_badge(f"{nwarn} warning(s)" if nwarn else "no warnings",
                         "warn" if nwarn else "ok"))
    parts = [Html('<p class="badges">' + " ".join(badges) + "</p>")]
    if val_detail:
        parts.append(Html(f"<p>{_e(val_detail)}.</p>"))
    parts.append(_headline_table(art))
    gains = d(art.get("gains"))
    if gains:
        act = d(gains.get("actuator"))
        sensor = d(gains.get("sensor"))
        op = d(gains.get("operating_point"))
        un = D.units(art)
        line = (f"Controller sample time {_fnum(gains.get('dt'))} s; actuator limits "
                f"[{_fnum(act.get('u_min'))}, {_fnum(act.get('u_max'))}]"
                f"{(' ' + un.input) if un.input else ''}")
        if sensor:
            line += (f"; sensor range [{_fnum(sensor.get('y_min'))}, "
                     f"{_fnum(sensor.get('y_max'))}]{(' ' + un.output) if un.output else ''}")
        if op:
            line += (f"; operating point u0 = {_fnum(op.get('u0'))}, y0 = {_fnum(op.get('y0'))}"
                     + (f" ({text(op.get('rule'), 120)})" if op.get("rule") else ""))
        parts.append(Html(f"<p>{_e(line)}.</p>"))
    rows = []
    for kind, fname in ARTIFACT_FILES.items():
        doc = art.get(kind)
        rows.append([_code(fname), _badge("present", "ok") if doc is not None
                     else _badge("missing", "na"),
                     "—" if doc is None else _fnum(d(doc).get("schema_version"))])
    parts.append(_table(["artifact", "status", "schema_version"], rows, cls="compact"))
    models = _models(art)
    if models:
        mrows = []
        for i, m in enumerate(models):
            arx = d(m.get("arx"))
            cont = d(m.get("continuous"))
            mrows.append([_model_name(m, i),
                          f"{_fnum(arx.get('na'))}/{_fnum(arx.get('nb'))}/{_fnum(arx.get('nk'))}",
                          d(m.get("fit")).get("simulation_percent"),
                          d(d(m.get("validation")).get("fit")).get("simulation_percent"),
                          _ok(cont.get("stable")), _ok(cont.get("minimum_phase"))])
        parts.append(_table(["model", "na/nb/nk", "sim. fit [%]", "validation fit [%]",
                             "stable", "minimum phase"], mrows))
    return Html("".join(parts))


def _section_verdict(art: Mapping, figs: _Figures) -> Html:
    val = art.get("validation")
    if not isinstance(val, Mapping):
        return _missing("No validation.json in this run: no requirements were checked "
                        "(run `designer design`).")
    parts: list[str] = []
    reqs = D.requirements(val)
    un = D.units(art)
    if reqs:
        parts.append(_table(["scenario", "requirement", "limit", "unit", "rule"],
                            [[r.scenario or "every scenario", r.label if r.label ==
                              r.requirement else f"{r.label} ({r.requirement})",
                              Html(_e(("≤ " if r.sense == "max" else "≥ ")
                                      + _fnum(r.limit, 4))), r.unit or _unit_of(r, un),
                              r.rule or "—"] for r in reqs],
                            caption="Requirements (a controller passes only when every "
                                    "requirement holds on every plant)", cls="compact"))
    else:
        parts.append(_missing("validation.json holds no requirements: the verdict below "
                              "counts only diverged runs."))
    verdicts = D.verdicts(val, art.get("gains"))
    controllers = D.controller_names(val)
    kinds = D.plant_kinds(val)
    metrics = [d(m) for m in l(val.get("metrics"))[:100000]]
    scenarios = [d(s) for s in l(val.get("scenarios"))[:50]]
    for c in controllers:
        v = verdicts.get(c)
        parts.append(f"<h3>{_e(c)} {_verdict_badge(v)}</h3>")
        if v is None:
            parts.append(_missing(f"No verdict for {c} in validation.json."))
        else:
            if v.worst is not None:
                parts.append(f"<p><b>Worst plant:</b> {_e(worst_text(v.worst))}</p>")
            if v.failed:
                worst_plant = text(d(v.worst).get("plant")) if isinstance(v.worst, Mapping) \
                    else text(v.worst)

                def order(f, wp=worst_plant):
                    p = text(f.get("plant"))
                    return (p != wp, D.kind_of(p, kinds) == "interior", p)

                rows = [[_req_name(f.get("requirement")), text(f.get("scenario")),
                         text(f.get("plant")), f.get("value"), f.get("limit")]
                        for f in sorted(v.failed, key=order)[:200]]
                parts.append(_table(["requirement", "scenario", "plant", "value", "limit"],
                                    rows, cls="compact failed",
                                    caption=f"{len(v.failed)} failed check(s), worst plant "
                                            "first"))
                if len(v.failed) > 200:
                    parts.append(_missing(f"… and {len(v.failed) - 200} more."))
            elif v.passed is not None and reqs and not v.legacy:
                parts.append("<p>Every requirement holds on every plant.</p>" if v.passed else
                             "<p>Failed (no failed check listed).</p>")
            elif v.passed is not None:
                parts.append("<p>" + ("No run diverged" if v.passed else "Failed")
                             + " (no performance requirement was checked).</p>")
            if v.runs is not None:
                parts.append(f"<p class=note>{_e(_fnum(v.runs))} runs, "
                             f"{_e(_fnum(v.diverged))} diverged.</p>")
        vt = _vertex_table(c, metrics, scenarios, kinds, reqs, v)
        if vt:
            parts.append(vt)
    if not controllers:
        parts.append(_missing("validation.json names no controllers."))
    # medians second: the thesis-style tables
    ctrl_meta = [d(c) for c in l(val.get("controllers"))]
    if scenarios and controllers:
        parts.append("<h3>Medians over all plants (worst in parentheses)</h3>")
        tables = [_comparison_table(val, s, controllers, n, un)
                  for n, s in enumerate(scenarios, start=1)]
        parts.extend(tables)
        if any("∞" in t for t in tables):
            parts.append(Html('<p class="note">∞: the error did not settle inside the band '
                              "before the end of the run (no rejection time).</p>"))
    if ctrl_meta:
        crow = []
        for cm in ctrl_meta:
            name = text(cm.get("name"))
            v = verdicts.get(name)
            crow.append([name, text(cm.get("description")), v.runs if v else None,
                         v.diverged if v else None, _verdict_badge(v)])
        parts.append(_table(["controller", "description", "runs", "diverged", "verdict"],
                            crow, cls="compact"))
    return Html("".join(parts))


def _req_name(name: Any) -> str:
    n = text(name)
    label = D.REQUIREMENT_LABELS.get(n, (n,))[0]
    return n if label == n else f"{label} ({n})"


def _unit_of(r: D.Requirement, un: D.Units) -> str:
    kind = D.REQUIREMENT_LABELS.get(r.requirement, ("", "", ""))[1]
    return {"y": un.output, "u": un.input, "s": "s", "%": "%", "dB": "dB", "deg": "deg",
            "u/y": f"{un.input}/{un.output}" if un.gain() else ""}.get(kind, "")


#: metric columns shown per scenario kind in the per-vertex table (validation.json v2 names;
#: the earlier names are read through :data:`_LEGACY`)
_VERTEX_COLUMNS = {
    "step": ("settling_time_s", "overshoot_percent", "peak_error", "final_error",
             "control_tv", "saturated_fraction", "noise_to_control_gain"),
    "sine": ("peak_error", "rms_error", "control_tv", "saturated_fraction",
             "noise_to_control_gain"),
}
#: v2 metric / requirement name -> the names earlier artifacts used for it, per scenario kind
_LEGACY = {"step": {"settling_time_s": ("rejection_time_s",), "peak_error": ("max_error",)},
           "sine": {"settling_time_s": ("rejection_time_s",), "peak_error": ("error_amplitude",)}}


def _metric(m: Mapping, name: str, kind: str) -> Any:
    """``m[name]``, else the first earlier name of it that ``m`` holds."""
    for k in (name, *_LEGACY[kind].get(name, ())):
        if m.get(k) is not None:
            return m.get(k)
    return None


def _current_name(name: str, kind: str) -> str:
    """The v2 name of a metric or requirement given under an earlier name."""
    return next((new for new, old in _LEGACY[kind].items() if name in old), name)


def _vertex_table(ctrl: str, metrics: list[Mapping], scenarios: list[Mapping],
                  kinds: Mapping[str, str], reqs: list[D.Requirement],
                  v: D.Verdict | None) -> Html:
    """Every vertex (and the worst plant when it is an interior point), every scenario: the
    metrics against their limits."""
    rows_m = [m for m in metrics if text(m.get("controller")) == ctrl]
    if not rows_m:
        return Html("")
    worst = v.worst if v else None
    worst_plant = text(d(worst).get("plant")) if isinstance(worst, Mapping) else text(worst)
    failed_keys = {(text(f.get("requirement")), text(f.get("scenario")), text(f.get("plant")))
                   for f in (v.failed if v else ())}
    out = []
    for s in scenarios:
        sname = text(s.get("name"))
        kind = "sine" if s.get("kind") == "sine" else "step"
        cols = [c for c in _VERTEX_COLUMNS[kind]
                if any(_metric(m, c, kind) is not None for m in rows_m
                       if text(m.get("scenario")) == sname)]
        if not cols:
            continue
        limits = {_current_name(r.requirement, kind): r for r in reqs if r.scenario in ("", sname)}
        failed_plants = {p for _, _, p in failed_keys}
        plants = []
        for m in rows_m:
            if text(m.get("scenario")) != sname:
                continue
            p = text(m.get("plant"))
            if D.kind_of(p, kinds) != "interior" or p == worst_plant or p in failed_plants:
                plants.append(m)
        plants.sort(key=lambda m: (text(m.get("plant")) != worst_plant,
                                   D.kind_of(text(m.get("plant")), kinds) == "interior"))
        rows = []
        for m in plants[:60]:
            p = text(m.get("plant"))
            cells: list[Any] = [Html(_e(p) + (" " + _small("worst") if p == worst_plant else "")
                                     + (" " + _small("interior") if D.kind_of(p, kinds) ==
                                        "interior" else ""))]
            for c in cols:
                val = num(_metric(m, c, kind), allow_inf=True)
                r = limits.get(c)
                bad = any((req, sname, p) in failed_keys for req in (c, *_LEGACY[kind].get(c, ())))
                if r is not None and r.limit is not None and val is not None:
                    bad = bad or (val > r.limit if r.sense == "max" else val < r.limit)
                txt = "—" if val is None else _fnum(val, 3)
                cells.append(Html(f'<span class="{"vbad" if bad else "vok" if r else ""}">'
                                  f"{_e(txt)}</span>"))
            rows.append(cells)
        heads = ["plant"] + [D.REQUIREMENT_LABELS.get(c, (c,))[0] +
                             (f" (≤ {_fnum(limits[c].limit, 3)})" if c in limits and
                              limits[c].limit is not None else "") for c in cols]
        out.append(_table(heads, rows, cls="compact vertex",
                          caption=f"{ctrl}, scenario {sname}: every vertex"
                                  + (", the worst plant" if worst_plant else "")
                                  + (" and every plant that failed" if failed_plants else "")))
    return Html("".join(out))


_STEP_ROWS = (("settling_time_s", "Disturbance rejection time [s]"),
              ("overshoot_percent", "Percentage overshoot [%]"),
              ("control_tv", "Control total variation"))
_SINE_ROWS = (("peak_error", "Error amplitude"),
              ("rms_error", "RMS error"),
              ("control_tv", "Control total variation"))


def _stat(val: Mapping, ctrl: str, scen: str, field: str
          ) -> tuple[float | None, float | None] | None:
    """(median, worst) of ``field``: from ``summary`` when given, else from ``metrics``."""
    for s in l(val.get("summary"))[:1000]:
        s = d(s)
        if text(s.get("controller")) == ctrl and text(s.get("scenario")) == scen:
            st = d(s.get(field))
            if st:
                med = num(st.get("median"), allow_inf=True)
                worst = num(st.get("worst"), allow_inf=True)
                return med, worst
    vals = []
    for m in l(val.get("metrics"))[:100000]:
        m = d(m)
        if text(m.get("controller")) == ctrl and text(m.get("scenario")) == scen:
            x = num(m.get(field), allow_inf=True)
            if x is not None:
                vals.append(x)
    if not vals:
        return None
    a = np.array(vals)
    return float(np.median(a)), float(np.max(a))


def _diverged(val: Mapping, ctrl: str, scen: str) -> int | None:
    for s in l(val.get("summary"))[:1000]:
        s = d(s)
        if text(s.get("controller")) == ctrl and text(s.get("scenario")) == scen:
            n = num(s.get("diverged_count"))
            if n is not None:
                return int(n)
    ms = [m for m in l(val.get("metrics"))[:100000] if text(d(m).get("controller")) == ctrl
          and text(d(m).get("scenario")) == scen]
    return sum(1 for m in ms if d(m).get("diverged") is True) if ms else None


def _comparison_table(val: Mapping, scen: Mapping, controllers: list[str], n: int,
                      un: D.Units) -> Html:
    name = text(scen.get("name"))
    kind = "sine" if scen.get("kind") == "sine" else "step"
    rows_def = _SINE_ROWS if kind == "sine" else _STEP_ROWS
    rows = []
    for field, label in rows_def:
        unit = {"peak_error": un.output, "rms_error": un.output,
                "control_tv": un.input}.get(field, "")
        cells: list[Any] = [label + (f" [{unit}]" if unit else "")]
        for c in controllers:
            st = next((x for x in (_stat(val, c, name, f) for f in (field, *_LEGACY[kind].get(field, ())))
                       if x is not None), None)
            cells.append("—" if st is None else f"{_fnum(st[0], 3)} ({_fnum(st[1], 3)})")
        rows.append(cells)
    rows.append(["Diverged runs"] + [_fnum(_diverged(val, c, name)) for c in controllers])
    kind = "sine" if scen.get("kind") == "sine" else "step"
    form = "Table 5.5" if kind == "sine" else "Table 5.4"
    cap = (f"Table {n}: scenario {name} ({kind}), in the form of thesis {form}: median over "
           f"the plants (worst in parentheses)")
    return _table(["Parameter"] + controllers, rows, caption=cap, cls="compare")


def _disk_implied(alpha: float | None) -> str:
    """Gain and phase variations a symmetric disk margin α tolerates (Seiler et al. 2020)."""
    if alpha is None or not math.isfinite(alpha) or alpha <= 0:
        return "—"
    if alpha >= 2:
        return "any gain increase, phase ±90°+"
    lo = (1 - alpha / 2) / (1 + alpha / 2)
    hi = 1 / lo
    ph = math.degrees(2 * math.atan(alpha / 2))
    return f"gain ×[{lo:.3g}, {hi:.3g}] ({20 * math.log10(lo):.1f}/+{20 * math.log10(hi):.1f} " \
           f"dB), phase ±{ph:.3g}°"


def _regions_for_z(art: Mapping) -> list[tuple[Mapping | None, str, str]]:
    syn = d(art.get("synthesis"))
    design = d(d(d(art.get("gains")).get("lmi")).get("design"))
    reg = syn.get("region") if syn.get("region") is not None else design.get("region")
    obs = d(syn.get("observer")).get("region")
    if obs is None:
        obs = d(design.get("observer")).get("region") or design.get("observer_region")
    out: list[tuple[Mapping | None, str, str]] = []
    if isinstance(reg, Mapping):
        out.append((reg, F.REGION, "requested region"))
    if isinstance(obs, Mapping):
        out.append((obs, F.OBS_REGION, "observer region"))
    return out


def _section_comparison(art: Mapping, figs: _Figures) -> Html:
    """validation.json ``comparison``: one row per controller (worst over every plant and
    scenario) and the recommended controller with its reason; the PID's gains when designed."""
    comp = d(d(art.get("validation")).get("comparison"))
    if not comp.get("rows"):
        return _missing("validation.json holds no controller comparison (key comparison: runs "
                        "before the PID baseline and the recommendation were added).")
    un = D.units(art)
    uy = f" [{un.output}]" if un.output else ""
    uu = f" [{un.input}]" if un.input else ""

    def at(r, key):
        w = r.get(f"{key}_at")
        if isinstance(w, Mapping):
            return f"{text(w.get('plant'), 40)}, {text(w.get('scenario'), 40)}"
        return text(w, 40) if w else "—"

    rows = []
    for r in comp["rows"]:
        rows.append([text(r.get("controller"), 30), _verdict_badge(r.get("pass")),
                     _ok(r.get("deployable")),
                     num(r.get("worst_settling_s")), _small(at(r, "worst_settling_s")),
                     num(r.get("peak_error")), _small(at(r, "peak_error")),
                     num(r.get("disk_margin"), allow_inf=True), num(r.get("noise_to_control")),
                     num(r.get("activity")), _small(at(r, "activity"))])
    parts = [_table(["controller", "verdict", "deployable", "worst settling [s]", "where",
                     f"peak error{uy}", "where", "worst disk α", "noise-to-control",
                     f"activity TV(u){uu}", "where"], rows, cls="compact",
                    caption="worst value over every plant (vertices and interior) and scenario; disk margin "
                            "and noise-to-control gain (std(u)/std(noise)) from the loop analysis of each "
                            "vertex (— for the RFL: no linear loop)")]
    rec = comp.get("recommended")
    parts.append(Html("<p>" + _badge(f"recommended: {rec}" if rec else "no controller can be recommended",
                                     "ok" if rec else "bad")
                      + f" {_e(text(comp.get('reason'), 600))}. Order of simplicity: "
                      + _e(", ".join(text(x, 20) for x in comp.get("order") or [])) + ".</p>"))
    pid = d(d(art.get("gains")).get("pid"))
    if pid:
        tun = d(pid.get("tuning"))
        if "kp" in pid:
            prow = [[k, num(pid.get(k))] for k in ("kp", "ki", "kd", "tf", "b", "c")]
            prow += [["anti_windup", text(pid.get("anti_windup"), 40)],
                     ["status", text(pid.get("status"), 40)]]
        else:
            prow = [["status", text(pid.get("status"), 40)]]
        prow += [["tuning", text(f"{tun.get('status')}: {tun.get('reason')}", 300)],
                 ["targets", text(", ".join(f"{k} {_fnum(v)}"
                                            for k, v in d(tun.get("targets")).items()), 200)],
                 ["achieved (every plant)", text(", ".join(f"{k} {_fnum(v)}"
                                                           for k, v in d(tun.get("achieved")).items()), 200)],
                 ["constrained plants", text(", ".join(map(str, tun.get("constrained_plants") or [])), 300)]]
        parts.append(_table(["PID(F) baseline", "value"], prow, cls="compact",
                            caption="gains.json pid: u = u0 + kp (b r − y) + ki ∫(r − y) "
                                    "+ kd d/dt (c r − y)/(tf s + 1)"))
        cert = d(d(d(art.get("gains")).get("certificate")).get("pid"))
        if cert.get("statement"):
            parts.append(Html(f"<p>{_small(text(cert['statement'], 3000))}</p>"))
    return Html("".join(parts))


def _section_robustness(art: Mapping, figs: _Figures) -> Html:
    val = art.get("validation")
    if not isinstance(val, Mapping):
        return _missing("No validation.json in this run: the margins of the deployed loops are "
                        "computed by the validation stage (run `designer design`).")
    robust = D.per_plant(val, "robustness")
    freq = D.per_plant(val, "frequency")
    zp = D.per_plant(val, "z_poles")
    if not (robust or freq or zp):
        return _missing("validation.json holds no robustness analysis (keys robustness, "
                        "frequency, z_poles): the margins, sensitivities and closed-loop "
                        "poles of the deployed loops are not available.")
    parts: list[str] = [_headline_table(art)]
    kinds = D.plant_kinds(val)
    vertex_labels = [lab for lab, k in kinds.items() if k == "vertex"]
    for entries in list(robust.values()) + list(freq.values()) + list(zp.values()):
        for e in entries:
            lab = text(e.get("plant"))
            if D.kind_of(lab, kinds, e) != "interior" and lab not in vertex_labels:
                vertex_labels.append(lab)
    vcol = F.vertex_colors(vertex_labels)
    dt = _controller_dt(art)
    regions = _regions_for_z(art)
    un = D.units(art)
    names = [n for n in D.controller_names(val) if n in robust or n in freq or n in zp]
    for j, c in enumerate(names):
        parts.append(f'<h3 id="robust-{j}">{_e(c)}</h3>')
        rows = []
        for e in robust.get(c, []):
            lab = text(e.get("plant"))
            rows.append([lab, D.kind_of(lab, kinds, e) or "—"]
                        + [num(e.get(k), allow_inf=True) for k in ("gain_margin_db",
                                                                  "phase_margin_deg",
                                                                  "disk_margin")]
                        + [_disk_implied(num(e.get("disk_margin"), allow_inf=True)),
                           num(e.get("delay_margin_s"), allow_inf=True)]
                        + [_peak(e.get(k)) for k in ("peak_S", "peak_T", "peak_KS")])
        if rows:
            parts.append(_table(["plant", "kind", "GM [dB]", "PM [deg]", "disk α",
                                 "disk margin tolerates", "delay margin [s]", "peak |S|",
                                 "peak |T|", "peak |KS|"], rows, cls="compact",
                                caption=f"{c}: classical margins of the loop broken at the "
                                        "plant input, per plant (∞: the margin does not "
                                        "exist); delay margin: the sampled loop's, the largest "
                                        "extra input delay (fractions of a sample included) that "
                                        "keeps it stable; peaks absolute (dB)"))
        else:
            parts.append(_missing(f"No robustness entries for {c} (validation.json "
                                  f"robustness.{c})."))
        fr, rb, zz = freq.get(c, []), robust.get(c, []), zp.get(c, [])
        if fr:
            parts.append(figs.add(F.loop_figure(c, j, fr, rb, kinds=kinds, vcol=vcol)))
            parts.append(figs.add(F.sensitivity_figure(c, j, fr, rb, kinds=kinds, vcol=vcol,
                                                       units=un)))
        else:
            parts.append(_missing(f"No frequency responses for {c} (validation.json "
                                  f"frequency.{c}): no Bode, sensitivity or Nyquist plots."))
        if fr or zz:
            parts.append(figs.add(F.nyquist_figure(c, j, fr, rb, zz, kinds=kinds, vcol=vcol,
                                                   regions=regions, dt=dt)))
        if not zz:
            parts.append(_missing(f"No closed-loop poles for {c} (validation.json "
                                  f"z_poles.{c})."))
    return Html("".join(parts))


def _peak(x: Any) -> str:
    v = num(x, allow_inf=True)
    if v is None:
        return "—"
    if math.isinf(v):
        return "∞"
    if v <= 0:
        return _fnum(v, 3)
    db = 20 * math.log10(v)
    return f"{_fnum(v, 3)} ({0.0 if abs(db) < 0.05 else db:.1f} dB)"


def _section_validation(art: Mapping, figs: _Figures) -> Html:
    val = art.get("validation")
    if not isinstance(val, Mapping):
        return _missing("No validation.json in this run: the closed-loop validation suite "
                        "has not been run (run `designer design`).")
    parts: list[str] = []
    un = D.units(art)
    parts.append(f"<p>Simulated at dt = {_e(_fnum(val.get('dt')))} s for up to "
                 f"{_e(_fnum(val.get('duration_s')))} s per run.</p>")
    plants = [d(p) for p in l(val.get("plants"))[:100000]]
    if plants:
        nv = sum(1 for p in plants if p.get("kind") == "vertex")
        ni = sum(1 for p in plants if p.get("kind") == "interior")
        parts.append(f"<p>Plants: {nv} vertex model(s), {ni} random interior point(s) of the "
                     f"polytope.</p>")
    scenarios = [d(s) for s in l(val.get("scenarios"))[:50]]
    if scenarios:
        amp_unit = f" [{un.output}]" if un.output else ""
        parts.append(_table(["scenario", "kind", f"amplitude{amp_unit}", "frequency [Hz]",
                             f"noise std{amp_unit}", "onset [s]", "duration [s]"],
                            [[text(s.get("name")), text(s.get("kind")),
                              F._scenario_amplitude(s), s.get("frequency_hz"),
                              s.get("noise_std"), s.get("onset_s"),
                              s.get("duration_s", val.get("duration_s"))]
                             for s in scenarios], cls="compact"))
    else:
        parts.append(_missing("validation.json lists no scenarios."))
    act = d(d(art.get("gains")).get("actuator"))
    verdicts = D.verdicts(val, art.get("gains"))
    rfigs = F.response_figures(val, actuator=act, units=un, verdicts=verdicts)
    parts.extend(figs.add(f) for f in rfigs)
    if not rfigs:
        parts.append(_missing("validation.json holds no traces to plot."))
    elif not any(D.kind_of(text(d(t).get("plant")), D.plant_kinds(val)) == "interior"
                 for t in l(val.get("traces"))) and not l(val.get("envelopes")):
        parts.append(_missing("validation.json stores traces of the vertices only: the "
                              "interior plants appear in the tables, not as an envelope "
                              "(the pipeline may store validation.envelopes)."))
    metrics = [d(m) for m in l(val.get("metrics"))[:100000]]
    if metrics:
        cols = ("controller", "scenario", "plant", "rejection_time_s", "overshoot_percent",
                "error_amplitude", "rms_error", "max_error", "iae", "control_tv",
                "control_energy", "saturated_fraction", "diverged")
        parts.append(f"<details><summary>All {len(metrics)} runs</summary>"
                     + _table(cols, [[m.get(c) for c in cols] for m in metrics], cls="compact")
                     + "</details>")
    return Html("".join(parts))


def _section_tradeoff(art: Mapping, figs: _Figures) -> Html:
    sweep = art.get("sweep")
    if not isinstance(sweep, Mapping):
        return _missing("No sweep.json in this run: no trade-off was explored (run `designer "
                        "sweep CONFIG --param KEY=START:STOP:COUNT --out DIR`).")
    tb = F.sweep_table(sweep)
    if not tb["points"]:
        return _missing("sweep.json holds no points.")
    parts: list[str] = []
    params = d(sweep.get("params")) or d(sweep.get("grid"))
    if params:
        parts.append(_table(["swept key", "values"], [[text(k), v] for k, v in params.items()],
                            cls="compact"))
    parts.append(figs.add(F.pareto_figure(sweep, gains=art.get("gains")),
                          "The sweep's points have no bound and control effort to plot."))
    chosen = D.chosen_index(sweep, art.get("gains"))
    what = {k: ("deployed loop" if w == "deployed" else "synthesis bound" if w == "synthesis"
                else "deployed loop / synthesis bound") for k, w in tb["which"].items()}
    heads = ["#"] + tb["keys"] + ["status", f"H∞, {what['hinf']}", f"H2, {what['h2']}", "verdict",
                                  "worst TV(u)", "worst noise→u", "worst rejection [s]"]
    rows = []
    for i, p in enumerate(tb["points"]):
        params = d(p.get("params"))
        mark = Html(f"<b>{i + 1} ★</b>") if i == chosen else i + 1
        def cell(x: float) -> float | None:
            return None if math.isnan(x) else float(x)

        rows.append([mark] + [params.get(k) for k in tb["keys"]]
                    + [text(p.get("status")), cell(tb["hinf"][i]), cell(tb["h2"][i]),
                       _ok(tb["passed"][i]), cell(tb["worst"]["control_tv"][i]),
                       cell(tb["worst"]["noise_to_control_gain"][i]),
                       cell(tb["worst"]["rejection_time_s"][i])])
    note = ("; H∞ / H2: the deployed sampled loop's norms from a load disturbance at the plant input "
            "to the output error, worst vertex, user units" if "deployed" in tb["which"].values()
            else "; H∞ / H2: the state-feedback synthesis bounds (normalized units)")
    parts.append(_table(heads, rows, cls="compact sweep",
                        caption=("Sweep points (★: the chosen design)" if chosen is not None
                                 else "Sweep points") + note))
    return Html("".join(parts))


def _section_recordings(art: Mapping, figs: _Figures) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: the recordings are summarized there "
                        "(run `designer identify` or `designer design`).")
    un = D.units(art)
    rows = []
    for i, m in enumerate(models):
        src = d(m.get("source"))
        sha = text(src.get("sha256"))
        rows.append([_model_name(m, i), _path(src.get("path")), src.get("samples"),
                     src.get("duration_s"), m.get("dt"),
                     m.get("dead_time_s"), m.get("noise_std"),
                     Html(f'<code title="{_e(sha)}">{_e(sha[:12])}</code>') if sha else "—"])
    parts = [_table(["model", "file", "samples", "duration [s]", "dt [s]", "dead time [s]",
                     "noise std", "sha256"], rows)]
    for i, m in enumerate(models):
        parts.append(figs.add(F.recording_figure(m, index=i, units=un),
                              f"{_model_name(m, i)}: no trace stored in models.json."))
    return Html("".join(parts))


def _arx_poly(vals: Any, stds: Any, prefix: str) -> str:
    v = as_float_array(vals)
    s = as_float_array(stds)
    out = []
    for k, x in enumerate(v[:60]):
        term = f"{prefix}{k + 1} = {_fnum(float(x))}"
        if k < s.size and math.isfinite(s[k]):
            term += f" ± {_fnum(float(s[k]), 2)}"
        out.append(term)
    return "; ".join(out) if out else "—"


def _residual_rows(res: Mapping) -> list[list[Any]]:
    r = d(res)
    if not r:
        return []
    return [["residual whiteness (autocorrelation)", _ok(r.get("autocorrelation_ok")),
             r.get("bound")],
            ["input-residual independence (cross-correlation)",
             _ok(r.get("cross_correlation_ok")), r.get("bound")]]


ORDER_ROWS_SHOWN = 10


def _fixed(x: Any, decimals: int = 1) -> str:
    v = num(x)
    if v is None:
        return "—"
    return f"{v:.{decimals}f}" if abs(v) < 1e12 else _fnum(v)


def _order_table(osel: Mapping) -> Html:
    """Order-search candidates (best first): criteria, their distance to the best, fit."""
    sel = d(osel.get("selected"))
    crit = text(osel.get("criterion")).lower()
    cands = [d(c) for c in l(osel.get("candidates"))[:30]]
    best = {k: min((v for v in (num(c.get(k)) for c in cands) if v is not None),
                   default=None) for k in ("aic", "bic")}
    rows = []
    for c in cands:
        chosen = bool(sel) and all(c.get(k) == sel.get(k) for k in ("na", "nb", "nk"))
        v = num(c.get(crit)) if crit in ("aic", "bic") else None
        delta = "—" if v is None or best.get(crit) is None else _fixed(v - best[crit])
        rows.append([Html("<b>✓</b>") if chosen else "", c.get("na"), c.get("nb"), c.get("nk"),
                     _fixed(c.get("aic")), _fixed(c.get("bic")), delta, c.get("fit_percent")])
    headers = ["selected", "na", "nb", "nk", "AIC", "BIC",
               f"Δ{crit.upper()}" if crit in ("aic", "bic") else "Δ", "fit [%]"]
    n_struct = osel.get("n_structures")
    cap = (f"Order search ({crit.upper() or '?'}, best first"
           + (f", {_fnum(n_struct)} structures tried" if n_struct is not None else "") + ")")
    out = _table(headers, rows[:ORDER_ROWS_SHOWN], caption=cap)
    if len(rows) > ORDER_ROWS_SHOWN:
        out = Html(out + f"<details><summary>All {len(rows)} stored candidates</summary>"
                   + _table(headers, rows) + "</details>")
    return out


def _estimator_rows(m: Mapping) -> list[list[Any]]:
    """Rows of the chosen estimator and its reason (``models[i].estimator``) and of the
    feedback test (``models[i].closed_loop``); none for a models.json without them."""
    rows: list[list[Any]] = []
    est = d(m.get("estimator"))
    if est:
        method = text(est.get("method")) or "—"
        req = text(est.get("requested"))
        rows.append(["estimator", method + (f" (requested: {req})" if req else "")])
        if est.get("reason") is not None:
            rows.append(["why this estimator", text(est.get("reason"))])
    cl = d(m.get("closed_loop"))
    if cl:
        det = cl.get("detected")
        desc = "yes" if det is True else "no" if det is False else "—"
        ev = d(cl.get("evidence"))
        if ev:
            ref = ev.get("reference_given")
            desc += (f" (largest |correlation| of the residual with later inputs "
                     f"{_fnum(ev.get('max_abs_correlation'), 3)} at lag {_fnum(ev.get('at_lag'))}, 99 % "
                     f"bound {_fnum(ev.get('bound'), 3)}, {_fnum(ev.get('lags_outside'))} lag(s) outside"
                     + ("" if ref is None else f"; reference column {'given' if ref else 'not given'}")
                     + ")")
        rows.append(["feedback detected (closed loop)", desc])
        if cl.get("method") is not None:
            rows.append(["closed-loop handling", text(cl.get("method"))])
    return rows


def _dead_time(nk: Any, dt: Any) -> str:
    """Seconds of dead time of an ARX delay ``nk`` (``max(nk − 1, 0)`` samples, the runtime's
    timing: y[k] read before u[k] acts)."""
    k, h = num(nk), num(dt)
    return "—" if k is None or h is None else _fnum(max(k - 1.0, 0.0) * h)


def _delay_rows(m: Mapping) -> list[list[Any]]:
    """The delay used (``arx.nk``, ``delay_samples``, ``dead_time_s``) and the interval the data
    support (``models[i].delay_interval``) when stored."""
    rows: list[list[Any]] = []
    if m.get("delay_samples") is not None or m.get("dead_time_s") is not None:
        rows.append(["dead time", f"{_fnum(m.get('delay_samples'))} sample(s), "
                                  f"{_fnum(m.get('dead_time_s'))} s"])
    di = d(m.get("delay_interval"))
    if di:
        dt = m.get("dt")
        used = d(m.get("arx")).get("nk")
        rows.append(["delay interval the data support",
                     f"nk = {_fnum(di.get('nk_low'))} … {_fnum(di.get('nk_high'))} "
                     f"({_dead_time(di.get('nk_low'), dt)} … {_dead_time(di.get('nk_high'), dt)} s of "
                     f"dead time; {text(di.get('method')) or '—'}); used: nk = {_fnum(used)}"])
        if di.get("rule") is not None:
            rows.append(["delay interval rule", text(di.get("rule"))])
    return rows


def _candidates_table(m: Mapping) -> Html | None:
    """The estimators compared on held-out data, the chosen one marked."""
    est = d(m.get("estimator"))
    cands = [d(c) for c in l(est.get("candidates"))[:20]]
    if not cands:
        return None
    chosen = text(est.get("method"))
    rows = [[Html("<b>✓</b>") if text(c.get("method")) == chosen else "", text(c.get("method")),
             c.get("na"), c.get("nb"), c.get("nk"), _fixed(c.get("simulation_percent")),
             _ok(c.get("whiteness_ok")), _ok(c.get("cross_ok")), text(c.get("error")) or "—"]
            for c in cands]
    holdout = text(est.get("holdout"))
    return _table(["chosen", "estimator", "na", "nb", "nk", "held-out simulation fit [%]",
                   "residuals white", "independent of the input", "error"], rows,
                  caption="Estimator candidates" + (f" (held out: {holdout})" if holdout else ""))


def _section_identification(art: Mapping, figs: _Figures) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: nothing was identified.")
    un = D.units(art)
    parts: list[str] = []
    for i, m in enumerate(models):
        name = _model_name(m, i)
        parts.append(f'<h3 id="ident-{i}">{_e(name)}</h3>')
        arx = d(m.get("arx"))
        op = d(m.get("operating_point"))
        fit = d(m.get("fit"))
        rng = d(m.get("ranges"))
        rows = [
            ["structure (na, nb, nk)",
             f"{_fnum(arx.get('na'))}, {_fnum(arx.get('nb'))}, {_fnum(arx.get('nk'))}"],
            ["A(q) coefficients", _arx_poly(arx.get("a"), arx.get("a_std"), "a")],
            ["B(q) coefficients", _arx_poly(arx.get("b"), arx.get("b_std"), "b")],
            ["noise variance", arx.get("noise_variance")],
            ["operating point", f"{text(op.get('method')) or '—'}: u0 = {_fnum(op.get('u0'))}, "
                                f"y0 = {_fnum(op.get('y0'))}" if op else "—"],
            ["simulation fit [%]", fit.get("simulation_percent")],
            [f"{_fnum(fit.get('prediction_steps'))}-step prediction fit [%]",
             fit.get("prediction_percent")],
        ]
        rows += _delay_rows(m)
        rows += _estimator_rows(m)
        if rng:
            rows.append(["recorded ranges", f"u in [{_fnum(rng.get('u_min'))}, "
                                            f"{_fnum(rng.get('u_max'))}], y in "
                                            f"[{_fnum(rng.get('y_min'))}, "
                                            f"{_fnum(rng.get('y_max'))}]"])
        if m.get("noise_std") is not None:
            rows.append(["output noise std", m.get("noise_std")])
        parts.append(_table(["quantity", "value"], rows, cls="kv"))
        cands = _candidates_table(m)
        if cands is not None:
            parts.append(cands)
        osel = m.get("order_selection")
        if isinstance(osel, Mapping):
            parts.append(_order_table(osel))
        else:
            parts.append(_missing("Order fixed by the user (no order search stored)."))
        rrows = _residual_rows(m.get("residuals"))
        if rrows:
            parts.append(_table(["residual test (estimation data)", "result", "99 % bound"],
                                rrows))
        parts.append(figs.add(F.residuals_figure(m.get("residuals"), key=f"resid-{i}",
                                                 name=name),
                              f"{name}: no residual correlations stored."))
        parts.append(figs.add(F.fit_figure(m, index=i, units=un),
                              f"{name}: no measured/simulated trace stored."))
        val = m.get("validation")
        if isinstance(val, Mapping):
            vsrc = d(val.get("source"))
            vfit = d(val.get("fit"))
            parts.append(f"<h4>Validation recording {_e(text(vsrc.get('path')))}</h4>")
            parts.append(_table(["quantity", "value"], [
                ["file", text(vsrc.get("path")) or "—"],
                ["samples", vsrc.get("samples")],
                ["simulation fit [%]", vfit.get("simulation_percent")],
                ["prediction fit [%]", vfit.get("prediction_percent")],
            ], cls="kv"))
            vr = _residual_rows(val.get("residuals"))
            if vr:
                parts.append(_table(["residual test (validation data)", "result", "99 % bound"],
                                    vr))
            parts.append(figs.add(F.fit_figure(m, index=i, validation=True, units=un)))
            parts.append(figs.add(F.residuals_figure(val.get("residuals"), key=f"vresid-{i}",
                                                     name=f"{name} (validation)")))
        else:
            parts.append(_missing(f"{name}: no separate validation recording."))
    return Html("".join(parts))


def _section_models(art: Mapping, figs: _Figures) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: no models to show.")
    un = D.units(art)
    parts: list[str] = []
    rows = []
    for i, m in enumerate(models):
        c = d(m.get("continuous"))
        rows.append([_model_name(m, i), c.get("dc_gain"), _ok(c.get("stable")),
                     _ok(c.get("minimum_phase")),
                     _badge("yes", "warn") if c.get("integrator") else _badge("no", "na"),
                     _fcomplex_list(c.get("zeros"))])
    gain = f" [{un.gain()}]" if un.gain() else ""
    parts.append(_table(["model", f"DC gain{gain}", "stable", "minimum phase", "integrator",
                         "zeros [rad/s]"], rows))
    drows = []
    for i, m in enumerate(models):
        c = d(m.get("continuous"))
        poles = as_complex_array(c.get("poles"))
        zeta = as_float_array(c.get("damping"))
        wn = as_float_array(c.get("natural_frequencies"))
        for k, p in enumerate(poles[:60]):
            drows.append([_model_name(m, i) if k == 0 else "", _fcomplex(complex(p)),
                          float(wn[k]) if k < wn.size else None,
                          float(zeta[k]) if k < zeta.size else None])
    if drows:
        parts.append(_table(["model", "pole [rad/s]", "natural frequency [rad/s]",
                             "damping ratio"], drows, cls="damping",
                            caption="Damping of the continuous poles"))
    parts.append(figs.add(F.pole_zero_figure(models), "No continuous poles stored."))
    parts.append(figs.add(F.bode_figure(models, units=un), "No Bode data stored in models.json."))
    parts.append("<h3>Models against the data</h3>")
    any_est = False
    for i, m in enumerate(models):
        fig = F.model_data_figure(m, index=i, units=un)
        any_est = any_est or fig is not None
        parts.append(figs.add(fig))
        parts.append(figs.add(F.uncertainty_figure(m, index=i)))
    if not any_est:
        parts.append(_missing("models.json holds no non-parametric estimates (models[i]."
                              "spectral): the models cannot be compared with their data."))
    else:
        parts.append(figs.add(F.spread_figure(models, units=un)))
    ss = []
    for i, m in enumerate(models):
        c = d(m.get("continuous"))
        if c.get("A") is None:
            continue
        ss.append(f"<h4>{_e(_model_name(m, i))}</h4><div class='mats'>"
                  + "".join(f"<div><b>{k}</b>{_fmatrix(c.get(k))}</div>"
                            for k in ("A", "B", "C", "D")) + "</div>")
    if ss:
        parts.append("<details><summary>State-space realizations (continuous)</summary>"
                     + "".join(ss) + "</details>")
    return Html("".join(parts))


def _kv_rows(doc: Mapping, skip: Sequence[str] = ()) -> list[list[Any]]:
    rows = []
    for k, v in list(d(doc).items())[:40]:
        if k in skip:
            continue
        if isinstance(v, Mapping):
            v = ", ".join(f"{kk}: {_fnum(vv)}" for kk, vv in list(v.items())[:12])
        rows.append([text(k), v])
    return rows


def _section_lmi(art: Mapping, figs: _Figures) -> Html:
    syn = art.get("synthesis")
    lmi = d(d(art.get("gains")).get("lmi"))
    if not isinstance(syn, Mapping) and not lmi:
        return _missing("No synthesis.json or gains.json in this run: no LMI design to show "
                        "(run `designer design` or `designer synthesize`).")
    parts: list[str] = []
    s = d(syn)
    txt, kind = _lmi_status(art)
    parts.append(f'<p class="badges">{_badge(txt, kind)}</p>')
    basis = d(d(art.get("gains")).get("plant_basis"))
    if basis.get("description"):
        parts.append(f"<p>State basis: {_e(text(basis.get('description'), 400))}</p>")
    solver = d(s.get("solver"))
    syn_b, _ = D.named_bounds(s.get("bounds"))
    lsyn_b, dep_b = D.named_bounds(lmi.get("bounds"))
    bounds = syn_b or lsyn_b  # the synthesis bounds: what the per-vertex LMI norms are checked against
    design = d(lmi.get("design"))
    kv = []
    dom = s.get("domain") or lmi.get("domain")
    if dom is not None:
        kv.append(["domain", text(dom) + (f" ({text(lmi.get('domain_reason') or s.get('domain_reason'))})"
                                          if (lmi.get("domain_reason") or
                                              s.get("domain_reason")) else "")])
    if solver:
        kv.append(["solver", f"{text(solver.get('name')) or '—'} "
                             f"({text(solver.get('status')) or '—'}, "
                             f"{_fnum(solver.get('solve_time_s'), 3)} s)"])
    kv.append(["H∞ bound, synthesis (state feedback on the polytope, normalized units)", bounds.get("hinf")])
    kv.append(["H2 bound, synthesis (state feedback on the polytope, normalized units)", bounds.get("h2")])
    if dep_b:
        worst = ", ".join(sorted({text(dep_b.get("hinf_plant")), text(dep_b.get("h2_plant"))} - {""}))
        kv.append(["H∞, deployed loop (input disturbance → output error, user units, worst vertex"
                   + (f" {worst}" if worst else "") + ")", dep_b.get("hinf")])
        kv.append(["H2, deployed loop (same channel)", dep_b.get("h2")])
    K = s.get("K") if s.get("K") is not None else (lmi.get("K") if lmi.get("K") is not None
                                                   else design.get("K"))
    kv.append(["state-feedback gain K (u = K x)", _fmatrix(K)])
    obj = d(s.get("objective"))
    if obj:
        kv.append(["objective weights (H∞, H2)",
                   f"{_fnum(obj.get('hinf_weight'))}, {_fnum(obj.get('h2_weight'))}"
                   + (f" ({text(obj.get('form'))})" if obj.get("form") else "")])
    region = s.get("region") if s.get("region") is not None else design.get("region")
    if region is not None:
        kv.append(["pole region", D.region_text(region)])
    scaling = d(s.get("scaling"))
    if scaling:
        kv.append(["state scaling", f"{_fnum(scaling.get('state_scaling'))}"
                   + (f" — {text(scaling.get('method'))}" if scaling.get("method") else "")])
    parts.append(_table(["quantity", "value"], kv, cls="kv"))
    stages = d(lmi.get("stages"))
    if stages:
        parts.append(_table(["stage", "result"], _kv_rows(stages), cls="kv",
                            caption="What was certified, stage by stage"))
    cert = d(d(d(art.get("gains")).get("certificate")).get("lmi"))
    if cert:
        parts.append(_table(["certificate", "value"], _kv_rows(cert, skip=("sets",)), cls="kv",
                            caption="Certificate of the deployed loop (gains.json)"))
        rows = [[text(x.get("name")), text(x.get("plant_set"), 300),
                 "proved" if x.get("proved") else "NOT proved", text(x.get("method"), 120),
                 _fnum(x.get("worst")) + (f" ({text(x.get('worst_at'), 80)})" if x.get("worst_at") else "")]
                for x in (d(e) for e in (cert.get("sets") or []) if isinstance(e, Mapping))]
        if rows:
            parts.append(_table(["set", "plants", "result", "method", "worst"], rows, cls="sets",
                                caption="Sets of plants the certificate covers: (a) the hull of the control "
                                        "models, (b) the full-order identified models, (c) the uncertainty "
                                        "bound (worst: spectral radius, or max |W T|)"))
    ctrl = d(lmi.get("controller"))
    if ctrl:
        integ = d(ctrl.get("integrator"))
        mats = [("K", ctrl.get("K")), ("F", ctrl.get("F")), ("Gu", ctrl.get("Gu")),
                ("Gy", ctrl.get("Gy"))] + ([("Kq", integ.get("Kq"))] if integ else [])
        parts.append("<details><summary>Deployed controller (runtime form: u = u0 + K ξ"
                     + (" + Kq q" if integ else "") + ", ξ⁺ = F ξ + Gu du + Gy dy"
                     + (f"; anti-windup {_e(text(ctrl.get('anti_windup')))}"
                        if ctrl.get("anti_windup") else "")
                     + ")</summary><div class='mats'>"
                     + "".join(f"<div><b>{k}</b>{_fmatrix(v)}</div>" for k, v in mats
                               if v is not None) + "</div></details>")
    dt = _controller_dt(art)
    if not isinstance(syn, Mapping):
        parts.append(_missing("No synthesis.json in this run: the pole region, the per-vertex "
                              "norms and the certification checks are not available."))
    else:
        vrows = []
        for i, v in enumerate(l(s.get("vertices"))[:200]):
            v = d(v)
            vrows.append([text(v.get("label")) or f"vertex {i + 1}", v.get("hinf"),
                          bounds.get("hinf"), _bound_ok(v.get("hinf"), bounds.get("hinf")),
                          v.get("h2"), bounds.get("h2"),
                          _bound_ok(v.get("h2"), bounds.get("h2")), _ok(v.get("in_region"))])
        if vrows:
            parts.append(_table(["vertex", "H∞ (certified)", "H∞ bound", "H∞ ≤ bound",
                                 "H2 (certified)", "H2 bound", "H2 ≤ bound", "poles in region"],
                                vrows, caption="Synthesis bounds from the LMI (state feedback, "
                                               "normalized units) vs norms computed independently "
                                               "per vertex"))
        cert = d(s.get("certification"))
        crows = [[text(d(c).get("name")), _ok(d(c).get("ok")), text(d(c).get("detail"))]
                 for c in l(cert.get("checks"))[:100]]
        rnd = d(cert.get("random_points"))
        if rnd:
            crows.append([f"{_fnum(rnd.get('count'))} random interior points in region",
                          _ok(rnd.get("all_in_region")), ""])
        if crows:
            parts.append(_table(["certification check", "result", "detail"], crows))
        parts.append(figs.add(F.region_figure(s, gains=art.get("gains"), dt=dt),
                              "synthesis.json holds no closed-loop poles."))
        diag = s.get("diagnostics")
        if diag:
            parts.append("<details><summary>Solver diagnostics</summary><pre>"
                         + _e(json.dumps(diag, indent=1, ensure_ascii=False, default=str)[:20000])
                         + "</pre></details>")
    obs = d(s.get("observer"))
    gobs = d(lmi.get("observer"))
    if obs or gobs:
        parts.append("<h3>Observer</h3>")
        status = obs.get("status") or lmi.get("observer_status") or gobs.get("status")
        L = obs.get("L") if obs.get("L") is not None else (
            gobs.get("L") if gobs.get("L") is not None else design.get("L"))
        rows = [["status", status], ["observer gain L", _fmatrix(L)]]
        if obs.get("region") is not None:
            rows.append(["observer region", D.region_text(obs.get("region"))])
        for label, key in (("discretization (runtime)", "discretization"),
                           ("model used by the runtime", "model")):
            if gobs.get(key) is not None:
                rows.append([label, text(gobs.get(key))])
        parts.append(_table(["quantity", "value"], rows, cls="kv"))
        ocert = d(obs.get("certification"))
        orows = [[text(d(c).get("name")), _ok(d(c).get("ok")), text(d(c).get("detail"))]
                 for c in l(ocert.get("checks"))[:100]]
        if orows:
            parts.append(_table(["observer certification check", "result", "detail"], orows))
        parts.append(figs.add(F.observer_figure(obs, gains=art.get("gains"), dt=dt),
                              "No observer poles stored (synthesis.json observer entry)."))
    else:
        parts.append(_missing("No observer stored for the LMI design."))
    return Html("".join(parts))


def _bound_ok(value: Any, bound: Any) -> Html:
    v = num(value, allow_inf=True)
    b = num(bound, allow_inf=True)
    if v is None or b is None:
        return _ok(None)
    # the certification rule of DESIGN.md: actual norm not above the reported bound
    return _ok(bool(v <= b * (1 + 1e-9)) if math.isfinite(b) else True)


def _rfl_rows(rfl: Mapping, un: D.Units) -> list[tuple[str, Any]]:
    obs = d(rfl.get("observer"))
    b0_unit = f" [{un.output}/({un.input}·s^r)]" if un.gain() else ""
    rows: list[tuple[str, Any]] = [
        ("relative degree r", rfl.get("relative_degree")),
        (f"input gain b0{b0_unit}", rfl.get("b0")),
        ("chain gains k (k1 … kr)", rfl.get("k")),
        ("closed-loop chain poles", _fcomplex_list(rfl.get("poles"))
         if rfl.get("poles") is not None else None),
        ("HOSM observer order", obs.get("order")),
        ("observer λ", obs.get("lambda")),
        ("observer L", obs.get("L")),
        ("discretization", obs.get("discretization")),
    ]
    optional = (("λ form", obs.get("lambda_form")), ("observer substeps", obs.get("substeps")),
                ("pole band [rad/s]", rfl.get("band")), ("b0 per model", rfl.get("b0_per_model")),
                ("selection", rfl.get("selection")), ("b0 source", rfl.get("b0_source")),
                ("status", rfl.get("status")))
    rows += [r for r in optional if r[1] is not None]
    return rows


def _section_rfl(art: Mapping, figs: _Figures) -> Html:
    gains = art.get("gains")
    rfl = d(d(gains).get("rfl"))
    val = d(art.get("validation"))
    thesis = d(val.get("thesis_rfl"))
    un = D.units(art)
    parts: list[str] = []
    if not rfl and not thesis:
        parts.append(_missing("No gains.json (or no rfl entry) in this run: no robust "
                              "feedback-linearization design to show."))
    else:
        designed = dict(_rfl_rows(rfl, un)) if rfl else {}
        theirs = dict(_rfl_rows(thesis, un)) if thesis else {}
        labels = list(designed) + [k for k in theirs if k not in designed]
        headers = ["quantity"]
        if rfl:
            headers.append("designed (gains.json)")
        if thesis:
            headers.append("thesis choice (validated beside it)")
        rows = []
        for k in labels:
            row: list[Any] = [k]
            if rfl:
                row.append(designed.get(k))
            if thesis:
                row.append(theirs.get(k))
            rows.append(row)
        parts.append(_table(headers, rows, cls="kv"))
        chain = [[text(d(c).get("model")), d(c).get("r"), d(c).get("b0"),
                  d(c).get("fit_percent")] for c in l(rfl.get("chain_fit"))[:100]]
        if chain:
            parts.append(_table(["model", "relative degree r", "b0", "chain fit [%]"], chain,
                                caption="Integrator-chain fit used to choose r and b0"))
    arows = [[text(d(a).get("check")), text(d(a).get("model")),
              _ok(d(a).get("ok")), text(d(a).get("detail"))]
             for a in l(val.get("assumptions"))[:200]]
    if arows:
        parts.append(_table(["assumption", "model", "result", "detail"], arows,
                            caption="Assumption checks"))
    elif rfl:
        parts.append(_missing("No validation.json: the assumption checks are reported there."))
    return Html("".join(parts))


def _section_derived(art: Mapping, figs: _Figures) -> Html:
    rows = D.derived_values(art)
    if not rows:
        return _missing("No derived defaults recorded (validation.json derived): every value "
                        "came from the configuration, or the pipeline did not record its "
                        "rules.")
    return _table(["key", "value", "rule", "recorded in"],
                  [[_code(k), v, rule or "—", src] for k, v, rule, src in rows],
                  cls="compact derived",
                  caption="Every value the tool derived from the plant and the data, with the "
                          "rule that produced it (each can be set in the configuration)")


def _section_warnings(art: Mapping, figs: _Figures) -> Html:
    ws = _collect_warnings(art)
    if not ws:
        return Html("<p>No warnings were recorded in the artifacts.</p>")
    return _table(["source", "warning"], [[s, w] for s, w in ws], cls="warnings")


def _section_provenance(art: Mapping, figs: _Figures, source: str | None) -> Html:
    parts: list[str] = []
    if source:
        parts.append(f"<p>Run folder: {_code(source)}</p>")
    tool = d(d(art.get("models")).get("tool"))
    gains = d(art.get("gains"))
    prov = d(gains.get("provenance")) or d(d(art.get("sweep")).get("provenance"))
    kv = []
    if tool:
        kv.append(["identification tool",
                   f"{text(tool.get('name')) or '—'} {text(tool.get('version'))}"])
    if prov:
        kv.append(["design tool", f"{text(prov.get('tool'))} {text(prov.get('tool_version'))}"
                   .strip() or None])
        kv.append(["created", prov.get("created")])
        if prov.get("config_path") is not None:
            kv.append(["configuration file", _code(text(prov.get("config_path")))])
    cs = d(gains.get("checksum"))
    if cs:
        kv.append(["gains.json checksum", _code(f"{text(cs.get('algorithm'))} "
                                               f"{text(cs.get('value'))}")])
    if kv:
        parts.append(_table(["quantity", "value"], kv, cls="kv"))
    recs: list[list[Any]] = []
    seen: set[tuple[str, str]] = set()

    def add(role: str, src: Mapping) -> None:
        if not src:
            return
        key = (text(src.get("path")), text(src.get("sha256")))
        if key in seen:
            return
        seen.add(key)
        recs.append([role, _path(src.get("path")), _code(text(src.get("sha256")) or "—")])

    for r in l(prov.get("recordings"))[:200]:
        r = d(r)
        add(text(r.get("name")) or "recording", r)
        add(f"{text(r.get('name')) or 'recording'} (validation)", d(r.get("validation")))
    for i, m in enumerate(_models(art)):
        add(_model_name(m, i), d(m.get("source")))
        add(f"{_model_name(m, i)} (validation)", d(d(m.get("validation")).get("source")))
    if recs:
        parts.append(_table(["recording", "input file", "sha256"], recs, cls="compact"))
    cfg = prov.get("config")
    if cfg is not None:
        flat = isinstance(cfg, Mapping) and all(
            not isinstance(v, Mapping) for v in cfg.values())
        if flat:
            body = _table(["key", "value"], [[text(k), v] for k, v in cfg.items()],
                          cls="compact")
        else:
            txt = cfg if isinstance(cfg, str) else json.dumps(cfg, indent=1, ensure_ascii=False,
                                                              default=str)
            body = Html("<pre>" + _e(txt[:100000]) + "</pre>")
        parts.append("<details><summary>Configuration</summary>" + body + "</details>")
    if not parts:
        return _missing("No provenance recorded (gains.json absent, models.json without "
                        "tool or source information).")
    return Html("".join(parts))


_CSS = """
:root{--fg:#1d1d1f;--mut:#666;--line:#d9d9de;--ok:#1a7f37;--bad:#c62828;--warn:#9a6700}
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;
 color:var(--fg);margin:0;line-height:1.45;background:#fafafa}
main{max-width:1040px;margin:0 auto;padding:16px 24px 64px;background:#fff}
h1{font-size:1.6em;margin:.4em 0 .2em}h2{border-bottom:2px solid var(--line);
 padding-bottom:.2em;margin-top:2em}h3{margin-top:1.6em}
nav ol{columns:3;font-size:.95em}nav a{text-decoration:none}
.tbl{max-width:100%;overflow-x:auto}
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}
th,td{border:1px solid var(--line);padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f6}.tcap{font-weight:600;margin:1em 0 -.5em}
table.matrix td{border:none;padding:0 6px;font-family:ui-monospace,
 "DejaVu Sans Mono",monospace;text-align:right}table.compact{font-size:.82em}
table.compare td:not(:first-child){text-align:right}
.pl{color:var(--mut);font-size:.85em}.path{overflow-wrap:anywhere}
.vbad{color:var(--bad);font-weight:700}.vok{color:var(--ok)}
.badge{display:inline-block;padding:1px 8px;border-radius:10px;font-size:.85em;
 font-weight:600;color:#fff;background:#888}.badge.ok{background:var(--ok)}
.badge.bad{background:var(--bad)}.badge.warn{background:var(--warn)}.badge.na{background:#999}
.badges .badge{font-size:1em;padding:3px 12px;margin-right:6px}
h3 .badge{font-size:.7em;vertical-align:middle}
.note{font-size:.85em;color:var(--mut)}
.missing{color:var(--mut);font-style:italic;border-left:3px solid var(--line);
 padding-left:8px}
figure{margin:1.2em 0;max-width:100%}figure svg{max-width:100%;height:auto;display:block}
figure svg text{font-family:"DejaVu Sans",Verdana,"Segoe UI",sans-serif}
figure svg *{stroke-linejoin:round;stroke-linecap:butt}
figcaption{font-size:.85em;color:var(--mut);margin-top:2px}
.mats{display:flex;flex-wrap:wrap;gap:16px}
pre{background:#f6f6f8;padding:8px;overflow:auto;font-size:.85em}
code{font-family:ui-monospace,"DejaVu Sans Mono",monospace;font-size:.9em}
@media print{main{max-width:none}details{display:block}nav{display:none}
 figure{break-inside:avoid}}
"""


def build_report(artifacts: Mapping[str, Mapping | None], *, title: str = "Design report",
                 source: str | None = None, workers: int | None = None) -> str:
    """The complete HTML document for ``artifacts`` (kind -> parsed JSON or ``None``).

    Parameters
    ----------
    artifacts : mapping
        Keys among :data:`ARTIFACT_FILES` (``"models"``, ``"synthesis"``, ``"gains"``,
        ``"validation"``, ``"sweep"``); missing keys and ``None`` values are absent artifacts.
    title : str
        Page title (escaped).
    source : str, optional
        Run folder shown in the provenance section (escaped).
    workers : int, optional
        Processes drawing the figures (default: up to 2, see
        :func:`reports.plotting.default_workers`; 1 draws in this process).

    Returns
    -------
    str
        A self-contained HTML5 document (inline CSS and SVG only).
    """
    from .plotting import FigurePool

    with FigurePool(workers) as pool:  # workers start while the sections are built
        return _build(artifacts, title=title, source=source, workers=workers, pool=pool)


def _build(artifacts: Mapping[str, Mapping | None], *, title: str, source: str | None,
           workers: int | None, pool) -> str:
    art = {k: (v if isinstance(v, Mapping) else None) for k, v in artifacts.items()}
    figs = _Figures()
    builders = {
        "summary": _section_summary,
        "verdict": _section_verdict,
        "comparison": _section_comparison,
        "robustness": _section_robustness,
        "validation": _section_validation,
        "tradeoff": _section_tradeoff,
        "recordings": _section_recordings,
        "identification": _section_identification,
        "models": _section_models,
        "lmi": _section_lmi,
        "rfl": _section_rfl,
        "derived": _section_derived,
        "warnings": _section_warnings,
    }
    body = {a: fn(art, figs) for a, fn in builders.items()}
    body["provenance"] = _section_provenance(art, figs, source)
    nav = "".join(f'<li><a href="#{a}">{_e(h)}</a></li>' for a, h in SECTIONS)
    sections = "".join(f'<section id="{a}"><h2>{_e(h)}</h2>{body[a]}</section>'
                       for a, h in SECTIONS)
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
           "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
           "style-src 'unsafe-inline'\">"
           f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>"
           f"<h1>{_e(title)}</h1><nav><ol>{nav}</ol></nav>{sections}</main></body></html>\n")
    return figs.fill(doc, workers=workers, pool=pool)


def render_report(run_dir: str | os.PathLike, *, title: str | None = None,
                  workers: int | None = None) -> Path:
    """Render ``run_dir/report.html`` from the artifacts in ``run_dir`` (atomic write).

    Parameters
    ----------
    run_dir : path
        Folder holding any of ``models.json``, ``synthesis.json``, ``gains.json``,
        ``validation.json``, ``sweep.json``.
    title : str, optional
        Page title; default ``"Design report — <config name or folder name>"``.
    workers : int, optional
        See :func:`build_report`.

    Returns
    -------
    Path
        The written ``report.html``.

    Raises
    ------
    ConfigError
        See :func:`load_artifacts`; the previous report, if any, is left untouched.
    """
    from designer.artifacts import write_text_atomic

    run_dir = Path(run_dir)
    art = load_artifacts(run_dir)
    shown = run_dir.resolve()
    if shown.name.startswith("."):
        # a hidden staging folder inside the output folder (atomic multi-file writes):
        # name the output folder the files are about to be moved to
        shown = shown.parent
    if title is None:
        cfg = d(d(d(art.get("gains")).get("provenance")).get("config")) or \
            d(d(d(art.get("sweep")).get("provenance")).get("config"))
        name = cfg.get("name")
        title = f"Design report — {text(name)}" if name else f"Design report — {shown.name}"
    doc = build_report(art, title=title, source=str(shown), workers=workers)
    return write_text_atomic(run_dir / REPORT_NAME, doc)
