"""Regenerate the mixed-sample-time motor recordings and their truth (seeded, deterministic).

A small DC motor (±10 V through a linear amplifier), speed (rad/s) from an encoder. Three
flywheels (light, medium, heavy: the payloads). The recordings were made on different days with
different loggers: ``light`` and ``heavy`` at 200 Hz, ``medium`` at 100 Hz (estimation and
validation recording alike); the controller is to run at 100 Hz. The truth per payload::

    G(s) = K / ((tau_m s + 1)(tau_e s + 1))        (rad/s per V), no dead time

tau_m: mechanical (grows with the flywheel), tau_e: electrical. Operating point u0 = 4 V,
y0 = K u0 = 80 rad/s (speed positive throughout the experiments: no friction reversal).

Experiments (open loop): a linear chirp 0.2 -> 10 Hz over 10 s, ±3 V around u0 (estimation);
a random-phase multisine 0.3 - 8 Hz, 6 s, ±3 V (validation); each at its recording's rate.

Noise: no equation error; white Gaussian sensor noise of 1 rad/s (0.5 % of the 0 - 200 rad/s
span) and a 0.01 rad/s resolution.

Run: ``python data/families/mixed_rates/generate.py [OUT_DIR]``.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "mixed_rates"
SEED = 20240604
CONTROLLER_DT = 0.01  # s, the common rate the controller runs at
U_MIN, U_MAX = -10.0, 10.0  # V
K = 20.0  # (rad/s)/V
U0 = 4.0  # V
Y0 = K * U0  # rad/s
SPAN = (0.0, 200.0)  # rad/s
UNITS = {"input": "V", "output": "rad/s", "time": "s"}
TAU_E = 0.01  # s
#: payload -> mechanical time constant (s), recording sample time (s)
PAYLOADS = {
    "light": {"tau_m_s": 0.15, "dt_s": 0.005},
    "medium": {"tau_m_s": 0.25, "dt_s": 0.01},
    "heavy": {"tau_m_s": 0.40, "dt_s": 0.005},
}
NOISE = {"equation_error_std": 0.0, "sensor_std": 0.005 * (SPAN[1] - SPAN[0]), "quantum": 0.01}
ESTIMATION = {"kind": "chirp", "formula": "u0 + amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.2, "f1_hz": 10.0, "duration_s": 10.0, "amplitude": 3.0}
VALIDATION = {"kind": "multisine",
              "formula": "u0 + sum of log-spaced sines, random phases, scaled to peak amplitude",
              "f_lo_hz": 0.3, "f_hi_hz": 8.0, "count": 14, "duration_s": 6.0, "amplitude": 3.0}


def transfer_function(p):
    return [K], list(np.polymul([p["tau_m_s"], 1.0], [TAU_E, 1.0]))


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    payloads = {}
    for name, p in PAYLOADS.items():
        dt = p["dt_s"]
        num, den = transfer_function(p)
        t_est = dt * np.arange(int(round(ESTIMATION["duration_s"] / dt)))
        t_val = dt * np.arange(int(round(VALIDATION["duration_s"] / dt)))
        u_est = c.rounded(U0 + c.chirp(t_est, ESTIMATION["f0_hz"], ESTIMATION["f1_hz"],
                                       ESTIMATION["duration_s"], ESTIMATION["amplitude"]))
        ms, freqs, phases = c.multisine(t_val, VALIDATION["f_lo_hz"], VALIDATION["f_hi_hz"],
                                        VALIDATION["count"], VALIDATION["amplitude"], rng)
        u_val = c.rounded(U0 + ms)
        validation = {**VALIDATION, "frequencies_hz": freqs, "phases_rad": phases}
        recs = {}
        for kind, u, exc in (("estimation", u_est, ESTIMATION), ("validation", u_val, validation)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            y, info = c.measure_open_loop(num, den, 0.0, dt, u, U0, Y0, NOISE, rng)
            c.write_csv(folder / path, dt, u, y)
            recs[kind] = {"path": path, "dt": dt, "samples": int(u.size), "excitation": exc, **info}
        a_c, b_c = c.arx_of_truth(num, den, 0.0, CONTROLLER_DT)
        payloads[name] = c.payload_doc(
            description=f"DC motor speed, {name} flywheel, recorded at {1 / dt:g} Hz",
            physical={"K_rad_s_per_V": K, "tau_m_s": p["tau_m_s"], "tau_e_s": TAU_E,
                      "speed_span_rad_s": list(SPAN)},
            num=num, den=den, dead_time_s=0.0, units=UNITS, u0=U0, y0=Y0, u_min=U_MIN, u_max=U_MAX,
            dt=dt, noise=NOISE, recordings=recs,
            extra={"sampled_at_controller_dt": {"dt": CONTROLLER_DT, "a": a_c, "b": b_c, "nk": 1,
                                                "comment": "the same plant at the controller's "
                                                           "sample time (config controller.dt)"}})
        payloads[name]["noise"]["model"] = c.SENSOR_NOISE_MODEL
        payloads[name]["noise"]["sensor_std_percent_of_span"] = 0.5
    doc = c.truth_doc(family=FAMILY, title="DC motor speed, three flywheels recorded at 200 / 100 / 200 Hz "
                                           "(mixed sample times), controller at 100 Hz",
                      seed=SEED, payloads=payloads,
                      notes=["recording_dt differs between payloads: light and heavy at 0.005 s, "
                             "medium at 0.01 s; every recording's dt is in recordings.<kind>.dt"])
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
