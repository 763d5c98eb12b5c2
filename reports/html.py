"""Figures + tables -> one self-contained HTML design report.

The report is a single file with inline CSS and inline SVG: no script, no font, no image,
no link to anything outside the file, so it opens offline and can be mailed as is. It renders
whatever subset of the artifacts exists in a run folder (``models.json`` alone after
``designer identify``; ``models.json``, ``synthesis.json``, ``gains.json`` and
``validation.json`` after ``designer design``) and says, per section, which file it would
need for the parts it cannot show. Every string that comes from an artifact (file names,
model and vertex labels, warnings, config values) is escaped with :func:`html.escape`.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.errors import ConfigError

from . import figures as F
from .svg import as_complex_array, as_float_array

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
}

#: (anchor, heading) of every section, in report order
SECTIONS = (
    ("summary", "Summary"),
    ("recordings", "Recordings"),
    ("identification", "Identification"),
    ("models", "Models"),
    ("lmi", "Polytope and LMI"),
    ("rfl", "Robust feedback linearization"),
    ("validation", "Validation"),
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


def _d(x: Any) -> Mapping:
    return x if isinstance(x, Mapping) else {}


def _l(x: Any) -> list:
    return list(x) if isinstance(x, Sequence) and not isinstance(x, str) else []


def _fnum(x: Any, sig: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, str):
        return {"inf": "∞", "-inf": "−∞", "nan": "NaN"}.get(x, x)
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
        return "[" + ", ".join(_fnum(v, sig) for v in x) + "]"
    return str(x)


def _fcomplex(z: complex, sig: int = 4) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return _fnum(float(z.real), sig)
    sign = "+" if z.imag >= 0 else "−"
    return f"{_fnum(float(z.real), sig)} {sign} {_fnum(abs(float(z.imag)), sig)}j"


def _fcomplex_list(v: Any, sig: int = 4) -> str:
    zs = as_complex_array(v)
    return ", ".join(_fcomplex(complex(z), sig) for z in zs) if zs.size else "—"


def _fmatrix(m: Any, sig: int = 4) -> Html:
    rows = _l(m)
    if not rows:
        return Html("—")
    if not isinstance(rows[0], (list, tuple)):
        rows = [rows]
    body = "".join("<tr>" + "".join(f"<td>{_e(_fnum(v, sig))}</td>" for v in _l(r)) + "</tr>"
                   for r in rows)
    return Html(f'<table class="matrix">{body}</table>')


def _badge(text: str, kind: str) -> Html:
    return Html(f'<span class="badge {kind}">{_e(text)}</span>')


def _ok(v: Any) -> Html:
    if v is True:
        return _badge("pass", "ok")
    if v is False:
        return _badge("FAIL", "bad")
    return _badge("n/a", "na")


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
    return Html(table)


def _missing(text: str) -> Html:
    return Html(f'<p class="missing">{_e(text)}</p>')


def _code(text: str) -> Html:
    return Html(f"<code>{_e(text)}</code>")


def _fig(fig: F.Figure | None, missing: str | None = None) -> Html:
    if fig is None:
        return _missing(missing) if missing else Html("")
    return Html(f'<figure id="{_e(fig.key)}">{fig.svg}<figcaption><b>{_e(fig.title)}.</b> '
                f"{_e(fig.caption)}</figcaption></figure>")


def _model_name(m: Mapping, i: int) -> str:
    n = m.get("name")
    return str(n) if n not in (None, "") else f"model {i + 1}"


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
# sections
# ----------------------------------------------------------------------------------------
def _models(art: Mapping) -> list[Mapping]:
    return [m for m in _l(_d(art.get("models")).get("models")) if isinstance(m, Mapping)]


def _lmi_status(art: Mapping) -> tuple[str, str]:
    syn = art.get("synthesis")
    gains = art.get("gains")
    if isinstance(syn, Mapping) and syn.get("status") is not None:
        st = str(syn.get("status"))
        return (f"LMI {st}", "ok" if st == "certified" else "bad")
    lmi = _d(_d(gains).get("lmi"))
    if "certified" in lmi:
        return ("LMI certified", "ok") if lmi.get("certified") is True else \
            ("LMI not certified", "bad")
    return ("LMI not run", "na")


def _validation_verdict(val: Mapping | None) -> tuple[str, str, str]:
    if not isinstance(val, Mapping):
        return ("validation not run", "na", "")
    metrics = [m for m in _l(val.get("metrics")) if isinstance(m, Mapping)]
    diverged = sum(1 for m in metrics if m.get("diverged") is True)
    runs = len(metrics)
    verdict = {str(k): _d(v) for k, v in _d(val.get("verdict")).items()}
    if not metrics and verdict:
        diverged = sum(int(_num(v.get("diverged")) or 0) for v in verdict.values())
        runs = sum(int(_num(v.get("runs")) or 0) for v in verdict.values())
    elif not metrics:
        diverged = sum(int(_num(_d(s).get("diverged_count")) or 0)
                       for s in _l(val.get("summary")))
    failed = [a for a in _l(val.get("assumptions")) if _d(a).get("ok") is False]
    detail = f"{runs} simulated runs" if runs else ""
    if diverged:
        return (f"validation: {diverged} run(s) diverged", "bad", detail)
    if failed:
        return (f"validation: {len(failed)} assumption check(s) failed", "warn", detail)
    return ("validation: all runs bounded", "ok", detail)


def _num(x: Any) -> float | None:
    v = as_float_array([x])
    return float(v[0]) if v.size and math.isfinite(v[0]) else None


def _collect_warnings(art: Mapping) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for i, m in enumerate(_models(art)):
        for w in _l(m.get("warnings")):
            out.append((f"models.json: {_model_name(m, i)}", str(w)))
        for w in _l(_d(m.get("validation")).get("warnings")):
            out.append((f"models.json: {_model_name(m, i)} (validation)", str(w)))
    for w in _l(_d(art.get("models")).get("warnings")):
        out.append(("models.json", str(w)))
    for kind in ("synthesis", "gains", "validation"):
        doc = _d(art.get(kind))
        for w in _l(doc.get("warnings")):
            out.append((ARTIFACT_FILES[kind], str(w)))
    for w in _l(_d(_d(art.get("synthesis")).get("observer")).get("warnings")):
        out.append(("synthesis.json: observer", str(w)))
    return out


def _section_summary(art: Mapping) -> Html:
    lmi_txt, lmi_kind = _lmi_status(art)
    val_txt, val_kind, val_detail = _validation_verdict(art.get("validation"))
    nwarn = len(_collect_warnings(art))
    badges = [
        _badge(lmi_txt, lmi_kind),
        _badge(val_txt, val_kind),
        _badge(f"{nwarn} warning(s)" if nwarn else "no warnings", "warn" if nwarn else "ok"),
    ]
    parts = [Html('<p class="badges">' + " ".join(badges) + "</p>")]
    if val_detail:
        parts.append(Html(f"<p>{_e(val_detail)}.</p>"))
    rows = []
    for kind, fname in ARTIFACT_FILES.items():
        doc = art.get(kind)
        rows.append([_code(fname), _badge("present", "ok") if doc is not None
                     else _badge("missing", "na"),
                     "—" if doc is None else _fnum(_d(doc).get("schema_version"))])
    parts.append(_table(["artifact", "status", "schema_version"], rows, cls="compact"))
    models = _models(art)
    if models:
        mrows = []
        for i, m in enumerate(models):
            arx = _d(m.get("arx"))
            cont = _d(m.get("continuous"))
            mrows.append([_model_name(m, i),
                          f"{_fnum(arx.get('na'))}/{_fnum(arx.get('nb'))}/{_fnum(arx.get('nk'))}",
                          _d(m.get("fit")).get("simulation_percent"),
                          _d(_d(m.get("validation")).get("fit")).get("simulation_percent"),
                          _ok(cont.get("stable")), _ok(cont.get("minimum_phase"))])
        parts.append(_table(["model", "na/nb/nk", "sim. fit [%]", "validation fit [%]",
                             "stable", "minimum phase"], mrows))
    gains = _d(art.get("gains"))
    if gains:
        act = _d(gains.get("actuator"))
        parts.append(Html(f"<p>Controller sample time {_e(_fnum(gains.get('dt')))} s; "
                          f"actuator limits [{_e(_fnum(act.get('u_min')))}, "
                          f"{_e(_fnum(act.get('u_max')))}] V.</p>"))
    return Html("".join(parts))


def _section_recordings(art: Mapping) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: the recordings are summarized there "
                        "(run `designer identify` or `designer design`).")
    rows = []
    for i, m in enumerate(models):
        src = _d(m.get("source"))
        sha = str(src.get("sha256") or "")
        rows.append([_model_name(m, i), str(src.get("path") or "—"), src.get("samples"),
                     src.get("duration_s"), m.get("dt"),
                     Html(f'<code title="{_e(sha)}">{_e(sha[:12])}</code>') if sha else "—"])
    parts = [_table(["model", "file", "samples", "duration [s]", "dt [s]", "sha256"], rows)]
    for i, m in enumerate(models):
        parts.append(_fig(F.recording_figure(m, index=i),
                          f"{_model_name(m, i)}: no trace stored in models.json."))
    return Html("".join(parts))


def _arx_poly(vals: Any, stds: Any, prefix: str) -> str:
    v = as_float_array(vals)
    s = as_float_array(stds)
    out = []
    for k, x in enumerate(v):
        term = f"{prefix}{k + 1} = {_fnum(float(x))}"
        if k < s.size and math.isfinite(s[k]):
            term += f" ± {_fnum(float(s[k]), 2)}"
        out.append(term)
    return "; ".join(out) if out else "—"


def _residual_rows(res: Mapping) -> list[list[Any]]:
    r = _d(res)
    if not r:
        return []
    return [["residual whiteness (autocorrelation)", _ok(r.get("autocorrelation_ok")),
             r.get("bound")],
            ["input-residual independence (cross-correlation)",
             _ok(r.get("cross_correlation_ok")), r.get("bound")]]


ORDER_ROWS_SHOWN = 10


def _fixed(x: Any, decimals: int = 1) -> str:
    v = _num(x)
    if v is None:
        return "—"
    return f"{v:.{decimals}f}" if abs(v) < 1e12 else _fnum(v)


def _order_table(osel: Mapping) -> Html:
    """Order-search candidates (best first): criteria, their distance to the best, fit."""
    sel = _d(osel.get("selected"))
    crit = str(osel.get("criterion") or "").lower()
    cands = [_d(c) for c in _l(osel.get("candidates"))[:30]]
    best = {k: min((v for v in (_num(c.get(k)) for c in cands) if v is not None),
                   default=None) for k in ("aic", "bic")}
    rows = []
    for c in cands:
        chosen = bool(sel) and all(c.get(k) == sel.get(k) for k in ("na", "nb", "nk"))
        v = _num(c.get(crit)) if crit in ("aic", "bic") else None
        delta = "—" if v is None or best.get(crit) is None else _fixed(v - best[crit])
        rows.append([Html("<b>✓</b>") if chosen else "", c.get("na"), c.get("nb"), c.get("nk"),
                     _fixed(c.get("aic")), _fixed(c.get("bic")), delta, c.get("fit_percent")])
    headers = ["selected", "na", "nb", "nk", "AIC", "BIC",
               f"Δ{crit.upper()}" if crit in ("aic", "bic") else "Δ", "fit [%]"]
    n_struct = osel.get("n_structures")
    cap = (f"Order search ({crit.upper() or '?'}, best first"
           + (f", {n_struct} structures tried" if n_struct is not None else "") + ")")
    out = _table(headers, rows[:ORDER_ROWS_SHOWN], caption=cap)
    if len(rows) > ORDER_ROWS_SHOWN:
        out = Html(out + f"<details><summary>All {len(rows)} stored candidates</summary>"
                   + _table(headers, rows) + "</details>")
    return out


def _section_identification(art: Mapping) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: nothing was identified.")
    parts: list[str] = []
    for i, m in enumerate(models):
        name = _model_name(m, i)
        parts.append(f'<h3 id="ident-{i}">{_e(name)}</h3>')
        arx = _d(m.get("arx"))
        op = _d(m.get("operating_point"))
        fit = _d(m.get("fit"))
        rows = [
            ["structure (na, nb, nk)",
             f"{_fnum(arx.get('na'))}, {_fnum(arx.get('nb'))}, {_fnum(arx.get('nk'))}"],
            ["A(q) coefficients", _arx_poly(arx.get("a"), arx.get("a_std"), "a")],
            ["B(q) coefficients", _arx_poly(arx.get("b"), arx.get("b_std"), "b")],
            ["noise variance", arx.get("noise_variance")],
            ["operating point", f"{op.get('method') or '—'}: u0 = {_fnum(op.get('u0'))} V, "
                                f"y0 = {_fnum(op.get('y0'))} deg" if op else "—"],
            ["simulation fit [%]", fit.get("simulation_percent")],
            [f"{_fnum(fit.get('prediction_steps'))}-step prediction fit [%]",
             fit.get("prediction_percent")],
        ]
        parts.append(_table(["quantity", "value"], rows, cls="kv"))
        osel = m.get("order_selection")
        if isinstance(osel, Mapping):
            parts.append(_order_table(osel))
        else:
            parts.append(_missing("Order fixed by the user (no order search stored)."))
        rrows = _residual_rows(m.get("residuals"))
        if rrows:
            parts.append(_table(["residual test (estimation data)", "result", "99 % bound"],
                                rrows))
        parts.append(_fig(F.residuals_figure(m.get("residuals"), key=f"resid-{i}", name=name),
                          f"{name}: no residual correlations stored."))
        parts.append(_fig(F.fit_figure(m, index=i),
                          f"{name}: no measured/simulated trace stored."))
        val = m.get("validation")
        if isinstance(val, Mapping):
            vsrc = _d(val.get("source"))
            vfit = _d(val.get("fit"))
            parts.append(f"<h4>Validation recording {_e(vsrc.get('path') or '')}</h4>")
            parts.append(_table(["quantity", "value"], [
                ["file", str(vsrc.get("path") or "—")],
                ["samples", vsrc.get("samples")],
                ["simulation fit [%]", vfit.get("simulation_percent")],
                ["prediction fit [%]", vfit.get("prediction_percent")],
            ], cls="kv"))
            vr = _residual_rows(val.get("residuals"))
            if vr:
                parts.append(_table(["residual test (validation data)", "result", "99 % bound"],
                                    vr))
            parts.append(_fig(F.recording_figure(val, index=i, label="validation recording",
                                                 name=name)))
            parts.append(_fig(F.fit_figure(m, index=i, validation=True)))
            parts.append(_fig(F.residuals_figure(val.get("residuals"), key=f"vresid-{i}",
                                                 name=f"{name} (validation)")))
        else:
            parts.append(_missing(f"{name}: no separate validation recording."))
    return Html("".join(parts))


def _section_models(art: Mapping) -> Html:
    models = _models(art)
    if not models:
        return _missing("No models.json in this run: no continuous models to show.")
    parts: list[str] = []
    rows = []
    for i, m in enumerate(models):
        c = _d(m.get("continuous"))
        rows.append([_model_name(m, i), c.get("dc_gain"), _ok(c.get("stable")),
                     _ok(c.get("minimum_phase")),
                     _badge("yes", "warn") if c.get("integrator") else _badge("no", "na"),
                     _fcomplex_list(c.get("zeros"))])
    parts.append(_table(["model", "DC gain [deg/V]", "stable", "minimum phase", "integrator",
                         "zeros [rad/s]"], rows))
    drows = []
    for i, m in enumerate(models):
        c = _d(m.get("continuous"))
        poles = as_complex_array(c.get("poles"))
        zeta = as_float_array(c.get("damping"))
        wn = as_float_array(c.get("natural_frequencies"))
        for k, p in enumerate(poles):
            drows.append([_model_name(m, i) if k == 0 else "", _fcomplex(complex(p)),
                          float(wn[k]) if k < wn.size else None,
                          float(zeta[k]) if k < zeta.size else None])
    if drows:
        parts.append(_table(["model", "pole [rad/s]", "natural frequency [rad/s]",
                             "damping ratio"], drows, cls="damping",
                            caption="Damping of the continuous poles"))
    parts.append('<div class="grid">')
    for i, m in enumerate(models):
        parts.append(_fig(F.pole_zero_figure(m, index=i),
                          f"{_model_name(m, i)}: no continuous poles stored."))
    parts.append("</div>")
    parts.append(_fig(F.bode_figure(models), "No Bode data stored in models.json."))
    ss = []
    for i, m in enumerate(models):
        c = _d(m.get("continuous"))
        if c.get("A") is None:
            continue
        ss.append(f"<h4>{_e(_model_name(m, i))}</h4><div class='mats'>"
                  + "".join(f"<div><b>{k}</b>{_fmatrix(c.get(k))}</div>"
                            for k in ("A", "B", "C", "D")) + "</div>")
    if ss:
        parts.append("<details><summary>State-space realizations (continuous)</summary>"
                     + "".join(ss) + "</details>")
    return Html("".join(parts))


def _section_lmi(art: Mapping) -> Html:
    syn = art.get("synthesis")
    lmi = _d(_d(art.get("gains")).get("lmi"))
    if not isinstance(syn, Mapping) and not lmi:
        return _missing("No synthesis.json or gains.json in this run: no LMI design to show "
                        "(run `designer design` or `designer synthesize`).")
    parts: list[str] = []
    s = _d(syn)
    txt, kind = _lmi_status(art)
    parts.append(f'<p class="badges">{_badge(txt, kind)}</p>')
    basis = _d(_d(art.get("gains")).get("plant_basis"))
    if basis.get("description"):
        parts.append(f"<p>State basis: {_e(basis.get('description'))}</p>")
    solver = _d(s.get("solver"))
    bounds = _d(s.get("bounds")) or _d(lmi.get("bounds"))
    kv = []
    if solver:
        kv.append(["solver", f"{solver.get('name') or '—'} ({solver.get('status') or '—'}, "
                              f"{_fnum(solver.get('solve_time_s'), 3)} s)"])
    kv.append(["H∞ bound (LMI)", bounds.get("hinf")])
    kv.append(["H2 bound (LMI)", bounds.get("h2")])
    K = s.get("K") if s.get("K") is not None else lmi.get("K")
    kv.append(["state-feedback gain K (u = K x)", _fmatrix(K)])
    obj = _d(s.get("objective"))
    if obj:
        kv.append(["objective weights (H∞, H2)",
                   f"{_fnum(obj.get('hinf_weight'))}, {_fnum(obj.get('h2_weight'))}"
                   + (f" ({obj.get('form')})" if obj.get("form") else "")])
    if s.get("region") is not None:
        kv.append(["pole region", F.region_text(s.get("region"))])
    scaling = _d(s.get("scaling"))
    if scaling:
        kv.append(["state scaling", f"{_fnum(scaling.get('state_scaling'))}"
                   + (f" — {scaling.get('method')}" if scaling.get("method") else "")])
    parts.append(_table(["quantity", "value"], kv, cls="kv"))
    if not isinstance(syn, Mapping):
        parts.append(_missing("No synthesis.json in this run: the pole region, the per-vertex "
                              "norms and the certification checks are not available."))
    else:
        vrows = []
        for i, v in enumerate(_l(s.get("vertices"))):
            v = _d(v)
            vrows.append([str(v.get("label") or f"vertex {i + 1}"), v.get("hinf"),
                          bounds.get("hinf"), _bound_ok(v.get("hinf"), bounds.get("hinf")),
                          v.get("h2"), bounds.get("h2"), _bound_ok(v.get("h2"), bounds.get("h2")),
                          _ok(v.get("in_region"))])
        if vrows:
            parts.append(_table(["vertex", "H∞ (certified)", "H∞ bound", "H∞ ≤ bound",
                                 "H2 (certified)", "H2 bound", "H2 ≤ bound", "poles in region"],
                                vrows, caption="Bounds from the LMI vs norms computed "
                                               "independently per vertex"))
        cert = _d(s.get("certification"))
        crows = [[str(_d(c).get("name") or ""), _ok(_d(c).get("ok")),
                  str(_d(c).get("detail") or "")] for c in _l(cert.get("checks"))]
        rnd = _d(cert.get("random_points"))
        if rnd:
            crows.append([f"{_fnum(rnd.get('count'))} random interior points in region",
                          _ok(rnd.get("all_in_region")), ""])
        if crows:
            parts.append(_table(["certification check", "result", "detail"], crows))
        parts.append(_fig(F.region_figure(s), "synthesis.json holds no closed-loop poles."))
        diag = s.get("diagnostics")
        if diag:
            parts.append("<details><summary>Solver diagnostics</summary><pre>"
                         + _e(json.dumps(diag, indent=1, ensure_ascii=False)) + "</pre></details>")
    obs = _d(s.get("observer"))
    gobs = _d(lmi.get("observer"))
    if obs or gobs:
        parts.append("<h3>Observer</h3>")
        status = obs.get("status") or lmi.get("observer_status") or gobs.get("status")
        L = obs.get("L") if obs.get("L") is not None else gobs.get("L")
        rows = [["status", status], ["observer gain L", _fmatrix(L)]]
        if obs.get("region") is not None:
            rows.append(["observer region", F.region_text(obs.get("region"))])
        for label, key in (("discretization (runtime)", "discretization"),
                           ("model used by the runtime", "model")):
            if gobs.get(key) is not None:
                rows.append([label, str(gobs.get(key))])
        parts.append(_table(["quantity", "value"], rows, cls="kv"))
        ocert = _d(obs.get("certification"))
        orows = [[str(_d(c).get("name") or ""), _ok(_d(c).get("ok")),
                  str(_d(c).get("detail") or "")] for c in _l(ocert.get("checks"))]
        if orows:
            parts.append(_table(["observer certification check", "result", "detail"], orows))
        parts.append(_fig(F.observer_figure(obs), "No observer poles stored "
                                                  "(synthesis.json observer entry)."))
    else:
        parts.append(_missing("No observer stored for the LMI design."))
    return Html("".join(parts))


def _bound_ok(value: Any, bound: Any) -> Html:
    v = as_float_array([value])
    b = as_float_array([bound])
    if not (v.size and b.size) or math.isnan(v[0]) or math.isnan(b[0]):
        return _ok(None)
    # the certification rule of DESIGN.md: actual norm not above the reported bound
    return _ok(bool(v[0] <= b[0] * (1 + 1e-9)))


def _rfl_rows(rfl: Mapping) -> list[tuple[str, Any]]:
    obs = _d(rfl.get("observer"))
    rows: list[tuple[str, Any]] = [
        ("relative degree r", rfl.get("relative_degree")),
        ("input gain b0 [deg/(V·s^r)]", rfl.get("b0")),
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
                ("selection", rfl.get("selection")), ("b0 source", rfl.get("b0_source")))
    rows += [r for r in optional if r[1] is not None]
    return rows


def _section_rfl(art: Mapping) -> Html:
    gains = art.get("gains")
    rfl = _d(_d(gains).get("rfl"))
    val = _d(art.get("validation"))
    thesis = _d(val.get("thesis_rfl"))
    parts: list[str] = []
    if not rfl and not thesis:
        parts.append(_missing("No gains.json (or no rfl entry) in this run: no robust "
                              "feedback-linearization design to show."))
    else:
        designed = dict(_rfl_rows(rfl)) if rfl else {}
        theirs = dict(_rfl_rows(thesis)) if thesis else {}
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
        chain = [[str(_d(c).get("model") or ""), _d(c).get("r"), _d(c).get("b0"),
                  _d(c).get("fit_percent")] for c in _l(rfl.get("chain_fit"))]
        if chain:
            parts.append(_table(["model", "relative degree r", "b0", "chain fit [%]"], chain,
                                caption="Integrator-chain fit used to choose r and b0"))
    arows = [[str(_d(a).get("check") or ""), str(_d(a).get("model") or ""),
              _ok(_d(a).get("ok")), str(_d(a).get("detail") or "")]
             for a in _l(val.get("assumptions"))]
    if arows:
        parts.append(_table(["assumption", "model", "result", "detail"], arows,
                            caption="Assumption checks"))
    elif rfl:
        parts.append(_missing("No validation.json: the assumption checks are reported there."))
    return Html("".join(parts))


_STEP_ROWS = (("rejection_time_s", "Disturbance rejection time [s]"),
              ("overshoot_percent", "Percentage overshoot [%]"),
              ("control_tv", "Control total variation [V]"))
_SINE_ROWS = (("error_amplitude", "Error amplitude [deg]"),
              ("rms_error", "RMS error [deg]"),
              ("control_tv", "Control total variation [V]"))


def _stat(val: Mapping, ctrl: str, scen: str, field: str) -> tuple[float, float] | None:
    """(median, worst) of ``field``: from ``summary`` when given, else from ``metrics``."""
    for s in _l(val.get("summary")):
        s = _d(s)
        if str(s.get("controller")) == ctrl and str(s.get("scenario")) == scen:
            st = _d(s.get(field))
            if st:
                med = as_float_array([st.get("median")])
                worst = as_float_array([st.get("worst")])
                return float(med[0]), float(worst[0])
    vals = as_float_array([_d(m).get(field) for m in _l(val.get("metrics"))
                           if str(_d(m).get("controller")) == ctrl
                           and str(_d(m).get("scenario")) == scen])
    vals = vals[~np.isnan(vals)]
    if vals.size == 0:
        return None
    return float(np.median(vals)), float(np.max(vals))


def _diverged(val: Mapping, ctrl: str, scen: str) -> int | None:
    for s in _l(val.get("summary")):
        s = _d(s)
        if str(s.get("controller")) == ctrl and str(s.get("scenario")) == scen:
            n = _num(s.get("diverged_count"))
            if n is not None:
                return int(n)
    ms = [m for m in _l(val.get("metrics")) if str(_d(m).get("controller")) == ctrl
          and str(_d(m).get("scenario")) == scen]
    return sum(1 for m in ms if _d(m).get("diverged") is True) if ms else None


def _comparison_table(val: Mapping, scen: Mapping, controllers: list[str], n: int) -> Html:
    name = str(scen.get("name"))
    rows_def = _SINE_ROWS if scen.get("kind") == "sine" else _STEP_ROWS
    rows = []
    for field, label in rows_def:
        cells: list[Any] = [label]
        for c in controllers:
            st = _stat(val, c, name, field)
            cells.append("—" if st is None else f"{_fnum(st[0], 3)} ({_fnum(st[1], 3)})")
        rows.append(cells)
    rows.append(["Diverged runs"] + [_fnum(_diverged(val, c, name)) for c in controllers])
    kind = "sine" if scen.get("kind") == "sine" else "step"
    form = "Table 5.5" if kind == "sine" else "Table 5.4"
    cap = (f"Table {n}: scenario {name} ({kind}), in the form of thesis {form}: median over "
           f"the plants (worst in parentheses)")
    return _table(["Parameter"] + controllers, rows, caption=cap, cls="compare")


def _section_validation(art: Mapping) -> Html:
    val = art.get("validation")
    if not isinstance(val, Mapping):
        return _missing("No validation.json in this run: the closed-loop validation suite "
                        "has not been run (run `designer design`).")
    parts: list[str] = []
    txt, kind, detail = _validation_verdict(val)
    parts.append(f'<p class="badges">{_badge(txt, kind)}</p>')
    parts.append(f"<p>Simulated at dt = {_e(_fnum(val.get('dt')))} s for "
                 f"{_e(_fnum(val.get('duration_s')))} s per run. {_e(detail)}</p>")
    plants = [_d(p) for p in _l(val.get("plants"))]
    if plants:
        nv = sum(1 for p in plants if p.get("kind") == "vertex")
        ni = sum(1 for p in plants if p.get("kind") == "interior")
        parts.append(f"<p>Plants: {nv} vertex model(s), {ni} random interior point(s) of the "
                     f"polytope.</p>")
    ctrl_meta = [_d(c) for c in _l(val.get("controllers"))]
    verdict = {str(k): _d(v) for k, v in _d(val.get("verdict")).items()}
    if ctrl_meta:
        crow = []
        for c in ctrl_meta:
            name = str(c.get("name") or "")
            v = verdict.get(name, {})
            crow.append([name, str(c.get("description") or ""), v.get("runs"),
                         v.get("diverged"), _ok(v.get("ok")) if v else _ok(None)])
        parts.append(_table(["controller", "description", "runs", "diverged", "verdict"],
                            crow))
    controllers = [str(c.get("name")) for c in ctrl_meta if c.get("name") is not None]
    for m in _l(val.get("metrics")) + _l(val.get("summary")):
        c = str(_d(m).get("controller"))
        if _d(m).get("controller") is not None and c not in controllers:
            controllers.append(c)
    scenarios = [_d(s) for s in _l(val.get("scenarios"))]
    if scenarios:
        parts.append(_table(["scenario", "kind", "amplitude [deg]", "frequency [Hz]",
                             "noise std [deg]", "duration [s]"],
                            [[str(s.get("name") or ""), str(s.get("kind") or ""),
                              s.get("amplitude_deg"), s.get("frequency_hz"), s.get("noise_std"),
                              s.get("duration_s", val.get("duration_s"))]
                             for s in scenarios]))
    if scenarios and controllers:
        tables = [_comparison_table(val, s, controllers, n)
                  for n, s in enumerate(scenarios, start=1)]
        parts.extend(tables)
        if any("∞" in t for t in tables):
            parts.append(Html('<p class="note">∞: the error did not settle inside the band '
                              "before the end of the run (no rejection time).</p>"))
    elif not scenarios:
        parts.append(_missing("validation.json lists no scenarios."))
    act = _d(_d(art.get("gains")).get("actuator"))
    figs = F.validation_figures(val, actuator=act)
    parts.extend(_fig(f) for f in figs)
    if not figs:
        parts.append(_missing("validation.json holds no traces to plot."))
    metrics = [_d(m) for m in _l(val.get("metrics"))]
    if metrics:
        cols = ("controller", "scenario", "plant", "rejection_time_s", "overshoot_percent",
                "error_amplitude", "rms_error", "max_error", "iae", "control_tv",
                "control_energy", "diverged")
        parts.append(f"<details><summary>All {len(metrics)} runs</summary>"
                     + _table(cols, [[m.get(c) for c in cols] for m in metrics], cls="compact")
                     + "</details>")
    return Html("".join(parts))


def _section_warnings(art: Mapping) -> Html:
    ws = _collect_warnings(art)
    if not ws:
        return Html("<p>No warnings were recorded in the artifacts.</p>")
    return _table(["source", "warning"], [[s, w] for s, w in ws], cls="warnings")


def _section_provenance(art: Mapping, source: str | None) -> Html:
    parts: list[str] = []
    if source:
        parts.append(f"<p>Run folder: {_code(source)}</p>")
    tool = _d(_d(art.get("models")).get("tool"))
    prov = _d(_d(art.get("gains")).get("provenance"))
    kv = []
    if tool:
        kv.append(["identification tool", f"{tool.get('name') or '—'} {tool.get('version') or ''}"])
    if prov:
        kv.append(["design tool", f"{prov.get('tool') or ''} {prov.get('tool_version') or ''}"
                   .strip() or None])
        kv.append(["created", prov.get("created")])
        if prov.get("config_path") is not None:
            kv.append(["configuration file", _code(str(prov.get("config_path")))])
    if kv:
        parts.append(_table(["quantity", "value"], kv, cls="kv"))
    recs: list[list[Any]] = []
    seen: set[tuple[str, str]] = set()

    def add(role: str, src: Mapping) -> None:
        if not src:
            return
        key = (str(src.get("path")), str(src.get("sha256")))
        if key in seen:
            return
        seen.add(key)
        recs.append([role, str(src.get("path") or "—"), _code(str(src.get("sha256") or "—"))])

    for r in _l(prov.get("recordings")):
        r = _d(r)
        add(str(r.get("name") or "recording"), r)
        add(f"{r.get('name') or 'recording'} (validation)", _d(r.get("validation")))
    for i, m in enumerate(_models(art)):
        add(_model_name(m, i), _d(m.get("source")))
        add(f"{_model_name(m, i)} (validation)", _d(_d(m.get("validation")).get("source")))
    if recs:
        parts.append(_table(["recording", "input file", "sha256"], recs, cls="compact"))
    cfg = prov.get("config")
    if cfg is not None:
        flat = isinstance(cfg, Mapping) and all(
            not isinstance(v, Mapping) for v in cfg.values())
        if flat:
            body = _table(["key", "value"], [[str(k), v] for k, v in cfg.items()],
                          cls="compact")
        else:
            text = cfg if isinstance(cfg, str) else json.dumps(cfg, indent=1, ensure_ascii=False)
            body = Html("<pre>" + _e(text) + "</pre>")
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
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}
th,td{border:1px solid var(--line);padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f6}.tcap{font-weight:600;margin:1em 0 -.5em}
table.matrix td{border:none;padding:0 6px;font-family:ui-monospace,
 "DejaVu Sans Mono",monospace;text-align:right}table.compact{font-size:.82em}
table.compare td:not(:first-child){text-align:right}
.badge{display:inline-block;padding:1px 8px;border-radius:10px;font-size:.85em;
 font-weight:600;color:#fff;background:#888}.badge.ok{background:var(--ok)}
.badge.bad{background:var(--bad)}.badge.warn{background:var(--warn)}.badge.na{background:#999}
.badges .badge{font-size:1em;padding:3px 12px;margin-right:6px}
.note{font-size:.85em;color:var(--mut)}
.missing{color:var(--mut);font-style:italic;border-left:3px solid var(--line);
 padding-left:8px}
figure{margin:1em 0;max-width:100%}figure svg{max-width:100%;height:auto;display:block}
figcaption{font-size:.85em;color:var(--mut);margin-top:2px}
.grid{display:flex;flex-wrap:wrap;gap:8px}.grid figure{flex:1 1 480px}
.mats{display:flex;flex-wrap:wrap;gap:16px}
pre{background:#f6f6f8;padding:8px;overflow:auto;font-size:.85em}
code{font-family:ui-monospace,"DejaVu Sans Mono",monospace;font-size:.9em}
svg.plot text{font-family:inherit;font-size:11px;fill:#333}
svg.plot .ptitle{font-size:12px;font-weight:600}svg.plot .alabel{font-size:11px}
svg.plot .grid{stroke:#e6e6ea;stroke-width:.7}svg.plot .tick{fill:#555}
@media print{main{max-width:none}details{display:block}nav{display:none}}
"""


def build_report(artifacts: Mapping[str, Mapping | None], *, title: str = "Design report",
                 source: str | None = None) -> str:
    """The complete HTML document for ``artifacts`` (kind -> parsed JSON or ``None``).

    Parameters
    ----------
    artifacts : mapping
        Keys among :data:`ARTIFACT_FILES` (``"models"``, ``"synthesis"``, ``"gains"``,
        ``"validation"``); missing keys and ``None`` values are absent artifacts.
    title : str
        Page title (escaped).
    source : str, optional
        Run folder shown in the provenance section (escaped).

    Returns
    -------
    str
        A self-contained HTML5 document (inline CSS and SVG only).
    """
    art = {k: (v if isinstance(v, Mapping) else None) for k, v in artifacts.items()}
    body = {
        "summary": _section_summary(art),
        "recordings": _section_recordings(art),
        "identification": _section_identification(art),
        "models": _section_models(art),
        "lmi": _section_lmi(art),
        "rfl": _section_rfl(art),
        "validation": _section_validation(art),
        "warnings": _section_warnings(art),
        "provenance": _section_provenance(art, source),
    }
    nav = "".join(f'<li><a href="#{a}">{_e(h)}</a></li>' for a, h in SECTIONS)
    sections = "".join(f'<section id="{a}"><h2>{_e(h)}</h2>{body[a]}</section>'
                       for a, h in SECTIONS)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
            "style-src 'unsafe-inline'; img-src data:\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>"
            f"<h1>{_e(title)}</h1><nav><ol>{nav}</ol></nav>{sections}</main></body></html>\n")


def render_report(run_dir: str | os.PathLike, *, title: str | None = None) -> Path:
    """Render ``run_dir/report.html`` from the artifacts in ``run_dir`` (atomic write).

    Parameters
    ----------
    run_dir : path
        Folder holding any of ``models.json``, ``synthesis.json``, ``gains.json``,
        ``validation.json``.
    title : str, optional
        Page title; default ``"Design report — <folder name>"``.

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
        name = _d(_d(_d(art.get("gains")).get("provenance")).get("config")).get("name")
        title = f"Design report — {name}" if name else f"Design report — {shown.name}"
    doc = build_report(art, title=title, source=str(shown))
    return write_text_atomic(run_dir / REPORT_NAME, doc)
