"""PLANT.json validation (ConfigError naming file and field) and the synthesis.json document."""

import copy
import json

import numpy as np
import pytest

from designer.artifacts import read_artifact, write_artifact
from designer.lmi.synthesis import load_plant_spec, synthesize
from identification.errors import ConfigError

from .refs import PLANTS, spec_single, two_mass_spring


@pytest.fixture
def good():
    return spec_single(two_mass_spring(), {"hinf_weight": 1.0, "h2_weight": 1.0})


def write(tmp_path, doc, name="PLANT.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def mutate(doc, path, value):
    d = copy.deepcopy(doc)
    *head, last = path
    cur = d
    for k in head:
        cur = cur[k]
    if value is KeyError:
        del cur[last]
    else:
        cur[last] = value
    return d


CASES = [
    (("vertices",), KeyError, r"missing key 'vertices'"),
    (("vertices", 0, "A"), KeyError, r"vertices\[0\]\.A'.*missing"),
    (("vertices", 0, "B2"), [[1.0], [2.0]], r"vertices\[0\]\.B2'.*expected 4x1, got 2x1"),
    (("vertices", 0, "C1"), [[1.0, 2.0]], r"vertices\[0\]\.C1'.*expected 1x4, got 1x2|C1'.*wrong shape"),
    (("vertices", 0, "A"), [[0.0, 1.0], [1.0]], r"vertices\[0\]\.A'.*rows have different lengths"),
    (("vertices", 0, "A", 1), [0.0, "nan", 0.0, 1.0], r"vertices\[0\]\.A'\[1\]\[1\].*non-finite"),
    (("vertices", 0, "A", 1), [0.0, float("inf"), 0.0, 1.0], r"A'\[1\]\[1\].*non-finite"),
    (("vertices", 0, "A"), [1, 2, 3, 4], r"vertices\[0\]\.A'.*list of rows"),
    (("vertices", 0, "D22"), [[1.0]], r"D22'.*expected 5x1, got 1x1"),
    (("objective", "h2_weight"), -1, r"objective\.h2_weight'.*>= 0"),
    (("objective", "form"), "cubic", r"objective\.form'"),
    (("region", "min_damping"), 1.5, r"region'\.min_damping"),
    (("vertices", 0, "E"), [[1.0]], r"unknown key"),
]


@pytest.mark.parametrize("path, value, message", CASES, ids=[str(c[0]) for c in CASES])
def test_malformed_plant_file_raises_one_line_config_error(tmp_path, good, path, value, message):
    p = write(tmp_path, mutate(good, path, value))
    with pytest.raises(ConfigError, match=message) as exc:
        load_plant_spec(p)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg


def test_second_vertex_of_other_order_names_expected_and_got(tmp_path, good):
    doc = copy.deepcopy(good)
    v2 = copy.deepcopy(doc["vertices"][0])
    v2["A"] = [[-1.0, 0.0], [0.0, -2.0]]
    doc["vertices"].append(v2)
    with pytest.raises(ConfigError, match=r"vertices\[1\]\.B1'.*expected 2x1, got 4x1"):
        load_plant_spec(write(tmp_path, doc))


def test_not_json_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_plant_spec(write(tmp_path, "{ vertices: "))
    with pytest.raises(ConfigError, match="not found"):
        load_plant_spec(tmp_path / "absent.json")
    with pytest.raises(ConfigError, match="h2_weight.*C2"):
        synthesize({"vertices": [{"A": [[-1.0]], "B1": [[1.0]], "B2": [[1.0]], "C1": [[1.0]]}],
                    "objective": {"h2_weight": 1.0}})


def test_synthesis_document_validates_and_round_trips(tmp_path):
    res = synthesize(load_plant_spec(PLANTS / "thesis_polytope.json"))
    doc = res.to_dict()
    out = write_artifact(tmp_path / "synthesis.json", doc, "synthesis")
    back = read_artifact(out, "synthesis")
    assert back["status"] == "certified"
    np.testing.assert_allclose(back["K"], res.K)
    assert set(back) >= {"status", "K", "bounds", "vertices", "solver", "region", "objective",
                         "certification", "diagnostics", "scaling", "warnings"}
    assert [v["label"] for v in back["vertices"]] == ["no payload", "symmetric payload",
                                                      "asymmetric payload"]
    assert back["region"]["alpha"] == 10.0 and back["objective"]["h2_weight"] == 1.0
    rp = back["certification"]["random_points"]
    assert rp["count"] == 200 and rp["all_in_region"] and len(rp["poles"]) == 200 * 3
    assert {"name", "status", "solve_time_s"} <= set(back["solver"])
    for v in back["vertices"]:
        assert v["in_region"] and v["hinf"] <= back["bounds"]["synthesis"]["hinf"]


def test_infeasible_document_validates(tmp_path):
    with pytest.warns(Warning):
        res = synthesize(load_plant_spec(PLANTS / "thesis_appendix_c_raw.json"))
    back = read_artifact(write_artifact(tmp_path / "s.json", res.to_dict(), "synthesis"), "synthesis")
    assert back["status"] == "infeasible" and back["K"] is None
    assert back["diagnostics"]["suggestions"] and back["warnings"]
