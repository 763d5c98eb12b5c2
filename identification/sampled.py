"""The plant as the deployed controller sees it: exact ZOH at the controller's sample time,
with dead time kept as delay states and the runtime's timing (sample, then actuate).

At sample k the controller reads ``y[k]`` *before* it applies ``u[k]`` (held until k + 1)::

    x[k+1] = Phi x[k] + Gamma @ [u[k], u[k-1], ..., u[k-m]]
    y[k]   = H x[k]   + J     @ [u[k], u[k-1], ..., u[k-m]]        with J[0] = 0

so the sampled plant is always strictly proper from ``u[k]`` to ``y[k]``; a continuous
feedthrough ``D`` reaches the sample through ``u[k-1]`` (or later, with dead time).

For the continuous plant ``x' = A x + B u(t - tau)``, ``y = C x + D u(t - tau)`` with
``tau = d dt + f`` (``d`` whole samples, ``0 <= f < dt``) the exact ZOH equivalent is
(Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, sec. 4.3.4)::

    Phi = e^{A dt},   Gamma[:, d] = int_0^{dt-f} e^{A s} ds B,
    Gamma[:, d+1] = e^{A (dt-f)} int_0^{f} e^{A s} ds B,   J[d+1] = D.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .errors import DimensionError

__all__ = ["SampledModel"]

#: Fractional dead times below this fraction of dt are rounded to whole samples.
FRACTION_TOL = 1e-9


def _expm(M: np.ndarray) -> np.ndarray:
    from scipy.linalg import expm

    return expm(M)


def _ints(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A t}, int_0^t e^{A s} ds B)`` from one exponential of the augmented matrix."""
    n, m = A.shape[0], B.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A * t
    big[:n, n:] = B * t
    E = _expm(big)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class SampledModel:
    """SISO plant at the controller sample time, strictly proper, with input memory.

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
    Gamma : ndarray, shape (n, m + 1)
        Columns multiply ``u[k], u[k-1], ..., u[k-m]``.
    H : ndarray, shape (1, n)
    J : ndarray, shape (1, m + 1)
        ``J[0, 0] == 0`` (the sample is taken before ``u[k]`` acts).
    dt : float
        Controller sample time, s.
    dead_time_s : float
        Input dead time represented by the memory, s.
    label : str
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    H: np.ndarray
    J: np.ndarray
    dt: float
    dead_time_s: float = 0.0
    label: str = ""
    notes: tuple = field(default=())

    def __post_init__(self):
        Phi = np.atleast_2d(np.asarray(self.Phi, dtype=float))
        n = Phi.shape[0]
        Gamma = np.asarray(self.Gamma, dtype=float).reshape(n, -1)
        H = np.asarray(self.H, dtype=float).reshape(1, n)
        J = np.asarray(self.J, dtype=float).reshape(1, -1)
        if Phi.shape != (n, n) or J.shape[1] != Gamma.shape[1]:
            raise DimensionError(f"SampledModel '{self.label}': shapes do not fit: Phi {Phi.shape}, "
                                 f"Gamma {Gamma.shape}, H {H.shape}, J {J.shape}")
        if J[0, 0] != 0.0:
            raise DimensionError(f"SampledModel '{self.label}': J[0] must be 0 (the sample is taken "
                                 f"before u[k] is applied), got {J[0, 0]!r}")
        if not self.dt > 0:
            raise DimensionError(f"SampledModel '{self.label}': dt must be > 0, got {self.dt!r}")
        for name, v in (("Phi", Phi), ("Gamma", Gamma), ("H", H), ("J", J)):
            object.__setattr__(self, name, v)

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Order of the delay-free part."""
        return self.Phi.shape[0]

    @property
    def memory(self) -> int:
        """m: the oldest input ``u[k-m]`` the model uses."""
        return self.Gamma.shape[1] - 1

    @property
    def order(self) -> int:
        """State dimension of :meth:`augmented` (n + m)."""
        return self.n + self.memory

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_continuous(cls, A, B, C, D, dt: float, *, dead_time_s: float = 0.0,
                        label: str = "") -> SampledModel:
        """Exact ZOH of ``x' = A x + B u(t - tau)``, ``y = C x + D u(t - tau)`` (module doc).

        Parameters
        ----------
        A, B, C, D : array_like, shapes (n, n), (n, 1), (1, n), (1, 1)
            Continuous SISO model (time in s).
        dt : float
            Controller sample time, s.
        dead_time_s : float
            Input dead time ``tau >= 0``, s.
        """
        A = np.atleast_2d(np.asarray(A, dtype=float))
        n = A.shape[0]
        B = np.asarray(B, dtype=float).reshape(n, 1)
        C = np.asarray(C, dtype=float).reshape(1, n)
        D = float(np.asarray(D, dtype=float).reshape(-1)[0])
        if not (np.isfinite(dt) and dt > 0):
            raise DimensionError(f"SampledModel '{label}': dt must be a finite number > 0, got {dt!r}")
        if not (np.isfinite(dead_time_s) and dead_time_s >= 0):
            raise DimensionError(f"SampledModel '{label}': dead time must be >= 0 s, got {dead_time_s!r}")
        ratio = dead_time_s / dt
        d = int(np.floor(ratio + FRACTION_TOL))
        f = max(0.0, dead_time_s - d * dt)
        if f < FRACTION_TOL * dt:
            f = 0.0
        Phi, G_full = _ints(A, B, dt)
        uses_next = f > 0 or D != 0.0
        m = d + (1 if uses_next else 0)
        Gamma = np.zeros((n, m + 1))
        J = np.zeros((1, m + 1))
        if f > 0:
            E1, G1 = _ints(A, B, dt - f)
            _, G0 = _ints(A, B, f)
            Gamma[:, d] = G1[:, 0]
            Gamma[:, d + 1] = (E1 @ G0)[:, 0]
        else:
            Gamma[:, d] = G_full[:, 0]
        if D != 0.0:
            J[0, d + 1] = D
        return cls(Phi, Gamma, C, J, float(dt), float(dead_time_s), label)

    @classmethod
    def from_discrete(cls, A, B, C, D, dt: float, *, delay_samples: int = 0, label: str = "") -> SampledModel:
        """A discrete model at the controller's own sample time, with ``delay_samples`` of dead time:
        ``x[k+1] = A x[k] + B u[k-d]``, ``y[k] = C x[k] + D u[k-d-1]`` (the runtime reads y[k]
        before u[k] acts, so a feedthrough reaches the sample one step later).

        Parameters
        ----------
        A, B, C, D : array_like, shapes (n, n), (n, 1), (1, n), (1, 1)
        dt : float
            Sample time of the model, which is the controller's, s.
        delay_samples : int
            Whole samples of input dead time d >= 0.
        """
        A = np.atleast_2d(np.asarray(A, dtype=float))
        n = A.shape[0]
        B = np.asarray(B, dtype=float).reshape(n, 1)
        C = np.asarray(C, dtype=float).reshape(1, n)
        D = float(np.asarray(D, dtype=float).reshape(-1)[0])
        d = int(delay_samples)
        if d < 0:
            raise DimensionError(f"SampledModel '{label}': delay must be >= 0 samples, got {d}")
        m = d + (1 if D != 0.0 else 0)
        Gamma = np.zeros((n, m + 1))
        Gamma[:, d] = B[:, 0]
        J = np.zeros((1, m + 1))
        if D != 0.0:
            J[0, d + 1] = D
        return cls(A, Gamma, C, J, float(dt), float(d * dt), label)

    def padded(self, memory: int) -> SampledModel:
        """The same model with its memory padded with zero columns to ``memory``."""
        if memory < self.memory:
            raise DimensionError(f"SampledModel '{self.label}': cannot pad memory {self.memory} down "
                                 f"to {memory}")
        extra = memory - self.memory
        return replace(self, Gamma=np.hstack([self.Gamma, np.zeros((self.n, extra))]),
                       J=np.hstack([self.J, np.zeros((1, extra))]))

    # -- views -----------------------------------------------------------------------------
    def augmented(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Strictly proper triple ``(A, B, C)`` with state ``[x; u[k-1]; ...; u[k-m]]``.

        Returns
        -------
        A : ndarray, shape (n + m, n + m)
        B : ndarray, shape (n + m, 1)
        C : ndarray, shape (1, n + m)
        """
        n, m = self.n, self.memory
        N = n + m
        A = np.zeros((N, N))
        A[:n, :n] = self.Phi
        A[:n, n:] = self.Gamma[:, 1:]
        for j in range(1, m):  # u[k-j-1] slot takes the old u[k-j] slot
            A[n + j, n + j - 1] = 1.0
        B = np.zeros((N, 1))
        B[:n, 0] = self.Gamma[:, 0]
        if m:
            B[n, 0] = 1.0
        C = np.hstack([self.H, self.J[:, 1:]])
        return A, B, C

    def transfer_function(self):
        """``control.TransferFunction`` from u[k] to y[k] (python-control, discrete at dt)."""
        import control

        A, B, C = self.augmented()
        return control.tf(control.ss(A, B, C, np.zeros((1, 1)), self.dt))

    def simulate(self, u) -> np.ndarray:
        """Output ``y[k]`` for the input sequence ``u[k]`` from rest, shape (N,)."""
        A, B, C = self.augmented()
        u = np.asarray(u, dtype=float).reshape(-1)
        x = np.zeros(A.shape[0])
        y = np.empty(u.size)
        for k in range(u.size):
            y[k] = (C @ x)[0]
            x = A @ x + B[:, 0] * u[k]
        return y
