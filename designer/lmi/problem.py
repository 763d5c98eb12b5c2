"""The parameterized cvxpy LMI problem of polytopic state feedback (continuous and discrete).

For every vertex ``i`` of the polytope, with one common ``X ≻ 0`` and ``Y = K X``
(Chilali & Gahinet 1996; Khargonekar & Rotea 1991; thesis appendix D; discrete forms:
de Oliveira, Geromel & Bernussou 2002), writing ``AX_i = A_i X + B2_i Y`` and
``CX_i = C1_i X + D12_i Y``:

* pole region:  ``L ⊗ X + M ⊗ AX_i + Mᵀ ⊗ AX_iᵀ ≺ 0`` (s-plane or z-plane pieces)
* H∞, continuous (squared): ``[[AX + AXᵀ, B1, CXᵀ], [B1ᵀ, −I, D11ᵀ], [CX, D11, −g I]] ≺ 0``
  gives ``‖T∞‖² < g`` (``form="linear"``: ``−γ I`` in both diagonal blocks, ``‖T∞‖ < γ``)
* H∞, discrete (bounded-real lemma):
  ``[[X, AX, B1, 0], [AXᵀ, X, 0, CXᵀ], [B1ᵀ, 0, I, D11ᵀ], [0, CX, D11, g I]] ≻ 0``
  (linear form: ``γ I`` in both of the last diagonal blocks)
* H2: continuous ``[[AX + AXᵀ, B1], [B1ᵀ, −I]] ≺ 0``, discrete
  ``[[X, AX, B1], [AXᵀ, X, 0], [B1ᵀ, 0, I]] ≻ 0`` (X above the closed-loop Gramian), and
  ``[[Q, C2 X + D22 Y], [·ᵀ, X]] ≻ 0`` give ``‖T2‖² < tr Q``; rows of z2 that read the state
  only and identically at every vertex (``z2 = [W x; ρ u]``) enter as ``tr(W X Wᵀ)``, linear
  in X, so the Schur block has the size of the remaining rows plus n
* gain (optional): in the polytope's basis ``[[X X0 + X0 X − X0², Yᵀ], [Y, μ I]] ⪰ 0``
  gives ``‖K‖² ≤ μ`` (convex-concave linearization of ``X² ⪰ YᵀY/μ`` at ``X0``, because
  ``X² ⪰ X X0 + X0 X − X0²``); written in the solve basis (``x_polytope = G x``) by a
  congruence: ``[[X M X0s + X0s M X − X0s M X0s, Yᵀ], [Y, μ I]] ⪰ 0`` with ``M = GᵀG``,
  ``X0s = G⁻¹ X0 G⁻ᵀ``, so the bound is on the gain the user sees

The squared-form H2 Lyapunov block is a principal submatrix of the squared H∞ LMI and is left
out when both are present. "≺ 0" is imposed as "⪯ −ε I". The structure (piece classes,
channels, bounds, gain mode) is fixed at construction; every number (region coefficients,
weights, bounds, ``X0``) is a cvxpy Parameter, so re-solves reuse the compilation (DPP).
"""

from __future__ import annotations

import numpy as np

from .certify import lmi_certificate
from .objective import Objective
from .regions import Region

__all__ = ["SynthesisProblem", "problem_pieces", "REGION_SHRINK"]

#: The LMIs impose each region piece shrunk by this relative amount (``Piece.shrunk``) and the
#: certificate proves the piece itself: a solver tolerance cannot move the proved region out.
REGION_SHRINK = 1e-6


def _sym(M):
    return 0.5 * (M + M.T)


def problem_pieces(region, dt: float, performance: bool) -> tuple:
    """The LMI pieces a problem imposes: the LMI region for ``dt``, plus the stability piece
    when nothing else guarantees stability (the H2/H∞ LMIs do)."""
    lmi = region.lmi(dt) if isinstance(region, Region) else region
    return lmi.all_pieces(with_stability=not performance)


def _cg_block(L, M, X, AX):
    """Chilali–Gahinet block ``[L_ij X + M_ij AX + M_ji AXᵀ]`` (entries may be Parameters)."""
    k = len(L)
    rows = []
    for i in range(k):
        row = []
        for j in range(k):
            term = 0
            for coef, mat in ((L[i][j], X), (M[i][j], AX), (M[j][i], AX.T)):
                if isinstance(coef, (int, float)) and coef == 0:
                    continue
                term = term + coef * mat
            if isinstance(term, int):
                term = np.zeros(X.shape)
            row.append(term)
        rows.append(row)
    import cvxpy as cp

    return cp.bmat(rows)


class SynthesisProblem:
    """cvxpy problem for a fixed polytope and constraint structure, re-solvable via Parameters.

    Parameters
    ----------
    polytope : Polytope
        In the basis in which the LMIs are solved; ``polytope.dt`` selects the domain.
    pieces : tuple of region piece classes (or instances)
        Structure of the LMI region (:func:`problem_pieces`).
    hinf, h2 : bool
        Include the H∞ / H2 LMIs.
    form : {"squared", "linear"}
    hinf_bound, h2_bound : bool
        Include the hard-bound constraints.
    margin : float
        Strictness margin ε (≺ 0 is imposed as ⪯ −ε I; ``−ε max(1, ‖A_i‖) I`` for the blocks
        holding ``A X``).
    gain : {None, "bound", "minimize", "center", "surrogate"}
        ``"bound"``/``"minimize"``: add the linearized gain LMI with ``μ`` bounded by a
        Parameter / minimized. ``"center"``: maximize ``t`` with ``X_polytope ⪰ t I`` (the
        most interior point). ``"surrogate"``: minimize ``μ`` with ``[[μ I, Y], [Yᵀ, X]] ⪰ 0``
        and ``X_polytope ⪰ t0 I`` (``‖K‖² ≤ μ / t0``), a convex starting point.
    gain_basis : ndarray (n, n) or None
        ``G`` with ``x_polytope = G x_solve`` (the gain bound is on ``K G⁻¹``).
    """

    def __init__(
        self,
        polytope,
        pieces: tuple,
        *,
        hinf: bool,
        h2: bool,
        form: str = "squared",
        hinf_bound: bool = False,
        h2_bound: bool = False,
        margin: float = 1e-7,
        gain: str | None = None,
        gain_basis: np.ndarray | None = None,
        frozen: dict | None = None,
    ):
        import cvxpy as cp

        self.polytope = polytope
        self.piece_types = tuple(p if isinstance(p, type) else type(p) for p in pieces)
        self.kinds = tuple(t.kind for t in self.piece_types)
        self.hinf, self.h2, self.form = bool(hinf), bool(h2), form
        self.margin = float(margin)
        self.gain = gain
        self.discrete = polytope.dt > 0
        n, m = polytope.n, polytope.m
        eps = self.margin
        # blocks with A X terms get the margin relative to the size of A (the solver's
        # tolerances are relative to the data: a fast continuous plant has ‖A‖ ≫ 1)
        self.dyn_scale = max(1.0, max(float(np.linalg.norm(v.A, 2)) for v in polytope.vertices))
        eps_d = eps * self.dyn_scale
        self.has_hinf_bound, self.has_h2_bound = bool(hinf_bound), bool(h2_bound)
        G = np.eye(n) if gain_basis is None else np.asarray(gain_basis, dtype=float)
        self._G, self._Gi, self._M = G, np.linalg.inv(G), G.T @ G
        self._mu_ref = 1.0
        # frozen: the numbers are known now ({"region": ..., "objective": ..., ...} as for
        # set_values) and enter as constants: a one-shot solve skips cvxpy's slower
        # parametrized (DPP) canonicalization
        self.frozen = frozen is not None
        values = None if frozen is None else self.values_for(**frozen)
        X = cp.Variable((n, n), symmetric=True, name="X")
        Y = cp.Variable((m, n), name="Y")
        self.X, self.Y = X, Y
        self.params: dict = {}
        cons = []
        I_n = np.eye(n)
        perf = self.hinf or self.h2

        def par(name, **kw):
            if values is not None:
                return values[name]
            p = cp.Parameter(name=name, **kw)
            self.params[name] = p
            return p

        if not perf:
            cons.append(X >> I_n)  # homogeneous region LMIs: normalize the scale of X
        elif not self.discrete:
            cons.append(X >> eps * I_n)  # (the discrete blocks contain X on their diagonal)
        AXs = [v.A @ X + v.B2 @ Y for v in polytope.vertices]
        for idx, typ in enumerate(self.piece_types):
            w = [par(f"r{idx}_{j}") for j in range(typ.n_coeffs)]
            L, M = typ.LM_from(w)
            for AX in AXs:
                F = _sym(_cg_block(L, M, X, AX))
                cons.append(F << -eps_d * np.eye(F.shape[0]))
        self.gam = cp.Variable(name="gamma", nonneg=True) if self.hinf else None
        self.Q = None
        if self.hinf:
            for v, AX in zip(polytope.vertices, AXs, strict=True):
                nw, p1 = v.B1.shape[1], v.C1.shape[0]
                CX = v.C1 @ X + v.D12 @ Y
                if self.discrete:
                    w_blk = np.eye(nw) if form == "squared" else self.gam * np.eye(nw)
                    H = cp.bmat([
                        [X, AX, v.B1, np.zeros((n, p1))],
                        [AX.T, X, np.zeros((n, nw)), CX.T],
                        [v.B1.T, np.zeros((nw, n)), w_blk, v.D11.T],
                        [np.zeros((p1, n)), CX, v.D11, self.gam * np.eye(p1)],
                    ])
                    cons.append(_sym(H) >> eps_d * np.eye(H.shape[0]))
                else:
                    w_blk = -np.eye(nw) if form == "squared" else -self.gam * np.eye(nw)
                    H = cp.bmat([[AX + AX.T, v.B1, CX.T], [v.B1.T, w_blk, v.D11.T],
                                 [CX, v.D11, -self.gam * np.eye(p1)]])
                    cons.append(_sym(H) << -eps_d * np.eye(H.shape[0]))
        self.h2_expr = None
        if self.h2:
            # rows of z2 that read the state only, identically at every vertex (z2 = [W x; ρ u]
            # of the identified polytopes), enter tr(C X Cᵀ) linearly; only the other rows need
            # the Schur block [[Q, C X + D Y], [·, X]] (size p + n instead of p2 + n)
            C2s = [v.C2 for v in polytope.vertices]
            D22s = [v.D22 for v in polytope.vertices]
            lin_rows = [r for r in range(C2s[0].shape[0])
                        if all(not np.any(D[r]) for D in D22s)
                        and all(np.array_equal(C[r], C2s[0][r]) for C in C2s)]
            rest = [r for r in range(C2s[0].shape[0]) if r not in lin_rows]
            Cr = C2s[0][lin_rows]
            self.h2_expr = cp.trace(Cr @ X @ Cr.T) if lin_rows else 0
            if rest:
                self.Q = cp.Variable((len(rest), len(rest)), symmetric=True, name="Q")
                self.h2_expr = self.h2_expr + cp.trace(self.Q)
            lyap_implied = self.hinf and form == "squared"
            for v, AX in zip(polytope.vertices, AXs, strict=True):
                nw = v.B1.shape[1]
                if not lyap_implied:
                    if self.discrete:
                        L1 = cp.bmat([[X, AX, v.B1], [AX.T, X, np.zeros((n, nw))],
                                      [v.B1.T, np.zeros((nw, n)), np.eye(nw)]])
                        cons.append(_sym(L1) >> eps_d * np.eye(L1.shape[0]))
                    else:
                        L1 = cp.bmat([[AX + AX.T, v.B1], [v.B1.T, -np.eye(nw)]])
                        cons.append(_sym(L1) << -eps_d * np.eye(L1.shape[0]))
                if rest:
                    CX = v.C2[rest] @ X + v.D22[rest] @ Y
                    L2 = cp.bmat([[self.Q, CX], [CX.T, X]])
                    cons.append(_sym(L2) >> eps * np.eye(L2.shape[0]))
        obj = 0
        if self.hinf:
            if hinf_bound:
                cons.append(self.gam <= par("hinf_bound_param", nonneg=True))
        if self.h2 and h2_bound:
            cons.append(self.h2_expr <= par("h2_bound_param", nonneg=True))
        self.mu = None
        self.t = None
        Minv = self._Gi @ self._Gi.T
        Minv = 0.5 * (Minv + Minv.T)
        if gain == "center":
            # the most interior point: max t with X_polytope = G X Gᵀ ⪰ t I, i.e. X ⪰ t G⁻¹G⁻ᵀ
            self.t = cp.Variable(name="t")
            cons.append(_sym(X - self.t * Minv) >> 0)
            obj = -self.t
        elif gain == "surrogate":
            # convex surrogate: K Xp Kᵀ ⪯ μ I ([[μ I, Y], [Yᵀ, X]] ⪰ 0 is basis-free) with
            # Xp ⪰ t0 I gives ‖K‖² ≤ μ / t0
            cons.append(_sym(X - par("t0", nonneg=True) * Minv) >> 0)
            p = par("gain_scale", nonneg=True)
            self.mu = cp.Variable(name="mu_scaled", nonneg=True)
            Gm = cp.bmat([[self.mu * np.eye(m), p * Y], [p * Y.T, X]])
            cons.append(_sym(Gm) >> 0)
            obj = self.mu
        if gain in ("bound", "minimize"):
            # the gain LMI of the polytope's basis, written in the solve basis by the congruence
            # blockdiag(G⁻¹, I): [[X M X0s + X0s M X − X0s M X0s, Yᵀ], [Y, μ I]] ⪰ 0 with
            # M = GᵀG and X0s = G⁻¹ X0 G⁻ᵀ (no product of ill-conditioned matrices)
            P1 = par("MX0", shape=(n, n))
            Q0 = par("X0MX0", shape=(n, n), symmetric=True)
            lin = X @ P1 + P1.T @ X - Q0
            # μ = mu_ref · μ̃ and the Y blocks divided by sqrt(mu_ref) (a congruence), so that
            # the data stay O(1) whatever the size of the gain
            p = par("gain_scale", nonneg=True)
            self.mu = cp.Variable(name="mu_scaled", nonneg=True)
            Gm = cp.bmat([[lin, p * Y.T], [p * Y, self.mu * np.eye(m)]])
            cons.append(_sym(Gm) >> 0)
            if gain == "bound":
                cons.append(self.mu <= par("mu_max", nonneg=True))
        if gain == "minimize":
            obj = self.mu
        elif gain in ("center", "surrogate"):
            pass
        else:
            if self.hinf:
                obj = obj + par("hinf_weight", nonneg=True) * self.gam
            if self.h2:
                obj = obj + par("h2_weight", nonneg=True) * self.h2_expr
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        self.last_solver = None

    @classmethod
    def for_design(cls, polytope, region, objective: Objective, *, margin: float, gain: str | None = None,
                   gain_basis=None, frozen: dict | None = None) -> SynthesisProblem:
        """The problem for ``region`` (Region or LMIRegion) and ``objective``; ``frozen``
        (keyword arguments of :meth:`values_for` without region and objective) builds it with
        constants for one solve."""
        if frozen is not None:
            frozen = {"region": region, "objective": objective, **frozen}
        pieces = problem_pieces(region, polytope.dt, objective.performance)
        return cls(
            polytope,
            pieces,
            hinf=objective.uses_hinf,
            h2=objective.uses_h2,
            form=objective.form,
            hinf_bound=objective.hinf_bound is not None,
            h2_bound=objective.h2_bound is not None,
            margin=margin,
            gain=gain,
            gain_basis=gain_basis,
            frozen=frozen,
        )

    def pieces_for(self, region) -> tuple:
        perf = self.hinf or self.h2
        pieces = problem_pieces(region, self.polytope.dt, perf)
        kinds = tuple(p.kind for p in pieces)
        if kinds != self.kinds:
            raise ValueError(f"region pieces {kinds} differ from the compiled structure {self.kinds}")
        return pieces

    def values_for(self, region, objective: Objective | None = None, *, X0=None, mu_max=None, mu_ref=1.0,
                   t0=None) -> dict:
        """The numbers of ``region`` / ``objective`` for the Parameters, by name.

        ``X0`` is the linearization point of the gain LMI (polytope basis), ``mu_max`` the
        bound on ``μ`` (``gain_bound²``, gain mode ``"bound"``), ``mu_ref`` the expected size
        of ``μ`` (numerical scaling only), ``t0`` the surrogate's ``X_polytope ⪰ t0 I``."""
        P = {}
        for idx, p in enumerate(self.pieces_for(region)):
            # the LMIs impose the piece shrunk by REGION_SHRINK; the certificate proves the piece
            for j, c in enumerate(p.shrunk(REGION_SHRINK, self.dyn_scale).coeffs()):
                P[f"r{idx}_{j}"] = float(c)
        if objective is not None:
            if self.gain in (None, "bound"):
                if self.hinf:
                    P["hinf_weight"] = objective.hinf_weight
                if self.h2:
                    P["h2_weight"] = objective.h2_weight
            if self.has_hinf_bound:
                g0 = objective.hinf_bound
                P["hinf_bound_param"] = g0 * g0 if self.form == "squared" else g0
            if self.has_h2_bound:
                P["h2_bound_param"] = objective.h2_bound**2
        if self.gain is not None:
            self._mu_ref = float(mu_ref) if mu_ref and np.isfinite(mu_ref) and mu_ref > 0 else 1.0
        if self.gain == "surrogate":
            P["gain_scale"] = 1.0 / np.sqrt(self._mu_ref)
            P["t0"] = float(t0)
        if self.gain in ("bound", "minimize"):
            X0 = np.asarray(X0, dtype=float)
            X0s = self._Gi @ (0.5 * (X0 + X0.T)) @ self._Gi.T
            X0s = 0.5 * (X0s + X0s.T)
            MX0 = self._M @ X0s
            P["MX0"] = MX0
            Q0 = X0s @ MX0
            P["X0MX0"] = 0.5 * (Q0 + Q0.T)
            P["gain_scale"] = 1.0 / np.sqrt(self._mu_ref)
            if self.gain == "bound":
                P["mu_max"] = float(mu_max) / self._mu_ref
        return P

    def set_values(self, region, objective: Objective | None = None, **kw):
        """Write the numbers (:meth:`values_for`) into the Parameters."""
        for name, val in self.values_for(region, objective, **kw).items():
            self.params[name].value = val

    def solve(self, region, objective: Objective | None = None, *, solver: str = "CLARABEL",
              X0=None, mu_max=None, mu_ref=1.0, t0=None, **solver_opts) -> dict:
        """Solve with the given numbers; returns the raw results (this problem's basis).

        Keys: ``status``, ``error``, ``solve_time_s``, ``wall_time_s``, ``compile_time_s``,
        ``warnings`` (every warning raised by cvxpy or the solver, as text), and when a
        solution is present ``X``, ``Y``, ``gam``, ``trQ``, ``mu``."""
        from .solve import run_solver

        if not self.frozen:
            self.set_values(region, objective, X0=X0, mu_max=mu_max, mu_ref=mu_ref, t0=t0)
        warm = solver == "SCS" and self.last_solver == "SCS" and self.X.value is not None
        self.last_solver = solver
        out = run_solver(self.problem, solver, solver_opts, warm_start=warm)
        if out.get("solution"):
            X = np.asarray(self.X.value, dtype=float)
            out["X"] = 0.5 * (X + X.T)
            out["Y"] = np.asarray(self.Y.value, dtype=float)
            out["gam"] = float(self.gam.value) if self.hinf else None
            out["trQ"] = float(self.h2_expr.value) if self.h2 else None
            out["mu"] = None if self.mu is None else float(self.mu.value) * self._mu_ref
            out["t"] = None if self.t is None else float(self.t.value)
        return out

    def certificate(self, X: np.ndarray, K: np.ndarray, region) -> dict:
        """The LMIs re-evaluated in numpy at fixed ``(X, Y = K X)`` (see
        :func:`designer.lmi.certify.lmi_certificate`)."""
        return lmi_certificate(self.polytope, X, K, self.pieces_for(region), hinf=self.hinf, h2=self.h2,
                               form=self.form)


def hinf_optimum_eliminated(polytope, *, form: str = "squared", solver: str = "CLARABEL",
                            margin: float = 1e-7) -> dict:
    """Optimal state-feedback H∞ level of a one-vertex polytope with ``Y`` eliminated.

    Writing the H∞ LMI as ``Ψ(X, g) + U Y V + (U Y V)ᵀ ≺ 0`` (continuous; ``≻ 0`` discrete), the
    projection lemma (Gahinet & Apkarian 1994) says a ``Y`` exists iff
    ``N_Uᵀ Ψ N_U ≺ 0`` and ``N_Vᵀ Ψ N_V ≺ 0`` with ``N_U``, ``N_V`` bases of the kernels of
    ``Uᵀ`` and ``V``. The problem in ``(X, g)`` alone stays bounded where the optimum of the
    ``(X, Y)`` problem is reached only as ``‖K‖ → ∞`` (X singular at the limit), so its
    optimum is computed to the solver's accuracy. Only the level is returned (no gain):
    ``{"status", "hinf", "wall_time_s", "warnings"}``.
    """
    import cvxpy as cp
    from scipy.linalg import null_space

    from .solve import run_solver

    if len(polytope) != 1:
        raise ValueError("elimination of Y needs one vertex (a common K cannot be eliminated per vertex)")
    v = polytope.vertices[0]
    n, m, nw, p1 = v.n, v.B2.shape[1], v.B1.shape[1], v.C1.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True)
    w_blk = np.eye(nw) if form == "squared" else g * np.eye(nw)
    if polytope.dt == 0:
        Psi = cp.bmat([[v.A @ X + X @ v.A.T, v.B1, X @ v.C1.T],
                       [v.B1.T, -w_blk, v.D11.T],
                       [v.C1 @ X, v.D11, -g * np.eye(p1)]])
        U = np.vstack([v.B2, np.zeros((nw, m)), v.D12])
        V = np.hstack([np.eye(n), np.zeros((n, nw + p1))])
        sign = -1.0
    else:
        AX = v.A @ X
        Psi = cp.bmat([[X, AX, v.B1, np.zeros((n, p1))],
                       [AX.T, X, np.zeros((n, nw)), X @ v.C1.T],
                       [v.B1.T, np.zeros((nw, n)), w_blk, v.D11.T],
                       [np.zeros((p1, n)), v.C1 @ X, v.D11, g * np.eye(p1)]])
        U = np.vstack([v.B2, np.zeros((n + nw, m)), v.D12])
        V = np.hstack([np.zeros((n, n)), np.eye(n), np.zeros((n, nw + p1))])
        sign = 1.0
    cons = [X >> margin * np.eye(n)]
    for N in (null_space(U.T), null_space(V)):
        if N.size == 0:
            continue
        F = _sym(N.T @ Psi @ N)
        cons.append(sign * F >> margin * np.eye(F.shape[0]))
    prob = cp.Problem(cp.Minimize(g), cons)
    out = run_solver(prob, solver)
    val = None
    if out["solution"] and g.value is not None:
        gv = float(g.value)
        val = float(np.sqrt(max(gv, 0.0))) if form == "squared" else gv
    return {"status": out["status"], "hinf": val, "wall_time_s": out["wall_time_s"],
            "warnings": out["warnings"]}
