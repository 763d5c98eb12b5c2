"""Shared test fixtures and reference data locations."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PLATFORM_DATA = REPO / "data" / "stabilized_platform"
DAISY_DATA = REPO / "data" / "daisy"

#: Thesis Table C.1 (dt = 0.05 s, nk = 0): a1..a3, b1..b2 per payload.
TABLE_C1 = {
    "no_payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}
#: Thesis Table 5.2 damping ratios of the three continuous models.
TABLE_5_2_DAMPING = {"no_payload": 0.961, "symmetric": 0.686, "asymmetric": 0.0714}
TABLE_C1_DT = 0.05


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    """The tests make many thousands of tiny linear-algebra calls (batched 3x3 to 20x20 solves
    in the norm references and sweeps), where OpenBLAS threads only add overhead: with numpy
    1.26's OpenBLAS on a loaded 2-core machine a batched solve is 8x slower with two threads
    (2.35 s vs 0.27 s for 200 x 200 complex 6x6 solves). Results do not depend on the thread
    count beyond rounding; subprocesses (CLI tests) keep the default."""
    from identification._blas import single_threaded

    with single_threaded():
        yield


@pytest.fixture
def platform_data() -> Path:
    return PLATFORM_DATA
