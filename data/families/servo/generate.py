"""Regenerate the flexible velocity-servo recordings and their truth (seeded, deterministic).

A DC motor drives a load through a compliant coupling; the drive takes a voltage command
(±5 V) and the controller reads the load velocity (rad/s) at 500 Hz. Three payloads (inertia
disks of increasing size) lower the coupling resonance from 80 to 45 rad/s and slow the motor
lag. The truth per payload::

    G(s) = K wn^2 / ((tau s + 1)(s^2 + 2 zeta wn s + wn^2))       (rad/s per V), no dead time

around the operating point u0 = 3 V, y0 = 29 rad/s (the linear model holds in deviation
variables; 3 V would give 30 rad/s without the Coulomb friction that eats 0.1 V). The
excitation keeps the velocity positive (no friction reversal).

Experiments: a linear sine chirp 0.5 -> 30 Hz over 16 s, ±0.5 V around u0 (estimation), and a
random-phase multisine 0.5 - 25 Hz, 8 s (validation).

Noise: equation error A(q) w = e (e: 2e-4 rad/s; load-torque ripple seen through the plant's
poles) and a velocity resolution of 1e-3 rad/s. No white sensor noise beyond that: at 500 Hz the
ARX least-squares fit of this plant is wrecked by white sensor noise of 0.02 rad/s (0.3 % of the
output's standard deviation), see README.md.

Run: ``python data/families/servo/generate.py`` (writes the CSV files and truth.json beside it).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "servo"
SEED = 20240501
DT = 0.002  # s, 500 Hz
U_MIN, U_MAX = -5.0, 5.0  # V
U0, Y0 = 3.0, 29.0  # V, rad/s
UNITS = {"input": "V", "output": "rad/s", "time": "s"}
K = 10.0  # (rad/s)/V, DC gain
#: payload -> motor lag tau (s), coupling resonance wn (rad/s), damping zeta
PAYLOADS = {
    "light": {"tau_s": 0.020, "wn_rad_s": 80.0, "zeta": 0.05},
    "medium": {"tau_s": 0.025, "wn_rad_s": 60.0, "zeta": 0.05},
    "heavy": {"tau_s": 0.032, "wn_rad_s": 45.0, "zeta": 0.05},
}
NOISE = {"equation_error_std": 2.0e-4, "sensor_std": 0.0, "quantum": 1.0e-3}
ESTIMATION = {"kind": "chirp", "formula": "u0 + amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.5, "f1_hz": 30.0, "duration_s": 16.0, "amplitude": 0.5}
VALIDATION = {"kind": "multisine",
              "formula": "u0 + sum of log-spaced sines, random phases, scaled to peak amplitude",
              "f_lo_hz": 0.5, "f_hi_hz": 25.0, "count": 20, "duration_s": 8.0, "amplitude": 0.5}


def transfer_function(p):
    wn, z, tau = p["wn_rad_s"], p["zeta"], p["tau_s"]
    return [K * wn**2], list(np.polymul([tau, 1.0], [1.0, 2 * z * wn, wn**2]))


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    t_est = DT * np.arange(int(round(ESTIMATION["duration_s"] / DT)))
    t_val = DT * np.arange(int(round(VALIDATION["duration_s"] / DT)))
    u_est = c.rounded(U0 + c.chirp(t_est, ESTIMATION["f0_hz"], ESTIMATION["f1_hz"],
                                   ESTIMATION["duration_s"], ESTIMATION["amplitude"]))
    ms, _, _ = c.multisine(t_val, VALIDATION["f_lo_hz"], VALIDATION["f_hi_hz"], VALIDATION["count"],
                           VALIDATION["amplitude"], rng)
    u_val = c.rounded(U0 + ms)
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        recs = {}
        for kind, u, exc in (("estimation", u_est, ESTIMATION), ("validation", u_val, VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            y, info = c.measure_open_loop(num, den, 0.0, DT, u, U0, Y0, NOISE, rng)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": exc, **info}
        payloads[name] = c.payload_doc(
            description=f"flexible velocity servo, {name} payload",
            physical={"K_rad_s_per_V": K, **p, "coulomb_friction_V": 0.1},
            num=num, den=den, dead_time_s=0.0, units=UNITS, u0=U0, y0=Y0, u_min=U_MIN, u_max=U_MAX,
            dt=DT, noise=NOISE, recordings=recs)
    doc = c.truth_doc(family=FAMILY, title="Flexible velocity servo, 500 Hz, three payloads",
                      seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
