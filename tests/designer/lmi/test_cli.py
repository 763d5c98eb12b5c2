"""``designer synthesize PLANT.json --out DIR`` through ``designer.cli.main`` and a subprocess."""

import json
import subprocess
import sys
import warnings

import pytest

import designer.cli as cli  # noqa: E402
from designer.artifacts import read_artifact

from .refs import PLANTS


def run(argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cli.main(argv)


def test_certified_thesis_polytope_exits_0_and_writes_synthesis_json(tmp_path):
    code = run(["synthesize", str(PLANTS / "thesis_polytope.json"), "--out", str(tmp_path)])
    assert code == 0
    doc = read_artifact(tmp_path / "synthesis.json", "synthesis")
    assert doc["status"] == "certified" and doc["schema_version"] >= 1
    assert len(doc["K"]) == 1 and len(doc["K"][0]) == 3


def test_raw_appendix_c_exits_1_with_diagnosis(tmp_path, capsys):
    code = run(["synthesize", str(PLANTS / "thesis_appendix_c_raw.json"), "--out", str(tmp_path)])
    assert code == 1
    doc = read_artifact(tmp_path / "synthesis.json", "synthesis")
    assert doc["status"] == "infeasible" and doc["diagnostics"]["suggestions"]


@pytest.mark.parametrize(
    "doc, field",
    [({"vertices": [{"A": [[0.0, 1.0], [0.0, 0.0]], "B1": [[0.0], [1.0]], "B2": [[1.0]],
                     "C1": [[1.0, 0.0]]}]}, "B2"),
     ({"vertices": [{"A": [[0.0]], "B1": [[1.0]], "B2": [[1.0]]}]}, "C1"),
     ("not json", "JSON")],
)
def test_malformed_plant_file_exits_2_one_line(tmp_path, capsys, doc, field):
    p = tmp_path / "PLANT.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    code = run(["synthesize", str(p), "--out", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert field in err and str(p) in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out" / "synthesis.json").exists()


def test_console_script_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from designer.cli import main; sys.exit(main())",
         "synthesize", str(PLANTS / "compleib_HE1.json"), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "synthesis.json").read_text())
    # COMPleib HE1 stored Riccati optimum (state-feedback H∞) 0.06014628438500843; the H∞-only
    # design then gives up 1 % of it for a small gain
    assert abs(doc["optimum"]["hinf"] - 0.06014628438500843) <= 1e-4 * 0.06014628438500843
    assert doc["bounds"]["synthesis"]["hinf"] <= 1.01 * doc["optimum"]["hinf"] * (1 + 1e-6)
    assert doc["gain"]["norm"] <= doc["gain"]["norm_before"]
