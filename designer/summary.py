"""The console summary of a design run: status and certificate first, then the verdict of every
controller led by its worst plant, every vertex, and medians last (the report's headline table)."""

from __future__ import annotations

import math

from .artifacts import named_bounds

__all__ = ["design_summary_lines", "comparison_lines"]


def _f(x, fmt=".3g") -> str:
    if x is None:
        return "-"
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return format(x, fmt)


def _numbers(b: dict, fmt: str = ".4g", *, plants: bool = False) -> list[str]:
    """``"H-inf 0.234"`` (with ``" on 'vertex'"`` when ``plants`` and known) per numeric bound."""
    out = []
    for key, name in (("hinf", "H-inf"), ("h2", "H2")):
        v = b.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            where = b.get(f"{key}_plant") if plants else None
            out.append(f"{name} {_f(v, fmt)}" + (f" on '{where}'" if where else ""))
    return out


def _bounds_lines(lmi, uy: str, uu: str) -> list[str]:
    """One line per named bound: the deployed loop's (user units) first, then the synthesis's."""
    syn, dep = named_bounds(lmi.get("bounds"))
    out = []
    parts = _numbers(dep, plants=True)
    if parts:
        norm = _numbers(dep.get("normalized") if isinstance(dep.get("normalized"), dict) else {})
        out.append(f"  deployed loop (input disturbance to output error, {uy} per {uu}, worst vertex): "
                   + ", ".join(parts) + (f" (normalized units: {', '.join(norm)})" if norm else ""))
    parts = _numbers(syn)
    if parts:
        out.append("  synthesis bounds (state feedback on the polytope, normalized units): "
                   + ", ".join(parts))
    return out


def design_summary_lines(gains: dict, validation: dict) -> list[str]:
    """Lines of the console summary (no trailing newlines)."""
    lmi, rfl = gains["lmi"], gains["rfl"]
    units = gains.get("units") or {}
    uy = units.get("output") or "output units"
    uu = units.get("input") or "input units"
    out = [f"LMI ({lmi.get('domain')}): {lmi['status'].upper()}"]
    st = lmi.get("stages") or {}
    out.append("  synthesis " + str(st.get("synthesis")) + ", observer " + str(st.get("observer"))
               + ", deployed loop " + str(st.get("deployed_loop")))
    out += _bounds_lines(lmi, uy, uu)
    cert = (gains.get("certificate") or {}).get("lmi")
    if cert:
        out.append("  " + cert["statement"])
    out.append(f"RFL: r = {rfl['relative_degree']}, b0 = {_f(rfl['b0'], '.4g')}, k = "
               + ", ".join(_f(k, ".4g") for k in rfl["k"]) + " (validated only: no stability certificate)")
    verdicts = validation.get("verdict") or {}
    for name, v in verdicts.items():
        w = v.get("worst") or {}
        if v["pass"]:
            head = f"verdict {name}: PASS ({v.get('checked', 0)} requirement checks on every plant"
            if w:
                head += (f"; closest: {w['requirement']} {_f(w['value'])} of limit {_f(w['limit'])} on "
                         f"'{w['plant']}' in {w['scenario']}")
            out.append(head + ")")
        else:
            f = v["failed"]
            out.append(f"verdict {name}: FAIL ({len(f)} failed checks; worst: {w.get('requirement')} "
                       f"{_f(w.get('value'))} vs limit {_f(w.get('limit'))} on '{w.get('plant')}' in "
                       f"{w.get('scenario')})")
    pid = gains.get("pid")
    if pid is not None:
        if "kp" in pid:
            out.append(f"PID: kp = {_f(pid['kp'], '.4g')}, ki = {_f(pid['ki'], '.4g')}, kd = "
                       f"{_f(pid['kd'], '.4g')}, tf = {_f(pid['tf'], '.4g')} s, b = {_f(pid['b'], '.3g')}, "
                       f"c = {_f(pid['c'], '.3g')}, anti-windup {pid.get('anti_windup')}: "
                       f"{str(pid.get('status')).upper()}")
        else:
            out.append(f"PID: no controller ({pid.get('status')}: {(pid.get('tuning') or {}).get('reason')})")
        pc = (gains.get("certificate") or {}).get("pid")
        if pc:
            out.append("  " + pc["statement"])
    for name, label in (("lmi", "LMI"), ("pid", "PID")):
        out += _robustness_lines((validation.get("robustness") or {}).get(name) or [], label)
    out += comparison_lines(validation.get("comparison"), uy, uu)
    return out + _metric_lines(validation, verdicts, uy)


def comparison_lines(comp: dict | None, uy: str = "output units", uu: str = "input units") -> list[str]:
    """The comparison table (one row per controller, worst over every plant and scenario) and
    the recommendation with its reason; no lines without a ``comparison``."""
    if not comp or not comp.get("rows"):
        return []
    out = [f"{'comparison':<11} {'verdict':>7} {'settle s':>9} {'peak err':>9} {'disk':>6} {'noise->u':>9} "
           f"{'TV(u)':>9}  (worst plant; errors in {uy}, TV in {uu})"]
    for r in comp["rows"]:
        out.append(f"{r['controller']:<11} {'PASS' if r['pass'] else 'FAIL':>7} "
                   f"{_f(r.get('worst_settling_s')):>9} {_f(r.get('peak_error')):>9} "
                   f"{_f(r.get('disk_margin')):>6} "
                   f"{_f(r.get('noise_to_control')):>9} {_f(r.get('activity'), '.4g'):>9}")
    rec = comp.get("recommended")
    out.append(f"recommended: {rec if rec else 'none'} ({comp.get('reason')})")
    return out


def _robustness_lines(rob: list, label: str) -> list[str]:
    out = []
    if rob:
        out.append(f"{label + ' loop, per vertex':<22} {'GM dB':>7} {'PM deg':>7} {'disk':>6} {'delay s':>9} "
                   f"{'|S|':>6} {'|T|':>6} {'|KS|':>9}")
        for r in rob:
            out.append(f"{str(r['plant'])[:22]:<22} {_f(r.get('gain_margin_db')):>7} "
                       f"{_f(r.get('phase_margin_deg')):>7} {_f(r.get('disk_margin')):>6} "
                       f"{_f(r.get('delay_margin_s')):>9} {_f(r.get('peak_S')):>6} {_f(r.get('peak_T')):>6} "
                       f"{_f(r.get('peak_KS')):>9}")
    return out


def _metric_lines(validation: dict, verdicts: dict, uy: str) -> list[str]:
    out = []
    metrics = validation.get("metrics") or []
    vertices = [p["label"] for p in validation.get("plants", []) if p.get("kind") == "vertex"]
    if metrics:
        out.append(f"{'controller':<11} {'scenario':<17} {'plant':<16} {'settle s':>9} {'final':>8} "
                   f"{'peak':>8} {'sat %':>6} {'TV(u)':>9}  (errors in {uy})")
        for name in verdicts:
            rows = [m for m in metrics if m["controller"] == name]
            for scen in dict.fromkeys(m["scenario"] for m in rows):
                srows = [m for m in rows if m["scenario"] == scen]
                worst = max(srows, key=lambda m: (m.get("diverged"), m.get("oscillation"),
                                                 _key(m.get("settling_time_s")), _key(m.get("peak_error"))))
                shown = [("worst: " + worst["plant"], worst)] + [(m["plant"], m) for m in srows
                                                                 if m["plant"] in vertices]
                for label, m in shown:
                    flag = (" DIVERGED" if m.get("diverged")
                            else (" OSCILLATES" if m.get("oscillation") else ""))
                    out.append(f"{name:<11} {scen:<17} {label[:16]:<16} {_f(m.get('settling_time_s')):>9} "
                               f"{_f(m.get('final_error')):>8} {_f(m.get('peak_error')):>8} "
                               f"{_f(100 * (m.get('saturated_fraction') or 0), '.1f'):>6} "
                               f"{_f(m.get('control_tv'), '.4g'):>9}{flag}")
        n = len(validation.get("plants", []))
        out.append(f"(worst plant first, then every vertex; medians over all {n} plants are in report.html)")
    return out


def _key(x) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return -math.inf
    return -math.inf if math.isnan(x) else x
