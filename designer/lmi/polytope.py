"""Polytopes of plants in one common, well-conditioned state basis (continuous or discrete).

Every vertex is the generalized plant of thesis (5.5.3), continuous (``dt = 0``) or discrete::

    x' = A x + B1 w + B2 u      or      x[k+1] = A x[k] + B1 w[k] + B2 u[k]
    z∞ = C1 x + D11 w + D12 u          (H∞ channel)
    z2 = C2 x + D22 u                  (H2 channel, optional)
    y  = Cy x + Dy u + Dyw w           (measured output: observer and integrator)

The uncertain plant is any convex combination ``Σ λ_i Π_i`` (λ_i ≥ 0, Σ λ_i = 1) of the
vertices, which is meaningful only when all vertices share one state basis. Identified models
are therefore first realized in one basis with a common meaning — the controllable canonical
form of each continuous model (:meth:`Polytope.from_models`), or for discrete models at the
controller rate their delay-free part in that basis plus the input memory
(:meth:`Polytope.from_sampled`) — and then moved by **one common similarity transform**
``x_canonical = T x`` chosen for numerical conditioning: a power-of-two diagonal scaling
followed by the balanced basis of the centre of the polytope (Gramians of the centre shifted
to stability, so integrating and unstable plants work too; the memory states are kept as
they are). A common similarity transform keeps every vertex's transfer function and maps the
convex hull onto the convex hull, so the polytope is the same set of plants.
"""

from __future__ import annotations

import math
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
    "conditioning_transform",
    "row_col_norm_ratio",
]

#: Largest angle (degrees) between the input directions B2 (or output directions C1) of two
#: vertices before they are suspected of being written in different state bases.
BASIS_ANGLE_DEG = 45.0
#: Relative singular-value threshold of the controllability matrix.
CONTROLLABILITY_RTOL = 1e-10
#: Hankel singular values of the shifted centre below this fraction of the largest are
#: floored to it when building the balancing transform (bounds its condition number).
HSV_FLOOR = 1e-8
#: Continuous shift: the slowest pole of the centre is moved to Re s <= -SHIFT * (its largest
#: |pole|) before the Gramians are computed; discrete: spectral radius scaled to <= DISCRETE_RADIUS.
SHIFT = 0.1
DISCRETE_RADIUS = 0.95

_MATS = ("A", "B1", "B2", "C1", "D11", "D12", "C2", "D22")
_OPT = ("Cy", "Dy", "Dyw")


@dataclass(frozen=True)
class Vertex:
    """One plant of the polytope (arrays are float, shapes noted for n states).

    Attributes
    ----------
    A : (n, n)   B1 : (n, nw)   B2 : (n, m)
    C1 : (p1, n) D11 : (p1, nw) D12 : (p1, m)     -- H∞ performance output z∞
    C2 : (p2, n) or None, D22 : (p2, m) or None  -- H2 performance output z2
    Cy : (py, n) or None -- measured output (default C1); Dy (py, m), Dyw (py, nw) or None
        (zeros) its feedthroughs of u and w (used by the integrator augmentation)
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
    Dy: np.ndarray | None = None
    Dyw: np.ndarray | None = None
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

    @property
    def measurement_feedthrough(self) -> np.ndarray:
        C = self.measurement
        return np.zeros((C.shape[0], self.B2.shape[1])) if self.Dy is None else self.Dy

    @property
    def measurement_disturbance(self) -> np.ndarray:
        C = self.measurement
        return np.zeros((C.shape[0], self.B1.shape[1])) if self.Dyw is None else self.Dyw

    def to_spec(self) -> dict:
        out = {"label": self.label}
        for k in _MATS + _OPT:
            v = getattr(self, k)
            if v is not None:
                out[k] = np.asarray(v).tolist()
        return out

    def transformed(self, T: np.ndarray, Ti: np.ndarray | None = None) -> Vertex:
        """Vertex in the state ``x̃ = T⁻¹ x`` (``T`` invertible), same transfer functions."""
        Ti = np.linalg.inv(T) if Ti is None else Ti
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
        """Popov–Belevitch–Hautus test: ``[A − λ I, B2]`` has full row rank at every
        eigenvalue λ of A (smallest singular value above ``rtol · ‖[A, B2]‖``). Unlike the
        rank of ``[B2, A B2, …]`` it stays reliable at high orders."""
        n = self.n
        if n == 0:
            return True
        scale = max(float(np.linalg.norm(np.hstack([self.A, self.B2]), 2)), 1e-300)
        for lam in np.linalg.eigvals(self.A):
            M = np.hstack([self.A - lam * np.eye(n), self.B2])
            sv = np.linalg.svd(M, compute_uv=False)
            if sv[n - 1] <= rtol * scale:
                return False
        return True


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


def row_col_norm_ratio(vertices) -> float:
    """Conditioning figure: max over vertices of (largest / smallest) ``‖row_i A‖ + ‖col_i A‖``.

    1 for a perfectly balanced state scaling; large when the states live on very different
    scales (raw companion forms)."""
    out = 1.0
    for v in vertices:
        r = np.linalg.norm(v.A, axis=1) + np.linalg.norm(v.A, axis=0)
        out = max(out, float(r.max() / max(r.min(), 1e-300)))
    return out


def _psd_factor(W: np.ndarray) -> np.ndarray:
    """``F`` with ``F Fᵀ = W`` (symmetric PSD part of W; tiny negative eigenvalues clipped)."""
    W = 0.5 * (W + W.T)
    lam, U = np.linalg.eigh(W)
    top = max(float(lam.max()), 1e-300)
    return U * np.sqrt(np.maximum(lam, top * 1e-16))


def conditioning_transform(A, B, C, *, dt: float = 0.0) -> tuple[np.ndarray, dict]:
    """Similarity ``T`` (``x = T x̃``) putting ``(A, B, C)`` into a well-conditioned basis.

    1. Exact power-of-two diagonal scaling ``D`` (``scipy.linalg.matrix_balance`` of the
       bordered matrix ``[[|A|, |B|], [|C|, 0]]``, state part only).
    2. Balanced basis (square-root algorithm) of the scaled system after shifting it to
       stability: continuous ``A − σ I`` with the slowest pole at ``Re s <= −SHIFT·max|λ|``;
       discrete ``A / ρ`` with spectral radius ``DISCRETE_RADIUS`` (integrators, unstable
       plants). Hankel singular values below ``HSV_FLOOR`` of the largest are floored.
       Column signs are fixed so that ``T⁻¹ B[:, 0] >= 0`` (deterministic).

    Returns ``T`` and a dict describing the steps (shift, Hankel singular values, cond(T)).
    """
    from scipy.linalg import matrix_balance, solve_continuous_lyapunov, solve_discrete_lyapunov

    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    k = max(B.shape[1], C.shape[0])
    big = np.zeros((n + k, n + k))
    big[:n, :n] = np.abs(A)
    big[:n, n:n + B.shape[1]] = np.abs(B)
    big[n:n + C.shape[0], :n] = np.abs(C)
    _, (scale, _perm) = matrix_balance(big, permute=False, separate=True)
    d = np.asarray(scale[:n], dtype=float)
    d = d / d[-1]
    As, Bs, Cs = (A * d[None, :]) / d[:, None], B / d[:, None], C * d[None, :]
    ev = np.linalg.eigvals(As)
    info = {"diagonal_scaling": d.tolist()}
    try:
        if dt == 0:
            wref = float(np.max(np.abs(ev))) or float(np.linalg.norm(As)) or 1.0
            sigma = max(0.0, float(np.max(ev.real)) + SHIFT * wref)
            Ash = As - sigma * np.eye(n)
            Wc = solve_continuous_lyapunov(Ash, -Bs @ Bs.T)
            Wo = solve_continuous_lyapunov(Ash.T, -Cs.T @ Cs)
            info["shift"] = {"kind": "A - sigma I", "sigma": sigma}
        else:
            rho = float(np.max(np.abs(ev)))
            f = min(1.0, DISCRETE_RADIUS / rho) if rho > 0 else 1.0
            Ash = As * f
            Wc = solve_discrete_lyapunov(Ash, Bs @ Bs.T)
            Wo = solve_discrete_lyapunov(Ash.T, Cs.T @ Cs)
            info["shift"] = {"kind": "A * f", "f": f}
        Lc, Lo = _psd_factor(Wc), _psd_factor(Wo)
        U, s, Vt = np.linalg.svd(Lo.T @ Lc)
        if not (np.all(np.isfinite(s)) and s[0] > 0):
            raise np.linalg.LinAlgError("degenerate Gramians")
        sf = np.maximum(s, HSV_FLOOR * s[0])
        Tb = (Lc @ Vt.T) / np.sqrt(sf)[None, :]
        Tbi = (U / np.sqrt(sf)[None, :]).T @ Lo.T
        # Tbi @ Tb = I only when the floor is inactive; use the exact inverse
        Tbi = np.linalg.inv(Tb)
        sign = np.sign(Tbi @ Bs[:, 0])
        sign[sign == 0] = 1.0
        Tb = Tb * sign[None, :]
        T = d[:, None] * Tb
        cond = float(np.linalg.cond(T))
        if not np.isfinite(cond) or cond > 1e12:
            raise np.linalg.LinAlgError(f"balancing transform too ill-conditioned (cond {cond:.3g})")
        info.update(method="balanced", hankel_singular_values=s.tolist(), cond_T=cond)
    except (np.linalg.LinAlgError, ValueError) as exc:
        T = np.diag(d)
        info.update(method="diagonal", reason=f"balancing not applied: {exc}",
                    cond_T=float(d.max() / d.min()))
    return T, info


@dataclass(frozen=True, eq=False)
class Polytope:
    """Convex hull of plant vertices sharing one state basis.

    Attributes
    ----------
    vertices : tuple of Vertex
    basis : str
        Short tag of how the state is defined: ``"user"`` (vertices read from a file),
        ``"controllable_canonical"``, ``"balanced_canonical"`` (canonical then one common
        balancing transform), ``"sampled_canonical"`` / ``"sampled_balanced"`` (discrete
        vertices: delay-free part in the canonical basis of its continuous model, then the
        input memory), ``"dual"`` (observer).
    dt : float
        Sample time, s (0: continuous vertices).
    transform : ndarray (n, n) or None
        ``x_canonical = transform @ x`` (None: the vertices are in their own basis).
    basis_info : dict
        Description of the basis and conditioning figures.
    layout : tuple of (str, int)
        State blocks in order: ``("plant", n)``, then ``("memory", m)`` (past inputs, known
        to the controller) and ``("integrator", 1)`` when present. Empty: all plant states.
    """

    vertices: tuple
    basis: str = "user"
    notes: tuple = field(default=())
    dt: float = 0.0
    transform: np.ndarray | None = None
    basis_info: dict = field(default_factory=dict)
    layout: tuple = ()

    def __post_init__(self):
        vs = tuple(self.vertices)
        object.__setattr__(self, "vertices", vs)
        if not vs:
            raise DimensionError("a polytope needs at least one vertex, got none")
        if not (math.isfinite(self.dt) and self.dt >= 0):
            raise DimensionError(f"polytope sample time must be >= 0 s, got {self.dt!r}")
        ref = vs[0]
        for v in vs[1:]:
            for k in _MATS + _OPT:
                a, b = getattr(ref, k), getattr(v, k)
                if (a is None) != (b is None) and k in _MATS:
                    raise DimensionError(
                        f"vertex '{v.label}': field {k} is {'missing' if b is None else 'present'} "
                        f"but {'present' if b is None else 'missing'} in vertex '{ref.label}'"
                    )
                if a is not None and b is not None and a.shape != b.shape:
                    raise DimensionError(
                        f"vertex '{v.label}': {k} has shape {list(b.shape)}, expected "
                        f"{list(a.shape)} as in vertex '{ref.label}' "
                        "(all vertices need equal orders)"
                    )
        if self.layout and sum(k for _, k in self.layout) != ref.n:
            raise DimensionError(f"polytope layout {self.layout} does not add up to {ref.n} states")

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

    @property
    def domain(self) -> str:
        return "continuous" if self.dt == 0 else "discrete"

    @property
    def plant_states(self) -> int:
        """n of the delay-free plant part (the states an observer must estimate)."""
        return self.layout[0][1] if self.layout else self.n

    def block(self, name: str) -> slice | None:
        """Slice of the state block ``name`` (``"plant"``, ``"memory"``, ``"integrator"``)."""
        start = 0
        for nm, k in (self.layout or (("plant", self.n),)):
            if nm == name:
                return slice(start, start + k)
            start += k
        return None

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
        basis: str = "balanced",
    ) -> Polytope:
        """Polytope of SISO continuous models in one common, well-conditioned basis.

        Parameters
        ----------
        models : sequence of control.StateSpace or control.TransferFunction
            Continuous-time SISO models (u in actuator units, y in sensor units), e.g.
            ``tustin_d2c(arx_to_discrete_tf(a, b, nk, dt))``.
        labels : sequence of str, optional
            Vertex names (default ``"model 0"``, ``"model 1"``, …).
        order : int, optional
            Required common order; default the order of the first model.
        rho : float
            Weight of the control effort in z2 = [W x; ρ u] (1/actuator unit).
        state_weight : float or array of shape (n,)
            Diagonal W of the state part of z2, on the **controllable canonical** states
            (the weight means the same whatever the solve basis).
        feedthrough_disturbance : bool
            The disturbance enters like the input (B1 = B2); with ``True`` it also passes the
            feedthrough (D11 = D), so z∞ = y exactly; ``False`` gives D11 = 0.
        basis : {"balanced", "canonical"}
            ``"canonical"`` keeps the controllable canonical form of each model;
            ``"balanced"`` (default) then applies one common similarity transform
            (:func:`conditioning_transform` of the centre of the polytope).

        The channels are thesis (5.5.2): w enters like u, z∞ = y = C x + D u (+ D w),
        z2 = [W x; ρ u].
        """
        import control

        models = list(models)
        if not models:
            raise DimensionError("Polytope.from_models needs at least one model, got none")
        labels = _labels(labels, len(models))
        verts = []
        for mdl, lab in zip(models, labels, strict=True):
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
            Dw = D.copy() if feedthrough_disturbance else np.zeros_like(D)
            verts.append(Vertex(A=A, B1=B.copy(), B2=B, C1=C, D11=Dw, D12=D, C2=C2, D22=D22,
                                Cy=C.copy(), Dy=D.copy(), Dyw=Dw.copy(), label=lab))
        poly = cls(tuple(verts), basis="controllable_canonical",
                   basis_info={"description": _CANONICAL_DESC,
                               "row_col_norm_ratio": row_col_norm_ratio(verts)})
        if basis == "canonical":
            poly.check_controllability()
            return poly
        if basis != "balanced":
            raise DimensionError(f"basis: expected 'balanced' or 'canonical', got {basis!r}")
        c = poly.centre()
        T, info = conditioning_transform(c.A, np.hstack([c.B2]), c.measurement, dt=0.0)
        out = poly._conditioned(T, info, "balanced_canonical", _BALANCED_DESC)
        out.check_controllability()  # (in the well-conditioned basis)
        return out

    @classmethod
    def from_sampled(
        cls,
        models,
        *,
        labels=None,
        rho: float = 1.0,
        state_weight=1.0,
        basis: str = "balanced",
    ) -> Polytope:
        """Discrete polytope at the controller rate from ``identification.sampled.SampledModel``s.

        Each vertex is ``model.augmented()`` (memory padded to the longest): state
        ``[x; u[k−1]; …; u[k−m]]``, strictly proper. The delay-free part ``x`` of every model
        is in the controllable canonical basis of its continuous model (common meaning); one
        common transform ``blockdiag(T, I_m)`` (:func:`conditioning_transform` of the centre's
        delay-free part, discrete Gramians) is applied, the memory states are kept as they are.

        Channels: w enters like u (input disturbance, B1 = B2), z∞ = y (C1 = Cy, D11 = D12 =
        0), z2 = [W x; ρ u] with W on the delay-free states (in the canonical basis).

        Parameters
        ----------
        models : sequence of SampledModel
            Same order n of the delay-free part and the same dt.
        labels : sequence of str, optional
            Default the models' labels (or ``"model i"``).
        rho, state_weight : as :meth:`from_models`.
        basis : {"balanced", "canonical"}
        """
        models = list(models)
        if not models:
            raise DimensionError("Polytope.from_sampled needs at least one model, got none")
        if labels is None:
            labels = [m.label or f"model {i}" for i, m in enumerate(models)]
        labels = _labels(labels, len(models))
        n, dt = models[0].n, float(models[0].dt)
        for mdl, lab in zip(models, labels, strict=True):
            if not hasattr(mdl, "augmented"):
                raise DimensionError(f"model '{lab}': expected a SampledModel, got {type(mdl).__name__}")
            if mdl.n != n:
                raise DimensionError(f"model '{lab}': delay-free order {mdl.n}, expected {n} as the first "
                                     "model (all vertices need equal orders)")
            if abs(mdl.dt - dt) > 1e-12 * dt:
                raise DimensionError(f"model '{lab}': dt {mdl.dt!r} s, expected {dt!r} s as the first model")
        mem = max(m.memory for m in models)
        models = [m.padded(mem) for m in models]
        W = np.diag(np.broadcast_to(np.asarray(state_weight, dtype=float), (n,)))
        verts = []
        for mdl, lab in zip(models, labels, strict=True):
            A, B, C = mdl.augmented()
            N = A.shape[0]
            C2 = np.zeros((n + 1, N))
            C2[:n, :n] = W
            D22 = np.zeros((n + 1, 1))
            D22[n, 0] = float(rho)
            verts.append(Vertex(A=A, B1=B.copy(), B2=B, C1=C, D11=np.zeros((1, 1)), D12=np.zeros((1, 1)),
                                C2=C2, D22=D22, Cy=C.copy(), Dy=np.zeros((1, 1)), Dyw=np.zeros((1, 1)),
                                label=lab))
        layout = (("plant", n),) + ((("memory", mem),) if mem else ())
        poly = cls(tuple(verts), basis="sampled_canonical", dt=dt, layout=layout,
                   basis_info={"description": _SAMPLED_DESC, "row_col_norm_ratio": row_col_norm_ratio(verts)})
        if basis == "canonical":
            poly.check_controllability()
            return poly
        if basis != "balanced":
            raise DimensionError(f"basis: expected 'balanced' or 'canonical', got {basis!r}")
        Phi = np.mean([m.Phi for m in models], axis=0)
        Gam = np.mean([m.Gamma for m in models], axis=0)
        H = np.mean([m.H for m in models], axis=0)
        Tp, info = conditioning_transform(Phi, Gam, H, dt=dt)
        T = np.eye(poly.n)
        T[:n, :n] = Tp
        out = poly._conditioned(T, info, "sampled_balanced", _SAMPLED_BALANCED_DESC)
        out.check_controllability()
        return out

    def _conditioned(self, T, info, tag, desc) -> Polytope:
        before = row_col_norm_ratio(self.vertices)
        new = self.transformed(T)
        after = row_col_norm_ratio(new.vertices)
        binfo = {"description": desc, "transform": info, "row_col_norm_ratio_canonical": before,
                 "row_col_norm_ratio": after}
        return replace(new, basis=tag, basis_info=binfo)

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
            kw = {k: (None if v.get(k) is None else np.array(v[k], dtype=float)) for k in _MATS + _OPT}
            verts.append(Vertex(label=v["label"], **kw))
        poly = cls(tuple(verts), basis=spec.get("basis", "user"), dt=float(spec.get("dt") or 0.0),
                   basis_info={"description": "as given in the plant file",
                               "row_col_norm_ratio": row_col_norm_ratio(verts)})
        if warn:
            poly.check_controllability()
            if poly.basis == "user":
                for msg in basis_mismatch(poly.vertices):
                    warnings.warn(f"{source}: {msg}", DesignerWarning, stacklevel=2)
        return poly

    def to_spec(self) -> dict:
        """PLANT.json ``vertices`` / ``labels`` / ``basis`` / ``dt`` (no objective or region)."""
        out = {"basis": self.basis, "labels": self.labels, "vertices": [v.to_spec() for v in self.vertices]}
        if self.dt:
            out["dt"] = self.dt
        return out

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
        """Every vertex in the state ``x̃ = T⁻¹ x`` (the recorded transform is composed)."""
        T = np.asarray(T, dtype=float)
        Ti = np.linalg.inv(T)
        tr = T if self.transform is None else self.transform @ T
        return replace(self, vertices=tuple(v.transformed(T, Ti) for v in self.vertices), transform=tr)

    def canonical_gain(self, K: np.ndarray) -> np.ndarray:
        """``K`` (``u = K x``) expressed in the canonical basis: ``K T⁻¹``."""
        K = np.asarray(K, dtype=float)
        return K if self.transform is None else np.linalg.solve(self.transform.T, K.T).T

    def conditioning(self) -> float:
        """The conditioning figure :func:`row_col_norm_ratio` of the vertices."""
        return row_col_norm_ratio(self.vertices)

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
        for k in _MATS + _OPT:
            mats = [getattr(v, k) for v in self.vertices]
            kw[k] = None if mats[0] is None else sum(li * Mi for li, Mi in zip(lam, mats, strict=True))
        return Vertex(label="combination", **kw)

    def centre(self) -> Vertex:
        """The centre of the polytope (mean of the vertex matrices)."""
        return replace(self.at(np.ones(len(self))), label="centre")

    def random_weights(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` points uniform on the simplex (Dirichlet(1, …, 1)), shape (count, N)."""
        return rng.dirichlet(np.ones(len(self)), size=count)

    def observer_pairs(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(A_i, C_i)`` of the delay-free plant part of every vertex (this polytope's basis).

        The observer estimates only these states; memory and integrator states are known to
        the controller."""
        sl = self.block("plant")
        return [(v.A[sl, sl], v.measurement[:, sl]) for v in self.vertices]

    def with_integrator(self, weight: float = 1.0) -> Polytope:
        """The polytope augmented with an error integrator state ``q`` (offset-free design).

        Continuous: ``q' = Cy x + Dy u + Dyw w``; discrete: ``q[k+1] = q[k] + dt · Cy x[k]``
        (strictly proper, as the runtime's ``q += dt (y − r)`` after the sample). ``q`` is
        appended to the state, weighted in z2 (new last row ``weight · q``), z∞ = y unchanged;
        the recorded transform is extended by 1.
        """
        if self.block("integrator") is not None:
            raise DimensionError("the polytope already has an integrator state")
        w = float(weight)
        verts = []
        for v in self.vertices:
            n, m, nw = v.n, v.B2.shape[1], v.B1.shape[1]
            Cy, Dy, Dyw = v.measurement, v.measurement_feedthrough, v.measurement_disturbance
            if Cy.shape[0] != 1:
                raise DimensionError(f"vertex '{v.label}': the integrator needs one measured output, "
                                     f"got {Cy.shape[0]}")
            A = np.zeros((n + 1, n + 1))
            A[:n, :n] = v.A
            B2 = np.vstack([v.B2, np.zeros((1, m))])
            B1 = np.vstack([v.B1, np.zeros((1, nw))])
            if self.dt == 0:
                A[n, :n] = Cy[0]
                B2[n] = Dy[0]
                B1[n] = Dyw[0]
            else:
                if np.any(Dy) or np.any(Dyw):
                    raise DimensionError(f"vertex '{v.label}': a discrete vertex must be strictly proper "
                                         "(Dy = 0) for the integrator q[k+1] = q[k] + dt y[k]")
                A[n, :n] = self.dt * Cy[0]
                A[n, n] = 1.0
            p2 = 0 if v.C2 is None else v.C2.shape[0]
            C2 = np.zeros((p2 + 1, n + 1))
            D22 = np.zeros((p2 + 1, m))
            if v.C2 is not None:
                C2[:p2, :n] = v.C2
                D22[:p2] = v.D22
            C2[p2, n] = w
            verts.append(replace(v, A=A, B1=B1, B2=B2, C1=np.hstack([v.C1, np.zeros((v.C1.shape[0], 1))]),
                                 C2=C2, D22=D22, Cy=np.hstack([Cy, np.zeros((1, 1))])))
        layout = (self.layout or (("plant", self.n),)) + (("integrator", 1),)
        tr = None
        if self.transform is not None:
            tr = np.eye(self.n + 1)
            tr[: self.n, : self.n] = self.transform
        info = dict(self.basis_info)
        info["integrator"] = {"weight": w, "law": "q' = y" if self.dt == 0 else "q[k+1] = q[k] + dt y[k]"}
        return replace(self, vertices=tuple(verts), layout=layout, transform=tr, basis_info=info)


def _labels(labels, count):
    if labels is None:
        labels = [f"model {i}" for i in range(count)]
    labels = [str(s) for s in labels]
    if len(labels) != count:
        raise DimensionError(f"expected {count} labels (one per model), got {len(labels)}")
    return labels


_CANONICAL_DESC = (
    "controllable canonical (phase-variable) form of each identified continuous model: "
    "x1 = zeta, x2 = zeta', ..., xn = zeta^(n-1) with A(s) zeta = u; A = companion matrix with "
    "last row -[alpha0 .. alpha_{n-1}], B = e_n, C = [beta_k - beta_n alpha_k], D = beta_n")
_BALANCED_DESC = (
    "x_canonical = T x: the controllable canonical form of every model (common meaning), then one "
    "common similarity transform T (power-of-two diagonal scaling, then the balanced basis of the "
    "centre of the polytope shifted to stability) applied to every vertex; transfer functions and "
    "the polytope (the set of plants) are unchanged")
_SAMPLED_DESC = (
    "discrete vertices at the controller rate: state [x; u[k-1]; ...; u[k-m]] with x the "
    "controllable canonical state of the continuous model (exact ZOH with dead time)")
_SAMPLED_BALANCED_DESC = (
    "x_canonical = T x with T = blockdiag(T_plant, I_memory): the delay-free part in the "
    "controllable canonical basis of each continuous model, then one common balancing transform "
    "of the centre's delay-free part (discrete Gramians); the memory states u[k-1..k-m] are kept")
