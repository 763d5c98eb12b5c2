"""Configuration: defaults, validation messages, and the README reference kept in sync."""

import pytest

from designer.config import REFERENCE, config_from_dict, example_config_path, load_config, reference_markdown
from identification.errors import ConfigError
from tests.conftest import REPO

REC = {"recordings": [{"path": "a.csv"}]}


def test_readme_config_reference_is_generated_from_the_code():
    text = (REPO / "README.md").read_text()
    start = text.index("<!-- config-reference:start -->") + len("<!-- config-reference:start -->")
    end = text.index("<!-- config-reference:end -->")
    assert text[start:end].strip() == reference_markdown().strip()


def test_example_config_carries_the_thesis_experiment_and_derives_the_design():
    cfg = load_config(example_config_path())
    assert len(cfg.recordings) == 3
    assert cfg.get("controller.dt") == 0.01  # 100 Hz sensor rate, thesis Table 5.3
    assert cfg.get("rfl.compare_thesis") is True
    assert [s["name"] for s in cfg.scenarios] == ["step_disturbance", "sine_disturbance"]
    assert cfg.scenarios[1]["frequency_hz"] == 0.055  # thesis Figure 5.9
    # the design itself is derived from the identified plant, not copied from the thesis
    for key in ("lmi.region.alpha", "lmi.region.disk_radius", "lmi.region.min_damping", "rfl.poles"):
        assert cfg.get(key) is None, key
    assert all(e.path.is_file() and e.validation.is_file() for e in cfg.recordings)


def test_thesis_config_carries_the_thesis_numbers():
    cfg = load_config(example_config_path().with_name("thesis.toml"))
    assert cfg.get("lmi.region.alpha") == 10.0 and cfg.get("lmi.region.disk_radius") == 200.0
    assert cfg.get("lmi.region.min_damping") == 0.707  # thesis section 5.6 ("3 pi/4")
    assert cfg.get("lmi.domain") == "continuous" and cfg.get("lmi.integral_action") is False
    assert list(cfg.get("rfl.poles")) == [-8.0, -10.0, -12.0]  # thesis section 5.7.2
    assert all(e.path.is_file() and e.validation.is_file() for e in cfg.recordings)


def test_library_defaults_are_neutral():
    """Nothing platform-specific in a library default: derived keys stay open, units are empty."""
    cfg = config_from_dict(REC)
    assert set(cfg.values) == {k for k, *_ in REFERENCE}
    assert cfg.recordings[0].name == "a"
    for key in ("lmi.region.alpha", "lmi.region.disk_radius", "lmi.region.min_damping", "lmi.observer.alpha",
                "controller.dt", "controller.u_min", "controller.u_max", "rfl.poles", "rfl.lipschitz",
                "validation.noise_std"):
        assert cfg.get(key) is None, key
    assert cfg.get("units.input") == "" and cfg.get("units.output") == ""
    assert cfg.get("rfl.compare_thesis") is False and cfg.scenarios is None


def test_auto_and_none():
    cfg = config_from_dict({**REC, "lmi": {"region": {"alpha": "auto", "min_damping": "none"}}})
    assert cfg.get("lmi.region.alpha") is None and cfg.get("lmi.region.min_damping") == "none"


def test_scenarios_and_requirements():
    doc = {**REC, "validation": {"scenarios": [
        {"name": "s", "kind": "step", "channel": "input", "amplitude": 1.0, "duration_s": 5.0},
        {"name": "w", "kind": "sine", "amplitude": 2.0, "frequency_hz": 0.5}]},
        "requirements": {"min_disk_margin": 0.3, "s": {"settling_time_s": 2.0, "overshoot_percent": "none"}}}
    cfg = config_from_dict(doc)
    assert cfg.scenarios[1]["channel"] == "output"
    assert cfg.requirements == {"s": {"settling_time_s": 2.0, "overshoot_percent": "none"}}
    assert cfg.get("requirements.min_disk_margin") == 0.3


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({**REC, "identification": {"na": 3}}, "give all three or none"),
        ({**REC, "controller": {"u_min": 5.0, "u_max": 1.0}}, "u_min < u_max"),
        ({**REC, "controller": {"u_min": 0.0, "u_max": 100.0}, "operating_point": {"u0": 140.0}},
         "inside the actuator range"),
        ({**REC, "rfl": {"nominal": "zzz"}}, "key 'rfl.nominal'"),
        ({**REC, "rfl": {"band": [5.0, 1.0]}}, "increasing pair"),
        ({**REC, "rfl": {"relative_degree": 4}}, "1 to 3"),
        ({**REC, "lmi": {"region": {"min_damping": 1.5}}}, "in [0, 1)"),
        ({**REC, "lmi": {"region": {"min_damping": 1.0}}}, "in [0, 1)"),  # a zero-width sector
        ({**REC, "lmi": {"region": {"alpha": "ten"}}}, "expected a number, got 'ten' (or 'auto' or 'none')"),
        ({**REC, "controller": {"dt": 1e300}}, "magnitude at most"),
        ({**REC, "identification": {"na_max": 200}}, "1 to 30"),
        ({**REC, "validation": {"interior_points": 10**9}}, "0 to 5000"),
        ({**REC, "validation": {"seed": 10**400}}, "an integer of 401 digits"),
        ({**REC, "rfl": {"substeps": 10**9}}, "1 to 1000"),
        ({"recordings": [{"path": "a.csv"}, {"path": "b/a.csv"}]}, "names must be distinct"),
        ({"recordings": [{"file": "a.csv"}]}, "unknown key 'recordings[0].file'"),
        ({**REC, "validation": {"seed": True}}, "expected an integer"),
        ({**REC, "validation": {"scenarios": [{"name": "s", "kind": "sine", "amplitude": 1.0}]}},
         "frequency_hz' is missing"),
        ({**REC, "validation": {"scenarios": [{"name": "s", "kind": "ramp", "amplitude": 1.0}]}},
         "one of step, sine"),
        ({**REC, "requirements": {"nope": {"settling_time_s": 1.0}}}, "no scenario named"),
        ({**REC, "requirements": {"max_fun": 1.0}}, "unknown key 'requirements.max_fun'"),
        ({**REC, "units": {"input": 5}}, "key 'units.input': expected a string"),
        # "did you mean": a misspelt key (issue 18: controller.u_mx had no hint), and a known leaf
        # name under the wrong section
        ({**REC, "controller": {"u_mx": 5.0}},
         "unknown key 'controller.u_mx' (did you mean 'controller.u_max'?)"),
        ({**REC, "lmi": {"alpha": 5.0}}, "unknown key 'lmi.alpha' (did you mean 'lmi.region.alpha'?)"),
        # issue 18: 10^5 poles gave a 600 KB error line; the list is described, not echoed
        ({**REC, "rfl": {"poles": [-1.0] * 100_000}}, "at most 64 numbers, got a list of 100000 entries"),
    ],
)
def test_bad_values_name_the_key(doc, message):
    with pytest.raises(ConfigError, match="config") as exc:
        config_from_dict(doc)
    assert message in str(exc.value)


def test_a_long_bad_value_is_elided_in_its_one_line():
    with pytest.raises(ConfigError) as exc:
        config_from_dict({**REC, "lmi": {"solver": "X" * 5000}})
    assert len(str(exc.value)) < 400
