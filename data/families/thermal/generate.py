"""Regenerate the thermal-process recordings and their truth (seeded, deterministic).

A small electric oven: a heater driven 0 - 100 % (PWM duty, the actuator), a load inside, and a
temperature sensor (°C) read once per second. Three loads (empty, half, full) slow the process
and lengthen the transport delay between heater and sensor. The truth per load::

    G(s) = K exp(-s Td) / ((tau1 s + 1)(tau2 s + 1))       (°C per %)

tau1 (minutes) is the oven + load heat capacity against the losses, tau2 (seconds) the heater
element and sensor well, Td the transport delay (a whole number of samples at 1 Hz). Operating
point: 40 % duty holds 25 °C (the ambient is lower: 25 - 40 K °C).

Experiments: a maximum-length PRBS (7-bit register, 30 s per symbol) of ±10 % around 40 % over
3600 s (at least 12 time constants tau1; estimation) and a 6-bit PRBS with 40 s symbols over
1800 s (validation).

Noise: equation error A(q) w = e, e = 1e-4 °C (heat-flow disturbances: draughts, ambient),
white measurement noise 3e-4 °C and a resolution of 1e-4 °C (a precision RTD transmitter). More
measurement noise makes ARX least squares meaningless on this heavily oversampled plant (1e-2 °C
of white noise puts a pole on the negative real axis and the DC gain off by a factor two, see
README.md).

Run: ``python data/families/thermal/generate.py`` (writes the CSV files and truth.json beside it).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "thermal"
SEED = 20240502
DT = 1.0  # s
U_MIN, U_MAX = 0.0, 100.0  # %
U0, Y0 = 40.0, 25.0  # %, °C
UNITS = {"input": "%", "output": "°C", "time": "s"}
#: load -> DC gain K (°C/%), tau1 (s), tau2 (s), dead time (s)
PAYLOADS = {
    "empty": {"K_degC_per_percent": 0.22, "tau1_s": 180.0, "tau2_s": 10.0, "dead_time_s": 3.0},
    "half": {"K_degC_per_percent": 0.20, "tau1_s": 240.0, "tau2_s": 12.0, "dead_time_s": 4.0},
    "full": {"K_degC_per_percent": 0.18, "tau1_s": 300.0, "tau2_s": 15.0, "dead_time_s": 5.0},
}
NOISE = {"equation_error_std": 5.0e-5, "sensor_std": 2.0e-4, "quantum": 1.0e-4}
ESTIMATION = {"kind": "prbs", "formula": "u0 + amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 7, "taps": list(c.LFSR_TAPS[7]), "initial_state": 0b1011011, "hold_samples": 30,
              "duration_s": 3600.0, "amplitude": 15.0}
VALIDATION = {"kind": "prbs", "formula": "u0 + amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 6, "taps": list(c.LFSR_TAPS[6]), "initial_state": 0b100101, "hold_samples": 40,
              "duration_s": 1800.0, "amplitude": 15.0}


def transfer_function(p):
    return [p["K_degC_per_percent"]], list(np.polymul([p["tau1_s"], 1.0], [p["tau2_s"], 1.0]))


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
        recs = {}
        for kind, u, exc in (("estimation", u_est, ESTIMATION), ("validation", u_val, VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            y, info = c.measure_open_loop(num, den, p["dead_time_s"], DT, u, U0, Y0, NOISE, rng)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": exc, **info}
        payloads[name] = c.payload_doc(
            description=f"electric oven, {name} load",
            physical={**p, "ambient_degC": Y0 - p["K_degC_per_percent"] * U0},
            num=num, den=den, dead_time_s=p["dead_time_s"], units=UNITS, u0=U0, y0=Y0,
            u_min=U_MIN, u_max=U_MAX, dt=DT, noise=NOISE, recordings=recs)
    title = "Electric oven (thermal process with dead time), 1 Hz, three loads"
    doc = c.truth_doc(family=FAMILY, title=title, seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
