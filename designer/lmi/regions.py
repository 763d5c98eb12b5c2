"""LMI pole regions (Chilali & Gahinet 1996): s-plane specifications and their z-plane images.

An LMI region is ``D = {λ ∈ ℂ : L + M λ + Mᵀ λ̄ ≺ 0}`` with real ``L = Lᵀ`` and ``M``. The
eigenvalues of a real matrix ``A_cl`` all lie in ``D`` if there is ``X ≻ 0`` with

    ``L ⊗ X + M ⊗ (A_cl X) + Mᵀ ⊗ (A_cl X)ᵀ ≺ 0``,

and for state feedback ``A_cl X = A X + B2 Y`` with ``Y = K X`` (linear in ``X, Y``); the
same holds for a discrete-time ``A_cl`` and a region of the z-plane. Intersections stack the
pieces block-diagonally.

Regions are *specified* in s-plane terms (the physics a user thinks in, rad/s):

* :class:`HalfPlane` ``Re s < −α``                          (decay rate at least α, 1/s)
* :class:`Disk`      ``|s − c| < r`` (``c`` real)            (bounded natural frequency)
* :class:`Sector`    ``|Im s| < −Re s · tan θ``, ``θ = arccos ζ`` (damping at least ζ; the
  thesis's "conic sector of angle 3π/4" is ``θ = π/4``, i.e. ``ζ = 0.707``)
* :class:`VerticalStrip` ``lo < Re s < hi``

A :class:`Region` is the intersection of such pieces; no piece at all means **stability only**
(``Re s < 0``, or ``|z| < 1`` in discrete time), as MATLAB's ``msfsyn``. :meth:`Region.lmi`
gives the region actually imposed by the LMIs for a sample time ``dt``: the s-plane pieces
themselves for ``dt = 0``; for ``dt > 0`` z-plane pieces that are an *inner approximation* of
the image ``exp(s dt)`` of the specification: the decay half-plane maps exactly to the disk
``|z| < exp(−α dt)`` (:class:`ZDisk`); the other pieces map to an ellipse centred on the real
axis (:class:`ZEllipse`) fitted inside the image and verified on a dense sample of its boundary
and interior mapped back by ``s = log(z)/dt``. Certification of a discrete design checks the
closed-loop eigenvalues mapped back the same way against the exact specification
(:meth:`Region.eig_margin`), so the approximation can only make a design conservative.

Every piece class knows its ``(L, M)``, its signed ``margin`` (> 0 inside, a lower bound of the
distance to its boundary, in the units of its plane), a ``boundary`` to draw, its
``relaxations`` (which number can be relaxed, in which direction, under which config key),
``describe()`` and ``to_spec()``. Adding an s-plane shape is one subclass of :class:`SPiece`
(its z-plane image is then fitted generically) and one test.

The thesis region (section 5.6) ``α = 10, r = 200, c = 0, ζ = 0.707`` is *not* a default; it
is :data:`THESIS_REGION_SPEC` / :func:`thesis_region`, used by the bundled example and tests.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import ClassVar, NamedTuple

import numpy as np

from identification.errors import ConfigError

__all__ = [
    "Relaxation",
    "Piece",
    "SPiece",
    "HalfPlane",
    "Disk",
    "Sector",
    "VerticalStrip",
    "ZDisk",
    "ZEllipse",
    "Region",
    "LMIRegion",
    "thesis_region",
    "in_region",
    "z_to_s",
    "THESIS_REGION_SPEC",
    "S_PIECES",
]

#: The pole region of thesis section 5.6 (bundled example and tests only; never a default).
THESIS_REGION_SPEC = {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0, "min_damping": 0.707}

#: s-plane piece classes in the order :meth:`Region.from_spec` reads them (registered by
#: :class:`SPiece` subclasses).
S_PIECES: list = []


class Relaxation(NamedTuple):
    """One number of a region piece that can be relaxed to enlarge the region.

    Attributes
    ----------
    attr : str
        Attribute of the piece (``"alpha"``).
    direction : int
        ``+1`` when increasing the number enlarges the region, ``−1`` when decreasing does.
    key : str
        Config / PLANT.json key suffix (``region.<key>``).
    lower, upper : float or None
        Admissible range of the number (exclusive where the piece requires it).
    """

    attr: str
    direction: int
    key: str
    lower: float | None = None
    upper: float | None = None


def z_to_s(z, dt: float) -> np.ndarray:
    """``s = log(z)/dt`` (principal branch); ``z = 0`` maps to ``−∞`` (no warning)."""
    z = np.asarray(z, dtype=complex)
    s = np.full(z.shape, complex(-np.inf, 0.0))
    nz = z != 0
    s[nz] = np.log(z[nz]) / dt
    return s


def _as_complex(p) -> np.ndarray:
    return np.asarray(p, dtype=complex)


# ---------------------------------------------------------------------------------------
# piece base classes
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Piece:
    """Base class of region pieces (both planes).

    Subclasses define the class attributes ``kind``, ``plane`` (``"s"`` or ``"z"``), ``size``
    (rows of ``L``) and ``n_coeffs``, and the methods :meth:`coeffs` (the numbers entering
    ``L, M``, which the LMI problem holds as cvxpy Parameters), :meth:`LM_from`,
    :meth:`margin`, :meth:`boundary` and :meth:`describe`.
    """

    kind: ClassVar[str] = ""
    plane: ClassVar[str] = "s"
    size: ClassVar[int] = 1
    n_coeffs: ClassVar[int] = 0
    relaxations: ClassVar[tuple] = ()

    # -- LMI ---------------------------------------------------------------------------
    def coeffs(self) -> tuple:
        """Numbers ``w`` with ``(L, M) = LM_from(w)`` (affine in ``w``)."""
        raise NotImplementedError

    @staticmethod
    def LM_from(w):
        """``(L, M)`` as nested lists whose entries are affine in ``w`` (numbers or cvxpy)."""
        raise NotImplementedError

    def LM(self) -> tuple[np.ndarray, np.ndarray]:
        """Numeric ``(L, M)``, shapes ``(size, size)``."""
        L, M = self.LM_from(self.coeffs())
        return np.array(L, dtype=float), np.array(M, dtype=float)

    def characteristic(self, lam: complex) -> np.ndarray:
        """Hermitian ``L + M λ + Mᵀ λ̄`` (negative definite iff ``λ`` is inside)."""
        L, M = self.LM()
        return L + M * lam + M.T * np.conj(lam)

    # -- geometry ------------------------------------------------------------------------
    def margin(self, pts) -> np.ndarray:
        """Signed margin of each point (> 0 strictly inside), a lower bound of the distance
        to the boundary, in the units of the piece's plane (rad/s for s, none for z)."""
        raise NotImplementedError

    def contains(self, pts, *, tol: float = 0.0) -> np.ndarray:
        return self.margin(pts) > tol

    def boundary(self, n: int = 200, *, extent: float | None = None) -> np.ndarray:
        """Points of the boundary (complex, in the piece's plane); ``nan`` separates curves."""
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def implies_stability(self) -> bool:
        """True when every point of the piece is stable (Re s < 0, or |z| < 1)."""
        return False

    def relaxed(self, attr: str, value: float) -> Piece:
        """Copy with the number ``attr`` replaced."""
        return replace(self, **{attr: float(value)})

    def shrunk(self, eta: float, scale: float = 1.0) -> Piece:
        """A piece strictly inside this one by a relative amount ``eta`` (``scale``: the rate
        scale of the plant, rad/s, for pieces with absolute rates). The LMIs impose the shrunk
        piece and the certificate proves the original one, so solver tolerances cannot push
        the proved region outside the specification."""
        return self

    def value(self, attr: str) -> float:
        return float(getattr(self, attr))


class SPiece(Piece):
    """Base class of s-plane specification pieces (registered for :meth:`Region.from_spec`).

    Subclasses add ``spec_keys`` (the PLANT.json / config keys they read), the classmethod
    :meth:`from_values` and :meth:`to_spec`; :meth:`to_z` maps the piece to z-plane LMI
    pieces (default: an ellipse fitted inside the image ``exp(s dt)``).
    """

    plane: ClassVar[str] = "s"
    spec_keys: ClassVar[tuple] = ()
    #: True when :meth:`to_z` is the exact image (mapped first: the others fit around it)
    exact_in_z: ClassVar[bool] = False

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.spec_keys:
            S_PIECES.append(cls)

    @classmethod
    def from_values(cls, get) -> SPiece | None:
        """The piece from validated key values (``get(key, **checks)``), or None if absent."""
        raise NotImplementedError

    def to_spec(self) -> dict:
        raise NotImplementedError

    def to_z(self, dt: float, target, points=None, context=()) -> tuple[tuple, str]:
        """z-plane LMI pieces whose intersection with ``context`` lies inside ``exp(self · dt)``,
        and a note on how they were obtained.

        ``target`` is the exact membership test (points → bool) of the image of the whole
        specification, which the fit tries to cover, ``points`` samples of it
        (:func:`target_points`), ``context`` the exact z-plane pieces imposed as well."""
        c, a, b, info = fit_inner_ellipse(lambda z: self.margin(z_to_s(z, dt)) > 0, target, points, context)
        piece = ZEllipse(center=c, a=a, b=b)
        return (piece,), (
            f"{self.describe()} -> ellipse {piece.describe()} fitted so that its intersection with "
            f"the exact pieces lies inside exp(s dt); "
            f"containment verified at {info['checked']} boundary and interior points mapped "
            f"back by log(z)/dt (shrink factor {info['shrink']:.4g}); covers "
            f"{100 * info['coverage']:.1f} % of the sampled image of the whole region (decay "
            f"rates log-spaced from 0.01 pi/dt to 5 pi/dt, damping angles uniform)"
        )


# ---------------------------------------------------------------------------------------
# s-plane pieces
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HalfPlane(SPiece):
    """``Re s < −alpha`` (``alpha`` in 1/s; a negative alpha allows unstable poles)."""

    alpha: float

    kind: ClassVar[str] = "half_plane"
    size: ClassVar[int] = 1
    n_coeffs: ClassVar[int] = 1
    spec_keys: ClassVar[tuple] = ("alpha",)
    relaxations: ClassVar[tuple] = (Relaxation("alpha", -1, "alpha"),)

    def coeffs(self):
        return (2.0 * self.alpha,)

    @staticmethod
    def LM_from(w):
        return [[w[0]]], [[1.0]]

    def margin(self, pts):
        s = _as_complex(pts)
        return -(s.real + self.alpha)

    def boundary(self, n=200, *, extent=None):
        e = extent or max(10.0, 5.0 * abs(self.alpha))
        return -self.alpha + 1j * np.linspace(-e, e, n)

    def describe(self):
        return f"Re(s) < {-self.alpha:g}"

    def implies_stability(self):
        return self.alpha >= 0

    def shrunk(self, eta, scale=1.0):
        return HalfPlane(self.alpha + eta * max(abs(self.alpha), scale))

    @classmethod
    def from_values(cls, get):
        a = get("alpha")
        return None if a is None else cls(a)

    def to_spec(self):
        return {"alpha": self.alpha}

    exact_in_z: ClassVar[bool] = True

    def to_z(self, dt, target, points=None, context=()):
        r = math.exp(-self.alpha * dt)
        return (ZDisk(radius=r, center=0.0),), (
            f"{self.describe()} -> |z| < exp(-alpha dt) = {r:.6g} (exact image)")


@dataclass(frozen=True)
class Disk(SPiece):
    """``|s − center| < radius`` with a real centre (rad/s)."""

    radius: float
    center: float = 0.0

    kind: ClassVar[str] = "disk"
    size: ClassVar[int] = 2
    n_coeffs: ClassVar[int] = 2
    spec_keys: ClassVar[tuple] = ("disk_radius", "disk_center")
    relaxations: ClassVar[tuple] = (Relaxation("radius", +1, "disk_radius", lower=0.0),)

    def coeffs(self):
        return (self.radius, self.center)

    @staticmethod
    def LM_from(w):
        return [[-w[0], -w[1]], [-w[1], -w[0]]], [[0.0, 1.0], [0.0, 0.0]]

    def margin(self, pts):
        s = _as_complex(pts)
        with np.errstate(invalid="ignore"):
            d = np.abs(s - self.center)
        return np.where(np.isnan(d), -np.inf, self.radius - d)

    def boundary(self, n=200, *, extent=None):
        return self.center + self.radius * np.exp(1j * np.linspace(0, 2 * np.pi, n))

    def describe(self):
        return f"|s - ({self.center:g})| < {self.radius:g}"

    def implies_stability(self):
        return self.center + self.radius <= 0

    def shrunk(self, eta, scale=1.0):
        return replace(self, radius=self.radius * (1.0 - eta))

    @classmethod
    def from_values(cls, get):
        r = get("disk_radius", lo=0.0, strict_lo=True)
        if r is None:
            return None
        return cls(r, get("disk_center") or 0.0)

    def to_spec(self):
        return {"disk_radius": self.radius, "disk_center": self.center}


@dataclass(frozen=True)
class Sector(SPiece):
    """Conic sector with apex 0 around the negative real axis: damping ratio ≥ ``min_damping``."""

    min_damping: float

    kind: ClassVar[str] = "sector"
    size: ClassVar[int] = 2
    n_coeffs: ClassVar[int] = 2
    spec_keys: ClassVar[tuple] = ("min_damping",)
    relaxations: ClassVar[tuple] = (Relaxation("min_damping", -1, "min_damping", lower=0.0, upper=1.0),)

    @property
    def theta(self) -> float:
        """Half-angle θ = arccos ζ in rad."""
        return math.acos(self.min_damping)

    def coeffs(self):
        return (math.sin(self.theta), math.cos(self.theta))

    @staticmethod
    def LM_from(w):
        return [[0.0, 0.0], [0.0, 0.0]], [[w[0], w[1]], [-w[1], w[0]]]

    def margin(self, pts):
        # −Re s · sinθ − |Im s| · cosθ: the distance to the boundary rays inside, a lower
        # bound of the distance outside
        s = _as_complex(pts)
        st, ct = math.sin(self.theta), math.cos(self.theta)
        im = np.abs(s.imag)
        return -s.real * st - np.where(im == 0, 0.0, im * ct)

    def boundary(self, n=200, *, extent=None):
        e = extent or 10.0
        h = n // 2
        up = np.linspace(e, 0, h) * np.exp(1j * (math.pi - self.theta))
        lo = np.linspace(0, e, n - h) * np.exp(-1j * (math.pi - self.theta))
        return np.concatenate([up, lo])

    def describe(self):
        return f"damping >= {self.min_damping:g} (half-angle {math.degrees(self.theta):.4g} deg)"

    def implies_stability(self):
        return True

    def shrunk(self, eta, scale=1.0):
        return Sector(self.min_damping + eta * (1.0 - self.min_damping))

    @classmethod
    def from_values(cls, get):
        z = get("min_damping", lo=0.0, hi=1.0)
        if z is None:
            return None
        if z >= 1.0:
            raise ConfigError(f"{get.source}.min_damping: expected a value < 1 (sector of zero width), "
                              f"got {z:g}")
        return cls(z)

    def to_spec(self):
        return {"min_damping": self.min_damping}


@dataclass(frozen=True)
class VerticalStrip(SPiece):
    """``lo < Re s < hi`` (rad/s)."""

    lo: float
    hi: float

    kind: ClassVar[str] = "vertical_strip"
    size: ClassVar[int] = 2
    n_coeffs: ClassVar[int] = 2
    spec_keys: ClassVar[tuple] = ("vertical_strip",)
    relaxations: ClassVar[tuple] = (Relaxation("lo", -1, "vertical_strip"),
                                    Relaxation("hi", +1, "vertical_strip"))

    def coeffs(self):
        return (2.0 * self.lo, -2.0 * self.hi)

    @staticmethod
    def LM_from(w):
        return [[w[0], 0.0], [0.0, w[1]]], [[-1.0, 0.0], [0.0, 1.0]]

    def margin(self, pts):
        s = _as_complex(pts)
        return np.minimum(s.real - self.lo, self.hi - s.real)

    def boundary(self, n=200, *, extent=None):
        e = extent or max(10.0, 2.0 * abs(self.lo))
        h = n // 2
        y = np.linspace(-e, e, h)
        return np.concatenate([self.lo + 1j * y, [complex(np.nan, np.nan)], self.hi + 1j * y[: n - h - 1]])

    def describe(self):
        return f"{self.lo:g} < Re(s) < {self.hi:g}"

    def implies_stability(self):
        return self.hi <= 0

    def shrunk(self, eta, scale=1.0):
        w = eta * max(abs(self.lo), abs(self.hi), scale)
        return VerticalStrip(self.lo + w, self.hi - w)

    def relaxed(self, attr, value):
        value = float(value)
        if attr == "lo" and value >= self.hi or attr == "hi" and value <= self.lo:
            raise ValueError("vertical strip needs lo < hi")
        return replace(self, **{attr: value})

    @classmethod
    def from_values(cls, get):
        strip = get.raw("vertical_strip")
        if strip is None:
            return None
        ok = isinstance(strip, (list, tuple)) and len(strip) == 2
        vals = ([float(v) for v in strip]
                if ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in strip)
                else None)
        if vals is None or not all(math.isfinite(v) for v in vals) or not vals[0] < vals[1]:
            raise ConfigError(f"{get.source}.vertical_strip: expected [lo, hi] with finite lo < hi, "
                              f"got {strip!r}")
        return cls(*vals)

    def to_spec(self):
        return {"vertical_strip": [self.lo, self.hi]}


# ---------------------------------------------------------------------------------------
# z-plane pieces (LMI regions of discrete designs; not specified by users)
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ZDisk(Piece):
    """``|z − center| < radius`` (z-plane, real centre)."""

    radius: float
    center: float = 0.0

    kind: ClassVar[str] = "z_disk"
    plane: ClassVar[str] = "z"
    size: ClassVar[int] = 2
    n_coeffs: ClassVar[int] = 2
    relaxations: ClassVar[tuple] = (Relaxation("radius", +1, "radius", lower=0.0),)

    coeffs = Disk.coeffs
    LM_from = staticmethod(Disk.LM_from)
    margin = Disk.margin

    def boundary(self, n=200, *, extent=None):
        return self.center + self.radius * np.exp(1j * np.linspace(0, 2 * np.pi, n))

    def describe(self):
        if self.center == 0:
            return f"|z| < {self.radius:.6g}"
        return f"|z - ({self.center:.6g})| < {self.radius:.6g}"

    def implies_stability(self):
        return abs(self.center) + self.radius <= 1.0

    def shrunk(self, eta, scale=1.0):
        return replace(self, radius=self.radius * (1.0 - eta))


@dataclass(frozen=True)
class ZEllipse(Piece):
    """Ellipse centred on the real axis: ``((x − center)/a)² + (y/b)² < 1`` for ``z = x + iy``.

    Its LMI form has ``L = [[−1, −c/a], [−c/a, −1]]`` and ``M = [[0, p], [q, 0]]`` with
    ``p = (1/a + 1/b)/2``, ``q = (1/a − 1/b)/2`` (the off-diagonal entries of ``M`` encode
    the two semi-axes): ``f(z)`` has off-diagonal ``(z − c)/a`` in its real part and
    ``i y / b`` in its imaginary part, so ``f ≺ 0`` iff that number has modulus < 1.
    """

    center: float
    a: float
    b: float

    kind: ClassVar[str] = "z_ellipse"
    plane: ClassVar[str] = "z"
    size: ClassVar[int] = 2
    n_coeffs: ClassVar[int] = 3

    def coeffs(self):
        ia, ib = 1.0 / self.a, 1.0 / self.b
        return (-self.center * ia, 0.5 * (ia + ib), 0.5 * (ia - ib))

    @staticmethod
    def LM_from(w):
        return [[-1.0, w[0]], [w[0], -1.0]], [[0.0, w[1]], [w[2], 0.0]]

    def margin(self, pts):
        z = _as_complex(pts)
        out = np.full(z.shape, -np.inf)
        ok = np.isfinite(z)
        if np.any(ok):
            out[ok] = _ellipse_signed_distance(z[ok] - self.center, self.a, self.b)
        return out

    def contains(self, pts, *, tol: float = 0.0) -> np.ndarray:
        if tol:
            return self.margin(pts) > tol
        z = _as_complex(pts)
        return ((z.real - self.center) / self.a) ** 2 + (z.imag / self.b) ** 2 < 1.0

    def boundary(self, n=200, *, extent=None):
        t = np.linspace(0, 2 * np.pi, n)
        return self.center + self.a * np.cos(t) + 1j * self.b * np.sin(t)

    def describe(self):
        return f"ellipse centre {self.center:.6g}, semi-axes {self.a:.6g} (real) x {self.b:.6g} (imag)"

    def implies_stability(self):
        return abs(self.center) + self.a <= 1.0 and self.b <= 1.0

    def shrunk(self, eta, scale=1.0):
        return replace(self, a=self.a * (1.0 - eta), b=self.b * (1.0 - eta))


def _ellipse_signed_distance(p: np.ndarray, a: float, b: float) -> np.ndarray:
    """Signed distance (> 0 inside) of points ``p`` (relative to the centre) to the ellipse
    with semi-axes ``a`` (real) and ``b`` (imaginary): dense parametric sampling, then
    Newton on the angle (the nearest boundary point is where the radial vector is normal)."""
    x, y = np.abs(p.real), np.abs(p.imag)
    t = np.linspace(0.0, 0.5 * math.pi, 257)
    d2 = (x[:, None] - a * np.cos(t)) ** 2 + (y[:, None] - b * np.sin(t)) ** 2
    th = t[np.argmin(d2, axis=1)]
    for _ in range(8):
        c, s = np.cos(th), np.sin(th)
        f = (a * a - b * b) * s * c - x * a * s + y * b * c          # derivative of −d²/2
        fp = (a * a - b * b) * (c * c - s * s) - x * a * c - y * b * s
        step = np.where(np.abs(fp) > 1e-300, f / np.where(fp == 0, 1.0, fp), 0.0)
        th = np.clip(th - step, 0.0, 0.5 * math.pi)
    d = np.sqrt((x - a * np.cos(th)) ** 2 + (y - b * np.sin(th)) ** 2)
    dmin = np.sqrt(np.min(d2, axis=1))
    d = np.minimum(d, dmin)
    inside = (x / a) ** 2 + (y / b) ** 2 < 1.0
    return np.where(inside, d, -d)


# ---------------------------------------------------------------------------------------
# fitting an inner ellipse in the z-plane
# ---------------------------------------------------------------------------------------
#: Boundary / interior samples of a candidate ellipse during the fit, and of the final check.
FIT_SAMPLES = 96
CHECK_SAMPLES = 4096
#: The fitted ellipse is scaled about its centre by this factor for safety, then re-checked.
FIT_SHRINK = 0.995


def _ellipse_points(c, a, b, n, rings=(1.0, 0.6, 0.25)):
    t = np.linspace(0.0, math.pi, n)
    pts = [c + r * (a * np.cos(t) + 1j * b * np.sin(t)) for r in rings]
    return np.concatenate(pts, axis=-1)


def _real_interval(inside, R):
    """Rightmost interval ``(lo, hi)`` of the real axis inside ``inside`` within ``[−R, R]``."""
    x = np.linspace(-R, R, 4001)
    ok = inside(x + 0j)
    if not np.any(ok):
        return None
    idx = np.flatnonzero(ok)
    hi_i = idx[-1]
    lo_i = hi_i
    while lo_i - 1 >= 0 and ok[lo_i - 1]:
        lo_i -= 1

    def refine(good, bad):
        for _ in range(50):
            mid = 0.5 * (good + bad)
            if inside(np.array([mid + 0j]))[0]:
                good = mid
            else:
                bad = mid
        return good

    lo = refine(x[lo_i], x[lo_i - 1]) if lo_i > 0 else x[0]
    hi = refine(x[hi_i], x[hi_i + 1]) if hi_i + 1 < x.size else x[-1]
    return lo, hi


def target_points(region, dt: float, *, n_decay: int = 60, n_angle: int = 48) -> np.ndarray:
    """Points of the z-plane image of ``region`` that an inner approximation should cover.

    Sampled in the s-plane, where pole placement is judged: decay rates ``σ`` log-spaced from
    ``10⁻² π/dt`` to ``5 π/dt`` (each decade counts the same) and damping angles uniform,
    ``s = −σ + i σ tan φ`` with ``|Im s| < π/dt``, kept where the specification holds, then
    mapped by ``z = exp(s dt)`` (upper half plane)."""
    nyq = math.pi / dt
    sig = np.logspace(math.log10(1e-2 * nyq), math.log10(5.0 * nyq), n_decay)
    phi = (np.arange(n_angle) + 0.5) / n_angle * (0.5 * math.pi)
    s = (-sig[:, None] + 1j * sig[:, None] * np.tan(phi)[None, :]).ravel()
    s = s[(s.imag < nyq) & (region.margin(s) > 0)]
    return np.exp(s * dt)


def fit_inner_ellipse(member, target, points=None, context=()) -> tuple[float, float, float, dict]:
    """Ellipse ``(c, a, b)`` centred on the real axis with ``E ∩ context`` inside ``member``.

    Parameters
    ----------
    member : callable (complex array) -> bool array
        Exact membership of the set to be approximated from inside (here the image
        ``exp(s dt)`` of one s-plane piece).
    target : callable (complex array) -> bool array
        The set the ellipse should cover (the image of the whole specification).
    points : complex array, optional
        Points of ``target`` to cover, each of the same weight (default: an area-weighted polar
        grid of ``target``; :func:`target_points` weights decades of decay rate equally).
    context : sequence of pieces
        Exact LMI pieces imposed as well (the decay disk): only ``E ∩ context`` has to lie in
        ``member``, so the ellipse need not taper where the context cuts the image.

    The real extent ``[x_L, x_R]`` is searched on a grid around the rightmost real interval
    of ``target`` (``x_R`` may pass its end, up to the end of ``member``'s interval, when a
    context piece cuts there); for each candidate the largest imaginary semi-axis ``b`` is
    found by bisection (containment is monotone in ``b``) on boundary and interior samples of
    ``E`` inside the context and on the context's boundary inside ``E``; the candidate covering
    most of ``points`` is kept, shrunk by :data:`FIT_SHRINK` and verified on
    :data:`CHECK_SAMPLES` points per ring (shrunk further if needed).
    """
    context = tuple(context)

    def in_ctx(z):
        if not context:
            return np.ones(np.shape(z), dtype=bool)
        return np.all([p.contains(z) for p in context], axis=0)

    both = lambda z: member(z) & target(z)  # noqa: E731
    R = 1.0
    for _ in range(8):  # the image may extend beyond the unit circle (unstable specs)
        if not np.any(target(R * np.exp(1j * np.linspace(0, math.pi, 181)))):
            break
        R *= 2.0
    iv = _real_interval(both, R)
    if iv is None or not iv[1] > iv[0]:
        raise ConfigError("region: its z-plane image does not meet the real axis in an interval; "
                          "no inner ellipse centred on the real axis exists (check the region)")
    tL, tR = iv
    span = tR - tL
    eps = 1e-9 * max(span, 1e-300)
    pR = tR
    if context:
        piv = _real_interval(lambda z: member(z) & (z.real >= tL), R)
        if piv is not None and piv[0] <= tR <= piv[1]:
            pR = piv[1]
    # context boundary points inside every context piece (upper half plane)
    cb = np.zeros(0, dtype=complex)
    if context:
        cb = np.concatenate([p.boundary(2 * FIT_SAMPLES) for p in context])
        cb = cb[np.isfinite(cb) & (cb.imag >= 0)]
        cb = cb[np.all([q.margin(cb) >= -1e-12 for q in context], axis=0)]
        cb_ok = member(cb)
    if points is None:  # area-weighted polar grid of the upper half plane
        rr = (np.arange(80) + 0.5) / 80 * R
        aa = (np.arange(120) + 0.5) / 120 * math.pi
        P = (rr[:, None] * np.exp(1j * aa[None, :])).ravel()
        W = np.repeat(rr, aa.size)
    else:
        P = np.asarray(points, dtype=complex)
        W = np.ones(P.size)
    tin = target(P)
    P, W = P[tin], W[tin]
    total = float(W.sum()) or 1.0

    def inside_e(z, c, a, b):
        return ((z.real - c) / a) ** 2 + (z.imag / np.maximum(b, 1e-300)) ** 2 < 1

    def contained(c, a, b, n, rings=(1.0, 0.6, 0.25)):
        pts = _ellipse_points(c[:, None], a[:, None], b[:, None], n, rings)
        ok = np.all(member(pts) | ~in_ctx(pts), axis=1)
        if cb.size:
            bad = ~cb_ok[None, :] & inside_e(cb[None, :], c[:, None], a[:, None], b[:, None])
            ok &= ~np.any(bad, axis=1)
        return ok

    def bmax(cands):
        c = 0.5 * (cands[:, 0] + cands[:, 1])
        a = 0.5 * (cands[:, 1] - cands[:, 0])
        lo = np.zeros(len(cands))
        hi = np.full(len(cands), 2.0 * R)
        for _ in range(26):
            mid = 0.5 * (lo + hi)
            ok = contained(c, a, mid, FIT_SAMPLES)
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        return c, a, lo

    def coverage(c, a, b):
        inside = inside_e(P[None, :], c[:, None], a[:, None], b[:, None])
        return (inside * W[None, :]).sum(axis=1) / total

    fl = np.array([0.0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.45])
    right = [tR - eps - f * span for f in (0.0, 0.005, 0.02, 0.05, 0.1, 0.2, 0.35)]
    if pR > tR:
        right += [tR + g * (pR - tR) for g in (0.25, 0.5, 0.75, 0.95)]
    grid = np.array([(tL + eps + f1 * span, xr) for f1 in fl for xr in right])
    c, a, b = bmax(grid)
    cov = coverage(c, a, b)
    k = int(np.argmax(cov))
    best = grid[k]
    step = 0.05 * span
    hiR = max(pR - eps, tR - eps)
    for _ in range(2):  # local refinement around the best candidate
        loc = np.array([(best[0] + d1, best[1] + d2) for d1 in (-step, 0, step) for d2 in (-step, 0, step)])
        loc[:, 0] = np.clip(loc[:, 0], tL + eps, tR - 2 * eps)
        loc[:, 1] = np.clip(loc[:, 1], loc[:, 0] + eps, hiR)
        c2, a2, b2 = bmax(loc)
        cv2 = coverage(c2, a2, b2)
        j = int(np.argmax(cv2))
        if cv2[j] > cov[k]:
            best, c, a, b, cov, k = loc[j], c2, a2, b2, cv2, j
        step *= 0.5
    cc, ca, cb_ = float(c[k]), float(a[k]), float(b[k])
    if not cb_ > 0:
        raise ConfigError("region: no ellipse of positive size fits inside the z-plane image of a "
                          "region piece (check the region)")
    shrink = FIT_SHRINK
    rings = (1.0, 0.8, 0.6, 0.4, 0.2, 0.0)
    for _ in range(60):
        if contained(np.array([cc]), np.array([shrink * ca]), np.array([shrink * cb_]), CHECK_SAMPLES,
                     rings)[0]:
            break
        shrink *= 0.98
    else:
        raise ConfigError("region: the fitted z-plane ellipse fails its containment check")
    info = {"checked": int(CHECK_SAMPLES * len(rings) + cb.size), "shrink": shrink,
            "coverage": float(coverage(np.array([cc]), np.array([shrink * ca]), np.array([shrink * cb_]))[0])}
    return cc, shrink * ca, shrink * cb_, info


# ---------------------------------------------------------------------------------------
# regions
# ---------------------------------------------------------------------------------------
class _Getter:
    """Validated access to the values of a region spec (used by ``SPiece.from_values``)."""

    def __init__(self, full: dict, source: str):
        self.full, self.source = full, source

    def raw(self, key):
        return self.full.get(key)

    def __call__(self, key, lo=None, hi=None, strict_lo=False):
        v = self.full.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ConfigError(f"{self.source}.{key}: expected a number or null, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(f"{self.source}.{key}: expected a finite number, got {v!r}")
        if lo is not None and (v < lo or (strict_lo and v == lo)):
            raise ConfigError(f"{self.source}.{key}: expected a value {'>' if strict_lo else '>='} {lo}, "
                              f"got {v:g}")
        if hi is not None and v > hi:
            raise ConfigError(f"{self.source}.{key}: expected a value <= {hi}, got {v:g}")
        return v


def spec_keys() -> list[str]:
    """Every key a region spec may hold (the union of the registered pieces' keys)."""
    return [k for cls in S_PIECES for k in cls.spec_keys]


@dataclass(frozen=True)
class Region:
    """Intersection of s-plane specification pieces; no piece = stability only.

    Attributes
    ----------
    pieces : tuple of SPiece
    """

    pieces: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "pieces", tuple(self.pieces))
        for p in self.pieces:
            if not isinstance(p, SPiece):
                raise TypeError(f"region piece must be one of {[c.__name__ for c in S_PIECES]}, got {p!r}")

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_spec(cls, spec: dict | None, *, source: str = "region", defaults: dict | None = None) -> Region:
        """Build from the PLANT.json / config ``region`` object.

        Keys (each optional): ``alpha``, ``disk_radius``, ``disk_center``, ``min_damping``,
        ``vertical_strip`` (``[lo, hi]``). A missing key takes its value from ``defaults``
        (none by default: ``{}`` or ``None`` is stability only); an explicit ``null``
        removes that piece.
        """
        defaults = {} if defaults is None else defaults
        spec = {} if spec is None else spec
        if not isinstance(spec, dict):
            raise ConfigError(f"{source}: expected an object, got {type(spec).__name__}")
        known = spec_keys()
        unknown = sorted(set(spec) - set(known))
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; expected some of {sorted(known)}")
        full = {k: spec.get(k, defaults.get(k)) for k in known}
        get = _Getter(full, source)
        pieces = [p for p in (c.from_values(get) for c in S_PIECES) if p is not None]
        return cls(tuple(pieces))

    def to_spec(self) -> dict:
        """The ``region`` object that rebuilds this region (absent pieces written as null)."""
        out = {k: None for k in spec_keys()}
        for p in self.pieces:
            out.update(p.to_spec())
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

    @property
    def stability_only(self) -> bool:
        return not self.pieces

    # -- membership (exact specification) -------------------------------------------------
    def LM(self):
        """Block-diagonal ``(L, M)`` of the s-plane pieces."""
        from scipy.linalg import block_diag

        if not self.pieces:
            return np.zeros((0, 0)), np.zeros((0, 0))
        Ls, Ms = zip(*(p.LM() for p in self.pieces), strict=True)
        return block_diag(*Ls), block_diag(*Ms)

    def margin(self, s) -> np.ndarray:
        """Smallest signed margin over the pieces (> 0 strictly inside, rad/s), shape of
        ``s``; without pieces the stability margin ``−Re s``."""
        s = _as_complex(s)
        if not self.pieces:
            return -s.real
        return np.min([p.margin(s) for p in self.pieces], axis=0)

    def contains(self, s, *, tol: float = 0.0) -> np.ndarray:
        """Boolean array: is each s-plane point strictly inside (margin > tol)?"""
        return self.margin(s) > tol

    def eig_margin(self, eigs, dt: float = 0.0) -> np.ndarray:
        """Margin (rad/s) of eigenvalues judged against the exact s-plane specification.

        ``dt = 0``: continuous eigenvalues ``s``. ``dt > 0``: discrete eigenvalues ``z``,
        mapped back by ``s = log(z)/dt`` (``z = 0`` is ``s = −∞``: inside decay and damping
        pieces, outside a frequency disk)."""
        eigs = _as_complex(eigs)
        return self.margin(eigs if dt == 0 else z_to_s(eigs, dt))

    def characteristic(self, s: complex) -> np.ndarray:
        """Hermitian matrix ``L + M s + Mᵀ s̄`` (negative definite iff ``s`` is inside)."""
        L, M = self.LM()
        return L + M * s + M.T * np.conj(s)

    def describe(self) -> str:
        return " and ".join(p.describe() for p in self.pieces) or "stability only (Re s < 0)"

    def boundary(self, n: int = 200, *, extent: float | None = None) -> list[tuple[str, np.ndarray]]:
        """``(description, points)`` per piece for plots (s-plane)."""
        return [(p.describe(), p.boundary(n, extent=extent)) for p in self.pieces]

    # -- the LMI region for a domain -------------------------------------------------------
    def lmi(self, dt: float = 0.0) -> LMIRegion:
        """The region the LMIs impose for sample time ``dt`` (0 = continuous); cached."""
        return _lmi_region(self, float(dt))


def _stability_piece(dt):
    return HalfPlane(0.0) if dt == 0 else ZDisk(1.0, 0.0)


@functools.lru_cache(maxsize=512)
def _lmi_region(region: Region, dt: float) -> LMIRegion:
    if dt < 0 or not math.isfinite(dt):
        raise ConfigError(f"region: sample time must be >= 0, got {dt!r}")
    # the LMIs add stability unless a piece implies it or the user bounded the decay rate
    # explicitly (a negative alpha is the user's request to allow unstable poles)
    add_stab = not any(p.implies_stability() or p.kind == "half_plane" for p in region.pieces)
    if dt == 0:
        pieces = tuple(region.pieces)
        notes = tuple(f"{p.describe()} (s-plane, exact)" for p in pieces)
    else:
        def target(z):
            return (region.eig_margin(z, dt) > 0) & ((np.abs(z) < 1.0) if add_stab else True)

        pts = target_points(region, dt)
        exact, notes = [], []
        for p in region.pieces:  # exact images first: the fitted pieces need only hold inside them
            if p.exact_in_z:
                zp, note = p.to_z(dt, target, pts)
                exact.extend(zp)
                notes.append(note)
        context = tuple(exact) + ((ZDisk(1.0, 0.0),) if add_stab else ())
        fitted = []
        for p in region.pieces:
            if not p.exact_in_z:
                zp, note = p.to_z(dt, target, pts, context)
                fitted.extend(zp)
                notes.append(note)
        pieces, notes = tuple(exact + fitted), tuple(notes)
    stab = _stability_piece(dt)
    return LMIRegion(pieces, dt, region, notes, stab if add_stab else None)


@dataclass(frozen=True)
class LMIRegion:
    """The pole region the LMIs impose: pieces in the plane of the domain.

    Attributes
    ----------
    pieces : tuple of Piece
        s-plane pieces (``dt = 0``) or z-plane pieces (``dt > 0``) whose intersection is
        inside the specification (exactly equal to it for ``dt = 0``).
    dt : float
        Sample time, s (0 = continuous).
    spec : Region
        The exact s-plane specification.
    notes : tuple of str
        How each piece was obtained (exact image or fitted ellipse with its check).
    stability : Piece or None
        ``Re s < 0`` / ``|z| < 1``, added by the LMIs when nothing else guarantees stability
        (dropped when an H2/H∞ LMI, which implies stability, is present).
    """

    pieces: tuple
    dt: float
    spec: Region
    notes: tuple = ()
    stability: Piece | None = None

    @property
    def plane(self) -> str:
        return "s" if self.dt == 0 else "z"

    def all_pieces(self, *, with_stability: bool = True) -> tuple:
        extra = (self.stability,) if (with_stability and self.stability is not None) else ()
        return tuple(self.pieces) + extra

    def LM(self, *, with_stability: bool = True):
        from scipy.linalg import block_diag

        ps = self.all_pieces(with_stability=with_stability)
        if not ps:
            return np.zeros((0, 0)), np.zeros((0, 0))
        Ls, Ms = zip(*(p.LM() for p in ps), strict=True)
        return block_diag(*Ls), block_diag(*Ms)

    def margin(self, eigs, *, with_stability: bool = True) -> np.ndarray:
        """Margin of eigenvalues in the LMI region (units of its plane)."""
        eigs = _as_complex(eigs)
        ps = self.all_pieces(with_stability=with_stability)
        if not ps:
            return np.full(eigs.shape, np.inf)
        return np.min([p.margin(eigs) for p in ps], axis=0)

    def contains(self, eigs, *, with_stability: bool = True) -> np.ndarray:
        """Boolean array: is each eigenvalue strictly inside every LMI piece?"""
        eigs = _as_complex(eigs)
        ps = self.all_pieces(with_stability=with_stability)
        return np.all([p.contains(eigs) for p in ps], axis=0) if ps else np.ones(eigs.shape, dtype=bool)

    def describe(self) -> str:
        ps = self.all_pieces()
        return " and ".join(p.describe() for p in ps) or "whole plane"

    def boundary(self, n: int = 200, *, extent: float | None = None) -> list[tuple[str, np.ndarray]]:
        return [(p.describe(), p.boundary(n, extent=extent)) for p in self.all_pieces()]

    def to_dict(self) -> dict:
        return {"plane": self.plane, "dt": self.dt,
                "pieces": [{"kind": p.kind, "describe": p.describe(),
                            "coefficients": [float(c) for c in p.coeffs()]} for p in self.all_pieces()],
                "notes": list(self.notes)}


def thesis_region() -> Region:
    """Thesis section 5.6: ``Re s < −10``, ``|s| < 200``, damping ≥ 0.707."""
    return Region.from_spec(THESIS_REGION_SPEC)


def in_region(eigenvalues, region: Region | dict | None = None, *, tol: float = 0.0, dt: float = 0.0) -> bool:
    """True when every eigenvalue lies strictly inside ``region`` (default: stability only);
    discrete eigenvalues (``dt > 0``) are mapped back by ``log(z)/dt``."""
    if region is None or isinstance(region, dict):
        region = Region.from_spec(region)
    return bool(np.all(region.eig_margin(np.ravel(eigenvalues), dt) > tol))
