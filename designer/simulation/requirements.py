"""Performance requirements and the verdict: a controller passes only when every requirement
holds on every plant (each vertex and each interior point) of every scenario.

Metrics of one run (``e = y − r`` the regulated error, ``u`` the applied command, the disturbance
acting from ``onset`` on):

* ``settling_time_s`` — time after the onset of the last exit from the band ``±band`` (inf when
  the run ends outside it); ``band = max(2 % of the scale, 5 x the noise floor)``, the noise
  floor being the error's standard deviation over the quiet start (sensor noise only), the
  scale the disturbance amplitude (output steps, set-point steps) or the peak error (load steps);
  the validation suite takes it, the overshoot, the final error and the oscillation test (with
  their band) from the noise-free run of the same step
  (:data:`designer.simulation.scenarios.NOISE_FREE_KEYS`);
* ``final_error`` — ``|mean e|`` over the final 10 % of the run (the offset);
* ``peak_error`` — largest ``|e|`` after the onset (sine: over the last period);
* ``overshoot_percent`` — largest excursion to the side opposite the peak, after the peak;
* ``saturated_fraction`` — fraction of the samples with ``u`` at a limit;
* ``control_tv`` — ``Σ|Δu|`` (chattering and noise amplification);
* ``noise_gain`` — ``std(u)`` over the final 20 % of a step run divided by the sensor-noise
  standard deviation (steady state: what the loop makes of the noise);
* ``oscillation`` — a *sustained oscillation or limit cycle*: over the final 30 % of a step run,
  split in three windows, the peak-to-peak error of the last window is above two bands and at
  least 70 % of the first one's (it does not decay); for a sine, the error of the last period
  exceeds the previous one's by 20 % (it grows). A run that oscillates fails, whatever its
  other figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Requirement", "REQUIREMENTS", "run_metrics", "verdict", "SETTLING_BAND", "NOISE_FLOOR_FACTOR"]

SETTLING_BAND = 0.02
NOISE_FLOOR_FACTOR = 5.0
FINAL_WINDOW = 0.10
NOISE_WINDOW = 0.20
OSC_WINDOW = 0.30
OSC_DECAY = 0.7
GROWTH = 1.2


@dataclass(frozen=True)
class Requirement:
    """A limit on a metric: ``metric <= limit`` (or ``>=`` for ``sense == "min"``)."""

    name: str
    metric: str
    sense: str = "max"
    kinds: tuple = ("step", "sine")
    unit: str = ""

    def holds(self, value: float, limit: float) -> bool:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return False
        return value <= limit if self.sense == "max" else value >= limit


#: Per-scenario requirements (config keys of ``[requirements.<scenario>]``).
REQUIREMENTS = {
    "settling_time_s": Requirement("settling_time_s", "settling_time_s", kinds=("step",), unit="s"),
    "final_error": Requirement("final_error", "final_error", kinds=("step",), unit="output"),
    "peak_error": Requirement("peak_error", "peak_error", unit="output"),
    "overshoot_percent": Requirement("overshoot_percent", "overshoot_percent", kinds=("step",), unit="%"),
    "saturated_fraction": Requirement("saturated_fraction", "saturated_fraction"),
    "control_tv": Requirement("control_tv", "control_tv", unit="input"),
}


def _windows(x: np.ndarray, frac: float, parts: int = 1) -> list[np.ndarray]:
    n = x.shape[-1]
    w = max(parts, int(round(frac * n)))
    tail = x[..., n - w:]
    return np.array_split(tail, parts, axis=-1)


def run_metrics(t, e, u, *, kind: str, onset_s: float, scale, u_min: float, u_max: float,
                noise_std: float = 0.0, frequency_hz: float | None = None) -> dict:
    """Metrics of S runs of one scenario (arrays of shape (S,); see the module docstring).

    Parameters
    ----------
    t : array (N,)
        Uniform sample times, s.
    e, u : arrays (S, N)
        Regulated error (output units) and applied command (input units).
    kind : {"step", "sine"}
    onset_s : float
        Start of the disturbance, s.
    scale : float or None
        Amplitude the settling band is relative to (None: the peak error of each run).
    u_min, u_max : float
        Actuator limits.
    noise_std : float
        Sensor-noise standard deviation (for ``noise_gain``).
    frequency_hz : float, optional
        Sine frequency (for the last-period error).
    """
    t = np.asarray(t, dtype=float)
    e = np.atleast_2d(np.asarray(e, dtype=float))
    u = np.atleast_2d(np.asarray(u, dtype=float))
    S, N = e.shape
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    finite = np.all(np.isfinite(e), axis=1) & np.all(np.isfinite(u), axis=1)
    ef = np.where(np.isfinite(e), e, 0.0)
    after = t >= onset_s - 1e-12
    quiet = ~after
    floor = np.std(ef[:, quiet], axis=1) if quiet.sum() >= 5 else np.zeros(S)
    ea = ef[:, after]
    ta = t[after]
    ipk = np.argmax(np.abs(ea), axis=1)
    peak = ea[np.arange(S), ipk]
    sc = np.abs(peak) if scale is None else np.full(S, abs(float(scale)))
    band = np.maximum(SETTLING_BAND * sc, NOISE_FLOOR_FACTOR * floor)
    band = np.maximum(band, 1e-300)
    out = {"band": band, "noise_floor": floor}
    sat = np.mean((u <= u_min) | (u >= u_max), axis=1)
    out["saturated_fraction"] = sat
    out["control_tv"] = np.sum(np.abs(np.diff(u, axis=1)), axis=1)
    out["rms_error"] = np.sqrt(np.mean(ef * ef, axis=1))
    out["max_error"] = np.max(np.abs(ef), axis=1)
    if kind == "step":
        outside = np.abs(ea) > band[:, None]
        settle = np.zeros(S)
        for s in range(S):
            idx = np.flatnonzero(outside[s])
            if idx.size:
                j = idx[-1]
                settle[s] = math.inf if j >= ea.shape[1] - 1 else ta[j + 1] - onset_s
        out["settling_time_s"] = settle
        (fin,) = _windows(ef, FINAL_WINDOW)
        out["final_error"] = np.abs(np.mean(fin, axis=1))
        out["peak_error"] = np.abs(peak)
        over = np.zeros(S)
        for s in range(S):
            if peak[s] != 0:
                tail = -np.sign(peak[s]) * ea[s, ipk[s]:]
                over[s] = 100.0 * max(0.0, float(tail.max())) / abs(peak[s])
        out["overshoot_percent"] = over
        (ut,) = _windows(u, NOISE_WINDOW)
        out["noise_gain"] = (np.std(ut, axis=1) / noise_std) if noise_std > 0 else np.full(S, np.nan)
        w1, _w2, w3 = _windows(ef, OSC_WINDOW, 3)
        p1, p3 = np.ptp(w1, axis=1), np.ptp(w3, axis=1)
        out["oscillation"] = (p3 > 2 * band) & (p3 >= OSC_DECAY * p1)
        out["oscillation_ptp"] = p3
    else:
        period = max(1, int(round(1.0 / (frequency_hz * dt)))) if frequency_hz else N
        last = np.abs(ef[:, -period:]).max(axis=1)
        prev = np.abs(ef[:, -2 * period:-period]).max(axis=1) if 2 * period <= ea.shape[1] else last
        out["peak_error"] = last
        out["oscillation"] = last > GROWTH * prev + band
        out["oscillation_ptp"] = 2 * last
    out["diverged"] = ~finite | (out["max_error"] > 1e6 * max(1.0, float(np.max(sc))))
    return out


def verdict(rows: list[dict], limits: dict, *, loop_rows: list[dict] | None = None,
            loop_limits: dict | None = None) -> dict:
    """Pass/fail of one controller over every plant and scenario.

    Parameters
    ----------
    rows : list of dict
        One per (scenario, plant): ``{"scenario", "plant", "kind", <metric>: value, "oscillation",
        "diverged"}``.
    limits : dict
        ``{scenario: {requirement: limit or None}}`` (None or "none": not required).
    loop_rows, loop_limits : optional
        Loop-level figures per plant (``{"plant", "disk_margin", ...}``) and their limits
        (``{"min_disk_margin": x, "noise_to_control_gain": y}``).

    Returns
    -------
    dict
        ``{"pass", "failed": [{requirement, scenario, plant, value, limit}], "worst", "checked"}``;
        ``worst`` is the failure (or, when everything holds, the figure) closest to its limit,
        as the ratio value / limit.
    """
    failed, worst, checked = [], None, 0

    def consider(req, scen, plant, value, limit, sense="max"):
        nonlocal worst, checked
        checked += 1
        ok = Requirement(req, req, sense).holds(value, limit)
        if value is None or not np.isfinite(value):
            ratio = math.inf
        elif sense == "max":
            ratio = value / limit if limit > 0 else (math.inf if value > 0 else 0.0)
        else:
            ratio = limit / value if value > 0 else math.inf
        entry = {"requirement": req, "scenario": scen, "plant": plant,
                 "value": float(value) if value is not None else math.nan, "limit": float(limit),
                 "ratio": float(ratio)}
        if not ok:
            failed.append(entry)
        if worst is None or ratio > worst["ratio"]:
            worst = entry

    for r in rows:
        scen, plant = r["scenario"], r["plant"]
        if r.get("diverged"):
            failed.append({"requirement": "bounded response", "scenario": scen, "plant": plant,
                           "value": math.inf, "limit": 1e6, "ratio": math.inf})
            worst = failed[-1]
            continue
        if r.get("oscillation"):
            failed.append({"requirement": "no sustained oscillation", "scenario": scen, "plant": plant,
                           "value": float(r.get("oscillation_ptp", math.nan)), "limit": float(2 * r["band"])
                           if "band" in r else math.nan, "ratio": math.inf})
            worst = failed[-1]
        for req, limit in (limits.get(scen) or {}).items():
            if limit is None or limit == "none" or req not in REQUIREMENTS:
                continue
            if r.get("kind") not in REQUIREMENTS[req].kinds:
                continue
            consider(req, scen, plant, r.get(REQUIREMENTS[req].metric), float(limit))
    for r in loop_rows or []:
        for key, metric, sense in (("min_disk_margin", "disk_margin", "min"),
                                   ("noise_to_control_gain", "noise_to_control_gain", "max")):
            limit = (loop_limits or {}).get(key)
            if limit is None or limit == "none" or r.get(metric) is None:
                continue
            consider(key, "loop", r["plant"], float(r[metric]), float(limit), sense)
    return {"pass": not failed, "failed": failed, "worst": worst, "checked": checked}
