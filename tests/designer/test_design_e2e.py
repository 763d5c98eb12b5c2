"""End-to-end ``designer design`` on the bundled example, and its failure modes."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from designer.artifacts import from_jsonable_float, read_artifact
from designer.cli import main
from designer.runtime import Controller
from designer.simulation.closed_loop import simulate_lti_batch
from identification.errors import ConfigError, DesignerWarning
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
        assert doc["schema_version"] == 2
    assert sorted(p.name for p in out.iterdir()) == sorted(  # + the run marker (designer.rundir)
        ["models.json", "synthesis.json", "gains.json", "validation.json", "report.html",
         ".designer-run.json"]
    )


def test_lmi_certified_on_the_polytope_and_gains_key_paths(design_dir):
    out, _ = design_dir
    g = json.loads((out / "gains.json").read_text())
    assert g["lmi"]["status"] == "certified" and g["lmi"]["domain"] == "discrete"
    assert g["lmi"]["stages"] == {"synthesis": "certified", "observer": "certified",
                                  "deployed_loop": "proved"}
    cert = g["certificate"]["lmi"]
    assert cert["proved"] and "convex hull of the 3 sampled vertex models" in cert["statement"]
    assert g["lmi"]["controller"]["integrator"] is not None  # offset-free (issue 8.4)
    assert g["units"] == {"input": "V", "output": "deg", "time": "s"}
    assert g["verdict"]["lmi"]["pass"] is True
    assert g["rfl"]["relative_degree"] in (1, 2, 3) and g["rfl"]["b0"] != 0
    assert len(g["rfl"]["k"]) == g["rfl"]["relative_degree"]
    recs = {Path(r["path"]).name: r["sha256"] for r in g["provenance"]["recordings"]}
    import hashlib

    for name, sha in recs.items():
        assert hashlib.sha256((EXAMPLE / name).read_bytes()).hexdigest() == sha
    ctrl = Controller.from_json(out / "gains.json", kind="lmi")  # certified and passing: loads as is
    assert ctrl.u_min == -10.0 and ctrl.u_max == 10.0


def test_every_derived_value_has_its_rule(design_dir):
    out, _ = design_dir
    v = json.loads((out / "validation.json").read_text())
    d = v["derived"]
    for key in ("lmi.region.alpha", "lmi.region.min_damping", "lmi.observer.alpha", "polytope.rho",
                "polytope.input_scale", "operating_point.u0", "rfl.poles", "rfl.lipschitz", "lmi.domain"):
        assert key in d and d[key]["rule"], key
    # set in the config, so not derived: the thesis's experiment and the platform's limits
    assert "controller.dt" not in d and "controller.u_max" not in d
    (row,) = [r for r in v["requirements"]
              if r["scenario"] == "step_disturbance" and r["requirement"] == "settling_time_s"]
    assert row["rule"] == "set in the config" and row["limit"] == 2.0


def test_validation_covers_every_plant_and_names_failures(design_dir):
    out, _ = design_dir
    v = json.loads((out / "validation.json").read_text())
    kinds = [p["kind"] for p in v["plants"]]
    assert kinds.count("vertex") == 3 and kinds.count("interior") >= 100
    assert {c["name"] for c in v["controllers"]} == {"lmi", "pid", "rfl", "rfl_thesis"}
    assert {s["name"] for s in v["scenarios"]} == {"step_disturbance", "sine_disturbance"}
    sine = next(s for s in v["scenarios"] if s["kind"] == "sine")
    assert sine["amplitude"] == 5.0 and sine["frequency_hz"] == 0.055  # thesis section 5.7.3
    assert len(v["metrics"]) == 4 * 2 * len(v["plants"])
    assert v["verdict"]["lmi"]["pass"]
    # issue 9: the thesis's r = 3 design fails with named requirements
    th = v["verdict"]["rfl_thesis"]
    assert not th["pass"] and th["failed"]
    named = {f["requirement"] for f in th["failed"]}
    assert named & {"bounded response", "no sustained oscillation", "settling_time_s", "saturated_fraction"}
    for f in th["failed"][:20]:
        assert {"requirement", "scenario", "plant", "value", "limit"} <= set(f)
    rob = v["robustness"]["lmi"]
    assert [r["plant"] for r in rob] == ["no_payload", "symmetric", "asymmetric"]
    assert all(r["disk_margin"] >= 0.25 for r in rob)  # the derived requirement, met on every vertex
    assert any(a["check"] == "minimum phase" for a in v["assumptions"])


def test_the_thesis_lmi_design_is_reported_as_it_is(tmp_path, capsys):
    # thesis.toml: the thesis's region, continuous path, no integrator. Its noise amplification
    # and margins fail the derived loop requirements; the run says so and exits 1.
    code = main(["design", str(EXAMPLE / "thesis.toml"), "--out", str(tmp_path / "t"), "--quiet",
                 "--no-report"])
    err = capsys.readouterr().err
    assert code == 1
    fail = [ln for ln in err.splitlines() if "design failed" in ln]
    assert len(fail) == 1
    g = json.loads((tmp_path / "t" / "gains.json").read_text())
    # the state-feedback synthesis bound (previous releases: 0.04106, as lmi.bounds.hinf)
    assert g["lmi"]["bounds"]["synthesis"]["hinf"] == pytest.approx(0.04107, rel=2e-3)
    assert not (g["lmi"]["status"] == "certified" and g["verdict"]["lmi"]["pass"])
    with pytest.raises(ConfigError):
        Controller.from_json(tmp_path / "t" / "gains.json", kind="lmi")


def test_pid_baseline_comparison_and_exit_rule(design_dir):
    """gains.json pid and validation.json comparison of the bundled example: every comparison
    figure is the worst of the validation's own rows (recomputed here from metrics and
    robustness), the recommendation follows the rule, and the exit code is 0 because the
    recommended controller passes."""
    from designer.pipeline import SIMPLICITY
    from designer.summary import comparison_lines

    out, code = design_dir
    g = json.loads((out / "gains.json").read_text())
    v = json.loads((out / "validation.json").read_text())
    pid = g["pid"]
    assert {"kp", "ki", "kd", "tf", "b", "c", "anti_windup", "status", "tuning"} <= set(pid)
    t = pid["tuning"]
    for key in ("ms", "mt"):  # on every plant, within the check tolerance (1 %) of the design grid
        assert t["achieved"][key] <= t["targets"][key] * 1.01
    assert t["plants"] == len(v["plants"])
    assert [r["plant"] for r in v["robustness"]["pid"]] == ["no_payload", "symmetric", "asymmetric"]
    assert g["certificate"]["pid"]["statement"]
    comp = v["comparison"]
    rows = {r["controller"]: r for r in comp["rows"]}
    assert set(rows) == set(v["verdict"])
    def f(x):  # the artifacts' float encoding ("inf", "nan" strings)
        return None if x is None else from_jsonable_float(x)

    for name, r in rows.items():
        ms = [m for m in v["metrics"] if m["controller"] == name]
        for key, mkey in (("worst_settling_s", "settling_time_s"), ("peak_error", "peak_error"),
                          ("activity", "control_tv")):
            vals = [f(m[mkey]) for m in ms if m[mkey] is not None and not np.isnan(f(m[mkey]))]
            assert f(r[key]) == (max(vals) if vals else None), (name, key)
        assert r["pass"] == v["verdict"][name]["pass"]
        lr = v["robustness"].get(name, [])
        assert f(r["disk_margin"]) == (min(f(x["disk_margin"]) for x in lr) if lr else None)
        assert f(r["noise_to_control"]) == (max(f(x["noise_to_control_gain"]) for x in lr) if lr else None)
    deployable = [n for n in SIMPLICITY if n in rows and rows[n]["deployable"]]
    assert comp["recommended"] == deployable[0] == g["recommended"]
    assert rows[comp["recommended"]]["pass"] and code == 0
    assert rows["lmi"]["deployable"] == (g["lmi"]["status"] == "certified" and rows["lmi"]["pass"])
    lines = comparison_lines(comp)
    assert len(lines) == len(rows) + 2 and lines[-1].startswith(f"recommended: {comp['recommended']}")
    html = (out / "report.html").read_text()
    assert "Controller comparison and recommendation" in html and "PID(F) baseline" in html


def test_pid_replay_of_the_deployed_file(design_dir):
    """Controller.from_json(kind="pid") reproduces the compiled simulator's commands (the
    verdict decides whether the flag is needed)."""
    out, _ = design_dir
    g = json.loads((out / "gains.json").read_text())
    m = json.loads((out / "models.json").read_text())["models"][2]["control_model"]["continuous"]
    A, B, C, D = (np.array(m[k]) for k in "ABCD")
    t = np.arange(0, 5.0, g["dt"])
    resp = simulate_lti_batch((A[None], B[None], C[None], D[None]), g, kind="pid", t_final=5.0,
                              output_disturbance=np.where(t > 0.5, 2.0, 0.0), noise_std=0.01, seed=3)
    if g["verdict"]["pid"]["pass"]:
        ctrl = Controller.from_json(out / "gains.json", kind="pid")
    else:
        with pytest.warns(DesignerWarning, match="verdict"):
            ctrl = Controller.from_json(out / "gains.json", kind="pid", allow_unverified=True)
    u = np.array([ctrl.step(y) for y in resp.y_meas[0]])
    assert np.ptp(u) > 0.1
    assert_allclose(u, resp.u[0], rtol=0, atol=REPLAY_TOL)


def test_report_self_contained(design_dir):
    out, _ = design_dir
    html = (out / "report.html").read_text()
    assert (out / "report.html").stat().st_size < 5 * 2**20
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)  # no network resource
    assert "<script src" not in html and "<link" not in html
    for section in ("Recordings", "Identification", "Models", "Polytope", "Robust", "Validation",
                    "Provenance", "Derived"):
        assert section in html


def test_runtime_replay_of_the_deployed_file(design_dir):
    # The compiled simulator and the pure-numpy runtime loaded from gains.json must be the
    # same controller: replaying the measured outputs reproduces the control sequence.
    out, _ = design_dir
    g = json.loads((out / "gains.json").read_text())
    v = json.loads((out / "validation.json").read_text())
    m = json.loads((out / "models.json").read_text())["models"][1]["control_model"]["continuous"]
    A, B, C, D = (np.array(m[k]) for k in "ABCD")  # any plant will do: the symmetric payload's model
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
        if kind == "lmi":
            ctrl = Controller.from_json(out / "gains.json", kind=kind)
        else:  # the RFL fails its verdict on this example: loading it takes the flag, and warns
            with pytest.warns(DesignerWarning, match="verdict"):
                ctrl = Controller.from_json(out / "gains.json", kind=kind, allow_unverified=True)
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


def test_empty_region_exit_2_names_the_key(tmp_path, capsys):
    # Re s < -500 and |s| < 200 holds for no s: bad input, not an infeasible design
    cfg = _write_config(tmp_path, BASE + "[lmi.region]\nalpha = 500.0\ndisk_radius = 200.0\n")
    code = main(["design", str(cfg), "--out", str(tmp_path / "out"), "--quiet", "--no-report"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "lmi.region" in err[0], err


def test_infeasible_region_exit_1_one_line_with_a_verified_suggestion(tmp_path, capsys):
    cfg = _write_config(tmp_path, BASE + "[lmi]\ndomain = \"continuous\"\n[lmi.region]\nalpha = 60.0\n"
                        "disk_radius = 200.0\nmin_damping = 0.9\n")
    out = tmp_path / "out"
    code = main(["design", str(cfg), "--out", str(out), "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert code == 1
    fail = [ln for ln in err.splitlines() if "design failed" in ln]
    assert len(fail) == 1 and "infeasible" in fail[0]
    m = re.search(r"set lmi\.region\.alpha = ([0-9.]+)", fail[0])  # names the config key, and is feasible:
    assert m, fail[0]
    cfg2 = _write_config(tmp_path, BASE + f"[lmi]\ndomain = \"continuous\"\n[lmi.region]\n"
                         f"alpha = {m.group(1)}\ndisk_radius = 200.0\nmin_damping = 0.9\n")
    main(["design", str(cfg2), "--out", str(tmp_path / "out2"), "--quiet", "--no-report"])
    capsys.readouterr()
    g2 = json.loads((tmp_path / "out2" / "gains.json").read_text())
    assert g2["lmi"]["stages"]["synthesis"] == "certified"
    g = json.loads((out / "gains.json").read_text())
    assert g["lmi"]["status"] == "infeasible"  # written, and honestly marked
    with pytest.raises(ConfigError, match=r"lmi\.status"):  # and the runtime refuses it
        Controller.from_json(out / "gains.json", kind="lmi")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BASE + "[lmi.region]\nalpha = 'ten'\n", "key 'lmi.region.alpha': expected a number"),
        (BASE + "[lmi.regoin]\nalpha = 1.0\n", "unknown section 'lmi.regoin'"),
        (BASE + "[controller]\ndt = -0.01\n", "key 'controller.dt': expected a number > 0"),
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
