"""Configuration: defaults, validation messages, and the README reference kept in sync."""

import pytest

from designer.config import REFERENCE, config_from_dict, example_config_path, load_config, reference_markdown
from identification.errors import ConfigError
from tests.conftest import REPO


def test_readme_config_reference_is_generated_from_the_code():
    text = (REPO / "README.md").read_text()
    start = text.index("<!-- config-reference:start -->") + len("<!-- config-reference:start -->")
    end = text.index("<!-- config-reference:end -->")
    assert text[start:end].strip() == reference_markdown().strip()


def test_example_config_loads_with_thesis_region():
    cfg = load_config(example_config_path())
    assert len(cfg.recordings) == 3
    assert cfg.get("lmi.region.alpha") == 10.0 and cfg.get("lmi.region.disk_radius") == 200.0
    assert cfg.get("lmi.region.min_damping") == 0.707  # thesis section 5.6 ("3 pi/4")
    assert cfg.get("controller.dt") == 0.01  # 100 Hz sensor rate, thesis Table 5.3
    assert all(e.path.is_file() and e.validation.is_file() for e in cfg.recordings)


def test_defaults_fill_every_key():
    cfg = config_from_dict({"recordings": [{"path": "a.csv"}]})
    assert set(cfg.values) == {k for k, *_ in REFERENCE}
    assert cfg.recordings[0].name == "a"


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"recordings": [{"path": "a.csv"}], "identification": {"na": 3}}, "give all three or none"),
        ({"recordings": [{"path": "a.csv"}], "controller": {"u_min": 5.0, "u_max": 1.0}}, "u_min < u_max"),
        ({"recordings": [{"path": "a.csv"}], "rfl": {"nominal": "zzz"}}, "key 'rfl.nominal'"),
        ({"recordings": [{"path": "a.csv"}], "rfl": {"band": [5.0, 1.0]}}, "increasing pair"),
        ({"recordings": [{"path": "a.csv"}], "rfl": {"relative_degree": 4}}, "1 to 3"),
        ({"recordings": [{"path": "a.csv"}], "lmi": {"region": {"min_damping": 1.5}}}, "0 to 1"),
        ({"recordings": [{"path": "a.csv"}, {"path": "b/a.csv"}]}, "names must be distinct"),
        ({"recordings": [{"file": "a.csv"}]}, "unknown key 'recordings[0].file'"),
        ({"recordings": [{"path": "a.csv"}], "validation": {"seed": True}}, "expected an integer"),
    ],
)
def test_bad_values_name_the_key(doc, message):
    with pytest.raises(ConfigError, match="config") as exc:
        config_from_dict(doc)
    assert message in str(exc.value)
