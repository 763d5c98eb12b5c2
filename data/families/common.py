"""Shared machinery of the plant-family generators (numpy / scipy only).

Each ``data/families/<name>/generate.py`` imports this file from its parent folder. Nothing here
imports the project's package code, so the recordings and their truth do not share code with what
they test.

Simulation model (the same for every family)
--------------------------------------------
The true plant is a continuous transfer function with an input dead time, in deviation variables
around an operating point ``(u0, y0)``::

    y(t) - y0 = G(s) e^{-s Td} (u(t) - u0),     G(s) = num(s) / den(s)   (strictly proper)

The input is held constant between samples (ZOH), ``u(t) = u[k]`` on ``[t_k, t_k + dt)``, and
``y[k]`` is the output at ``t_k``, sampled *before* ``u[k]`` takes effect. The plant rests at the
operating point for ``t < 0``. The exact sampled plant is then an ARX difference equation::

    A(q) (y[k] - y0) = B(q) (u[k] - u0) + e[k]
    A(q) = prod_i (1 - exp(p_i dt) q^-1)     (p_i: roots of den)

with ``B(q) = b_1 q^-1 + b_2 q^-2 + ...`` from the zero-order-hold discretization with the dead
time split as ``Td = m dt + tau`` (``0 <= tau < dt``): on ``[t_k, t_k + tau)`` the delayed input
is ``u[k-m-1]``, on ``[t_k + tau, t_{k+1})`` it is ``u[k-m]`` (Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, sec. 4.3.4). ``e[k]`` is the equation-error noise: white,
Gaussian, of a documented standard deviation. It models process disturbances seen through the
plant's own poles (the noise model for which ARX least squares is consistent). Sensor noise (white,
Gaussian) and quantization are added to the output afterwards, as a sensor would.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter, ss2tf, tf2ss

#: Significant digits of u and y in the CSV files.
CSV_DIGITS = 7


# ----------------------------------------------------------------------------------------------
# exact ZOH with dead time, as an ARX difference equation
# ----------------------------------------------------------------------------------------------
def _hold_integral(A, B, h):
    """Van Loan: (exp(A h), int_0^h exp(A s) ds B) from one matrix exponential."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def arx_of_truth(num, den, dead_time_s, dt):
    """Exact ZOH sampling of ``num/den * exp(-s Td)`` as ARX polynomials.

    Returns
    -------
    a : ndarray, shape (n + 1,)
        Monic ``A(q)`` coefficients ``[1, a1, ..., an]``.
    b : ndarray, shape (L,)
        ``B(q)`` coefficients in powers of ``q^-1`` starting at ``q^0`` (``b[0] = 0``: the
        sample is taken before the hold changes).
    """
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    if num.size >= den.size:
        raise ValueError("the truth must be strictly proper")
    A, B, C, D = tf2ss(num, den)
    n = A.shape[0]
    m = int(np.floor(dead_time_s / dt + 1e-12))
    tau = dead_time_s - m * dt
    if tau < 1e-12 * dt:
        tau = 0.0
    Phi = expm(A * dt)
    E_late, G0 = _hold_integral(A, B, dt - tau)  # u[k-m] acts over the end of the interval
    G1 = np.zeros_like(G0)
    if tau > 0.0:
        _, I_early = _hold_integral(A, B, tau)
        G1 = E_late @ I_early  # u[k-m-1] acts over its first tau seconds
    a = np.real(np.poly(np.exp(np.roots(den) * dt)))
    # x[k+1] = Phi x + G0 u[k-m] + G1 u[k-m-1];  y = C x  ->  numerators over det(zI - Phi)
    n0, den_ss = ss2tf(Phi, G0, C, np.zeros((1, 1)))
    if not np.allclose(den_ss, a, rtol=0, atol=1e-9):
        raise AssertionError("char. polynomial of Phi differs from the mapped poles")
    n1, _ = ss2tf(Phi, G1, C, np.zeros((1, 1)))
    n0, n1 = n0.ravel(), n1.ravel()  # length n + 1, leading coefficient 0 (strictly proper)
    b = np.zeros(n + m + 2)
    b[m : m + n + 1] += n0  # z^-n * (n0 z^n + ...) * z^-m: first term at q^-(m+1)
    b[m + 1 : m + n + 2] += n1
    return a, np.trim_zeros(b, "b") if np.any(b) else b


def simulate_open_loop(a, b, du, e):
    """Deviation output of ``A(q) dy = B(q) du + e`` from rest."""
    return lfilter(b, a, du) + lfilter([1.0], a, e)


# ----------------------------------------------------------------------------------------------
# excitation signals
# ----------------------------------------------------------------------------------------------
def chirp(t, f0_hz, f1_hz, duration_s, amplitude):
    """Linear sine chirp ``A sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T)))`` (starts at 0)."""
    return amplitude * np.sin(2 * np.pi * (f0_hz * t + (f1_hz - f0_hz) * t**2 / (2 * duration_s)))


def multisine(t, f_lo_hz, f_hi_hz, count, amplitude, rng):
    """Sum of ``count`` log-spaced sines with random phases, scaled to peak ``amplitude``."""
    f = np.geomspace(f_lo_hz, f_hi_hz, count)
    ph = rng.uniform(0.0, 2 * np.pi, count)
    s = np.sin(2 * np.pi * f[:, None] * t[None, :] + ph[:, None]).sum(axis=0)
    return amplitude * s / np.max(np.abs(s)), f, ph


#: Primitive feedback taps of Fibonacci LFSRs (1-based bit positions), maximum-length sequences.
LFSR_TAPS = {6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7)}


def prbs(n_samples, bits, hold, amplitude, state=1):
    """Maximum-length PRBS of ``2^bits - 1`` symbols, each held ``hold`` samples, ``±amplitude``."""
    reg = [(state >> i) & 1 for i in range(bits)]
    taps = LFSR_TAPS[bits]
    out = []
    while len(out) * hold < n_samples:
        out.append(reg[-1])
        fb = 0
        for tp in taps:
            fb ^= reg[tp - 1]
        reg = [fb] + reg[:-1]
    s = np.repeat(2.0 * np.array(out, float) - 1.0, hold)[:n_samples]
    return amplitude * s


# ----------------------------------------------------------------------------------------------
# sensor and files
# ----------------------------------------------------------------------------------------------
def quantize(y, quantum):
    return np.round(y / quantum) * quantum if quantum > 0 else y


def fmt(v):
    """7 significant digits, no trailing noise (``-0`` printed as ``0``)."""
    s = f"{v:.{CSV_DIGITS}g}"
    return "0" if s in ("-0", "0") else s


def write_csv(path: Path, dt, u, y, header_comment=None):
    decimals = max(0, int(np.ceil(-np.log10(dt) - 1e-9)))
    lines = []
    if header_comment:
        lines += [f"# {ln}" for ln in header_comment.splitlines()]
    lines.append("time,u,y")
    for k, (uk, yk) in enumerate(zip(u, y, strict=True)):
        lines.append(f"{k * dt:.{decimals}f},{fmt(uk)},{fmt(yk)}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def rounded(x):
    """What the CSV holds (for values the generator reuses, e.g. the closed-loop input)."""
    return np.array([float(fmt(v)) for v in np.atleast_1d(x)])


def write_json(path: Path, doc):
    Path(path).write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n", encoding="utf-8")


def poles_info(den):
    """Poles as [re, im] pairs with natural frequency and damping (for the README / truth)."""
    out = []
    for p in sorted(np.roots(den), key=lambda z: (abs(z), z.imag)):
        if p.imag < -1e-12:
            continue
        wn = abs(p)
        out.append({"pole": [float(p.real), float(p.imag)], "wn_rad_s": float(wn),
                    "damping": float(-p.real / wn) if wn > 0 else None})
    return out


def clean(x, digits=12):
    """Floats rounded to ``digits`` significant digits for the JSON (stable text)."""
    if isinstance(x, dict):
        return {k: clean(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v, digits) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(f"{float(x):.{digits}g}")
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return clean(x.tolist(), digits)
    return x


# ----------------------------------------------------------------------------------------------
# one open-loop experiment and the truth document
# ----------------------------------------------------------------------------------------------
NOISE_MODEL = (
    "y[k] = quantize(y0 + y_plant[k] + w[k] + v[k], quantum), where y_plant is the noise-free "
    "response of the truth to u - u0 from rest, w is the equation-error noise, A(q) w[k] = e[k] "
    "(e white Gaussian with std equation_error_std, A the monic polynomial of the sampled truth's "
    "poles at the recording dt, A(q) = prod_i (1 - exp(p_i dt) q^-1), from rest at k = 0), and v "
    "white Gaussian sensor noise with std sensor_std; quantize rounds to a multiple of quantum. "
    "Equivalently A(q)(y - y0) = B(q)(u - u0) + e + A(q)(v + quantization error)."
)
CLOSED_LOOP_NOISE_MODEL = (
    "the true output obeys A(q)(y_true[k] - y0) = B(q)(u[k] - u0) + e[k] exactly (the sampled "
    "truth driven by the recorded input plus equation-error noise e, white Gaussian with std "
    "equation_error_std, from rest at k = 0); the recorded y[k] = quantize(y_true[k] + v[k], "
    "quantum) with v white Gaussian sensor noise of std sensor_std; the controller sees the "
    "recorded y[k]."
)
TIMING = (
    "u[k] is held on [k dt, (k+1) dt) (zero-order hold); y[k] is the output at t = k dt, sampled "
    "before u[k] takes effect, so y[k] depends on u[k-1], u[k-2], ... only (ARX nk = 1 without "
    "dead time; nk = 1 + floor(dead_time_s / dt) with it)"
)
MODEL = (
    "y(t) - y0 = num(s)/den(s) * exp(-s * dead_time_s) * (u(t) - u0); num and den in descending "
    "powers of s; the plant rests at the operating point (u = u0, y = y0) for t < 0"
)


def measure_open_loop(num, den, dead_time_s, dt, u, u0, y0, noise, rng):
    """Recorded output for the absolute input ``u`` (see :data:`NOISE_MODEL`).

    Returns ``(y, info)`` with the noise-free response and realised noise figures in ``info``.
    """
    a, b = arx_of_truth(num, den, dead_time_s, dt)
    n = u.size
    e = noise["equation_error_std"] * rng.standard_normal(n)
    v = noise["sensor_std"] * rng.standard_normal(n)
    y_plant = lfilter(b, a, u - u0)
    w = lfilter([1.0], a, e)
    y = quantize(y0 + y_plant + w + v, noise["quantum"])
    y = rounded(y)  # exactly what the CSV holds
    resid = y - y0 - y_plant
    info = {"output_noise_rms": float(np.sqrt(np.mean(resid**2))),
            "truth_fit_percent": float(100 * (1 - np.linalg.norm(resid) / np.linalg.norm(y - y.mean()))),
            "noise_free_output_std": float(np.std(y_plant)),
            "y_min": float(y.min()), "y_max": float(y.max()),
            "u_min": float(u.min()), "u_max": float(u.max())}
    return y, info


def payload_doc(*, description, physical, num, den, dead_time_s, units, u0, y0, u_min, u_max, dt,
                noise, recordings, extra=None):
    """The per-payload truth entry (everything a test needs to simulate the plant)."""
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    a, b = arx_of_truth(num, den, dead_time_s, dt)
    nk = int(np.flatnonzero(np.abs(b) > 0)[0])
    integrating = bool(np.any(np.abs(np.roots(den)) < 1e-12))
    doc = {
        "description": description,
        "physical": physical,
        "num": num, "den": den,
        "dead_time_s": dead_time_s,
        "units": units,
        "operating_point": {"u0": u0, "y0": y0},
        "actuator": {"u_min": u_min, "u_max": u_max},
        "recording_dt": dt,
        "noise": {**noise, "model": NOISE_MODEL, "csv_significant_digits": CSV_DIGITS},
        "poles": poles_info(den),
        "unstable_poles": int(np.sum(np.roots(den).real > 1e-12)),
        "integrating": integrating,
        "dc_gain": None if integrating else float(num[-1] / den[-1]),
        "sampled_at_recording_dt": {"a": a, "b": b, "nk": nk,
                                    "comment": "A(q)(y - y0) = B(q)(u - u0), B starts at q^0"},
        "recordings": recordings,
    }
    if extra:
        doc.update(extra)
    return doc


def truth_doc(*, family, title, seed, payloads, notes=None):
    return clean({
        "schema": "robust-designer plant-family truth",
        "schema_version": 1,
        "family": family,
        "title": title,
        "generator": {"script": "generate.py", "seed": seed,
                      "regenerate": f"python data/families/{family}/generate.py"},
        "model": MODEL,
        "timing": TIMING,
        "notes": notes or [],
        "payloads": payloads,
    })


# ----------------------------------------------------------------------------------------------
# rig-like noise: sensor noise and quantization only (no equation error), extra logged columns
# ----------------------------------------------------------------------------------------------
SENSOR_NOISE_MODEL = (
    "output error, as a real sensor gives it: y[k] = quantize(y0 + y_plant[k] + v[k], quantum), "
    "where y_plant is the noise-free response of the truth to u - u0 from rest, v is white "
    "Gaussian sensor noise with std sensor_std (independent of u), and quantize rounds to a "
    "multiple of quantum (0: none). There is no equation error (equation_error_std = 0): "
    "A(q)(y - y0) = B(q)(u - u0) + A(q)(v + quantization error), so the ARX equation error is "
    "coloured by A(q) and least squares is not consistent."
)
CLOSED_LOOP_SENSOR_NOISE_MODEL = (
    "output error in closed loop: the true output obeys A(q)(y_true[k] - y0) = B(q)(u[k] - u0) "
    "exactly (the sampled truth driven by the recorded input, from rest at k = 0, no equation "
    "error); the recorded y[k] = quantize(y_true[k] + v[k], quantum) with v white Gaussian "
    "sensor noise of std sensor_std (quantum 0: none); the operator's controller sees the "
    "recorded y[k], so u[k] is correlated with v[k], v[k-1], ..."
)


def write_csv_columns(path: Path, dt, columns: dict, header_comment=None):
    """Like :func:`write_csv` with any columns after ``time`` (name -> values, in order)."""
    decimals = max(0, int(np.ceil(-np.log10(dt) - 1e-9)))
    names = list(columns)
    values = [np.asarray(columns[k], float) for k in names]
    n = values[0].size
    if any(v.size != n for v in values):
        raise ValueError("columns of different lengths")
    lines = [f"# {ln}" for ln in header_comment.splitlines()] if header_comment else []
    lines.append(",".join(["time", *names]))
    for k in range(n):
        lines.append(",".join([f"{k * dt:.{decimals}f}", *(fmt(v[k]) for v in values)]))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def noise_figures(y, y_plant, y0):
    """Realised noise of a recording ``y`` (absolute) around the noise-free ``y_plant`` (deviation)."""
    resid = y - y0 - y_plant
    return {"output_noise_rms": float(np.sqrt(np.mean(resid**2))),
            "truth_fit_percent": float(100 * (1 - np.linalg.norm(resid) / np.linalg.norm(y - y.mean()))),
            "noise_free_output_std": float(np.std(y_plant))}
