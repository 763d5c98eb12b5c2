"""Render the fixture report in headless Chromium: no console error, every figure, screenshots.

Skipped, with the reason, when Chromium is not installed (Debian package ``chromium``).
Screenshots are saved in ``test-artifacts/`` at the repository root: the top of the page
(``report-fixture.png``) and one image per section (``report-<section>.png``), cut from one
full-height screenshot at the section boundaries the page itself reports.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

from reports.html import SECTIONS, render_report

from .fixtures import full_artifacts, sweep_artifact, write_run
from .test_html import _expected_figure_ids

CHROMIUM = next((p for p in (os.environ.get("CHROMIUM"), shutil.which("chromium"),
                             "/usr/bin/chromium", shutil.which("chromium-browser"))
                 if p and Path(p).exists()), None)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless Chromium not installed (apt-get install chromium, or set CHROMIUM=path)")

REPO = Path(__file__).resolve().parents[2]
ARTIFACT_DIR = REPO / "test-artifacts"
TIMEOUT_S = 90
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: injected into a copy of the report: record every error, resource load and figure
PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(
  'error: ' + (e.message || (e.target && (e.target.outerHTML || '').slice(0, 80)))), true);
window.addEventListener('securitypolicyviolation', e => window.__errors.push(
  'csp: ' + e.violatedDirective));
for (const k of ['error', 'warn']) {
  const orig = console[k];
  console[k] = (...a) => { window.__errors.push(k + ': ' + a.join(' ')); orig(...a); };
}
window.addEventListener('load', () => {
  const svgs = [...document.querySelectorAll('figure > svg')];
  const probe = {
    errors: window.__errors,
    resources: performance.getEntriesByType('resource').map(r => r.name),
    figures: [...document.querySelectorAll('figure')].map(f => f.id),
    svgs: svgs.length,
    drawn: svgs.filter(s => { const b = s.getBoundingClientRect();
                              return b.width > 100 && b.height > 100; }).length,
    sections: [...document.querySelectorAll('section')].map(s => s.id),
    boxes: [...document.querySelectorAll('section')].map(s => {
      const b = s.getBoundingClientRect();
      return [s.id, Math.floor(b.top + window.scrollY), Math.ceil(b.height)]; }),
    height: Math.ceil(document.documentElement.scrollHeight),
  };
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify(probe);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(tmp_path: Path, url: str, *extra: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
           *extra, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S,
                          check=False)


@contextlib.contextmanager
def _serve(folder: Path):
    """Serve ``folder`` on 127.0.0.1; yield (base url, list of requested paths)."""
    requested: list[str] = []

    class Handler(http.server.SimpleHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server API)
            requested.append(self.path)
            super().do_GET()

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", requested
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def _probe(stdout: str) -> dict:
    m = re.search(r'<pre id="probe">(.*?)</pre>', stdout, re.S)
    assert m, "probe did not run (no <pre id=probe> in the dumped DOM)"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&lt;", "<")
                      .replace("&gt;", ">").replace("&amp;", "&"))


def _console_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("chromium")
    art = {**full_artifacts(), "sweep": sweep_artifact()}
    run = write_run(tmp / "run", art)
    return tmp, render_report(run, workers=1), _expected_figure_ids(art)


def _probe_run(tmp: Path, report: Path) -> tuple[dict, list[str], subprocess.CompletedProcess]:
    # the report's CSP forbids scripts; the probe copy drops it to run the instrumentation
    text = report.read_text(encoding="utf-8")
    text, n_csp = re.subn(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", text)
    assert n_csp == 1
    probe_copy = report.with_name("report-probe.html")
    probe_copy.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    # served over local HTTP so that the server sees every request the page makes
    with _serve(report.parent) as (base, requested):
        res = _chromium(tmp, f"{base}/{probe_copy.name}", "--dump-dom",
                        "--window-size=1200,3000")
    assert res.returncode == 0, res.stderr[-2000:]
    return _probe(res.stdout), [p for p in requested if p != "/favicon.ico"], res


def test_report_loads_without_console_errors_and_with_every_figure(rendered):
    tmp, report, expected = rendered
    res = _chromium(tmp, report.as_uri(), "--dump-dom")
    assert res.returncode == 0, res.stderr[-2000:]
    # the report has no script: any console line (error, CSP violation) is a failure
    assert _console_lines(res.stderr) == []
    dom = res.stdout
    assert re.findall(r'<figure id="([^"]+)">', dom) == expected
    assert dom.count("<svg") == len(expected)


def test_probe_sees_no_error_no_resource_load_and_drawn_figures(rendered):
    tmp, report, expected = rendered
    probe, requested, res = _probe_run(tmp, report)
    assert requested == ["/report-probe.html"]
    assert probe["errors"] == []
    assert probe["resources"] == []  # nothing fetched: no network, no file, no font
    assert probe["figures"] == expected
    assert probe["svgs"] == probe["drawn"] == len(expected)
    assert probe["sections"] == [a for a, _ in SECTIONS]
    assert _console_lines(res.stderr) == []


def test_screenshot_is_saved_as_a_test_artifact(rendered):
    tmp, report, _ = rendered
    ARTIFACT_DIR.mkdir(exist_ok=True)
    shot = ARTIFACT_DIR / "report-fixture.png"
    shot.unlink(missing_ok=True)
    res = _chromium(tmp, report.as_uri(), f"--screenshot={shot}", "--window-size=1200,3000",
                    "--hide-scrollbars")
    assert res.returncode == 0, res.stderr[-2000:]
    assert _console_lines(res.stderr) == []
    data = shot.read_bytes()
    assert data[:8] == PNG_MAGIC
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1200, 3000)


#: longest full-page screenshot taken (px); the fixture report is about 30 000 px tall
MAX_SHOT = 60000


def test_every_section_is_screenshotted_as_a_test_artifact(rendered):
    from PIL import Image  # matplotlib depends on Pillow

    tmp, report, _ = rendered
    probe, _, _ = _probe_run(tmp, report)
    height = min(probe["height"], MAX_SHOT)
    full = tmp / "full.png"
    res = _chromium(tmp, report.as_uri(), f"--screenshot={full}",
                    f"--window-size=1200,{height}", "--hide-scrollbars")
    assert res.returncode == 0, res.stderr[-2000:]
    assert _console_lines(res.stderr) == []
    ARTIFACT_DIR.mkdir(exist_ok=True)
    with Image.open(full) as im:
        assert im.size == (1200, height)
        for sid, top, h in probe["boxes"]:
            assert h > 40, sid
            shot = ARTIFACT_DIR / f"report-{sid}.png"
            im.crop((0, max(0, top - 8), 1200, min(height, top + h + 8))).save(shot)
            with Image.open(shot) as part:
                # something is drawn: not a blank page
                lo, hi = part.convert("L").getextrema()
                assert lo < 100 and hi > 200, sid
    assert {p.name for p in ARTIFACT_DIR.glob("report-*.png")} >= {
        f"report-{a}.png" for a, _ in SECTIONS}


def test_the_checks_catch_a_broken_page(tmp_path):
    # control experiment: the same instrumentation flags a script error, a failed fetch and
    # a console message, so the zero counts above are not vacuous
    page = tmp_path / "broken.html"
    page.write_text("<!DOCTYPE html><html><head>" + PROBE + '<link rel="stylesheet" '
                    'href="exists.css"></head><body><img src="missing.png"><script>'
                    'console.error("boom"); undefinedFn();</script></body></html>',
                    encoding="utf-8")
    (tmp_path / "exists.css").write_text("body { color: #333 }", encoding="utf-8")
    with _serve(tmp_path) as (base, requested):
        res = _chromium(tmp_path, f"{base}/broken.html", "--dump-dom")
    probe = _probe(res.stdout)
    assert any("boom" in e for e in probe["errors"])
    assert any("undefinedFn" in e for e in probe["errors"])
    assert any("missing.png" in e for e in probe["errors"])
    assert {"/exists.css", "/missing.png"} <= set(requested)
    assert any(r.endswith("/exists.css") for r in probe["resources"])
    assert len(_console_lines(res.stderr)) >= 2
