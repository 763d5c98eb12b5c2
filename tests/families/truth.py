"""Replay the true plant of a plant family (``data/families/<name>/truth.json``).

Independent of the project's package code and of the data generators: numpy and scipy only, a
state-space realization stepped sample by sample (the generators use ARX difference equations;
``tests/families/test_truth.py`` checks this module against a fine-grid ODE integration).

Model (``truth.json`` ``model`` / ``timing``)::

    y(t) - y0 = num(s)/den(s) * exp(-s Td) * (u(t) - u0),   plant at rest at (u0, y0) for t < 0

The input is held between samples (ZOH); ``y[k]`` is the output at ``t = k dt``, read *before*
``u[k]`` is applied (the runtime's timing: the controller reads y[k], then sets u[k]).
Exact sampling with a dead time ``Td = m dt + tau`` (``0 <= tau < dt``)::

    x[k+1] = Phi x[k] + G_late du[k-m] + G_early du[k-m-1],   y[k] = y0 + C x[k] + D du[k-m-1]

``G_late = int_0^{dt-tau} e^{As} ds B`` (the part of the interval after the delayed switch),
``G_early = e^{A(dt-tau)} int_0^tau e^{As} ds B`` (Franklin, Powell & Workman, *Digital Control
of Dynamic Systems*, 3rd ed., sec. 4.3.4).

Use from the end-to-end tests::

    from tests.families.truth import load_family, TruePlant
    truth = load_family("servo")
    plant = TruePlant(truth["heavy"], dt=0.002)
    for k in range(n):
        y = plant.output()                 # sensor reading y[k] (absolute units)
        u = controller.step(y, r)
        plant.step(u, d=disturbance[k])    # hold u (+ input disturbance d) for one dt
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from scipy.signal import tf2ss

__all__ = ["FAMILIES", "FAMILY_NAMES", "TruthPayload", "SampledTruth", "TruePlant", "load_truth",
           "load_family", "sampled", "simulate", "impulse_response", "arx_polynomials", "RIG_NAMES",
           "recording_columns"]

#: ``data/families`` of this repository.
FAMILIES = Path(__file__).resolve().parents[2] / "data" / "families"
#: The families with a ``truth.json``.
FAMILY_NAMES = ("servo", "thermal", "arm", "unstable")
#: The rig-like families (sensor noise, closed loop, quantization, mixed sample times; no
#: equation error), checked by ``tests/families/test_rigs.py``.
RIG_NAMES = ("conveyor", "level_tank", "air_heater", "mixed_rates")


@dataclass(frozen=True)
class TruthPayload:
    """One payload of a family: the true plant and its recording conditions.

    ``num``/``den``: continuous transfer function in descending powers of s (output units per
    input unit); ``dead_time_s``: input dead time (s); ``u0``/``y0``: operating point (absolute
    units); ``u_min``/``u_max``: actuator limits; ``recording_dt``: sample time of the
    recordings (s); ``raw``: the whole ``truth.json`` entry.
    """

    family: str
    name: str
    num: np.ndarray
    den: np.ndarray
    dead_time_s: float
    u0: float
    y0: float
    u_min: float
    u_max: float
    recording_dt: float
    units: dict
    noise: dict
    folder: Path
    raw: dict = field(repr=False)

    def recording(self, kind="estimation"):
        """``(t, u, y)`` of the ``"estimation"`` or ``"validation"`` recording (CSV)."""
        path = self.folder / self.raw["recordings"][kind]["path"]
        data = np.loadtxt(path, delimiter=",", skiprows=1, comments="#")
        return data[:, 0], data[:, 1], data[:, 2]


def load_truth(path) -> dict[str, TruthPayload]:
    """Read a ``truth.json``; returns ``{payload name: TruthPayload}`` in file order."""
    path = Path(path)
    doc = json.loads(path.read_text(encoding="utf-8"))
    out = {}
    for name, p in doc["payloads"].items():
        out[name] = TruthPayload(
            family=doc["family"], name=name,
            num=np.asarray(p["num"], float), den=np.asarray(p["den"], float),
            dead_time_s=float(p["dead_time_s"]),
            u0=float(p["operating_point"]["u0"]), y0=float(p["operating_point"]["y0"]),
            u_min=float(p["actuator"]["u_min"]), u_max=float(p["actuator"]["u_max"]),
            recording_dt=float(p["recording_dt"]), units=dict(p["units"]), noise=dict(p["noise"]),
            folder=path.parent, raw=p)
    return out


def load_family(name: str) -> dict[str, TruthPayload]:
    """``load_truth(data/families/<name>/truth.json)``."""
    return load_truth(FAMILIES / name / "truth.json")


@dataclass(frozen=True)
class SampledTruth:
    """Exact ZOH sampling at ``dt`` with the delay split ``Td = m dt + tau`` (module docstring)."""

    Phi: np.ndarray
    G_late: np.ndarray
    G_early: np.ndarray
    C: np.ndarray
    D: float
    m: int
    tau: float
    dt: float


def _phi_gamma(A, B, h):
    """``(e^{Ah}, int_0^h e^{As} ds B)`` by one matrix exponential (Van Loan 1978)."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:].ravel()


def sampled(p: TruthPayload, dt: float) -> SampledTruth:
    """Exact sampled model of the payload's plant at sample time ``dt`` (s)."""
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    A, B, C, D = tf2ss(p.num, p.den)
    m = int(np.floor(p.dead_time_s / dt + 1e-9))
    tau = p.dead_time_s - m * dt
    if abs(tau) < 1e-9 * dt:
        tau = 0.0
    Phi, _ = _phi_gamma(A, B, dt)
    E_late, G_late = _phi_gamma(A, B, dt - tau)
    G_early = np.zeros_like(G_late)
    if tau > 0:
        _, I_early = _phi_gamma(A, B, tau)
        G_early = E_late @ I_early
    return SampledTruth(Phi, G_late, G_early, C.ravel(), float(D.ravel()[0]), m, tau, dt)


class TruePlant:
    """The true plant stepped at ``dt`` in absolute units (module docstring for the timing).

    Parameters
    ----------
    payload : TruthPayload
    dt : float
        Sample time (s); any value, the dead time may be fractional.
    saturate : bool
        Clip the commanded input to the actuator limits ``[u_min, u_max]`` (what the actuator
        does); the input disturbance ``d`` of :meth:`step` is added after the clip.
    """

    def __init__(self, payload: TruthPayload, dt: float, *, saturate: bool = True):
        self.payload = payload
        self.dt = float(dt)
        self.saturate = saturate
        self.model = sampled(payload, self.dt)
        self.reset()

    def reset(self) -> None:
        """Back to rest at the operating point (x = 0, past inputs = u0)."""
        self.x = np.zeros(self.model.Phi.shape[0])
        self._past = np.zeros(self.model.m + 1)  # du[k-1], du[k-2], ..., du[k-m-1]
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.dt

    def output(self) -> float:
        """Noise-free output y[k] (absolute units), before u[k] is applied."""
        return float(self.payload.y0 + self.model.C @ self.x + self.model.D * self._past[self.model.m])

    def step(self, u: float, d: float = 0.0) -> float:
        """Apply ``u`` (absolute, clipped when ``saturate``) plus input disturbance ``d`` for one
        sample; returns the input that reached the plant."""
        if self.saturate:
            u = min(max(float(u), self.payload.u_min), self.payload.u_max)
        applied = float(u) + float(d)
        du = applied - self.payload.u0
        s = self.model
        late = du if s.m == 0 else self._past[s.m - 1]
        early = self._past[s.m]
        self.x = s.Phi @ self.x + s.G_late * late + s.G_early * early
        self._past = np.roll(self._past, 1)
        self._past[0] = du
        self.k += 1
        return applied


def simulate(p: TruthPayload, u, dt: float | None = None, *, d=None, saturate: bool = False) -> np.ndarray:
    """Noise-free open-loop response ``y[k]`` (absolute) to the absolute input sequence ``u``.

    ``dt`` defaults to the recording's; ``d`` is an optional input disturbance sequence.
    """
    u = np.asarray(u, float)
    plant = TruePlant(p, p.recording_dt if dt is None else dt, saturate=saturate)
    d = np.zeros_like(u) if d is None else np.asarray(d, float)
    y = np.empty_like(u)
    for k in range(u.size):
        y[k] = plant.output()
        plant.step(u[k], d[k])
    return y


def impulse_response(p: TruthPayload, dt: float, n: int) -> np.ndarray:
    """Deviation response ``y[k] - y0`` to ``u - u0 = [1, 0, 0, ...]`` (n samples)."""
    u = np.full(n, p.u0)
    u[0] += 1.0
    return simulate(p, u, dt) - p.y0


def arx_polynomials(p: TruthPayload, dt: float):
    """Exact ARX form ``A(q)(y - y0) = B(q)(u - u0)`` at ``dt``.

    ``A`` (monic, degree n) from the poles mapped by ``z = exp(s dt)``; ``B`` (powers of q^-1
    from q^0) as ``A * h`` truncated, with ``h`` the sampled impulse response (the Markov
    parameters). Returns ``(a, b)``.
    """
    a = np.real(np.poly(np.exp(np.roots(p.den) * dt)))
    s = sampled(p, dt)
    nb = a.size + s.m + 1
    h = impulse_response(p, dt, nb + 5)
    b = np.convolve(a, h)[:nb]
    return a, b


def recording_columns(p: TruthPayload, kind: str = "estimation") -> dict[str, np.ndarray]:
    """Every column of a recording by its header name (e.g. the logged set point ``r``)."""
    path = p.folder / p.raw["recordings"][kind]["path"]
    with open(path, encoding="utf-8") as fh:
        header = next(ln for ln in fh if not ln.startswith("#")).strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, comments="#", ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}
