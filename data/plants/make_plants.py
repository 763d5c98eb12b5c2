"""Regenerate the example PLANT.json files in this folder (run from the repository root).

    python data/plants/make_plants.py
"""

from __future__ import annotations

import json
from pathlib import Path

from designer.lmi.polytope import Polytope
from identification.continuous import arx_to_discrete_tf, tustin_d2c

HERE = Path(__file__).resolve().parent

#: Thesis Table C.1 (dt = 0.05 s, nk = 0; u in V, y in degrees).
TABLE_C1 = {
    "no payload": ([-1.6432, 0.7629, -0.1197], [-0.0152, 0.0]),
    "symmetric payload": ([-1.4203, 0.6370, -0.2166], [-0.0246, 0.0]),
    "asymmetric payload": ([-1.6364, 1.5107, -0.8741], [0.0, -0.0176]),
}

#: Thesis appendix C, the state-space matrices exactly as printed (three different bases).
APPENDIX_C = {
    "no payload": {
        "A": [[17.3100, 22.6900, -22.6900], [-20.0261, -19.9739, 59.9739], [2.7156, -2.7156, -37.2844]],
        "B": [[-0.0086], [-0.0076], [0.0010]],
        "C": [[11.3450, -11.3450, 11.3450]],
        "D": [[0.0043]],
    },
    "symmetric payload": {
        "A": [[15.5646, 24.4354, -24.4354], [-20.8593, -19.1407, 59.1407], [5.2933, -5.2933, -34.7067]],
        "B": [[0.0151], [-0.0129], [-0.0033]],
        "C": [[12.2177, -12.2177, 12.2177]],
        "D": [[-0.0075]],
    },
    "asymmetric payload": {
        "A": [[24.0672, 15.9328, -15.9328], [-37.9951, -2.0049, 42.0049], [13.9261, -13.9261, -26.0739]],
        "B": [[-0.0070], [0.0184], [-0.0290]],
        "C": [[7.9664, -7.9664, 7.9664]],
        "D": [[0.0035]],
    },
}

THESIS_REGION = {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0, "min_damping": 0.707}
MIXED = {"hinf_weight": 1.0, "h2_weight": 1.0, "form": "squared"}


def thesis_polytope() -> dict:
    models = [tustin_d2c(arx_to_discrete_tf(a, b, 0, 0.05)) for a, b in TABLE_C1.values()]
    poly = Polytope.from_models(models, labels=list(TABLE_C1), basis="canonical")
    spec = poly.to_spec()
    spec["description"] = (
        "Thesis Table C.1 ARX models (dt = 0.05 s) -> Tustin d2c -> controllable canonical form "
        "(one common state basis); channels of thesis (5.5.2): B1 = B2, z_inf = y, z2 = [x; u]."
    )
    spec["objective"] = MIXED
    spec["region"] = THESIS_REGION
    return spec


def appendix_c_raw() -> dict:
    verts = []
    for label, m in APPENDIX_C.items():
        n = len(m["A"])
        verts.append({
            "label": label, "A": m["A"], "B1": m["B"], "B2": m["B"], "C1": m["C"],
            "D11": m["D"], "D12": m["D"],
            "C2": [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)] + [[0.0] * n],
            "D22": [[0.0]] * n + [[1.0]],
        })
    return {
        "description": "Thesis appendix C state-space matrices as printed: three different state "
        "bases (and 4-digit rounding); a common Lyapunov matrix is meaningless for them.",
        "basis": "user",
        "vertices": verts,
        "objective": MIXED,
        "region": THESIS_REGION,
    }


def compleib(name: str) -> dict:
    src = json.loads((HERE / "compleib" / "plants.json").read_text())[name]
    v = {k: src[k] for k in ("A", "B1", "B2", "C1", "D11", "D12")}
    v["label"] = name
    v["C2"], v["D22"] = src["C1"], src["D12"]
    return {
        "description": f"COMPleib v1.1 plant {name} (F. Leibfritz 2005), state-feedback form; "
        f"z2 = z_inf. Riccati optima: H2 {src['reference']['h2_optimal_state_feedback']!r}, "
        f"H-inf {src['reference']['hinf_optimal_state_feedback']!r}.",
        "vertices": [v],
        "objective": {"hinf_weight": 1.0, "h2_weight": 0.0},
        "region": {"alpha": None, "disk_radius": None, "min_damping": None},
    }


def main() -> None:
    files = {
        "thesis_polytope.json": thesis_polytope(),
        "thesis_appendix_c_raw.json": appendix_c_raw(),
        "compleib_HE1.json": compleib("HE1"),
        "compleib_DIS1.json": compleib("DIS1"),
    }
    for fname, doc in files.items():
        (HERE / fname).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        print("wrote", HERE / fname)


if __name__ == "__main__":
    main()
