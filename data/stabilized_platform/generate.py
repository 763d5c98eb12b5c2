"""Regenerate the bundled stabilized-platform recordings (synthetic, seeded, deterministic).

The thesis's pitch-axis experiment (appendix C): a linear chirp (eq. C.3) from 0.04 Hz to
2 Hz at ±3 V drives the platform under three payloads; the output is the top-plate angle in
degrees, sampled at dt = 0.05 s. The plant here is the thesis's own identified ARX model of
each payload (Table C.1, nk = 0), driven by its own noise model: an equation error
``A(q) y = B(q) u + e`` with white ``e`` of 0.003° standard deviation, which the near-
integrating dynamics turn into slow random drift of the measured angle (base motion, cable
forces). On top come quantization to 0.0001° (a 16-bit-class attitude sensor) and a constant
mounting offset (the operating point). Validation experiments use the 0.04 Hz cosine of
appendix C.

Why equation error and not white sensor noise: ARX least squares is consistent only for
equation-error noise. This plant is sampled far above its bandwidth, so white output noise of
even 0.0003° biases the ARX coefficients by tens of standard errors (shown in
tests/identification/test_platform_data.py); recordings with white sensor noise call for
an output-error or instrumental-variable fit.

Run: ``python data/stabilized_platform/generate.py`` (writes the CSV files beside it).
"""

from pathlib import Path

import numpy as np
from scipy.signal import lfilter

DT = 0.05  # s
CHIRP_DURATION = 300.0  # s
CHIRP_AMPLITUDE = 3.0  # V
CHIRP_F0_HZ, CHIRP_F1_HZ = 0.04, 2.0
VALIDATION_DURATION = 100.0  # s
VALIDATION_F_HZ = 0.04
EQUATION_NOISE_STD_DEG = 0.003
QUANTUM_DEG = 0.0001
SEED = 20100601

#: Table C.1 of the thesis: A(q) = 1 + a1 q^-1 + a2 q^-2 + a3 q^-3, B(q) = b1 + b2 q^-1, nk = 0
TABLE_C1 = {
    "no_payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}
#: Sensor mounting offset of each experiment (degrees)
OFFSET_DEG = {"no_payload": 1.5, "symmetric": -0.8, "asymmetric": 0.6}


def chirp(t):
    """Eq. C.3: A cos(w1 t + (w2 - w1) t^2 / (2 M))."""
    w1, w2 = 2 * np.pi * CHIRP_F0_HZ, 2 * np.pi * CHIRP_F1_HZ
    return CHIRP_AMPLITUDE * np.cos(w1 * t + (w2 - w1) * t**2 / (2 * CHIRP_DURATION))


def measure(u, a, b, offset, rng):
    """Simulate A(q) y = B(q) u + e, then add the offset and quantize."""
    A = np.concatenate([[1.0], a])
    e = EQUATION_NOISE_STD_DEG * rng.standard_normal(u.size)
    y = lfilter(b, A, u) + lfilter([1.0], A, e) + offset
    return np.round(y / QUANTUM_DEG) * QUANTUM_DEG


def write(path, t, u, y):
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("time,u,y\n")
        for row in zip(t, u, y, strict=True):
            fh.write(f"{row[0]:.2f},{row[1]:.6f},{row[2]:.4f}\n")


def main(folder: Path = Path(__file__).parent) -> None:
    rng = np.random.default_rng(SEED)
    t = DT * np.arange(int(round(CHIRP_DURATION / DT)))
    tv = DT * np.arange(int(round(VALIDATION_DURATION / DT)))
    u = chirp(t)
    uv = CHIRP_AMPLITUDE * np.cos(2 * np.pi * VALIDATION_F_HZ * tv)
    for name, (a, b) in TABLE_C1.items():
        write(folder / f"{name}.csv", t, u, measure(u, np.array(a), np.array(b), OFFSET_DEG[name], rng))
        write(folder / f"{name}_validation.csv", tv, uv,
              measure(uv, np.array(a), np.array(b), OFFSET_DEG[name], rng))


if __name__ == "__main__":
    main()
