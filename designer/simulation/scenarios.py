"""The closed-loop validation suite.

Plants: every polytope vertex and random interior points (convex combinations, Dirichlet(1)
weights, of the vertex matrices in their common basis — which is what the polytope means), as
continuous ``(A, B, C, D)`` models (sampled by the simulator) or, in the discrete domain, as the
strictly proper sampled triples ``(A, B, C)`` themselves. Scenarios: output or input (load)
disturbances and set-point changes, steps or sines, with white sensor noise, the controller at
its sample time and the actuator limits. Every controller runs through the deployable runtime's
arithmetic (:mod:`designer.runtime`, compiled by
:func:`designer.simulation.closed_loop.simulate_lti_batch`), in absolute units around the
operating point.

Metrics per run and the verdict: :mod:`designer.simulation.requirements`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .closed_loop import simulate_lti_batch
from .requirements import run_metrics, verdict

__all__ = ["Scenario", "PlantSet", "interior_plants", "run_validation_suite", "MAX_TRACE_POINTS",
           "METRIC_KEYS"]

MAX_TRACE_POINTS = 600
#: Metrics written per run (validation.json ``metrics[i]``) and summarized.
METRIC_KEYS = ("settling_time_s", "final_error", "peak_error", "overshoot_percent", "saturated_fraction",
               "control_tv", "noise_gain", "rms_error", "max_error")


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    Attributes
    ----------
    name : str
    kind : {"step", "sine"}
    channel : {"output", "input", "reference"}
        Output disturbance (output units, added to the measured plant output), input (load)
        disturbance (input units, added to the command at the plant), or set-point change
        (output units, relative to the operating point).
    amplitude : float
    duration_s, onset_s : float
        Length of the run and start of the disturbance, s.
    frequency_hz : float or None
    noise_std : float
        White sensor noise, output units.
    """

    name: str
    kind: str
    amplitude: float
    duration_s: float
    channel: str = "output"
    onset_s: float = 0.0
    frequency_hz: float | None = None
    noise_std: float = 0.0

    @classmethod
    def from_dict(cls, d: dict, *, noise_std: float) -> Scenario:
        return cls(name=d["name"], kind=d["kind"], amplitude=float(d["amplitude"]),
                   duration_s=float(d["duration_s"]), channel=d.get("channel", "output"),
                   onset_s=float(d.get("onset_s", 0.0)), frequency_hz=d.get("frequency_hz"),
                   noise_std=float(noise_std))

    def signal(self, dt: float) -> np.ndarray:
        """The disturbance (or set-point offset) sampled at ``dt``, shape (N,)."""
        t = dt * np.arange(int(round(self.duration_s / dt)))
        if self.kind == "step":
            return np.where(t >= self.onset_s - 1e-12, self.amplitude, 0.0)
        return np.where(t >= self.onset_s - 1e-12,
                        self.amplitude * np.sin(2 * np.pi * self.frequency_hz * (t - self.onset_s)), 0.0)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "channel": self.channel, "amplitude": self.amplitude,
                "frequency_hz": self.frequency_hz, "duration_s": self.duration_s, "onset_s": self.onset_s,
                "noise_std": self.noise_std}


@dataclass(frozen=True)
class PlantSet:
    """Plants to validate on (deviation units around the operating point).

    ``arrays`` is ``(A (S,n,n), B (S,n,1), C (S,1,n), D (S,1,1))`` for continuous plants or
    ``(A, B, C)`` strictly proper triples at the controller dt for sampled ones; ``weights``
    (S, M) are the convex weights over the M vertices.
    """

    arrays: tuple
    labels: tuple
    kinds: tuple
    weights: np.ndarray

    @property
    def sampled(self) -> bool:
        return len(self.arrays) == 3

    def __len__(self) -> int:
        return len(self.labels)

    def to_list(self) -> list[dict]:
        return [{"label": lab, "kind": k, "weights": w}
                for lab, k, w in zip(self.labels, self.kinds, self.weights.tolist(), strict=True)]


def interior_plants(vertices, labels, *, count: int, seed: int) -> PlantSet:
    """The vertices followed by ``count`` random convex combinations of them.

    ``vertices`` are tuples of arrays in one common state basis: ``(A, B, C, D)`` continuous or
    ``(A, B, C)`` sampled.
    """
    M = len(vertices)
    rng = np.random.default_rng(seed)
    W = np.vstack([np.eye(M), rng.dirichlet(np.ones(M), size=count) if count else np.zeros((0, M))])
    parts = len(vertices[0])
    stack = [np.array([np.asarray(v[j], dtype=float) for v in vertices]) for j in range(parts)]
    mats = tuple(np.einsum("sm,m...->s...", W, s) for s in stack)
    labs = tuple(labels) + tuple(f"interior {i + 1}" for i in range(count))
    kinds = ("vertex",) * M + ("interior",) * count
    return PlantSet(mats, labs, kinds, W)


def _decimated(x, n_max=MAX_TRACE_POINTS):
    step = max(1, -(-x.shape[-1] // n_max))
    return x[..., ::step]


#: Metrics of a step taken from the noise-free run: they describe the deterministic response
#: (a single noise sample outside the band must not count as "not settled", the noise a loop
#: passes to the output is neither an offset nor a limit cycle); the noise is judged by
#: ``noise_gain`` / the loop's noise-to-control gain. With 1 % sensor noise on the conveyor family
#: the noisy run's final-window mean and peak-to-peak failed a certified design on 13 plants.
NOISE_FREE_KEYS = ("settling_time_s", "overshoot_percent", "final_error", "oscillation", "oscillation_ptp",
                   "band")


def _rows(sc: Scenario, resp, u_min: float, u_max: float, clean=None) -> list[dict]:
    """Metric rows of one scenario, one per plant; ``clean`` is the noise-free run of a step
    (see :data:`NOISE_FREE_KEYS`)."""
    scale = abs(sc.amplitude) if sc.channel in ("output", "reference") else None
    m = run_metrics(resp.t, resp.e, resp.u, kind=sc.kind, onset_s=sc.onset_s, scale=scale,
                    u_min=u_min, u_max=u_max, noise_std=sc.noise_std, frequency_hz=sc.frequency_hz)
    if clean is not None:
        mc = run_metrics(clean.t, clean.e, clean.u, kind=sc.kind, onset_s=sc.onset_s, scale=scale,
                         u_min=u_min, u_max=u_max, noise_std=0.0, frequency_hz=sc.frequency_hz)
        for k in NOISE_FREE_KEYS:
            if k in mc:
                m[k] = mc[k]
    S = resp.e.shape[0]
    rows = []
    for s in range(S):
        row = {"kind": sc.kind, "band": float(m["band"][s]), "oscillation": bool(m["oscillation"][s]),
               "oscillation_ptp": float(m["oscillation_ptp"][s]), "diverged": bool(m["diverged"][s])}
        for k in METRIC_KEYS:
            row[k] = float(m[k][s]) if k in m else None
        rows.append(row)
    return rows


def _summary(rows: list[dict]) -> dict:
    out = {}
    for key in METRIC_KEYS:
        vals = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
        vals = vals[~np.isnan(vals)]
        out[key] = None if vals.size == 0 else {"median": float(np.median(vals)),
                                                "worst": float(np.max(vals))}
    out["diverged_count"] = int(sum(r["diverged"] for r in rows))
    out["oscillating_count"] = int(sum(r["oscillation"] for r in rows))
    out["runs"] = len(rows)
    return out


def run_validation_suite(plants: PlantSet, controllers, scenarios, *, seed: int = 0,
                         limits: dict | None = None, loop_rows: dict | None = None,
                         loop_limits: dict | None = None) -> dict:
    """Simulate every controller on every plant and scenario, and judge it.

    Parameters
    ----------
    plants : PlantSet
    controllers : sequence of (name, kind, gains_doc, description)
        ``kind`` is ``"lmi"``, ``"rfl"`` or ``"pid"``; ``gains_doc`` a gains.json document (v2).
    scenarios : sequence of Scenario
    seed : int
        Sensor-noise seed (the same noise for every controller: a fair comparison).
    limits : dict, optional
        ``{scenario: {requirement: limit}}`` (see :func:`designer.simulation.requirements.verdict`).
    loop_rows : dict, optional
        ``{controller: [{"plant", "disk_margin", ...}]}`` loop-level figures per plant.
    loop_limits : dict, optional
        Loop-level limits (``min_disk_margin``, ``noise_to_control_gain``).

    Returns
    -------
    dict
        The body of ``validation.json``: ``scenarios``, ``plants``, ``controllers``, ``metrics``,
        ``summary``, ``traces`` (vertices, decimated), ``envelopes`` (interior plants, min/max),
        ``verdict``.
    """
    metrics, summary, traces, envelopes, verdicts = [], [], [], [], {}
    n_vertex = sum(k == "vertex" for k in plants.kinds)
    interior = np.array([k == "interior" for k in plants.kinds])
    dt = None
    for name, kind, doc, _desc in controllers:
        dt = float(doc["dt"])
        u_min, u_max = float(doc["actuator"]["u_min"]), float(doc["actuator"]["u_max"])
        rows_c = []
        for sc in scenarios:
            d = sc.signal(dt)
            kw = {"output": "output_disturbance", "input": "input_disturbance", "reference": "reference"}
            resp = simulate_lti_batch(plants.arrays, doc, kind=kind, dt=dt, t_final=d.size * dt,
                                      noise_std=sc.noise_std, seed=seed,
                                      **{kw[sc.channel]: d})
            clean = None
            if sc.kind == "step" and sc.noise_std > 0:
                clean = simulate_lti_batch(plants.arrays, doc, kind=kind, dt=dt, t_final=d.size * dt,
                                           noise_std=0.0, seed=seed, **{kw[sc.channel]: d})
            rows = _rows(sc, resp, u_min, u_max, clean)
            for lab, row in zip(plants.labels, rows, strict=True):
                metrics.append({"controller": name, "scenario": sc.name, "plant": lab, **row})
                rows_c.append({"scenario": sc.name, "plant": lab, **row})
            summary.append({"controller": name, "scenario": sc.name, **_summary(rows)})
            td = _decimated(resp.t)
            for s in range(n_vertex):
                traces.append({"controller": name, "scenario": sc.name, "plant": plants.labels[s],
                               "t": td, "y": _decimated(resp.y[s]), "u": _decimated(resp.u[s]),
                               "e": _decimated(resp.e[s]), "d": _decimated(d)})
            if interior.any():
                yi, ui = resp.y[interior], resp.u[interior]
                envelopes.append({"controller": name, "scenario": sc.name, "t": td,
                                  "y_min": _decimated(yi.min(axis=0)), "y_max": _decimated(yi.max(axis=0)),
                                  "u_min": _decimated(ui.min(axis=0)), "u_max": _decimated(ui.max(axis=0))})
        loop = list((loop_rows or {}).get(name, []))
        ng = [r for r in rows_c if r.get("noise_gain") is not None and np.isfinite(r["noise_gain"])]
        measured = any("noise_to_control_gain" in r for r in loop)  # exact (linear loop) beats sampled
        if ng and not measured and (loop_limits or {}).get("noise_to_control_gain") not in (None, "none"):
            by_plant = {}
            for r in ng:
                by_plant[r["plant"]] = max(by_plant.get(r["plant"], 0.0), r["noise_gain"])
            loop += [{"plant": p, "noise_to_control_gain": g} for p, g in by_plant.items()]
        verdicts[name] = verdict(rows_c, limits or {}, loop_rows=loop, loop_limits=loop_limits)
    return {
        "dt": dt,
        "scenarios": [sc.to_dict() for sc in scenarios],
        "plants": plants.to_list(),
        "controllers": [{"name": n, "kind": k, "description": desc} for n, k, _, desc in controllers],
        "metrics": metrics,
        "summary": summary,
        "traces": traces,
        "envelopes": envelopes,
        "verdict": verdicts,
    }
