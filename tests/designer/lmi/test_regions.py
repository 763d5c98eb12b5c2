"""LMI regions: the Chilali–Gahinet characteristic matrix agrees with the closed-form sets, in
both planes; the z-plane images are inside the exact s-plane specification.

References: the textbook definitions of each set (written here, independent of L, M), and the
exact map ``z = exp(s dt)`` / ``s = log(z)/dt`` evaluated with numpy.
"""

import math

import numpy as np
import pytest

from designer.lmi.regions import (
    THESIS_REGION_SPEC,
    Disk,
    HalfPlane,
    Region,
    Sector,
    VerticalStrip,
    ZDisk,
    ZEllipse,
    in_region,
    thesis_region,
    z_to_s,
)
from identification.errors import ConfigError

PIECES = [HalfPlane(10.0), HalfPlane(-2.0), Disk(200.0), Disk(5.0, -3.0), Sector(0.707),
          Sector(0.2), VerticalStrip(-30.0, -4.0)]
Z_PIECES = [ZDisk(0.9), ZDisk(0.3, 0.5), ZEllipse(0.4, 0.5, 0.25), ZEllipse(-0.1, 0.3, 0.6)]


def closed_form(piece, s):
    """Textbook definition of each region (independent of the L, M matrices)."""
    if isinstance(piece, HalfPlane):
        return s.real < -piece.alpha
    if isinstance(piece, (Disk, ZDisk)):
        return abs(s - piece.center) < piece.radius
    if isinstance(piece, Sector):
        # damping ratio -Re s / |s| at least ζ (and Re s < 0)
        return s.real < 0 and -s.real / abs(s) > piece.min_damping
    if isinstance(piece, ZEllipse):
        return ((s.real - piece.center) / piece.a) ** 2 + (s.imag / piece.b) ** 2 < 1
    return piece.lo < s.real < piece.hi


def _points(piece, rng, n):
    scale = 1.0 if piece.plane == "z" else 60.0
    return rng.normal(scale=scale, size=n) + 1j * rng.normal(scale=scale, size=n)


@pytest.mark.parametrize("piece", PIECES + Z_PIECES, ids=lambda p: p.describe())
def test_characteristic_matrix_matches_closed_form(piece):
    rng = np.random.default_rng(3)
    for s in _points(piece, rng, 400):
        lmi_inside = np.max(np.linalg.eigvalsh(piece.characteristic(s))) < 0
        assert lmi_inside == closed_form(piece, s)
        assert bool(piece.contains(s)) == closed_form(piece, s)


@pytest.mark.parametrize("piece", PIECES + Z_PIECES, ids=lambda p: p.describe())
def test_margin_is_a_distance_to_the_boundary(piece):
    # moving a point by less than its margin never changes membership
    rng = np.random.default_rng(4)
    pts = _points(piece, rng, 200)
    m = piece.margin(pts)
    for s, mi in zip(pts, m, strict=True):
        for _ in range(4):
            d = 0.999 * abs(mi) * np.exp(1j * rng.uniform(0, 2 * np.pi))
            assert closed_form(piece, s + d) == closed_form(piece, s)


@pytest.mark.parametrize("piece", PIECES + Z_PIECES, ids=lambda p: p.describe())
def test_boundary_points_lie_on_the_boundary(piece):
    b = piece.boundary(100, extent=50.0)
    b = b[np.isfinite(b)]
    assert b.size > 10
    scale = 1.0 if piece.plane == "z" else 50.0
    assert np.max(np.abs(piece.margin(b))) <= 1e-9 * scale


def test_ellipse_margin_equals_brute_force_distance():
    e = ZEllipse(0.2, 0.5, 0.25)
    rng = np.random.default_rng(8)
    pts = 0.2 + rng.uniform(-0.7, 0.7, 50) + 1j * rng.uniform(-0.4, 0.4, 50)
    # reference: minimum distance to 400 000 boundary points (numpy), sign from the closed form
    t = np.linspace(0, 2 * np.pi, 400_000)
    bnd = 0.2 + 0.5 * np.cos(t) + 0.25j * np.sin(t)
    ref = np.array([np.min(np.abs(bnd - p)) * (1 if closed_form(e, p) else -1) for p in pts])
    np.testing.assert_allclose(e.margin(pts), ref, atol=1e-9)
    # closed form on the major axis (inside the evolute): b sqrt(1 - x^2 / (a^2 - b^2))
    np.testing.assert_allclose(e.margin(np.array([0.3])), 0.25 * np.sqrt(1 - 0.01 / 0.1875), rtol=1e-12)


def test_thesis_region_is_a_named_constant_not_a_default():
    assert Region.from_spec(None) == Region.from_spec({}) == Region(())
    assert Region.from_spec({}).stability_only
    r = thesis_region()
    assert r == Region.from_spec(THESIS_REGION_SPEC)
    assert r.to_spec() == {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0,
                           "min_damping": 0.707, "vertical_strip": None}
    # thesis "3π/4" cone: half-angle θ = arccos 0.707 ≈ π/4
    assert math.isclose(r.piece("sector").theta, math.pi / 4, rel_tol=1e-3)
    assert in_region([-20 + 5j, -20 - 5j, -150], r)
    assert not in_region([-9.0], r)  # slower than Re s < -10
    assert not in_region([-20 + 25j], r)  # damping 0.62 < 0.707
    assert not in_region([-210.0], r)  # outside the disk


def test_stability_only_region():
    r = Region.from_spec({})
    assert in_region([-1e-3, -5 + 100j]) and not in_region([1e-6])
    # discrete eigenvalues are judged by |z| < 1 (mapped back: Re log(z)/dt < 0)
    assert in_region([0.999, -0.5 + 0.5j, 0.0], r, dt=0.01) and not in_region([1.0001], r, dt=0.01)
    assert r.lmi(0.0).stability == HalfPlane(0.0) and r.lmi(0.1).stability == ZDisk(1.0)


def test_null_removes_piece_and_missing_key_defaults():
    r = Region.from_spec({"alpha": 3.0, "disk_radius": 40.0, "min_damping": None})
    assert [p.kind for p in r.pieces] == ["half_plane", "disk"]
    assert Region.from_spec({"alpha": None}, defaults=THESIS_REGION_SPEC).pieces == (
        Disk(200.0, 0.0), Sector(0.707))
    assert Region.from_spec(r.to_spec()) == r


@pytest.mark.parametrize(
    "spec, field",
    [({"min_damping": 1.2}, "min_damping"), ({"disk_radius": -1}, "disk_radius"),
     ({"alpha": "ten"}, "alpha"), ({"vertical_strip": [2, 1]}, "vertical_strip"),
     ({"beta": 1}, "beta")],
)
def test_bad_region_fields_raise_config_error(spec, field):
    with pytest.raises(ConfigError, match=field):
        Region.from_spec(spec, source="PLANT.json: field 'region'")


def test_relaxations_name_their_key_and_direction():
    assert HalfPlane(1.0).relaxations[0][:3] == ("alpha", -1, "alpha")
    assert Disk(1.0).relaxations[0][:3] == ("radius", +1, "disk_radius")
    assert Sector(0.5).relaxations[0][:3] == ("min_damping", -1, "min_damping")
    assert [r.attr for r in VerticalStrip(-3, -1).relaxations] == ["lo", "hi"]
    assert Sector(0.5).relaxed("min_damping", 0.3) == Sector(0.3)


# ---------------------------------------------------------------------------------------
# z-plane images
# ---------------------------------------------------------------------------------------
DT = 0.01
SPECS = [
    {"alpha": 10.0},
    {"min_damping": 0.707},
    {"alpha": 10.0, "disk_radius": 200.0, "min_damping": 0.707},  # the thesis region
    {"disk_radius": 50.0},
    {"disk_radius": 20.0, "disk_center": -40.0},
    {"alpha": 2.0, "min_damping": 0.3},
    {"vertical_strip": [-60.0, -5.0]},
    {"disk_radius": 500.0, "min_damping": 0.5},  # r dt = 5 > pi: the disk image wraps around 0
]


def _dense_inside(lmi, n=400):
    """Points inside the LMI region: a fine polar grid of the unit disk kept where inside."""
    r = np.sqrt((np.arange(n) + 0.5) / n)
    t = np.linspace(-np.pi, np.pi, n, endpoint=False)
    z = (r[:, None] * np.exp(1j * t[None, :])).ravel()
    return z[lmi.contains(z)]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: str(sorted(s.items())))
def test_z_region_is_inside_the_exact_s_specification(spec):
    region = Region.from_spec(spec)
    lmi = region.lmi(DT)
    assert lmi.plane == "z" and all(p.plane == "z" for p in lmi.all_pieces())
    z = _dense_inside(lmi)
    assert z.size > 100  # not empty
    # reference: the exact specification applied to s = log(z)/dt (numpy)
    s = np.log(z) / DT
    assert np.all(region.margin(s) > 0)
    # ... and to the boundary of the LMI region itself (closure inside, up to rounding): the
    # boundary points of each piece that lie in all the other pieces
    pieces = lmi.all_pieces()
    for p in pieces:
        b = p.boundary(2000)
        b = b[np.isfinite(b)]
        if len(pieces) > 1:
            b = b[np.all([q.margin(b) >= -1e-12 for q in pieces if q is not p], axis=0)]
        sb = np.log(b) / DT
        assert np.all(region.margin(sb) > -1e-6 * (1 + np.abs(sb)))


def test_decay_maps_exactly_to_a_disk():
    lmi = Region.from_spec({"alpha": 10.0}).lmi(DT)
    assert lmi.pieces == (ZDisk(math.exp(-10.0 * DT), 0.0),)
    # the boundary |z| = exp(-alpha dt) maps back onto Re s = -alpha (exact image)
    b = lmi.pieces[0].boundary(64)
    np.testing.assert_allclose((np.log(b) / DT).real, -10.0, rtol=1e-12)


def test_damping_image_contains_a_neighbourhood_of_zero_and_frequency_disk_excludes_it():
    damp = Region.from_spec({"alpha": 5.0, "min_damping": 0.5})
    freq = Region.from_spec({"disk_radius": 50.0})
    assert in_region([0.0, 1e-6, -1e-6 + 1e-7j], damp, dt=DT)
    assert not in_region([0.0], freq, dt=DT) and not in_region([1e-3], freq, dt=DT)
    assert damp.lmi(DT).margin(np.array([0.0]))[0] > 0  # the fitted ellipse keeps z = 0 as well


def test_fitted_ellipse_covers_most_of_the_image():
    region = Region.from_spec({"alpha": 10.0, "min_damping": 0.707})
    lmi = region.lmi(DT)
    # area of the exact image (grid) vs the area of the LMI region
    n = 500
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = (x + 1j * y).ravel()
    exact = region.eig_margin(z, DT) > 0
    approx = lmi.contains(z)
    assert not np.any(approx & ~exact)
    assert approx.sum() >= 0.6 * exact.sum()


def test_z_to_s_maps_zero_to_minus_infinity_without_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = z_to_s(np.array([0.0, 1.0, -0.5]), 0.1)
    assert s[0] == -np.inf and s[1] == 0 and math.isclose(s[2].imag, math.pi / 0.1)
