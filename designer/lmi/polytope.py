"""Polytopes of continuous-time plants in one common state basis.

Every vertex is the generalized plant of thesis (5.5.3)::

    x'  = A x + B1 w + B2 u
    z∞  = C1 x + D11 w + D12 u          (H∞ channel)
    z2  = C2 x + D22 u                  (H2 channel, optional)

The uncertain plant is any convex combination ``Σ λ_i Π_i`` (λ_i ≥ 0, Σ λ_i = 1) of the
vertices, which is meaningful only when all vertices share one state basis. Identified
models are therefore realized by :meth:`Polytope.from_models` in the controllable canonical
form of their transfer function (``identification.controllable_canonical``), the basis in
which the state is the partial state ζ and its derivatives for every payload.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from identification.continuous import controllable_canonical
from identification.errors import DesignerWarning, DimensionError

__all__ = [
    "Vertex",
    "Polytope",
    "BASIS_ANGLE_DEG",
    "CONTROLLABILITY_RTOL",
    "basis_mismatch",
]

#: Largest angle (degrees) between the input directions B2 (or output directions C1) of two
#: vertices before they are suspected of being written in different state bases.
BASIS_ANGLE_DEG = 45.0
#: Relative singular-value threshold of the controllability matrix.
CONTROLLABILITY_RTOL = 1e-10

_MATS = ("A", "B1", "B2", "C1", "D11", "D12", "C2", "D22")


@dataclass(frozen=True)
class Vertex:
    """One plant of the polytope (arrays are float, shapes noted for n states).

    Attributes
    ----------
    A : (n, n)   B1 : (n, nw)   B2 : (n, m)
    C1 : (p1, n) D11 : (p1, nw) D12 : (p1, m)     -- H∞ performance output z∞
    C2 : (p2, n) or None, D22 : (p2, m) or None  -- H2 performance output z2
    Cy : (py, n) or None -- measured output, used by the observer (defaults to C1)
    label : str
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    C2: np.ndarray | None = None
    D22: np.ndarray | None = None
    Cy: np.ndarray | None = None
    label: str = ""

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def has_h2(self) -> bool:
        return self.C2 is not None

    @property
    def measurement(self) -> np.ndarray:
        return self.C1 if self.Cy is None else self.Cy

    def to_spec(self) -> dict:
        out = {"label": self.label}
        for k in _MATS + ("Cy",):
            v = getattr(self, k)
            if v is not None:
                out[k] = np.asarray(v).tolist()
        return out

    def transformed(self, T: np.ndarray) -> Vertex:
        """Vertex in the state ``x̃ = T⁻¹ x`` (``T`` invertible), same transfer functions."""
        Ti = np.linalg.inv(T)
        return replace(
            self,
            A=Ti @ self.A @ T,
            B1=Ti @ self.B1,
            B2=Ti @ self.B2,
            C1=self.C1 @ T,
            C2=None if self.C2 is None else self.C2 @ T,
            Cy=None if self.Cy is None else self.Cy @ T,
        )

    def controllable(self, *, rtol: float = CONTROLLABILITY_RTOL) -> bool:
        """Rank test of ``[B2, A B2, …]`` on the balanced pair (relative singular values)."""
        n = self.n
        blocks, Mk = [], self.B2
        for _ in range(n):
            blocks.append(Mk)
            Mk = self.A @ Mk
        Wc = np.hstack(blocks)
        Wc = Wc / np.maximum(np.linalg.norm(Wc, axis=0), 1e-300)
        sv = np.linalg.svd(Wc, compute_uv=False)
        return bool(sv.size and sv[min(n, sv.size) - 1] > rtol * sv[0])


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    """Largest principal angle (degrees) between the column spaces of u and v."""
    from scipy.linalg import subspace_angles

    if not np.any(u) or not np.any(v):
        return 0.0
    return float(np.degrees(np.max(subspace_angles(u, v))))


def basis_mismatch(vertices, *, max_angle_deg: float = BASIS_ANGLE_DEG) -> list[str]:
    """Heuristic evidence that vertices are written in different state bases.

    Two models of the same physical plant written in one state basis keep their actuator
    entering the same states (``B2`` directions) and their sensor reading the same states
    (``C1`` directions) while parameters vary; a similarity transform rotates both. A pair
    whose input or output directions differ by more than ``max_angle_deg`` is reported.
    Returns one message per offending pair (empty list: no evidence).
    """
    msgs = []
    vs = list(vertices)
    for i in range(len(vs)):
        for j in range(i + 1, len(vs)):
            a_in = _angle_deg(vs[i].B2, vs[j].B2)
            a_out = _angle_deg(vs[i].C1.T, vs[j].C1.T)
            if a_in > max_angle_deg or a_out > max_angle_deg:
                msgs.append(
                    f"vertices '{vs[i].label}' and '{vs[j].label}' look like different "
                    "state bases: "
                    f"input directions B2 differ by {a_in:.1f} deg and output directions C1 by "
                    f"{a_out:.1f} deg (expected <= {max_angle_deg:g} deg for one basis); a common "
                    "Lyapunov matrix is then meaningless - realize them with Polytope.from_models"
                )
    return msgs


@dataclass(frozen=True)
class Polytope:
    """Convex hull of plant vertices sharing one state basis.

    Attributes
    ----------
    vertices : tuple of Vertex
    basis : str
        How the state is defined (``"controllable_canonical"`` for identified models,
        ``"user"`` for vertices read from a plant file).
    """

    vertices: tuple
    basis: str = "user"
    notes: tuple = field(default=())

    def __post_init__(self):
        vs = tuple(self.vertices)
        object.__setattr__(self, "vertices", vs)
        if not vs:
            raise DimensionError("a polytope needs at least one vertex, got none")
        ref = vs[0]
        for v in vs[1:]:
            for k in _MATS:
                a, b = getattr(ref, k), getattr(v, k)
                if (a is None) != (b is None):
                    raise DimensionError(
                        f"vertex '{v.label}': field {k} is {'missing' if b is None else 'present'} "
                        f"but {'present' if b is None else 'missing'} in vertex '{ref.label}'"
                    )
                if a is not None and a.shape != b.shape:
                    raise DimensionError(
                        f"vertex '{v.label}': {k} has shape {list(b.shape)}, expected "
                        f"{list(a.shape)} as in vertex '{ref.label}' "
                        "(all vertices need equal orders)"
                    )

    # -- sizes --------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.vertices[0].A.shape[0]

    @property
    def m(self) -> int:
        return self.vertices[0].B2.shape[1]

    @property
    def labels(self) -> list[str]:
        return [v.label for v in self.vertices]

    @property
    def has_h2(self) -> bool:
        return self.vertices[0].has_h2

    def __len__(self) -> int:
        return len(self.vertices)

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_models(
        cls,
        models,
        *,
        labels=None,
        order: int | None = None,
        rho: float = 1.0,
        state_weight=1.0,
        feedthrough_disturbance: bool = True,
    ) -> Polytope:
        """Polytope of SISO continuous models in one controllable canonical basis.

        Parameters
        ----------
        models : sequence of control.StateSpace or control.TransferFunction
            Continuous-time SISO models (u in V, y in the output unit), e.g.
            ``tustin_d2c(arx_to_discrete_tf(a, b, nk, dt))``.
        labels : sequence of str, optional
            Vertex names (default ``"model 0"``, ``"model 1"``, …).
        order : int, optional
            Required common order; default the order of the first model.
        rho : float
            Weight of the control effort in z2 = [W x; ρ u] (1/V).
        state_weight : float or array of shape (n,)
            Diagonal W of the state part of z2.
        feedthrough_disturbance : bool
            The disturbance enters like the input (B1 = B2); with ``True`` it also passes the
            feedthrough (D11 = D), so z∞ = y exactly; ``False`` gives D11 = 0.

        The channels are thesis (5.5.2): w enters like u, z∞ = y = C x + D u (+ D w),
        z2 = [W x; ρ u].
        """
        import control

        models = list(models)
        if not models:
            raise DimensionError("Polytope.from_models needs at least one model, got none")
        if labels is None:
            labels = [f"model {i}" for i in range(len(models))]
        labels = [str(s) for s in labels]
        if len(labels) != len(models):
            raise DimensionError(f"expected {len(models)} labels (one per model), got {len(labels)}")
        verts = []
        for mdl, lab in zip(models, labels, strict=False):
            if getattr(mdl, "dt", 0) not in (0, None):
                raise DimensionError(
                    f"model '{lab}': expected a continuous-time model (dt = 0), got dt = {mdl.dt}"
                )
            if order is None:
                order = control.ss(mdl).nstates
            try:
                cc = controllable_canonical(mdl, order=order)
            except DimensionError as exc:
                raise DimensionError(f"model '{lab}': {exc} (all vertices need equal orders)") from None
            A, B, C, D = (np.asarray(x, dtype=float) for x in (cc.A, cc.B, cc.C, cc.D))
            n = A.shape[0]
            W = np.diag(np.broadcast_to(np.asarray(state_weight, dtype=float), (n,)))
            C2 = np.vstack([W, np.zeros((1, n))])
            D22 = np.vstack([np.zeros((n, 1)), [[float(rho)]]])
            verts.append(
                Vertex(
                    A=A,
                    B1=B.copy(),
                    B2=B,
                    C1=C,
                    D11=D.copy() if feedthrough_disturbance else np.zeros_like(D),
                    D12=D,
                    C2=C2,
                    D22=D22,
                    Cy=C.copy(),
                    label=lab,
                )
            )
        poly = cls(tuple(verts), basis="controllable_canonical")
        poly.check_controllability()
        return poly

    @classmethod
    def from_spec(cls, spec: dict, *, source: str = "plant", warn: bool = True) -> Polytope:
        """Polytope from a (validated or raw) PLANT.json dictionary; see ``load_plant_spec``.

        Emits :class:`DesignerWarning` when the vertices look like different state bases
        (:func:`basis_mismatch`) or a vertex is not controllable.
        """
        from .plant_file import validate_plant_spec

        spec = validate_plant_spec(spec, source=source)
        verts = []
        for v in spec["vertices"]:
            kw = {k: (None if v.get(k) is None else np.array(v[k], dtype=float)) for k in _MATS + ("Cy",)}
            verts.append(Vertex(label=v["label"], **kw))
        poly = cls(tuple(verts), basis=spec.get("basis", "user"))
        if warn:
            poly.check_controllability()
            if poly.basis != "controllable_canonical":
                for msg in basis_mismatch(poly.vertices):
                    warnings.warn(f"{source}: {msg}", DesignerWarning, stacklevel=2)
        return poly

    def to_spec(self) -> dict:
        """PLANT.json ``vertices`` / ``labels`` / ``basis`` (no objective or region)."""
        return {
            "basis": self.basis,
            "labels": self.labels,
            "vertices": [v.to_spec() for v in self.vertices],
        }

    def check_controllability(self) -> list[str]:
        """Warn (DesignerWarning) for every vertex whose (A, B2) is not controllable."""
        bad = [v.label for v in self.vertices if not v.controllable()]
        for lab in bad:
            warnings.warn(
                f"vertex '{lab}': (A, B2) is not controllable; "
                "the uncontrollable modes must already "
                "lie in the pole region",
                DesignerWarning,
                stacklevel=3,
            )
        return bad

    # -- operations ---------------------------------------------------------------------
    def transformed(self, T: np.ndarray) -> Polytope:
        """Every vertex in the state ``x̃ = T⁻¹ x``."""
        return replace(self, vertices=tuple(v.transformed(T) for v in self.vertices))

    def balancing_scaling(self) -> np.ndarray:
        """Common diagonal state scaling ``t`` (``x = diag(t) x̃``) that balances all vertices.

        ``scipy.linalg.matrix_balance`` (powers of two, exact in floating point, no
        permutation) of the bordered matrix ``[[Σ|A_i|, Σ|[B1 B2]_i|], [Σ|[C1; C2]_i|, 0]]``,
        so that the input and output matrices are balanced together with ``A``; only the
        state part is kept (input/output scalings would change the norms). Normalized so
        that the last state keeps unit scale.
        """
        from scipy.linalg import matrix_balance

        n = self.n
        S = sum(np.abs(v.A) for v in self.vertices)
        Bs = sum(np.abs(np.hstack([v.B1, v.B2])) for v in self.vertices)
        Cs = sum(np.abs(np.vstack([v.C1] + ([v.C2] if v.C2 is not None else []))) for v in self.vertices)
        k = max(Bs.shape[1], Cs.shape[0])
        big = np.zeros((n + k, n + k))
        big[:n, :n] = S
        big[:n, n : n + Bs.shape[1]] = Bs
        big[n : n + Cs.shape[0], :n] = Cs
        _, (scale, _perm) = matrix_balance(big, permute=False, separate=True)
        t = np.asarray(scale[:n], dtype=float)
        return t / t[-1]

    def at(self, weights) -> Vertex:
        """The convex combination ``Σ λ_i Π_i`` (weights are normalized to sum 1)."""
        lam = np.asarray(weights, dtype=float)
        if lam.shape != (len(self),) or np.any(lam < 0) or not lam.sum() > 0:
            raise DimensionError(f"expected {len(self)} nonnegative weights, got {weights!r}")
        lam = lam / lam.sum()
        kw = {}
        for k in _MATS + ("Cy",):
            mats = [getattr(v, k) for v in self.vertices]
            kw[k] = None if mats[0] is None else sum(li * Mi for li, Mi in zip(lam, mats, strict=False))
        return Vertex(label="combination", **kw)

    def random_weights(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` points uniform on the simplex (Dirichlet(1, …, 1)), shape (count, N)."""
        return rng.dirichlet(np.ones(len(self)), size=count)
