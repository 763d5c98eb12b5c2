"""The closed-loop validation suite (thesis section 5.7.3 as the protocol).

Plants: every polytope vertex and random interior points (convex combinations, Dirichlet(1)
weights, of the vertex matrices in their common canonical basis — which is what the polytope
means). Scenarios: a step output disturbance (table tilt) and a sine output disturbance
(thesis: 5° at 0.055 Hz), with white sensor noise, the controller at its sample time and the
actuator limit. Every controller runs through the deployable runtime's arithmetic
(:mod:`designer.runtime`, compiled by :func:`designer.simulation.closed_loop.simulate_lti_batch`).

Metrics per run: disturbance-rejection time (last exit from the 2 % band of the step, s),
overshoot (% of the step, beyond zero), error amplitude (max |e| over the last sine period),
RMS / max error, IAE, control total variation Σ|Δu| (chattering) and energy ∫u² dt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .closed_loop import simulate_lti_batch
from .metrics import closed_loop_metrics

__all__ = ["Scenario", "PlantSet", "default_scenarios", "interior_plants", "run_validation_suite",
           "SETTLING_BAND", "MAX_TRACE_POINTS"]

SETTLING_BAND = 0.02
MAX_TRACE_POINTS = 600
#: Onset of the step disturbance (s): a short quiet start shows the noise floor.
STEP_ONSET_S = 0.5


@dataclass(frozen=True)
class Scenario:
    """One disturbance experiment. ``kind`` is ``"step"`` or ``"sine"``; amplitudes in output units."""

    name: str
    kind: str
    amplitude: float
    duration_s: float
    frequency_hz: float | None = None
    noise_std: float = 0.0

    def disturbance(self, dt: float) -> np.ndarray:
        """Output disturbance sampled at ``dt``, shape (N,)."""
        t = dt * np.arange(int(round(self.duration_s / dt)))
        if self.kind == "step":
            return np.where(t >= STEP_ONSET_S, self.amplitude, 0.0)
        return self.amplitude * np.sin(2 * np.pi * self.frequency_hz * t)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "amplitude_deg": self.amplitude,
                "frequency_hz": self.frequency_hz, "duration_s": self.duration_s,
                "noise_std": self.noise_std,
                "onset_s": STEP_ONSET_S if self.kind == "step" else 0.0}


def default_scenarios(*, step_amplitude=2.0, step_duration_s=10.0, sine_amplitude=5.0,
                      sine_frequency_hz=0.055, sine_duration_s=40.0, noise_std=0.01):
    """The thesis's two tests (Figures 5.8 and 5.9)."""
    return (Scenario("step_disturbance", "step", step_amplitude, step_duration_s, None, noise_std),
            Scenario("sine_disturbance", "sine", sine_amplitude, sine_duration_s, sine_frequency_hz,
                     noise_std))


@dataclass(frozen=True)
class PlantSet:
    """Plants to validate on: arrays A (S,n,n), B (S,n,1), C (S,1,n), D (S,1,1) plus labels."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    labels: tuple
    kinds: tuple
    weights: np.ndarray  # (S, M) convex weights over the M vertices

    @property
    def arrays(self):
        return self.A, self.B, self.C, self.D

    def to_list(self) -> list[dict]:
        return [{"label": lab, "kind": k, "weights": w}
                for lab, k, w in zip(self.labels, self.kinds, self.weights.tolist(), strict=True)]


def interior_plants(vertices, labels, *, count: int, seed: int) -> PlantSet:
    """The vertices followed by ``count`` random convex combinations of them.

    ``vertices`` are ``(A, B, C, D)`` tuples in one common state basis.
    """
    M = len(vertices)
    rng = np.random.default_rng(seed)
    W = np.vstack([np.eye(M), rng.dirichlet(np.ones(M), size=count) if count else np.zeros((0, M))])
    stack = [np.array([np.asarray(v[j], dtype=float) for v in vertices]) for j in range(4)]
    mats = [np.einsum("sm,m...->s...", W, s) for s in stack]
    labs = tuple(labels) + tuple(f"interior {i + 1}" for i in range(count))
    kinds = ("vertex",) * M + ("interior",) * count
    return PlantSet(*mats, labels=labs, kinds=kinds, weights=W)


def _decimated(x, n_max=MAX_TRACE_POINTS):
    step = max(1, -(-x.shape[-1] // n_max))
    return x[..., ::step]


def _scenario_metrics(sc: Scenario, resp, dt: float) -> list[dict]:
    t = resp.t
    m = closed_loop_metrics(t, resp.e, resp.u, band=SETTLING_BAND,
                            t_event=STEP_ONSET_S if sc.kind == "step" else 0.0,
                            scale=abs(sc.amplitude) if sc.kind == "step" else None)
    diverged = resp.diverged
    rows = []
    if sc.kind == "sine":
        period = int(round(1.0 / (sc.frequency_hz * dt)))
        tail = np.abs(resp.e[:, -period:]) if period < resp.e.shape[1] else np.abs(resp.e)
        amp = tail.max(axis=1)
    for s in range(resp.e.shape[0]):
        row = {
            "rejection_time_s": float(m.settling_time[s]) if sc.kind == "step" else None,
            "overshoot_percent": float(m.overshoot_percent[s]) if sc.kind == "step" else None,
            "error_amplitude": float(amp[s]) if sc.kind == "sine" else float(m.max_abs_e[s]),
            "rms_error": float(m.rms[s]),
            "max_error": float(m.max_abs_e[s]),
            "iae": float(m.iae[s]),
            "control_tv": float(m.tv[s]),
            "control_energy": float(m.energy[s]),
            "saturated_fraction": float(resp.stats["sat_fraction"][s]),
            "diverged": bool(diverged[s]),
        }
        if row["diverged"]:
            row.update({k: float("inf") for k in ("rejection_time_s", "error_amplitude", "rms_error",
                                                   "max_error", "iae") if row[k] is not None})
        rows.append(row)
    return rows


def _summary(rows: list[dict]) -> dict:
    def stat(key):
        vals = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
        if vals.size == 0:
            return None
        finite = vals[~np.isnan(vals)]
        return {"median": float(np.median(finite)) if finite.size else None,
                "worst": float(np.max(finite)) if finite.size else None}

    return {
        "rejection_time_s": stat("rejection_time_s"),
        "overshoot_percent": stat("overshoot_percent"),
        "error_amplitude": stat("error_amplitude"),
        "control_tv": stat("control_tv"),
        "rms_error": stat("rms_error"),
        "saturated_fraction": stat("saturated_fraction"),
        "diverged_count": int(sum(r["diverged"] for r in rows)),
        "runs": len(rows),
    }


def run_validation_suite(plants: PlantSet, controllers, scenarios, *, seed: int = 0) -> dict:
    """Simulate every controller on every plant and scenario.

    Parameters
    ----------
    plants : PlantSet
    controllers : sequence of (name, kind, gains_doc, description)
        ``kind`` is ``"lmi"`` or ``"rfl"``; ``gains_doc`` a gains.json document.
    scenarios : sequence of Scenario
    seed : int
        Sensor-noise seed (the same noise for every controller: a fair comparison).

    Returns
    -------
    dict
        The body of ``validation.json``: ``scenarios``, ``plants``, ``controllers``,
        ``metrics``, ``summary``, ``traces`` (vertices only, decimated).
    """
    metrics, summary, traces = [], [], []
    n_vertex = sum(k == "vertex" for k in plants.kinds)
    dt = None
    for name, kind, doc, _desc in controllers:
        dt = float(doc["dt"])
        for sc in scenarios:
            d = sc.disturbance(dt)
            resp = simulate_lti_batch(plants.arrays, doc, kind=kind, dt=dt, t_final=d.size * dt,
                                      output_disturbance=d, noise_std=sc.noise_std, seed=seed)
            rows = _scenario_metrics(sc, resp, dt)
            for lab, row in zip(plants.labels, rows, strict=True):
                metrics.append({"controller": name, "scenario": sc.name, "plant": lab, **row})
            summary.append({"controller": name, "scenario": sc.name, **_summary(rows)})
            td = _decimated(resp.t)
            dd = _decimated(d)
            for s in range(n_vertex):
                traces.append({"controller": name, "scenario": sc.name, "plant": plants.labels[s],
                               "t": td, "y": _decimated(resp.y[s]), "u": _decimated(resp.u[s]), "d": dd})
    return {
        "dt": dt,
        "duration_s": max(sc.duration_s for sc in scenarios),
        "scenarios": [sc.to_dict() for sc in scenarios],
        "plants": plants.to_list(),
        "controllers": [{"name": n, "kind": k, "description": desc} for n, k, _, desc in controllers],
        "metrics": metrics,
        "summary": summary,
        "traces": traces,
    }
