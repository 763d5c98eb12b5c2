"""The automatic estimator choice: B/F estimators under sensor noise, least squares under
equation error, one registry behind the configuration (simulated truths: tests/identification/plants.py)."""

import warnings

import numpy as np
import pytest

from identification.estimators import (
    AUTO,
    REGISTRY,
    Estimator,
    choose_estimator,
    estimator_names,
    register,
)
from identification.order import select_order
from tests.identification.plants import CONVEYOR, conveyor

DURATION_S = 15.0


def _data(seed, **kw):
    _a, _b, u, y, dt = conveyor(seed=seed, duration_s=DURATION_S, **kw)
    return u - CONVEYOR["u0"], y - CONVEYOR["y0"], dt


def test_auto_prefers_output_error_to_least_squares_at_the_true_structure():
    # reference: the simulated conveyor, exact structure (3, 3, 1), white sensor noise 1 % of span;
    # the structure fixed (no search): the comparison on the validation recording alone
    u, y, dt = _data(1)
    uv, yv, _ = _data(2)
    choice = choose_estimator([(u, y, dt)], proposal=(3, 3, 1), estimate_offset=True,
                              validation=[(uv, yv)], fixed_structure=True)
    assert choice.method in ("iv", "oe") and choice.structure == (3, 3, 1)
    rows = {c.method: c for c in choice.candidates[0]}
    assert not rows["ls"].whiteness_ok  # the equation error is coloured by the sensor noise
    assert rows["oe"].whiteness_ok  # the output error is the white sensor noise
    assert rows[choice.method].simulation_percent > rows["ls"].simulation_percent
    assert "validation" in choice.holdout and choice.reason


@pytest.mark.slow
def test_auto_picks_a_bf_estimator_over_least_squares_under_sensor_noise():
    # reference: the simulated conveyor, exact structure (3, 3, 1), white sensor noise 1 % of span
    u, y, dt = _data(1)
    uv, yv, _ = _data(2)
    search = select_order(u, y, dt=dt, na_max=10, nb_max=10, nk_max=8, estimate_offset=True)
    # least squares inflates the structure under sensor noise (issue 15: ARX(10, 5, 6))
    na, nb, nk = search.selected
    assert na + nb > 8
    choice = choose_estimator([(u, y, dt)], proposal=search.selected, estimate_offset=True,
                              validation=[(uv, yv)])
    assert choice.method in ("iv", "oe", "subspace")
    # no spurious order nor dead time: the true delay is one sample (nk = 1), the order 3
    c_na, c_nb, c_nk = choice.structure
    assert c_nk == 1 and 2 <= c_na <= 3
    rows = {c.method: c for c in choice.candidates[0]}
    assert not rows["ls"].whiteness_ok  # the equation error is coloured by the sensor noise
    assert rows[choice.method].simulation_percent > rows["ls"].simulation_percent + 5.0
    assert "held-out" in choice.reason
    entry = choice.entry(0)
    assert entry["method"] == choice.method and entry["structure"]["nk"] == 1
    assert {c["method"] for c in entry["candidates"]} == {"ls", "iv", "oe", "subspace"}
    assert choice.closed_loop_entry(0)["detected"] is False


def test_auto_picks_least_squares_on_equation_error_data():
    # reference: the same plant with ARX equation-error noise, for which least squares is consistent
    u, y, dt = _data(3, equation_error=True)
    uv, yv, _ = _data(4, equation_error=True)
    search = select_order(u, y, dt=dt, na_max=6, nb_max=6, nk_max=4, estimate_offset=True)
    choice = choose_estimator([(u, y, dt)], proposal=search.selected, estimate_offset=True,
                              validation=[(uv, yv)])
    assert choice.method == "ls"
    assert choice.structure == search.selected
    rows = {c.method: c for c in choice.candidates[0]}
    assert rows["ls"].whiteness_ok  # the ARX noise model holds
    # the output-error estimators' residuals are the equation error seen through 1/A: coloured
    assert all(not rows[m].whiteness_ok for m in rows if m != "ls")
    assert choice.reason


def test_an_integrating_plant_keeps_least_squares():
    # reference: an exact integrator y(k) = y(k−1) + 0.1 u(k−1) (pole at z = 1) with equation error
    from scipy.signal import lfilter

    rng = np.random.default_rng(7)
    u = rng.standard_normal(3000)
    y = lfilter([0.0, 0.1], [1.0, -1.0], u) + lfilter([1.0], [1.0, -1.0], 0.01 * rng.standard_normal(3000))
    choice = choose_estimator([(u, y, 0.01)], proposal=(1, 1, 1), estimate_offset=True, labels=["tank"])
    assert choice.method == "ls" and choice.structure == (1, 1, 1)
    assert "'tank'" in choice.reason and "integrating or unstable" in choice.reason


def test_the_configuration_offers_exactly_the_registered_estimators():
    # one table: designer.config's constraint of identification.estimator and the registry
    from designer.config import REFERENCE

    row = next(r for r in REFERENCE if r[0] == "identification.estimator")
    assert row[2] == AUTO
    assert tuple(row[3].split("|")) == estimator_names()


def test_an_estimator_registers_with_one_line_and_is_selectable():
    from identification.arx import fit_arx

    def fit_twin(u, y, *, na, nb, nk, dt, estimate_offset=False, reference=None):
        return fit_arx(u, y, na=na, nb=nb, nk=nk, dt=dt, estimate_offset=estimate_offset)

    u, y, dt = _data(4, equation_error=True)
    try:
        register(Estimator("ls_twin", fit_twin, "least squares again", "equation error", bf_structure=False))
        assert "ls_twin" in estimator_names()
        choice = choose_estimator([(u, y, dt)], proposal=(3, 3, 1), requested="ls_twin", estimate_offset=True)
        assert choice.method == "ls_twin" and choice.structure == (3, 3, 1)
        assert "configured" in choice.reason
    finally:
        REGISTRY.pop("ls_twin", None)
    with pytest.raises(ValueError, match="expected one of"):
        choose_estimator([(u, y, dt)], proposal=(3, 3, 1), requested="ls_twin")


def test_models_json_carries_the_choice_and_the_feedback_test(tmp_path):
    # the artifact keys of DESIGN.md, validated by the shipped JSON Schema
    from designer.artifacts import SCHEMA_VERSION, to_jsonable, validate
    from identification.io import identify_recordings, models_document

    paths = []
    for seed in (5, 6):
        _a, _b, u, y, dt = conveyor(seed=seed, duration_s=10.0)
        p = tmp_path / f"belt{seed}.csv"
        t = dt * np.arange(u.size)
        np.savetxt(p, np.column_stack([t, u, y]), delimiter=",", header="time,u,y", comments="")
        paths.append(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = identify_recordings(paths, orders=(3, 3, 1), options={"estimator": "auto"})
    doc = {"schema_version": SCHEMA_VERSION, **to_jsonable(models_document(models))}
    validate(doc, "models")
    for m in doc["models"]:
        assert m["estimator"]["method"] in ("iv", "oe", "subspace")  # consistent under sensor noise
        assert m["arx"]["estimator"] == m["estimator"]["method"]
        assert m["closed_loop"]["detected"] is False and "evidence" in m["closed_loop"]
        assert (m["arx"]["na"], m["arx"]["nb"], m["arx"]["nk"]) == (3, 3, 1)  # the fixed structure
        assert {c["method"] for c in m["estimator"]["candidates"]} == {"ls", "iv", "oe", "subspace"}
