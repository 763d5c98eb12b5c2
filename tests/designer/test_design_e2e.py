"""End-to-end ``designer design`` on the bundled example, and its failure modes."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from designer.artifacts import read_artifact
from designer.cli import main
from designer.runtime import Controller
from designer.simulation.closed_loop import simulate_lti_batch
from identification.errors import ConfigError
from tests.conftest import PLATFORM_DATA, REPO

REPLAY_TOL = 1e-12
EXAMPLE = REPO / "designer" / "examples" / "stabilized_platform"


@pytest.fixture(scope="module")
def design_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("design")
    code = main(["design", "--out", str(out), "--quiet"])
    return out, code


def test_exit_zero_and_every_artifact_valid(design_dir):
    out, code = design_dir
    assert code == 0
    for kind in ("models", "synthesis", "gains", "validation"):
        doc = read_artifact(out / f"{kind}.json", kind)  # validates against the shipped schema
        assert doc["schema_version"] == (2 if kind == "gains" else 1)
    assert sorted(p.name for p in out.iterdir()) == sorted(  # + the run marker (designer.rundir)
        ["models.json", "synthesis.json", "gains.json", "validation.json", "report.html",
         ".designer-run.json"]
    )


def test_lmi_certified_and_gains_key_paths(design_dir):
    out, _ = design_dir
    g = json.loads((out / "gains.json").read_text())
    assert g["lmi"]["status"] == "certified"
    assert np.array(g["lmi"]["design"]["K"]).shape == (1, 3)
    assert np.array(g["lmi"]["design"]["L"]).shape == (3, 1)
    assert g["rfl"]["relative_degree"] in (1, 2, 3) and g["rfl"]["b0"] != 0
    assert len(g["rfl"]["k"]) == g["rfl"]["relative_degree"]
    assert "controllable canonical" in g["plant_basis"]["description"]
    recs = {Path(r["path"]).name: r["sha256"] for r in g["provenance"]["recordings"]}
    import hashlib

    for name, sha in recs.items():
        assert hashlib.sha256((EXAMPLE / name).read_bytes()).hexdigest() == sha
    syn = json.loads((out / "synthesis.json").read_text())
    assert syn["status"] == "certified" and syn["observer"]["status"] == "certified"


def test_validation_covers_vertices_interior_points_and_three_controllers(design_dir):
    out, _ = design_dir
    v = json.loads((out / "validation.json").read_text())
    kinds = [p["kind"] for p in v["plants"]]
    assert kinds.count("vertex") == 3 and kinds.count("interior") >= 100
    assert {c["name"] for c in v["controllers"]} == {"lmi", "rfl", "rfl_thesis"}
    assert {s["name"] for s in v["scenarios"]} == {"step_disturbance", "sine_disturbance"}
    sine = next(s for s in v["scenarios"] if s["kind"] == "sine")
    assert sine["amplitude_deg"] == 5.0 and sine["frequency_hz"] == 0.055  # thesis section 5.7.3
    assert len(v["metrics"]) == 3 * 2 * len(v["plants"])
    # the design's own RFL holds every plant; the thesis's r = 3 chain is reported whatever it does
    rfl = [s for s in v["summary"] if s["controller"] == "rfl"]
    assert all(s["diverged_count"] == 0 for s in rfl)
    sine_rfl = next(s for s in rfl if s["scenario"] == "sine_disturbance")
    assert sine_rfl["error_amplitude"]["median"] < 0.1 * 5.0
    assert any(a["check"] == "minimum phase" for a in v["assumptions"])


def test_report_self_contained(design_dir):
    out, _ = design_dir
    html = (out / "report.html").read_text()
    assert (out / "report.html").stat().st_size < 5 * 2**20
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)  # no network resource
    assert "<script src" not in html and "<link" not in html
    for section in (
        "Recordings",
        "Identification",
        "Models",
        "Polytope",
        "Robust",
        "Validation",
        "Provenance",
    ):
        assert section in html


def test_runtime_replay_of_the_deployed_file(design_dir):
    # The compiled simulator and the pure-numpy runtime loaded from gains.json must be the
    # same controller: replaying the measured outputs reproduces the control sequence.
    out, _ = design_dir
    g = json.loads((out / "gains.json").read_text())
    v = json.loads((out / "validation.json").read_text())
    model = g["lmi"]["design"]["observer_model"]  # any plant will do; take the polytope centre
    A, B, C, D = (np.array(model[k]) for k in "ABCD")
    t = np.arange(0, 5.0, g["dt"])
    d = np.where(t > 0.5, 2.0, 0.0)
    for kind in ("lmi", "rfl"):
        resp = simulate_lti_batch(
            (A[None], B[None], C[None], D[None]),
            g,
            kind=kind,
            t_final=5.0,
            output_disturbance=d,
            noise_std=0.01,
            seed=3,
        )
        ctrl = Controller.from_json(out / "gains.json", kind=kind)
        u = np.array([ctrl.step(y) for y in resp.y_meas[0]])
        assert_allclose(u, resp.u[0], rtol=0, atol=REPLAY_TOL)
    assert v["dt"] == g["dt"]


def test_report_command_rerenders(design_dir, capsys):
    out, _ = design_dir
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0
    assert (out / "report.html").is_file()


def _write_config(tmp_path, text):
    for f in PLATFORM_DATA.glob("*.csv"):
        shutil.copy(f, tmp_path / f.name)
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    return cfg


BASE = """
[[recordings]]
path = "symmetric.csv"
[[recordings]]
path = "no_payload.csv"
[identification]
na = 3
nb = 2
nk = 0
[validation]
interior_points = 5
"""


def test_infeasible_region_exit_1_one_line_with_suggestion(tmp_path, capsys):
    cfg = _write_config(tmp_path, BASE + "[lmi.region]\nalpha = 500.0\ndisk_radius = 200.0\n")
    out = tmp_path / "out"
    code = main(["design", str(cfg), "--out", str(out), "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert code == 1
    fail = [ln for ln in err.splitlines() if "design failed" in ln]
    assert len(fail) == 1 and "infeasible" in fail[0]
    g = json.loads((out / "gains.json").read_text())
    assert g["lmi"]["status"] == "infeasible"  # written, and honestly marked
    with pytest.raises(ConfigError, match=r"lmi\.status"):  # and the runtime refuses it
        Controller.from_json(out / "gains.json", kind="lmi")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BASE + "[lmi.region]\nalpha = 'ten'\n", "key 'lmi.region.alpha': expected a number"),
        (BASE + "[lmi.regoin]\nalpha = 1.0\n", "unknown section 'lmi.regoin'"),
        (BASE + "[controller]\ndt = -0.01\n", "key 'controller.dt': expected a number >0"),
        (BASE + "[rfl]\nlipshitz = 3.0\n", "unknown key 'rfl.lipshitz'"),
        ("[[recordings]]\npath = 'missing.csv'\n", "missing.csv"),
        ("name = 'x'\n", "key 'recordings'"),
        ("[[recordings]\n", "not valid TOML"),
    ],
)
def test_bad_config_exit_2_one_line_nothing_written(tmp_path, capsys, text, expected):
    cfg = _write_config(tmp_path, text)
    out = tmp_path / "out"
    code = main(["design", str(cfg), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and expected in err[0], err
    assert not out.exists() or not any(out.iterdir())


def test_failed_design_keeps_previous_artifacts(tmp_path, capsys):
    cfg = _write_config(tmp_path, BASE)
    out = tmp_path / "out"
    assert main(["design", str(cfg), "--out", str(out), "--quiet", "--no-report"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (tmp_path / "symmetric.csv").write_text("time,u,y\n")
    assert main(["design", str(cfg), "--out", str(out), "--quiet"]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_packaged_example_equals_repo_data():
    # the repo's data/ is the source; the installed package carries an identical copy
    for f in sorted(EXAMPLE.iterdir()):
        assert f.read_bytes() == (PLATFORM_DATA / f.name).read_bytes(), f.name
