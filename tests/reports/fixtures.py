"""Artifact fixtures for the report tests, built in the formats of the artifact contract.

The models are the thesis's Table C.1 ARX models (dt = 0.05 s, nk = 0) taken to continuous
time with ``identification.continuous`` (their damping ratios 0.961 / 0.686 / 0.0714 are the
independent reference checked in the tests). The LMI, observer and validation parts are
plausible numbers computed here with numpy / python-control (a pole-placement K on the
common companion basis, closed-loop poles of each vertex and of random interior points,
analytic disturbance responses): they exercise the report, they are not a design.

The additions of the artifact contract (SPEC.md decision E) are built the way the pipeline is
to build them, from the same synthetic data: ``models[i].spectral`` is a Welch estimate
(scipy.signal.csd / welch / coherence) of the simulated recording, ``models[i].bode.*_lo/_hi``
the Monte-Carlo band of the ARX parameters (a_std, b_std) mapped through Tustin's frequency
warping; ``validation.robustness / frequency / z_poles`` are python-control's margins, disk
margins and closed-loop poles of two sampled loops (a PI-lag that holds on every plant, a
proportional loop that loses the asymmetric payload) on each vertex and the worst of the
interior points; ``requirements``, ``verdict``, ``derived`` and ``sweep.json`` are plausible
numbers in their documented shapes.
"""

from __future__ import annotations

import copy
import json
import warnings
from functools import cache
from pathlib import Path

import control
import numpy as np
from scipy import signal
from scipy.signal import lfilter

from designer.artifacts import to_jsonable
from identification.continuous import (
    analyze,
    arx_to_discrete_tf,
    controllable_canonical,
    tustin_d2c,
)

DT = 0.05
#: thesis Table C.1 (dt = 0.05 s, nk = 0): (name, a, b, damping of the dominant pair)
TABLE_C1 = (
    ("no payload", [-1.6432, 0.7629, -0.1197], [-0.0152, 0.0], 0.961),
    ("symmetric", [-1.4203, 0.6370, -0.2166], [-0.0246, 0.0], 0.686),
    ("asymmetric", [-1.6364, 1.5107, -0.8741], [0.0, -0.0176], 0.0714),
)
REGION = {"alpha": 0.5, "disk_radius": 40.0, "disk_center": 0.0, "min_damping": 0.3}
OBSERVER_REGION = {"alpha": 2.0, "disk_radius": 80.0, "disk_center": 0.0, "min_damping": 0.5}
N_INTERIOR = 4
N_RANDOM = 25
#: The fixture's deployed-loop norms (gains.json lmi.bounds.deployed, user units).
DEPLOYED_HINF, DEPLOYED_H2 = 0.234, 0.871


def _complex_list(z) -> list:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(z)]


def _model(i: int, name: str, a, b, rng: np.random.Generator) -> dict:
    sys_d = arx_to_discrete_tf(a, b, 0, DT)
    sys_c = tustin_d2c(sys_d)
    an = analyze(sys_c)
    cc = controllable_canonical(sys_c)
    n = 1200
    t = np.arange(n) * DT
    u = 2.0 * np.sin(2 * np.pi * (0.05 + 0.9 * t / t[-1]) * t)  # chirp 0.05 -> ~1 Hz, volts
    num = np.r_[b]
    den = np.r_[1.0, a]
    y_sim = lfilter(num, den, u)
    e = rng.normal(0.0, 0.02, n)
    y = y_sim + lfilter([1.0], den, e)
    lags = np.arange(0, 26)
    resid = rng.normal(size=n)
    ac = np.array([np.dot(resid[: n - k], resid[k:]) for k in lags]) / np.dot(resid, resid)
    cross_lags = np.arange(-25, 26)  # two-sided, with its own lags (models schema)
    xc = np.array([np.dot(u[max(0, -k): n - max(0, k)], resid[max(0, k): n - max(0, -k)])
                   for k in cross_lags]) / (np.linalg.norm(u) * np.linalg.norm(resid))
    w = np.logspace(-1, np.log10(np.pi / DT), 120)
    resp = control.frequency_response(sys_c, w)
    mag = np.abs(np.squeeze(resp.complex))
    phase = np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex))))
    cands = []
    for na in range(1, 7):
        for nb in range(1, 6):
            cands.append({"na": na, "nb": nb, "nk": 0, "aic": float(-4000 + 300 / na + 20 * nb),
                          "bic": float(-3980 + 300 / na + 25 * nb),
                          "fit_percent": float(60 + 8 * min(na, 3))})
    cands.sort(key=lambda c: c["aic"])
    val_t = t[:600]
    return {
        "name": name,
        "dt": DT,
        "source": {"path": f"data/platform/{name.replace(' ', '_')}.csv",
                   "sha256": f"{i:02d}" + "ab" * 31, "samples": n, "duration_s": n * DT},
        "operating_point": {"method": "mean", "u0": 0.01 * i, "y0": -0.2 * i},
        "arx": {"na": 3, "nb": 2, "nk": 0, "a": list(a), "b": list(b),
                "a_std": [0.004, 0.006, 0.003], "b_std": [0.0004, 0.0],
                "noise_variance": 4e-4},
        "order_selection": {"criterion": "aic", "candidates": cands,
                            "selected": {"na": 3, "nb": 2, "nk": 0}},
        "fit": {"simulation_percent": 88.5 - 4 * i, "prediction_percent": 97.0 - i,
                "prediction_steps": 5},
        "residuals": {"lags": lags.tolist(), "autocorrelation": ac.tolist(),
                      "cross_correlation": xc.tolist(), "bound": 2.576 / np.sqrt(n),
                      "autocorrelation_ok": True, "cross_correlation_ok": i != 2,
                      "cross_lags": cross_lags.tolist()},
        "validation": {
            "source": {"path": f"data/platform/{name.replace(' ', '_')}_val.csv",
                       "sha256": "cd" * 32, "samples": 600, "duration_s": 30.0},
            "fit": {"simulation_percent": 84.0 - 3 * i, "prediction_percent": 95.0,
                    "prediction_steps": 5},
            "residuals": {"lags": lags.tolist(), "autocorrelation": ac.tolist(),
                          "cross_correlation": xc.tolist(), "bound": 2.576 / np.sqrt(600),
                          "autocorrelation_ok": True, "cross_correlation_ok": True,
                          "cross_lags": cross_lags.tolist()},
            "trace": {"t": val_t.tolist(), "u": u[:600].tolist(), "y": y[:600].tolist(),
                      "y_sim": y_sim[:600].tolist()},
        },
        "trace": {"t": t.tolist(), "u": u.tolist(), "y": y.tolist(), "y_sim": y_sim.tolist()},
        "continuous": {"A": cc.A.tolist(), "B": cc.B.tolist(), "C": cc.C.tolist(),
                       "D": cc.D.tolist(), "poles": _complex_list(an.poles),
                       "zeros": _complex_list(an.zeros), "damping": an.damping.tolist(),
                       "natural_frequencies": an.natural_frequencies.tolist(),
                       "dc_gain": an.dc_gain, "stable": an.stable,
                       "minimum_phase": an.minimum_phase, "integrator": an.integrator},
        "bode": {"w": w.tolist(), "mag_db": (20 * np.log10(mag)).tolist(),
                 "phase_deg": phase.tolist(), **_bode_band(a, b, w, phase, rng)},
        "spectral": _welch(u, y),
        "delay_samples": 0,
        "dead_time_s": 0.0,
        "ranges": {"u_min": float(u.min()), "u_max": float(u.max()), "y_min": float(y.min()),
                   "y_max": float(y.max())},
        "noise_std": 0.02,
        "warnings": ["asymmetric payload: lightly damped pair (zeta < 0.1)"] if i == 2 else [],
    }


def _bode_band(a, b, w, phase_ref, rng: np.random.Generator, draws: int = 60) -> dict:
    """Min/max Bode over ARX parameter draws (independent normal, a_std / b_std of the
    fixture); the continuous (Tustin) response at w is the discrete one at the warped
    frequency (2/dt) atan(w dt / 2)."""
    a_std, b_std = np.array([0.004, 0.006, 0.003]), np.array([0.0004, 0.0])
    wd = 2.0 / DT * np.arctan(w * DT / 2.0)
    z = np.exp(1j * wd * DT)
    mags, phases = [], []
    for _ in range(draws):
        aa = np.asarray(a) + a_std * rng.normal(size=3)
        bb = np.asarray(b) + b_std * rng.normal(size=2)
        g = np.polyval(bb[::-1], 1 / z) / np.polyval(np.r_[1.0, aa][::-1], 1 / z)
        ph = np.degrees(np.unwrap(np.angle(g)))
        ph += 360.0 * np.round((phase_ref[0] - ph[0]) / 360.0)
        mags.append(20 * np.log10(np.abs(g)))
        phases.append(ph)
    mags, phases = np.array(mags), np.array(phases)
    return {"mag_db_lo": mags.min(0).tolist(), "mag_db_hi": mags.max(0).tolist(),
            "phase_deg_lo": phases.min(0).tolist(), "phase_deg_hi": phases.max(0).tolist()}


def _welch(u: np.ndarray, y: np.ndarray) -> dict:
    """Non-parametric estimate G = P_uy / P_uu with the coherence (scipy.signal)."""
    fs = 1.0 / DT
    f, puy = signal.csd(u, y, fs=fs, nperseg=256)
    _, puu = signal.welch(u, fs=fs, nperseg=256)
    _, coh = signal.coherence(u, y, fs=fs, nperseg=256)
    keep = f > 0
    g = puy[keep] / puu[keep]
    mag_db = 20 * np.log10(np.abs(g))
    # two-sigma random error of |G| (Bendat & Piersol, eq. 9.90): sqrt(1 - γ²) / (|γ| sqrt(2 n_d))
    n_d = 1 + (u.size - 256) // 128
    gam = np.sqrt(np.clip(coh[keep], 1e-6, 1.0))
    eps = 2.0 * np.sqrt(1.0 - gam**2) / (gam * np.sqrt(2.0 * n_d))
    return {"w": (2 * np.pi * f[keep]).tolist(), "mag_db": mag_db.tolist(),
            "phase_deg": np.degrees(np.unwrap(np.angle(g))).tolist(),
            "coherence": coh[keep].tolist(),
            "mag_db_lo": (mag_db + 20 * np.log10(np.maximum(1.0 - eps, 1e-3))).tolist(),
            "mag_db_hi": (mag_db + 20 * np.log10(1.0 + eps)).tolist(),
            "method": "Welch, Hann 256, 50 % overlap"}


def _synthesis(models: list[dict], rng: np.random.Generator) -> dict:
    As = [np.array(m["continuous"]["A"]) for m in models]
    Bs = [np.array(m["continuous"]["B"]) for m in models]
    Cs = [np.array(m["continuous"]["C"]) for m in models]
    K = control.place(As[0], Bs[0], [-3.0, -4.0 + 3.0j, -4.0 - 3.0j])
    L = control.place(As[0].T, Cs[0].T, [-8.0, -9.0, -10.0]).T
    verts = []
    for m, A, B, C in zip(models, As, Bs, Cs, strict=True):
        cl = control.ss(A - B @ K, B, C, 0)
        p = np.linalg.eigvals(A - B @ K)
        wn = np.abs(p)
        zeta = -p.real / wn
        in_reg = bool(np.all(p.real <= -REGION["alpha"]) and np.all(wn <= REGION["disk_radius"])
                      and np.all(zeta >= REGION["min_damping"]))
        w = np.logspace(-2, 3, 400)
        hinf = float(np.max(np.abs(np.squeeze(control.frequency_response(cl, w).complex))))
        verts.append({"label": m["name"], "hinf": hinf, "h2": 0.5 * hinf, "poles":
                      _complex_list(p), "in_region": in_reg})
    rand_poles = []
    for _ in range(N_RANDOM):
        wts = rng.dirichlet(np.ones(len(As)))
        A = sum(wk * Ak for wk, Ak in zip(wts, As, strict=True))
        B = sum(wk * Bk for wk, Bk in zip(wts, Bs, strict=True))
        rand_poles.extend(_complex_list(np.linalg.eigvals(A - B @ K)))
    hinf_bound = 1.1 * max(v["hinf"] for v in verts)
    return {
        "schema_version": 2,
        "status": "certified" if all(v["in_region"] for v in verts) else "uncertified",
        "K": K.tolist(),
        "bounds": {"synthesis": {"hinf": hinf_bound, "h2": 0.6 * hinf_bound}},
        "vertices": verts,
        "solver": {"name": "CLARABEL", "status": "optimal", "solve_time_s": 0.042},
        "objective": {"hinf_weight": 1.0, "h2_weight": 1.0},
        "scaling": {"applied": True, "method": "common diagonal balancing",
                    "state_scaling": [0.0625, 0.25, 1.0]},
        "region": dict(REGION),
        "certification": {
            "checks": [{"name": "closed-loop poles in region", "ok": True, "detail": "3/3"},
                       {"name": "H-infinity norms <= bound", "ok": True, "detail": ""}],
            "random_points": {"count": N_RANDOM, "all_in_region": True, "poles": rand_poles}},
        "observer": {"L": L.tolist(), "status": "certified",
                     "vertices": [{"label": m["name"],
                                   "poles": _complex_list(np.linalg.eigvals(A - L @ C)),
                                   "in_region": True}
                                  for m, A, C in zip(models, As, Cs, strict=True)],
                     "certification": {
                         "checks": [{"name": "observer_poles_in_region", "ok": True,
                                     "detail": "3/3 vertices"}],
                         "random_points": {"count": 2, "all_in_region": True, "poles": [
                             z for A, C in list(zip(As, Cs, strict=True))[:2]
                             for z in _complex_list(np.linalg.eigvals(A - L @ C))]}},
                     "region": dict(OBSERVER_REGION)},
        "diagnostics": {"iterations": 17, "scaling": [1.0, 0.1, 0.01]},
        "warnings": [],
    }


def _validation(models: list[dict], rng: np.random.Generator) -> dict:
    dt, dur = 0.01, 20.0
    t = np.arange(int(dur / dt)) * dt
    plants = [{"label": m["name"], "kind": "vertex", "weights": np.eye(3)[i].tolist()}
              for i, m in enumerate(models)]
    for j in range(N_INTERIOR):
        plants.append({"label": f"interior {j + 1}", "kind": "interior",
                       "weights": rng.dirichlet(np.ones(3)).tolist()})
    scenarios = [
        {"name": "step", "kind": "step", "channel": "output", "amplitude": 5.0,
         "amplitude_deg": 5.0, "frequency_hz": None, "noise_std": 0.05, "duration_s": dur,
         "onset_s": 1.0},
        {"name": "sine", "kind": "sine", "channel": "output", "amplitude": 5.0,
         "amplitude_deg": 5.0, "frequency_hz": 0.055, "noise_std": 0.05, "duration_s": dur},
    ]
    controllers = [{"name": "LMI", "kind": "lmi", "description": "LMI state feedback + observer"},
                   {"name": "RFL", "kind": "rfl",
                    "description": "robust FL + HOSM observer (r = 3)"}]
    tau = {"LMI": 0.35, "RFL": 0.25}
    metrics, traces = [], []
    for s in scenarios:
        for c in controllers:
            for p in plants:
                k = 1.0 + 0.3 * rng.random()
                if s["kind"] == "step":
                    d = np.where(t >= 1.0, s["amplitude_deg"], 0.0)
                    e = np.where(t >= 1.0, s["amplitude_deg"] * np.exp(-(t - 1.0) / (
                        tau[c["name"]] * k)), 0.0)
                else:
                    d = s["amplitude_deg"] * np.sin(2 * np.pi * 0.055 * t)
                    e = 0.02 * k * tau[c["name"]] * 2 * np.pi * 0.055 * s["amplitude_deg"] * \
                        np.cos(2 * np.pi * 0.055 * t) * 20
                y = e + rng.normal(0.0, s["noise_std"], t.size)
                u = np.clip(-0.8 * d + 0.5 * e, -10, 10)
                metrics.append({
                    "controller": c["name"], "scenario": s["name"], "plant": p["label"],
                    "rejection_time_s": float(4.6 * tau[c["name"]] * k),
                    "settling_time_s": float(4.6 * tau[c["name"]] * k),
                    "final_error": float(abs(e[-1])),
                    "peak_error": float(np.max(np.abs(e if s["kind"] == "step" else e[t > 5]))),
                    "saturated_fraction": float(np.mean(np.abs(u) >= 10.0)),
                    "oscillation": False,
                    "overshoot_percent": float(2.0 * rng.random()),
                    "error_amplitude": float(np.max(np.abs(e[t > 5]))),
                    "rms_error": float(np.sqrt(np.mean(e ** 2))),
                    "max_error": float(np.max(np.abs(e))),
                    "iae": float(np.sum(np.abs(e)) * dt),
                    "control_tv": float(np.sum(np.abs(np.diff(u)))),
                    "control_energy": float(np.sum(u ** 2) * dt),
                    "diverged": False})
                traces.append({"controller": c["name"], "scenario": s["name"],
                               "plant": p["label"], "t": t.tolist(), "y": y.tolist(),
                               "u": u.tolist(), "d": d.tolist()})
    for m in metrics:  # the failure the verdict below reports
        if (m["controller"], m["scenario"], m["plant"]) == ("RFL", "step", "interior 2"):
            m["rejection_time_s"] = m["settling_time_s"] = 2.71
    summary = []
    for s in scenarios:
        for c in controllers:
            rows = [m for m in metrics if m["controller"] == c["name"]
                    and m["scenario"] == s["name"]]
            entry = {"controller": c["name"], "scenario": s["name"], "diverged_count": 0,
                     "runs": len(rows)}
            for f in ("rejection_time_s", "settling_time_s", "error_amplitude", "peak_error",
                      "control_tv"):
                v = np.array([r[f] for r in rows])
                entry[f] = {"median": float(np.median(v)), "worst": float(np.max(v))}
            summary.append(entry)
    return {
        "schema_version": 2, "dt": dt, "duration_s": dur, "scenarios": scenarios,
        "plants": plants, "controllers": controllers, "metrics": metrics, "summary": summary,
        "traces": traces,
        "assumptions": [
            {"check": "minimum phase", "model": m["name"], "ok": m["continuous"]["minimum_phase"],
             "detail": "zeros in the open left half-plane"} for m in models
        ] + [{"check": "relative degree 3", "model": "all", "ok": True, "detail": ""},
             {"check": "observer L >= |f'|", "model": "all", "ok": False,
              "detail": "L = 50 < estimated 72"}],
        "thesis_rfl": {"relative_degree": 3, "b0": 73.9, "k": [960.0, 296.0, 30.0],
                       "poles": [-8.0, -10.0, -12.0],
                       "observer": {"order": 3, "lambda": [10.0, 20.0, 40.0, 10.0], "L": 50.0,
                                    "discretization": "taylor"},
                       "b0_source": "C A^2 B of the no-payload model"},
        "verdict": _verdict(plants, scenarios),
        "requirements": [{"sense": "max", **r} for r in REQUIREMENTS],
        **_loops(models, plants),
        "derived": dict(DERIVED),
        "warnings": ["RFL: observer gain L below the estimated drift-derivative bound"],
    }


#: the requirements of the fixture (list form of validation.requirements)
REQUIREMENTS = (
    {"requirement": "rejection_time_s", "scenario": "step", "limit": 2.5,
     "rule": "4 / alpha of the requested region (alpha = 0.5 1/s) + 0.5 s margin, capped by the "
             "run length"},
    {"requirement": "peak_error", "scenario": "step", "limit": 6.0,
     "rule": "1.2 x the step amplitude (5)"},
    {"requirement": "overshoot_percent", "scenario": "step", "limit": 20.0,
     "rule": "default 20 % of the step"},
    {"requirement": "error_amplitude", "scenario": "sine", "limit": 1.0,
     "rule": "20 % of the sine disturbance amplitude"},
    {"requirement": "saturated_fraction", "scenario": None, "limit": 0.05,
     "rule": "actuator budget: at most 5 % of the samples at a limit"},
    {"requirement": "disk_margin", "scenario": None, "limit": 0.3, "sense": "min",
     "rule": "symmetric disk margin of the loop broken at the plant input"},
)

#: every derived default with its rule (validation.derived, mapping form)
DERIVED = {
    "lmi.region.alpha": {"value": 0.5, "rule": "4 / (slowest wanted settling time 8 s)"},
    "lmi.region.disk_radius": {"value": 40.0,
                               "rule": "0.4 x the Nyquist frequency of the controller (pi/dt)"},
    "lmi.region.min_damping": {"value": 0.3, "rule": "largest damping every vertex allows"},
    "lmi.observer.alpha": {"value": 2.0, "rule": "4 x lmi.region.alpha"},
    "validation.step_amplitude": {"value": 5.0, "rule": "25 % of the recorded output range"},
    "validation.sine_frequency_hz": {"value": 0.055,
                                     "rule": "a tenth of the closed-loop bandwidth"},
    "units.output": {"value": "deg", "rule": "config units.output"},
}


def _verdict(plants: list[dict], scenarios: list[dict]) -> dict:
    fail = [{"requirement": "disk_margin", "scenario": "", "plant": "asymmetric",
             "value": 0.0, "limit": 0.3},
            {"requirement": "oscillation", "scenario": "sine", "plant": "asymmetric",
             "value": 1.023, "limit": 1.0},
            {"requirement": "rejection_time_s", "scenario": "step", "plant": "interior 2",
             "value": 2.71, "limit": 2.5}]
    return {
        "LMI": {"pass": True, "failed": [], "runs": len(plants) * len(scenarios),
                "diverged": 0, "worst": {"plant": "asymmetric", "requirement": "disk_margin",
                                         "value": 0.547, "limit": 0.3}},
        "RFL": {"pass": False, "failed": fail, "runs": len(plants) * len(scenarios),
                "diverged": 0, "worst": {"plant": "asymmetric", "requirement": "oscillation",
                                         "scenario": "sine", "value": 1.023, "limit": 1.0}},
    }


LOOP_DT = 0.01


def _controllers_z() -> dict[str, control.TransferFunction]:
    """The two sampled loops of the fixture (u = -K(z) y, loop L = K G at the plant input)."""
    s = control.tf("s")
    return {"LMI": control.c2d(-2.0 * (s + 2) / (s + 0.05) / (s / 30 + 1), LOOP_DT, "tustin"),
            "RFL": control.tf([-20.0], [1.0], LOOP_DT)}


def _plant_ss(models: list[dict], weights) -> control.StateSpace:
    mats = [sum(w * np.array(m["continuous"][k]) for w, m in zip(weights, models, strict=True))
            for k in ("A", "B", "C", "D")]
    return control.c2d(control.ss(*mats), LOOP_DT, "zoh")


def _loop_entry(K, G, label: str, w: np.ndarray) -> tuple[dict, dict, dict]:
    L = K * G
    resp = np.squeeze(control.frequency_response(L, w).complex)
    kr = np.squeeze(control.frequency_response(K, w).complex)
    S = 1.0 / (1.0 + resp)
    T = resp * S
    KS = kr * S
    gm, pm, _, _, _, wc = control.stability_margins(control.frd(resp, w))
    dm = float(control.disk_margins(L, w)[0])
    delay = float(np.radians(pm) / wc) if np.isfinite(pm) and pm > 0 and wc > 0 else \
        (float("inf") if not np.isfinite(pm) else 0.0)
    rob = {"plant": label, "gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) and
           gm > 0 else float("inf"), "phase_margin_deg": float(pm), "disk_margin": dm,
           "delay_margin_s": delay, "peak_S": float(np.abs(S).max()),
           "peak_T": float(np.abs(T).max()), "peak_KS": float(np.abs(KS).max())}
    db = lambda x: (20 * np.log10(np.abs(x))).tolist()  # noqa: E731
    freq = {"plant": label, "w": w.tolist(), "L_mag_db": db(resp),
            "L_phase_deg": np.degrees(np.unwrap(np.angle(resp))).tolist(),
            "S_mag_db": db(S), "T_mag_db": db(T), "KS_mag_db": db(KS)}
    cl = control.feedback(G, K)
    poles = {"plant": label, "poles": _complex_list(cl.poles())}
    return rob, freq, poles


def _loops(models: list[dict], plants: list[dict]) -> dict:
    """validation.robustness / frequency / z_poles of every vertex and the worst interior."""
    w = np.logspace(-2, np.log10(np.pi / LOOP_DT), 240)[:-1]
    out = {"robustness": {}, "frequency": {}, "z_poles": {}}
    with warnings.catch_warnings():
        # python-control notes its frd fallback on lightly damped loops; the numbers stand
        warnings.simplefilter("ignore", UserWarning)
        for name, K in _controllers_z().items():
            entries = []
            for p in plants:
                entries.append(_loop_entry(K, _plant_ss(models, p["weights"]), p["label"], w))
            kinds = [p["kind"] for p in plants]
            vert = [e for e, k in zip(entries, kinds, strict=True) if k == "vertex"]
            inter = [e for e, k in zip(entries, kinds, strict=True) if k == "interior"]
            worst = min(inter, key=lambda e: e[0]["disk_margin"])
            for e in (*vert, worst):
                out["robustness"].setdefault(name, []).append(e[0])
                out["frequency"].setdefault(name, []).append(e[1])
                out["z_poles"].setdefault(name, []).append(e[2])
    return out


def _gains(models: list[dict], syn: dict) -> dict:
    from designer.control.deploy import seal_gains

    status = syn["status"] if syn["status"] in ("certified", "infeasible", "solver_error") \
        else "uncertified"
    return seal_gains({
        "dt": 0.01, "units": {"input": "V", "output": "deg", "time": "s"},
        "operating_point": {"u0": 0.0, "y0": 0.0, "rule": "origin of the models"},
        "actuator": {"u_min": -10.0, "u_max": 10.0},
        "sensor": {"y_min": -90.0, "y_max": 90.0, "rule": "recorded range widened"},
        "plant_basis": {"description": "controllable canonical form (B = e_n), states "
                                       "[y, y', y''] scaled", "order": 3},
        "lmi": {"status": status, "domain": "continuous",
                "stages": {"synthesis": syn["status"], "observer": "certified",
                           "deployed_loop": None},
                "bounds": {"synthesis": dict(syn["bounds"]["synthesis"]),
                           "deployed": {"hinf": DEPLOYED_HINF, "h2": DEPLOYED_H2,
                                        "hinf_plant": "asymmetric", "h2_plant": "asymmetric",
                                        "channel": "input disturbance to output error"}},
                "controller": {"F": (0.5 * np.eye(4)).tolist(), "Gu": np.zeros((4, 1)).tolist(),
                               "Gy": np.zeros((4, 1)).tolist(), "K": np.zeros((1, 4)).tolist(),
                               "integrator": None, "anti_windup": "conditional"},
                "design": {"K": syn["K"], "L": syn["observer"]["L"],
                           "observer_model": {"description": "centre of the polytope"}}},
        "verdict": {"lmi": {"pass": True, "failed": [], "worst": None},
                    "rfl": {"pass": True, "failed": [], "worst": None}},
        "certificate": {"lmi": None, "rfl": None},
        "rfl": {"relative_degree": 3, "b0": -35.2, "k": [960.0, 296.0, 30.0],
                "poles": [-8.0, -10.0, -12.0],
                "chain_fit": [{"r": 1, "b0": -1.2, "fit_percent": 40.1},
                              {"r": 2, "b0": -8.7, "fit_percent": 71.3},
                              {"r": 3, "b0": -35.2, "fit_percent": 90.4}],
                "observer": {"order": 4, "lambda": [10.0, 20.0, 40.0, 10.0], "L": 50.0,
                             "discretization": "euler", "substeps": 1}},
        "provenance": {"tool": "robust-designer", "tool_version": "0.1.0",
                       "created": "2026-12-14T05:00:00Z", "config_path": "platform.toml",
                       "config": {"name": "fixture platform", "controller.dt": 0.01,
                                  "units.input": "V", "units.output": "deg",
                                  "lmi.region.alpha": REGION["alpha"],
                                  "lmi.objective.hinf_weight": 1.0,
                                  "rfl.poles": [-8.0, -10.0, -12.0]},
                       "recordings": [{"name": m["name"], "path": m["source"]["path"],
                                       "sha256": m["source"]["sha256"],
                                       "validation": {"path": m["validation"]["source"]["path"],
                                                      "sha256": m["validation"]["source"]
                                                      ["sha256"]}}
                                      for m in models]},
    })


@cache
def _build(seed: int) -> str:
    rng = np.random.default_rng(seed)
    models = [_model(i, name, a, b, rng) for i, (name, a, b, _) in enumerate(TABLE_C1)]
    syn = _synthesis(models, rng)
    val = _validation(models, rng)
    gains = _gains(models, syn)
    art = {"models": {"schema_version": 2, "tool": {"name": "designer", "version": "0.1.0"},
                      "models": models},
           "synthesis": syn, "gains": gains, "validation": val}
    return json.dumps(to_jsonable(art), allow_nan=False)


def full_artifacts(seed: int = 0) -> dict:
    """All four artifacts (a fresh deep copy each call): kind -> JSON dict."""
    return copy.deepcopy(json.loads(_build(seed)))


#: the sweep of the fixture: lmi.region.alpha x lmi.objective.hinf_weight
SWEEP_ALPHA = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0)
SWEEP_WEIGHT = (1.0, 10.0)


def sweep_artifact() -> dict:
    """A ``sweep.json`` in the documented shape: ``points[i].{params, status, bounds, verdict,
    worst}`` over a 6 x 2 grid; the fastest region is infeasible; the point equal to the
    fixture's configuration (alpha 0.5, weight 1) is the chosen design."""
    points = []
    for alpha in SWEEP_ALPHA:
        for wgt in SWEEP_WEIGHT:
            params = {"lmi.region.alpha": alpha, "lmi.objective.hinf_weight": wgt}
            if alpha >= 3.0:
                points.append({"params": params, "status": "infeasible",
                               "bounds": {"synthesis": {"hinf": None, "h2": None},
                                          "deployed": {"hinf": None, "h2": None}}, "verdict": None,
                               "worst": None, "ok": False})
                continue
            hinf = 0.02 * (1 + alpha) ** 1.5 / wgt ** 0.2
            tv = 300.0 * (1 + alpha) ** 2 * (1 + 0.2 / wgt)
            rej = 4.6 / (alpha + 0.3) + 0.2
            noise = 5.0 * (1 + alpha) ** 1.7 * (1 + 0.1 * wgt)
            ok = rej <= 6.0 and tv <= 3000.0
            points.append({"params": params, "status": "certified",
                           "bounds": {"synthesis": {"hinf": 3.0 * hinf, "h2": 9.3 * hinf},
                                      "deployed": {"hinf": hinf, "h2": 3.1 * hinf}},
                           "verdict": {"LMI": ok, "RFL": True},
                           "worst": {"control_tv": tv, "rejection_time_s": rej,
                                     "noise_to_control_gain": noise}, "ok": ok})
    chosen = next(i for i, p in enumerate(points) if p["params"] == {
        "lmi.region.alpha": 0.5, "lmi.objective.hinf_weight": 1.0})
    return {"schema_version": 2, "params": {"lmi.region.alpha": list(SWEEP_ALPHA),
                                            "lmi.objective.hinf_weight": list(SWEEP_WEIGHT)},
            "points": points, "recommended": chosen, "baseline": chosen,
            "rule": "the configuration's point", "warnings": []}


def gains_v2(art: dict) -> dict:
    """The fixture's gains.json in the shape of SPEC.md decision C (schema_version 2)."""
    g = copy.deepcopy(art["gains"])
    syn = art["synthesis"]
    n = len(syn["K"][0])
    doc = {
        "schema_version": 2, "dt": g["dt"],
        "units": {"input": "V", "output": "deg", "time": "s"},
        "operating_point": {"u0": 0.01, "y0": -0.2, "rule": "mean of the recordings"},
        "actuator": g["actuator"], "sensor": {"y_min": -40.0, "y_max": 40.0},
        "plant_basis": g["plant_basis"],
        "lmi": {"status": syn["status"], "domain": "discrete",
                "domain_reason": "controller dt 0.01 s is 6 % of the fastest closed-loop time "
                                 "constant",
                "stages": {"synthesis": "certified", "observer": "certified",
                           "deployed_loop": "certified (common quadratic Lyapunov function)"},
                "bounds": {"synthesis": dict(syn["bounds"]["synthesis"]),
                           "deployed": {"hinf": DEPLOYED_HINF, "h2": DEPLOYED_H2}},
                "controller": {"F": np.eye(n + 1).tolist(), "Gu": [[0.0]] * (n + 1),
                               "Gy": [[0.1]] * (n + 1), "K": [syn["K"][0] + [0.0]],
                               "integrator": {"Kq": -0.4}, "anti_windup": "conditional"},
                "design": {"K": syn["K"], "L": syn["observer"]["L"], "region": syn["region"]}},
        "rfl": {**g["rfl"], "status": "certified"},
        "verdict": {"LMI": {"pass": True, "failed": [], "worst": "asymmetric"}},
        "certificate": {"lmi": {"plants": "the whole polytope (3 vertices)",
                                "loop": "sampled output feedback with observer and integrator",
                                "method": "common quadratic Lyapunov function",
                                "max_eig": -1.2e-4}, "rfl": None},
        "provenance": g["provenance"],
    }
    body = json.dumps(to_jsonable(doc), sort_keys=True, separators=(",", ":"))
    import hashlib

    doc["checksum"] = {"algorithm": "sha256", "value": hashlib.sha256(body.encode()).hexdigest()}
    return doc


def write_run(run_dir: Path, artifacts: dict) -> Path:
    """Write ``artifacts`` (kind -> dict or None) as ``<kind>.json`` files into ``run_dir``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for kind, doc in artifacts.items():
        if doc is not None:
            (run_dir / f"{kind}.json").write_text(json.dumps(doc, allow_nan=False),
                                                  encoding="utf-8")
    return run_dir
