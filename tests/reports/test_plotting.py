"""Matplotlib as the report uses it: deterministic, inline-safe SVG, no global state, a pool
that draws exactly what the caller would."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from reports import figures as F
from reports import plotting

from .fixtures import full_artifacts, sweep_artifact

REPO = Path(__file__).resolve().parents[2]

#: draws one figure of the fixture in a fresh interpreter and prints its SVG
CHILD = r"""
import sys
sys.path.insert(0, sys.argv[1])
from tests.reports.fixtures import full_artifacts
from reports import figures as F
fig = F.response_figures(full_artifacts()["validation"])[0]
sys.stdout.write(fig.svg)
"""


def _figures() -> list[F.Figure]:
    art = full_artifacts()
    val = art["validation"]
    models = art["models"]["models"]
    figs = [F.recording_figure(models[0]), F.fit_figure(models[2], index=2),
            F.model_data_figure(models[1], index=1), F.region_figure(art["synthesis"]),
            F.pareto_figure(sweep_artifact(), gains=art["gains"])]
    figs += F.response_figures(val)[:2]
    figs.append(F.nyquist_figure("LMI", 0, val["frequency"]["LMI"], val["robustness"]["LMI"],
                                 val["z_poles"]["LMI"], kinds={}, vcol={},
                                 regions=[(art["synthesis"]["region"], F.REGION, "r")],
                                 dt=0.01))
    return figs


def test_the_same_input_gives_byte_identical_svg_in_a_fresh_interpreter():
    fig = F.response_figures(full_artifacts()["validation"])[0]
    here = fig.svg
    plotting.clear_cache()
    again = fig.svg  # drawn again in this process
    other = subprocess.run([sys.executable, "-c", CHILD, str(REPO)], capture_output=True,
                           text=True, check=True).stdout
    assert here == again == other
    assert "<dc:date>" not in here and "<metadata>" not in here


def test_every_figure_is_inline_safe():
    for fig in _figures():
        svg = fig.svg
        plotting.check_inline_svg(svg)
        assert svg.startswith('<svg class="mpl" ')
        assert "xmlns" not in svg and "xlink:" not in svg and "<style" not in svg
        # every reference points at an id of the same figure
        ids = set(re.findall(r' id="([^"]+)"', svg))
        assert all(i.startswith(f"{fig.key}--") for i in ids if i != fig.key)
        for ref in re.findall(r'(?:href="#|url\(#)([^")]+)', svg):
            assert ref in ids
        # geometry is finite and rounded
        assert not re.search(r'="[^"]*(?:nan|inf)[^"]*"', svg)
        assert not re.search(r'\d\.\d{3,}[ "]', svg.split("<text", 1)[0])


@pytest.mark.parametrize("bad", [
    '<svg><script>alert(1)</script></svg>',
    '<svg><image href="data:image/png;base64,AAAA"/></svg>',
    '<svg><use href="http://example.org/x.svg#a"/></svg>',
    '<svg><path onload="x()" d="M 0 0"/></svg>',
    '<svg><g style="fill: url(http://x/y)"/></svg>',
    '<svg><foreignObject><div/></foreignObject></svg>',
])
def test_the_svg_check_refuses_scripts_and_outside_references(bad):
    with pytest.raises(ValueError, match="figure SVG holds"):
        plotting.check_inline_svg(bad)


def test_rendering_leaves_the_users_matplotlib_alone():
    import matplotlib

    def params():  # read without resolving the "auto" backend (reading it would)
        return {k: matplotlib.rcParams._get(k) for k in matplotlib.rcParams.keys()}

    had_pyplot = "matplotlib.pyplot" in sys.modules
    before_backend = matplotlib.rcParams._get_backend_or_none()
    before = params()
    plotting.clear_cache()
    for fig in _figures()[:3]:
        assert fig.svg
    assert matplotlib.rcParams._get_backend_or_none() == before_backend
    assert params() == before
    if not had_pyplot:  # pyplot (and its backend machinery) is never imported
        assert "matplotlib.pyplot" not in sys.modules


def test_the_pool_draws_what_the_process_draws():
    figs = _figures()
    plotting.clear_cache()
    serial = [f.svg for f in figs]
    plotting.clear_cache()
    with plotting.FigurePool(2) as pool:
        errors = plotting.render_all(((f.draw, f.spec) for f in figs), pool=pool)
    assert errors == {}
    assert [f.svg for f in figs] == serial  # served from the cache the pool filled


def test_a_figure_that_cannot_be_drawn_is_reported_not_raised(monkeypatch):
    fig = F.Figure("bad", "t", "c", {"panels": [{"items": [{"type": "nonsense"}]}]})
    errors = plotting.render_all([(fig.draw, fig.spec)], workers=1)
    (msg,) = errors.values()
    assert "unknown figure item type 'nonsense'" in msg
    from identification.errors import DesignerWarning
    from reports.html import _Figures

    figs = _Figures()
    with pytest.warns(DesignerWarning, match="could not be drawn"):
        html = figs.fill(figs.add(fig), workers=1)
    assert "could not be drawn" in html and "<svg" not in html


def test_cache_key_follows_the_input():
    spec = {"panels": [{"items": [{"type": "line", "x": [0, 1], "y": [0, 1]}]}]}
    same = json.loads(json.dumps(spec))
    other = json.loads(json.dumps(spec))
    other["panels"][0]["items"][0]["y"] = [0, 2]
    assert plotting.digest("panels", spec) == plotting.digest("panels", same)
    assert plotting.digest("panels", spec) != plotting.digest("panels", other)
    assert plotting.digest("panels", spec) != plotting.digest("other", spec)


def test_warnings_of_the_drawing_reach_the_user_as_designer_warnings(monkeypatch):
    import warnings

    from identification.errors import DesignerWarning
    from reports import draw

    def noisy(spec):
        warnings.warn("something doubtful", UserWarning, stacklevel=1)
        return draw.panels(spec)

    monkeypatch.setattr(draw, "noisy", noisy, raising=False)
    monkeypatch.setattr(draw, "__all__", [*draw.__all__, "noisy"])
    spec = {"panels": [{"items": [{"type": "line", "x": [0, 1], "y": [0, 1]}]}]}
    with pytest.warns(DesignerWarning, match="report figure 'k': UserWarning: something"):
        plotting.render_svg("noisy", spec, "k")


def test_a_script_without_a_main_guard_runs_once_with_the_pool(tmp_path):
    # forkserver workers would re-run the caller's __main__; the pool hides it while they
    # start, so a user's plain script is not executed again in every worker
    from .fixtures import write_run

    run = write_run(tmp_path / "run", {**full_artifacts(), "sweep": sweep_artifact()})
    script = tmp_path / "user_script.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(REPO)!r})\n"
        "print('body', flush=True)\n"
        "from reports import render_report, plotting\n"
        f"render_report({str(run)!r}, workers=2)\n"
        "print('workers', len(plotting.LAST_RENDER['cpu_s']), plotting.LAST_RENDER['parallel'])\n",
        encoding="utf-8")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         check=True, env={"PATH": "/usr/bin:/bin", "REPORT_WORKERS": "2"})
    lines = out.stdout.splitlines()
    assert lines.count("body") == 1
    assert lines[-1] == "workers 2 True"
    assert "<figure id=" in (run / "report.html").read_text(encoding="utf-8")
