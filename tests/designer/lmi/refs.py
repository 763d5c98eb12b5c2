"""Independent references for the LMI tests (no LMI code from designer.lmi is used here).

* ``riccati_h2``: optimal state-feedback H2 norm from the LQR Riccati equation with the cross
  term (scipy ``solve_continuous_are``), ``‖T‖₂² = tr(B1ᵀ P B1)``.
* ``riccati_hinf``: optimal state-feedback H∞ norm by bisection on the game Riccati equation
  (Doyle, Glover, Khargonekar & Francis 1989): γ is achievable iff the ARE with
  ``R = diag(−γ² I, D12ᵀD12)`` has a stabilizing solution ``P ⪰ 0``.
* ``central_hinf_gain``: the central controller ``K = −(D12ᵀD12)⁻¹(B2ᵀP + D12ᵀC1)`` of that
  ARE at a given γ (Zhou, Doyle & Glover, *Robust and Optimal Control*, sec. 16.9).
* ``riccati_h2_discrete``: discrete LQR with cross term (scipy ``solve_discrete_are``),
  ``‖T‖₂² = tr(B1ᵀ P B1)`` (impulse at k = 0, no feedthrough from w).
* ``riccati_hinf_discrete``: discrete full-information game (Green & Limebeer, *Linear
  Robust Control*, ch. 11; Stoorvogel 1992): γ is achievable iff the DARE with
  ``B = [B1 B2]``, ``R = diag(−γ² I, D12ᵀD12)`` has a stabilizing solution ``P ⪰ 0`` with
  ``γ² I − B1ᵀ P B1 ≻ 0``; bisection on γ. The static state feedback of the saddle point
  (``P̃ = P + P B1 (γ² I − B1ᵀ P B1)⁻¹ B1ᵀ P``, ``K = −(D12ᵀD12 + B2ᵀP̃B2)⁻¹(B2ᵀP̃A + D12ᵀC1)``)
  is ``central_hinf_gain_discrete``.
* Thesis data (Table C.1, appendix C), COMPleib plants (``data/plants/compleib``), the DaISy
  robot arm (``data/daisy``) and literature plants — all read from this repository.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from identification.continuous import arx_to_discrete_tf, tustin_d2c

REPO = Path(__file__).resolve().parents[3]
PLANTS = REPO / "data" / "plants"
COMPLEIB = PLANTS / "compleib" / "plants.json"
COMPLEIB_MORE = PLANTS / "compleib" / "more_plants.json"
ROBOT_ARM = REPO / "data" / "daisy" / "robot_arm_dat.mat"

TABLE_C1 = {
    "no payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric payload": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric payload": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}

#: Thesis section 5.6 region (given explicitly wherever a test needs it).
THESIS_REGION = {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0, "min_damping": 0.707}
NO_REGION = {"alpha": None, "disk_radius": None, "min_damping": None}


def thesis_models():
    """Table C.1 → discrete TF (dt = 0.05 s, nk = 0) → Tustin continuous models."""
    return [tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)) for a, b in TABLE_C1.values()]


def riccati_h2(A, B1, B2, C1, D12) -> float:
    R = D12.T @ D12
    P = sla.solve_continuous_are(A, B2, C1.T @ C1, R, s=C1.T @ D12)
    return float(np.sqrt(np.trace(B1.T @ P @ B1)))


def _game_P(A, B1, B2, C1, D12, g):
    nw = B1.shape[1]
    B = np.hstack([B1, B2])
    R = sla.block_diag(-g * g * np.eye(nw), D12.T @ D12)
    S = np.hstack([np.zeros((A.shape[0], nw)), C1.T @ D12])
    try:
        P = sla.solve_continuous_are(A, B, C1.T @ C1, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    Pm = 0.5 * (P + P.T)
    if np.min(np.linalg.eigvalsh(Pm)) < -1e-9 * max(1.0, np.abs(Pm).max()):
        return None
    F = np.linalg.solve(R, B.T @ Pm + S.T)
    if np.max(np.linalg.eigvals(A - B @ F).real) >= 0:
        return None
    res = A.T @ Pm + Pm @ A + C1.T @ C1 - (Pm @ B + S) @ F
    if np.abs(res).max() > 1e-6 * max(1.0, np.abs(Pm).max()):
        return None
    return Pm


def _bisect(ok, *, rtol):
    lo, hi = 0.0, 1.0
    while not ok(hi):
        lo, hi = hi, hi * 2.0
        if hi > 1e12:
            raise ValueError("no achievable level found")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def riccati_hinf(A, B1, B2, C1, D12, *, rtol=1e-10) -> float:
    """Bisection on γ for the state-feedback game ARE (D11 = 0, D12 full column rank)."""
    return _bisect(lambda g: _game_P(A, B1, B2, C1, D12, g) is not None, rtol=rtol)


def central_hinf_gain(A, B1, B2, C1, D12, gamma) -> np.ndarray:
    """Central state feedback ``u = K x`` of the game ARE at level ``gamma`` (> γ*)."""
    P = _game_P(A, B1, B2, C1, D12, gamma)
    if P is None:
        raise ValueError(f"gamma {gamma!r} is not achievable")
    return -np.linalg.solve(D12.T @ D12, B2.T @ P + D12.T @ C1)


def riccati_h2_discrete(A, B1, B2, C1, D12) -> float:
    R = D12.T @ D12
    P = sla.solve_discrete_are(A, B2, C1.T @ C1, R, s=C1.T @ D12)
    return float(np.sqrt(np.trace(B1.T @ P @ B1)))


def _game_P_discrete(A, B1, B2, C1, D12, g):
    nw = B1.shape[1]
    B = np.hstack([B1, B2])
    R = sla.block_diag(-g * g * np.eye(nw), D12.T @ D12)
    S = np.hstack([np.zeros((A.shape[0], nw)), C1.T @ D12])
    try:
        P = sla.solve_discrete_are(A, B, C1.T @ C1, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    Pm = 0.5 * (P + P.T)
    scale = max(1.0, np.abs(Pm).max())
    if np.min(np.linalg.eigvalsh(Pm)) < -1e-9 * scale:
        return None
    if np.min(np.linalg.eigvalsh(g * g * np.eye(nw) - B1.T @ Pm @ B1)) <= 0:
        return None
    F = np.linalg.solve(R + B.T @ Pm @ B, B.T @ Pm @ A + S.T)
    if np.max(np.abs(np.linalg.eigvals(A - B @ F))) >= 1:
        return None
    res = A.T @ Pm @ A - Pm + C1.T @ C1 - (A.T @ Pm @ B + S) @ F
    if np.abs(res).max() > 1e-6 * scale:
        return None
    return Pm


def riccati_hinf_discrete(A, B1, B2, C1, D12, *, rtol=1e-9) -> float:
    """Bisection on γ for the discrete full-information game DARE (D11 = 0)."""
    return _bisect(lambda g: _game_P_discrete(A, B1, B2, C1, D12, g) is not None, rtol=rtol)


def central_hinf_gain_discrete(A, B1, B2, C1, D12, gamma) -> np.ndarray:
    """Static state feedback of the discrete game's saddle point at level ``gamma``."""
    P = _game_P_discrete(A, B1, B2, C1, D12, gamma)
    if P is None:
        raise ValueError(f"gamma {gamma!r} is not achievable")
    nw = B1.shape[1]
    Pt = P + P @ B1 @ np.linalg.solve(gamma * gamma * np.eye(nw) - B1.T @ P @ B1, B1.T @ P)
    return -np.linalg.solve(D12.T @ D12 + B2.T @ Pt @ B2, B2.T @ Pt @ A + D12.T @ C1)


def compleib(name: str) -> dict:
    """COMPleib plant ``name`` from ``data/plants/compleib`` (plants.json or more_plants.json)."""
    for path in (COMPLEIB, COMPLEIB_MORE):
        d = json.loads(path.read_text())
        if name in d:
            d = d[name]
            return {k: (np.array(v, dtype=float) if k != "reference" else v) for k, v in d.items()}
    raise KeyError(name)


def compleib_more_names() -> list[str]:
    return [k for k in json.loads(COMPLEIB_MORE.read_text()) if not k.startswith("_")]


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


def zoh(p: dict, dt: float) -> dict:
    """Exact ZOH of the plant's (A, [B1 B2]) (scipy expm of the augmented matrix)."""
    A, B1, B2 = p["A"], p["B1"], p["B2"]
    n, nw, m = A.shape[0], B1.shape[1], B2.shape[1]
    M = np.zeros((n + nw + m, n + nw + m))
    M[:n, :n] = A
    M[:n, n:] = np.hstack([B1, B2])
    E = sla.expm(M * dt)
    out = dict(p)
    out.update(A=E[:n, :n], B1=E[:n, n:n + nw], B2=E[:n, n + nw:])
    return out


def spec_single(p: dict, objective: dict, region: dict | None = None, dt: float | None = None) -> dict:
    v = {k: np.asarray(p[k]).tolist() for k in ("A", "B1", "B2", "C1", "D11", "D12")}
    v["C2"], v["D22"] = v["C1"], v["D12"]
    out = {"vertices": [v], "objective": objective, "region": NO_REGION if region is None else region}
    if dt:
        out["dt"] = dt
    return out


def robot_arm_models(dt: float = 1.0, segments: int = 1):
    """ARX(10, 10, 1) fits of the DaISy robot arm (whole record, or ``segments`` equal parts),
    by plain least squares (numpy lstsq), as discrete transfer functions at ``dt``."""
    import scipy.io

    d = scipy.io.loadmat(ROBOT_ARM)["robot_arm_dat"]
    u, y = d[:, 0], d[:, 1]
    na = nb = 10
    out = []
    N = len(u) // segments
    for s in range(segments):
        uu, yy = u[s * N:(s + 1) * N], y[s * N:(s + 1) * N]
        rows = []
        for k in range(na, len(uu)):
            rows.append(np.concatenate([-yy[k - na:k][::-1], uu[k - nb:k][::-1]]))
        Phi = np.array(rows)
        theta = np.linalg.lstsq(Phi, yy[na:], rcond=None)[0]
        a, b = theta[:na], theta[na:]
        out.append(arx_to_discrete_tf(a, b, 1, dt))
    return out
