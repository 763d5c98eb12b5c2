"""Regenerate the level-tank recordings (taken in closed loop) and their truth.

A process-trainer tank: a centrifugal pump (command 0 - 100 %) fills a vertical tank through a
pipe; a metering pump draws a constant flow from the bottom, so the tank integrates the flow
difference (no self-regulation). The level (m, 0 - 2 m) is read by a pressure transmitter at
10 Hz. Three tanks of different cross-sections (narrow, medium, wide: the payloads) change the
integrator gain. The truth per tank::

    G(s) = k_i exp(-Td s) / (s (tau_p s + 1))        (m per %), Td = 0.3 s (3 samples)

k_i = q_pump / (100 area) (m/s per %), tau_p the pump's spin-up lag, Td the transport delay of
the fill pipe. Operating point: u0 = 40 % balances the metering pump's draw-off; y0 = 1.0 m.

An integrating plant cannot be run open loop for long: it drifts to a limit. The operator runs
the tank under a P controller (the same for all tanks, ``recording_loop`` in truth.json)::

    u[k] = u0 + Kc (r[k] - y[k]) + x[k],       Kc = 150 % per m

with a few set-point steps in r (1.0 -> 1.15 -> 1.0 -> 0.9 -> 1.0 m) and a dither x added to the
controller output: a maximum-length PRBS (8-bit, ±5 %, 1.2 s per symbol, 300 s) for the
estimation recording, a chirp 0.005 -> 0.3 Hz (±5 %, 200 s, set point 1.0 -> 1.1 -> 1.0 m) for
validation. The controller reads y[k] and sets u[k] at the same instant. The recordings hold
what the operator logged: the pump command u, the measured level y and the set point r (an
extra column ``r`` after y).

Noise: output error only (no equation error): white Gaussian sensor noise of 0.01 m (0.5 % of
the 2 m span: surface ripple and transmitter noise) and a 1 mm resolution; the controller sees
the noisy level, so the input is correlated with the sensor noise (closed loop).

Run: ``python data/families/level_tank/generate.py [OUT_DIR]``.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "level_tank"
SEED = 20240602
DT = 0.1  # s, 10 Hz
U_MIN, U_MAX = 0.0, 100.0  # %
U0, Y0 = 40.0, 1.0  # %, m
SPAN = (0.0, 2.0)  # m
UNITS = {"input": "%", "output": "m", "time": "s"}
DEAD_TIME = 0.3  # s
TAU_P = 1.5  # s
Q_PUMP = 1.5e-3  # m^3/s at 100 %
#: tank -> cross-section (m^2)
PAYLOADS = {
    "narrow": {"area_m2": 0.015},
    "medium": {"area_m2": 0.020},
    "wide": {"area_m2": 0.030},
}
NOISE = {"equation_error_std": 0.0, "sensor_std": 0.005 * (SPAN[1] - SPAN[0]), "quantum": 1.0e-3}
KC = 150.0  # % per m
ESTIMATION = {"kind": "prbs", "formula": "amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 8, "taps": list(c.LFSR_TAPS[8]), "initial_state": 0b10110101, "hold_samples": 12,
              "duration_s": 300.0, "amplitude": 5.0,
              "setpoint_steps": [[0.0, 1.0], [60.0, 1.15], [130.0, 1.0], [200.0, 0.9], [260.0, 1.0]]}
VALIDATION = {"kind": "chirp", "formula": "amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.005, "f1_hz": 0.3, "duration_s": 200.0, "amplitude": 5.0,
              "setpoint_steps": [[0.0, 1.0], [40.0, 1.1], [120.0, 1.0]]}


def transfer_function(p):
    k_i = Q_PUMP / (100.0 * p["area_m2"])
    return [k_i], [TAU_P, 1.0, 0.0]


def dither(spec, t):
    if spec["kind"] == "chirp":
        return c.chirp(t, spec["f0_hz"], spec["f1_hz"], spec["duration_s"], spec["amplitude"])
    return c.prbs(t.size, spec["bits"], spec["hold_samples"], spec["amplitude"], state=spec["initial_state"])


def setpoint(spec, t):
    r = np.empty_like(t)
    for t0, val in spec["setpoint_steps"]:
        r[t >= t0 - 1e-9] = val
    return r


def run_loop(a, b, r, x, v):
    """The operator's loop at the recording rate; returns (u applied, y recorded), absolute."""
    n = x.size
    dy = np.zeros(n)  # true deviation level
    du = np.zeros(n)  # applied deviation pump command
    y_meas = np.zeros(n)
    for k in range(n):
        acc = 0.0
        for i in range(1, a.size):
            if k - i >= 0:
                acc -= a[i] * dy[k - i]
        for j in range(1, b.size):
            if k - j >= 0:
                acc += b[j] * du[k - j]
        dy[k] = acc
        y_meas[k] = float(c.fmt(c.quantize(Y0 + dy[k] + v[k], NOISE["quantum"])))
        u_k = float(c.fmt(U0 + KC * (r[k] - y_meas[k]) + x[k]))
        if not U_MIN <= u_k <= U_MAX:
            raise AssertionError("the operator's loop saturated; lower the dither or the set-point steps")
        du[k] = u_k - U0
    return U0 + du, y_meas, dy


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    loop = {
        "controller": "proportional, the operator's: u[k] = u0 + Kc (r[k] - y[k]) + x[k]",
        "Kc_percent_per_m": KC,
        "law": ("y[k] the recorded (noisy, quantized) level, r[k] the logged set point (column r), "
                "x[k] the dither of the recording (excitation); u[k] is rounded to 7 significant "
                "digits (what the log holds), applied at t = k dt (no computation delay) and held "
                "one sample; the limits were never reached"),
        "feedforward": U0,
        "dither_added_to": "controller output",
        "logged_columns": ["time", "u", "y", "r"],
    }
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        a, b = c.arx_of_truth(num, den, DEAD_TIME, DT)
        size = max(a.size, b.size)
        char = np.pad(a, (0, size - a.size)) + KC * np.pad(b, (0, size - b.size))
        rho = float(np.max(np.abs(np.roots(char))))
        if not rho < 1.0:
            raise AssertionError(f"{name}: the operator's P controller does not stabilize the loop")
        recs = {}
        for kind, spec in (("estimation", ESTIMATION), ("validation", VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            t = DT * np.arange(int(round(spec["duration_s"] / DT)))
            x, r = dither(spec, t), setpoint(spec, t)
            v = NOISE["sensor_std"] * rng.standard_normal(t.size)
            u, y, dy = run_loop(a, b, r, x, v)
            c.write_csv_columns(folder / path, DT, {"u": u, "y": y, "r": r})
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": spec,
                          **c.noise_figures(y, dy, Y0),
                          "y_min": float(y.min()), "y_max": float(y.max()),
                          "u_min": float(u.min()), "u_max": float(u.max())}
        k_i = num[0]
        payloads[name] = c.payload_doc(
            description=f"level tank with a fixed draw-off, {name} cross-section, in closed loop",
            physical={**p, "pump_flow_m3_s_at_100_percent": Q_PUMP, "k_i_m_per_s_per_percent": k_i,
                      "pump_lag_s": TAU_P, "transport_delay_s": DEAD_TIME, "level_span_m": list(SPAN)},
            num=num, den=den, dead_time_s=DEAD_TIME, units=UNITS, u0=U0, y0=Y0, u_min=U_MIN,
            u_max=U_MAX, dt=DT, noise=NOISE, recordings=recs,
            extra={"recording_loop": {**loop, "closed_loop_spectral_radius": rho,
                                      "loop_crossover_rad_s": KC * k_i}})
        payloads[name]["noise"]["model"] = c.CLOSED_LOOP_SENSOR_NOISE_MODEL
        payloads[name]["noise"]["sensor_std_percent_of_span"] = 0.5
    doc = c.truth_doc(family=FAMILY, title="Level tank (integrating, 0.3 s transport delay), 10 Hz, "
                                           "three cross-sections, recorded in closed loop",
                      seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
