"""Regenerate the open-loop-unstable recordings (taken in closed loop) and their truth.

An inverted pendulum balanced by a direct-drive DC motor at its pivot (±10 V through a PWM
amplifier), angle (rad) read by an encoder at 100 Hz. Three pendulum rods (short, medium, long:
the payloads) give one unstable real pole p of 3.8 / 3.1 / 2.5 rad/s. The truth per payload::

    G(s) = b / ((tau_a s + 1)(s - p)(s + p + c))        (rad per V), no dead time

b: torque per volt over inertia (rad/s^2 per V), c: viscous + back-EMF damping (1/s), tau_a:
amplifier/current-loop lag. Operating point: upright, where the angle sensor reads y0 = 0.03 rad
(mounting offset) and u0 = 0.2 V balances the cable's torque.

An unstable plant cannot be recorded in open loop: the pendulum falls within a second. The
engineer balances it with a simple PD controller (filtered derivative, Tustin at 100 Hz; the
same controller for all rods, documented in truth.json under ``recording_loop``) and adds the
excitation to the controller's output. The recording holds what the plant saw and gave: the
applied input u and the measured angle y. Estimation excitation: a 9-bit PRBS of ±0.8 V,
0.05 s per symbol, 40 s; validation: a chirp 0.1 -> 5 Hz, ±1 V, 20 s. (A slow chirp is a poor
closed-loop estimation signal: it is predictable from its own past, so a high-order ARX model
with a feedthrough term can fit the controller's inverse instead of the plant; see README.md.)

Noise: equation error (the ARX model is exact: A(q)(y - y0) = B(q)(u - u0) + e, e = 2e-5 rad;
floor vibration and air currents through the plant's own dynamics) and an encoder resolution of
1e-5 rad; the controller sees the quantized angle. Direct least-squares identification from
closed-loop data is consistent for exactly this noise structure (Ljung, *System
Identification*, 2nd ed., sec. 13.4) as long as the excitation is persistent.

Run: ``python data/families/unstable/generate.py`` (writes the CSV files and truth.json beside it).
"""

import sys
from pathlib import Path

import numpy as np
from scipy.signal import cont2discrete

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import common as c  # noqa: E402

FAMILY = "unstable"
SEED = 20240504
DT = 0.01  # s, 100 Hz
U_MIN, U_MAX = -10.0, 10.0  # V
U0, Y0 = 0.2, 0.03  # V, rad
UNITS = {"input": "V", "output": "rad", "time": "s"}
TAU_A = 0.015  # s, amplifier lag
DAMPING_C = 0.5  # 1/s
#: payload -> unstable pole p (rad/s), input gain b (rad/s^2 per V)
PAYLOADS = {
    "short": {"p_rad_s": 3.8, "b_rad_s2_per_V": 4.0},
    "medium": {"p_rad_s": 3.1, "b_rad_s2_per_V": 3.2},
    "long": {"p_rad_s": 2.5, "b_rad_s2_per_V": 2.5},
}
NOISE = {"equation_error_std": 2.0e-5, "sensor_std": 0.0, "quantum": 1.0e-5}
KP, KD, TF = 12.0, 1.5, 0.02  # V/rad, V s/rad, s
ESTIMATION = {"kind": "prbs", "formula": "amplitude * (2*bit - 1), maximum-length LFSR, each bit held",
              "bits": 9, "taps": list(c.LFSR_TAPS[9]), "initial_state": 0b101100111, "hold_samples": 5,
              "duration_s": 40.0, "amplitude": 0.8}
VALIDATION = {"kind": "chirp", "formula": "amplitude*sin(2*pi*(f0*t + (f1 - f0)*t^2/(2*duration)))",
              "f0_hz": 0.1, "f1_hz": 5.0, "duration_s": 20.0, "amplitude": 1.0}


def transfer_function(p):
    pp = p["p_rad_s"]
    den = np.polymul([TAU_A, 1.0], [1.0, DAMPING_C, -pp * (pp + DAMPING_C)])
    return [p["b_rad_s2_per_V"]], list(den)


def controller():
    """PD with filtered derivative, C(s) = Kp + Kd s / (Tf s + 1), Tustin at DT."""
    num_s = [KP * TF + KD, KP]
    nz, dz, _ = cont2discrete((num_s, [TF, 1.0]), DT, method="bilinear")
    nz, dz = np.ravel(nz), np.ravel(dz)
    return nz / dz[0], dz / dz[0]


def excitation(spec):
    n = int(round(spec["duration_s"] / DT))
    if spec["kind"] == "chirp":
        return c.chirp(DT * np.arange(n), spec["f0_hz"], spec["f1_hz"], spec["duration_s"], spec["amplitude"])
    return c.prbs(n, spec["bits"], spec["hold_samples"], spec["amplitude"], state=spec["initial_state"])


def run_loop(a, b, cn, cd, w, e, v):
    """The loop at the recording rate; returns (u applied, y recorded), absolute units."""
    n = w.size
    dy = np.zeros(n)  # true deviation output
    du = np.zeros(n)  # applied deviation input
    err = np.zeros(n)  # controller input r - y_measured
    out = np.zeros(n)  # controller output v
    y_meas = np.zeros(n)
    for k in range(n):
        acc = e[k]
        for i in range(1, a.size):
            if k - i >= 0:
                acc -= a[i] * dy[k - i]
        for j in range(1, b.size):
            if k - j >= 0:
                acc += b[j] * du[k - j]
        dy[k] = acc
        y_meas[k] = float(c.fmt(c.quantize(Y0 + dy[k] + v[k], NOISE["quantum"])))
        err[k] = Y0 - y_meas[k]
        acc = cn[0] * err[k]
        for j in range(1, cn.size):
            if k - j >= 0:
                acc += cn[j] * err[k - j]
        for i in range(1, cd.size):
            if k - i >= 0:
                acc -= cd[i] * out[k - i]
        out[k] = acc
        u_k = float(c.fmt(U0 + out[k] + w[k]))
        if not U_MIN <= u_k <= U_MAX:
            raise AssertionError("the recording loop saturated; lower the excitation")
        du[k] = u_k - U0
    return U0 + du, y_meas


def main(folder: Path | None = None) -> None:
    folder = Path(folder) if folder else Path(__file__).resolve().parent
    rng = np.random.default_rng(SEED)
    cn, cd = controller()
    loop = {
        "controller": "PD with filtered derivative C(s) = Kp + Kd s/(Tf s + 1), Tustin at the recording dt",
        "Kp_V_per_rad": KP, "Kd_V_s_per_rad": KD, "Tf_s": TF,
        "C_num": cn, "C_den": cd,
        "law": ("e[k] = r - y[k] (y[k] the recorded, quantized angle; r = y0); "
                "v[k] = sum_j C_num[j] e[k-j] - sum_{i>=1} C_den[i] v[k-i] (v = e = 0 for k < 0); "
                "u[k] = u0 + v[k] + x[k], x the excitation of the recording; u[k] applied at t = k dt "
                "(no computation delay) and held one sample; the limits were never reached"),
        "setpoint": Y0, "feedforward": U0,
    }
    payloads = {}
    for name, p in PAYLOADS.items():
        num, den = transfer_function(p)
        a, b = c.arx_of_truth(num, den, 0.0, DT)
        p1, p2 = np.convolve(a, cd), np.convolve(b, cn)  # polynomials in q^-1, aligned at q^0
        size = max(p1.size, p2.size)
        char = np.pad(p1, (0, size - p1.size)) + np.pad(p2, (0, size - p2.size))
        rho = float(np.max(np.abs(np.roots(char))))
        if not rho < 1.0:
            raise AssertionError(f"{name}: the documented PD does not stabilize the sampled loop")
        recs = {}
        for kind, spec in (("estimation", ESTIMATION), ("validation", VALIDATION)):
            path = f"{name}.csv" if kind == "estimation" else f"{name}_validation.csv"
            w = excitation(spec)
            e = NOISE["equation_error_std"] * rng.standard_normal(w.size)
            v = NOISE["sensor_std"] * rng.standard_normal(w.size)
            u, y = run_loop(a, b, cn, cd, w, e, v)
            c.write_csv(folder / path, DT, u, y)
            recs[kind] = {"path": path, "samples": int(u.size), "excitation": spec,
                          "y_min": float(y.min()), "y_max": float(y.max()),
                          "u_min": float(u.min()), "u_max": float(u.max())}
        pp = p["p_rad_s"]
        payloads[name] = c.payload_doc(
            description=f"inverted pendulum on a direct-drive motor, {name} rod",
            physical={**p, "damping_c_per_s": DAMPING_C, "amplifier_lag_s": TAU_A,
                      "stable_pole_rad_s": -(pp + DAMPING_C)},
            num=num, den=den, dead_time_s=0.0, units=UNITS, u0=U0, y0=Y0, u_min=U_MIN, u_max=U_MAX,
            dt=DT, noise=NOISE, recordings=recs,
            extra={"recording_loop": {**loop, "closed_loop_spectral_radius": rho}})
        payloads[name]["noise"]["model"] = c.CLOSED_LOOP_NOISE_MODEL
    doc = c.truth_doc(family=FAMILY, title="Inverted pendulum (open-loop unstable), 100 Hz, three rods, "
                                           "recorded in closed loop", seed=SEED, payloads=payloads)
    c.write_json(folder / "truth.json", doc)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
