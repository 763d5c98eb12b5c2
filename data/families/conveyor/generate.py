"""Regenerate the belt-conveyor speed recordings and their truth (seeded, deterministic).

A belt conveyor driven by a DC gear motor through a PWM amplifier (0 - 12 V command); the belt
speed (m/s) is read by a tachometer roller at 200 Hz. Three belt loads (light, medium, heavy
goods on the belt) add inertia: the mechanical time constant grows and the belt-compliance mode
(motor inertia against the load on an elastic belt) moves down. The truth per load::

    G(s) = K wn^2 / ((tau_m s + 1)(s^2 + 2 zeta wn s + wn^2))      (m/s per V), no dead time

The static line is ``y = K (u - u_start)`` with u_start = 1.5 V: below about 1.5 V the motor
cannot overcome the belt's stiction and the belt does not move (not modelled: every experiment
stays well above it). Operating point mid-range: u0 = 6.5 V, y0 = K (u0 - u_start) = 1.2 m/s;
the speed span is 0 - 2.4 m/s (1.5 - 11.5 V).

Experiments (open loop): a linear sine chirp 0.1 -> 15 Hz over 15 s, ±3 V around u0
(estimation), and a random-phase multisine 0.2 - 12 Hz, 10 s, ±3 V (validation).

Noise: a real tachometer's, no equation error: white Gaussian sensor noise of 0.024 m/s (1 % of
the 2.4 m/s span: brush ripple and electrical noise) and a 1e-4 m/s ADC resolution. This is the
noise model under which ARX least squares is *not* consistent (the equation error is coloured by
A(q)); see README.md.

Run: ``python data/families/conveyor/generate.py [OUT_DIR]`` (writes the CSV files and
truth.json beside it, or into OUT_DIR).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "conveyor"
SEED = 20240601
DT = 0.005  # s, 200 Hz
U_MIN, U_MAX = 0.0, 12.0  # V
K = 0.24  # (m/s)/V
U_START = 1.5  # V, the belt starts moving above this command
U0 = 6.5  # V
Y0 = K * (U0 - U_START)  # m/s (1.2)
SPAN = (0.0, 2.4)  # m/s, the speed range of the conveyor
UNITS = {"input": "V", "output": "m/s", "time": "s"}
#: load -> mechanical time constant tau_m (s), belt-compliance mode wn (rad/s), damping zeta
PAYLOADS = {
    "light": {"tau_m_s": 0.10, "wn_rad_s": 45.0, "zeta": 0.3},
    "medium": {"tau_m_s": 0.15, "wn_rad_s": 38.0, "zeta": 0.3},
    "heavy": {"tau_m_s": 0.22, "wn_rad_s": 32.0, "zeta": 0.3},
}
NOISE = {"equation_error_std": 0.0, "sensor_std": 0.01 * (SPAN[1] - SPAN[0]), "quantum": 1.0e-4}
ESTIMATION = {"kind": "chirp", "formula": "u0 + amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.1, "f1_hz": 15.0, "duration_s": 15.0, "amplitude": 3.0}
VALIDATION = {"kind": "multisine",
              "formula": "u0 + sum of log-spaced sines, random phases, scaled to peak amplitude",
              "f_lo_hz": 0.2, "f_hi_hz": 12.0, "count": 16, "duration_s": 10.0, "amplitude": 3.0}


def transfer_function(p):
    wn, z, tau = p["wn_rad_s"], p["zeta"], p["tau_m_s"]
    return [K * wn**2], list(np.polymul([tau, 1.0], [1.0, 2 * z * wn, wn**2]))


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    t_est = DT * np.arange(int(round(ESTIMATION["duration_s"] / DT)))
    t_val = DT * np.arange(int(round(VALIDATION["duration_s"] / DT)))
    u_est = c.rounded(U0 + c.chirp(t_est, ESTIMATION["f0_hz"], ESTIMATION["f1_hz"],
                                   ESTIMATION["duration_s"], ESTIMATION["amplitude"]))
    ms, freqs, phases = c.multisine(t_val, VALIDATION["f_lo_hz"], VALIDATION["f_hi_hz"],
                                    VALIDATION["count"], VALIDATION["amplitude"], rng)
    u_val = c.rounded(U0 + ms)
    validation = {**VALIDATION, "frequencies_hz": freqs, "phases_rad": phases}
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        recs = {}
        for kind, u, exc in (("estimation", u_est, ESTIMATION), ("validation", u_val, validation)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            y, info = c.measure_open_loop(num, den, 0.0, DT, u, U0, Y0, NOISE, rng)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": exc, **info}
        payloads[name] = c.payload_doc(
            description=f"belt conveyor speed loop, {name} load",
            physical={"K_m_s_per_V": K, "u_start_V": U_START, **p, "speed_span_m_s": list(SPAN)},
            num=num, den=den, dead_time_s=0.0, units=UNITS, u0=U0, y0=Y0, u_min=U_MIN, u_max=U_MAX,
            dt=DT, noise=NOISE, recordings=recs)
        payloads[name]["noise"]["model"] = c.SENSOR_NOISE_MODEL
        payloads[name]["noise"]["sensor_std_percent_of_span"] = 1.0
    doc = c.truth_doc(family=FAMILY, title="Belt conveyor speed loop, 200 Hz, three belt loads, "
                                           "tachometer noise", seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
