"""LMI pole regions (Chilali & Gahinet 1996) and membership tests.

An LMI region is ``D = {s ∈ ℂ : L + M s + Mᵀ s̄ ≺ 0}`` with real ``L = Lᵀ`` and ``M``. The
eigenvalues of a real matrix ``A_cl`` all lie in ``D`` if there is ``X ≻ 0`` with

    ``L ⊗ X + M ⊗ (A_cl X) + Mᵀ ⊗ (A_cl X)ᵀ ≺ 0``,

and for state feedback ``A_cl X = A X + B2 Y`` with ``Y = K X`` (linear in ``X, Y``).
Intersections stack the pieces block-diagonally, so a :class:`Region` is a tuple of pieces.

Pieces (all times in seconds, rates in rad/s)
--------------------------------------------
* :class:`HalfPlane` ``Re s < −α``                       (decay rate at least α)
* :class:`Disk`      ``|s − c| < r`` (``c`` real)         (bounded natural frequency)
* :class:`Sector`    ``|Im s| < −Re s · tan θ``, ``θ = arccos ζ`` (damping at least ζ; the
  thesis's "conic sector of angle 3π/4" is the sector ``θ = π/4``, i.e. ``ζ = 0.707``)
* :class:`VerticalStrip` ``lo < Re s < hi``

The thesis region (section 5.6) is ``α = 10, r = 200, c = 0, ζ = 0.707``:
:func:`thesis_region` / ``Region.from_spec({})``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from identification.errors import ConfigError

__all__ = [
    "HalfPlane",
    "Disk",
    "Sector",
    "VerticalStrip",
    "Region",
    "thesis_region",
    "in_region",
    "THESIS_REGION_SPEC",
]

#: The pole region of thesis section 5.6.
THESIS_REGION_SPEC = {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0, "min_damping": 0.707}


@dataclass(frozen=True)
class HalfPlane:
    """``Re s < −alpha`` (``alpha`` in 1/s; negative alpha allows unstable poles)."""

    alpha: float

    kind = "half_plane"
    size = 1

    def LM(self):
        return np.array([[2.0 * self.alpha]]), np.array([[1.0]])

    def margin(self, s):
        """Signed distance inside the piece (> 0 inside) of each eigenvalue, in rad/s."""
        s = np.asarray(s, dtype=complex)
        return -(s.real + self.alpha)

    def describe(self):
        return f"Re(s) < {-self.alpha:g}"


@dataclass(frozen=True)
class Disk:
    """``|s − center| < radius`` with a real centre (rad/s)."""

    radius: float
    center: float = 0.0

    kind = "disk"
    size = 2

    def LM(self):
        r, c = self.radius, self.center
        return np.array([[-r, -c], [-c, -r]]), np.array([[0.0, 1.0], [0.0, 0.0]])

    def margin(self, s):
        s = np.asarray(s, dtype=complex)
        return self.radius - np.abs(s - self.center)

    def describe(self):
        return f"|s - ({self.center:g})| < {self.radius:g}"


@dataclass(frozen=True)
class Sector:
    """Conic sector with apex 0 around the negative real axis: damping ratio ≥ ``min_damping``."""

    min_damping: float

    kind = "sector"
    size = 2

    @property
    def theta(self) -> float:
        """Half-angle θ = arccos ζ in rad."""
        return math.acos(self.min_damping)

    def LM(self):
        st, ct = math.sin(self.theta), math.cos(self.theta)
        return np.zeros((2, 2)), np.array([[st, ct], [-ct, st]])

    def margin(self, s):
        # distance-like: −Re s · sinθ − |Im s| · cosθ  (= distance to the sector boundary)
        s = np.asarray(s, dtype=complex)
        st, ct = math.sin(self.theta), math.cos(self.theta)
        return -s.real * st - np.abs(s.imag) * ct

    def describe(self):
        return f"damping >= {self.min_damping:g} (half-angle {math.degrees(self.theta):.4g} deg)"


@dataclass(frozen=True)
class VerticalStrip:
    """``lo < Re s < hi`` (rad/s)."""

    lo: float
    hi: float

    kind = "vertical_strip"
    size = 2

    def LM(self):
        return (
            np.array([[2.0 * self.lo, 0.0], [0.0, -2.0 * self.hi]]),
            np.array([[-1.0, 0.0], [0.0, 1.0]]),
        )

    def margin(self, s):
        s = np.asarray(s, dtype=complex)
        return np.minimum(s.real - self.lo, self.hi - s.real)

    def describe(self):
        return f"{self.lo:g} < Re(s) < {self.hi:g}"


_PIECES = (HalfPlane, Disk, Sector, VerticalStrip)


@dataclass(frozen=True)
class Region:
    """Intersection of LMI region pieces (an empty tuple is the whole complex plane).

    Attributes
    ----------
    pieces : tuple of HalfPlane, Disk, Sector, VerticalStrip
    """

    pieces: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "pieces", tuple(self.pieces))
        for p in self.pieces:
            if not isinstance(p, _PIECES):
                raise TypeError(f"region piece must be one of {[c.__name__ for c in _PIECES]}, got {p!r}")

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_spec(cls, spec: dict | None, *, source: str = "region", defaults: dict | None = None) -> Region:
        """Build from the PLANT.json ``region`` object.

        Keys (each optional): ``alpha``, ``disk_radius``, ``disk_center``, ``min_damping``,
        ``vertical_strip`` (``[lo, hi]``). A missing key takes its value from ``defaults``
        (the thesis region when not given); an explicit ``null`` removes that piece.
        """
        defaults = THESIS_REGION_SPEC if defaults is None else defaults
        spec = {} if spec is None else spec
        if not isinstance(spec, dict):
            raise ConfigError(f"{source}: expected an object, got {type(spec).__name__}")
        known = {"alpha", "disk_radius", "disk_center", "min_damping", "vertical_strip"}
        unknown = sorted(set(spec) - known)
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; expected some of {sorted(known)}")
        full = {k: spec.get(k, defaults.get(k)) for k in known}

        def num(key, lo=None, hi=None, strict_lo=False):
            v = full[key]
            if v is None:
                return None
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ConfigError(f"{source}.{key}: expected a number or null, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise ConfigError(f"{source}.{key}: expected a finite number, got {v!r}")
            if lo is not None and (v < lo or (strict_lo and v == lo)):
                raise ConfigError(
                    f"{source}.{key}: expected a value {'>' if strict_lo else '>='} {lo}, got {v:g}"
                )
            if hi is not None and v > hi:
                raise ConfigError(f"{source}.{key}: expected a value <= {hi}, got {v:g}")
            return v

        pieces = []
        alpha = num("alpha")
        if alpha is not None:
            pieces.append(HalfPlane(alpha))
        radius = num("disk_radius", lo=0.0, strict_lo=True)
        if radius is not None:
            pieces.append(Disk(radius, num("disk_center") or 0.0))
        zeta = num("min_damping", lo=0.0, hi=1.0)
        if zeta is not None:
            if zeta >= 1.0:
                raise ConfigError(
                    f"{source}.min_damping: expected a value < 1 (sector of zero width), got {zeta:g}"
                )
            pieces.append(Sector(zeta))
        strip = full["vertical_strip"]
        if strip is not None:
            ok = isinstance(strip, (list, tuple)) and len(strip) == 2
            vals = (
                [float(v) for v in strip]
                if ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in strip)
                else None
            )
            if vals is None or not all(math.isfinite(v) for v in vals) or not vals[0] < vals[1]:
                raise ConfigError(
                    f"{source}.vertical_strip: expected [lo, hi] with finite lo < hi, got {strip!r}"
                )
            pieces.append(VerticalStrip(*vals))
        return cls(tuple(pieces))

    def to_spec(self) -> dict:
        """The ``region`` object that rebuilds this region (absent pieces written as null)."""
        out = {
            "alpha": None,
            "disk_radius": None,
            "disk_center": None,
            "min_damping": None,
            "vertical_strip": None,
        }
        for p in self.pieces:
            if isinstance(p, HalfPlane):
                out["alpha"] = p.alpha
            elif isinstance(p, Disk):
                out["disk_radius"], out["disk_center"] = p.radius, p.center
            elif isinstance(p, Sector):
                out["min_damping"] = p.min_damping
            else:
                out["vertical_strip"] = [p.lo, p.hi]
        return out

    def replace(self, kind: str, piece) -> Region:
        """Copy with the piece of ``kind`` replaced by ``piece`` (removed when None)."""
        new = [piece if p.kind == kind else p for p in self.pieces]
        return Region(tuple(p for p in new if p is not None))

    def piece(self, kind: str):
        for p in self.pieces:
            if p.kind == kind:
                return p
        return None

    # -- membership ---------------------------------------------------------------------
    def LM(self):
        """Block-diagonal ``(L, M)`` of the intersection."""
        from scipy.linalg import block_diag

        if not self.pieces:
            return np.zeros((0, 0)), np.zeros((0, 0))
        Ls, Ms = zip(*(p.LM() for p in self.pieces), strict=False)
        return block_diag(*Ls), block_diag(*Ms)

    def margin(self, s) -> np.ndarray:
        """Smallest signed margin over the pieces (> 0 strictly inside), shape of ``s``."""
        s = np.asarray(s, dtype=complex)
        if not self.pieces:
            return np.full(s.shape, np.inf)
        return np.min([p.margin(s) for p in self.pieces], axis=0)

    def contains(self, s, *, tol: float = 0.0) -> np.ndarray:
        """Boolean array: is each eigenvalue strictly inside (margin > tol)?"""
        return self.margin(s) > tol

    def characteristic(self, s: complex) -> np.ndarray:
        """Hermitian matrix ``L + M s + Mᵀ s̄`` (negative definite iff ``s`` is inside)."""
        L, M = self.LM()
        return L + M * s + M.T * np.conj(s)

    def describe(self) -> str:
        return " and ".join(p.describe() for p in self.pieces) or "whole plane"


def thesis_region() -> Region:
    """Thesis section 5.6: ``Re s < −10``, ``|s| < 200``, damping ≥ 0.707."""
    return Region.from_spec({})


def in_region(eigenvalues, region: Region | dict | None = None, *, tol: float = 0.0) -> bool:
    """True when every eigenvalue lies strictly inside ``region`` (default: the thesis's)."""
    if region is None or isinstance(region, dict):
        region = Region.from_spec(region)
    return bool(np.all(region.contains(np.ravel(eigenvalues), tol=tol)))
