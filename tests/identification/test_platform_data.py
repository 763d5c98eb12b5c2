"""The bundled stabilized-platform recordings give back the thesis's Table C.1."""

import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter

from identification import DesignerWarning
from identification.arx import fit_arx
from identification.identify import identify
from identification.recording import load_recording
from tests.conftest import PLATFORM_DATA, TABLE_5_2_DAMPING, TABLE_C1

RECOVERY_SIGMAS = 3.0
DAMPING_ATOL = 5e-3  # identification from 300 s of noisy data vs Table 5.2's 3 digits


def _identify(name, **kw):
    rec = load_recording(PLATFORM_DATA / f"{name}.csv")
    val = load_recording(PLATFORM_DATA / f"{name}_validation.csv")
    if name == "asymmetric":  # the Tustin zero at s = 2/dt is reported
        with pytest.warns(DesignerWarning, match="non-minimum phase"):
            return identify(rec, validation=val, **kw)
    return identify(rec, validation=val, **kw)


@pytest.mark.parametrize("name", list(TABLE_C1))
def test_fixed_thesis_structure_recovers_table_c1(name):
    m = _identify(name, na=3, nb=2, nk=0)
    a, b = TABLE_C1[name]
    assert np.all(np.abs(m.arx.a - a) <= RECOVERY_SIGMAS * m.arx.a_std)
    assert np.all(np.abs(m.arx.b - b) <= RECOVERY_SIGMAS * m.arx.b_std)
    osc = m.analysis.damping[np.abs(m.analysis.poles.imag) > 0]
    assert_allclose(osc, TABLE_5_2_DAMPING[name], atol=DAMPING_ATOL)
    assert m.validation.simulation_percent > 90.0
    assert m.estimation.residuals.autocorrelation_ok


# Table C.1's zero coefficients (b2 = 0, or b1 = 0) mean the minimal structures are
# (3, 1, 0) and (3, 1, 1): BIC finds exactly those.
@pytest.mark.parametrize(
    ("name", "structure"), [("no_payload", (3, 1, 0)), ("symmetric", (3, 1, 0)), ("asymmetric", (3, 1, 1))]
)
def test_order_search_finds_minimal_table_c1_structure(name, structure):
    m = _identify(name)
    assert (m.arx.na, m.arx.nb, m.arx.nk) == structure


def test_white_output_noise_biases_arx_on_this_plant():
    # Evidence for data/stabilized_platform/README.md: 0.0003 deg of white sensor noise
    # moves the ARX estimate of the symmetric payload by many standard errors.
    sys.path.insert(0, str(PLATFORM_DATA))
    try:
        import generate
    finally:
        sys.path.remove(str(PLATFORM_DATA))
    a, b = (np.array(v) for v in TABLE_C1["symmetric"])
    t = generate.DT * np.arange(6000)
    u = generate.chirp(t)
    rng = np.random.default_rng(0)
    y = lfilter(b, np.concatenate([[1.0], a]), u) + 0.0003 * rng.standard_normal(t.size)
    m = fit_arx(u, y, na=3, nb=2, nk=0, dt=generate.DT)
    assert np.max(np.abs(m.a - a) / m.a_std) > 10.0


def test_generator_reproduces_committed_files(tmp_path):
    sys.path.insert(0, str(PLATFORM_DATA))
    try:
        import generate
    finally:
        sys.path.remove(str(PLATFORM_DATA))
    generate.main(tmp_path)
    for f in sorted(PLATFORM_DATA.glob("*.csv")):
        assert (tmp_path / f.name).read_bytes() == f.read_bytes(), f.name
