"""The HTML report: sections, self-containment, escaping, subsets, tables, errors."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from identification.errors import ConfigError
from reports.html import ARTIFACT_FILES, SECTIONS, build_report, load_artifacts, render_report

from .fixtures import TABLE_C1, full_artifacts, write_run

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
    ids = []
    models = (art.get("models") or {}).get("models", [])
    ids += [f"recording-{i}" for i in range(len(models))]
    for i, m in enumerate(models):
        ids += [f"resid-{i}", f"fit-{i}"]
        if m.get("validation"):
            ids += [f"validation-recording-{i}", f"valfit-{i}", f"vresid-{i}"]
    ids += [f"pz-{i}" for i in range(len(models))]
    if models:
        ids.append("bode")
    if art.get("synthesis"):
        ids += ["lmi-region", "lmi-observer"]
    if art.get("validation"):
        ids += [f"validation-{i}" for i in range(len(art["validation"]["scenarios"]))]
    return ids


def test_full_report_has_every_section_in_order_and_every_figure(full):
    doc = build_report(full)
    positions = [doc.index(f'<section id="{a}">') for a, _ in SECTIONS]
    assert positions == sorted(positions)
    ids = re.findall(r'<figure id="([^"]+)">', doc)
    assert ids == _expected_figure_ids(full)
    assert len(ids) == 26
    assert doc.count("<svg") == len(ids)


def test_report_is_self_contained(full):
    doc = build_report(full)
    assert len(doc.encode()) < MAX_BYTES
    c = _parse(doc)
    tags = {t for t, _ in c.tags}
    assert not tags & {"script", "link", "img", "iframe", "object", "embed", "image", "use"}
    for tag, attrs in c.tags:
        assert "src" not in attrs, tag
        for k in ("href", "xlink:href"):
            if k in attrs:
                assert attrs[k].startswith("#"), (tag, attrs[k])
    # CSS / SVG references must stay inside the document
    assert re.findall(r"url\((?!#)", doc) == []
    assert "@import" not in doc and "http://" not in doc and "https://" not in doc


def test_damping_table_reproduces_the_thesis_damping_ratios(full):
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
def test_tables_5_4_and_5_5_show_median_and_worst_of_the_runs(full, drop_summary):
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
    return art


def test_every_user_string_is_escaped(full):
    doc = build_report(_inject(full), title=EVIL, source=EVIL)
    assert "<script" not in doc.lower()
    escaped = "&lt;script&gt;alert(&quot;pwned&quot;)&lt;/script&gt;"
    # name in tables, figure titles/captions/legends, warnings, provenance, validation
    assert doc.count(escaped) >= 10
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
    ],
)
def test_any_subset_of_artifacts_renders_with_notes_for_the_rest(full, present, missing_notes):
    art = {k: (v if k in present else None) for k, v in full.items()}
    doc = build_report(art)
    for a, _ in SECTIONS:
        assert f'<section id="{a}">' in doc
    for note in missing_notes:
        assert note in doc
    ids = re.findall(r'<figure id="([^"]+)">', doc)
    assert ids == _expected_figure_ids({k: v for k, v in art.items() if v is not None})
    assert "<script" not in doc


def test_nulls_everywhere_still_render(full):
    m = full["models"]["models"][1]
    for k in ("order_selection", "validation", "continuous", "bode", "trace", "residuals",
              "fit", "arx", "operating_point", "source", "warnings"):
        m[k] = None
    full["synthesis"].update(vertices=None, certification=None, observer=None, bounds=None,
                             region=None, K=None)
    full["validation"].update(traces=None, metrics=None, summary=None, plants=None)
    full["gains"]["rfl"]["observer"] = None
    doc = build_report(full)
    assert "Order fixed by the user" in doc
    assert "no trace stored in models.json" in doc
    assert "validation.json holds no traces to plot" in doc
    assert doc.count("<figure") == doc.count("<svg")


def test_summary_badges_follow_the_artifacts(full):
    doc = build_report(full)
    summary = doc[doc.index('<section id="summary">'):doc.index('<section id="recordings">')]
    status = full["synthesis"]["status"]
    assert f'class="badge {"ok" if status == "certified" else "bad"}">LMI {status}<' in summary
    assert ">2 warning(s)<" in summary
    full["synthesis"]["status"] = "certified"
    full["validation"]["metrics"][3]["diverged"] = True
    doc = build_report(full)
    assert 'class="badge ok">LMI certified<' in doc
    assert 'class="badge bad">validation: 1 run(s) diverged<' in doc
    only_gains = {"gains": dict(full["gains"], lmi={"certified": False})}
    assert 'class="badge bad">LMI not certified<' in build_report(only_gains)
    assert 'class="badge na">LMI not run<' in build_report({"models": full["models"]})


def test_vertex_table_compares_certified_norms_with_the_bound(full):
    syn = full["synthesis"]
    syn["vertices"][1]["hinf"] = syn["bounds"]["hinf"] * 1.01  # above the bound
    c = _parse(build_report(full))
    (rows,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][0] == "vertex"]
    verdicts = [r[3] for r in rows[1:]]
    assert verdicts == ["pass", "FAIL", "pass"]


def test_render_report_writes_atomically_and_deterministically(run_dir):
    path = render_report(run_dir)
    assert path == run_dir / "report.html"
    first = path.read_text(encoding="utf-8")
    assert first.startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(
        [*ARTIFACT_FILES.values(), "report.html"])
    render_report(run_dir)
    assert path.read_text(encoding="utf-8") == first


def test_models_json_alone_as_after_designer_identify(tmp_path):
    art = full_artifacts()
    run = write_run(tmp_path / "ident", {"models": art["models"]})
    doc = render_report(run).read_text(encoding="utf-8")
    assert "No validation.json in this run" in doc
    assert re.findall(r'<figure id="([^"]+)">', doc) == _expected_figure_ids(
        {"models": art["models"]})


def test_bad_run_folders_raise_config_error_and_keep_the_old_report(tmp_path, full):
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


def test_rfl_section_shows_the_design_beside_the_thesis_choice(full):
    c = _parse(build_report(full))
    (rows,) = [t["rows"] for t in c.tables
               if t["rows"] and t["rows"][0][:1] == ["quantity"] and len(t["rows"][0]) == 3
               and t["rows"][0][2].startswith("thesis")]
    by = {r[0]: r[1:] for r in rows[1:]}
    # DESIGN.md: poles -8, -10, -12 -> k = [960, 296, 30]
    assert by["chain gains k (k1 … kr)"] == ["[960, 296, 30]", "[960, 296, 30]"]
    assert by["closed-loop chain poles"] == ["-8, -10, -12", "-8, -10, -12"]
    assert by["b0 source"][1] == full["validation"]["thesis_rfl"]["b0_source"]


def test_validation_verdict_per_controller_and_infinite_worst_case(full):
    val = full["validation"]
    val["verdict"]["RFL"] = {"diverged": 2, "runs": 14, "ok": False}
    val["summary"][0]["rejection_time_s"]["worst"] = "inf"
    doc = build_report(full)
    c = _parse(doc)
    (rows,) = [t["rows"] for t in c.tables if t["rows"] and t["rows"][0][-1] == "verdict"]
    assert [r[-1] for r in rows[1:]] == ["pass", "FAIL"]
    assert [r[3] for r in rows[1:]] == ["0", "2"]
    step = _compare_tables(doc)[0]
    lmi_col = step[0].index("LMI")
    assert step[1][lmi_col].endswith("(∞)")
    assert "did not settle" in doc


def test_provenance_lists_every_input_file_and_the_configuration(full):
    doc = build_report(full)
    prov = doc[doc.index('<section id="provenance">'):]
    for r in full["gains"]["provenance"]["recordings"]:
        assert r["sha256"] in prov and r["validation"]["sha256"] in prov
    for key in full["gains"]["provenance"]["config"]:
        assert f"<td>{key}</td>" in prov


def test_title_and_folder_shown_for_a_staging_folder(tmp_path, full):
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


@pytest.mark.parametrize("kind", list(ARTIFACT_FILES))
def test_fixture_follows_the_shipped_artifact_schemas(full, kind):
    # the fixture is the report's contract with the pipeline: it must be a valid artifact
    from designer.artifacts import validate

    validate(full[kind], kind, source=f"fixture {kind}.json")  # every kind ships a schema


def test_order_search_table_marks_the_selection_and_the_criterion_distance(full):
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
