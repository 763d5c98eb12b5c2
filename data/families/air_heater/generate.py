"""Regenerate the hot-air process recordings (dead-time dominant, quantized) and their truth.

A blower pushes air through a heater grid (command 0 - 10 V to a thyristor power stage) and
along a tube; a thermocouple in the tube reads the air temperature (°C) at 20 Hz through an
amplifier whose output is resolved to 0.1 °C. Three sensor positions along the tube (near,
middle, far: the payloads) give a transport delay of 0.35 / 0.62 / 0.93 s (7, 12.4 and 18.6
samples: dead-time dominant at the far position, fractional at two of them); the heat lost on
the way lowers the gain and the mixing slows the lag. The truth per position::

    G(s) = K exp(-Td s) / ((tau1 s + 1)(tau2 s + 1))        (°C per V)

tau1: heater grid and air volume, tau2: the thermocouple bead. Operating point: u0 = 5 V; the
inlet air is at 25 °C, so y0 = 25 + K u0 (40 / 39 / 38 °C).

Experiments (open loop): a maximum-length PRBS (8-bit register, 0.25 s per symbol) of ±1.5 V
around u0 over 60 s (estimation), a 7-bit PRBS with 0.3 s symbols over 30 s (validation).

Noise: no equation error; white Gaussian sensor noise of 0.03 °C (thermocouple amplifier) and
the 0.1 °C quantization of the reading, larger than the noise, so the steps are visible in the
data (the recorded temperature takes a few dozen distinct values).

Run: ``python data/families/air_heater/generate.py [OUT_DIR]``.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "air_heater"
SEED = 20240603
DT = 0.05  # s, 20 Hz
U_MIN, U_MAX = 0.0, 10.0  # V
U0 = 5.0  # V
T_INLET = 25.0  # °C
UNITS = {"input": "V", "output": "°C", "time": "s"}
TAU2 = 0.08  # s, thermocouple bead
#: sensor position -> gain K (°C/V), lag tau1 (s), transport delay (s)
PAYLOADS = {
    "near": {"K_degC_per_V": 3.0, "tau1_s": 0.40, "dead_time_s": 0.35},
    "middle": {"K_degC_per_V": 2.8, "tau1_s": 0.42, "dead_time_s": 0.62},
    "far": {"K_degC_per_V": 2.6, "tau1_s": 0.45, "dead_time_s": 0.93},
}
NOISE = {"equation_error_std": 0.0, "sensor_std": 0.03, "quantum": 0.1}
ESTIMATION = {"kind": "prbs", "formula": "u0 + amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 8, "taps": list(c.LFSR_TAPS[8]), "initial_state": 0b11010011, "hold_samples": 5,
              "duration_s": 60.0, "amplitude": 1.5}
VALIDATION = {"kind": "prbs", "formula": "u0 + amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 7, "taps": list(c.LFSR_TAPS[7]), "initial_state": 0b1100101, "hold_samples": 6,
              "duration_s": 30.0, "amplitude": 1.5}


def transfer_function(p):
    return [p["K_degC_per_V"]], list(np.polymul([p["tau1_s"], 1.0], [TAU2, 1.0]))


def excitation(spec):
    n = int(round(spec["duration_s"] / DT))
    return c.rounded(U0 + c.prbs(n, spec["bits"], spec["hold_samples"], spec["amplitude"],
                                 state=spec["initial_state"]))


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    u_est, u_val = excitation(ESTIMATION), excitation(VALIDATION)
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        y0 = T_INLET + p["K_degC_per_V"] * U0
        recs = {}
        for kind, u, exc in (("estimation", u_est, ESTIMATION), ("validation", u_val, VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            y, info = c.measure_open_loop(num, den, p["dead_time_s"], DT, u, U0, y0, NOISE, rng)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": exc, **info,
                          "distinct_output_values": int(np.unique(y).size)}
        payloads[name] = c.payload_doc(
            description=f"hot-air tube, thermocouple at the {name} position",
            physical={**p, "tau2_s": TAU2, "inlet_air_degC": T_INLET,
                      "dead_time_samples": p["dead_time_s"] / DT},
            num=num, den=den, dead_time_s=p["dead_time_s"], units=UNITS, u0=U0, y0=y0,
            u_min=U_MIN, u_max=U_MAX, dt=DT, noise=NOISE, recordings=recs)
        payloads[name]["noise"]["model"] = c.SENSOR_NOISE_MODEL
    doc = c.truth_doc(family=FAMILY, title="Hot-air process (dead-time dominant), 20 Hz, three sensor "
                                           "positions, 0.1 °C quantization", seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
