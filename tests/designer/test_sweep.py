"""``designer sweep``: every point is the design an independent run with that value gives.

Reference: ``designer design`` run separately with the swept key set in the config (the same
recordings, the same code path from the derived defaults on) — the sweep's bounds, status and
verdict for that point must be the independent run's.
"""

from __future__ import annotations

import json
import shutil

import pytest

from designer.artifacts import read_artifact
from designer.cli import main
from designer.pipeline import parse_sweep_params
from identification.errors import ConfigError
from tests.conftest import PLATFORM_DATA

CONFIG = """
[[recordings]]
path = "symmetric.csv"
[[recordings]]
path = "no_payload.csv"
[identification]
na = 3
nb = 2
nk = 0
[controller]
dt = 0.01
u_min = -10.0
u_max = 10.0
[validation]
interior_points = 3
"""


@pytest.fixture
def folder(tmp_path):
    for name in ("symmetric.csv", "no_payload.csv"):
        shutil.copy(PLATFORM_DATA / name, tmp_path / name)
    return tmp_path


def test_sweep_points_equal_independent_designs(folder, capsys):
    cfg = folder / "c.toml"
    cfg.write_text(CONFIG)
    code = main(["sweep", str(cfg), "--param", "polytope.rho=3,30", "--out", str(folder / "sw"), "--quiet"])
    capsys.readouterr()
    assert code in (0, 1)
    doc = read_artifact(folder / "sw" / "sweep.json", "sweep")
    assert doc["params"] == {"polytope.rho": [3.0, 30.0]}
    pts = [p for p in doc["points"] if not p["baseline"]]
    assert [p["params"]["polytope.rho"] for p in pts] == [3.0, 30.0]
    assert (folder / "sw" / "report.html").is_file()
    for p in pts:
        rho = p["params"]["polytope.rho"]
        one = folder / f"c_{rho:g}.toml"
        one.write_text(CONFIG + f"[polytope]\nrho = {rho}\n")
        main(["design", str(one), "--out", str(folder / f"d_{rho:g}"), "--quiet", "--no-report"])
        capsys.readouterr()
        g = json.loads((folder / f"d_{rho:g}" / "gains.json").read_text())
        assert p["status"] == g["lmi"]["status"]
        for which in ("synthesis", "deployed"):
            for k in ("hinf", "h2"):
                assert p["bounds"][which][k] == pytest.approx(g["lmi"]["bounds"][which][k], rel=1e-9)
        assert p["verdict"] == {k: v["pass"] for k, v in g["verdict"].items()}


@pytest.mark.parametrize(("spec", "expected"), [
    ("lmi.region.alpha", "expected KEY=START:STOP:COUNT"),
    ("lmi.regoin.alpha=1,2", "unknown config key"),
    ("units.input=1,2", "not numeric"),
])
def test_bad_sweep_parameter_names_it(spec, expected):
    with pytest.raises(ConfigError, match=expected):
        parse_sweep_params([spec])


def test_range_has_count_points_ends_included():
    ((key, values),) = parse_sweep_params(["lmi.region.alpha=1:3:5"])
    assert key == "lmi.region.alpha" and values == pytest.approx([1.0, 1.5, 2.0, 2.5, 3.0])
