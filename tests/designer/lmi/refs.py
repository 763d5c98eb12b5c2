"""Independent references for the LMI tests (no LMI code from designer.lmi is used here).

* ``riccati_h2``: optimal state-feedback H2 norm from the LQR Riccati equation with the cross
  term (scipy ``solve_continuous_are``), ``‖T‖₂² = tr(B1ᵀ P B1)``.
* ``riccati_hinf``: optimal state-feedback H∞ norm by bisection on the game Riccati equation
  (Doyle, Glover, Khargonekar & Francis 1989): γ is achievable iff the ARE with
  ``R = diag(−γ² I, D12ᵀD12)`` has a stabilizing solution ``P ⪰ 0``.
* Thesis data (Table C.1, appendix C) and literature plants.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from identification.continuous import arx_to_discrete_tf, tustin_d2c

COMPLEIB = Path("/work/shared/data/compleib/plants.json")
REPO = Path(__file__).resolve().parents[3]
PLANTS = REPO / "data" / "plants"

TABLE_C1 = {
    "no payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric payload": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric payload": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}

NO_REGION = {"alpha": None, "disk_radius": None, "min_damping": None}


def thesis_models():
    """Table C.1 → discrete TF (dt = 0.05 s, nk = 0) → Tustin continuous models."""
    return [tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)) for a, b in TABLE_C1.values()]


def riccati_h2(A, B1, B2, C1, D12) -> float:
    R = D12.T @ D12
    P = sla.solve_continuous_are(A, B2, C1.T @ C1, R, s=C1.T @ D12)
    return float(np.sqrt(np.trace(B1.T @ P @ B1)))


def _game_ok(A, B1, B2, C1, D12, g) -> bool:
    nw = B1.shape[1]
    B = np.hstack([B1, B2])
    R = sla.block_diag(-g * g * np.eye(nw), D12.T @ D12)
    S = np.hstack([np.zeros((A.shape[0], nw)), C1.T @ D12])
    try:
        P = sla.solve_continuous_are(A, B, C1.T @ C1, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return False
    if not np.all(np.isfinite(P)):
        return False
    Pm = 0.5 * (P + P.T)
    if np.min(np.linalg.eigvalsh(Pm)) < -1e-9 * max(1.0, np.abs(Pm).max()):
        return False
    F = np.linalg.solve(R, B.T @ Pm + S.T)
    if np.max(np.linalg.eigvals(A - B @ F).real) >= 0:
        return False
    res = A.T @ Pm + Pm @ A + C1.T @ C1 - (Pm @ B + S) @ F
    return bool(np.abs(res).max() <= 1e-6 * max(1.0, np.abs(Pm).max()))


def riccati_hinf(A, B1, B2, C1, D12, *, rtol=1e-10) -> float:
    """Bisection on γ for the state-feedback game ARE (D11 = 0, D12 full column rank)."""
    lo = 0.0
    hi = 1.0
    while not _game_ok(A, B1, B2, C1, D12, hi):
        lo, hi = hi, hi * 2.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _game_ok(A, B1, B2, C1, D12, mid):
            hi = mid
        else:
            lo = mid
    return hi


def compleib(name: str) -> dict:
    d = json.loads(COMPLEIB.read_text())[name]
    return {k: (np.array(v, dtype=float) if k != "reference" else v) for k, v in d.items()}


def two_mass_spring(k: float = 1.0, m1: float = 1.0, m2: float = 1.0) -> dict:
    """Two-mass-spring ACC benchmark (Wie & Bernstein 1992): u and w act on mass 1 and 2.

    State [x1, x2, v1, v2]; z = [x1; x2; v1; v2 weighted 0.1; u] so that D12 = [0; 1] has full
    column rank and (A, C1) is observable.
    """
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-k / m1, k / m1, 0, 0], [k / m2, -k / m2, 0, 0]],
                 dtype=float)
    B2 = np.array([[0.0], [0.0], [1.0 / m1], [0.0]])
    B1 = np.array([[0.0], [0.0], [0.0], [1.0 / m2]])
    C1 = np.vstack([np.diag([1.0, 1.0, 0.1, 0.1]), np.zeros((1, 4))])
    D12 = np.vstack([np.zeros((4, 1)), [[1.0]]])
    return {"A": A, "B1": B1, "B2": B2, "C1": C1, "D11": np.zeros((5, 1)), "D12": D12}


def spec_single(p: dict, objective: dict, region: dict | None = None) -> dict:
    v = {k: np.asarray(p[k]).tolist() for k in ("A", "B1", "B2", "C1", "D11", "D12")}
    v["C2"], v["D22"] = v["C1"], v["D12"]
    return {"vertices": [v], "objective": objective, "region": NO_REGION if region is None else region}
