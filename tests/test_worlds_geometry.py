"""2-D world geometry: footprints, clearance, woods, segments and rays, against exact values."""

from __future__ import annotations

import numpy as np
import pytest

from worlds.geometry import WOODS, WorldGeometry
from worlds.loader import load_world


@pytest.fixture(scope="module")
def geo() -> WorldGeometry:
    return WorldGeometry(load_world("bamberger-corridor"))


def test_footprints_are_the_landmark_circles(geo):
    w = geo.world
    assert geo.landmark_ids == tuple(lm.id for lm in w.landmarks)
    assert len(geo.footprints) == len(w.landmarks) + len(w.scenery)
    assert np.allclose(geo.position("pole"), (9.0, 0.0)) and geo.radius("pole") == 0.15
    with pytest.raises(KeyError, match="no obstacle 'zz'"):
        geo.position("zz")


def test_clearance_and_nearest(geo):
    ids, c = geo.nearest(np.array([[9.0, 1.0], [9.0, 0.1], [4.0, 0.0]]))
    assert ids == ["pole", "pole", "vine"]
    assert c == pytest.approx([0.85, -0.05, 0.45], abs=1e-12)
    # Inside the woods, away from any trunk: negative clearance equal to the depth behind the edge.
    x = 7.3
    y_edge = float(geo.world.wood_edge.y_at(x))
    pts = np.array([[x, y_edge + 0.05]])
    ids, c = geo.nearest(pts)
    assert ids == [WOODS] and c[0] < 0 and c[0] >= -0.05 - 1e-9
    assert geo.clearance(pts, include_woods=False)[0] > 0


def test_in_woods_follows_the_edge(geo):
    xs = np.linspace(-2.5, 17.5, 41)
    ye = geo.world.wood_edge.y_at(xs)
    assert geo.in_woods(np.column_stack([xs, ye + 0.01])).all()
    assert not geo.in_woods(np.column_stack([xs, ye - 0.01])).any()


def test_distance_to_wood_edge_exact_on_a_segment(geo):
    # The edge runs straight from (6, 5.2) to (8, 5.5); a point 1 m off its middle, on the
    # corridor side, is exactly 1 m from the edge.
    a, b = np.array([6.0, 5.2]), np.array([8.0, 5.5])
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([t[1], -t[0]])  # toward -y
    p = (a + b) / 2 + 1.0 * n
    assert geo.distance_to_wood_edge(p[None])[0] == pytest.approx(1.0, abs=1e-12)


def test_ray_casts_hit_circles_at_their_radius(geo):
    hit = geo.cast_ray((5.0, 0.0), (1.0, 0.0))
    assert hit.id == "pole" and hit.distance == pytest.approx(3.85, abs=1e-12)
    # Oblique ray through a circle: chord geometry.
    hit = geo.cast_ray((9.0 - 3.0, 0.1), (1.0, 0.0))
    assert hit.id == "pole"
    assert hit.distance == pytest.approx(3.0 - np.sqrt(0.15**2 - 0.1**2), abs=1e-12)
    # Ray into the woods hits the edge; a ray starting inside the woods hits at 0.
    hit = geo.cast_ray((8.0, 0.5), (0.0, 1.0))
    assert hit.id == WOODS and hit.distance == pytest.approx(5.0, abs=1e-12)
    assert geo.cast_ray((8.0, 7.0), (0.0, -1.0)).distance == 0.0
    # ... whatever its range, even none: a ray of range 0 from inside the woods (5 cm behind
    # the edge, clear of every trunk) is a hit at 0, as the fan of rays reports it, not a miss
    inside = (7.3, float(geo.world.wood_edge.y_at(7.3)) + 0.05)
    assert geo.clearance(np.array([inside]), include_woods=False)[0] > 0
    hit = geo.cast_ray(inside, (0.0, -1.0), max_range=0.0)
    assert (hit.distance, hit.id) == (0.0, WOODS)
    d, ids = geo.cast_rays(inside, [(0.0, -1.0)], max_range=0.0)
    assert ids == [WOODS] and d[0] == 0.0
    # Nothing within range.
    miss = geo.cast_ray((0.0, -2.0), (0.0, -1.0), max_range=2.0)
    assert miss.id is None and np.isinf(miss.distance)
    with pytest.raises(ValueError, match="non-zero"):
        geo.cast_ray((0.0, 0.0), (0.0, 0.0))
    # NaN in is refused, not answered with a hit at infinite distance
    for origin, direction in (((np.nan, 0.0), (1.0, 0.0)), ((0.0, 0.0), (np.inf, 1.0)),
                              ((0.0, 0.0, 0.0), (1.0, 0.0))):
        with pytest.raises(ValueError, match="finite"):
            geo.cast_ray(origin, direction)
    with pytest.raises(ValueError, match="finite"):
        geo.cast_rays((np.nan, 0.0), [(1.0, 0.0), (0.0, 1.0)])
    for margin in (-1.0, np.nan, np.inf, "0.2"):
        with pytest.raises(ValueError, match="margin must be a finite number >= 0"):
            geo.entry_span(margin)
    with pytest.raises(ValueError, match="lo <= hi"):
        geo.world.start.sample(np.random.default_rng(0), 3, (3.0, 1.0))


def test_segment_checks(geo):
    frac, hit = geo.segment_hit((0.0, 0.0), (12.0, 0.0))
    assert hit == "pole" and frac == pytest.approx((9.0 - 0.15) / 12.0, abs=1e-12)
    assert geo.segment_hit((0.0, 2.0), (3.0, 2.0)) is None
    assert not geo.segment_collides((0.0, 2.0), (3.0, 2.0))
    # The vine is 1.5 m from the line y = 2: clear with a 1.4 m margin, hit with 1.46 m.
    assert geo.segment_hit((3.0, 2.0), (5.0, 2.0), margin=1.4) is None
    assert geo.segment_hit((3.0, 2.0), (5.0, 2.0), margin=1.46)[1] == "vine"
    # A zero-length segment is a point test.
    assert geo.segment_hit((9.0, 0.1), (9.0, 0.1)) == (0.0, "pole")
    # ... with the margin too: (9, 0.65) is 0.65 - 0.15 = 0.5 m from the pole's surface, so a
    # vehicle of radius 0.6 there touches it and one of radius 0.4 does not
    assert geo.segment_hit((9.0, 0.65), (9.0, 0.65), margin=0.6) == (0.0, "pole")
    assert geo.segment_hit((9.0, 0.65), (9.0, 0.65), margin=0.4) is None


def test_random_rays_agree_with_brute_force_sampling(geo):
    rng = np.random.default_rng(3)
    for _ in range(100):
        o = np.array([rng.uniform(-2, 16), rng.uniform(-4, 3)])
        if geo.clearance(o[None])[0] <= 0:
            continue
        ang = rng.uniform(-np.pi, np.pi)
        u = np.array([np.cos(ang), np.sin(ang)])
        hit = geo.cast_ray(o, u, max_range=25.0)
        s = np.arange(0.0, 25.0, 0.002)
        c = geo.clearance(o[None] + s[:, None] * u[None])
        inside = np.nonzero(c <= 0)[0]
        if hit.id is None:
            assert inside.size == 0
        else:
            assert inside.size and abs(s[inside[0]] - hit.distance) <= 0.002 + 1e-9


def test_geometry_scales_with_the_world():
    g = WorldGeometry(load_world("bamberger-corridor", scale=0.5))
    assert np.allclose(g.position("pole"), (4.5, 0.0)) and g.radius("pole") == pytest.approx(0.075)
    assert g.cast_ray((2.5, 0.0), (1.0, 0.0)).distance == pytest.approx(2.0 - 0.075)


def test_world_without_woods():
    g = WorldGeometry(load_world("open-field-pole"))
    assert g.wood_edge is None and g.woods_polygon is None
    assert not g.in_woods(np.array([[0.0, 100.0]]))[0]
    assert np.isinf(g.distance_to_wood_edge(np.array([[0.0, 0.0]]))[0])
    assert g.nearest(np.array([[10.0, 2.0]]))[0] == ["pole"]
