"""Regenerate the flexible arm-joint recordings and their truth (seeded, deterministic).

One joint of a light robot arm: a voltage-driven DC motor (±10 V) turns the link through a
harmonic drive; the joint angle (rad) is read at 100 Hz by an output-side absolute encoder,
behind the drive's compliance. Four tip payloads (0 - 3 kg) lower the drive/link resonance from
15 to 8 rad/s and slow the motor. The truth per payload::

    G(s) = K wn^2 / (s (tau s + 1)(s^2 + 2 zeta wn s + wn^2))      (rad per V), no dead time

an integrator (voltage sets the speed), a motor lag and the lightly damped resonance. Operating
point: the pose y0 = 0.6 rad, held by u0 = the voltage that balances the payload's gravity torque
at that pose (0.3 - 0.9 V; per payload). Because of the integrator, only u0 is an equilibrium
condition; y0 is where the experiment started.

Experiments: a linear sine chirp 0.3 -> 5 Hz over 40 s, ±1.5 V around u0 (estimation; the joint
swings between about 0.4 and 1.6 rad) and a random-phase multisine 0.3 - 4 Hz, 20 s
(validation).

Noise: equation error A(q) w = e, e = 3e-7 rad (random load torques; through the integrator it
becomes a slow random walk of a few mrad), encoder resolution 1e-6 rad (22.6 bits/rev), no other
sensor noise. ARX least squares on this integrating, lightly damped plant at 100 Hz is sensitive
to white sensor noise: 1e-4 rad already costs the true-order fit most of its accuracy; the
order search (BIC) compensates with higher orders (README.md).

Run: ``python data/families/arm/generate.py`` (writes the CSV files and truth.json beside it).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "arm"
SEED = 20240503
DT = 0.01  # s, 100 Hz
U_MIN, U_MAX = -10.0, 10.0  # V
Y0 = 0.6  # rad
UNITS = {"input": "V", "output": "rad", "time": "s"}
K = 0.5  # (rad/s)/V, speed per volt
#: payload -> tip mass, motor lag tau (s), resonance wn (rad/s), damping zeta, holding voltage u0 (V)
PAYLOADS = {
    "load_0kg": {"tip_mass_kg": 0.0, "tau_s": 0.05, "wn_rad_s": 15.0, "zeta": 0.05, "u0_V": 0.3},
    "load_1kg": {"tip_mass_kg": 1.0, "tau_s": 0.06, "wn_rad_s": 12.0, "zeta": 0.05, "u0_V": 0.5},
    "load_2kg": {"tip_mass_kg": 2.0, "tau_s": 0.07, "wn_rad_s": 10.0, "zeta": 0.045, "u0_V": 0.7},
    "load_3kg": {"tip_mass_kg": 3.0, "tau_s": 0.08, "wn_rad_s": 8.0, "zeta": 0.04, "u0_V": 0.9},
}
NOISE = {"equation_error_std": 3.0e-7, "sensor_std": 0.0, "quantum": 1.0e-6}
ESTIMATION = {"kind": "chirp", "formula": "u0 + amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.3, "f1_hz": 5.0, "duration_s": 40.0, "amplitude": 1.5}
VALIDATION = {"kind": "multisine",
              "formula": "u0 + sum of log-spaced sines, random phases, scaled to peak amplitude",
              "f_lo_hz": 0.3, "f_hi_hz": 4.0, "count": 12, "duration_s": 20.0, "amplitude": 1.5}


def transfer_function(p):
    wn, z, tau = p["wn_rad_s"], p["zeta"], p["tau_s"]
    return [K * wn**2], list(np.polymul(np.polymul([tau, 1.0], [1.0, 2 * z * wn, wn**2]), [1.0, 0.0]))


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    t_est = DT * np.arange(int(round(ESTIMATION["duration_s"] / DT)))
    t_val = DT * np.arange(int(round(VALIDATION["duration_s"] / DT)))
    du_est = c.chirp(t_est, ESTIMATION["f0_hz"], ESTIMATION["f1_hz"], ESTIMATION["duration_s"],
                     ESTIMATION["amplitude"])
    du_val, _, _ = c.multisine(t_val, VALIDATION["f_lo_hz"], VALIDATION["f_hi_hz"], VALIDATION["count"],
                               VALIDATION["amplitude"], rng)
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        u0 = p["u0_V"]
        recs = {}
        for kind, du, exc in (("estimation", du_est, ESTIMATION), ("validation", du_val, VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            u = c.rounded(u0 + du)
            y, info = c.measure_open_loop(num, den, 0.0, DT, u, u0, Y0, NOISE, rng)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": exc, **info}
        physical = {"K_rad_s_per_V": K, **{k: v for k, v in p.items() if k != "u0_V"}}
        payloads[name] = c.payload_doc(
            description=f"flexible arm joint, {p['tip_mass_kg']:g} kg tip payload",
            physical=physical, num=num, den=den, dead_time_s=0.0, units=UNITS, u0=u0, y0=Y0,
            u_min=U_MIN, u_max=U_MAX, dt=DT, noise=NOISE, recordings=recs,
            extra={"operating_point_note": "integrating plant: u0 holds the joint still at any angle; "
                                           "y0 is the pose the experiment started from"})
    title = "Flexible arm joint (integrating, lightly damped), 100 Hz, four payloads"
    doc = c.truth_doc(family=FAMILY, title=title, seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
