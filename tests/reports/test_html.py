"""The HTML report: sections, self-containment, escaping, subsets, tables, errors."""

from __future__ import annotations

import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from identification.errors import ConfigError
from reports.html import ARTIFACT_FILES, SECTIONS, build_report, load_artifacts, render_report

from .fixtures import TABLE_C1, full_artifacts, gains_v2, sweep_artifact, write_run

MAX_BYTES = 5 * 1024 * 1024  # issue 5: under 5 MB for the example
EVIL = '<script>alert("pwned")</script>'


class _Collector(HTMLParser):
    """Every start tag with its attributes, and the rows of every table."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.tables: list[dict] = []
        self._cell: list[str] | None = None
        self._stack: list[dict] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self._stack.append({"class": a.get("class", ""), "rows": []})
        elif tag == "tr" and self._stack:
            self._stack[-1]["rows"].append([])
        elif tag in ("td", "th") and self._stack:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._stack and self._cell is not None:
            self._stack[-1]["rows"][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table" and self._stack:
            self.tables.append(self._stack.pop())

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _parse(doc: str) -> _Collector:
    c = _Collector()
    c.feed(doc)
    return c


def _expected_figure_ids(art: dict) -> list[str]:
    """Figure ids in report order for the fixture-shaped artifacts ``art``."""
    ids = []
    val = art.get("validation") or {}
    names = [c["name"] for c in val.get("controllers", [])]
    for j, c in enumerate(n for n in names if n in (val.get("robustness") or {})
                          or n in (val.get("frequency") or {})):
        if c in (val.get("frequency") or {}):
            ids += [f"loop-{j}", f"sens-{j}"]
        ids.append(f"nyquist-{j}")
    if val.get("traces"):
        for si, _ in enumerate(val["scenarios"]):
            ids += [f"response-{si}-{ci}" for ci, _ in enumerate(names)]
    if art.get("sweep"):
        ids.append("pareto")
    models = (art.get("models") or {}).get("models", [])
    ids += [f"recording-{i}" for i in range(len(models))]
    for i, m in enumerate(models):
        ids += [f"resid-{i}", f"fit-{i}"]
        if m.get("validation"):
            ids += [f"valfit-{i}", f"vresid-{i}"]
    if models:
        ids += ["pz", "bode"] + [f"model-data-{i}" for i in range(len(models))] + ["spread"]
    if art.get("synthesis"):
        ids += ["lmi-region", "lmi-observer"]
    return ids


def test_full_report_has_every_section_in_order_and_every_figure(full):
    full["sweep"] = sweep_artifact()
    doc = build_report(full)
    positions = [doc.index(f'<section id="{a}">') for a, _ in SECTIONS]
    assert positions == sorted(positions)
    ids = re.findall(r'<figure id="([^"]+)">', doc)
    assert ids == _expected_figure_ids(full)
    assert len(ids) == 34
    assert doc.count("<svg") == len(ids)
    # every id in the document is unique (each figure's SVG ids carry its key)
    all_ids = re.findall(r' id="([^"]+)"', doc)
    assert len(all_ids) == len(set(all_ids))


def test_report_is_self_contained(full):
    full["sweep"] = sweep_artifact()
    doc = build_report(full)
    assert len(doc.encode()) < MAX_BYTES
    c = _parse(doc)
    tags = {t for t, _ in c.tags}
    assert not tags & {"script", "link", "img", "iframe", "object", "embed", "image",
                       "foreignobject"}
    for tag, attrs in c.tags:
        assert "src" not in attrs, tag
        assert not any(k.startswith("on") for k in attrs), (tag, attrs)
        for k in ("href", "xlink:href"):
            if k in attrs:
                assert attrs[k].startswith("#"), (tag, attrs[k])
    internal = set(re.findall(r' id="([^"]+)"', doc))
    for ref in re.findall(r'(?:href="#|url\(#)([^")]+)', doc):
        assert ref in internal, ref
    # CSS / SVG references must stay inside the document
    assert re.findall(r"url\((?!#)", doc) == []
    assert "@import" not in doc and "http://" not in doc and "https://" not in doc
    assert "data:" not in doc and "<style" not in doc.split("</head>", 1)[1]


def test_damping_table_reproduces_the_thesis_damping_ratios(full, stub_drawing):
    # reference: common brief / thesis Table C.1 models -> damping 0.961 / 0.686 / 0.0714
    c = _parse(build_report(full))
    (table,) = [t for t in c.tables if t["class"] == "damping"]
    rows = table["rows"][1:]
    model, zetas = None, {}
    for r in rows:
        model = r[0] or model
        if "j" in r[1]:
            zetas.setdefault(model, set()).add(round(float(r[3]), 3))
    for name, _, _, zeta in TABLE_C1:
        assert zetas[name] == {round(zeta, 3)}


def _compare_tables(doc: str) -> list[list[list[str]]]:
    return [t["rows"] for t in _parse(doc).tables if t["class"] == "compare"]


def _cell(median: float, worst: float) -> str:
    return f"{median:.3g} ({worst:.3g})"


@pytest.mark.parametrize("drop_summary", [False, True])
def test_tables_5_4_and_5_5_show_median_and_worst_of_the_runs(full, stub_drawing,
                                                              drop_summary):
    val = full["validation"]
    if drop_summary:
        val["summary"] = None
    tables = _compare_tables(build_report(full))
    assert len(tables) == len(val["scenarios"])
    checks = {"step": {"Disturbance rejection time [s]": "rejection_time_s",
                       "Percentage overshoot [%]": "overshoot_percent"},
              "sine": {"Error amplitude [deg]": "error_amplitude"}}
    for rows, scen in zip(tables, val["scenarios"], strict=True):
        header = rows[0]
        assert header[1:] == [c["name"] for c in val["controllers"]]
        by_label = {r[0]: r[1:] for r in rows[1:]}
        for label, field in checks[scen["kind"]].items():
            for j, ctrl in enumerate(header[1:]):
                # reference: numpy median / max over the per-run metrics
                v = np.array([m[field] for m in val["metrics"]
                              if m["controller"] == ctrl and m["scenario"] == scen["name"]])
                expect = _cell(float(np.median(v)), float(v.max()))
                got = by_label[label][j]
                assert got == expect.replace("e+0", "e+0"), (label, ctrl)
        assert by_label["Diverged runs"] == ["0", "0"]


def _inject(art: dict) -> dict:
    m = art["models"]["models"][0]
    m["name"] = EVIL
    m["source"]["path"] = f"data/{EVIL}.csv"
    m["warnings"] = [EVIL]
    art["synthesis"]["vertices"][0]["label"] = EVIL
    art["synthesis"]["certification"]["checks"][0]["detail"] = EVIL
    art["validation"]["controllers"][0]["name"] = EVIL
    for row in art["validation"]["metrics"] + art["validation"]["summary"] + \
            art["validation"]["traces"]:
        if row["controller"] == "LMI":
            row["controller"] = EVIL
    art["validation"]["scenarios"][0]["name"] = EVIL
    for t in art["validation"]["traces"]:
        if t["scenario"] == "step":
            t["scenario"] = EVIL
    art["validation"]["assumptions"][0]["detail"] = EVIL
    art["gains"]["provenance"]["config"] = {"name": EVIL}
    art["gains"]["plant_basis"]["description"] = EVIL
    val = art["validation"]
    val["requirements"][0]["rule"] = EVIL
    val["requirements"][1]["requirement"] = EVIL
    val["derived"][EVIL] = {"value": EVIL, "rule": EVIL}
    val["verdict"]["RFL"]["failed"][0]["requirement"] = EVIL
    val["verdict"]["RFL"]["worst"]["plant"] = EVIL
    for key in ("robustness", "frequency", "z_poles"):
        val[key]["RFL"][0]["plant"] = EVIL
    val["plants"][0]["label"] = EVIL
    for row in val["traces"]:
        if row["plant"] == "no payload":
            row["plant"] = EVIL
    sweep = sweep_artifact()
    sweep["points"][0]["params"] = {EVIL: EVIL}
    sweep["points"][1]["status"] = EVIL
    art["sweep"] = sweep
    return art


def test_every_user_string_is_escaped(full):
    doc = build_report(_inject(full), title=EVIL, source=EVIL)
    assert "<script" not in doc.lower()
    escaped = "&lt;script&gt;alert(&quot;pwned&quot;)&lt;/script&gt;"
    # tables, figure titles / captions / legends (matplotlib's own escaping), warnings,
    # provenance, requirements, derived defaults, verdicts, margins, sweep
    assert doc.count(escaped) >= 20
    for section in ("verdict", "robustness", "validation", "tradeoff", "derived"):
        body = doc[doc.index(f'<section id="{section}">'):]
        body = body[: body.index("</section>")]
        assert escaped in body, section
    # inside the SVGs too: a legend entry carries the injected plant label
    svgs = re.findall(r"<svg .*?</svg>", doc, re.S)
    assert any(escaped in svg or "&lt;script&gt;" in svg for svg in svgs)
    c = _parse(doc)
    assert all(t != "script" for t, _ in c.tags)


@pytest.mark.parametrize(
    ("present", "missing_notes"),
    [
        (("models",), ("No synthesis.json or gains.json", "No gains.json",
                       "No validation.json")),
        (("models", "synthesis"), ("No gains.json", "No validation.json")),
        (("gains",), ("No models.json", "No synthesis.json in this run", "No validation.json")),
        (("validation",), ("No models.json", "No synthesis.json or gains.json")),
        (("sweep",), ("No models.json", "No validation.json", "No synthesis.json or gains.json",
                      "No derived defaults")),
        (("models", "synthesis", "gains", "validation"), ("No sweep.json",)),
    ],
)
def test_any_subset_of_artifacts_renders_with_notes_for_the_rest(full, stub_drawing, present,
                                                                 missing_notes):
    full["sweep"] = sweep_artifact()
    art = {k: (v if k in present else None) for k, v in full.items()}
    doc = build_report(art)
    for a, _ in SECTIONS:
        assert f'<section id="{a}">' in doc
    for note in missing_notes:
        assert note in doc
    ids = re.findall(r'<figure id="([^"]+)">', doc)
    assert ids == _expected_figure_ids({k: v for k, v in art.items() if v is not None})
    assert "<script" not in doc


def test_nulls_everywhere_still_render(full, stub_drawing):
    m = full["models"]["models"][1]
    for k in ("order_selection", "validation", "continuous", "bode", "trace", "residuals",
              "fit", "arx", "operating_point", "source", "warnings"):
        m[k] = None
    full["synthesis"].update(vertices=None, certification=None, observer=None, bounds=None,
                             region=None, K=None)
    val = full["validation"]
    val.update(traces=None, metrics=None, summary=None, plants=None,
               robustness={"RFL": val["robustness"]["RFL"]}, requirements=None, derived=None)
    val["frequency"]["RFL"] = None
    full["validation"]["z_poles"] = {"LMI": None}
    full["gains"]["rfl"]["observer"] = None
    full["sweep"] = {"points": [None, {"params": None}]}
    doc = build_report(full)
    assert "Order fixed by the user" in doc
    assert "no trace stored in models.json" in doc
    assert "validation.json holds no traces to plot" in doc
    assert "No robustness entries for LMI" in doc
    assert "No frequency responses for RFL" in doc
    assert "No closed-loop poles for LMI" in doc
    assert "validation.json holds no requirements" in doc
    assert "No derived defaults recorded" in doc
    assert doc.count("<figure") == doc.count("<svg")


def test_summary_badges_follow_the_artifacts(full, stub_drawing):
    doc = build_report(full)
    summary = doc[doc.index('<section id="summary">'):doc.index('<section id="verdict">')]
    status = full["synthesis"]["status"]
    assert f'class="badge {"ok" if status == "certified" else "bad"}">LMI synthesis {status}<' in summary
    assert ">2 warning(s)<" in summary
    # the verdict of issue 9: one badge per controller
    assert 'class="badge ok">verdict LMI: pass<' in summary
    assert 'class="badge bad">verdict RFL: FAIL<' in summary
    # a legacy verdict (diverged runs only) keeps the old badge
    full["synthesis"]["status"] = "certified"
    full["gains"]["lmi"]["status"] = "certified"  # gains.lmi.status is read first
    full["validation"]["verdict"] = {c: {"ok": True, "runs": 14, "diverged": 0}
                                     for c in ("LMI", "RFL")}
    full["validation"]["metrics"][3]["diverged"] = True
    doc = build_report(full)
    assert 'class="badge ok">LMI synthesis certified<' in doc
    assert 'class="badge bad">validation: 1 run(s) diverged<' in doc
    only_gains = {"gains": dict(full["gains"], lmi={"certified": False})}
    assert 'class="badge bad">LMI synthesis not certified<' in build_report(only_gains)
    assert 'class="badge na">LMI not run<' in build_report({"models": full["models"]})


def test_vertex_table_compares_certified_norms_with_the_bound(full, stub_drawing):
    syn = full["synthesis"]
    syn["vertices"][1]["hinf"] = syn["bounds"]["synthesis"]["hinf"] * 1.01  # above the bound
    c = _parse(build_report(full))
    (rows,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][0] == "vertex"]
    verdicts = [r[3] for r in rows[1:]]
    assert verdicts == ["pass", "FAIL", "pass"]


def test_bounds_are_named_for_what_they_bound_and_old_files_still_read(full, stub_drawing):
    doc = build_report(full)
    assert "H∞ bound, synthesis (state feedback on the polytope, normalized units)" in doc
    assert "H∞, deployed loop (input disturbance → output error, user units, worst vertex" in doc
    # a run written before the bounds were named: its flat bounds were the synthesis bounds
    flat = dict(full["synthesis"]["bounds"]["synthesis"])
    full["synthesis"]["bounds"] = dict(flat)
    full["gains"]["lmi"]["bounds"] = dict(flat)
    old = build_report(full)
    assert "H∞ bound, synthesis (state feedback on the polytope, normalized units)" in old
    assert "deployed loop (input disturbance" not in old
    c = _parse(old)
    (rows,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][0] == "vertex"]
    assert [r[3] for r in rows[1:]] == ["pass", "pass", "pass"]  # still checked against the bound


def test_render_report_writes_atomically_and_deterministically(run_dir):
    path = render_report(run_dir)
    assert path == run_dir / "report.html"
    first = path.read_text(encoding="utf-8")
    assert first.startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(
        [f"{k}.json" for k in ("models", "synthesis", "gains", "validation")] + ["report.html"])
    render_report(run_dir)
    assert path.read_text(encoding="utf-8") == first


def test_models_json_alone_as_after_designer_identify(tmp_path, stub_drawing):
    art = full_artifacts()
    run = write_run(tmp_path / "ident", {"models": art["models"]})
    doc = render_report(run).read_text(encoding="utf-8")
    assert "No validation.json in this run" in doc
    assert re.findall(r'<figure id="([^"]+)">', doc) == _expected_figure_ids(
        {"models": art["models"]})


def test_bad_run_folders_raise_config_error_and_keep_the_old_report(tmp_path, stub_drawing, full):
    with pytest.raises(ConfigError, match="no such folder"):
        render_report(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match="no artifacts to report.*models.json"):
        render_report(empty)
    run = write_run(tmp_path / "run", full)
    good = render_report(run).read_text(encoding="utf-8")
    (run / "validation.json").write_text('{"dt": 0.01,', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"validation\.json'?: not valid JSON"):
        render_report(run)
    (run / "gains.json").write_text(json.dumps([1, 2]), encoding="utf-8")
    (run / "validation.json").unlink()
    with pytest.raises(ConfigError, match=r"gains\.json'?: expected a JSON object.*list"):
        load_artifacts(run)
    assert (run / "report.html").read_text(encoding="utf-8") == good
    assert not [p for p in run.iterdir() if p.name.endswith(".tmp")]


def test_rfl_section_shows_the_design_beside_the_thesis_choice(full, stub_drawing):
    c = _parse(build_report(full))
    (rows,) = [t["rows"] for t in c.tables
               if t["rows"] and t["rows"][0][:1] == ["quantity"] and len(t["rows"][0]) == 3
               and t["rows"][0][2].startswith("thesis")]
    by = {r[0]: r[1:] for r in rows[1:]}
    # DESIGN.md: poles -8, -10, -12 -> k = [960, 296, 30]
    assert by["chain gains k (k1 … kr)"] == ["[960, 296, 30]", "[960, 296, 30]"]
    assert by["closed-loop chain poles"] == ["-8, -10, -12", "-8, -10, -12"]
    assert by["b0 source"][1] == full["validation"]["thesis_rfl"]["b0_source"]


def test_validation_verdict_per_controller_and_infinite_worst_case(full, stub_drawing):
    val = full["validation"]
    val["verdict"]["RFL"] = {"diverged": 2, "runs": 14, "ok": False}
    val["summary"][0]["settling_time_s"]["worst"] = "inf"
    doc = build_report(full)
    c = _parse(doc)
    (rows,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][-1] == "verdict"]
    assert [r[-1] for r in rows[1:]] == ["pass", "diverged"]  # RFL: a legacy verdict
    assert [r[3] for r in rows[1:]] == ["0", "2"]
    step = _compare_tables(doc)[0]
    lmi_col = step[0].index("LMI")
    assert step[1][lmi_col].endswith("(∞)")
    assert "did not settle" in doc


def test_provenance_lists_every_input_file_and_the_configuration(full, stub_drawing):
    doc = build_report(full)
    prov = doc[doc.index('<section id="provenance">'):]
    for r in full["gains"]["provenance"]["recordings"]:
        assert r["sha256"] in prov and r["validation"]["sha256"] in prov
    for key in full["gains"]["provenance"]["config"]:
        assert f"<td>{key}</td>" in prov


def test_title_and_folder_shown_for_a_staging_folder(tmp_path, stub_drawing, full):
    # the pipeline renders inside a hidden staging folder of the output folder
    out = tmp_path / "design-out"
    stage = write_run(out / ".designer-staging-x1", full)
    doc = render_report(stage).read_text(encoding="utf-8")
    assert "<title>Design report — fixture platform</title>" in doc
    assert f"Run folder: <code>{out.resolve()}</code>" in doc
    assert ".designer-staging" not in doc
    del full["gains"]["provenance"]["config"]["name"]
    run = write_run(tmp_path / "plain-run", full)
    assert "<title>Design report — plain-run</title>" in render_report(run).read_text("utf-8")


def _shipped_schemas() -> list[str]:
    import designer

    folder = Path(designer.__file__).parent / "schemas"
    return [k for k in ARTIFACT_FILES if (folder / f"{k}.schema.json").exists()]


def test_the_four_design_artifacts_ship_schemas():
    assert {"models", "synthesis", "gains", "validation"} <= set(_shipped_schemas())


@pytest.mark.parametrize("kind", _shipped_schemas())
def test_fixture_follows_the_shipped_artifact_schemas(full, kind):
    # the fixture is the report's contract with the pipeline: it must be a valid artifact
    from designer.artifacts import schema, validate

    doc = sweep_artifact() if kind == "sweep" else full[kind]
    version = schema(kind).get("properties", {}).get("schema_version", {}).get("const")
    if kind == "gains" and version == 2:  # SPEC.md decision C, once the writer ships it
        doc = gains_v2(full)
    validate(doc, kind, source=f"fixture {kind}.json")


def test_order_search_table_marks_the_selection_and_the_criterion_distance(full,
                                                                           stub_drawing):
    m = full["models"]["models"][0]
    osel = m["order_selection"]
    c = _parse(build_report({"models": {"models": [m]}}))
    tables = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][:2] == ["selected", "na"]]
    shown, every = tables  # the first rows, then all of them inside <details>
    assert len(shown) - 1 == 10 and len(every) - 1 == len(osel["candidates"])
    crit = osel["criterion"]
    ref = np.array([cand[crit] for cand in osel["candidates"]])
    assert every[0][6] == f"Δ{crit.upper()}"
    assert [float(r[6]) for r in every[1:]] == pytest.approx(ref - ref.min(), abs=0.051)
    marked = [r[1:4] for r in every[1:] if r[0] == "✓"]
    sel = osel["selected"]
    assert marked == [[str(sel["na"]), str(sel["nb"]), str(sel["nk"])]]


def _section(doc: str, anchor: str) -> str:
    body = doc[doc.index(f'<section id="{anchor}">'):]
    return body[: body.index("</section>")]


def test_headline_shows_the_worst_margins_of_every_plant(full, stub_drawing):
    # reference: the worst values recomputed here from validation.robustness
    doc = build_report(full)
    c = _parse(_section(doc, "summary"))
    (rows,) = [t["rows"] for t in c.tables if "headline" in t["class"]]
    head = rows[0]
    rob = full["validation"]["robustness"]
    for r in rows[1:]:
        entries = rob[r[0]]

        def num(x):
            return math.inf if x == "inf" else float(x)

        gm = min(entries, key=lambda e: abs(num(e["gain_margin_db"])))
        pm = min(entries, key=lambda e: num(e["phase_margin_deg"]))
        dm = min(entries, key=lambda e: num(e["disk_margin"]))
        ks = max(entries, key=lambda e: num(e["peak_KS"]))
        cells = dict(zip(head, r, strict=True))
        assert cells["GM [dB] (nearest 0 dB)"] == f"{num(gm['gain_margin_db']):.3g} {gm['plant']}"
        assert cells["PM [deg]"] == f"{pm['phase_margin_deg']:.3g} {pm['plant']}"
        assert cells["disk α"] == f"{dm['disk_margin']:.3g} {dm['plant']}"
        assert cells["max |KS|"] == f"{ks['peak_KS']:.3g} {ks['plant']}"
        verdict = full["validation"]["verdict"][r[0]]
        assert cells["verdict"].startswith("pass" if verdict["pass"] else "FAIL")
    # the same table as console text
    from reports import format_headline

    text = format_headline(full["validation"])
    assert text.splitlines()[0].split()[:2] == ["controller", "verdict"]
    assert "FAIL(3)" in text and "asymmetric" in text


def test_verdict_section_leads_with_the_worst_plant_then_vertices_then_medians(full,
                                                                             stub_drawing):
    doc = _section(build_report(full), "verdict")
    rfl = doc[doc.index("<h3>RFL"):]
    assert rfl.index("Worst plant:") < rfl.index("failed check(s)") < rfl.index(
        "every vertex") < doc.index("Medians over all plants") + len(doc) - len(rfl)
    c = _parse(rfl)
    failed = [t["rows"] for t in c.tables if "failed" in t["class"]][0]
    assert failed[1][2] == full["validation"]["verdict"]["RFL"]["worst"]["plant"]
    assert len(failed) - 1 == len(full["validation"]["verdict"]["RFL"]["failed"])
    vertex = [t["rows"] for t in c.tables if "vertex" in t["class"]]
    first = vertex[0]
    assert first[1][0].startswith("asymmetric worst")
    plants = {re.sub(r"( worst| interior)+$", "", r[0]) for r in first[1:]}
    vertices = {p["label"] for p in full["validation"]["plants"] if p["kind"] == "vertex"}
    assert vertices <= plants
    assert any(r[0].startswith("interior 2") for r in first[1:])  # it failed: shown
    # the rejection-time limit applies to the step table: header names it
    assert "settling time (≤ 2.5)" in first[0]  # the fixture's rejection_time_s, by its v2 name


def test_requirements_and_derived_defaults_are_listed_with_their_rules(full, stub_drawing):
    doc = build_report(full)
    c = _parse(_section(doc, "verdict"))
    (req,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][:2] ==
              ["scenario", "requirement"]]
    assert len(req) - 1 == len(full["validation"]["requirements"])
    rules = {r[-1] for r in req[1:]}
    assert {r["rule"] for r in full["validation"]["requirements"]} == rules
    assert any(r[2] == "≥ 0.3" for r in req[1:])  # a margin is a lower limit
    c = _parse(_section(doc, "derived"))
    (der,) = [t["rows"] for t in c.tables if "derived" in t["class"]]
    got = {r[0]: (r[1], r[2]) for r in der[1:]}
    for key, entry in full["validation"]["derived"].items():
        assert got[key][1] == entry["rule"]
    # a mapping of scenarios to requirements is read the same way
    full["validation"]["requirements"] = {"step": {"rejection_time_s": {"limit": 3.0,
                                                                        "rule": "r1"}},
                                          "*": {"saturated_fraction": 0.1}}
    c = _parse(_section(build_report(full), "verdict"))
    (req,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][:2] ==
              ["scenario", "requirement"]]
    assert [r[0] for r in req[1:]] == ["step", "every scenario"]


def test_robustness_section_has_a_table_and_three_figures_per_controller(full, stub_drawing):
    doc = build_report(full)
    sec = _section(doc, "robustness")
    c = _parse(sec)
    tables = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][:2] == ["plant", "kind"]]
    assert len(tables) == 2
    for rows, ctrl in zip(tables, ("LMI", "RFL"), strict=True):
        entries = full["validation"]["robustness"][ctrl]
        assert [r[0] for r in rows[1:]] == [e["plant"] for e in entries]
        assert rows[-1][1] == "interior"
        for r, e in zip(rows[1:], entries, strict=True):
            # reference: the disk margin's gain range (1 - a/2)/(1 + a/2) .. inverse
            a = e["disk_margin"]
            if a < 2:
                assert f"gain ×[{(1 - a / 2) / (1 + a / 2):.3g}," in r[5]
    for j in range(2):
        for k in (f"loop-{j}", f"sens-{j}", f"nyquist-{j}"):
            assert f'<figure id="{k}">' in sec


def test_gains_v2_sections(full, stub_drawing):
    # SPEC.md decision C: units, operating point, stages, certificate, deployed matrices
    full["gains"] = gains_v2(full)
    doc = build_report(full)
    summary = _section(doc, "summary")
    assert "operating point u0 = 0.01, y0 = -0.2 (mean of the recordings)" in summary
    assert "sensor range [-40, 40] deg" in summary
    lmi = _section(doc, "lmi")
    assert "What was certified, stage by stage" in lmi
    assert "common quadratic Lyapunov function" in lmi
    assert "Deployed controller (runtime form" in lmi and "anti-windup conditional" in lmi
    assert "discrete (controller dt 0.01 s" in lmi
    assert "sha256" in _section(doc, "provenance")


def test_a_folder_holding_only_a_sweep_renders(tmp_path, stub_drawing):
    run = write_run(tmp_path / "sweep", {"sweep": sweep_artifact()})
    doc = render_report(run).read_text(encoding="utf-8")
    assert re.findall(r'<figure id="([^"]+)">', doc) == ["pareto"]
    sec = _section(doc, "tradeoff")
    c = _parse(sec)
    (rows,) = [t["rows"] for t in c.tables if "sweep" in t["class"]]
    assert len(rows) - 1 == len(sweep_artifact()["points"])
    assert rows[-1][3] == "infeasible" and rows[-1][4] == "—"
    for a, _ in SECTIONS:
        assert f'<section id="{a}">' in doc


def test_units_come_from_the_configuration_never_invented(full):
    doc = build_report(full)
    assert "u [V]" in doc and "y [deg]" in doc
    del full["gains"]["provenance"]["config"]["units.input"]
    del full["gains"]["provenance"]["config"]["units.output"]
    # every other place a unit may be stored (reports.data.units) removed as well
    for doc_ in (full["gains"], full["validation"], full["models"]):
        doc_.pop("units", None)
    full["gains"].get("plant_basis", {}).pop("units", None)
    doc = build_report(full)
    assert "[deg]" not in _section(doc, "validation") and "u [V]" not in doc


def test_a_legacy_verdict_is_not_shown_as_a_pass(full, stub_drawing):
    # issue 9: {ok, runs, diverged} only says that no run diverged
    full["validation"]["verdict"] = {"LMI": {"ok": True, "runs": 14, "diverged": 0},
                                     "RFL": {"ok": False, "runs": 14, "diverged": 3}}
    doc = build_report(full)
    c = _parse(_section(doc, "summary"))
    (rows,) = [t["rows"] for t in c.tables if "headline" in t["class"]]
    assert [r[1] for r in rows[1:]] == ["bounded", "diverged"]
    verdict = _section(doc, "verdict")
    assert '<h3>LMI <span class="badge na">bounded</span></h3>' in verdict
    assert "No run diverged (no performance requirement was checked)" in verdict
    from reports import format_headline

    assert "bounded" in format_headline(full["validation"]).splitlines()[1]
