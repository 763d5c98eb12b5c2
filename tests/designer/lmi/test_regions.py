"""LMI regions: the Chilali–Gahinet characteristic matrix agrees with the closed-form sets."""

import math

import numpy as np
import pytest

from designer.lmi.regions import (
    Disk,
    HalfPlane,
    Region,
    Sector,
    VerticalStrip,
    in_region,
    thesis_region,
)
from identification.errors import ConfigError

PIECES = [HalfPlane(10.0), HalfPlane(-2.0), Disk(200.0), Disk(5.0, -3.0), Sector(0.707),
          Sector(0.2), VerticalStrip(-30.0, -4.0)]


def closed_form(piece, s):
    """Textbook definition of each region (independent of the L, M matrices)."""
    if isinstance(piece, HalfPlane):
        return s.real < -piece.alpha
    if isinstance(piece, Disk):
        return abs(s - piece.center) < piece.radius
    if isinstance(piece, Sector):
        # damping ratio -Re s / |s| at least ζ (and Re s < 0)
        return s.real < 0 and -s.real / abs(s) > piece.min_damping
    return piece.lo < s.real < piece.hi


@pytest.mark.parametrize("piece", PIECES, ids=lambda p: p.describe())
def test_characteristic_matrix_matches_closed_form(piece):
    rng = np.random.default_rng(3)
    pts = rng.normal(scale=60.0, size=400) + 1j * rng.normal(scale=60.0, size=400)
    region = Region((piece,))
    for s in pts:
        lmi_inside = np.max(np.linalg.eigvalsh(region.characteristic(s))) < 0
        assert lmi_inside == closed_form(piece, s)
        assert bool(region.contains(s)) == closed_form(piece, s)


@pytest.mark.parametrize("piece", PIECES, ids=lambda p: p.describe())
def test_margin_is_a_distance_to_the_boundary(piece):
    # moving a point by less than its margin never changes membership
    rng = np.random.default_rng(4)
    pts = rng.normal(scale=50.0, size=200) + 1j * rng.normal(scale=50.0, size=200)
    m = Region((piece,)).margin(pts)
    for s, mi in zip(pts, m, strict=True):
        d = 0.999 * abs(mi) * np.exp(1j * rng.uniform(0, 2 * np.pi))
        assert closed_form(piece, s + d) == closed_form(piece, s)


def test_thesis_region_is_default_and_sector_angle():
    r = thesis_region()
    assert r == Region.from_spec(None) == Region.from_spec({})
    assert r.to_spec() == {"alpha": 10.0, "disk_radius": 200.0, "disk_center": 0.0,
                           "min_damping": 0.707, "vertical_strip": None}
    # thesis "3π/4" cone: half-angle θ = arccos 0.707 ≈ π/4
    assert math.isclose(r.piece("sector").theta, math.pi / 4, rel_tol=1e-3)
    assert in_region([-20 + 5j, -20 - 5j, -150])
    assert not in_region([-9.0])  # slower than Re s < -10
    assert not in_region([-20 + 25j])  # damping 0.62 < 0.707
    assert not in_region([-210.0])  # outside the disk


def test_null_removes_piece_and_missing_key_defaults():
    r = Region.from_spec({"alpha": 3.0, "min_damping": None})
    assert [p.kind for p in r.pieces] == ["half_plane", "disk"]
    assert Region.from_spec({"alpha": None, "disk_radius": None, "min_damping": None}).pieces == ()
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
